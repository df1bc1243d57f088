"""The graph, declared the way a launch file reads, and its supervisor (layer: application).

:data:`GRAPH` lists the nodes ``grasp serve`` starts, each with the parameter file it loads
(``config/nodes/<name>.yaml``); ``grasp node NAME`` runs one of :data:`NODES`.  The
supervisor starts every node as its own process (``grasp node``), restarts one that exits,
and stops them all on Ctrl-C or SIGTERM; ``single_process`` runs them on one executor.
"""

from __future__ import annotations

import importlib
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .core.files import REPO_ROOT


@dataclass(frozen=True)
class NodeEntry:
    """One node of the graph: its name (also its module under ``grasp_nodes.nodes``), the
    callable that makes it from a scene path (``Class`` or ``Class.classmethod``) and
    whether it records bags (takes ``bag_dir``)."""

    name: str
    factory: str
    records_bags: bool = False

    @property
    def params_file(self) -> Path:
        return REPO_ROOT / "config" / "nodes" / f"{self.name}.yaml"

    def make(self, scene_path: str):
        obj = importlib.import_module(f"grasp_nodes.nodes.{self.name}")
        for part in self.factory.split("."):
            obj = getattr(obj, part)
        return obj(scene_path)


GRAPH = (
    NodeEntry("contact_synthesizer", "ContactSynthesizerNode"),
    NodeEntry("wrist_feasibility", "WristFeasibilityNode"),
    NodeEntry("approach_planner", "ApproachPlannerNode"),
    NodeEntry("cspace_planner", "CSpacePlannerNode.started"),  # a lifecycle node: configured and activated
    NodeEntry("grasp_planner", "GraspPlannerNode", records_bags=True),
)
NODES = (NodeEntry("world_model", "WorldModelNode"), *GRAPH)
NODE_NAMES = tuple(n.name for n in NODES)


def node_entry(name: str) -> NodeEntry:
    return next(n for n in NODES if n.name == name)


def stop_all(procs, timeout: float = 10.0) -> None:
    """SIGTERM every process, then wait up to ``timeout`` s for each and SIGKILL what is left
    (a node that ignores SIGTERM must not hold up a test or a shutdown)."""
    procs = list(procs)
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _grasp_command() -> list[str]:
    exe = Path(sys.argv[0]).resolve() if Path(sys.argv[0]).name == "grasp" else None
    return [str(exe)] if exe else [sys.executable, "-m", "grasp_nodes.cli"]


def serve(scene_path: str, bag_dir: str | None = None, poll: float = 0.5) -> None:
    """Run :data:`GRAPH`, a process per node, until Ctrl-C or SIGTERM; a node that exits is
    restarted (and said so)."""
    cmd = _grasp_command()

    def start(entry: NodeEntry) -> subprocess.Popen:
        extra = ["--bag-dir", bag_dir] if bag_dir and entry.records_bags else []
        return subprocess.Popen([*cmd, "node", entry.name, "--scene", scene_path, *extra])

    procs = {e: start(e) for e in GRAPH}
    print(f"graph started: {', '.join(f'{e.name} (pid {p.pid})' for e, p in procs.items())}; Ctrl-C stops it", flush=True)
    stop = {"now": False}

    def on_signal(_sig, _frame):
        stop["now"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        while not stop["now"]:
            for entry, p in list(procs.items()):
                if p.poll() is not None:
                    procs[entry] = start(entry)
                    print(f"{entry.name} exited with {p.returncode}; restarted it (pid {procs[entry].pid})", flush=True)
            time.sleep(poll)
    finally:
        stop_all(procs.values())
        print("graph stopped", flush=True)


def serve_single_process(scene_path: str, bag_dir: str | None = None) -> None:
    """Run :data:`GRAPH` in this process, on one multi-threaded executor, until Ctrl-C."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

    args = ["--ros-args"]
    for e in GRAPH:
        if e.params_file.is_file():
            args += ["--params-file", str(e.params_file)]
    args += ["-p", "walker_processes:=false"]  # one process: the planner's walks on its own threads
    if bag_dir:
        args += ["-p", f"bag_dir:={Path(bag_dir).resolve()}"]
    rclpy.init(args=["grasp", *args])
    try:
        ex = MultiThreadedExecutor(num_threads=6)
        for e in GRAPH:
            ex.add_node(e.make(scene_path))
        print("graph started in one process; Ctrl-C stops it", flush=True)
        ex.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()
