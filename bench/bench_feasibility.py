"""Wrist feasibility figures (issue 4): one iteration of eq. 3.12 with collision detection, the
whole stage on the default scene, and iterations and fingertip drift per stiffness (fig. 3.7)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bench.common import Row, median_time

FIG_3_5 = Path(__file__).resolve().parents[1] / "tests" / "scenes" / "fig_3_5.yaml"


def run() -> list[Row]:
    from grasp_nodes.core.collision import CollisionChecker
    from grasp_nodes.core.feasibility import PushConfig, push_out, wrist_stage
    from grasp_nodes.core.feasibility.ideal import HandGeometry, ik_for_palm, starting_palm_pose, uncrossed
    from grasp_nodes.core.feasibility.pushout import fingertip_centres, step
    from grasp_nodes.core.files import DEFAULT_SCENE
    from grasp_nodes.core.robot import RobotModel
    from grasp_nodes.core.stability import synthesize
    from grasp_nodes.core.world import load_scene

    robot = RobotModel()
    scene = load_scene(FIG_3_5, robot.lower, robot.upper)
    checker = CollisionChecker(robot, scene)
    t = scene.object("target").solid
    py, my = (int(np.argmax(t.normals @ v)) for v in ([0, 1, 0], [0, -1, 0]))
    cands = synthesize(scene, "target", robot.fingertip_radius, faces=(py, py, my)).candidates
    cand = uncrossed(next(c for c in cands if c.approach_from @ [-1, 0, 0] > 0.99), HandGeometry.of(robot))
    T0, _ = starting_palm_pose(cand, HandGeometry.of(robot))
    q0, _ = ik_for_palm(robot, scene.T_world_base, T0, cand.centres, robot.full_q(scene.start_arm))
    per_iter = median_time(lambda: step(robot, checker, q0, cand.centres, "target", PushConfig()), repeat=7, number=20)

    default = load_scene(DEFAULT_SCENE, robot.lower, robot.upper)
    dcands = synthesize(default, "block_a", robot.fingertip_radius).candidates
    dchecker = CollisionChecker(robot, default)
    stage_t = median_time(lambda: wrist_stage(robot, default, "block_a", dcands, checker=dchecker), repeat=5)

    rows = [
        Row("4", "one iteration of eq. 3.12 incl. collision detection (fig. 3.5 scene)", per_iter * 1e3, "ms",
            "report: Symbolics 3650", 10_000.0, "< 10 ms"),
        Row("4", "whole wrist stage, default scene (block_a, given its candidates)", stage_t * 1e3, "ms", "target", 300.0,
            "< 300 ms"),
    ]
    for k in (2.5, 5.0, 10.0, 20.0):
        q1, _, _ = step(robot, checker, q0, cand.centres, "target", PushConfig(stiffness=k, max_step=10.0))
        drift = float(np.linalg.norm(fingertip_centres(robot, scene.T_world_base, robot.fk(q1)) - cand.centres))
        res = push_out(robot, checker, q0, cand.centres, "target", PushConfig(stiffness=k, max_iterations=400))
        rows.append(Row("4", f"stiffness {k:g}: fingertip drift after one step ({res.iterations} iterations to free, "
                        f"{'free' if res.free else 'not free'})", drift * 1e3, "mm", "", None, "falls as 1/K^2"))
    return rows
