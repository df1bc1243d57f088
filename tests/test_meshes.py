"""Real meshes (issue 12): import of closed meshes, contact patches, reachability, no traceback.

Truths used: volumes and face counts computed by hand for boxes; trimesh's own
watertightness, volume and proximity code; an LP (HiGHS) for equilibrium.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import shapely
import trimesh
from conftest import TABLE_SCENE, grasp_cmd, write_scene
from independent import equilibrium_by_linprog, normal_cone_error_deg

from grasp_nodes.core.errors import SceneError
from grasp_nodes.core.mesh_import import MeshError, solid_from_mesh
from grasp_nodes.core.stability import SynthesisConfig, synthesize
from grasp_nodes.core.stability.exposure import group_patches
from grasp_nodes.core.stability.synthesizer import narrowed_friction
from grasp_nodes.core.world import load_scene

R = 0.01

HEAD = TABLE_SCENE


def _boxes(*specs):
    """One mesh of several closed boxes: each spec (size (3,), centre (3,))."""
    V, F = [], []
    for size, centre in specs:
        b = trimesh.creation.box(size)
        F.append(np.asarray(b.faces) + sum(len(v) for v in V))
        V.append(np.asarray(b.vertices) + centre)
    return np.vstack(V), np.vstack(F)


def test_touching_boxes_are_united_without_inner_faces():
    # Two 2 cm cubes face to face: the union is a 4 x 2 x 2 cm box, 6 faces, 16 cm^3.
    V, F = _boxes(((0.02, 0.02, 0.02), (0.0, 0, 0)), ((0.02, 0.02, 0.02), (0.02, 0, 0)))
    poly, rep = solid_from_mesh(V, F)
    assert rep.bodies == 2 and rep.pieces == 1 and rep.united
    assert len(poly.faces) == 6
    assert math.isclose(poly.volume(), 16e-6, rel_tol=1e-6)
    # the face where they touched is gone: no point of the plane x = 0.01 inside is on a face
    _, d = poly.closest_points(np.array([[0.01, 0.0, 0.0]]))
    assert d[0] > 0.0099


def test_disjoint_bodies_stay_one_rigid_object():
    V, F = _boxes(((0.02, 0.02, 0.02), (0.0, 0, 0)), ((0.01, 0.01, 0.01), (0.05, 0, 0)))
    poly, rep = solid_from_mesh(V, F)
    assert rep.bodies == 2 and rep.pieces == 2
    assert math.isclose(poly.volume(), 8e-6 + 1e-6, rel_tol=1e-6)
    assert poly.contains(np.array([[0, 0, 0], [0.05, 0, 0], [0.025, 0, 0]])).tolist() == [True, True, False]


def test_bodies_are_the_edge_connected_components_in_order_of_their_first_triangle():
    # 40 boxes and icospheres, their triangles shuffled together: the components are
    # trimesh's (its face adjacency), listed by their first triangle.  The same on a 20 000-triangle soup whose every triangle has its own
    # corners, as an STL stores them (20 000 bodies; listing them once took quadratic time).
    from grasp_nodes.core.mesh_import import _bodies

    rng = np.random.default_rng(11)
    parts = [trimesh.creation.box(rng.uniform(0.01, 0.03, 3)) if k % 2 else trimesh.creation.icosphere(1, 0.01)
             for k in range(40)]
    V, F = [], []
    for m in parts:
        F.append(np.asarray(m.faces) + sum(len(v) for v in V))
        V.append(np.asarray(m.vertices) + rng.uniform(-0.2, 0.2, 3))
    V, F = np.vstack(V), np.vstack(F)
    F = F[rng.permutation(len(F))]
    soup = trimesh.Trimesh(V, F, process=False)
    expected = sorted((sorted(c.tolist()) for c in trimesh.graph.connected_components(
        soup.face_adjacency, nodes=np.arange(len(F)), min_len=1)), key=lambda c: c[0])
    got = _bodies(F)
    assert [b.tolist() for b in got] == expected and len(got) == 40
    lone = np.arange(60_000).reshape(-1, 3)
    bodies = _bodies(lone)
    assert len(bodies) == 20_000 and all(b.tolist() == [k] for k, b in enumerate(bodies))


def test_overlapping_bodies_are_united():
    # A cube and a bar through it: volumes by hand, 8 + 3 x 1 x 1 - 2 x 1 x 1 (the part inside) cm^3
    V, F = _boxes(((0.02, 0.02, 0.02), (0, 0, 0)), ((0.04, 0.01, 0.01), (0.01, 0, 0)))
    poly, rep = solid_from_mesh(V, F)
    assert rep.pieces == 1
    assert math.isclose(poly.volume(), 8e-6 + (0.04 - 0.02 + 0.01) * 1e-4 - 0.01 * 1e-4, rel_tol=1e-6)


def _sliver_box():
    """A 4 cm cube whose top face is split at the midpoint m of one top edge, the
    T-junction closed by a zero-area triangle (a, b, m), as CAD exporters leave it."""
    b = trimesh.creation.box((0.04, 0.04, 0.04))
    V = np.asarray(b.vertices).tolist()
    F = [list(f) for f in b.faces]
    top = [f for f in F if all(V[i][2] > 0 for i in f)]
    tri = top[0]
    sides = {(f[i], f[(i + 1) % 3]) for f in F if f not in top for i in range(3)}
    k = next(k for k in range(3) if (tri[(k + 1) % 3], tri[k]) in sides)  # an outline edge, not the diagonal
    a, c, o = tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]
    m = len(V)
    V.append(list((np.array(V[a]) + np.array(V[c])) / 2))
    F.remove(tri)
    F += [[a, m, o], [m, c, o], [c, m, a]]  # the last one has no area
    return np.array(V), np.array(F)


def test_a_sliver_at_a_t_junction_keeps_the_surface_closed():
    V, F = _sliver_box()
    assert trimesh.Trimesh(V, F, process=False).is_watertight  # closed as trimesh counts edges
    poly, _ = solid_from_mesh(V, F)
    assert math.isclose(poly.volume(), 0.04 ** 3, rel_tol=1e-9)
    assert len(poly.faces) == 6


def test_open_and_inverted_meshes_name_the_problem():
    b = trimesh.creation.box((0.04, 0.04, 0.04))
    with pytest.raises(MeshError, match=r"edge \d+-\d+ from \(.*\) .* has no neighbouring triangle: the surface is open"):
        solid_from_mesh(b.vertices, b.faces[:-1])
    with pytest.raises(MeshError, match="inverted"):
        solid_from_mesh(b.vertices, b.faces[:, ::-1])
    flipped = np.array(b.faces)
    flipped[0] = flipped[0][::-1]
    with pytest.raises(MeshError, match="inconsistently oriented"):
        solid_from_mesh(b.vertices, flipped)


def test_a_face_exported_twice_is_kept_once_and_a_membrane_is_refused():
    """A cube whose every triangle the file gives twice (as pybullet_data's toys/cube.obj
    does) is the cube: trimesh, once its repeated faces are dropped, calls it closed, and
    the solid has its 6 faces and 64 cm^3.  A triangle given again with the other winding
    is a membrane through the solid, and the edge it doubles is named."""
    b = trimesh.creation.box((0.04, 0.04, 0.04))
    doubled = np.vstack([b.faces, b.faces])
    check = trimesh.Trimesh(b.vertices, doubled, process=False)
    assert not check.is_watertight
    check.update_faces(check.unique_faces())
    assert check.is_watertight and check.is_winding_consistent
    poly, rep = solid_from_mesh(b.vertices, doubled)
    assert len(poly.faces) == 6 and math.isclose(poly.volume(), 0.04 ** 3, rel_tol=1e-9)
    assert rep.triangles_dropped == 12 and rep.bodies == 1
    turned = np.roll(b.faces, 1, axis=1)  # the same triangles started at another corner: still repeats
    poly, rep = solid_from_mesh(b.vertices, np.vstack([b.faces, turned]))
    assert len(poly.faces) == 6 and rep.triangles_dropped == 12
    with pytest.raises(MeshError, match=r"edge \d+-\d+ .* runs the same way"):
        solid_from_mesh(b.vertices, np.vstack([b.faces, b.faces[:1, ::-1]]))


def test_a_void_inside_a_solid_is_filled_and_an_inverted_body_apart_is_refused():
    """A 4 cm cube with a 1 cm cubic void inside (its shell facing inwards, as a moulded
    screw hole is): trimesh calls it closed and consistently wound, its volume 64 - 1 cm^3.
    It loads as the 4 cm cube, the void filled (no finger reaches it; the outside is what
    is grasped), and the report says so; a point in the void is inside the solid.  The same
    inward shell beside the cube instead of inside it is an inverted body: refused."""
    outer = trimesh.creation.box((0.04, 0.04, 0.04))
    inner = trimesh.creation.box((0.01, 0.01, 0.01))
    inner.apply_translation((0.005, -0.004, 0.003))
    V = np.vstack([outer.vertices, inner.vertices])
    F = np.vstack([outer.faces, np.asarray(inner.faces)[:, ::-1] + len(outer.vertices)])
    hollow = trimesh.Trimesh(V, F, process=False)
    assert hollow.is_watertight and hollow.is_winding_consistent
    assert math.isclose(hollow.volume, 0.04 ** 3 - 0.01 ** 3, rel_tol=1e-9)
    poly, rep = solid_from_mesh(V, F)
    assert rep.voids_filled == 1 and rep.bodies == 2 and not rep.united
    assert len(poly.faces) == 6 and math.isclose(poly.volume(), 0.04 ** 3, rel_tol=1e-9)
    assert poly.contains(np.array([[0.005, -0.004, 0.003]]))[0]
    apart = V.copy()
    apart[len(outer.vertices):] += (0.06, 0.0, 0.0)
    with pytest.raises(MeshError, match="faces inwards .* inverted"):
        solid_from_mesh(apart, F)
    # a void reaching across two overlapping bodies (inside their union, in neither alone):
    # by hand, the union of 3 x 2 x 2 cm boxes at x in [-2, 1] and [-1, 2] cm is 16 cm^3
    Vb, Fb = _boxes(((0.03, 0.02, 0.02), (-0.005, 0, 0)), ((0.03, 0.02, 0.02), (0.005, 0, 0)))
    slot = trimesh.creation.box((0.03, 0.006, 0.006))
    Vb = np.vstack([Vb, slot.vertices])
    Fb = np.vstack([Fb, np.asarray(slot.faces)[:, ::-1] + len(Vb) - len(slot.vertices)])
    poly, rep = solid_from_mesh(Vb, Fb)
    assert rep.voids_filled == 1 and rep.pieces == 1
    assert math.isclose(poly.volume(), 16e-6, rel_tol=1e-6)


def test_grasp_contacts_says_what_the_import_made_of_a_hollow_cube(tmp_path):
    """A 4 cm cube with a 1 cm void, every face given twice, as an OBJ on the table:
    `grasp contacts` names the file and says the void was filled and the repeats dropped,
    and ranks contacts on the cube's outside (every contact within 1.5 mm of the outer
    faces, by trimesh's proximity on the cube without its void)."""
    outer = trimesh.creation.box((0.04, 0.04, 0.04))
    inner = trimesh.creation.box((0.01, 0.01, 0.01))
    F = np.vstack([outer.faces, np.asarray(inner.faces)[:, ::-1] + len(outer.vertices)])
    F = np.vstack([F, F])
    V = np.vstack([outer.vertices, inner.vertices])
    trimesh.Trimesh(V, F, process=False).export(str(tmp_path / "hollow.obj"))
    scene = write_scene(tmp_path, HEAD + """  - id: m
    shape: mesh
    file: hollow.obj
    pose: {xyz: [0.6, 0.0, 0.4205], rpy: [0, 0, 0.4]}
""")
    out = tmp_path / "c.json"
    r = grasp_cmd("contacts", "--scene", str(scene), "--object", "m", "--json", str(out), timeout=300)
    assert r.returncode == 0, r.stderr
    assert ("mesh 'hollow.obj': 48 triangles, 2 closed bodies (1 of them voids inside the others, filled), "
            "24 triangles dropped (given twice, or collapsed by welding), 6 faces") in r.stdout
    cands = json.loads(out.read_text())["candidates"]
    assert cands
    T = np.eye(4)
    T[:3, :3] = trimesh.transformations.rotation_matrix(0.4, [0, 0, 1])[:3, :3]
    T[:3, 3] = (0.6, 0.0, 0.4205)
    cube = outer.copy()
    cube.apply_transform(T)
    points = np.array([p for c in cands for p in c["points"]])
    assert np.abs(trimesh.proximity.signed_distance(cube, points)).max() < 1.5e-3


def test_near_duplicate_vertices_are_welded():
    b = trimesh.creation.box((0.04, 0.04, 0.04))
    # every triangle with its own vertex copies, moved by 1e-9 m: trimesh calls it open
    V = np.asarray(b.vertices)[np.asarray(b.faces).reshape(-1)]
    V = V + np.random.default_rng(3).uniform(-1e-9, 1e-9, V.shape)
    F = np.arange(len(V)).reshape(-1, 3)
    assert not trimesh.Trimesh(V, F, process=False).is_watertight
    poly, _ = solid_from_mesh(V, F)
    assert len(poly.faces) == 6 and math.isclose(poly.volume(), 0.04 ** 3, rel_tol=1e-6)


def _mesh_scene(tmp_path, mesh: trimesh.Trimesh, z: float, scale=None, name="m.stl"):
    mesh.export(str(tmp_path / name))
    extra = f"\n    scale: {scale}" if scale is not None else ""
    return write_scene(tmp_path, HEAD + f"""  - id: m
    shape: mesh
    file: {name}{extra}
    pose: {{xyz: [0.6, 0.0, {z}], rpy: [0, 0, 0.4]}}
""")


def _ranking_scene(tmp_path, shape: str):
    """The two meshes the ranking tests search, on the table: "stepped", three boxes of planar
    faces stacked into steps (the exact case), or "bumpy", a 60 mm icosphere of 320 triangles
    with its vertices jittered by 1 mm (curved patches)."""
    if shape == "stepped":
        V, F = _boxes(((0.06, 0.04, 0.03), (0, 0, 0.015)), ((0.03, 0.04, 0.02), (-0.015, 0, 0.04)),
                      ((0.02, 0.02, 0.015), (0.02, 0.0, 0.0375)))
        return _mesh_scene(tmp_path, trimesh.Trimesh(V, F, process=False), 0.4005, name="steps.obj")
    rng = np.random.default_rng(4)
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    mesh.vertices += rng.normal(scale=0.001, size=mesh.vertices.shape)
    return _mesh_scene(tmp_path, mesh, 0.4 - mesh.bounds[0][2] + 0.0005, name="bumpy.obj")


def _count_set_solutions(monkeypatch) -> list:
    """The finger-to-patch sets the synthesizer solves from now on (the list fills as each
    set's solution is made)."""
    from grasp_nodes.core.stability import synthesizer

    solved: list = []
    real = synthesizer._SetSolution.__init__

    def counting(self, mapping, *args, **kw):
        solved.append(mapping)
        real(self, mapping, *args, **kw)

    monkeypatch.setattr(synthesizer._SetSolution, "__init__", counting)
    return solved


def test_a_meshs_patch_cone_is_a_scene_field(tmp_path, robot):
    """``patch_cone_deg`` on a mesh object sets its contact patches' cone for every stage
    (each loads the scene): 0 gives every triangle of a bumpy sphere its own patch, wider
    cones fewer patches, whose members' normals lie within twice the cone of each other
    (each within the cone of the patch's seed); a request naming patches reads them under
    the scene's cone.  A value past 45 degrees or below 0 is refused naming the field."""
    from grasp_nodes.core.stability.synthesizer import patch_grouping

    path = _ranking_scene(tmp_path, "bumpy")
    counts = {}
    for cone in (0, 5, 10, 20):
        text = path.read_text().replace("file: bumpy.obj", f"file: bumpy.obj\n    patch_cone_deg: {cone}")
        scene = load_scene(write_scene(tmp_path, text, f"cone{cone}.yaml"), robot.lower, robot.upper)
        assert scene.object("m").patch_cone_deg == cone
        grouping = patch_grouping(scene, "m")
        solid = scene.object("m").solid
        counts[cone] = grouping.n_faces
        for members in grouping.members[:grouping.n_faces]:
            N = solid.normals[members]
            assert np.degrees(np.arccos(np.clip(N @ N.T, -1, 1))).max() <= 2 * cone + 1e-4
        if cone == 20:
            found = synthesize(scene, "m", R)
            assert found.candidates
            again = synthesize(scene, "m", R, faces=found.candidates[0].faces)
            assert again.candidates and again.candidates[0].faces == found.candidates[0].faces
    assert counts[0] == len(load_scene(path, robot.lower, robot.upper).object("m").solid.faces) == 320
    assert counts[0] > counts[5] > counts[10] > counts[20]
    default = patch_grouping(load_scene(path, robot.lower, robot.upper), "m").n_faces
    assert default == counts[10]  # the synthesizer's 10 degrees when the scene gives none
    for bad, match in ((-1, "must not be negative"), (60, "at most 45 degrees"), ("ten", "must be a number")):
        text = path.read_text().replace("file: bumpy.obj", f"file: bumpy.obj\n    patch_cone_deg: {bad}")
        with pytest.raises(SceneError, match=match) as info:
            load_scene(write_scene(tmp_path, text, "bad.yaml"), robot.lower, robot.upper)
        assert info.value.field == "patch_cone_deg"


def test_scale_field_converts_the_file_units(tmp_path, robot):
    mm = trimesh.creation.box((40.0, 40.0, 60.0))  # millimetres, as CAD exports
    scene = load_scene(_mesh_scene(tmp_path, mm, 0.43, scale=0.001), robot.lower, robot.upper)
    assert math.isclose(scene.object("m").local.volume(), 0.04 * 0.04 * 0.06, rel_tol=1e-9)
    with pytest.raises(SceneError, match="field 'scale'"):
        load_scene(_mesh_scene(tmp_path, mm, 0.43, scale=-1), robot.lower, robot.upper)


def test_planar_faces_are_their_own_patches_and_meshes_group_by_normal():
    cyl = trimesh.creation.cylinder(radius=0.02, height=0.06, sections=72)
    poly, _ = solid_from_mesh(cyl.vertices, cyl.faces)
    flat = group_patches(poly, 0.0)
    assert len(flat.members) == len(poly.faces) and np.all(flat.spreads == 0)
    g = group_patches(poly, math.radians(10))
    # two caps and side strips of at most 10 degrees either side of their mean: 72 facets
    # of 5 degrees make strips of up to 5 facets (spread 10 deg)
    assert len(g.members) < len(poly.faces) / 2
    assert g.spreads.max() <= math.radians(10) + 1e-9
    caps = [k for k, n in enumerate(g.normals) if abs(n[2]) > 0.999]
    assert len(caps) == 2 and all(g.spreads[k] < 1e-9 for k in caps)


def test_narrowed_friction_by_hand():
    assert math.isclose(float(narrowed_friction(0.5, math.radians(5))), math.tan(math.atan(0.5) - math.radians(5)))
    assert float(narrowed_friction(0.5, math.radians(40))) == 0.0


def test_contacts_on_a_curved_mesh_lie_on_the_surface_with_its_normals(tmp_path, robot):
    cyl = trimesh.creation.cylinder(radius=0.025, height=0.07, sections=96)
    scene = load_scene(_mesh_scene(tmp_path, cyl, 0.4 + 0.035), robot.lower, robot.upper)
    target = scene.object("m")
    result = synthesize(scene, "m", R)
    assert result.candidates, result.reason
    T = target.T_world_object
    world = trimesh.Trimesh(np.asarray(cyl.vertices) @ T[:3, :3].T + T[:3, 3], cyl.faces)
    for c in result.candidates[:8]:
        _, d, tri = trimesh.proximity.closest_point(world, c.points)
        assert d.max() < 1e-6  # on the faceted surface
        for p, n in zip(c.points, c.normals):  # the real normal, or in the cone at an edge
            assert normal_cone_error_deg(world, p, -n, radius=1e-6) < 0.01
        assert equilibrium_by_linprog(c.points, c.normals, scene.friction, margin=0.9)
        # each fingertip sphere clear of the table and outside the cylinder
        centres = c.points - R * c.normals
        assert centres[:, 2].min() >= 0.4 + R - 1e-6
        _, dc, _ = trimesh.proximity.closest_point(world, centres)
        assert dc.min() >= R - 1e-6 and not world.contains(centres).any()


def test_a_pen_lying_is_held_alike_at_every_yaw(tmp_path, robot):
    """A 9 x 140 mm pen of 16 facets lying on the table: the fingertips pinch it at the rims
    just above its middle, where the inward normals tilt about 23 degrees down, just inside
    the friction cone the certificate keeps (0.9 mu = 0.45, less the 12-sided pyramid's
    share: 23.5 degrees).  Turned about the vertical, the object is the same, and so must
    its grasps be: at each of five yaws the best candidate has the same smallest region, its
    surface points lie on the pen, and the independent LP holds it at 0.9 mu.  (With the
    certificate's pyramids turned with the world, the last three yaws had no candidate: 5
    of 33 yaws 0.2 rad apart.)"""
    pen = trimesh.creation.cylinder(radius=0.0045, height=0.14, sections=16)
    pen.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0]))
    pen.export(str(tmp_path / "pen.stl"))
    best = []
    for yaw in (0.0, 0.4, -0.74, 0.86, -2.39):
        path = write_scene(tmp_path, HEAD + f"""  - id: pen
    shape: mesh
    file: pen.stl
    pose: {{xyz: [0.6, 0.0, {0.4 - pen.bounds[0][2]}], rpy: [0, 0, {yaw}]}}
""", name=f"pen_{yaw}.yaml")
        scene = load_scene(path, robot.lower, robot.upper)
        result = synthesize(scene, "pen", R)
        assert result.candidates, (yaw, result.reason)
        c = result.candidates[0]
        T = scene.object("pen").T_world_object
        world = trimesh.Trimesh(np.asarray(pen.vertices) @ T[:3, :3].T + T[:3, 3], pen.faces)
        _, d, _ = trimesh.proximity.closest_point(world, c.points)
        assert d.max() < 1e-6
        assert equilibrium_by_linprog(c.points, c.normals, scene.friction, margin=0.9)
        best.append(c.smallest_region)
    assert max(best) - min(best) < 1e-6, best
    assert best[0] > 0.04  # along the pen's length, not across a facet


def test_a_pepper_mills_search_spends_its_budget_on_sets_its_planes_can_fill(tmp_path, robot):
    """A 55 x 160 mm pepper mill of 32 sections standing on the table (a waisted body of
    revolution, 320 triangles): every facet is a patch of its own, a strip 5.4 mm wide (2 x
    27.5 mm x sin(pi / 32), by hand) and up to 50 mm long.  Sets of three strips on different
    columns are bounded by the strips' lengths, yet a grasp plane through three columns cuts
    at least one of them across: the search spent its 400 sets on those and ranked first
    7.6 mm regions, a strip's width cut at 45 degrees (5.4 mm / sin 45 degrees, by hand), and
    the walk found no way to hold any of them.  Bounded by their grasp planes before they are
    solved, such sets wait their turn: the best candidate beats the two fingers on one bottom
    facet against the thumb on the opposite one (solved for those patches alone), its points
    lie on the mill and the independent LP holds it."""
    from grasp_nodes.core.stability.synthesizer import patch_grouping

    profile = [(0, 0), (0.0275, 0), (0.0275, 0.05), (0.02, 0.09), (0.026, 0.13), (0.015, 0.16), (0, 0.16)]
    mill = trimesh.creation.revolve(np.array(profile), sections=32)
    mill.export(str(tmp_path / "mill.stl"))
    path = write_scene(tmp_path, HEAD + """  - id: mill
    shape: mesh
    file: mill.stl
    pose: {xyz: [0.6, 0.0, 0.4005], rpy: [0, 0, 0.3]}
""")
    scene = load_scene(path, robot.lower, robot.upper)
    grouping = patch_grouping(scene, "mill")
    assert grouping.n_faces == 130 and grouping.spreads[:130].max() < 1e-6  # planar facets (to rounding)
    result = synthesize(scene, "mill", R)
    best = result.candidates[0]
    across = 2 * 0.0275 * math.sin(math.pi / 32) / math.sin(math.pi / 4)
    assert best.smallest_region > 2.5 * across  # was 7.6 mm: one strip cut across at 45 degrees
    # Two fingers on a facet of the upright bottom band, the thumb on the one opposite.
    N = grouping.normals
    bottom = [f for f in range(grouping.n_faces) if abs(N[f][2]) < 1e-6]
    assert len(bottom) == 32
    side = bottom[0]
    facing = min(bottom, key=lambda f: N[f] @ N[side])
    pinch = synthesize(scene, "mill", R, faces=(side, side, facing)).candidates
    assert pinch and best.smallest_region >= pinch[0].smallest_region
    T = scene.object("mill").T_world_object
    world = trimesh.Trimesh(np.asarray(mill.vertices) @ T[:3, :3].T + T[:3, 3], mill.faces)
    _, d, _ = trimesh.proximity.closest_point(world, best.points)
    assert d.max() < 1e-6
    assert equilibrium_by_linprog(best.points, best.normals, scene.friction, margin=0.9)


def test_a_beads_search_counts_no_mapping_beyond_the_hands_span(tmp_path, robot):
    """A 10 mm bead of 1280 triangles on the table: the search finds no candidate on its faces,
    then searches its rims over the sets holding a rim patch.  The sets of face patches alone,
    which it leaves to the face search, were counted as "contacts further apart than the
    hand's span" (157 410 of them), though no two points of the bead lie more than 10 mm apart
    and the span is 120 mm; the reason now names only what weeded the mappings out."""
    from grasp_nodes.core.stability.synthesizer import patch_grouping

    bead = trimesh.creation.icosphere(subdivisions=3, radius=0.005)
    bead.export(str(tmp_path / "bead.stl"))
    path = write_scene(tmp_path, HEAD + f"""  - id: bead
    shape: mesh
    file: bead.stl
    pose: {{xyz: [0.6, 0.0, {0.4 - bead.bounds[0][2]}], rpy: [0, 0, 0.3]}}
""")
    scene = load_scene(path, robot.lower, robot.upper)
    assert patch_grouping(scene, "bead").rims  # the rim search has patches to search
    result = synthesize(scene, "bead", R)
    assert not result.candidates
    assert "contacts further apart than the hand's span" not in result.weeded, result.weeded
    assert "contacts further apart than the hand's span" not in result.reason
    assert "faces cannot oppose" in result.reason


def test_stepped_solid_keeps_the_faces_beside_a_step(tmp_path, robot):
    # An L of two boxes (as random_urdfs blobs are): the inner corner's faces are reachable
    # except within a fingertip radius of the step; the old footprint rule is gone.
    V, F = _boxes(((0.06, 0.03, 0.02), (0, 0, 0.01)), ((0.03, 0.03, 0.03), (-0.015, 0, 0.035)))
    mesh = trimesh.Trimesh(V, F, process=False)  # OBJ keeps each box's own vertices
    scene = load_scene(_mesh_scene(tmp_path, mesh, 0.4, name="ell.obj"), robot.lower, robot.upper)
    result = synthesize(scene, "m", R)
    tops = [e for e in result.exposures if e.normal[2] > 0.999]
    low = min(tops, key=lambda e: e.offset)  # the lower step: 3 x 3 cm, beside a 3 cm wall
    assert math.isclose(low.area, 9e-4, rel_tol=1e-6)
    # a sphere of 1 cm touching the step's top keeps 1 cm from the wall: 2 x 3 cm reachable
    assert math.isclose(low.exposed_area, 0.02 * 0.03, rel_tol=5e-3)
    assert result.candidates


@pytest.mark.parametrize("case", ["convex_hull", "perturbed", "tiny", "needles", "blobs"])
def test_mesh_fuzz_never_tracebacks(tmp_path, case):
    """grasp plan on odd meshes exits 0, 1 or 2, with a JSON on 0 and 1."""
    from grasp_nodes.cli import main

    rng = np.random.default_rng(abs(hash(case)) % 2**32)
    if case == "convex_hull":
        mesh = trimesh.convex.convex_hull(rng.normal(size=(30, 3)) * [0.02, 0.015, 0.025])
    elif case == "perturbed":
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.025)
        mesh.vertices += rng.normal(scale=0.002, size=mesh.vertices.shape)
    elif case == "tiny":
        mesh = trimesh.creation.box((0.004, 0.004, 0.004))
    elif case == "needles":
        mesh = trimesh.creation.cylinder(radius=0.02, height=0.06, sections=200)  # long thin side triangles
    else:
        V, F = _boxes(*[((rng.uniform(0.01, 0.03, 3)), rng.uniform(-0.015, 0.015, 3)) for _ in range(4)])
        mesh = trimesh.Trimesh(V, F, process=False)
    lo = mesh.bounds[0][2]
    path = _mesh_scene(tmp_path, mesh, 0.4 - lo, name="fuzz.obj")
    out = tmp_path / "plan.json"
    code = main(["plan", "--scene", str(path), "--object", "m", "--budget", "5", "--json", str(out),
                 "--bag", str(tmp_path / "plan.mcap")])
    assert code in (0, 1, 2)
    if code in (0, 1):
        plan = json.loads(out.read_text())
        assert plan["code"] == (1 if code == 0 else plan["code"])


def test_closest_points_skip_zero_area_triangles():
    """A merged face's triangulation may carry a zero-area triangle (collinear corners left by
    a T-junction); it must not turn the nearest point into NaN.  Truth: trimesh on the box."""
    from grasp_nodes.core.polyhedron import Polyhedron

    box = Polyhedron.box((0.04, 0.04, 0.04))
    tris = box.triangle_corners()
    a, b = tris[0][0], tris[0][1]
    sliver = np.array([[a, b, (a + b) / 2]])  # three collinear corners on an edge of the box
    box.__dict__["_triangle_corners"] = np.concatenate([sliver, tris])  # first, where argmin looks first
    rng = np.random.default_rng(5)
    pts = rng.uniform(-0.05, 0.05, (200, 3))
    p, d = box.closest_points(pts)
    truth = trimesh.creation.box((0.04, 0.04, 0.04))
    q, dq, _ = trimesh.proximity.closest_point(truth, pts)
    assert np.isfinite(p).all()
    np.testing.assert_allclose(d, dq, atol=1e-9)
    np.testing.assert_allclose(p, q, atol=1e-9)


@pytest.mark.slow  # the unbounded search enumerates about a million sets
def test_bounded_patch_search_ranks_as_the_unbounded_one(tmp_path, robot, monkeypatch):
    """On a bumpy sphere (hundreds of small patches) the bounded, lazily checked search gives
    the candidates that enumerating every finger-to-patch set gives, and computes the
    reachable part only of the patches the ranking reaches."""
    from grasp_nodes.core.stability import synthesizer

    rng = np.random.default_rng(11)
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.025)
    mesh.vertices += rng.normal(scale=0.0015, size=mesh.vertices.shape)
    path = _mesh_scene(tmp_path, mesh, 0.4 - mesh.bounds[0][2] + 0.0005, name="bumpy.obj")
    bounded = synthesize(load_scene(path, robot.lower, robot.upper), "m", R)
    monkeypatch.setattr(synthesizer._SetQueue, "MAX_PAIR_SETS", 10**9)
    monkeypatch.setattr(synthesizer._SetQueue, "MAX_TRIPLE_SETS", 10**9)
    scene = load_scene(path, robot.lower, robot.upper)
    full = synthesize(scene, "m", R)
    assert any(k.startswith("patches beyond the largest") for k in bounded.weeded)
    assert not any("bounded search" in k for k in full.weeded)
    assert bounded.candidates and len(bounded.candidates) == len(full.candidates)
    for a, b in zip(bounded.candidates, full.candidates):
        assert a.faces == b.faces
        np.testing.assert_allclose(a.points, b.points, atol=1e-12)
    # every candidate's patches can be touched, though most patches were never checked
    for c in full.candidates:
        assert all(full.exposures[f].exposed_area >= 1e-6 for f in c.faces)
    checked = sum(e.worked_out for e in full.exposures)
    assert checked < len(full.exposures)
    assert full.weeded["patches whose reachability was never needed (no set on them came up)"] > 0


def test_fingertip_depth_in_a_concave_corner_is_exact(tmp_path, robot):
    """A fingertip sphere in the inner corner of a stepped mesh presses into two faces; its
    depth is the radius less the distance to the surface (trimesh), not one triangle's."""
    from grasp_nodes.core.collision import CollisionChecker
    from grasp_nodes.core.feasibility.pushout import fingertip_centres

    q = np.r_[0, 1.5708, -1.5708, 0, 0, 0, np.zeros(9)]
    probe = load_scene(write_scene(tmp_path, HEAD, "probe.yaml"), robot.lower, robot.upper)
    tip = fingertip_centres(robot, probe.T_world_base, robot.fk(q))[2]  # the thumb's centre
    # An L of two boxes whose inner edge runs along y through corner + (0, y, 0); the sphere
    # centre sits 4 mm out from both faces of the step, so it sinks 6 mm into each.
    V, F = _boxes(((0.06, 0.03, 0.02), (0, 0, 0.01)), ((0.03, 0.03, 0.03), (-0.015, 0, 0.035)))
    corner = np.array([0.0, 0.0, 0.02])
    shift = tip - corner - np.array([0.004, 0.0, 0.004])
    mesh = trimesh.Trimesh(V + shift, F, process=False)
    mesh.export(str(tmp_path / "ell.obj"))
    scene = load_scene(write_scene(tmp_path, HEAD.replace("pose: {xyz: [0.75, 0, 0.375]", "pose: {xyz: [0.75, 0, -0.375]")
                                   + """  - id: m
    shape: mesh
    file: ell.obj
    pose: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
"""), robot.lower, robot.upper)
    checker = CollisionChecker(robot, scene)
    hits = checker.fingertip_contacts(q, "m")
    assert [c.link for c in hits] == ["thumb_fingertip"]
    united = trimesh.boolean.union([trimesh.Trimesh(V[:8] + shift, F[:12]), trimesh.Trimesh(V[8:] + shift, F[12:] - 8)])
    _, d, _ = trimesh.proximity.closest_point(united, tip[None])
    assert math.isclose(hits[0].depth, R - d[0], abs_tol=1e-6)  # the OBJ file keeps 7-8 digits
    assert hits[0].depth > 5e-3  # the sphere reaches 6 mm past each face of the step


def test_curved_search_stops_within_its_slack_of_the_exact_search(tmp_path, robot):
    """On a sphere every set's bound stays above the regions friction lets through, so the
    exact best-first search solves its whole budget; with the curved slack it solves a
    fraction of the sets, and its worst kept candidate is within the slack of the exact
    search's (the second method here is the same search with the slack off)."""
    import dataclasses

    from grasp_nodes.core.stability import synthesizer as sy

    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    path = _mesh_scene(tmp_path, mesh, 0.43)
    solved = []
    real = sy._SetSolution.__init__

    def counting(self, *args, **kwargs):
        solved.append(args[0])
        real(self, *args, **kwargs)

    cfg = SynthesisConfig()
    results = {}
    for slack in (0.0, cfg.curved_region_slack):
        solved.clear()
        sy._SetSolution.__init__ = counting
        try:
            scene = load_scene(path, robot.lower, robot.upper)  # a scene of its own: no set solved before
            results[slack] = (synthesize(scene, "m", robot.fingertip_radius, config=dataclasses.replace(
                cfg, curved_region_slack=slack)), len(solved))
        finally:
            sy._SetSolution.__init__ = real
    (exact, n_exact), (fast, n_fast) = results[0.0], results[cfg.curved_region_slack]
    assert len(exact.candidates) == len(fast.candidates) == cfg.max_candidates
    assert n_fast < n_exact / 2, (n_fast, n_exact)
    worst = lambda res: min(c.smallest_region for c in res.candidates)  # noqa: E731
    assert worst(fast) * (1 + cfg.curved_region_slack) >= worst(exact)
    assert all(c.certified for c in fast.candidates)


def test_asking_again_for_more_candidates_solves_only_new_sets(tmp_path, robot):
    """The walk asks for 24 candidates, then 48: the second request reuses the sets the first
    solved and the sets it enumerated (the same counts of what was weeded before solving), and
    it keeps every candidate of the first that fewer than 48 outrank: on a curved mesh the
    search ranks within a slack, so the longer list may put a new one among them (the walk
    walks it after those it has walked)."""
    import dataclasses

    from grasp_nodes.core.stability import synthesizer as sy

    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    scene = load_scene(_mesh_scene(tmp_path, mesh, 0.43), robot.lower, robot.upper)
    solved, planes, enumerated, tiers = [], [], [], []
    real, real_solve = sy._SetSolution.__init__, sy._SetSolution._solve
    real_enumeration, real_expand = sy._Enumeration.__init__, sy._Enumeration.expand
    sy._SetSolution.__init__ = lambda self, *a, **k: (solved.append(a[0]), real(self, *a, **k))[1]
    sy._SetSolution._solve = lambda self, job: (planes.append((self.mapping, job.label, job.side)), real_solve(self, job))[1]
    sy._Enumeration.__init__ = lambda self, *a, **k: (enumerated.append(1), real_enumeration(self, *a, **k))[1]
    sy._Enumeration.expand = lambda self: (tiers.append(self.done), real_expand(self))[1]
    try:
        first = synthesize(scene, "m", robot.fingertip_radius)
        n_first = len(solved)
        more = synthesize(scene, "m", robot.fingertip_radius, config=dataclasses.replace(SynthesisConfig(), max_candidates=48))
    finally:
        sy._SetSolution.__init__, sy._SetSolution._solve = real, real_solve
        sy._Enumeration.__init__, sy._Enumeration.expand = real_enumeration, real_expand
    assert len(set(solved)) == len(solved)  # no set solved twice
    assert len(set(planes)) == len(planes)  # nor a grasp plane of one
    assert len(enumerated) == 1
    assert tiers and tiers == sorted(set(tiers))  # no tier enumerated twice
    assert more.weeded[sy.OPPOSE_KEY] >= first.weeded[sy.OPPOSE_KEY] > 0
    assert n_first > 0 and len(more.candidates) > len(first.candidates)
    key = lambda c: (c.faces, tuple(np.round(c.points, 9).ravel()))  # noqa: E731
    kept = {key(c) for c in more.candidates}
    last = more.candidates[-1].rank_key()
    assert all(key(c) in kept or c.rank_key() > last for c in first.candidates)
    assert sum(key(c) in kept for c in first.candidates) >= len(first.candidates) // 2


@pytest.mark.parametrize("shape", ["facets", "bumpy"])
def test_sets_enumerated_tier_by_tier_rank_as_all_at_once(tmp_path, robot, monkeypatch, shape):
    """The sets are enumerated a tier of patches at a time, largest first, as the search comes
    down to them; enumerating every tier at once solves the same sets in the same order and
    gives the same candidates.  On a geodesic sphere of 80 planar facets (the exact search,
    and many ties) the search goes through every tier; on a bumpy sphere the tiers leave
    most of the sets unenumerated."""
    from grasp_nodes.core.stability import synthesizer

    if shape == "facets":
        mesh = trimesh.creation.icosphere(subdivisions=1, radius=0.03)  # 80 faces about 20 degrees apart
        path = _mesh_scene(tmp_path, mesh, 0.4 - mesh.bounds[0][2] + 0.0005, name="facets.obj")
    else:
        path = _ranking_scene(tmp_path, shape)
    solved = _count_set_solutions(monkeypatch)
    done = []
    real_expand = synthesizer._Enumeration.expand
    monkeypatch.setattr(synthesizer._Enumeration, "expand",
                        lambda self: (real_expand(self), done.append((self.done, len(self.ranked))))[0])
    tiered = synthesize(load_scene(path, robot.lower, robot.upper), "m", R)
    order_tiered = list(solved)
    assert len(done) >= 2  # the first tier did not hold what the ranking needed
    assert (done[-1][0] < done[-1][1]) == (shape == "bumpy")  # the last left patches out
    solved.clear()
    monkeypatch.setattr(synthesizer._Enumeration, "FIRST_TIER", 10**9)
    whole = synthesize(load_scene(path, robot.lower, robot.upper), "m", R)
    assert tiered.candidates and order_tiered == solved
    assert [(c.faces, c.points.tobytes()) for c in tiered.candidates] == \
        [(c.faces, c.points.tobytes()) for c in whole.candidates]
    assert tiered.mappings_considered == whole.mappings_considered
    assert synthesizer.NOT_ENUMERATED not in whole.weeded
    if shape == "bumpy":
        assert tiered.weeded[synthesizer.NOT_ENUMERATED] > 0
        assert tiered.weeded[synthesizer.OPPOSE_KEY] < whole.weeded[synthesizer.OPPOSE_KEY]
    else:
        assert tiered.weeded == whole.weeded


@pytest.mark.parametrize("shape", ["stepped", "bumpy"])
def test_passing_refused_sets_in_chunks_keeps_the_search(tmp_path, robot, monkeypatch, shape):
    """The queue passes over the sets holding a refused patch a chunk at a time; one by one
    (the queue's own per-set test, with the chunking turned off) gives the same candidates,
    the same counts of what was weeded, and the same sets solved in the same order."""
    from grasp_nodes.core.stability import synthesizer

    path = _ranking_scene(tmp_path, shape)
    solved = _count_set_solutions(monkeypatch)
    # The table blocks these meshes' undersides whole, which marks them before the search
    # (mark_blocked_whole) and leaves it no refused patch to pass over: unmarked here, they
    # are refused when their sets come up, as a patch blocked by a non-convex solid is.
    monkeypatch.setattr(synthesizer, "mark_blocked_whole", lambda *args: 0)
    passed = [0]  # sets the chunks passed over
    real_skip = synthesizer._SetQueue._skip_refused

    def skipping(self, preferred):
        before = self.pos[preferred]
        k = real_skip(self, preferred)
        passed[0] += k - before
        return k

    monkeypatch.setattr(synthesizer._SetQueue, "_skip_refused", skipping)
    chunked = synthesize(load_scene(path, robot.lower, robot.upper), "m", R)
    order_chunked = list(solved)
    solved.clear()
    monkeypatch.setattr(synthesizer._SetQueue, "_skip_refused", lambda self, preferred: self.pos[preferred])
    one_by_one = synthesize(load_scene(path, robot.lower, robot.upper), "m", R)
    assert passed[0] > 0 and chunked.candidates and order_chunked == solved
    assert chunked.weeded == one_by_one.weeded
    assert [(c.faces, c.points.tobytes()) for c in chunked.candidates] == \
        [(c.faces, c.points.tobytes()) for c in one_by_one.candidates]


@pytest.mark.parametrize("shape", ["stepped", "bumpy"])
def test_bounds_from_reachable_parts_keep_the_ranking(tmp_path, robot, monkeypatch, shape):
    """Once a set's patches are known reachable, its bound comes from their reachable parts
    (every contact region lies in one).  The candidates are those the whole-patch bounds give
    (the same sets, points and order), for no more solved sets: on a stepped mesh of planar
    faces, where the search is exact, and on a bumpy sphere of curved patches."""
    from grasp_nodes.core.stability import synthesizer

    path = _ranking_scene(tmp_path, shape)
    solved = _count_set_solutions(monkeypatch)
    tight = synthesize(load_scene(path, robot.lower, robot.upper), "m", R)
    n_tight = len(solved)
    solved.clear()
    monkeypatch.setattr(synthesizer._SetQueue, "_exposed_bound", lambda self, patches: math.inf)
    loose = synthesize(load_scene(path, robot.lower, robot.upper), "m", R)
    assert tight.candidates and len(tight.candidates) == len(loose.candidates)
    for a, b in zip(tight.candidates, loose.candidates):
        assert a.faces == b.faces
        np.testing.assert_allclose(a.points, b.points, atol=1e-12)
    assert n_tight <= len(solved)


@pytest.mark.parametrize("shape", ["stepped", "bumpy"])
def test_planes_solved_as_the_ranking_needs_them_keep_the_ranking(tmp_path, robot, monkeypatch, shape):
    """A set's grasp planes are solved only when their bound (the patches' widths along the
    contact edges, then the edges' longest pieces) reaches the need-th kept region.  The
    second method solves every plane of every set that comes up: the candidates are the
    same, in the same order, from fewer planes solved; and no candidate's smallest region
    exceeds its plane's bound (checked over every plane the second method solves), which on
    curved patches it mostly comes within 10 % of; there, most planes are ruled out before
    all three of their contact edges are cut."""
    from grasp_nodes.core.stability import synthesizer

    path = _ranking_scene(tmp_path, shape)
    # on curved patches, the exact search too (no slack)
    cfg = SynthesisConfig() if shape == "stepped" else SynthesisConfig(curved_region_slack=0.0)
    bounds = []  # (the plane's bound, its candidate's smallest region)
    real_solve = synthesizer._SetSolution._solve

    def solving(self, job):
        cand = real_solve(self, job)
        bounds.append((job.bound, cand.smallest_region if cand is not None else 0.0))
        return cand

    cuts = [0]
    real_cut = synthesizer._contact_edge
    monkeypatch.setattr(synthesizer, "_contact_edge", lambda *a: (cuts.__setitem__(0, cuts[0] + 1), real_cut(*a))[1])
    monkeypatch.setattr(synthesizer._SetSolution, "_solve", solving)
    lazy = synthesize(load_scene(path, robot.lower, robot.upper), "m", R, config=cfg)
    n_lazy, cuts_lazy = len(bounds), cuts[0]
    bounds.clear()
    monkeypatch.setattr(synthesizer, "_beats", lambda bound, floor: True)
    every = synthesize(load_scene(path, robot.lower, robot.upper), "m", R, config=cfg)
    assert lazy.candidates and len(lazy.candidates) == len(every.candidates) == cfg.max_candidates
    for a, b in zip(lazy.candidates, every.candidates):
        assert (a.faces, a.orientation) == (b.faces, b.orientation)
        np.testing.assert_allclose(a.regions, b.regions, atol=1e-12)
    assert all(region <= bound + 1e-12 for bound, region in bounds)
    met = sum(region > 0.9 * bound for bound, region in bounds)
    if shape == "stepped":  # big planar faces, two fingers often sharing one: 44 of 82 planes solved
        assert 0 < n_lazy < len(bounds) and met > 0
    else:  # small curved patches, where the regions mostly fill their edges: 62 of 1904
        assert 0 < n_lazy < len(bounds) / 10 and met > len(bounds) / 2, (n_lazy, len(bounds), met)
        # a plane's edges are cut narrowest patch first, up to the one whose piece rules it out
        assert cuts_lazy < (cuts[0] - cuts_lazy) / 3, (cuts_lazy, cuts[0] - cuts_lazy)


def test_the_budget_counts_sets_and_says_when_it_is_spent(tmp_path, robot, monkeypatch):
    """With a budget of 3 sets on a bumpy sphere, 3 sets are solved (planes of them may be
    solved in several turns) and the result says sets were left unsolved; with the default
    budget it does not."""
    path = _ranking_scene(tmp_path, "bumpy")
    solved = _count_set_solutions(monkeypatch)
    small = synthesize(load_scene(path, robot.lower, robot.upper), "m", R, config=SynthesisConfig(max_solved_sets=3))
    assert len(solved) == 3 and small.candidates
    assert small.weeded.get("sets left unsolved after the first 3") == 1
    full = synthesize(load_scene(path, robot.lower, robot.upper), "m", R)
    assert len(solved) > 6 and not any(k.startswith("sets left unsolved") for k in full.weeded)


@pytest.mark.parametrize("yaw", [0.0, 0.13, 0.4, 0.77])
def test_a_table_blocks_a_sloping_face_exactly(tmp_path, robot, yaw):
    """A prism on the table whose two long faces slope at 70 degrees: a fingertip sphere
    touching one at height z has its centre at z + r sin(20 deg), so it clears the table
    where z >= r (1 - sin 20 deg), and the reachable part of each face is its length times
    its slant above that height (a hand computation), whatever the yaw.  The table's two
    1 m triangles once blocked centimetres more (their sections' circumscribed polygons
    stand off a long piece by a fraction of its length)."""
    from grasp_nodes.core.stability.synthesizer import _context

    h, length = 0.04, 0.06
    half = h / math.tan(math.radians(70))
    V = np.array([[-half, -length / 2, 0], [half, -length / 2, 0], [0, -length / 2, h],
                  [-half, length / 2, 0], [half, length / 2, 0], [0, length / 2, h]])
    trimesh.convex.convex_hull(V).export(str(tmp_path / "prism.stl"))
    path = write_scene(tmp_path, HEAD + f"""  - id: m
    shape: mesh
    file: prism.stl
    pose: {{xyz: [0.6, 0.0, 0.4], rpy: [0, 0, {yaw}]}}
""")
    ctx = _context(load_scene(path, robot.lower, robot.upper), "m", R, SynthesisConfig())
    slopes = [e for e in ctx.exposures if 0.1 < e.normal[2] < 0.9]
    assert len(slopes) == 2
    z_min = R * (1 - math.sin(math.radians(20)))
    expected = length * (h - z_min) / math.sin(math.radians(70))
    for e in slopes:
        assert e.exposed_area == pytest.approx(expected, rel=5e-3)


def test_a_phone_on_a_table_is_held_at_its_rims(tmp_path, robot):
    """A 70 x 146 x 8 mm slab lying flat: its sides are lower than a fingertip's radius, so
    no face patch can be touched but the top; the grasp presses on the top edges (rim
    patches) with normals turned up from the sides.  Independent checks: every contact on
    the surface with its normal inside the normal cone there (trimesh), equilibrium at
    0.9 mu (HiGHS), every fingertip sphere clear of the table and the phone."""
    phone = trimesh.creation.box((0.07, 0.146, 0.008))
    path = _mesh_scene(tmp_path, phone, 0.404, name="phone.stl")
    scene = load_scene(path, robot.lower, robot.upper)
    from grasp_nodes.core.stability.synthesizer import patch_grouping

    grouping = patch_grouping(scene, "m")
    faces_only = synthesize(scene, "m", R, config=SynthesisConfig())
    assert faces_only.candidates, faces_only.reason
    best = faces_only.candidates[0]
    assert any(f >= grouping.n_faces for f in best.faces)  # a rim patch
    truth = trimesh.Trimesh(*[np.asarray(x) for x in (scene.object("m").solid.vertices,
                                                       np.vstack(scene.object("m").solid.face_triangles()))])
    for c in faces_only.candidates[:6]:
        d = np.abs(trimesh.proximity.signed_distance(truth, c.points))
        assert d.max() < 1e-6
        for p, n in zip(c.points, c.normals):
            assert normal_cone_error_deg(truth, p, -n) < 0.5
        assert equilibrium_by_linprog(c.points, c.normals, scene.friction, margin=0.9)
        centres = c.points - R * c.normals
        assert np.all(centres[:, 2] - 0.4 >= R - 1e-6)  # clear of the table top
        gap = np.abs(trimesh.proximity.signed_distance(truth, centres))
        assert gap.min() >= R - 1e-6
        tilt = np.degrees(np.arcsin(-c.normals[:, 2]))
        assert np.all((tilt > 0) & (tilt < 45))  # inward normals point down into the phone, off level


def test_rim_patches_come_after_the_faces_and_are_used_only_when_faces_fail(default_scene):
    """The report's polyhedra are searched as before: block_a's candidates lie on its faces,
    numbered as its faces; the rim patches follow them."""
    from grasp_nodes.core.stability.synthesizer import patch_grouping

    grouping = patch_grouping(default_scene, "block_a")
    solid = default_scene.object("block_a").solid
    assert grouping.n_faces == len(solid.faces) and len(grouping.rims) > 0
    for k, rim in enumerate(grouping.rims):
        a, b = rim.between
        na, nb = solid.normals[a], solid.normals[b]
        n = grouping.normals[grouping.n_faces + k]
        # in the edge's normal cone: between the two face normals, turned by the tilt from A's
        assert math.degrees(math.acos(np.clip(n @ na, -1, 1))) == pytest.approx(math.degrees(rim.tilt), abs=1e-6)
        assert np.linalg.norm(np.cross(np.cross(na, nb), n)) == pytest.approx(1.0, abs=1e-6) or abs(n @ np.cross(na, nb)) < 1e-9
    result = synthesize(default_scene, "block_a", R)
    assert result.candidates and all(f < grouping.n_faces for c in result.candidates for f in c.faces)


def test_sets_whose_fingertips_must_overlap_are_not_solved(tmp_path, robot, monkeypatch):
    """On a bumpy sphere of small patches many sets put two fingers on patches closer than
    two radii everywhere: they are pruned before solving (and counted), and the candidates
    are those solving them and refusing every one would give."""
    from grasp_nodes.core.stability import synthesizer

    rng = np.random.default_rng(8)
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    mesh.vertices += rng.normal(scale=0.0007, size=mesh.vertices.shape)
    path = _mesh_scene(tmp_path, mesh, 0.4 - mesh.bounds[0][2] + 0.0005, name="bumpy.obj")
    pruned = synthesize(load_scene(path, robot.lower, robot.upper), "m", R)
    assert pruned.weeded.get(synthesizer.TIPS_OVERLAP_EVERYWHERE, 0) > 0
    monkeypatch.setattr(synthesizer._SetQueue, "_tips_must_overlap", lambda self, patches: False)
    cfg = SynthesisConfig(max_solved_sets=10**6)  # solving the pruned sets must not crowd out the rest
    solved = synthesize(load_scene(path, robot.lower, robot.upper), "m", R, config=cfg)
    assert pruned.candidates and [c.faces for c in pruned.candidates] == [c.faces for c in solved.candidates]
    for a, b in zip(pruned.candidates, solved.candidates):
        np.testing.assert_allclose(a.points, b.points, atol=1e-12)


def test_sections_inside_others_leave_the_blocked_set_as_it_is():
    """The grown sections of many small triangles in front of a patch (a finely tessellated
    concave neighbour) overlap; those inside another are dropped before the union, and the
    union is the same (shapely, to a square micrometre)."""
    import shapely

    from grasp_nodes.core.stability.exposure import _grown_sections, _undominated

    rng = np.random.default_rng(2)
    centres = rng.uniform(-0.01, 0.01, (150, 2))
    uv = centres[:, None, :] + rng.normal(scale=0.002, size=(150, 3, 2))
    h = rng.uniform(0.0, 2 * R, (150, 3))
    G, support = _grown_sections(uv, h, R)
    ok = np.isfinite(G).all(axis=(1, 2))
    G, support = G[ok], support[ok]
    keep = _undominated(support)
    assert 0 < keep.sum() < len(G)
    full = shapely.union_all(shapely.polygons(G))
    pruned = shapely.union_all(shapely.polygons(G[keep]))
    assert shapely.symmetric_difference(full, pruned).area < 1e-12
    twins = _undominated(np.vstack([support[:1], support[:1]]))
    assert twins.tolist() == [True, False]


@pytest.mark.parametrize("seed", [0, 1])
def test_a_grown_section_supports_every_point_of_its_triangle_within_reach(seed):
    """The support value of a triangle's grown section in each of its directions is the
    largest c . d + sqrt(z (2r - z)) over the points of the triangle at heights z in
    [0, 2r] (the disk the ball cuts from the plane r up), here taken over a dense grid of
    the whole triangle, interior too: never below it (the polygon circumscribes the
    section) and above it by no more than the grid's spacing can hide.  Triangles cross
    the slab, lie in it, miss it, and have flat edges."""
    from grasp_nodes.core.stability.exposure import _DIRS, _grown_sections

    rng = np.random.default_rng(seed)
    n = 120
    uv = rng.uniform(-0.02, 0.02, (n, 1, 2)) + rng.normal(scale=0.006, size=(n, 3, 2))
    h = rng.uniform(-0.5 * R, 2.5 * R, (n, 3))
    h[:20, 1] = h[:20, 0]  # a flat edge
    h[20:30] = 0.7 * R  # a triangle parallel to the patch
    h[30:40] = rng.uniform(2.1 * R, 3 * R, (10, 3))  # beyond the slab
    G, support = _grown_sections(uv, h, R)
    k = 150  # barycentric grid of the triangle: (k + 1)(k + 2) / 2 points
    i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1))
    keep = i + j <= k
    bary = np.stack([i[keep], j[keep], k - i[keep] - j[keep]], axis=1) / k  # (S, 3)
    X = np.einsum("sc,tck->tsk", bary, uv)  # (T, S, 2)
    Z = bary @ h.T  # (S, T)
    Z = Z.T
    reach = (Z >= 0) & (Z <= 2 * R)
    disk = np.sqrt(np.clip(Z * (2 * R - Z), 0.0, None))
    dense = np.where(reach[..., None], X @ _DIRS.T + disk[..., None], -np.inf).max(axis=1)  # (T, D)
    assert np.array_equal(np.isfinite(dense), np.isfinite(support))
    assert np.isinf(support[30:40]).all()
    m = np.isfinite(dense)
    assert (support[m] >= dense[m] - 1e-12).all()
    # between grid points the disk's radius can grow by sqrt(2 r dz) for a height step dz
    step = (np.ptp(h, axis=1) / k)[:, None] * np.ones_like(support)
    slack = np.linalg.norm(np.ptp(uv, axis=1), axis=1)[:, None] / k + np.sqrt(2 * R * step)
    assert (support[m] - dense[m] <= slack[m]).all()
    assert np.median(support[m] - dense[m]) < 1e-5 * R


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_box_far_from_its_edges_blocks_exactly_the_points_within_r_of_it(seed, monkeypatch):
    """A table-sized box and a patch sloping 70 degrees off its top, turned together by a
    random rotation: in the plane r above the patch, far from the box's edges, its face
    planes moved out by r are the blocked set.  Checked against the distance to the box
    worked out in its own frame at 4000 points of the window, and against the general
    path (grown triangle pieces), which may block at most its stated 0.5 % of r more."""
    import shapely

    from grasp_nodes.core.geometry import transform
    from grasp_nodes.core.polyhedron import Polyhedron, _plane_basis
    from grasp_nodes.core.stability import exposure
    from grasp_nodes.core.stability.exposure import GRID, SLAB_EPS, FaceExposure, _blocked, _box_far_from_its_edges

    rng = np.random.default_rng(seed)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    Rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    half = np.array([0.3, 0.5, 0.025])
    box_centre = Rot @ np.array([0.0, 0.0, -half[2]])  # its top at z = 0 before the turn
    box = Polyhedron.box(2 * half).transformed(transform(Rot, box_centre))
    tilt = math.radians(70)
    n = Rot @ np.array([math.sin(tilt), 0.0, math.cos(tilt)])
    origin = Rot @ np.array([0.0, 0.0, 0.004])
    u, v = _plane_basis(n)
    face = FaceExposure(0, n, float(n @ origin), origin, u, v, shapely.Polygon(), None)
    window = (-0.01, -0.01, 0.01, 0.01)
    assert _box_far_from_its_edges(box, face, R, window)
    exact = shapely.union_all(_blocked(box, face, R, -SLAB_EPS, window))

    uv = rng.uniform(-0.01, 0.01, (4000, 2))
    centres = face.to_3d(uv) + R * n
    local = (centres - box_centre) @ Rot  # in the box's frame
    dist = np.linalg.norm(np.maximum(np.abs(local) - half, 0.0), axis=1)
    inside = shapely.contains_xy(exact, uv[:, 0], uv[:, 1])
    near_edge = shapely.distance(exact.boundary, shapely.points(uv)) < 1e-6
    assert 0 < (dist <= R).sum() < len(uv)  # the boundary crosses the window
    assert np.array_equal(inside[~near_edge], (dist <= R)[~near_edge])

    monkeypatch.setattr(exposure, "_box_far_from_its_edges", lambda *a: False)
    general = shapely.union_all(_blocked(box, face, R, -SLAB_EPS, window))
    win = shapely.box(*window)
    e, g = exact.intersection(win), general.intersection(win)
    assert e.difference(g).area < GRID * 0.08  # the general path blocks everything blocked (to its grid)
    assert g.difference(e).area < 0.005 * R * 0.02 * 4  # and no more than 0.5 % of r along the window


def test_the_blocked_pieces_unite_with_points_and_lines_beside_them():
    """Repair and clipping can leave a piece as a polygon with points and lines beside it.
    The union keeps the polygons (hand: two overlapping 2 x 1 boxes, area 3) and can be
    taken from a patch, where an overlay given the points with the polygons fails."""
    import shapely

    from grasp_nodes.core.stability.exposure import GRID, union_of_polygons

    a, b = shapely.box(0.0, 0.0, 0.02, 0.01), shapely.box(0.01, 0.0, 0.03, 0.01)
    mixed = shapely.GeometryCollection([a, shapely.Point(0.05, 0.05), shapely.LineString([(0.0, 0.02), (0.03, 0.02)])])
    blocked = union_of_polygons(np.array([mixed, b, shapely.LineString([(0.0, -0.01), (0.01, -0.01)])], dtype=object))
    assert blocked.geom_type == "Polygon" and math.isclose(blocked.area, 3e-4, rel_tol=1e-9)
    patch = shapely.box(0.0, -0.01, 0.04, 0.03)
    left = shapely.difference(patch, blocked, grid_size=GRID)
    assert math.isclose(left.area, patch.area - 3e-4, rel_tol=1e-9)
    with pytest.raises(shapely.errors.GEOSException, match="mixed-dimension"):
        shapely.difference(patch, shapely.union_all([mixed, b]), grid_size=GRID)


@pytest.mark.parametrize("turn_deg", [0.0, 25.0])
def test_a_step_blocks_what_its_distance_says_with_walls_as_one_piece(tmp_path, robot, turn_deg, monkeypatch):
    """An L on a box, turned about the vertical, united into one solid: on the box's top, a
    point is reachable where the fingertip centre r above it keeps r from the rest of the
    solid.  Truth: trimesh's distance at 3000 points.  No reachable point is closer than r;
    every point whose centre keeps 6 % of r more (the stated stand-off of the pieces) is
    reachable.  The walls (convex faces: one hull each) block what their pieces block, to
    the grid's and pieces' tolerance."""
    import shapely

    from grasp_nodes.core.polyhedron import Polyhedron
    from grasp_nodes.core.stability.exposure import GRID, patch_exposures

    lower = trimesh.creation.box((0.07, 0.05, 0.02))
    # an L 16 mm high over the +x edge: its top, in the fingertip's reach, is not convex, and
    # the 25 x 35 mm notch between its arms holds points a fingertip reaches
    arms = [trimesh.creation.box((0.045, 0.01, 0.016)), trimesh.creation.box((0.01, 0.04, 0.016))]
    arms[0].apply_translation((0.0225, -0.015, 0.0))
    arms[1].apply_translation((0.005, 0.0, 0.0))
    upper = trimesh.boolean.union(arms)
    upper.apply_transform(trimesh.transformations.rotation_matrix(math.radians(turn_deg), (0, 0, 1)))
    upper.apply_translation((0.0, 0.0, 0.0175))
    mesh = trimesh.boolean.union([lower, upper])
    assert mesh.is_watertight
    solid, _ = solid_from_mesh(mesh.vertices, mesh.faces)
    assert not solid.convex_faces().all() and solid.convex_faces().any()
    rng = np.random.default_rng(int(turn_deg))
    # the surface but the lower top, which every fingertip centre r above it is r from
    on_top = (mesh.face_normals[:, 2] > 0.999) & (np.abs(mesh.triangles_center[:, 2] - 0.01) < 1e-9)
    rest = trimesh.Trimesh(mesh.vertices, mesh.faces[~on_top], process=False)

    def lower_top():
        low = [e for e in patch_exposures(solid, [], R) if e.normal[2] > 0.999 and abs(e.offset - 0.01) < 1e-9]
        assert len(low) == 1
        return low[0]

    def check(e):
        minx, miny, maxx, maxy = e.polygon.bounds
        uv = rng.uniform((minx, miny), (maxx, maxy), (6000, 2))
        uv = uv[shapely.contains_xy(e.polygon, uv[:, 0], uv[:, 1])][:3000]
        centres = e.to_3d(uv) + R * e.normal
        _, dist, _ = trimesh.proximity.closest_point(rest, centres)
        dist[mesh.contains(centres)] = 0.0
        reachable = shapely.contains_xy(e.exposed, uv[:, 0], uv[:, 1])
        assert 0.2 * len(uv) < reachable.sum() < 0.8 * len(uv)
        assert np.all(dist[reachable] >= R * (1 - 1e-6))
        assert np.all(reachable[dist > 1.06 * R])

    hulls = lower_top()
    check(hulls)
    # every face taken piece by piece: the hulls block at least what their pieces do
    monkeypatch.setattr(Polyhedron, "convex_faces", lambda self: np.zeros(len(self.faces), dtype=bool))
    pieces = lower_top()
    check(pieces)
    assert shapely.difference(hulls.exposed, pieces.exposed, grid_size=GRID).area < 1e-12


def _rest_of_surface(mesh: trimesh.Trimesh, e) -> trimesh.Trimesh:
    """The mesh without its triangles in the plane of patch ``e`` (every fingertip centre r
    above the patch is r from those: the distance to the rest says what blocks it)."""
    on_plane = np.all(np.abs(mesh.vertices[mesh.faces] @ e.normal - e.offset) < 1e-9, axis=1)
    return trimesh.Trimesh(mesh.vertices, mesh.faces[~on_plane], process=False)


@pytest.mark.parametrize("width, blocked", [(0.012, True), (0.03, False)])
def test_a_slot_narrower_than_a_fingertip_is_proven_blocked_cheaply(width, blocked):
    """Two 2 cm walls on a base: the slot's floor between them.  By hand, a fingertip centre
    r above the floor keeps r from both walls only if the slot is wider than 2r: a 12 mm
    slot is blocked everywhere (the cheap proof says so, and the exact blocked set leaves
    nothing), a 30 mm one is not (the proof decides nothing, the exact set leaves its middle
    10 mm)."""
    from grasp_nodes.core.stability.exposure import _blocked_everywhere, patch_exposures

    base = trimesh.creation.box((0.04 + width, 0.04, 0.01))
    walls = [trimesh.creation.box((0.02, 0.04, 0.02)) for _ in range(2)]
    walls[0].apply_translation((-(width / 2 + 0.01), 0.0, 0.015))
    walls[1].apply_translation((width / 2 + 0.01, 0.0, 0.015))
    mesh = trimesh.boolean.union([base, *walls])
    solid, _ = solid_from_mesh(mesh.vertices, mesh.faces)
    floor = [e for e in patch_exposures(solid, [], R) if e.normal[2] > 0.999 and abs(e.offset - 0.005) < 1e-9]
    assert len(floor) == 1 and math.isclose(floor[0].area, width * 0.04, rel_tol=1e-9)
    assert _blocked_everywhere(floor[0], [solid], R) is blocked
    expected = 0.0 if blocked else (width - 2 * R) * 0.04
    assert math.isclose(floor[0].exposed_area, expected, rel_tol=5e-3, abs_tol=1e-10)


def test_patches_proven_blocked_are_blocked_at_every_point(monkeypatch):
    """On a blob of 14 random boxes united (the random_urdfs kind), every patch the cheap
    proof calls blocked is blocked at 200 points by trimesh's distance (the rest of the
    surface within r of the fingertip centre), and the exact blocked set leaves nothing of
    it; the proof decides some patches and not others."""
    import shapely

    from grasp_nodes.core.stability import exposure
    from grasp_nodes.core.stability.exposure import _blocked_everywhere, patch_exposures

    rng = np.random.default_rng(3)
    boxes = []
    for _ in range(14):
        b = trimesh.creation.box(rng.uniform(0.006, 0.03, 3))
        b.apply_translation(rng.uniform(-0.015, 0.015, 3))
        boxes.append(b)
    mesh = trimesh.boolean.union(boxes)
    mesh = max(mesh.split(only_watertight=True), key=lambda m: m.volume)
    solid, _ = solid_from_mesh(mesh.vertices, mesh.faces)
    exposures = patch_exposures(solid, [], R)
    proven = [e for e in exposures if _blocked_everywhere(e, [solid], R)]
    assert 0 < len(proven) < len(exposures)
    sampled = 0
    for e in proven:
        minx, miny, maxx, maxy = e.polygon.bounds
        uv = rng.uniform((minx, miny), (maxx, maxy), (2000, 2))
        uv = uv[shapely.contains_xy(e.polygon, uv[:, 0], uv[:, 1])][:200]
        _, dist, _ = trimesh.proximity.closest_point(_rest_of_surface(mesh, e), e.to_3d(uv) + R * e.normal)
        sampled += len(uv)
        assert np.all(dist < R)
        assert exposure._reachable(e, solid, [], R).area == 0.0
    assert sampled > 100 * len(proven)
    # the exact sets agree without the proof
    monkeypatch.setattr(exposure, "_blocked_everywhere", lambda *a: False)
    for e in proven:
        assert exposure._reachable(e, solid, [], R).area < 1e-10


def test_a_patch_whose_geometry_fails_is_unreachable_and_counted(robot, monkeypatch):
    """Should GEOS fail on a patch's blocked set, the patch is taken as unreachable (never
    guessed at), the search goes on, and the result counts such patches by name."""
    import shapely

    from grasp_nodes.core.files import DEFAULT_SCENE
    from grasp_nodes.core.stability import exposure
    from grasp_nodes.core.stability.synthesizer import GEOMETRY_FAILED

    def fails(geoms):
        raise shapely.errors.GEOSException("TopologyException: side location conflict")

    monkeypatch.setattr(exposure, "union_of_polygons", fails)
    scene = load_scene(DEFAULT_SCENE, robot.lower, robot.upper)  # fresh: no patches cached
    result = synthesize(scene, "block_a", R)
    failed = [e for e in result.exposures if e.geometry_failed]
    assert failed and result.weeded[GEOMETRY_FAILED] == len(failed)
    assert all(e.exposed.is_empty for e in failed)
    # the block's faces beside the table are blocked by it; those the union never reached stay whole
    assert any(not e.geometry_failed and e.exposed_area > 0 for e in result.exposures if e.worked_out)


def _synthesis_outcome(result) -> tuple:
    """Everything a synthesis reports, to the bit: the candidates, the counts of what was
    weeded and why, and the reachable part (WKB and grid) of every patch it worked out."""
    import shapely

    return ([(c.faces, c.orientation, c.method, c.points.tobytes(), c.regions.tobytes(), c.certified)
             for c in result.candidates], result.weeded, result.mappings_considered, result.reason,
            [(e.index, e.worked_out) + ((e.exposed.wkb, shapely.get_precision(e.exposed), e.geometry_failed)
                                        if e.worked_out else ()) for e in result.exposures])


@pytest.mark.parametrize("helper", ["works", "dies", "stalls"])
def test_reachable_parts_worked_out_ahead_leave_the_search_as_it_is(tmp_path, robot, monkeypatch, helper):
    """On a mesh of many patches a helper process forked from the search works their reachable
    parts out ahead, largest first, and the search takes them as it comes to them.  The
    search gives the same candidates, the same counts of what it weeded (the patches the
    helper did and the search never reached stay "never needed") and the same reachable part
    of every patch it reached, geometry and grid, as the search alone.  So it does when the
    helper dies at once, or stalls on the first patch (the search waits WAIT_S, then works
    it out itself); no helper is left running after."""
    import os
    import time

    from grasp_nodes.core.stability import ahead, synthesizer

    path = _ranking_scene(tmp_path, "bumpy")
    alone = synthesize(load_scene(path, robot.lower, robot.upper), "m", R, config=SynthesisConfig(reach_ahead=False))
    assert alone.reached_ahead == 0
    monkeypatch.setattr(synthesizer, "spare_core", lambda: True)  # whatever else the machine runs
    if helper == "dies":
        monkeypatch.setattr(ahead, "_serve", lambda *args: os._exit(3))
    elif helper == "stalls":
        monkeypatch.setattr(ahead, "WAIT_S", 0.05)

        def stall(faces, down, up):
            os.write(up, ahead._BEGIN + ahead.struct.pack("<i", 0))
            time.sleep(60)

        monkeypatch.setattr(ahead, "_serve", stall)
    forks = []
    real_init = ahead.ReachAhead.__init__
    monkeypatch.setattr(ahead.ReachAhead, "__init__", lambda self, faces: (real_init(self, faces), forks.append(self.pid))[0])
    helped = synthesize(load_scene(path, robot.lower, robot.upper), "m", R)
    assert len(forks) == 1 and len(alone.exposures) >= ahead.MIN_PATCHES
    assert (helped.reached_ahead > 10) == (helper == "works")
    assert _synthesis_outcome(helped) == _synthesis_outcome(alone)
    # killed and reaped (no zombie): the helper's pid is gone within a moment
    until = time.monotonic() + 10
    while os.path.exists(f"/proc/{forks[0]}") and time.monotonic() < until:
        time.sleep(0.02)
    assert not os.path.exists(f"/proc/{forks[0]}")


def test_no_helper_where_it_cannot_gain(tmp_path, robot, monkeypatch):
    """A planar polyhedron's few faces (the default scene's block), a request that names its
    patches, a busy machine and a process that keeps to its core (a batch worker) fork no
    helper."""
    from grasp_nodes.core.files import DEFAULT_SCENE
    from grasp_nodes.core.stability import ahead, synthesizer

    forks = []
    monkeypatch.setattr(ahead.ReachAhead, "__init__", lambda self, faces: forks.append(faces) or 1 / 0)
    monkeypatch.setattr(synthesizer, "spare_core", lambda: True)
    assert synthesize(load_scene(DEFAULT_SCENE, robot.lower, robot.upper), "block_a", R).candidates
    assert forks == []
    path = _ranking_scene(tmp_path, "bumpy")
    best = synthesize(load_scene(path, robot.lower, robot.upper), "m", R,
                      config=SynthesisConfig(reach_ahead=False)).candidates[0].faces
    for busy, enabled, faces in ((True, True, None), (False, False, None), (False, True, best)):
        monkeypatch.setattr(synthesizer, "spare_core", lambda busy=busy: not busy)
        monkeypatch.setattr(ahead, "ENABLED", enabled)
        assert synthesize(load_scene(path, robot.lower, robot.upper), "m", R, faces=faces).candidates
        assert forks == []


def test_rays_meet_the_surface_where_trimesh_says():
    """Polyhedron.rays_hit against trimesh's own ray caster (a second implementation) on a
    bumpy sphere and a cup (its inside walls and floor, rays from inside and out, a tenth
    along the axes)."""
    from trimesh.ray.ray_triangle import RayMeshIntersector

    from grasp_nodes.core.polyhedron import Polyhedron

    rng = np.random.default_rng(11)
    bumpy = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    bumpy.vertices += rng.normal(scale=0.002, size=bumpy.vertices.shape)
    for mesh in (bumpy, _cup()):
        solid = Polyhedron(np.asarray(mesh.vertices), [np.asarray(f) for f in mesh.faces])
        # bundles of 5 parallel rays starting within 5 mm of each other
        starts = rng.uniform(-0.06, 0.06, (600, 1, 3)) + rng.uniform(-0.005, 0.005, (600, 5, 3))
        dirs = rng.normal(size=(600, 3))
        dirs[:60] = np.eye(3)[rng.integers(0, 3, 60)] * rng.choice([-1.0, 1.0], (60, 1))  # along the axes
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        ours = solid.rays_hit(starts, dirs)
        theirs = RayMeshIntersector(mesh).intersects_any(starts.reshape(-1, 3), np.repeat(dirs, 5, axis=0))
        assert ours.shape == (600, 5) and 0.1 < ours.mean() < 0.9
        assert np.array_equal(ours.ravel(), theirs)


def _cup(handle: bool = False):
    """The evaluation's 80 mm mug (bench.eval_objects.cup_mesh): a 95 mm tall cup with 4 mm
    walls and floor, with or without its handle."""
    from bench.eval_objects import cup_mesh

    return cup_mesh(0.04, 0.095, handle=handle)


def _cup_scene(tmp_path, handle: bool = False):
    return _mesh_scene(tmp_path, _cup(handle), 0.4 + 0.095 / 2, scale=1.0, name="cup.stl")


def test_the_inside_of_a_cup_is_enclosed_and_its_outside_is_not(tmp_path, robot):
    """By hand: the patches of the cup's inner wall face its axis, and their lines out meet
    the wall across; the outer wall, the rim, the bottom and the floor inside (straight up
    through the open top) open onto the room.  With every set ranked by the same region
    size (a third of the walls' height), the best candidates hold the cup from outside: the
    three contacts on its outer wall or rim."""
    from grasp_nodes.core.stability.synthesizer import _context

    scene = load_scene(_cup_scene(tmp_path), robot.lower, robot.upper)
    ctx = _context(scene, "m", R, SynthesisConfig())
    axis = scene.object("m").T_world_object[:3, 3]
    enclosed = ctx.enclosed(np.arange(len(ctx.exposures)))
    inner = 0
    for f, e in enumerate(ctx.exposures):
        centre = e.to_3d(np.asarray(e.polygon.representative_point().coords))[0] - axis
        on_inner_wall = abs(math.hypot(centre[0], centre[1]) - 0.036) < 1e-3 and abs(e.normal[2]) < 1e-6
        assert enclosed[f] == on_inner_wall, (f, centre, e.normal)
        inner += on_inner_wall
    assert inner >= 16 and len(ctx.exposures) - inner >= 16
    result = synthesize(scene, "m", R)
    assert result.candidates
    for c in result.candidates[:12]:
        radial = np.hypot(*(c.points - axis)[:, :2].T)
        assert np.all((radial > 0.04 - 1.5e-3) | ((c.points - axis)[:, 2] > 0.0475 - 1.5e-3)), radial


def test_the_inside_of_a_cup_upside_down_on_the_table_is_sealed_off(tmp_path, robot):
    """By hand: a cup standing upside down with its rim on the table closes its inside, so
    its inner wall and the underside of its floor are sealed (no line out of a fingertip
    centre there misses the cup or the table) and every other patch is not; standing up, no
    patch is sealed (the inside opens through the top).  Three inner-wall patches a third of
    a turn apart hold the cup from inside when it stands up, and are refused as sealed when
    it stands upside down."""
    from grasp_nodes.core.stability.synthesizer import SEALED_KEY, _context

    def inner_wall_at_thirds(ctx, centre):
        """Three inner-wall patches whose normals point nearest 0, 120 and 240 degrees."""
        wall = [f for f, e in enumerate(ctx.exposures) if abs(e.normal[2]) < 1e-6 and abs(math.hypot(
            *(e.to_3d(np.asarray(e.polygon.representative_point().coords))[0] - centre)[:2]) - 0.036) < 1e-3]
        azimuth = np.array([math.atan2(-ctx.exposures[f].normal[1], -ctx.exposures[f].normal[0]) for f in wall])
        return tuple(wall[int(np.argmin(np.abs(np.angle(np.exp(1j * (azimuth - t))))))]
                     for t in (0.0, 2 * math.pi / 3, -2 * math.pi / 3))

    cup = _cup()
    upright = load_scene(_cup_scene(tmp_path), robot.lower, robot.upper)
    ctx = _context(upright, "m", R, SynthesisConfig())
    assert not any(ctx.sealed(f) for f in range(len(ctx.exposures)))
    held = synthesize(upright, "m", R, inner_wall_at_thirds(ctx, upright.object("m").T_world_object[:3, 3]))
    assert held.candidates, held.reason

    cup.apply_transform(trimesh.transformations.rotation_matrix(math.pi, (1, 0, 0)))
    (tmp_path / "down").mkdir()
    scene = load_scene(_mesh_scene(tmp_path / "down", cup, 0.4 + 0.095 / 2, scale=1.0, name="cup.stl"),
                       robot.lower, robot.upper)
    ctx = _context(scene, "m", R, SynthesisConfig())
    centre = scene.object("m").T_world_object[:3, 3]
    inside = set()
    for f, e in enumerate(ctx.exposures):
        p = e.to_3d(np.asarray(e.polygon.representative_point().coords))[0] - centre
        on_inner_wall = abs(math.hypot(p[0], p[1]) - 0.036) < 1e-3 and abs(e.normal[2]) < 1e-6
        under_floor = abs(p[2] - (0.0475 - 0.004)) < 1e-4 and e.normal[2] < -0.999  # the floor's inner side, facing down
        assert ctx.sealed(f) == (on_inner_wall or under_floor), (f, p, e.normal)
        if on_inner_wall or under_floor:
            inside.add(f)
    assert len(inside) >= 17
    faces = inner_wall_at_thirds(ctx, centre)
    refused = synthesize(scene, "m", R, faces)
    assert not refused.candidates and len(refused.sealed) == 1 and refused.sealed[0] in faces and "closed all round" in refused.reason
    scene = load_scene(scene.path, robot.lower, robot.upper)  # fresh: no patch known sealed yet
    whole = synthesize(scene, "m", R)  # the search: no candidate inside, those it met counted as sealed
    assert whole.candidates and not any(set(c.faces) & inside for c in whole.candidates)
    assert set(whole.sealed) <= inside and whole.weeded.get(SEALED_KEY, 0) == len(whole.sealed)


@pytest.mark.slow  # a whole plan on 1300 triangles, checked by the evaluation's independent checks
def test_a_mug_at_its_true_size_is_grasped_from_outside(tmp_path, robot):
    """An 80 mm mug with a handle standing on the table: the plan holds it from outside and
    passes the object evaluation's independent checks (contacts on the surface with its
    normals, equilibrium by an LP, fingertips clear, final state, approach and arm path
    free under dense checks).  Its inside's sets, ranked first by region size before the
    enclosed patches came last, all failed in the wrist stage until the time ran out."""
    import yourdfpy

    from bench.eval_objects import CACHE, verify
    from grasp_nodes.core.cspace.puma_map import load_or_build
    from grasp_nodes.core.pipeline import plan_grasp, result_to_json

    path = _cup_scene(tmp_path, handle=True)
    scene = load_scene(path, robot.lower, robot.upper)
    result = plan_grasp(robot, scene, load_or_build(robot, CACHE), "m", budget=30.0)
    assert result.ok, result.message
    plan = json.loads(json.dumps(result_to_json(robot, scene.friction, result)))
    urdf = yourdfpy.URDF.load(str(robot.urdf_path), build_collision_scene_graph=False, load_meshes=False)
    assert verify(plan, scene, path, urdf, np.random.default_rng(3)) == []
    axis = scene.object("m").T_world_object[:3, 3]
    points = np.asarray(plan["contacts"]["points"]) - axis
    assert np.all((np.hypot(points[:, 0], points[:, 1]) > 0.04 - 1.5e-3) | (points[:, 2] > 0.0475 - 1.5e-3))


def test_the_evaluations_box_distance_is_trimeshs_near_edges_and_corners():
    """The independent checks' signed distance to a turned box (tests/independent.py) against
    trimesh's nearest points and containment, at points around it: near its edges and corners,
    where the largest face-plane distance (what the checks read before) falls short by up to
    (sqrt(3) - 1) of the true one."""
    from independent import box_signed_distance

    rng = np.random.default_rng(4)
    size = np.array([0.05, 0.05, 0.1])
    T = trimesh.transformations.random_rotation_matrix(rng.random(3))
    T[:3, 3] = [0.6, 0.05, 0.45]
    box = trimesh.creation.box(size, transform=T)
    corners = np.array(box.vertices)
    points = np.vstack([rng.uniform(-0.08, 0.08, (300, 3)) + T[:3, 3],
                        corners[rng.integers(0, 8, 200)] + rng.normal(scale=0.004, size=(200, 3))])
    _, dist, _ = trimesh.proximity.closest_point(box, points)
    truth = np.where(box.contains(points), -dist, dist)
    ours = box_signed_distance(points, size, T)
    np.testing.assert_allclose(ours, truth, atol=1e-7)  # trimesh's nearest points round at 1e-8
    planes = (np.abs((points - T[:3, 3]) @ T[:3, :3]) - size / 2).max(axis=1)
    assert (planes[truth > 0] <= truth[truth > 0] + 1e-12).all() and (truth - planes).max() > 1e-3


def test_patches_facing_each_other_beyond_the_span_are_not_paired(tmp_path, robot):
    """The span test's facing gaps are lower bounds on the distance between two patches
    (checked against the nearest points of their triangles, by trimesh, on a bumpy sphere),
    and exact for a box's opposite sides: 150 mm for a book's long sides, by hand."""
    from grasp_nodes.core.stability.synthesizer import _context, _facing_gaps

    rng = np.random.default_rng(5)
    bumpy = trimesh.creation.icosphere(subdivisions=2, radius=0.04)
    bumpy.vertices += rng.normal(scale=0.001, size=bumpy.vertices.shape)
    scene = load_scene(_mesh_scene(tmp_path, bumpy, 0.4 - bumpy.bounds[0][2] + 0.0005, name="b.stl"),
                       robot.lower, robot.upper)
    ctx = _context(scene, "m", R, SynthesisConfig())
    patches = np.arange(len(ctx.exposures))
    gaps = _facing_gaps(ctx, patches)
    solid = ctx.solid
    tris = [trimesh.Trimesh(solid.vertices, np.vstack([solid.face_triangles()[f] for f in e.faces])) for e in ctx.exposures]
    pairs = rng.choice(len(patches), size=(60, 2))
    for i, j in pairs:
        if i == j:
            continue
        # the least distance from patch j's triangles to patch i's, sampled densely on j
        samples = trimesh.sample.sample_surface(tris[j], 400, seed=1)[0]
        true = float(np.abs(trimesh.proximity.closest_point(tris[i], samples)[1]).min())
        assert gaps[i, j] <= true + 1e-9, (i, j, gaps[i, j], true)
    assert gaps.max() > 0.05  # far patches of an 80 mm sphere are told apart
    book = trimesh.creation.box((0.15, 0.22, 0.03))
    scene = load_scene(_mesh_scene(tmp_path, book, 0.415, name="book.stl"), robot.lower, robot.upper)
    ctx = _context(scene, "m", R, SynthesisConfig())
    sides = [f for f, e in enumerate(ctx.exposures) if abs(abs(e.normal @ scene.object("m").T_world_object[:3, 0]) - 1) < 1e-9]
    assert len(sides) == 2
    assert _facing_gaps(ctx, np.array(sides))[0, 1] == pytest.approx(0.15, abs=1e-6)  # STL stores float32


@pytest.mark.slow  # a whole plan, checked by the evaluation's independent checks
def test_a_book_wider_than_the_span_is_held_at_its_top_edges(tmp_path, robot):
    """A 150 x 220 x 30 mm book lying flat: its long sides are 150 mm apart, beyond the
    synthesizer's 120 mm span, and its top and bottom cannot oppose (the table under it).
    No face set is left, so the rims are searched: the fingers press on its top edges from
    above. The plan passes the evaluation's independent checks.  (The bounding circles of
    the long sides overlap, so before the facing gaps 144 face candidates across 150 mm went
    to the wrist stage and were all refused there, and the rims were never tried.)"""
    import yourdfpy

    from bench.eval_objects import CACHE, verify
    from grasp_nodes.core.cspace.puma_map import load_or_build
    from grasp_nodes.core.pipeline import plan_grasp, result_to_json
    from grasp_nodes.core.stability.synthesizer import patch_grouping

    book = trimesh.creation.box((0.15, 0.22, 0.03))
    path = _mesh_scene(tmp_path, book, 0.415, scale=1.0, name="book.stl")
    scene = load_scene(path, robot.lower, robot.upper)
    result = plan_grasp(robot, scene, load_or_build(robot, CACHE), "m", budget=30.0)
    assert result.ok, result.message
    assert min(result.candidate.faces) >= patch_grouping(scene, "m").n_faces  # every contact on a rim patch
    plan = json.loads(json.dumps(result_to_json(robot, scene.friction, result)))
    urdf = yourdfpy.URDF.load(str(robot.urdf_path), build_collision_scene_graph=False, load_meshes=False)
    assert verify(plan, scene, path, urdf, np.random.default_rng(3)) == []


def test_the_orderings_of_a_set_share_one_settling(tmp_path, robot):
    """Settling works row by row, so each relabelled copy of a canonical candidate takes the
    canonical one's settling in its own row order: the same numbers, to the bit, as settling
    the copy on its own (on the bumpy sphere's curved patches), and the canonical candidate
    is settled once for all its orderings."""
    from itertools import permutations

    from grasp_nodes.core.stability import synthesizer as sy

    scene = load_scene(_ranking_scene(tmp_path, "bumpy"), robot.lower, robot.upper)
    ctx = sy._context(scene, "m", R, SynthesisConfig())
    found = synthesize(scene, "m", R).candidates[:6]
    calls = []
    real = sy._settle

    def counting(cand, c):
        calls.append(id(cand))
        return real(cand, c)

    compared = 0
    for best in found:
        canonical_faces = tuple(sorted(best.faces))
        unsettled = [c for c in sy._SetSolution(canonical_faces, 1, ctx).advance(None) if not c.on_surface]
        for c in unsettled[:2]:
            copies = []
            for mapping in sorted(set(permutations(canonical_faces))):
                sy._relabelled([c], mapping, copies)
            calls.clear()
            sy._settle = counting
            try:
                shared = [sy.settled(k, ctx) for k in copies]
            finally:
                sy._settle = real
            if all(why == sy.TIPS_OVERLAP for why in shared):
                continue  # refused before settling: fingertips that would overlap
            assert len(calls) == 1  # one settling for every ordering
            for k, why in zip(copies, shared):
                alone = dataclasses.replace(k.__dict__["_canonical"][0])  # the canonical candidate, unsettled
                slot = k.__dict__["_canonical"][1]
                alone = dataclasses.replace(alone, points=alone.points[slot], centres=alone.centres[slot],
                                            normals=alone.normals[slot], regions=alone.regions[slot])
                assert sy.settled(alone, ctx) == why
                if not why:
                    for name in ("centres", "points", "normals", "regions"):
                        assert np.array_equal(getattr(alone, name), getattr(k, name)), name
                    compared += 1
    assert compared >= 6


def test_a_thin_standing_cylinder_is_held_on_its_sides_with_the_fingers_apart(tmp_path, robot):
    """A 28 x 95 mm cylinder of 32 facets (a glue stick) standing on the table: its facets
    are 11.25 degrees apart, each its own patch, 2.7 mm wide.  Two fingers on neighbouring
    facets have their regions side by side along the axis, and at the regions' middles their
    spheres sink into each other; put apart along the regions (one above the other) they
    clear.  Before they were, every such set was refused, the search spent its 400 sets on
    them and fell back on the convex edges (regions of 1.4 mm).  Now the candidates are on the
    facets, the spheres clear each other (by the points, not the planner's own test), each
    centre is the middle of its region and lies on the segment between the region ends the
    fingertip may err by (its region), and the contacts are in equilibrium by an LP that shares no code
    with the planner."""
    mesh = trimesh.creation.cylinder(radius=0.014, height=0.095, sections=32)
    scene = load_scene(_mesh_scene(tmp_path, mesh, 0.4 + 0.0475 + 0.0005), robot.lower, robot.upper)
    from grasp_nodes.core.stability.synthesizer import patch_grouping

    grouping = patch_grouping(scene, "m", SynthesisConfig())
    assert grouping.n_faces == 34 and len(grouping.rims) > 0  # 32 facets and two caps; the edges after them
    found = synthesize(scene, "m", robot.fingertip_radius)
    assert found.candidates, found.reason
    r = robot.fingertip_radius
    for c in found.candidates:
        assert all(f < grouping.n_faces for f in c.faces)  # on the facets, not on a convex edge
        gaps = [np.linalg.norm(c.centres[i] - c.centres[j]) for i, j in ((0, 1), (0, 2), (1, 2))]
        assert min(gaps) >= 2 * r - 1e-9
        assert np.allclose(c.centres, c.regions.mean(axis=1), atol=1e-9)
        assert equilibrium_by_linprog(c.points, c.normals, scene.friction, margin=0.9)


def test_a_convex_mesh_stored_in_single_precision_is_convex(tmp_path, robot):
    """An STL stores its vertices in single precision, so a capsule's merged faces fit its
    vertices only to about 1e-8 of its size; it is convex as trimesh says (and is judged so,
    which spares the searches for concave neighbours and pockets), while a dent of 1e-5 of
    its size is not."""
    capsule = trimesh.creation.capsule(height=0.04, radius=0.015, count=[24, 24])
    assert capsule.is_convex
    scene = load_scene(_mesh_scene(tmp_path, capsule, 0.43, name="capsule.stl"), robot.lower, robot.upper)
    solid = scene.object("m").local
    off = (solid.vertices @ solid.normals.T - solid.offsets).max() / np.ptp(solid.vertices, axis=0).max()
    assert 1e-10 < off < 1e-7  # the single-precision spread the old tolerance (1e-9) called concave
    assert solid.is_convex()
    # a 4 cm box whose top face has a vertex in its middle, pushed in by 0.4 um (1e-5 of its size)
    V, F = trimesh.remesh.subdivide(*trimesh.remesh.subdivide(trimesh.creation.box((0.04, 0.04, 0.04)).vertices,
                                                              trimesh.creation.box((0.04, 0.04, 0.04)).faces))
    middle = int(np.argmin(np.linalg.norm(V - (0.0, 0.0, 0.02), axis=1)))
    assert np.allclose(V[middle], (0.0, 0.0, 0.02))
    flat, _ = solid_from_mesh(V, F)
    assert flat.is_convex()
    V = V.copy()
    V[middle, 2] -= 1e-5 * 0.04
    dented, _ = solid_from_mesh(V, F)
    assert not dented.is_convex()


def _dense_mesh(kind: str):
    """Meshes beyond the k-d tree's threshold: a scan-like sphere (5120 triangles, every
    vertex moved 0.2 mm along its normal), the mug cut to 12 mm triangles (thin walls and a
    handle), and that sphere with a 20 cm bar beside it, whose long triangles are among
    many small ones."""
    rng = np.random.default_rng(8)
    scan = trimesh.creation.icosphere(subdivisions=4, radius=0.035)
    scan.vertices += scan.vertex_normals * rng.normal(0, 2e-4, (len(scan.vertices), 1))
    if kind == "scan":
        return scan
    if kind == "mug":
        mug = _cup(handle=True)
        return trimesh.Trimesh(*trimesh.remesh.subdivide_to_size(mug.vertices, mug.faces, max_edge=0.012))
    bar = trimesh.creation.box((0.2, 0.01, 0.01))
    bar.apply_translation((0.0, 0.06, 0.0))
    return trimesh.util.concatenate([scan, bar])


@pytest.mark.parametrize("kind", ["scan", "mug", "mixed"])
def test_nearest_points_from_the_tree_are_the_dense_search_s(kind):
    # Above TREE_TRIANGLES the triangles near a point come from a k-d tree over their
    # centroids: the same nearest points and distances, to the bit, as the dense test over
    # every triangle (the `triangles` path), and within 0.1 um of the least of trimesh's
    # point-triangle distances (the import merges triangles coplanar to 1e-7 of the size).
    from grasp_nodes.core.mesh_import import solid_from_mesh
    from grasp_nodes.core.polyhedron import TREE_TRIANGLES

    mesh = _dense_mesh(kind)
    solid, _ = solid_from_mesh(mesh.vertices, mesh.faces)
    assert len(solid.triangles()) > TREE_TRIANGLES
    rng = np.random.default_rng(3)
    lo, hi = mesh.bounds
    points = np.vstack([rng.uniform(lo - 0.05, hi + 0.05, (400, 3)),
                        mesh.vertices[rng.integers(0, len(mesh.vertices), 400)] + rng.normal(0, 0.003, (400, 3))])
    q, d = solid.closest_points(points)
    q_all, d_all = solid.closest_points(points, triangles=np.arange(len(solid.triangles())))
    assert np.array_equal(q, q_all) and np.array_equal(d, d_all)
    q1, d1 = solid.closest_points(points[7][None])
    assert np.array_equal(q1[0], q[7])
    # trimesh's point-triangle distance (its own code) from 150 of the points to every triangle
    some = points[::6]
    pairs = trimesh.triangles.closest_point(np.repeat(mesh.triangles[None], len(some), axis=0).reshape(-1, 3, 3),
                                            np.repeat(some, len(mesh.faces), axis=0))
    d_tm = np.linalg.norm(pairs - np.repeat(some, len(mesh.faces), axis=0), axis=1).reshape(len(some), -1).min(axis=1)
    assert np.abs(d[::6] - d_tm).max() < 1e-7


@pytest.mark.parametrize("kind", ["scan", "mug", "mixed"])
def test_rays_from_the_tree_meet_what_the_dense_test_and_trimesh_meet(kind, monkeypatch):
    """Above TREE_TRIANGLES the triangles near each ray come from the k-d tree (samples
    along the ray, not every triangle per bundle): bundles of 5 rays from inside, outside
    and on the surface (as the sealed test starts them, a fingertip radius out along the
    normal) meet the same triangles as by the dense test and as by trimesh's ray caster."""
    from trimesh.ray.ray_triangle import RayMeshIntersector

    import grasp_nodes.core.polyhedron as polyhedron
    from grasp_nodes.core.mesh_import import solid_from_mesh

    mesh = _dense_mesh(kind)
    solid, _ = solid_from_mesh(mesh.vertices, mesh.faces)
    assert len(solid.triangles()) > polyhedron.TREE_TRIANGLES
    # the cut mug's merged faces leave triangles 4 cm long: it keeps the dense test
    assert solid._rays_by_tree() == (kind != "mug")
    rng = np.random.default_rng(5)
    lo, hi = mesh.bounds
    on_surface = rng.integers(0, len(mesh.faces), 300)
    starts = np.concatenate([rng.uniform(lo - 0.03, hi + 0.03, (300, 1, 3)),
                             (mesh.triangles_center[on_surface] + R * mesh.face_normals[on_surface])[:, None]])
    starts = starts + rng.uniform(-0.004, 0.004, (600, 5, 3))
    back = np.where(np.arange(300) % 2, 1.0, -1.0)[:, None]  # half of them back towards the surface
    dirs = np.concatenate([rng.normal(size=(300, 3)), back * mesh.face_normals[on_surface] + rng.normal(0, 0.3, (300, 3))])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    ours = solid.rays_hit(starts, dirs)
    monkeypatch.setattr(polyhedron, "TREE_TRIANGLES", 10 ** 9)
    dense = solid.rays_hit(starts, dirs)
    theirs = RayMeshIntersector(mesh).intersects_any(starts.reshape(-1, 3), np.repeat(dirs, 5, axis=0))
    assert 0.1 < ours.mean() < 0.9
    assert np.array_equal(ours, dense)
    assert np.array_equal(ours.ravel(), theirs)


@pytest.mark.parametrize("kind", ["scan", "mug"])
def test_reachable_parts_on_a_dense_mesh_are_those_found_over_every_triangle(kind, tmp_path, robot, monkeypatch):
    """Beyond TREE_TRIANGLES a patch's blocked set and its proof of being blocked everywhere
    look only at the triangles the k-d tree finds near it: a scan-like sphere (small
    patches, its noise's creases blocking some) and the mug cut to 12 mm triangles (large
    patches, its inside wall), on the table with the box beside them, give 80 of their
    patches the same reachable part (exactly, as a geometry) as with every triangle tested."""
    import shapely

    import grasp_nodes.core.polyhedron as polyhedron
    from grasp_nodes.core.stability.synthesizer import _context

    mesh = _dense_mesh(kind)
    mesh.apply_translation(-mesh.bounds[0] - [0.5 * mesh.extents[0], 0.5 * mesh.extents[1], 0.0])
    scene_file = write_scene(tmp_path, HEAD + """  - id: m
    shape: mesh
    file: m.stl
    pose: {xyz: [0.55, 0.0, 0.4005], rpy: [0, 0, 0.4]}
  - id: box
    shape: box
    size: [0.05, 0.05, 0.1]
    pose: {xyz: [0.55, 0.11, 0.45], rpy: [0, 0, 0.2]}
""")
    mesh.export(str(tmp_path / "m.stl"))

    threshold = polyhedron.TREE_TRIANGLES

    def exposures():
        scene = load_scene(scene_file, robot.lower, robot.upper)
        assert len(scene.object("m").solid.triangles()) > threshold
        return _context(scene, "m", R, SynthesisConfig()).exposures

    near = exposures()
    chosen = np.random.default_rng(2).choice(len(near), size=min(80, len(near)), replace=False)
    with_tree = [near[k].exposed for k in chosen]
    monkeypatch.setattr(polyhedron, "TREE_TRIANGLES", 10 ** 9)
    every = exposures()
    over_all = [every[k].exposed for k in chosen]
    kinds = {("empty" if a.is_empty else "whole" if a.equals(near[k].polygon) else "cut") for a, k in zip(with_tree, chosen)}
    assert kinds == {"empty", "whole", "cut"}
    assert all(shapely.equals_exact(a, b, tolerance=0.0) for a, b in zip(with_tree, over_all))


@pytest.mark.parametrize("kind", ["scan", "mug", "washer", "bumpy"])
def test_patch_outlines_traced_along_their_boundary_are_geos_unions(kind):
    """A patch of several faces gets its polygon from its boundary edges chained into loops
    and snapped (not GEOS's union of its triangles and snapping): on a scan-like sphere, the
    cut mug, a washer (flat patches with a hole) and a bumpy sphere, every outline covers
    the same points as GEOS's union of the patch's projected triangles put on the grid, and
    a traced one has its corners among the mesh's, snapped as GEOS snaps them (GEOS leaves
    out a corner where the outline runs straight on; a patch the tracing cannot take, one
    whose boundary passes through a corner twice, is GEOS's union)."""
    import shapely

    from grasp_nodes.core.mesh_import import solid_from_mesh
    from grasp_nodes.core.stability.exposure import _boundary_loops, _on_grid, _union_on_grid, group_patches, patch_exposures

    if kind == "washer":
        mesh = trimesh.creation.annulus(r_min=0.01, r_max=0.03, height=0.01, sections=48)
    elif kind == "bumpy":
        mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
        mesh.vertices += np.random.default_rng(12).normal(scale=0.0005, size=mesh.vertices.shape)
    else:
        mesh = _dense_mesh(kind)
    solid, _ = solid_from_mesh(mesh.vertices, mesh.faces)
    grouping = group_patches(solid, math.radians(10.0))
    exposures = patch_exposures(solid, [], R, grouping)
    tri_of_face = solid.face_triangles()
    traced = holes = 0
    for e in exposures:
        if len(e.faces) < 2:
            continue
        tri = solid.vertices[np.concatenate([tri_of_face[f] for f in e.faces])]
        union = _union_on_grid(shapely.polygons(e.to_2d(tri.reshape(-1, 3)).reshape(-1, 3, 2)))
        assert e.polygon.equals(union) and abs(e.polygon.area - union.area) <= 1e-12 * union.area
        loops = _boundary_loops(solid, e.faces)
        traced += loops is not None
        holes += loops is not None and len(loops) > 1
        if loops is not None:  # its corners are the mesh's, snapped as GEOS snaps them
            corners = np.vstack([_on_grid(e.to_2d(solid.vertices[loop])) for loop in loops])
            ring_corners = np.vstack([np.asarray(r.coords) for r in [e.polygon.exterior, *e.polygon.interiors]])
            assert {tuple(p) for p in ring_corners.tolist()} <= {tuple(p) for p in corners.tolist()}
    assert traced > 0 and (kind != "washer" or holes > 0)


def test_convexity_and_adjacency_by_their_definitions():
    """Polyhedron.is_convex (a reflex corner across an edge first, then every plane) against
    its definition worked out here (every vertex inside every face plane, to 1e-7 of the
    size), and face_adjacency against the faces found sharing each edge by a set per face:
    on convex hulls of random points, the same with one vertex pushed in (a dent) and the
    scan-like sphere."""
    from grasp_nodes.core.mesh_import import solid_from_mesh
    from grasp_nodes.core.stability.exposure import face_adjacency

    rng = np.random.default_rng(4)
    meshes = []
    for k in range(6):
        hull = trimesh.convex.convex_hull(rng.normal(size=(40, 3)) * 0.02)
        meshes.append(hull)
        dented = hull.copy()
        v = int(rng.integers(len(dented.vertices)))
        dented.vertices[v] *= 0.6 if k % 2 else 0.95
        meshes.append(dented)
    meshes.append(_dense_mesh("scan"))
    seen = set()
    for mesh in meshes:
        solid, _ = solid_from_mesh(mesh.vertices, mesh.faces)
        scale = max(float(np.ptp(solid.vertices, axis=0).max()), 1e-3)
        truth = bool((solid.vertices @ solid.normals.T - solid.offsets).max() <= 1e-7 * scale + 1e-12)
        assert solid.is_convex() == truth
        seen.add(truth)
        owner = solid.edge_owners()
        shared = [set() for _ in solid.faces]
        for (a, b), f in owner.items():
            if owner[(b, a)] != f:
                shared[f].add(owner[(b, a)])
        assert face_adjacency(solid) == [sorted(s) for s in shared]
    assert seen == {True, False}


@pytest.mark.parametrize("kind", ["scan", "mug", "mixed"])
def test_inside_tests_by_rays_are_the_winding_numbers(kind, monkeypatch):
    """Beyond TREE_TRIANGLES a point is inside by the crossings of one ray, counted with
    their signs: the same answer as the generalised winding number over every triangle for
    points all over the box, 0.1 mm and 1 um off the surface either way, and on its
    vertices and edges (where the ray's count is doubtful and the winding number decides)."""
    import grasp_nodes.core.polyhedron as polyhedron
    from grasp_nodes.core.mesh_import import solid_from_mesh

    mesh = _dense_mesh(kind)
    solid, _ = solid_from_mesh(mesh.vertices, mesh.faces)
    assert len(solid.triangles()) > polyhedron.TREE_TRIANGLES
    assert solid._rays_by_tree() == (kind != "mug")  # (the mug keeps the winding number over every triangle)
    rng = np.random.default_rng(9)
    lo, hi = mesh.bounds
    at = rng.integers(0, len(mesh.faces), 300)
    on = mesh.triangles_center[at]
    n = mesh.face_normals[at]
    edge_mid = mesh.vertices[mesh.edges_unique[rng.integers(0, len(mesh.edges_unique), 100)]].mean(axis=1)
    points = np.vstack([rng.uniform(lo - 0.01, hi + 0.01, (600, 3)), on + 1e-4 * n, on - 1e-4 * n, on + 1e-6 * n,
                        on - 1e-6 * n, mesh.vertices[rng.integers(0, len(mesh.vertices), 100)], edge_mid])
    ours = solid.contains(points)
    theirs = polyhedron.winding_numbers(solid.triangle_corners(), points) > 0.5
    assert np.array_equal(ours, theirs)
    assert 0.1 < ours.mean() < 0.9
    if kind != "mug":  # (where the mug's handle meets its wall, 0.1 mm off a sub-millimetre triangle is inside)
        # by hand: 0.1 mm out along a face's normal from its centre is outside, 0.1 mm in inside
        assert not ours[600:900].any() and ours[900:1200].all()


def test_a_search_whose_largest_patches_give_nothing_searches_more_of_them(tmp_path, robot, monkeypatch):
    """The bounded enumeration takes the largest patches whatever their reachability (unless
    a convex solid blocks them whole, as the table does the bottom).  A 60 x 40 x 30 mm box on
    the table with the caps cut to the two largest patches the search has (its top and one
    60 x 30 mm side, not opposing each other): the first search solves nothing, so the
    synthesizer searches again over twice as many patches (caps four times as large: three
    patches in pairs and in triples) and holds the box across its 40 mm; every candidate's contacts lie on the two 60 x 30 mm
    sides, with forces in equilibrium by an LP of its own.  With the second search taken away
    there is no candidate at all (a 44 mm VHACD teddy at a held-out placement had none so)."""
    import grasp_nodes.core.stability.synthesizer as sy

    box = trimesh.creation.box(extents=(0.06, 0.04, 0.03))
    scene = load_scene(_mesh_scene(tmp_path, box, 0.4 + 0.015), robot.lower, robot.upper)
    monkeypatch.setattr(sy._SetQueue, "MAX_PAIR_SETS", 1)  # the largest 2 patches in pairs
    monkeypatch.setattr(sy._SetQueue, "MAX_TRIPLE_SETS", 1)  # and in triples
    result = synthesize(scene, "m", R)
    assert result.candidates and result.weeded.get(sy.WIDENED) == 1, result.reason
    T = scene.object("m").T_world_object
    y_axis = T[:3, 1]  # the box's 40 mm direction in the world
    for c in result.candidates:
        across = (c.points - T[:3, 3]) @ y_axis
        assert np.allclose(np.abs(across), 0.02, atol=1e-9)  # on the +-y sides
        assert {round(float(np.sign(v))) for v in across} == {-1, 1}
        assert equilibrium_by_linprog(c.points, c.normals, scene.friction, margin=0.9)
    monkeypatch.setattr(sy, "WIDEN_CAPS", 1)
    scene = load_scene(_mesh_scene(tmp_path, box, 0.4 + 0.015, name="again.stl"), robot.lower, robot.upper)
    assert not synthesize(scene, "m", R).candidates


def test_a_rim_search_whose_largest_patches_give_nothing_searches_more_of_them(tmp_path, robot, monkeypatch):
    """The rims get the same second search as the faces.  A 41 x 8.7 x 8.5 mm stick lying on
    the table: no face holds it (a fingertip sphere on an 8.5 mm end or side would sink into
    the table, and the top alone pushes down), so the synthesizer presses on its convex edges.
    With the caps cut to three patches in pairs, the first rim search finds nothing (at
    this placement; where ties between the stick's equal edges fall otherwise, the first holds
    it already); the second, over twice as many, holds the stick by its two long top edges, two fingers on one
    and the thumb on the other.  By hand: each contact lies on a top edge (|y| = 4.35 mm,
    z = 4.25 mm in the stick's frame), its inward normal points across the stick and down
    into it, far enough that the sphere clears the table (its centre at least r above it)
    and within the friction angle of the horizontal; the forces balance by an LP of its own.
    With the second search taken away there is no candidate (a 395-triangle blob at a
    held-out placement had none so)."""
    import grasp_nodes.core.stability.synthesizer as sy

    stick = trimesh.creation.box(extents=(0.041, 0.0087, 0.0085))
    monkeypatch.setattr(sy._SetQueue, "MAX_PAIR_SETS", 4)  # the largest 3 patches in pairs
    monkeypatch.setattr(sy._SetQueue, "MAX_TRIPLE_SETS", 1)  # and in triples
    scene = load_scene(_mesh_scene(tmp_path, stick, 0.4 + 0.00425), robot.lower, robot.upper)
    result = synthesize(scene, "m", R)
    # the rim search searched twice (the face search had only the top: the table blocks
    # the sides and ends whole, every sphere on them sinking into it)
    assert result.candidates and result.weeded.get(sy.WIDENED) == 1, result.reason
    T = scene.object("m").T_world_object
    for c in result.candidates:
        local = (c.points - T[:3, 3]) @ T[:3, :3]
        n_local = c.normals @ T[:3, :3]
        assert np.allclose(np.abs(local[:, 1]), 0.00435, atol=1e-6) and np.allclose(local[:, 2], 0.00425, atol=1e-6)
        assert sorted(np.sign(local[:, 1]).tolist()) in ([-1, -1, 1], [-1, 1, 1])
        assert np.all(n_local[:, 1] * np.sign(local[:, 1]) < 0)  # across the stick, inwards
        centres = c.points - R * c.normals
        assert centres[:, 2].min() >= 0.4 + R - 1e-9  # clear of the table
        assert np.all(-n_local[:, 2] < math.sin(math.atan(scene.friction)))
        assert equilibrium_by_linprog(c.points, c.normals, scene.friction, margin=0.9)
    monkeypatch.setattr(sy, "WIDEN_CAPS", 1)
    scene = load_scene(_mesh_scene(tmp_path, stick, 0.4 + 0.00425, name="again.stl"), robot.lower, robot.upper)
    assert not synthesize(scene, "m", R).candidates


def test_patches_whose_every_fingertip_cuts_a_convex_solid_are_unreachable_at_once(tmp_path, robot, monkeypatch):
    """A patch whose fingertip centres over its corners all lie within r of one convex solid
    is marked unreachable before any blocked set is worked out (exposure.mark_blocked_whole).

    By hand: of a 40 x 40 x 30 mm box on the table only the bottom is marked, the sides'
    upper corners being 30 mm above the table.  On a 60 x 15 mm ring lying flat (2048
    triangles, 557 patches), every marked patch is blocked by the table at every point of its
    corners' hull: random points of it lifted r along its normal lie within r of the table
    by the test's own box distance.  The ring's underside then no longer takes the bounded
    enumeration's places: the synthesizer holds it by the outer side of its tube (three
    fingers, the forces in equilibrium by an LP of its own, every fingertip centre at least r
    above the table), where with the marking taken away it finds no candidate at all."""
    from independent import box_signed_distance

    import grasp_nodes.core.stability.synthesizer as sy

    table_size, T_table = np.array([0.6, 1.0, 0.05]), np.eye(4)
    T_table[:3, 3] = (0.75, 0.0, 0.375)
    box = trimesh.creation.box(extents=(0.04, 0.04, 0.03))
    scene = load_scene(_mesh_scene(tmp_path, box, 0.4 + 0.015, name="box.stl"), robot.lower, robot.upper)
    exposures = sy._context(scene, "m", R, SynthesisConfig()).exposures
    assert [np.round(e.normal, 9).tolist() for e in exposures if e.blocked_whole] == [[0.0, 0.0, -1.0]]
    assert all(e.exposed_area == 0.0 for e in exposures if e.blocked_whole)

    ring = trimesh.creation.torus(major_radius=0.0225, minor_radius=0.0075)
    scene = load_scene(_mesh_scene(tmp_path, ring, 0.4 + 0.0075 + 0.0005, name="ring.stl"), robot.lower, robot.upper)
    exposures = sy._context(scene, "m", R, SynthesisConfig()).exposures
    marked = [e for e in exposures if e.blocked_whole]
    # by hand: the patches facing down, whose corners lie at most 7.5 mm above the table
    # (their fingertip centres lower still), and no other: one facing up has its upper
    # corners' centres more than r above the table
    assert {e.index for e in marked} == {e.index for e in exposures if e.normal[2] < 0}
    rng = np.random.default_rng(3)
    for e in marked:
        corners = e.to_3d(np.asarray(shapely.get_coordinates(e.polygon)))
        w = rng.dirichlet(np.ones(len(corners)), size=20)
        centres = w @ corners + R * e.normal
        assert box_signed_distance(centres, table_size, T_table).max() < R
    result = synthesize(scene, "m", R)
    assert result.candidates, result.reason
    for c in result.candidates:
        assert equilibrium_by_linprog(c.points, c.normals, scene.friction, margin=0.9)
        assert (c.points - R * c.normals)[:, 2].min() >= 0.4 + R - 1e-6
        assert np.all(np.linalg.norm((c.points - scene.object("m").T_world_object[:3, 3])[:, :2], axis=1) > 0.0225)
    monkeypatch.setattr(sy, "mark_blocked_whole", lambda *args: 0)
    scene = load_scene(_mesh_scene(tmp_path, ring, 0.4 + 0.0075 + 0.0005, name="again.stl"), robot.lower, robot.upper)
    assert not synthesize(scene, "m", R).candidates
