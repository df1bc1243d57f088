"""`grasp plan`: the JSON contract, the bag read back by the independent rosbags reader, exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from conftest import REPO, SCENE_HEAD, grasp_cmd, write_scene

KEYS = {"scene", "object", "code", "message", "stage", "timings", "friction", "fingertip_radius", "joint_names",
        "contacts", "final_state", "approach", "arm_path", "rejections"}


def _read_bag(path: Path) -> dict:
    from rosbags.highlevel import AnyReader

    out = {}
    with AnyReader([path]) as reader:
        for con, _t, raw in reader.messages():
            out[con.topic] = reader.deserialize(raw, con.msgtype)
    return out


def test_plan_default_scene_json_and_bag(tmp_path, robot, default_scene):
    bag, js, png = tmp_path / "plan.mcap", tmp_path / "plan.json", tmp_path / "plan.png"
    result = grasp_cmd("plan", "--bag", str(bag), "--json", str(js), "--png", str(png), timeout=300)
    assert result.returncode == 0, result.stderr
    data = json.loads(js.read_text())
    assert set(data) == KEYS
    assert data["scene"] == "default" and data["object"] == "block_a" and data["code"] == 1 and data["stage"] == ""
    assert set(data["timings"]) == {"contacts", "wrist", "approach", "path", "total"}
    assert data["joint_names"] == robot.joint_names and data["fingertip_radius"] == robot.fingertip_radius
    c = data["contacts"]
    assert c["fingers"] == ["left", "right", "thumb"] and len(c["points"]) == 3 and len(c["faces"]) == 3
    assert np.allclose(np.linalg.norm(c["normals"], axis=1), 1)
    start = robot.full_q(default_scene.start_arm)
    arm, appr, final = np.array(data["arm_path"]), np.array(data["approach"]), np.array(data["final_state"])
    assert arm.shape[1] == appr.shape[1] == final.shape[0] == 15
    assert np.allclose(arm[0], start) and np.allclose(arm[-1], appr[0]) and np.allclose(appr[-1], final)
    # The fingertip centres of the final state sit on the grown contact points (surface + r n).
    tips = np.array([robot.link_pose(final, f"{f}_fingertip")[:3, 3] for f in ("left", "right", "thumb")])
    grown = np.array(c["points"]) - robot.fingertip_radius * np.array(c["normals"])
    assert np.abs(tips - grown).max() < 1e-3
    msgs = _read_bag(bag)
    assert set(msgs) == {"/grasp/contacts", "/grasp/final_state", "/grasp/approach", "/grasp/arm_path", "/grasp/result",
                         "/grasp/markers", "/robot_description"}
    assert np.allclose([p.positions for p in msgs["/grasp/arm_path"].points], arm, atol=1e-9)
    assert np.allclose([p.positions for p in msgs["/grasp/approach"].points], appr, atol=1e-9)
    assert np.allclose(msgs["/grasp/final_state"].position, final, atol=1e-9)
    poses = msgs["/grasp/contacts"].poses
    assert np.allclose([[p.position.x, p.position.y, p.position.z] for p in poses], c["points"], atol=1e-9)
    assert msgs["/grasp/result"].error_code == 1 and list(msgs["/grasp/result"].contacts.faces) == c["faces"]
    assert png.stat().st_size > 10000
    assert not list(tmp_path.glob(".*partial"))  # the bag was renamed into place


def test_no_plan_exits_1_with_bag_and_reason(tmp_path):
    scene = write_scene(tmp_path, SCENE_HEAD + """  - id: far
    shape: box
    size: [0.04, 0.04, 0.05]
    pose: {xyz: [2.0, 0, 0.5], rpy: [0, 0, 0]}
""")
    bag, js = tmp_path / "none.mcap", tmp_path / "none.json"
    result = grasp_cmd("plan", "--scene", str(scene), "--bag", str(bag), "--json", str(js), timeout=300)
    assert result.returncode == 1, result.stderr
    data = json.loads(js.read_text())
    assert data["code"] != 1 and data["message"] and data["rejections"] and data["arm_path"] == []
    assert all(r["reason"] for r in data["rejections"])
    msgs = _read_bag(bag)
    assert msgs["/grasp/result"].error_code == data["code"] and "/grasp/arm_path" not in msgs


def test_bad_input_exits_2():
    r = grasp_cmd("plan", "--object", "nope")
    assert r.returncode == 2 and "no object 'nope'" in r.stderr and "Traceback" not in r.stderr
    r = grasp_cmd("plan", "--faces", "1,2")
    assert r.returncode == 2
    r = grasp_cmd("plan", "--scene", str(REPO / "missing.yaml"))
    assert r.returncode == 2 and "not found" in r.stderr


def test_same_request_same_plan(tmp_path):
    """Determinism: two runs give the same JSON apart from timings."""
    runs = []
    for k in range(2):
        js = tmp_path / f"p{k}.json"
        r = grasp_cmd("plan", "--bag", str(tmp_path / f"p{k}.mcap"), "--json", str(js), timeout=300)
        assert r.returncode == 0, r.stderr
        data = json.loads(js.read_text())
        data.pop("timings")
        runs.append(data)
    assert runs[0] == runs[1]
