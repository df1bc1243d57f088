"""The contact_synthesizer node in its own process, and the `grasp contacts` command."""

from __future__ import annotations

import json

import numpy as np
from conftest import grasp_cmd

from grasp_nodes import interfaces as ifc
from grasp_nodes.core.geometry import matrix_from_quat_xyzw
from grasp_nodes.core.stability import synthesize


def test_synthesize_service_and_latched_contacts(graph, robot, default_scene):
    node = graph.start("contact_synthesizer")
    g = graph.client
    client = g.client(ifc.SYNTHESIZE_CONTACTS, node)
    cls = ifc.interface_class(ifc.SYNTHESIZE_CONTACTS.type)
    ans = g.call(client, cls.Request(object_id="block_a", max_candidates=5))
    assert ans.error_code == 1 and len(ans.candidates) == 5
    local = synthesize(default_scene, "block_a", robot.fingertip_radius)
    best = ans.candidates[0]
    assert list(best.faces) == list(local.candidates[0].faces)
    assert np.allclose([[p.x, p.y, p.z] for p in best.points], local.candidates[0].points, atol=1e-9)

    poses = g.latest(ifc.CONTACTS)
    assert poses is not None and poses.header.frame_id == "world" and len(poses.poses) == 3
    for pose, p, n in zip(poses.poses, local.candidates[0].points, local.candidates[0].normals):
        q = pose.orientation
        z = matrix_from_quat_xyzw([q.x, q.y, q.z, q.w])[:, 2]
        assert np.allclose([pose.position.x, pose.position.y, pose.position.z], p, atol=1e-9)
        assert np.allclose(z, n, atol=1e-9)  # z axis = inward normal

    bad = g.call(client, cls.Request(object_id="nope"))
    assert bad.error_code == -4 and "nope" in bad.message
    bad = g.call(client, cls.Request(object_id="block_a", faces=[0, 1, 99]))
    assert bad.error_code == -4 and "out of range" in bad.message
    again = g.call(client, cls.Request(object_id="wedge", max_candidates=2))
    assert again.error_code == 1 and len(again.candidates) == 2
    assert node.alive()


def test_cli_contacts_writes_json_and_png(tmp_path):
    out, png = tmp_path / "c.json", tmp_path / "c.png"
    result = grasp_cmd("contacts", "--object", "block_a", "--json", str(out), "--png", str(png))
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    assert data["object"] == "block_a" and data["candidates"]
    c = data["candidates"][0]
    assert c["fingers"] == ["left", "right", "thumb"] and len(c["points"]) == 3
    assert png.stat().st_size > 10000
    assert "faces L,R,T" in result.stdout


def test_cli_contacts_bad_input():
    result = grasp_cmd("contacts", "--object", "block_a", "--faces", "1,2")
    assert result.returncode == 2 and "three face indices" in result.stderr
    result = grasp_cmd("contacts", "--object", "nope")
    assert result.returncode == 2 and "no object 'nope'" in result.stderr and "Traceback" not in result.stderr


def test_a_candidate_crosses_the_graph_bit_for_bit(robot):
    """A candidate through grasp_msgs/ContactCandidate and back keeps every number the wrist
    stage reads exactly: dividing a unit plane normal by its norm again moved its last bits
    (1e-16), which eq. 3.12's contacts amplified into a different push (6.3 against 7.3 mm
    deep after 20 iterations on tests/scenes/walk_graph.yaml), so the graph and one process
    disagreed.  A vector that is not unit is still made so."""
    from conftest import REPO

    from grasp_nodes.convert import candidate_from_msg, candidate_msg
    from grasp_nodes.core.world import load_scene

    scene = load_scene(REPO / "tests" / "scenes" / "walk_graph.yaml", robot.lower, robot.upper)
    for c in synthesize(scene, "prism", robot.fingertip_radius).candidates[:6]:
        back = candidate_from_msg(candidate_msg(c), "prism")
        for name in ("plane_normal", "approach_from", "points", "centres", "normals", "regions", "leeway_axis"):
            assert np.array_equal(getattr(c, name), getattr(back, name)), name
        assert back.plane_offset == c.plane_offset and back.leeway == c.leeway
    m = candidate_msg(c)
    m.plane_normal.x, m.plane_normal.y, m.plane_normal.z = 0.0, 0.0, 2.0
    assert np.array_equal(candidate_from_msg(m, "prism").plane_normal, [0.0, 0.0, 1.0])


def test_cli_contacts_lists_every_patch_in_wrapped_lines(tmp_path):
    """`grasp contacts` counts the patches and lists each one, wrapped: block_a is a box
    resting on the table, so of its 6 faces the one on the table is the one no fingertip
    can reach; a bumpy sphere's hundreds of patches come on lines of at most 100
    characters, one entry per patch.  Beyond 500 patches only those the search reached have
    their reachable part worked out ('?' and null in the JSON for the rest, which on a scan
    would take minutes); --all-patches works out every one, the same where both have it."""
    import trimesh
    from conftest import TABLE_SCENE, write_scene

    result = grasp_cmd("contacts", "--object", "block_a")
    assert result.returncode == 0, result.stderr
    assert "contact patches: 6 (6 on faces, 0 on rims; 5 reachable by a fingertip, 0 sealed off)" in result.stdout
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    sphere.vertices += np.random.default_rng(3).normal(scale=0.0005, size=sphere.vertices.shape)
    sphere.export(str(tmp_path / "ball.stl"))
    scene = write_scene(tmp_path, TABLE_SCENE + """  - id: ball
    shape: mesh
    file: ball.stl
    pose: {xyz: [0.6, 0.0, 0.4305], rpy: [0, 0, 0]}
""")

    def listing(*extra):
        out = tmp_path / "c.json"
        result = grasp_cmd("contacts", "--scene", str(scene), "--object", "ball", "--json", str(out), *extra, timeout=300)
        assert result.returncode == 0, result.stderr
        lines = result.stdout.splitlines()
        head = next(k for k, line in enumerate(lines) if line.startswith("contact patches within 10 degrees: "))
        entries = []
        for line in lines[head + 2:]:
            if not line.startswith("  ") or ":" not in line:
                break
            assert len(line) <= 100
            entries += line.split()
        return lines[head], entries, json.loads(out.read_text())["faces"]

    head, some, faces = listing()
    total = int(head.split(": ")[1].split()[0])
    assert total > 500 and [int(e.split(":")[0]) for e in some] == list(range(total))
    unknown = [e for e in some if e.split(":")[1].startswith("?")]
    assert 0 < len(unknown) < total and f"worked out for the {total - len(unknown)} the search reached" in head
    assert [f["index"] for f in faces if f["exposed_area"] is None] == [int(e.split(":")[0]) for e in unknown]
    head_all, every, faces_all = listing("--all-patches")
    assert not [e for e in every if "?" in e] and all(f["exposed_area"] is not None for f in faces_all)
    assert all(a == b for a, b in zip(some, every) if "?" not in a)
    assert all(f["exposed_area"] == g["exposed_area"] for f, g in zip(faces, faces_all) if f["exposed_area"] is not None)
