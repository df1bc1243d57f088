"""grasp_msgs/srv/CheckState called between two real processes over loopback."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO

from grasp_nodes.core.geometry import rot_x, transform

CALL_TIMEOUT = 10.0


@pytest.fixture
def world_process(ros_env):
    exe = Path(sys.executable).parent / "grasp"
    proc = subprocess.Popen([str(exe), "world"], env=ros_env, cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    yield proc
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def _call(node, client, request, executor):
    future = client.call_async(request)
    executor.spin_until_future_complete(future, timeout_sec=CALL_TIMEOUT)
    assert future.done(), "no answer within the timeout"
    return future.result()


def test_check_state_across_processes(world_process, ros_env, robot):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState

    from grasp_nodes import interfaces as ifc

    rclpy.init()
    try:
        node = rclpy.create_node("test_check_state_client")
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        client = ifc.client(node, ifc.CHECK_STATE)
        deadline = time.monotonic() + 30
        while not client.wait_for_service(timeout_sec=0.5):
            assert world_process.poll() is None, world_process.stdout.read()
            assert time.monotonic() < deadline, "world_model never offered /check_state"
        cls = ifc.interface_class(ifc.CHECK_STATE.type)

        def state(q, names=None):
            return JointState(name=list(names or robot.joint_names), position=[float(v) for v in q])

        start = robot.full_q(robot.arm_poses["qr"])
        ok = _call(node, client, cls.Request(state=state(start)), executor)
        assert ok.error_code == 1 and ok.valid and ok.within_limits and list(ok.links) == []

        # The wrist pushed down into the table top: contacts come back with points.
        down = robot.full_q(robot.arm_ik(transform(rot_x(np.pi), [0.6, -0.3, 0.375]))[0])
        hit = _call(node, client, cls.Request(state=state(down)), executor)
        assert hit.error_code == 1 and not hit.valid and "table" in list(hit.others)
        assert len(hit.points) == len(hit.links) == len(hit.depths) > 0

        # Bad requests get an error code, and the server keeps serving.
        bad = _call(node, client, cls.Request(state=state(start[:6], robot.joint_names[:6])), executor)
        assert bad.error_code == -4 and "lacks joints" in bad.message
        nan = start.copy()
        nan[3] = np.nan
        bad = _call(node, client, cls.Request(state=state(nan)), executor)
        assert bad.error_code == -4 and "non-finite" in bad.message
        bad = _call(node, client, cls.Request(state=state(start), target_id="no_such"), executor)
        assert bad.error_code == -4 and "no_such" in bad.message
        again = _call(node, client, cls.Request(state=state(start)), executor)
        assert again.valid

        # /robot_description is latched: a late subscriber still gets the URDF.
        got = []
        ifc.subscription(node, ifc.ROBOT_DESCRIPTION, lambda m: got.append(m.data))
        deadline = time.monotonic() + CALL_TIMEOUT
        while not got and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert got and got[0] == robot.urdf_text
        assert world_process.poll() is None
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
