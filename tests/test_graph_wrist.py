"""The wrist_feasibility node in its own process, fed by the contact_synthesizer node."""

from __future__ import annotations

import numpy as np
from conftest import grasp_cmd

from grasp_nodes import interfaces as ifc


def test_wrist_service_after_contacts(graph, robot):
    contacts_node = graph.start("contact_synthesizer")
    wrist_node = graph.start("wrist_feasibility")
    g = graph.client
    synth = g.client(ifc.SYNTHESIZE_CONTACTS, contacts_node)
    wrist = g.client(ifc.WRIST_FEASIBILITY, wrist_node)
    S = ifc.interface_class(ifc.SYNTHESIZE_CONTACTS.type)
    W = ifc.interface_class(ifc.WRIST_FEASIBILITY.type)
    cands = g.call(synth, S.Request(object_id="block_a"), timeout=30.0).candidates  # the first call imports
    assert cands
    answers = []
    for c in cands[:10]:
        ans = g.call(wrist, W.Request(object_id="block_a", candidate=c), timeout=30.0)
        answers.append(ans)
        if ans.error_code == 1:
            break
    ok = answers[-1]
    assert ok.error_code == 1, [a.message for a in answers]
    assert all(a.message for a in answers[:-1])  # each rejection says why
    q = np.array(ok.state.position)
    assert list(ok.state.name) == robot.joint_names and robot.within_limits(q)
    assert ok.fingertip_error < 1e-3
    latched = g.latest(ifc.WRIST_GRASP)
    assert latched is not None and np.allclose(latched.position, q)

    bad = g.call(wrist, W.Request(object_id="nope", candidate=cands[0]))
    assert bad.error_code == -4 and "nope" in bad.message
    broken = cands[0]
    broken.points = broken.points[:2]
    bad = g.call(wrist, W.Request(object_id="block_a", candidate=broken))
    assert bad.error_code == -4 and "three entries" in bad.message
    assert wrist_node.alive() and contacts_node.alive()


def test_cli_wrist_writes_json_and_png(tmp_path):
    import json

    out, png = tmp_path / "w.json", tmp_path / "w.png"
    result = grasp_cmd("wrist", "--json", str(out), "--png", str(png), timeout=120)
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    assert data["feasible"] and len(data["final_state"]) == 15 and data["joint_names"][0] == "joint_1"
    assert png.stat().st_size > 10000


def test_approach_service_after_wrist(graph, robot):
    """contact_synthesizer -> wrist_feasibility -> approach_planner, each its own process."""
    nodes = {n: graph.start(n) for n in ("contact_synthesizer", "wrist_feasibility", "approach_planner")}
    g = graph.client
    synth = g.client(ifc.SYNTHESIZE_CONTACTS, nodes["contact_synthesizer"])
    wrist = g.client(ifc.WRIST_FEASIBILITY, nodes["wrist_feasibility"])
    appr = g.client(ifc.PLAN_APPROACH, nodes["approach_planner"])
    S, W, A = (ifc.interface_class(s.type) for s in (ifc.SYNTHESIZE_CONTACTS, ifc.WRIST_FEASIBILITY, ifc.PLAN_APPROACH))
    for c in g.call(synth, S.Request(object_id="block_a")).candidates[:10]:
        ok = g.call(wrist, W.Request(object_id="block_a", candidate=c), timeout=30.0)
        if ok.error_code == 1:
            break
    assert ok.error_code == 1
    ans = g.call(appr, A.Request(object_id="block_a", final_state=ok.state, candidate=ok.candidate), timeout=30.0)
    assert ans.error_code == 1, ans.message
    Q = np.array([p.positions for p in ans.approach.points])
    assert np.allclose(Q[-1], ok.state.position) and len(ans.wrist_poses.poses) > 10
    latched = g.latest(ifc.LAST_APPROACH)
    assert latched is not None and len(latched.points) == len(ans.approach.points)
    bad = g.call(appr, A.Request(object_id="nope", final_state=ok.state, candidate=ok.candidate))
    assert bad.error_code == -4
    assert all(n.alive() for n in nodes.values())
