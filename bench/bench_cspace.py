"""C-space figures (issue 6): free C-space from the cached map and the search against exact
per-cell checking; the seeded search against the plain wavefront; our verified path against
OMPL's RRTConnect on the same collision model; the fig. 5.4 example."""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np

from bench.common import Row, median_time

ROOT = Path(__file__).resolve().parents[1]
GOAL = [1.0, 0.4, -2.6, 0.0, 0.0, 0.0]


def _rrtconnect(robot, scene, checker, q0, q1, runs: int, timeout: float = 5.0):
    """RRTConnect on joints 1-3 with the exact payload model.  Returns, over the runs: times
    to a first path, path lengths, and times to a verified 15-joint path (the first path
    lifted to 15 joints as our planner lifts its own, then the same exact verification)."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    from grasp_nodes.core.cspace.exact import PayloadChecker
    from grasp_nodes.core.cspace.planner import lift, verify_waypoints
    from grasp_nodes.core.errors import PathError

    ou.setLogLevel(ou.LOG_NONE)
    exact = PayloadChecker(robot, scene)
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for k in range(3):
        bounds.setLow(k, float(robot.lower[k]))
        bounds.setHigh(k, float(robot.upper[k]))
    space.setBounds(bounds)
    times, lengths, verified = [], [], []
    for seed in range(runs):
        ou.RNG.setSeed(seed + 1)
        ss = og.SimpleSetup(space)
        ss.setStateValidityChecker(lambda s: not exact.in_collision([s[0], s[1], s[2]]))
        ss.getSpaceInformation().setStateValidityCheckingResolution(0.005)
        a, b = space.allocState(), space.allocState()
        for k in range(3):
            a[k], b[k] = float(q0[k]), float(q1[k])
        ss.setStartAndGoalStates(a, b)
        ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
        t0 = time.perf_counter()
        solved = ss.solve(timeout)
        t = time.perf_counter() - t0
        if not (solved and ss.haveExactSolutionPath()):
            continue
        times.append(t)
        path = ss.getSolutionPath()
        lengths.append(path.length())
        q3 = np.array([[st[0], st[1], st[2]] for st in path.getStates()])
        t0 = time.perf_counter()
        try:
            verify_waypoints(checker, lift(q3, q0, q1))
        except PathError:
            continue
        verified.append(t + time.perf_counter() - t0)
    return times, lengths, verified


def run() -> list[Row]:
    from grasp_nodes.core.collision import CollisionChecker
    from grasp_nodes.core.cspace.exact import PayloadChecker
    from grasp_nodes.core.cspace.planar_demo import run_demo
    from grasp_nodes.core.cspace.planner import ArmPlanner
    from grasp_nodes.core.cspace.puma_map import build_map, load_or_build
    from grasp_nodes.core.cspace.search import seeded_search, wavefront
    from grasp_nodes.core.robot import RobotModel
    from grasp_nodes.core.world import load_scene

    robot = RobotModel()
    t0 = time.perf_counter()
    build_map(robot, progress=lambda s: None)
    build_t = time.perf_counter() - t0
    cmap = load_or_build(robot, ROOT / "build" / "cache")
    default = load_scene(ROOT / "config/scenes/default.yaml", robot.lower, robot.upper)
    q0 = robot.full_q(default.start_arm)
    # A free goal cell far from the start, so the search does its full work.
    s_cell, g_cell = cmap.cell_of(q0), cmap.cell_of([-2.0, 1.5, -3.0])

    def from_map():
        free = cmap.free_method_1(cmap.occupancy(default))
        found = seeded_search(free, s_cell, g_cell)
        assert found.path is not None
        return found

    t_map = median_time(from_map, repeat=7)
    occ = cmap.occupancy(default)
    t_m1 = median_time(lambda: cmap.free_method_1(occ), repeat=5)
    cmap.free_method_2(occ)  # builds the transposed lists once
    t_m2 = median_time(lambda: cmap.free_method_2(occ), repeat=5)
    exact = PayloadChecker(robot, default)
    t0 = time.perf_counter()
    for idx in np.ndindex(*cmap.shape):
        exact.in_collision(cmap.centre_of(idx))
    t_exact = time.perf_counter() - t0
    rows = [
        Row("6", "build the 64x32x32 map (numpy, 2 cores)", build_t, "s", "report: hours on a Connection Machine", None,
            "< 60 s"),
        Row("6", "free C-space from the cached map + occupancy + seeded search, default scene", t_map * 1e3, "ms",
            "exact checker once per cell (65536 FCL queries)", t_exact * 1e3, ">= 20x, < 50 ms"),
        Row("6", "free C-space, method 1 (cells ask voxels)", t_m1 * 1e3, "ms", "method 2 (voxels mark cells)", t_m2 * 1e3,
            "which is faster"),
    ]
    free = np.ones((64, 32, 32), dtype=bool)
    free[20, :, :28] = False
    free[40, :, 4:] = False
    sd, wf = seeded_search(free, (0, 0, 0), (60, 30, 30)), wavefront(free, (0, 0, 0), (60, 30, 30))
    rows.append(Row("6", "64x32x32 grid with two walls: parallel steps, seeded (r=10, g=8)", float(sd.steps), "steps",
                    "plain wavefront", float(wf.steps), "report: almost r = 10x"))
    demo = run_demo()
    rows.append(Row("6", "fig. 5.4 two-link example: parallel steps, seeded", float(demo.seeded.steps), "steps",
                    "plain wavefront", float(demo.wavefront_steps), "report: ~4x"))
    # The wall and narrow scenes from the start pose to GOAL (the hand the same at both ends),
    # and the default scene from the start pose to the approach start of its plan (the
    # wrist and the fingers move too, as in every plan).
    from grasp_nodes.core.pipeline import plan_grasp

    plan = plan_grasp(robot, default, cmap, "block_a")
    assert plan.ok, plan.message
    cases = [(f"{name} scene", load_scene(ROOT / "tests" / "scenes" / f"{name}.yaml", robot.lower, robot.upper), None)
             for name in ("wall", "narrow")] + [("default scene to its plan's approach start", default, plan.approach[0])]
    for name, scene, goal in cases:
        checker = CollisionChecker(robot, scene)
        qs, qg = robot.full_q(scene.start_arm), (robot.full_q(GOAL) if goal is None else goal)
        # Like OMPL's SimpleSetup, the planner is set up once per scene (free C-space and
        # seed graph); each query then joins, searches, shortcuts and verifies.
        prepare = [ArmPlanner(robot, scene, cmap, checker).prepare_time for _ in range(3)]
        planner = ArmPlanner(robot, scene, cmap, checker)
        planner.plan(qs, qg)
        ours = []
        for _ in range(20):
            t0 = time.perf_counter()
            p = planner.plan(qs, qg)
            ours.append(time.perf_counter() - t0)
        ours_ms = statistics.median(ours) * 1e3
        our_len = float(np.linalg.norm(np.diff(p.q[:, :3], axis=0), axis=1).sum())
        times, lengths, verified = _rrtconnect(robot, scene, checker, qs, qg, 50)
        if not times and PayloadChecker(robot, scene).in_collision(qg[:3]):
            why = "; its goal is inside the payload sphere's margin"
        else:
            why = ""
        rrt = f"OMPL RRTConnect median first path on the payload model ({len(times)}/50 solved{why})"
        rows.append(Row("6", f"{name}: time to a verified 15-joint path, one query (ours, median of 20)", ours_ms, "ms",
                        rrt, statistics.median(times) * 1e3 if times else None, "faster than RRTConnect"))
        if times:
            rows.append(Row("6", f"{name}: the same query", ours_ms, "ms",
                            f"RRTConnect's first path lifted to 15 joints and verified the same way ({len(verified)}/50 "
                            "verified)", statistics.median(verified) * 1e3 if verified else None, "faster than RRTConnect"))
        rows.append(Row("6", f"{name}: setting the planner up once per scene (free C-space + seed graph)",
                        statistics.median(prepare) * 1e3, "ms", "none (RRTConnect builds nothing ahead)", None, ""))
        rows.append(Row("6", f"{name}: joint-space length of joints 1-3 (ours, shortcut grid path)", our_len, "rad",
                        "OMPL RRTConnect median (unsimplified)",
                        statistics.median(lengths) if lengths else None, "", higher_is_better=False))
    return rows
