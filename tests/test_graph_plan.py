"""The grasp graph in separate processes: /plan_grasp end to end, a dead stage, bad requests."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from conftest import start_graph
from test_plan_cli import _read_bag

from grasp_nodes import interfaces as ifc


def test_plan_grasp_through_the_graph(graph, robot, default_scene, tmp_path):
    procs, cli = start_graph(graph, tmp_path)
    g = graph.client
    R = ifc.interface_class(ifc.PLAN_GRASP.type)
    ans = g.call(cli, R.Request(object_id="block_a", time_budget=60.0), timeout=70.0)
    assert ans.error_code == 1, ans.message
    assert list(ans.stage_names) == ["contacts", "wrist", "approach", "path", "total"]
    arm = np.array([p.positions for p in ans.arm_path.points])
    appr = np.array([p.positions for p in ans.approach.points])
    assert np.allclose(arm[0], robot.full_q(default_scene.start_arm)) and np.allclose(arm[-1], appr[0])
    assert np.allclose(appr[-1], ans.final_state.position)
    msgs = _read_bag(Path(ans.bag_path))
    assert set(msgs) == {t.name for t in ifc.PLAN_TOPICS}
    assert np.allclose([p.positions for p in msgs["/grasp/arm_path"].points], arm)
    assert np.allclose(msgs["/grasp/final_state"].position, ans.final_state.position)
    result = g.latest(ifc.RESULT)
    assert result is not None and result.error_code == 1 and result.object_id == "block_a"
    bad = g.call(cli, R.Request(object_id="no_such_object"), timeout=10.0)
    assert bad.error_code == -4 and "no_such_object" in bad.message

    # A stage killed before the call: an error naming that stage within the budget.
    procs["approach_planner"].proc.kill()
    procs["approach_planner"].proc.wait(timeout=10)
    t0 = time.monotonic()
    ans = g.call(cli, R.Request(object_id="block_a", time_budget=8.0), timeout=20.0)
    assert time.monotonic() - t0 < 8.0 + 3.0
    assert ans.error_code != 1 and ans.stage == "approach" and "approach" in ans.message
    assert procs["grasp_planner"].alive()


def test_serve_and_call_then_ctrl_c(ros_env, tmp_path):
    import json
    import signal
    import subprocess
    import sys

    from conftest import REPO

    exe = Path(sys.executable).parent / "grasp"
    serve = subprocess.Popen([str(exe), "serve"], env=ros_env, cwd=REPO, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
    try:
        out = tmp_path / "call.json"
        call = subprocess.run([str(exe), "call", "--object", "block_a", "--json", str(out), "--wait", "60"],
                              env=ros_env, cwd=REPO, capture_output=True, text=True, timeout=150)
        assert call.returncode == 0, call.stdout + call.stderr
        data = json.loads(out.read_text())
        assert data["code"] == 1 and data["object"] == "block_a" and len(data["final_state"]) == 15
        assert data["contacts"]["fingers"] == ["left", "right", "thumb"] and len(data["contacts"]["points"]) == 3
        assert np.allclose(data["arm_path"][-1], data["approach"][0])
    finally:
        serve.send_signal(signal.SIGINT)
        text, _ = serve.communicate(timeout=30)
    assert serve.returncode == 0 and "graph stopped" in text
    pids = [int(p) for p in __import__("re").findall(r"\(pid (\d+)\)", text)]
    assert pids
    for pid in pids:  # every node process is gone
        assert not Path(f"/proc/{pid}").exists() or "zombie" in Path(f"/proc/{pid}/status").read_text().lower()


def test_serve_single_process(ros_env):
    import signal
    import subprocess
    import sys

    from conftest import REPO, GraphClient, NodeProcess

    exe = Path(sys.executable).parent / "grasp"
    serve = subprocess.Popen([str(exe), "serve", "--single-process"], env=ros_env, cwd=REPO, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
    client = GraphClient("single_process_client")
    try:
        holder = NodeProcess.__new__(NodeProcess)
        holder.proc = serve
        cli = client.client(ifc.PLAN_GRASP, holder, timeout=90.0)
        R = ifc.interface_class(ifc.PLAN_GRASP.type)
        ans = client.call(cli, R.Request(object_id="block_a", time_budget=60.0), timeout=70.0)
        assert ans.error_code == 1, ans.message
    finally:
        client.close()
        serve.send_signal(signal.SIGINT)
        serve.communicate(timeout=30)
    assert serve.returncode == 0
