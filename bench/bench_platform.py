"""Platform figures (issue 2): forward kinematics against yourdfpy, and one collision query."""

from __future__ import annotations

import numpy as np

from bench.common import Row, median_time


def run() -> list[Row]:
    import yourdfpy

    from grasp_nodes.core.collision import CollisionChecker
    from grasp_nodes.core.files import DEFAULT_SCENE
    from grasp_nodes.core.robot import RobotModel
    from grasp_nodes.core.world import load_scene

    robot = RobotModel()
    rng = np.random.default_rng(7)
    Q = rng.uniform(robot.lower, robot.upper, (1000, 15))
    ref = yourdfpy.URDF.load(str(robot.urdf_path))

    def yourdfpy_fk_all_links(q):
        ref.update_cfg(q)
        return [ref.get_transform(link, "base_link") for link in robot.link_names]

    # Same configurations for both: the first 200 of the batch for yourdfpy (it is slow).
    peer = median_time(lambda: [yourdfpy_fk_all_links(q) for q in Q[:200]], repeat=3) / 200
    single = median_time(lambda: [robot.fk(q) for q in Q[:200]], repeat=5) / 200
    batch = median_time(lambda: robot.fk_batch(Q), repeat=7) / len(Q)

    scene = load_scene(DEFAULT_SCENE, robot.lower, robot.upper)
    checker = CollisionChecker(robot, scene)
    q0 = robot.full_q(scene.start_arm)
    yes_no = median_time(lambda: checker.in_collision(q0), repeat=7, number=200)
    full = median_time(lambda: checker.contacts(q0), repeat=7, number=200)
    near = robot.full_q(robot.arm_ik(np.array([[1, 0, 0, 0.6], [0, -1, 0, 0.05], [0, 0, -1, 0.6], [0, 0, 0, 1.0]]))[0])
    near_q = median_time(lambda: checker.in_collision(near), repeat=7, number=200)
    return [
        Row("2", f"FK of all {len(robot.link_names)} links, one configuration", single * 1e6, "us",
            "yourdfpy update_cfg + get_transform", peer * 1e6, ">= 20x"),
        Row("2", "FK of all links, per configuration in a batch of 1000", batch * 1e6, "us",
            "yourdfpy update_cfg + get_transform", peer * 1e6, ">= 20x"),
        Row("2", "collision yes/no, robot at start vs default scene", yes_no * 1e6, "us", "target", 100.0, "< 100 us"),
        Row("2", "collision yes/no, hand 10 cm over the table", near_q * 1e6, "us", "target", 100.0, "< 100 us"),
        Row("2", "collision contacts (all pairs), robot at start", full * 1e6, "us", "target", 100.0, "< 100 us"),
    ]
