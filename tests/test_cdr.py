"""The recorder's CDR writer against rclpy's serialiser and the rosbags library (two peers)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO

GOLDEN = sorted((REPO / "bags" / "golden").glob("*.mcap"))


def _rosbags_roundtrip(data: bytes, type_name: str) -> bytes:
    """``data`` read and written again by rosbags (which pads with zeros, as ours does)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from grasp_nodes.bag import message_definition

    store = get_typestore(Stores.ROS2_JAZZY)
    if type_name.startswith("grasp_msgs/"):
        defs = message_definition(type_name).split("=" * 80 + "\nMSG: ")
        types = get_types_from_msg(defs[0], type_name)
        for d in defs[1:]:
            name, text = d.split("\n", 1)
            types.update(get_types_from_msg(text, name))
        store.register(types)
    return bytes(store.serialize_cdr(store.deserialize_cdr(data, type_name), type_name))


def _padding_only(ours: bytes, theirs: bytes) -> bool:
    """Whether the two differ only where ours has a zero byte (Fast-CDR leaves its padding unset)."""
    a, b = np.frombuffer(ours, np.uint8), np.frombuffer(theirs, np.uint8)
    return len(a) == len(b) and bool(np.all((a == b) | (a == 0)))


def test_every_topic_of_a_plan_as_rclpy_writes_it():
    from rclpy.serialization import deserialize_message, serialize_message

    from grasp_nodes.cdr import serialize
    from grasp_nodes.replay import read_bag

    messages = read_bag(GOLDEN[0])
    assert {t.name for t, _, _ in messages} >= {"/grasp/result", "/grasp/arm_path", "/grasp/markers", "/grasp/approach"}
    for topic, _stamp, msg in messages:
        ours = serialize(msg)
        theirs = serialize_message(msg)
        assert _padding_only(ours, theirs), topic.name
        assert deserialize_message(ours, type(msg)) == msg, topic.name
        assert _rosbags_roundtrip(ours, topic.type) == ours, topic.name


@pytest.mark.parametrize("make", [
    lambda m: m.std_msgs.Char(data=65),
    lambda m: m.std_msgs.Byte(data=b"\x07"),
    lambda m: m.std_msgs.ByteMultiArray(data=[b"\x01", b"\x02", b"\xff"]),
    lambda m: m.std_msgs.Bool(data=True),
    lambda m: m.std_msgs.Empty(),
    lambda m: m.std_msgs.Int8MultiArray(data=[-1, 2, 3]),
    lambda m: m.std_msgs.UInt16MultiArray(data=[1, 2, 65535]),
    lambda m: m.std_msgs.Float32MultiArray(data=[1.5, -2.5]),
    lambda m: m.std_msgs.String(data=""),
    lambda m: m.std_msgs.String(data="Grüße"),
    lambda m: m.sensor_msgs.Image(height=2, width=3, encoding="rgb8", data=list(range(18))),
    lambda m: m.sensor_msgs.CameraInfo(d=[0.1, 0.2], distortion_model="plumb_bob", k=np.arange(9.0)),
    lambda m: m.geometry_msgs.PoseWithCovariance(covariance=np.arange(36.0)),
    lambda m: m.geometry_msgs.Point(x=1.0, y=-2.0, z=3.5),
    lambda m: m.builtin_interfaces.Time(sec=7, nanosec=9),
], ids=["char", "byte", "byte[]", "bool", "empty", "int8[]", "uint16[]", "float32[]", "empty string", "utf-8 string",
        "image", "camera info", "covariance", "point", "time"])
def test_field_kinds_as_rclpy_writes_them(make):
    import types

    import builtin_interfaces.msg
    import geometry_msgs.msg
    import sensor_msgs.msg
    import std_msgs.msg
    from rclpy.serialization import deserialize_message, serialize_message

    from grasp_nodes.cdr import serialize

    msg = make(types.SimpleNamespace(std_msgs=std_msgs.msg, sensor_msgs=sensor_msgs.msg, geometry_msgs=geometry_msgs.msg,
                                     builtin_interfaces=builtin_interfaces.msg))
    ours, theirs = serialize(msg), serialize_message(msg)
    assert _padding_only(ours, theirs)
    assert deserialize_message(ours, type(msg)) == msg


def test_recording_a_plan_does_not_load_rclpy(tmp_path):
    """The point of the writer: `grasp plan` records its bag without rclpy's extension."""
    import subprocess
    import sys

    # A process of its own: this one has imported rclpy (read_bag deserialises with it).
    script = tmp_path / "record.py"
    script.write_text(
        "import sys\n"
        "from grasp_nodes.bag import BagRecorder\n"
        "from grasp_nodes import interfaces as ifc\n"
        "from std_msgs.msg import String\n"
        "rec = BagRecorder(sys.argv[1])\n"
        "rec.write(ifc.ROBOT_DESCRIPTION, String(data='<robot/>'))\n"
        "rec.close()\n"
        "print('rclpy' in sys.modules)\n")
    out = subprocess.run([sys.executable, str(script), str(tmp_path / "one.mcap")], capture_output=True, text=True,
                         cwd=REPO, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
    from grasp_nodes.replay import read_bag

    [(topic, _stamp, msg)] = read_bag(tmp_path / "one.mcap")
    assert topic.name == "/robot_description" and msg.data == "<robot/>"
