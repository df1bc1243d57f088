"""``grasp batch``: plan many rows (a scene, an object, optional faces and budget) on Ray
(layer: application).

Each Ray worker is one :class:`BatchPlanner` actor.  It loads the robot model and the
cached C-space map once, from its own node's cache (built there on first use), and
prepares each scene it is given once (the scene, its collision checker and its arm
planner), so a row ships only its few fields and the answer comes back as a small dict;
no array crosses the network.  The driver gives a free worker the next row of the scene it
already holds, else the first scene nobody holds yet, else a row of any scene.

Every row writes ``rows/<key>.json`` (the ``grasp plan`` JSON contract) and
``rows/<key>.mcap`` (its bag, complete or absent) into ``--out``, then one line of
``summary.jsonl`` (code, stage, message, timings, worker, attempts), appended and fsynced
only once both files are whole.  A batch started again skips the rows its summary holds.
A row whose worker dies (SIGKILL, out of memory) or that raises is retried on a fresh
worker up to ``retries`` times, then recorded as an error with its reason; a row refused
as bad input (exit 2's message: a missing scene or object, bad faces) is recorded at once.
Ctrl-C stops the workers and leaves the summary as it was after the last whole row.
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import sys
import time
from collections import OrderedDict, deque
from dataclasses import dataclass
from pathlib import Path

from .core.errors import EXIT_CANCELED, EXIT_NO_PLAN, EXIT_OK, InvalidRequestError, ResultCode, StageTimeout

ROW_FIELDS = {"id", "scene", "object", "faces", "budget"}
SUMMARY = "summary.jsonl"


@dataclass(frozen=True)
class BatchRow:
    """One plan to make: ``key`` names its files and its summary line; ``scene`` is an
    absolute path; ``object`` None means the scene's default target."""

    key: str
    scene: str
    object: str | None = None
    faces: tuple[int, ...] | None = None
    budget: float = 30.0


class ManifestError(InvalidRequestError):
    """A manifest that cannot be read, naming the line."""


# ------------------------------------------------------------------------------ manifest
def _row_from(entry, where: str, base: Path, n: int, default_budget: float) -> BatchRow:
    if not isinstance(entry, dict):
        raise ManifestError(f"{where}: a row must be a mapping with 'scene' (and 'object', 'faces', 'budget', 'id')")
    unknown = set(entry) - ROW_FIELDS
    if unknown:
        raise ManifestError(f"{where}: unknown field(s) {sorted(unknown)}; a row has {sorted(ROW_FIELDS)}")
    scene = entry.get("scene")
    if not isinstance(scene, str) or not scene:
        raise ManifestError(f"{where}: 'scene' must be a path to a scene YAML")
    obj = entry.get("object")
    if obj is not None and (not isinstance(obj, str) or not obj):
        raise ManifestError(f"{where}: 'object' must be an object id")
    faces = entry.get("faces")
    if faces is not None:
        if not isinstance(faces, list) or not all(isinstance(f, int) and not isinstance(f, bool) for f in faces):
            raise ManifestError(f"{where}: 'faces' must be a list of three integers (left, right, thumb)")
        faces = tuple(faces)
    budget = entry.get("budget", default_budget)
    if isinstance(budget, bool) or not isinstance(budget, int | float) or not math.isfinite(budget) or not 0 < budget <= 3600:
        raise ManifestError(f"{where}: 'budget' must be a number of seconds in (0, 3600], got {budget!r}")
    key = entry.get("id")
    if key is None:
        key = f"{n:05d}_{Path(scene).stem}_{obj or 'default'}"
    elif not isinstance(key, str | int) or not str(key) or any(c in str(key) for c in "/\\\0") or str(key).startswith("."):
        raise ManifestError(f"{where}: 'id' must be a plain name (no '/', not starting with '.')")
    path = Path(scene) if Path(scene).is_absolute() else base / scene
    return BatchRow(str(key), str(path), obj, faces, float(budget))


def read_manifest(path: str | Path, robot=None, default_budget: float = 30.0) -> list[BatchRow]:
    """The rows of a manifest: JSON lines (``*.jsonl``, one row per line), YAML (a list of
    rows) or a folder of scene YAMLs (one row per graspable object of each scene; a scene
    that does not load is one row, which then records its error).  ManifestError naming
    the line for anything malformed; nothing runs before the whole manifest is read."""
    import yaml

    path = Path(path)
    if path.is_dir():
        return _rows_of_folder(path, robot, default_budget)
    if not path.is_file():
        raise ManifestError(f"manifest {path}: no such file or folder")
    rows: list[BatchRow] = []
    if path.suffix == ".jsonl":
        for i, line in enumerate(path.read_text().splitlines(), start=1):
            if not line.strip():
                continue
            try:
                entry = json.loads(line)
            except json.JSONDecodeError as exc:
                raise ManifestError(f"manifest {path}, line {i}: not JSON ({exc.msg})") from None
            rows.append(_row_from(entry, f"manifest {path}, line {i}", path.parent, len(rows), default_budget))
    else:
        try:
            doc = yaml.compose(path.read_text(), Loader=yaml.SafeLoader)
        except yaml.YAMLError as exc:
            raise ManifestError(f"manifest {path}: not YAML ({exc})") from None
        if doc is None or not isinstance(doc, yaml.SequenceNode):
            raise ManifestError(f"manifest {path}, line 1: a YAML manifest is a list of rows")
        for node in doc.value:
            entry = yaml.SafeLoader(path.read_text()).construct_object(node, deep=True)
            rows.append(_row_from(entry, f"manifest {path}, line {node.start_mark.line + 1}", path.parent, len(rows),
                                  default_budget))
    keys = [r.key for r in rows]
    dup = next((k for k in keys if keys.count(k) > 1), None)
    if dup is not None:
        raise ManifestError(f"manifest {path}: id '{dup}' is given to more than one row")
    return rows


def _rows_of_folder(folder: Path, robot, default_budget: float) -> list[BatchRow]:
    from .core.errors import GraspError
    from .core.robot import RobotModel
    from .core.selection import graspable_objects
    from .core.world import load_scene

    robot = robot or RobotModel.cached()
    rows: list[BatchRow] = []
    scenes = sorted(folder.glob("*.yaml")) + sorted(folder.glob("*.yml"))
    if not scenes:
        raise ManifestError(f"folder {folder}: holds no scene YAML")
    for path in scenes:
        try:
            objects = graspable_objects(robot, load_scene(path, robot.lower, robot.upper))
        except GraspError:
            objects = [None]  # the row records why the scene does not load
        for obj in objects or [None]:
            rows.append(BatchRow(f"{len(rows):05d}_{path.stem}_{obj or 'default'}", str(path.resolve()), obj, None,
                                 default_budget))
    return rows


def done_keys(out: Path) -> set[str]:
    """Keys of the rows the summary in ``out`` already holds (a torn last line is ignored)."""
    keys = set()
    summary = out / SUMMARY
    if summary.is_file():
        for line in summary.read_text().splitlines():
            try:
                keys.add(json.loads(line)["row"])
            except (json.JSONDecodeError, KeyError, TypeError):
                continue
    return keys


# ------------------------------------------------------------------------------- worker
class BatchPlanner:
    """One Ray worker: the robot model and the map loaded once, each scene prepared once."""

    def __init__(self, cache_dir: str):
        from .core.cspace.puma_map import load_or_build
        from .core.robot import RobotModel
        from .core.stability import ahead

        # A worker is one of as many as there are cores: it keeps to its own, with no helper
        # working contact patches out ahead (and no fork inside Ray's worker process).
        ahead.ENABLED = False
        self.robot = RobotModel.cached()
        self.cmap = load_or_build(self.robot, Path(cache_dir))
        self.prepared: dict[str, tuple] = {}

    def where(self) -> dict:
        import ray

        host, pid = socket.gethostname(), os.getpid()
        return {"worker": f"{host}:{pid}", "node": ray.get_runtime_context().get_node_id()[:12], "pid": pid,
                "host": host, "rss_mb": _rss_mb()}

    def _scene(self, path: str):
        if path not in self.prepared:
            from .core.collision import CollisionChecker
            from .core.cspace.planner import ArmPlanner
            from .core.world import load_scene

            scene = load_scene(path, self.robot.lower, self.robot.upper)
            checker = CollisionChecker(self.robot, scene)
            self.prepared[path] = (scene, checker, ArmPlanner(self.robot, scene, self.cmap, checker))
        return self.prepared[path]

    def plan(self, row: BatchRow, out: str, attempt: int) -> dict:
        """Plan one row into ``out``; the summary line (a bad-input row is answered, not raised)."""
        from .bag import record_plan
        from .convert import plan_messages
        from .core.errors import GraspError, exit_status
        from .core.pipeline import check_request, plan_grasp, result_to_json

        t0 = time.perf_counter()
        line = {"row": row.key, "scene": row.scene, "object": row.object, "attempts": attempt, **self.where()}
        try:
            scene, checker, arm_planner = self._scene(row.scene)
            faces = list(row.faces) if row.faces is not None else None
            target = check_request(self.robot, scene, row.object, faces)
            result = plan_grasp(self.robot, scene, self.cmap, target, faces, row.budget, checker=checker,
                                arm_planner=arm_planner)
        except GraspError as exc:
            if exit_status(exc.code) != 2:
                raise  # not the row's fault: retried
            return {**line, "outcome": "error", "code": exc.code, "stage": "", "message": exc.message,
                    "seconds": time.perf_counter() - t0}
        rows_dir = Path(out) / "rows"
        rows_dir.mkdir(parents=True, exist_ok=True)
        json_path, bag_path = rows_dir / f"{row.key}.json", rows_dir / f"{row.key}.mcap"
        tmp = json_path.with_name(f".{json_path.name}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps(result_to_json(self.robot, scene.friction, result), indent=1))
        tmp.replace(json_path)
        record_plan(bag_path, plan_messages(self.robot, scene, result))
        return {**line, "object": target, "outcome": "plan" if result.ok else "no plan", "code": result.code,
                "stage": result.stage, "message": result.message, "timings": result.timings,
                "json": str(json_path.relative_to(out)), "bag": str(bag_path.relative_to(out)),
                "seconds": time.perf_counter() - t0}


def _rss_mb() -> float:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return round(int(line.split()[1]) / 1024, 1)
    except OSError:
        pass
    return float("nan")


# ------------------------------------------------------------------------------- driver
class Progress:
    """A progress bar over completed rows on stderr (rewritten in place on a terminal,
    else a line every 5 s), with the rate and the time left."""

    def __init__(self, total: int, stream=sys.stderr):
        self.total, self.stream, self.tty = total, stream, stream.isatty()
        self.t0 = self.last = time.monotonic()
        self.done = 0

    def step(self, extra: str = "") -> None:
        self.done += 1
        now = time.monotonic()
        rate = self.done / max(now - self.t0, 1e-9)
        left = (self.total - self.done) / rate if rate > 0 else float("inf")
        filled = int(30 * self.done / max(self.total, 1))
        text = (f"[{'#' * filled}{'.' * (30 - filled)}] {self.done}/{self.total} rows, {rate:.2f} rows/s, "
                f"ETA {left:.0f} s" + (f"  {extra}" if extra else ""))
        if self.tty:
            self.stream.write("\r" + text[:120].ljust(120))
            self.stream.flush()
        elif now - self.last >= 5.0 or self.done == self.total:
            print(text, file=self.stream, flush=True)
            self.last = now

    def end(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def connect(address: str | None, workers: int) -> None:
    """Start a local Ray instance with ``workers`` CPUs (address None), or join the cluster at
    ``address`` ("auto", "host:port" or "ray://host:port"); StageTimeout (STAGE_UNAVAILABLE)
    naming the address when it cannot be reached within seconds."""
    import ray

    os.environ.setdefault("RAY_AUTH_MODE", "disabled")  # a local, loopback-only instance of our own
    if address is None:
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, configure_logging=False)
        return
    if address != "auto":
        hostport = address.removeprefix("ray://")
        host, _, port = hostport.rpartition(":")
        try:
            with socket.create_connection((host or "127.0.0.1", int(port)), timeout=3.0):
                pass
        except (OSError, ValueError) as exc:
            raise StageTimeout("batch", f"cannot reach the Ray cluster at {address}: {exc}",
                               ResultCode.STAGE_UNAVAILABLE) from None
    try:
        ray.init(address=address, include_dashboard=False, log_to_driver=False, configure_logging=False)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise StageTimeout("batch", f"cannot join the Ray cluster at {address}: {exc}",
                           ResultCode.STAGE_UNAVAILABLE) from None


def run_batch(rows: list[BatchRow], out: str | Path, workers: int | None = None, retries: int = 2,
              address: str | None = None, cache_dir: str | Path | None = None, progress: bool = True,
              stop=None) -> dict:
    """Plan ``rows`` into ``out`` on Ray; rows the summary already holds are skipped.
    ``stop()`` (default: Ctrl-C seen) ends the batch early.  Returns counts by outcome,
    with "skipped" and "interrupted"."""
    import ray

    from .bag import sweep_partial_bags
    from .core.files import REPO_ROOT

    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    (out / "rows").mkdir(exist_ok=True)
    sweep_partial_bags(out / "rows")
    for p in (out / "rows").glob(".*.tmp"):  # a JSON a killed worker was writing
        pid = p.name.rsplit(".", 2)[-2]
        if pid.isdigit() and not Path(f"/proc/{pid}").exists():
            p.unlink(missing_ok=True)
    done = done_keys(out)
    todo = [r for r in rows if r.key not in done]
    counts = {"plan": 0, "no plan": 0, "error": 0, "skipped": len(rows) - len(todo), "interrupted": False}
    if not todo:
        return counts
    cache = str(Path(cache_dir) if cache_dir else REPO_ROOT / "build" / "cache")
    connect(address, workers or os.cpu_count() or 1)
    # a cluster's default: one worker per CPU it has
    workers = workers or (int(ray.cluster_resources().get("CPU", 1)) if address else os.cpu_count() or 1)
    interrupted = []  # our handler goes in after ray.init, which may install its own
    old = signal.signal(signal.SIGINT, lambda *_: interrupted.append(True)) if stop is None else None
    stop = stop or (lambda: bool(interrupted))
    Actor = ray.remote(num_cpus=1, max_restarts=0)(BatchPlanner)
    bar = Progress(len(todo)) if progress else None
    summary = open(out / SUMMARY, "a")
    try:
        groups: OrderedDict[str, deque] = OrderedDict()
        for r in todo:
            groups.setdefault(r.scene, deque()).append(r)
        actors = [Actor.remote(cache) for _ in range(workers)]
        holds: list[str | None] = [None] * workers
        inflight: dict = {}  # ref -> (worker slot, row, attempt)

        def next_row(slot: int) -> BatchRow | None:
            scene = holds[slot]
            if scene is None or not groups.get(scene):
                held = {h for i, h in enumerate(holds) if i != slot}
                free = [s for s, q in groups.items() if q and s not in held] or [s for s, q in groups.items() if q]
                if not free:
                    return None
                scene = holds[slot] = free[0]
            return groups[scene].popleft()

        def submit(slot: int, row: BatchRow, attempt: int) -> None:
            inflight[actors[slot].plan.remote(row, str(out), attempt)] = (slot, row, attempt)

        def record(line: dict) -> None:
            line["finished"] = time.time()
            summary.write(json.dumps(line) + "\n")
            summary.flush()
            os.fsync(summary.fileno())  # a line is whole on disk before the next row counts
            counts[line["outcome"]] += 1
            if bar is not None:
                bar.step(f"{line['row']}: {line['outcome']}")

        for slot in range(workers):
            row = next_row(slot)
            if row is not None:
                submit(slot, row, 1)
        while inflight:
            if stop():
                counts["interrupted"] = True
                break
            ready, _ = ray.wait(list(inflight), num_returns=1, timeout=0.5)
            for ref in ready:
                slot, row, attempt = inflight.pop(ref)
                try:
                    record(ray.get(ref))
                except (ray.exceptions.RayActorError, ray.exceptions.RayTaskError) as exc:
                    died = isinstance(exc, ray.exceptions.RayActorError)
                    if died:  # a fresh worker for the slot; it prepares its scenes again
                        actors[slot] = Actor.remote(cache)
                    if attempt <= retries:
                        submit(slot, row, attempt + 1)
                        continue
                    why = "its worker died" if died else f"it raised {_cause(exc)}"
                    record({"row": row.key, "scene": row.scene, "object": row.object, "attempts": attempt,
                            "outcome": "error", "code": ResultCode.INTERNAL, "stage": "",
                            "message": f"gave up after {attempt} attempts: {why}"})
                nxt = next_row(slot)
                if nxt is not None and not stop():
                    submit(slot, nxt, 1)
    finally:
        summary.close()
        if bar is not None:
            bar.end()
        if old is not None:
            signal.signal(signal.SIGINT, old)
        ray.shutdown()
    return counts


def _cause(exc) -> str:
    cause = getattr(exc, "cause", None)
    return f"{type(cause).__name__}: {cause}" if cause is not None else type(exc).__name__


def batch_exit_status(counts: dict) -> int:
    """0 when every row has a plan, 130 when interrupted, else 1 (the summary says which)."""
    if counts["interrupted"]:
        return EXIT_CANCELED
    return EXIT_OK if counts["no plan"] == 0 and counts["error"] == 0 else EXIT_NO_PLAN

