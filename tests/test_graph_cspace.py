"""The cspace_planner lifecycle node in its own process, and `grasp path`."""

from __future__ import annotations

import numpy as np
from conftest import REPO, grasp_cmd

from grasp_nodes import interfaces as ifc
from grasp_nodes.convert import joint_state_from_q


def test_plan_arm_path_service(graph, robot):
    node = graph.start("cspace_planner", "--scene", str(REPO / "tests" / "scenes" / "wall.yaml"))
    g = graph.client
    cli = g.client(ifc.PLAN_ARM_PATH, node, timeout=90.0)  # configure may build the map on a clean machine
    P = ifc.interface_class(ifc.PLAN_ARM_PATH.type)
    q0 = robot.full_q([-1.0, 0.4, -2.6, 0, 0, 0])
    q1 = robot.full_q([1.0, 0.4, -2.6, 0, 0, 0])
    ans = g.call(cli, P.Request(start=joint_state_from_q(q0, robot.joint_names),
                                goal=joint_state_from_q(q1, robot.joint_names)), timeout=30.0)
    assert ans.error_code == 1, ans.message
    Q = np.array([p.positions for p in ans.path.points])
    assert np.allclose(Q[0], q0) and np.allclose(Q[-1], q1) and list(ans.path.joint_names) == robot.joint_names
    times = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in ans.path.points]
    assert all(b >= a for a, b in zip(times, times[1:]))
    latched = g.latest(ifc.CSPACE_PATH)
    assert latched is not None and len(latched.points) == len(ans.path.points)
    bad_goal = q1.copy()
    bad_goal[4] = 3.0  # past joint 5's limit
    ans = g.call(cli, P.Request(start=joint_state_from_q(q0, robot.joint_names),
                                goal=joint_state_from_q(bad_goal, robot.joint_names)))
    assert ans.error_code != 1 and ans.failure == "unreachable"
    ans = g.call(cli, P.Request(start=joint_state_from_q(q0[:6], robot.joint_names[:6]),
                                goal=joint_state_from_q(q1, robot.joint_names)))
    assert ans.error_code == -4 and "lacks joints" in ans.message
    assert node.alive()


def test_cli_path(tmp_path):
    png = tmp_path / "p.png"
    result = grasp_cmd("path", "--scene", "tests/scenes/wall.yaml", "--goal", "1.0,0.4,-2.6,0,0,0", "--png", str(png),
                       timeout=180)
    assert result.returncode == 0, result.stderr
    assert "seeded" in result.stdout and png.stat().st_size > 10000
    result = grasp_cmd("path", "--goal", "1,2")
    assert result.returncode == 2 and "--goal" in result.stderr
