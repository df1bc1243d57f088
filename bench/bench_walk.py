"""The candidate walk (issue 13) on scenes built for it (bench/walk_scenes.py).

Ours: the one walk over candidates and their realisations, best first.  Reference in the
same run: the report's walk, one placement per candidate for the first 24 candidates (what
the planner did before).  Every plan is checked by code that shares nothing with the
planner (tests/independent.py: HiGHS for equilibrium, yourdfpy FK and sampled link
surfaces against the objects' face planes).
"""

from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import Row

ROOT = Path(__file__).resolve().parents[1]


def report_walk(robot, scene, cmap, checker, arm_planner, target, budget=30.0):
    """The reference: the report's one placement per ranked candidate (first 24), walked
    through wrist, approach and path; (ok, final_state, approach, arm_path, candidate)."""
    from grasp_nodes.core.approach import plan_approach
    from grasp_nodes.core.feasibility import feasible_grasp
    from grasp_nodes.core.stability import synthesize
    from grasp_nodes.core.types import Rejection

    t0 = time.monotonic()
    for cand in synthesize(scene, target, robot.fingertip_radius).candidates[:24]:
        if time.monotonic() - t0 > budget:
            break
        g = feasible_grasp(robot, scene, checker, target, cand)
        if isinstance(g, Rejection):
            continue
        a = plan_approach(robot, scene, checker, target, g.q, g.candidate)
        if isinstance(a, Rejection):
            continue
        try:
            arm_planner.plan(robot.full_q(scene.start_arm), a.q[0])
        except Exception:
            continue
        return True
    return False


def verify(robot, scene, urdf, target, result, rng) -> list[str]:
    """Independent checks of one plan (convex objects): equilibrium by HiGHS at 0.9 mu,
    contacts on the target's surface, no sampled link point inside any object along the
    arm path, the approach and at the grasp, joint limits."""
    sys.path.insert(0, str(ROOT / "tests"))
    from independent import densify, equilibrium_by_linprog, robot_points

    fails = []
    c = result.candidate
    if not equilibrium_by_linprog(c.points, c.normals, scene.friction, margin=0.9):
        fails.append("no equilibrium at 0.9 mu (HiGHS)")
    solid = scene.object(target).solid
    off = np.abs((c.points @ solid.normals.T - solid.offsets).max(axis=1))
    if off.max() > 1e-4:
        fails.append(f"a contact lies {off.max() * 1000:.2f} mm off the target's surface")
    names = list(urdf.actuated_joint_names)
    lims = np.array([[urdf.joint_map[n].limit.lower, urdf.joint_map[n].limit.upper] for n in names])
    configs = np.vstack([densify(result.arm_path), densify(result.approach), result.final_state[None]])
    if np.any(configs < lims[:, 0] - 1e-9) or np.any(configs > lims[:, 1] + 1e-9):
        fails.append("a configuration outside the URDF's joint limits")
    T = scene.T_world_base
    tips = {f"{f}_fingertip" for f in ("left", "right", "thumb")}
    for q in configs[:: max(1, len(configs) // 300)]:
        pts, links = robot_points(urdf, dict(zip(names, q)), rng)
        W = pts @ T[:3, :3].T + T[:3, 3]
        links = np.array(links)
        for o in scene.objects:
            inside = np.all(W @ o.solid.normals.T - o.solid.offsets < -1e-3, axis=1)
            if o.id == target:
                inside &= ~np.isin(links, list(tips))
            if inside.any():
                fails.append(f"{links[inside][0]} inside '{o.id}'")
                return fails
    return fails


def run() -> list[Row]:
    rows = _run_seed(20261215, "")
    rows += _run_seed(7, "held-out seed 7: ")
    cold, cold_parse, plan_s = _cold_cli()
    rows.append(Row("13", f"cold `grasp plan` on the default scene, wall, best of 3 (the plan itself {plan_s:.2f} s)", cold,
                    "s", "robot model parsed, not cached", cold_parse, "< 1 s"))
    return rows


def _run_seed(seed: int, prefix: str) -> list[Row]:
    import yourdfpy

    from bench.walk_scenes import write_scenes
    from grasp_nodes.core.collision import CollisionChecker
    from grasp_nodes.core.cspace.planner import ArmPlanner
    from grasp_nodes.core.cspace.puma_map import load_or_build
    from grasp_nodes.core.pipeline import plan_grasp
    from grasp_nodes.core.robot import RobotModel
    from grasp_nodes.core.world import load_scene

    robot = RobotModel()
    urdf = yourdfpy.URDF.load(str(robot.urdf_path))
    cmap = load_or_build(robot, ROOT / "build" / "cache")
    rng = np.random.default_rng(13)
    ours, ref, failed_checks, far_times, far_named = [], [], [], [], []
    verified = ref_ok = reachable = 0
    with tempfile.TemporaryDirectory() as tmp:
        for ws in write_scenes(Path(tmp), seed):
            scene = load_scene(ws.path, robot.lower, robot.upper)
            checker = CollisionChecker(robot, scene)
            arm_planner = ArmPlanner(robot, scene, cmap, checker)
            t0 = time.perf_counter()
            result = plan_grasp(robot, scene, cmap, "target", checker=checker, arm_planner=arm_planner)
            dt = time.perf_counter() - t0
            print(f"  {ws.name:10s} {ws.kind:20s} {'plan' if result.ok else 'no plan'} in {dt:.2f} s "
                  f"({result.tried} ways reached the wrist stage): {result.message[:90]}", file=sys.stderr, flush=True)
            if not ws.reachable:
                far_times.append(dt)
                far_named.append(not result.ok and bool(result.stage) and bool(result.message))
                continue
            reachable += 1
            ours.append(dt)
            if result.ok:
                fails = verify(robot, scene, urdf, "target", result, rng)
                verified += not fails
                failed_checks += [f"{ws.name}: {f}" for f in fails]
            t0 = time.perf_counter()
            ref_ok += report_walk(robot, scene, cmap, checker, arm_planner, "target")
            ref.append(time.perf_counter() - t0)
    for f in failed_checks:
        print(f"  CHECK FAILED {f}", file=sys.stderr)
    return [
        Row("13", f"{prefix}walk scenes with a verified plan (of {reachable} reachable)", verified, "scenes",
            "report's walk (1 placement x 24 candidates)", ref_ok, "every reachable scene", higher_is_better=True),
        Row("13", f"{prefix}plan time on the walk scenes, median", statistics.median(ours), "s",
            "report's walk", statistics.median(ref), "< 0.5 s"),
        Row("13", f"{prefix}plan time on the walk scenes, worst", max(ours), "s", "report's walk", max(ref), "< 2 s"),
        Row("13", f"{prefix}out of reach: slowest 'no plan' ({sum(far_named)} of {len(far_times)} name stage and reason)",
            max(far_times), "s", "target", 2.0, "< 2 s"),
    ]


def _cold_cli() -> tuple[float, float, float]:
    """Best-of-3 wall time (s) of a cold `grasp plan` with the map and the robot model cached,
    the same with the robot model's pickle moved aside (parsed by yourdfpy), and the plan's
    own total time."""
    import re
    import subprocess

    exe = Path(sys.executable).parent / "grasp"
    cache = ROOT / "build" / "cache"
    # As a user runs it: Python keeps the compiled bytecode (the first run writes it).  With
    # PYTHONDONTWRITEBYTECODE set, as on these machines, every run compiled the package's
    # modules again (0.1-0.2 s).
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}

    def once() -> tuple[float, float]:
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            out = subprocess.run([str(exe), "plan", "--bag", str(Path(d) / "p.mcap")], capture_output=True, text=True,
                                 cwd=ROOT, check=True, env=env)
            wall = time.perf_counter() - t0
        return wall, float(re.search(r"total (\d+) ms", out.stdout).group(1)) / 1000

    once()  # the cache is written by the first run
    cached = [once() for _ in range(3)]
    parsed = []
    for _ in range(3):
        pickles = list(cache.glob("robot_*.pickle"))
        for p in pickles:
            p.rename(p.with_suffix(".aside"))
        try:
            parsed.append(once())
        finally:
            for p in cache.glob("robot_*.pickle"):
                p.unlink()
            for p in cache.glob("robot_*.aside"):
                p.rename(p.with_suffix(".pickle"))
    best = min(cached)
    return best[0], min(parsed)[0], best[1]
