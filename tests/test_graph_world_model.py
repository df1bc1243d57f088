"""grasp_msgs/srv/CheckState called between two real processes over loopback."""

from __future__ import annotations

import numpy as np

from grasp_nodes import interfaces as ifc
from grasp_nodes.core.geometry import rot_x, transform


def test_check_state_across_processes(graph, robot):
    from sensor_msgs.msg import JointState

    world = graph.start("world_model")
    g = graph.client
    client = g.client(ifc.CHECK_STATE, world)
    cls = ifc.interface_class(ifc.CHECK_STATE.type)

    def state(q, names=None):
        return JointState(name=list(names or robot.joint_names), position=[float(v) for v in q])

    start = robot.full_q(robot.arm_poses["qr"])
    ok = g.call(client, cls.Request(state=state(start)))
    assert ok.error_code == 1 and ok.valid and ok.within_limits and list(ok.links) == []

    # The wrist pushed down into the table top: contacts come back with points.
    down = robot.full_q(robot.arm_ik(transform(rot_x(np.pi), [0.6, -0.3, 0.375]))[0])
    hit = g.call(client, cls.Request(state=state(down)))
    assert hit.error_code == 1 and not hit.valid and "table" in list(hit.others)
    assert len(hit.points) == len(hit.links) == len(hit.depths) > 0

    # Bad requests get an error code, and the server keeps serving.
    bad = g.call(client, cls.Request(state=state(start[:6], robot.joint_names[:6])))
    assert bad.error_code == -4 and "lacks joints" in bad.message
    nan = start.copy()
    nan[3] = np.nan
    bad = g.call(client, cls.Request(state=state(nan)))
    assert bad.error_code == -4 and "non-finite" in bad.message
    bad = g.call(client, cls.Request(state=state(start), target_id="no_such"))
    assert bad.error_code == -4 and "no_such" in bad.message
    assert g.call(client, cls.Request(state=state(start))).valid

    # /robot_description is latched: a late subscriber still gets the URDF.
    msg = g.latest(ifc.ROBOT_DESCRIPTION)
    assert msg is not None and msg.data == robot.urdf_text
    assert world.alive()
