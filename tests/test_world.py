"""Scene loading: valid scenes of every shape, and each bad input refused with one clear message."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import grasp_cmd, write_scene

from grasp_nodes.core.errors import SceneError
from grasp_nodes.core.polyhedron import Polyhedron
from grasp_nodes.core.world import load_scene

BASE = """
name: t
friction: 0.5
robot:
  base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
  start: [0, 1.5708, -1.5708, 0, 0, 0]
objects:
"""
BOX = """  - id: table
    shape: box
    size: [0.8, 1.2, 0.05]
    pose: {xyz: [0.7, 0, 0.375], rpy: [0, 0, 0]}
"""
WEDGE = """  - id: wedge
    shape: polyhedron
    vertices: [[0, 0, 0], [0.06, 0, 0], [0, 0, 0.04], [0, 0.05, 0], [0.06, 0.05, 0], [0, 0.05, 0.04]]
    faces: [[0, 1, 2], [3, 5, 4], [0, 3, 4, 1], [1, 4, 5, 2], [0, 2, 5, 3]]
    pose: {xyz: [0.6, 0, 0.4], rpy: [0, 0, 0]}
"""


def _ell_prism_triangles():
    """An L-shaped prism (non-convex solid with two non-convex faces) as 12 + 16 triangles."""
    outline = [(0, 0), (0.06, 0), (0.06, 0.02), (0.02, 0.02), (0.02, 0.06), (0, 0.06)]
    n = len(outline)
    V = [(x, y, 0.0) for x, y in outline] + [(x, y, 0.03) for x, y in outline]
    tris = []
    # Bottom (normal -z) and top (+z) fanned from the reflex corner 3, which sees every vertex.
    for a in range(n):
        b = (a + 1) % n
        if 3 in (a, b):
            continue
        tris.append((3, b, a))
        tris.append((n + 3, n + a, n + b))
    for a in range(n):
        b = (a + 1) % n
        tris.append((a, b, n + b))
        tris.append((a, n + b, n + a))
    return np.array(V), np.array(tris)


def _write_stl(path, V, tris):
    import trimesh

    trimesh.Trimesh(V, tris, process=False).export(str(path))


def test_default_scene_loads(default_scene):
    assert default_scene.name == "default"
    assert default_scene.friction == 0.5
    assert {"table", "block_a"} <= set(default_scene.object_ids)
    for o in default_scene.objects:
        assert o.solid.volume() > 0
        n = o.solid.normals
        assert np.allclose(np.linalg.norm(n, axis=1), 1)


def test_box_and_polyhedron_faces_and_outward_normals(tmp_path, robot):
    scene = load_scene(write_scene(tmp_path, BASE + BOX + WEDGE), robot.lower, robot.upper)
    table, wedge = scene.object("table"), scene.object("wedge")
    assert math.isclose(table.solid.volume(), 0.8 * 1.2 * 0.05, rel_tol=1e-12)
    assert math.isclose(wedge.solid.volume(), 0.5 * 0.06 * 0.04 * 0.05, rel_tol=1e-12)
    top = np.argmax(table.solid.normals[:, 2])
    assert np.allclose(table.solid.normals[top], [0, 0, 1]) and math.isclose(table.solid.offsets[top], 0.4)
    # Every face normal points away from the solid's centre (both shapes are convex).
    for o in (table, wedge):
        c = o.solid.centroid()
        assert np.all(o.solid.offsets - o.solid.normals @ c > 0)


def test_mesh_coplanar_triangles_merge_into_faces(tmp_path, robot):
    V, tris = _ell_prism_triangles()
    (tmp_path / "meshes").mkdir()
    _write_stl(tmp_path / "meshes" / "ell.stl", V, tris)
    text = BASE + """  - id: ell
    shape: mesh
    file: meshes/ell.stl
    pose: {xyz: [0.6, 0, 0.4], rpy: [0, 0, 0.3]}
"""
    ell = load_scene(write_scene(tmp_path, text), robot.lower, robot.upper).object("ell")
    assert len(ell.solid.faces) == 8  # 2 L-shaped caps + 6 walls
    assert sorted(len(f) for f in ell.solid.faces) == [4] * 6 + [6] * 2
    assert not ell.local.is_convex()
    assert math.isclose(ell.solid.volume(), (0.06 * 0.02 + 0.02 * 0.04) * 0.03, rel_tol=1e-6)  # STL is float32
    # The inside test agrees with the outline: the notch is outside, the arm of the L inside.
    T = ell.T_world_object
    pts = np.array([[0.04, 0.04, 0.015], [0.01, 0.05, 0.015], [0.05, 0.01, 0.015]])
    world = pts @ T[:3, :3].T + T[:3, 3]
    assert ell.solid.contains(world).tolist() == [False, True, True]


def test_polyhedron_from_box_triangles_merges_to_six_faces():
    import trimesh

    box = trimesh.creation.box((0.1, 0.2, 0.3))
    poly = Polyhedron.from_triangles(box.vertices, box.faces)
    assert len(poly.faces) == 6 and all(len(f) == 4 for f in poly.faces)
    assert math.isclose(poly.volume(), 0.006, rel_tol=1e-9)


BAD = {
    "missing field": (BASE.replace("friction: 0.5\n", "") + BOX, None, "friction"),
    "misspelt field": (BASE + BOX.replace("size:", "sise:"), "table", "sise"),
    "unknown shape": (BASE + BOX.replace("shape: box", "shape: cone"), "table", "shape"),
    "duplicate id": (BASE + BOX + BOX, "table", "id"),
    "non-finite size": (BASE + BOX.replace("[0.8, 1.2, 0.05]", "[0.8, .nan, 0.05]"), "table", "size[1]"),
    "non-positive size": (BASE + BOX.replace("[0.8, 1.2, 0.05]", "[0.8, 0, 0.05]"), "table", "size[1]"),
    "string size": (BASE + BOX.replace("[0.8, 1.2, 0.05]", "[0.8, big, 0.05]"), "table", "size[1]"),
    "short size": (BASE + BOX.replace("[0.8, 1.2, 0.05]", "[0.8, 1.2]"), "table", "size"),
    "missing pose": (BASE + BOX.replace("    pose: {xyz: [0.7, 0, 0.375], rpy: [0, 0, 0]}\n", ""), "table", "pose"),
    "non-planar face": (BASE + WEDGE.replace("[0.06, 0.05, 0]", "[0.06, 0.05, 0.01]"), "wedge", "faces["),
    "face with two vertices": (BASE + WEDGE.replace("[0, 1, 2], ", "[0, 2], "), "wedge", "faces[0]"),
    "index out of range": (BASE + WEDGE.replace("[0, 1, 2]", "[0, 1, 9]"), "wedge", "faces[0]"),
    "open polyhedron": (BASE + WEDGE.replace(", [0, 2, 5, 3]]", "]"), "wedge", "faces["),
    "flipped face": (BASE + WEDGE.replace("[0, 1, 2]", "[0, 2, 1]"), "wedge", "faces["),
    "start outside limits": (BASE.replace("[0, 1.5708, -1.5708, 0, 0, 0]", "[0, 1.5708, -1.5708, 0, 2.0, 0]") + BOX,
                             None, "robot.start[4]"),
    "start too short": (BASE.replace("[0, 1.5708, -1.5708, 0, 0, 0]", "[0, 1.5708]") + BOX, None, "robot.start"),
    "objects not a list": (BASE + "  {}\n", None, "objects"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scene_is_refused_naming_file_object_and_field(tmp_path, robot, case):
    text, obj, field = BAD[case]
    path = write_scene(tmp_path, text)
    with pytest.raises(SceneError) as info:
        load_scene(path, robot.lower, robot.upper)
    msg = str(info.value)
    assert str(path) in msg
    if obj is not None:
        assert f"object '{obj}'" in msg
    assert f"field '{field}" in msg


def test_missing_file_and_not_yaml(tmp_path, robot):
    with pytest.raises(SceneError, match="file not found"):
        load_scene(tmp_path / "nope.yaml", robot.lower, robot.upper)
    with pytest.raises(SceneError, match="not valid YAML"):
        load_scene(write_scene(tmp_path, "friction: [0.5\nrobot: {"), robot.lower, robot.upper)
    with pytest.raises(SceneError, match="mapping"):
        load_scene(write_scene(tmp_path, "- just\n- a list\n"), robot.lower, robot.upper)


def _mesh_scene(tmp_path, V, tris, fname="m.stl"):
    _write_stl(tmp_path / fname, V, tris)
    return write_scene(tmp_path, BASE + f"""  - id: m
    shape: mesh
    file: {fname}
    pose: {{xyz: [0.6, 0, 0.4], rpy: [0, 0, 0]}}
""")


def test_open_and_inconsistent_meshes_are_refused(tmp_path, robot):
    V, tris = _ell_prism_triangles()
    with pytest.raises(SceneError, match="open"):
        load_scene(_mesh_scene(tmp_path, V, tris[:-2]), robot.lower, robot.upper)
    flipped = tris.copy()
    flipped[0] = flipped[0][::-1]
    with pytest.raises(SceneError, match="inconsistently oriented"):
        load_scene(_mesh_scene(tmp_path, V, flipped, "f.stl"), robot.lower, robot.upper)


def test_a_mesh_in_millimetres_is_refused_naming_its_scale(tmp_path, robot):
    """A CAD export in millimetres read as metres (the ell prism 1000 times over, 60 m
    across) is refused with a message naming the scale field and what to give it, not
    planned for minutes; with scale 0.001 the same file loads at its true size, which the
    import's report gives (60 x 60 x 30 mm, by hand from the outline)."""
    V, tris = _ell_prism_triangles()
    big = _mesh_scene(tmp_path, V * 1000.0, tris, "mm.stl")
    with pytest.raises(SceneError, match="m across at scale 1.0; scene units are metres") as info:
        load_scene(big, robot.lower, robot.upper)
    assert info.value.field == "scale" and "scale: 0.001" in str(info.value)
    text = big.read_text().replace("file: mm.stl", "file: mm.stl\n    scale: 0.001")
    scene = load_scene(write_scene(tmp_path, text), robot.lower, robot.upper)
    np.testing.assert_allclose(np.ptp(scene.object("m").local.vertices, axis=0), np.ptp(V, axis=0), rtol=1e-6)
    assert scene.object("m").mesh_report.summary().endswith(", 60 x 60 x 30 mm")  # what `grasp contacts` prints


@pytest.mark.parametrize("z, depth", [(0.4, 0.02), (0.43, None)])
def test_an_object_sunk_into_the_table_is_warned_of(tmp_path, robot, z, depth):
    """A 40 x 40 x 60 mm box mesh with its origin at its centre, placed at the table top's
    height (z 0.4), stands 30 mm into the 50 mm table: its bottom corners lie 20 mm above
    the table's underside, so 20 mm deep (by hand).  Set on the top (z 0.43) nothing is
    reported.  ``grasp contacts`` prints the warning and goes on."""
    import trimesh

    from grasp_nodes.core.world import overlaps, scene_warnings

    trimesh.creation.box((0.04, 0.04, 0.06)).export(str(tmp_path / "b.stl"))
    path = write_scene(tmp_path, BASE + BOX + f"""  - id: m
    shape: mesh
    file: b.stl
    pose: {{xyz: [0.6, 0, {z}], rpy: [0, 0, 0.3]}}
""")
    scene = load_scene(path, robot.lower, robot.upper)
    found = overlaps(scene)
    if depth is None:
        assert found == [] and scene_warnings(scene) == []
        return
    assert [(a, b) for a, b, _ in found] == [("m", "table")]
    assert found[0][2] == pytest.approx(depth, abs=1e-6)
    result = grasp_cmd("contacts", "--scene", str(path), "--object", "m")
    assert result.returncode == 0, result.stderr
    assert "warning: object 'm' sinks 20.0 mm into 'table'" in result.stderr


def test_angles_that_look_like_degrees_are_warned_of(tmp_path, robot):
    """A yaw of 90 meant in degrees is 90 rad (116.6 degrees) read: the scene loads as given,
    and its warnings name the object, the field and the unit; a half turn (3.1416) is not
    reported."""
    from grasp_nodes.core.world import scene_warnings

    turned = BOX.replace("rpy: [0, 0, 0]", "rpy: [0, 0, 90]")
    scene = load_scene(write_scene(tmp_path, BASE + turned), robot.lower, robot.upper)
    assert scene_warnings(scene) == ["object 'table' pose.rpy [0, 0, 90] has angles past 2 pi: rpy is in radians "
                                     "(90 degrees is 1.5708), taken as given"]
    yaw = math.atan2(scene.object("table").T_world_object[1, 0], scene.object("table").T_world_object[0, 0])
    assert yaw == pytest.approx(math.remainder(90.0, 2 * math.pi), abs=1e-12)
    half = BOX.replace("rpy: [0, 0, 0]", "rpy: [0, 0, 3.1416]")
    assert scene_warnings(load_scene(write_scene(tmp_path, BASE + half), robot.lower, robot.upper)) == []


def test_mesh_paths_may_not_leave_the_scene_folder(tmp_path, robot):
    V, tris = _ell_prism_triangles()
    outside = tmp_path / "outside.stl"
    _write_stl(outside, V, tris)
    inner = tmp_path / "scenes"
    inner.mkdir()
    (inner / "link.stl").symlink_to(outside)
    for fname, why in (("../outside.stl", "outside"), (str(outside), "absolute"), ("link.stl", "outside"),
                       ("../../../../etc/passwd", "outside")):
        path = write_scene(inner, BASE + f"""  - id: m
    shape: mesh
    file: {fname}
    pose: {{xyz: [0, 0, 0], rpy: [0, 0, 0]}}
""")
        with pytest.raises(SceneError, match=why):
            load_scene(path, robot.lower, robot.upper)


def test_yaml_tags_do_not_run(tmp_path, robot):
    text = BASE.replace("name: t", "name: !!python/object/apply:os.system ['touch pwned']") + BOX
    with pytest.raises(SceneError):
        load_scene(write_scene(tmp_path, text), robot.lower, robot.upper)
    assert not (tmp_path / "pwned").exists()


def test_cli_exits_2_with_one_message_on_a_bad_scene(tmp_path):
    path = write_scene(tmp_path, BASE + BOX.replace("shape: box", "shape: cone"))
    result = grasp_cmd("plan", "--scene", str(path))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and "object 'table'" in lines[0] and "'shape'" in lines[0]
    assert "Traceback" not in result.stderr


def test_cli_plan_names_the_default_target(tmp_path):
    result = grasp_cmd("plan", "--bag", str(tmp_path / "b.mcap"), timeout=300)
    assert result.returncode == 0, result.stderr
    assert "object   'block_a' in scene 'default'" in result.stdout


def test_closest_points_match_the_analytic_box_distance(rng):
    half = np.array([0.05, 0.1, 0.15])
    box = Polyhedron.box(2 * half)
    pts = rng.uniform(-0.3, 0.3, (300, 3))
    _, dist = box.closest_points(pts)
    outside = np.linalg.norm(np.maximum(np.abs(pts) - half, 0), axis=1)
    inside = np.min(half - np.abs(pts), axis=1)
    truth = np.where(np.all(np.abs(pts) <= half, axis=1), inside, outside)
    assert np.allclose(dist, truth, atol=1e-12)
    assert np.array_equal(box.contains(pts), np.all(np.abs(pts) < half, axis=1))


def test_closest_points_bounded_by_triangle_spheres_are_those_of_every_triangle(rng, monkeypatch):
    """closest_points tests exactly only the triangles whose bounding sphere may hold the
    nearest point: the same points and distances, to the bit, as testing every triangle
    (the dense path, forced by raising its threshold), on a bumpy 1280-triangle sphere for
    points near, far and at its vertices (ties between the triangles around a vertex), and
    on a subset of its triangles."""
    import trimesh

    import grasp_nodes.core.polyhedron as polyhedron

    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    mesh.vertices += rng.normal(scale=0.0005, size=mesh.vertices.shape)
    poly = Polyhedron.from_triangles(mesh.vertices, mesh.faces)
    T = len(poly.triangle_corners())
    assert T > polyhedron.DENSE_TRIANGLES
    pts = np.vstack([rng.normal(scale=0.03, size=(200, 3)), rng.normal(scale=1.0, size=(20, 3)), poly.vertices[:30],
                     poly.triangle_spheres()[0][:30]])
    subset = rng.choice(T, size=T // 3, replace=False)
    bounded = [poly.closest_points(pts), poly.closest_points(pts, subset)]
    monkeypatch.setattr(polyhedron, "DENSE_TRIANGLES", 10 * T)
    dense = [poly.closest_points(pts), poly.closest_points(pts, subset)]
    for (q_b, d_b), (q_d, d_d) in zip(bounded, dense):
        assert np.array_equal(q_b, q_d) and np.array_equal(d_b, d_d)


def test_convexity_against_trimesh_on_dented_spheres(rng):
    """Polyhedron.is_convex tests the face planes a block at a time and stops at the first
    vertex outside one: the same answer as trimesh's on a 1280-face sphere (convex) and on
    the same sphere with one vertex pushed in, among them vertices whose faces all lie past
    the first block of planes (only those planes have vertices outside them)."""
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    poly = Polyhedron.from_triangles(sphere.vertices, sphere.faces)
    assert poly.is_convex() and sphere.is_convex
    first_face = np.array([min(f for f, face in enumerate(poly.faces) if v in face) for v in range(len(poly.vertices))])
    late = np.flatnonzero(first_face >= 512)
    assert len(late) > 10
    for v in list(rng.choice(len(sphere.vertices), size=4, replace=False)) + list(rng.choice(late, size=4, replace=False)):
        dented = sphere.copy()
        dented.vertices[v] *= 0.9
        assert not Polyhedron.from_triangles(dented.vertices, dented.faces).is_convex() and not dented.is_convex, v


def test_inside_and_nearest_a_block_of_points_at_a_time(rng, monkeypatch):
    """contains and closest_points take the points a block at a time on a big mesh (bounded
    memory): with blocks of a few points the answers are the one-block answers, and trimesh
    (an independent implementation) agrees with them."""
    import trimesh

    import grasp_nodes.core.polyhedron as polyhedron

    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    mesh.vertices += rng.normal(scale=0.001, size=mesh.vertices.shape)  # not convex
    poly = Polyhedron.from_triangles(mesh.vertices, mesh.faces)
    pts = rng.uniform(-0.04, 0.04, size=(500, 3))
    inside, (near, dist) = poly.contains(pts), poly.closest_points(pts)
    monkeypatch.setattr(polyhedron, "PAIRS_PER_BLOCK", 7 * len(poly.triangle_corners()))  # blocks of 7 points
    assert np.array_equal(poly.contains(pts), inside)
    near_b, dist_b = poly.closest_points(pts)
    assert np.array_equal(near_b, near) and np.array_equal(dist_b, dist)
    assert np.array_equal(inside, mesh.contains(pts))
    # trimesh's point-triangle distance over every triangle (its proximity query prunes
    # candidates and came out 0.7 um long on one point here)
    tri = mesh.triangles
    their = [np.linalg.norm(trimesh.triangles.closest_point(tri, np.repeat(p[None], len(tri), 0)) - p, axis=1).min()
             for p in pts[::5]]
    assert np.allclose(dist[::5], their, atol=1e-12)


def test_a_moved_solid_is_the_solid_built_from_its_moved_vertices():
    # transformed() keeps the checked edges and checks only the geometry again: every plane,
    # area and edge is what a fresh construction (all checks) gives; geometry given with
    # edges known is still checked (a warped face is refused).
    import trimesh

    from grasp_nodes.core.polyhedron import PolyhedronError

    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    solid = Polyhedron(np.asarray(mesh.vertices), np.asarray(mesh.faces))
    c, s = math.cos(0.7), math.sin(0.7)
    T = np.array([[c, -s, 0, 0.6], [s, c, 0, -0.1], [0, 0, 1, 0.42], [0, 0, 0, 1.0]])
    moved = solid.transformed(T)
    fresh = Polyhedron(solid.vertices @ T[:3, :3].T + T[:3, 3], [f.copy() for f in solid.faces])
    for name in ("vertices", "normals", "offsets", "areas"):
        assert np.array_equal(getattr(moved, name), getattr(fresh, name)), name
    assert moved.edge_owners() == fresh.edge_owners()
    assert math.isclose(moved.volume(), solid.volume(), rel_tol=1e-12)
    box = Polyhedron.box(np.array([0.02, 0.02, 0.02]))
    warped = Polyhedron(box.vertices.copy(), box.faces)
    warped.vertices[7] += [0.0, 0.0, 0.004]
    with pytest.raises(PolyhedronError, match="not planar"):
        warped.validate(edge_owners=box.edge_owners())


def test_a_solid_valid_where_it_was_made_is_valid_wherever_it_is_put():
    """A 75 mm plate with one corner cut off 65 nm deep: the cut's face is 3.7e-15 m^2, above
    the 'no area' tolerance (from the box's longest side, 75 mm) where the plate is made.
    Turned 140 degrees about the vertical the box's longest side is 106 mm, and the same test
    refused the same face ("face 6 has no area": a united random_urdfs blob at a held-out
    placement was refused so).  A move keeps every area: the moved plate is accepted, its
    areas those of the plate by hand (the cut sqrt(3)/2 d^2) to rounding."""
    a, h, d = 0.075, 0.004, 6.5e-8
    V = np.array([(0, 0, 0), (0, 0, h), (0, a, 0), (0, a, h), (a, 0, 0), (a, 0, h), (a, a, 0), (a - d, a, h),
                  (a, a - d, h), (a, a, h - d)], float)
    outward = {(-1, 0, 0): [0, 1, 3, 2], (0, -1, 0): [0, 4, 5, 1], (0, 0, -1): [0, 2, 6, 4], (1, 0, 0): [4, 6, 9, 8, 5],
               (0, 1, 0): [2, 3, 7, 9, 6], (0, 0, 1): [1, 5, 8, 7, 3], (1, 1, 1): [7, 8, 9]}
    faces = []
    for n, f in outward.items():  # each loop counter-clockwise seen from outside
        P = V[f]
        area_vec = sum(np.cross(P[i], P[(i + 1) % len(f)]) for i in range(len(f)))
        faces.append(f if area_vec @ np.array(n, float) > 0 else f[::-1])
    plate = Polyhedron(V, faces)
    cut = math.sqrt(3) / 2 * d * d
    assert plate.areas.min() == pytest.approx(cut, rel=1e-6)
    for yaw in np.linspace(0.0, 2 * math.pi, 13):
        c, s = math.cos(yaw + 0.3), math.sin(yaw + 0.3)
        T = np.array([[c, -s, 0, 0.6], [s, c, 0, 0.08], [0, 0, 1, 0.4], [0, 0, 0, 1.0]])
        moved = plate.transformed(T)
        assert np.allclose(moved.areas, plate.areas, rtol=1e-6, atol=1e-18)
        assert moved.areas.min() == pytest.approx(cut, rel=1e-6)


def test_what_an_object_stands_on(default_scene, tmp_path, robot):
    """The default scene by hand: the table's top is at z 0.4 (0.375 + 0.025) and each block,
    the wedge too, has its underside there over the table, so each stands on the table and on
    nothing else; nothing is under the table.  A block resting on block_b (its top at 0.46)
    stands on block_b alone, and one hanging 1 cm above the table, or standing on the floor
    beside it, stands on nothing."""
    for oid in ("block_a", "block_b", "wedge"):
        assert default_scene.supports(oid) == {"table"}
    assert default_scene.supports("table") == frozenset()
    path = write_scene(tmp_path, BASE + BOX + """  - id: low
    shape: box
    size: [0.06, 0.12, 0.06]
    pose: {xyz: [0.62, -0.15, 0.43], rpy: [0, 0, 0]}
  - id: stacked
    shape: box
    size: [0.04, 0.04, 0.04]
    pose: {xyz: [0.62, -0.15, 0.48], rpy: [0, 0, 0.4]}
  - id: hanging
    shape: box
    size: [0.04, 0.04, 0.04]
    pose: {xyz: [0.6, 0.2, 0.43], rpy: [0, 0, 0]}
  - id: beside
    shape: box
    size: [0.1, 0.1, 0.3]
    pose: {xyz: [1.3, 0, 0.15], rpy: [0, 0, 0]}
""")
    scene = load_scene(path, robot.lower, robot.upper)
    assert scene.supports("stacked") == {"low"}
    assert scene.supports("hanging") == frozenset() and scene.supports("beside") == frozenset()
