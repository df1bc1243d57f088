"""End to end (issue 7): `grasp plan` in one process against /plan_grasp through the graph."""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from bench.common import Row
from grasp_nodes.graph import GRAPH, stop_all

ROOT = Path(__file__).resolve().parents[1]


def run() -> list[Row]:
    from grasp_nodes.core.collision import CollisionChecker
    from grasp_nodes.core.cspace.planner import ArmPlanner
    from grasp_nodes.core.cspace.puma_map import load_or_build
    from grasp_nodes.core.pipeline import plan_grasp
    from grasp_nodes.core.robot import RobotModel
    from grasp_nodes.core.world import load_scene

    robot = RobotModel()
    scene = load_scene(ROOT / "config/scenes/default.yaml", robot.lower, robot.upper)
    cmap = load_or_build(robot, ROOT / "build" / "cache")
    checker = CollisionChecker(robot, scene)
    arm_planner = ArmPlanner(robot, scene, cmap, checker)  # as the graph's planner prepares it at configure
    import tempfile

    from grasp_nodes.bag import record_plan
    from grasp_nodes.convert import plan_messages

    local = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(3):
            # What `grasp plan` does once the map is loaded: plan, then record the bag (as the graph does).
            t0 = time.perf_counter()
            res = plan_grasp(robot, scene, cmap, "block_a", checker=checker, arm_planner=arm_planner)
            record_plan(Path(tmp) / f"plan{k}.mcap", plan_messages(robot, scene, res))
            local.append(time.perf_counter() - t0)
    split = res.timings
    graph_t, graph_split = _through_graph()
    rows = [Row("7", "plan a grasp of block_a in one process and record its bag (cached map), median of 3",
                statistics.median(local) * 1e3, "ms",
                "target", 1000.0, "< 1 s")]
    rows += [Row("7", f"  stage {k} (in process)", v * 1e3, "ms", "", None, "") for k, v in split.items() if k != "total"]
    if graph_t is not None:
        rows.append(Row("7", "/plan_grasp through the graph (5 processes, bag included), median of 3", graph_t * 1e3, "ms",
                        "in process", statistics.median(local) * 1e3, "within 10 % or 20 ms"))
        rows += [Row("7", f"  stage {k} (through the graph)", v * 1e3, "ms", "", None, "")
                 for k, v in graph_split.items() if k != "total"]
    return rows


def _through_graph():
    import rclpy

    from grasp_nodes.client import GraspClient

    env = dict(os.environ, ROS_DOMAIN_ID="91", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    exe = Path(sys.executable).parent / "grasp"
    procs = [subprocess.Popen([str(exe), "node", n], env=env, cwd=ROOT, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL) for n in (e.name for e in GRAPH)]
    old = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ.update({"ROS_DOMAIN_ID": "91", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    rclpy.init()
    try:
        client = GraspClient(rclpy.create_node("bench_graph"))
        if not client.wait_until_ready(60.0, service=True):
            return None, {}
        times, split = [], {}
        for k in range(4):
            t0 = time.perf_counter()
            ans = client.plan_by_service("block_a", budget=60.0)
            if k == 0:
                continue  # the first call also waits for every stage service to come up
            times.append(time.perf_counter() - t0)
            split = dict(zip(ans.stage_names, ans.stage_times))
        return statistics.median(times), split
    finally:
        rclpy.try_shutdown()
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        stop_all(procs)
