"""`grasp batch` on Ray (issue 16): plans per second with 1 and 2 local workers, the per-row
overhead against planning the same rows in one process, and memory per worker."""

from __future__ import annotations

import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from bench.common import Row

ROOT = Path(__file__).resolve().parents[1]
SCENES = [ROOT / "config/scenes/default.yaml", ROOT / "tests/scenes/prism_ends.yaml", ROOT / "tests/scenes/near_edge.yaml",
          ROOT / "tests/scenes/obstacle_above.yaml"]


def _rows():
    from grasp_nodes.batch import BatchRow

    rows = []
    for _ in range(4):  # 16 rows over 4 scenes, each scene's rows together as a user's manifest would be
        for scene in SCENES:
            rows.append(BatchRow(f"{len(rows):03d}", str(scene), None, None, 30.0))
    return sorted(rows, key=lambda r: r.scene)


def _in_process(rows) -> float:
    """Seconds per row planning the rows in this process, each scene prepared once (as a worker does)."""
    from grasp_nodes.core.collision import CollisionChecker
    from grasp_nodes.core.cspace.planner import ArmPlanner
    from grasp_nodes.core.cspace.puma_map import load_or_build
    from grasp_nodes.core.pipeline import plan_grasp
    from grasp_nodes.core.robot import RobotModel
    from grasp_nodes.core.world import load_scene

    robot = RobotModel.cached()
    cmap = load_or_build(robot, ROOT / "build" / "cache")
    prepared = {}
    t0 = time.perf_counter()
    for r in rows:
        if r.scene not in prepared:
            scene = load_scene(r.scene, robot.lower, robot.upper)
            checker = CollisionChecker(robot, scene)
            prepared[r.scene] = (scene, checker, ArmPlanner(robot, scene, cmap, checker))
        scene, checker, planner = prepared[r.scene]
        plan_grasp(robot, scene, cmap, None, None, r.budget, checker=checker, arm_planner=planner)
    return (time.perf_counter() - t0) / len(rows)


def _batch(rows, workers: int) -> tuple[float, float, list[float]]:
    """(rows per second from the first submit to the last row, wall seconds including Ray's
    start, resident MB of each worker) for one batch."""
    from grasp_nodes.batch import run_batch

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.time()
        run_batch(rows, tmp, workers=workers, progress=False)
        wall = time.time() - t0
        lines = [json.loads(x) for x in (Path(tmp) / "summary.jsonl").read_text().splitlines()]
    assert len(lines) == len(rows) and all(x["outcome"] == "plan" for x in lines), [x["message"] for x in lines]
    first = min(x["finished"] - x["seconds"] for x in lines)
    rate = len(rows) / (max(x["finished"] for x in lines) - first)
    rss = {}
    for x in lines:
        rss[x["worker"]] = max(rss.get(x["worker"], 0.0), x["rss_mb"])
    return rate, wall, list(rss.values())


def run() -> list[Row]:
    os.environ.setdefault("RAY_AUTH_MODE", "disabled")
    rows = _rows()
    per_row = _in_process(rows)
    rate1, wall1, rss1 = _batch(rows, 1)
    rate2, wall2, rss2 = _batch(rows, 2)
    return [
        Row("16", f"grasp batch, 1 local worker: plans per second ({len(rows)} rows, 4 scenes)", rate1, "plans/s",
            "in process, same rows", 1.0 / per_row, "", higher_is_better=True),
        Row("16", f"grasp batch, 2 local workers: plans per second ({len(rows)} rows, 4 scenes)", rate2, "plans/s",
            "1 worker", rate1, ">= 1.8x", higher_is_better=True),
        Row("16", "per-row overhead of a batch row (1 worker) over planning it in process (the row's JSON and bag included)",
            (1.0 / rate1 - per_row) * 1e3, "ms", "", None, ""),
        Row("16", "wall time of the 2-worker batch including Ray's start and the workers' set-up", wall2, "s",
            "1 worker", wall1, ""),
        Row("16", "resident memory per worker (max over its rows)", statistics.mean(rss1 + rss2), "MB", "", None, ""),
    ]
