"""Contact synthesis (report chapter 2, 6.2.1) on the report's representative cases."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from independent import equilibrium_by_linprog
from shapes import box, face_with_normal, prism, scene_of

from grasp_nodes.core.errors import InvalidRequestError
from grasp_nodes.core.polyhedron import Polyhedron
from grasp_nodes.core.stability import SynthesisConfig, synthesize
from grasp_nodes.core.stability.grasp_plane import effective_friction, leeway, natural_orientation
from grasp_nodes.core.stability.synthesizer import _contact_edge, _PlaneFrame

R = 0.01  # fingertip radius of our hand, m


def _best(result, faces=None, cls=None, orientation=None):
    cands = [c for c in result.candidates if (faces is None or c.faces == faces) and (cls is None or c.grasp_class == cls)
             and (orientation is None or c.orientation == orientation)]
    assert cands, f"no candidate with faces={faces} cls={cls}; reason: {result.reason}"
    return cands[0]


def _chord(poly: Polyhedron, face: int, a: np.ndarray, offset: float, r: float) -> float:
    """Length of the grown face's cut by the plane a.x = offset: clip the line against
    the face polygon's edges (independent of the synthesizer's cut)."""
    n = poly.normals[face]
    V = poly.vertices[poly.faces[face]] + r * n
    t = np.cross(a, n)
    t /= np.linalg.norm(t)
    # a point on both planes
    x0 = np.linalg.lstsq(np.array([a, n]), np.array([offset, poly.offsets[face] + r]), rcond=None)[0]
    lo, hi = -np.inf, np.inf
    k = len(V)
    centre = V.mean(axis=0)
    for i in range(k):
        p, q = V[i], V[(i + 1) % k]
        inward = np.cross(n, q - p)
        if inward @ (centre - p) < 0:
            inward = -inward
        den = inward @ t
        num = inward @ (p - x0)
        if abs(den) < 1e-15:
            assert num <= 1e-12
            continue
        s = num / den
        if den > 0:
            lo = max(lo, s)
        else:
            hi = min(hi, s)
    return max(0.0, hi - lo)


def test_effective_friction_matches_equation_2_1():
    mu = 0.6
    for theta in np.radians([0, 5, 15, 25, 30]):
        n = np.array([[math.cos(theta), 0, math.sin(theta)]] * 3)
        mu_eff = effective_friction(mu, n, np.array([0, 0, 1.0]))[0]
        report = math.sqrt(max(mu * mu - math.tan(theta) ** 2, 0)) / (1 / math.cos(theta))  # eq. 2.1
        assert math.isclose(mu_eff, report, abs_tol=1e-12)


def test_natural_orientation_rank_3_gives_equal_angles():
    rng = np.random.default_rng(1)
    N = rng.normal(size=(3, 3))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    rank, a = natural_orientation(N)
    assert rank == 3
    d = N @ a
    assert np.allclose(d, d[0])  # eq. 2.3: equal angles, so equal effective friction


def test_two_parallel_faces_fig_2_1():
    poly = box((0.04, 0.04, 0.04))
    up, down = face_with_normal(poly, [0, 1, 0]), face_with_normal(poly, [0, -1, 0])
    result = synthesize(scene_of({"b": poly}), "b", R, faces=(up, up, down))
    assert result.candidates
    for c in result.candidates:
        assert c.grasp_class == "parallel" and c.method == "infinity" and c.focus is None
        assert abs(c.plane_normal @ [0, 1, 0]) < 1e-9  # the family of planes containing the normal
        assert abs(abs(c.force_direction @ [0, 1, 0]) - 1) < 1e-9
        chord = _chord(poly, up, c.plane_normal, c.plane_offset, R)
        assert np.allclose(c.region_sizes, chord / 3, atol=1e-7)  # three equal thirds of the chords
        across = np.cross(c.plane_normal, c.force_direction)
        w = c.centres @ across
        assert min(w[0], w[1]) < w[2] < max(w[0], w[1])  # the upper fingers either side of the thumb
        assert np.allclose(c.centres, c.points + R * poly.normals[[up, up, down]])
        assert equilibrium_by_linprog(c.points, c.normals, 0.5)
    # Leeway of 90 degrees about the common normal: the family has the report's 4-8 members.
    assert len({c.orientation for c in result.candidates}) >= 4
    assert math.isclose(result.candidates[0].leeway, math.pi / 2)
    assert abs(abs(result.candidates[0].leeway_axis @ [0, 1, 0]) - 1) < 0.02


def test_thumb_and_left_finger_on_one_face_fig_2_26():
    poly = box((0.04, 0.05, 0.04))
    up, down = face_with_normal(poly, [0, 1, 0]), face_with_normal(poly, [0, -1, 0])
    c = _best(synthesize(scene_of({"b": poly}), "b", R, faces=(up, down, up)))
    assert c.grasp_class == "parallel"
    across = np.cross(c.plane_normal, c.force_direction)
    w = c.centres @ across
    assert min(w[0], w[2]) < w[1] < max(w[0], w[2])  # right finger between left and thumb
    lo = np.sort(c.regions[[0, 2]] @ across, axis=1)
    assert lo[0, 1] <= lo[1, 0] + 1e-9 or lo[1, 1] <= lo[0, 0] + 1e-9  # disjoint regions on the shared face


def test_three_nearly_parallel_faces_fig_2_2():
    tilt = math.radians(6)
    w, h = 0.04, 0.03
    # A low roof: two faces tilted 6 degrees either way over a flat bottom.
    outline = [(-w, 0), (w, 0), (w, h), (0, h + w * math.tan(tilt)), (-w, h)]
    poly = prism(outline, 0.05)
    roof_l = face_with_normal(poly, [-math.sin(tilt), 0, math.cos(tilt)])
    roof_r = face_with_normal(poly, [math.sin(tilt), 0, math.cos(tilt)])
    bottom = face_with_normal(poly, [0, 0, -1])
    result = synthesize(scene_of({"p": poly}), "p", R, faces=(roof_l, roof_r, bottom))
    c = _best(result, orientation="natural")
    assert c.grasp_class == "nearly_parallel" and c.method == "infinity"
    assert abs(c.plane_normal @ [0, 1, 0]) > 1 - 1e-9  # the plane of the three normals
    assert abs(c.force_direction @ [0, 0, 1]) > math.cos(math.radians(1))  # best fit of the normals: vertical
    x = c.centres[:, 0]
    assert x[0] < x[2] < x[1]  # left on the left roof, right on the right roof, thumb between
    assert equilibrium_by_linprog(c.points, c.normals, 0.5)


def test_three_faces_of_a_convex_object_fig_2_3():
    s = 0.06
    hgt = s * math.sqrt(3) / 2
    poly = prism([(-s / 2, 0), (s / 2, 0), (0, hgt)], 0.08)  # equilateral triangle cross-section
    faces = (face_with_normal(poly, [-math.sqrt(3) / 2, 0, 0.5]), face_with_normal(poly, [math.sqrt(3) / 2, 0, 0.5]),
             face_with_normal(poly, [0, 0, -1]))
    mu = 0.5
    result = synthesize(scene_of({"t": poly}, friction=mu), "t", R, faces=faces)
    c = _best(result, orientation="natural")
    assert c.grasp_class == "convex" and c.method == "exact"
    assert abs(abs(c.plane_normal @ [0, 1, 0]) - 1) < 1e-9
    # Hand computation: the focus is the incentre of the grown triangle; each region is the
    # friction cone 2 mu (d + r) wide about the middle of its edge (inradius d = s / (2 sqrt 3)).
    incentre = np.array([0.0, 0.0, s / (2 * math.sqrt(3))])
    assert np.allclose(c.focus[[0, 2]], incentre[[0, 2]], atol=1e-6)
    expected = 2 * mu * (s / (2 * math.sqrt(3)) + R)
    assert np.allclose(c.region_sizes, expected, atol=1e-6)
    mids = np.array([[-s / 4, hgt / 2], [s / 4, hgt / 2], [0, 0]])
    grown = mids + R * poly.normals[list(faces)][:, [0, 2]]
    assert np.allclose(c.centres[:, [0, 2]], grown, atol=1e-6)
    assert c.exact_smallest >= c.approx_smallest - 1e-9
    assert math.isclose(c.approx_smallest, expected, rel_tol=1e-6)
    assert equilibrium_by_linprog(c.points, c.normals, mu)


def test_three_faces_of_a_concave_object_fig_2_4():
    # A block with a V notch in its top; the walls of the notch and the bottom.
    outline = [(-0.05, 0), (0.05, 0), (0.05, 0.06), (0.03, 0.06), (0, 0.02), (-0.03, 0.06), (-0.05, 0.06)]
    poly = prism(outline, 0.05)
    n_left = np.array([0.04, 0, 0.03]) / 0.05  # outward normal of the left wall of the notch
    wall_l = face_with_normal(poly, n_left)
    wall_r = face_with_normal(poly, [-n_left[0], 0, n_left[2]])
    bottom = face_with_normal(poly, [0, 0, -1])
    result = synthesize(scene_of({"v": poly}), "v", R, faces=(wall_l, wall_r, bottom))
    c = _best(result, orientation="natural")
    assert c.grasp_class == "concave"
    assert abs(c.focus[0]) < 1e-6 and c.focus[2] > 0.02  # on the bisector, outside the object
    assert c.exact_smallest >= c.approx_smallest - 1e-9
    assert c.centres[0, 0] < 0 < c.centres[1, 0]
    assert equilibrium_by_linprog(c.points, c.normals, 0.5)


def test_non_convex_face_gives_disjoint_segments():
    u_shape = [(-0.04, 0), (0.04, 0), (0.04, 0.06), (0.02, 0.06), (0.02, 0.02), (-0.02, 0.02), (-0.02, 0.06), (-0.04, 0.06)]
    poly = prism(u_shape, 0.05)
    cap = face_with_normal(poly, [0, 1, 0])
    other = face_with_normal(poly, [0, -1, 0])
    result = synthesize(scene_of({"u": poly}), "u", R, faces=(cap, cap, other))
    assert result.candidates
    a = np.array([0.0, 0.0, 1.0])
    frame = _PlaneFrame(a, 0.04, poly.centroid())
    edge = _contact_edge(result.exposures[cap], frame, R, 0.5)
    assert len(edge.segs) == 2  # both arms of the U, at x in [-0.04, -0.02] and [0.02, 0.04]
    assert np.allclose(edge.segs[:, 1] - edge.segs[:, 0], 0.02, atol=1e-9)
    for c in result.candidates:
        # every region lies inside the U (no region spans the gap between the arms)
        for seg in c.regions[[0, 1]]:
            z = seg[:, 2]
            x = seg[:, 0]
            if abs(z[0] - z[1]) < 1e-9 and z[0] > 0.02:
                assert (x.min() >= -0.04 - 1e-9 and x.max() <= -0.02 + 1e-9) or (x.min() >= 0.02 - 1e-9 and x.max() <= 0.04 + 1e-9)


def test_face_partly_covered_by_a_neighbouring_block():
    target = box((0.06, 0.06, 0.06))
    # A neighbour pressed against the +x face, covering its lower half.
    T = np.eye(4)
    T[:3, 3] = [0.06, 0, -0.015]
    scene = scene_of({"t": target, "n": box((0.06, 0.1, 0.03))}, poses={"n": T})
    fx = face_with_normal(target, [1, 0, 0])
    result = synthesize(scene, "t", R)
    exp = result.exposures[fx]
    # Upper half free, less the fingertip radius kept from the neighbour: 0.06 x (0.03 - R).
    assert math.isclose(exp.exposed_area, 0.06 * (0.03 - R), rel_tol=1e-3)
    for c in result.candidates:
        for i, f in enumerate(c.faces):
            if f == fx:
                assert c.regions[i][:, 2].min() >= R - 1e-9  # stays on the free part, r above the block
    assert any(fx in c.faces for c in result.candidates)


def test_resting_face_is_not_used(default_scene):
    result = synthesize(default_scene, "block_a", R)
    bottom = face_with_normal(default_scene.object("block_a").solid, [0, 0, -1])
    assert result.exposures[bottom].exposed_area < 1e-9
    assert result.candidates and all(bottom not in c.faces for c in result.candidates)
    ranks = [c.rank_key() for c in result.candidates]
    assert ranks == sorted(ranks)


def _random_convex_property(trials: int, n_points: int, seed: int):
    """Random convex polyhedra, random friction in [0.2, 1]: every candidate returned is in
    equilibrium by an independent LP, and the exact focus never does worse than the report's."""
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(seed)
    checked = gains = 0
    for trial in range(trials):
        pts = rng.normal(size=(n_points, 3)) * rng.uniform(0.02, 0.05, 3)
        hull = ConvexHull(pts)
        tris = [s if np.dot(np.cross(pts[s[1]] - pts[s[0]], pts[s[2]] - pts[s[0]]), pts[s[0]] - pts.mean(0)) > 0 else s[::-1]
                for s in hull.simplices]
        poly = Polyhedron.from_triangles(pts, np.array(tris))
        mu = float(rng.uniform(0.2, 1.0))
        result = synthesize(scene_of({"p": poly}, friction=mu), "p", R, config=SynthesisConfig(max_candidates=8))
        for c in result.candidates:
            assert equilibrium_by_linprog(c.points, c.normals, mu), (trial, c.faces)
            if c.method == "exact":
                assert c.exact_smallest >= c.approx_smallest - 1e-9
                gains += 1
            checked += 1
    return checked, gains


def test_property_random_convex_polyhedra():
    checked, gains = _random_convex_property(8, 9, 20261213)
    assert checked > 30 and gains > 0


@pytest.mark.slow
def test_property_random_convex_polyhedra_long():
    checked, gains = _random_convex_property(40, 12, 7)
    assert checked > 200 and gains > 0


def test_leeway_is_ninety_degrees_about_parallel_normals():
    N = np.array([[0, 1.0, 0], [0, 1.0, 0], [0, -1.0, 0]])
    lw = leeway(0.5, N, np.array([0, 0, 1.0]))
    alpha, best = lw.best
    assert math.isclose(best, math.pi / 2)
    assert abs(abs(lw.axis(alpha) @ [0, 1, 0]) - 1) < 1e-9
    # About the perpendicular axis the plane can tilt only to the friction angle.
    k = int(np.argmin(np.abs(lw.alphas - (alpha + math.pi / 2) % math.pi)))
    assert math.isclose(lw.values[k], math.atan(0.5), abs_tol=0.02)


def test_leeway_is_the_first_turn_at_which_a_normal_reaches_the_friction_limit():
    """The closed form against a scan: for random normal triples and planes (a third of
    them nearly parallel pairs), turning the plane about each of 12 axes in steps of 0.0005
    rad either way, the first step at which some |n_i . a(beta)| reaches sin(atan mu)."""
    rng = np.random.default_rng(23)
    betas = np.arange(0.0, math.pi / 2 + 1e-12, 5e-4)
    for trial in range(60):
        N = rng.normal(size=(3, 3))
        N /= np.linalg.norm(N, axis=1, keepdims=True)
        a = rng.normal(size=3)
        if trial % 3 == 0:
            N[1] = -N[0] + rng.normal(scale=0.05, size=3)
            N[1] /= np.linalg.norm(N[1])
            a = np.cross(N[0], a)
        a /= np.linalg.norm(a)
        mu = rng.uniform(0.2, 1.0)
        limit = mu / math.sqrt(1 + mu * mu)
        lw = leeway(mu, N, a, n_alpha=12)
        for alpha, value in zip(lw.alphas, lw.values):
            u = lw.axis(alpha)
            first = math.pi / 2
            for sign in (1, -1):
                turned = np.outer(np.cos(betas), a) + np.outer(np.sin(betas), sign * np.cross(u, a))  # (B, 3)
                reached = np.flatnonzero(np.abs(turned @ N.T).max(axis=1) >= limit)
                if len(reached):
                    first = min(first, betas[reached[0]])
            assert value <= first + 1e-9 and first - value <= 5e-4 + 1e-9, (trial, alpha, value, first)


def test_bad_requests(default_scene):
    with pytest.raises(InvalidRequestError, match="no object 'nope'"):
        synthesize(default_scene, "nope", R)
    with pytest.raises(InvalidRequestError, match="out of range"):
        synthesize(default_scene, "block_a", R, faces=(0, 1, 999))  # past the faces and the rims
    solid = default_scene.object("block_a").solid
    same_side = tuple(int(np.argmax(solid.normals @ v)) for v in ([1, 0.3, 0], [0, 0, 1], [-0.3, 1, 0]))
    result = synthesize(default_scene, "block_a", R, faces=same_side)
    assert result.candidates == [] and "cannot oppose" in result.reason
    frictionless = scene_of({"b": box((0.04, 0.04, 0.04))}, friction=0.0)
    result = synthesize(frictionless, "b", R)
    assert result.candidates == [] and "friction" in result.reason


def test_fingertips_that_would_overlap_are_put_apart_along_their_regions_or_refused():
    """Two fingers on one face of a 2.5 cm cube: in the planes square to the cube the report's
    thirds of the 25 mm chord are the regions, and their middles put the centres 16.7 mm apart,
    less than two fingertip radii (20 mm).  Each contact may lie anywhere in its region, so the
    two fingers take the pieces of theirs centred where the spheres clear and the smallest
    piece is largest: by hand, at a quarter and three quarters of the 8.3 mm regions, pieces
    of 4.2 mm (a sixth of the chord), the centres 20.8 mm apart; the thumb keeps its third.
    On a 1.5 cm cube even the far ends of the 5 mm regions leave the centres 15 mm apart, and
    in the diagonal planes (a 21.2 mm chord, 7.1 mm regions) the centres are 14.1 mm + 7.1 mm
    x (t2 - t1) apart for fractions t1, t2 along the regions, which needs t2 - t1 >= 0.83: on
    the grid of eighths a fraction of 0 or 1, an end with no piece around it.  So every plane
    is refused for overlapping spheres.  On a 4 cm cube the
    middles fit (26.7 mm) and stay."""
    from itertools import combinations

    def closest(c):
        return min(np.linalg.norm(c.centres[i] - c.centres[j]) for i, j in combinations(range(3), 2))

    def within_regions(c):
        a, b = c.regions[:, 0], c.regions[:, 1]
        t = np.einsum("ij,ij->i", c.centres - a, b - a) / np.einsum("ij,ij->i", b - a, b - a)
        off = np.linalg.norm(a + t[:, None] * (b - a) - c.centres, axis=1)
        return bool(np.all((t >= -1e-9) & (t <= 1 + 1e-9)) and off.max() < 1e-9)

    small = box((0.025, 0.025, 0.025))
    up, down = face_with_normal(small, [0, 1, 0]), face_with_normal(small, [0, -1, 0])
    result = synthesize(scene_of({"b": small}), "b", R, faces=(up, up, down))
    square = [c for c in result.candidates if c.orientation == "natural"]
    assert square and all(closest(c) >= 2 * R - 1e-9 and within_regions(c) for c in result.candidates)
    for c in square:
        assert np.allclose(sorted(c.region_sizes), [0.025 / 6, 0.025 / 6, 0.025 / 3], atol=1e-9)
        assert math.isclose(closest(c), 0.025 * 5 / 6, rel_tol=1e-6)
        assert np.allclose(c.centres, c.regions.mean(axis=1))
    tiny = box((0.015, 0.015, 0.015))
    up, down = face_with_normal(tiny, [0, 1, 0]), face_with_normal(tiny, [0, -1, 0])
    result = synthesize(scene_of({"b": tiny}), "b", R, faces=(up, up, down))
    assert result.weeded.get("two fingertip spheres would overlap (centres closer than two radii)", 0) > 0
    assert result.candidates == [] and "overlap" in result.reason
    big = box((0.04, 0.04, 0.04))
    up, down = face_with_normal(big, [0, 1, 0]), face_with_normal(big, [0, -1, 0])
    natural = [c for c in synthesize(scene_of({"b": big}), "b", R, faces=(up, up, down)).candidates
               if c.orientation == "natural"]
    assert natural and all(math.isclose(closest(c), 2 / 3 * 0.04, rel_tol=1e-6) for c in natural)


def test_end_faces_of_a_prism_on_a_table_reachable_above_one_radius(robot):
    """A triangular prism lying on a side: a fingertip sphere touching an end face clears the
    table where the point is at least one radius up, so the reachable part of each end face is
    the similar triangle of height h - r: area A ((h - r) / h)^2 (a hand computation).  An
    unsnapped 2-D union once blocked one whole end face of this very prism."""
    from conftest import REPO

    from grasp_nodes.core.world import load_scene

    scene = load_scene(REPO / "tests" / "scenes" / "prism_ends.yaml", robot.lower, robot.upper)
    result = synthesize(scene, "target", R)
    solid = scene.object("target").solid
    h = float(np.ptp(solid.vertices[:, 2]))
    ends = [e for e in result.exposures if abs(e.normal[2]) < 1e-9 and len(solid.faces[e.index]) == 3]
    assert len(ends) == 2
    for e in ends:
        assert math.isclose(e.exposed_area, e.area * ((h - R) / h) ** 2, rel_tol=5e-3)
    assert result.candidates


def test_a_flat_frustum_cannot_be_held_and_the_reason_says_why():
    """A square frustum on a table, sides at 45 degrees: every free face's normal points up
    (z > 0), so no two or three of them oppose under mu = 0.5 (pairs need their normals
    126.9 degrees apart: 180 - 2 atan(0.5); these are at most 90 apart), and the bottom
    rests on the table.  No candidate, and the reason names the weeding, not a solve."""
    import scipy.spatial

    b, t, h = 0.03, 0.01, 0.02
    V = np.array([[x, y, 0.0] for x in (-b, b) for y in (-b, b)] + [[x, y, h] for x in (-t, t) for y in (-t, t)])
    tris = []
    for tri in scipy.spatial.ConvexHull(V).simplices:  # the hull's triangles, turned to face outwards
        n = np.cross(V[tri[1]] - V[tri[0]], V[tri[2]] - V[tri[0]])
        tris.append(tri if n @ (V[tri].mean(axis=0) - V.mean(axis=0)) > 0 else tri[::-1])
    poly = Polyhedron.from_triangles(V, np.array(tris))
    T = np.eye(4)
    T[:3, 3] = [0.6, 0.0, 0.4]
    table = box([0.6, 1.0, 0.05])
    T_table = np.eye(4)
    T_table[:3, 3] = [0.6, 0.0, 0.375]
    scene = scene_of({"frustum": poly, "table": table}, poses={"frustum": T, "table": T_table})
    normals = np.array(poly.normals)
    free = normals[:, 2] > -0.5
    pairwise = np.degrees(np.arccos(np.clip(normals[free] @ normals[free].T, -1, 1)))
    assert pairwise.max() < 180 - 2 * math.degrees(math.atan(0.5))  # the hand computation above
    result = synthesize(scene, "frustum", 0.01)
    assert result.candidates == []
    assert "none was left to solve" in result.reason and "cannot oppose" in result.reason, result.reason


@pytest.mark.parametrize("seed", range(12))
def test_exact_focus_is_the_best_focus_of_a_dense_grid(seed):
    """The exact focus (fig. 2.14) against a search over a 0.5 mm grid of foci, each edge's
    contact segment worked out here from the definition (the potential segment u0 +- mu d
    about the foot of the focus, cut by the edge's pieces): the value returned is the
    smallest segment at the focus returned, and no grid focus does better."""
    from grasp_nodes.core.stability.planar import Edge, focus_exact

    rng = np.random.default_rng(seed)
    edges = []
    for k in range(3):  # three lines about the origin, outward normals about 120 degrees apart
        ang = 2 * math.pi * k / 3 + rng.uniform(-0.4, 0.4)
        m = np.array([math.cos(ang), math.sin(ang)])
        t = np.array([-m[1], m[0]])
        P = rng.uniform(0.01, 0.03) * m
        lo, hi = -rng.uniform(0.01, 0.04), rng.uniform(0.01, 0.04)
        if rng.random() < 0.5:  # a non-convex face: two pieces with a gap
            cut = rng.uniform(lo + 0.004, hi - 0.004)
            segs = np.array([[lo, cut - 0.002], [cut + 0.002, hi]])
        else:
            segs = np.array([[lo, hi]])
        edges.append(Edge(P, t, m, segs, float(rng.uniform(0.2, 0.7))))

    def smallest(F):  # F (N, 2) foci -> (N,) smallest contact segment
        out = np.full(len(F), np.inf)
        for e in edges:
            rel = F - e.P
            u0, d = rel @ e.t, np.abs(rel @ e.m)
            size = np.zeros(len(F))
            for a, b in e.segs:
                size = np.maximum(size, np.minimum(b, u0 + e.mu * d) - np.maximum(a, u0 - e.mu * d))
            out = np.minimum(out, np.maximum(size, 0.0))
        return out

    bound = 0.1
    found = focus_exact(edges, bound)
    g = np.linspace(-bound, bound, 401)
    grid = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    best_on_grid = float(smallest(grid).max())
    assert found is not None and best_on_grid > 0
    focus, value = found
    assert np.abs(focus).max() <= bound + 1e-12
    assert value == pytest.approx(float(smallest(focus[None])[0]), abs=1e-9)
    assert value >= best_on_grid - 1e-9


def test_pool_reads_copies_in_the_order_a_sorted_insert_of_every_copy_gives():
    """The search's pool keeps each solved candidate once with its set's mappings and makes
    the relabelled copies only when certification reads them.  Against the plain way (every
    copy made at once and insorted by rank key, ties in arrival order): the same copies in
    the same order, the same n-th copy, and the same copies left after refusals, with many
    ties (a box: equal regions, approaches from either side of a level plane)."""
    from bisect import insort
    from itertools import permutations

    from grasp_nodes.core.stability.synthesizer import _Pool, _relabelled

    found = synthesize(scene_of({"b": box((0.05, 0.04, 0.03))}), "b", R, config=SynthesisConfig(max_candidates=60))
    canonical = {}
    for c in found.candidates:  # the solved candidates back on their canonical (sorted) sets
        key = tuple(sorted(c.faces))
        order = sorted(range(3), key=lambda i: (c.faces[i], i))
        canonical.setdefault(key, []).append(dataclasses.replace(
            c, faces=key, points=c.points[order], centres=c.centres[order], normals=c.normals[order],
            regions=c.regions[order], region_sizes=c.region_sizes[order],
            effective_friction=c.effective_friction[order], residual=float("nan"), certified=False))
    assert len(canonical) >= 3 and sum(map(len, canonical.values())) >= 10
    rng = np.random.default_rng(5)
    pool, plain = _Pool(), []
    takes = [(s, cands) for s, cands in canonical.items() for cands in (cands[::2], cands[1::2]) if cands]
    for k in rng.permutation(len(takes)):  # sets taken in some order, each in two visits
        s, cands = takes[k]
        mappings = sorted(set(permutations(s)))
        pool.add(cands, mappings)
        fresh = []
        for m in mappings:
            _relabelled(cands, m, fresh)
        for c in fresh:
            insort(plain, c, key=lambda x: x.rank_key())
    assert len(pool) == len(plain)
    for n in range(len(plain)):
        assert pool.nth(n).smallest_region == plain[n].smallest_region and pool.nth(n).priority == plain[n].priority
    refuse = {i for i in range(len(plain)) if rng.uniform() < 0.3}
    read = []

    def judge(c):  # the copies are read in rank order, each once: the k-th read is plain[k]
        k = len(read)
        read.append(c)
        same = (c.faces == plain[k].faces and np.array_equal(c.points, plain[k].points)
                and np.array_equal(c.regions, plain[k].regions) and np.array_equal(c.approach_from, plain[k].approach_from)
                and c.orientation == plain[k].orientation)
        assert same, f"copy {k} differs from the sorted list's"
        c.residual, c.certified = (1.0, False) if k in refuse else (0.0, True)
        return c.certified

    need = len(plain) // 2
    ok = pool.first_certified(need, judge)
    kept = [k for k in range(len(read)) if k not in refuse]
    assert len(ok) == need and len(kept) == need and ok == [read[k] for k in kept]
    pool.drop_refused()
    assert len(pool) == len(plain) - sum(k in refuse for k in range(len(read)))
    # what is left reads on from the same place: the copies not read yet, in order
    rest = pool.first_certified(len(pool), lambda c: True)
    assert [(c.faces, c.orientation) for c in rest[need:]] == [(c.faces, c.orientation) for c in plain[len(read):]]


def _random_rotations(rng, n):
    """n uniform rotation matrices (3, 3) (trimesh's, as test_meshes.py takes them)."""
    import trimesh

    return [trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3] for _ in range(n)]


def _pinch(tilt_deg: float):
    """A pen's pinch by hand: two fingertips on one side 93 mm apart, the thumb between them
    on the other, all in the plane z = 0, each inward normal tilted ``tilt_deg`` below that
    plane (the pen's faces slope up).  Three forces in equilibrium lie in the plane of their
    points, so here each must push along y: the grasp holds exactly when the tilt is inside
    the friction cone.  Points (3, 3) m, inward normals (3, 3)."""
    t = math.radians(tilt_deg)
    points = np.array([[-0.0467, 0.0045, 0.0], [0.0467, 0.0045, 0.0], [0.0, -0.0045, 0.0]])
    inward = np.array([[0.0, -math.cos(t), -math.sin(t)], [0.0, -math.cos(t), -math.sin(t)],
                       [0.0, math.cos(t), -math.sin(t)]])
    return points, inward


def test_the_certificate_holds_a_pinch_the_same_however_the_object_is_turned():
    """The certificate's cone is 0.9 mu shrunk to the circle inside a 12-sided pyramid on it:
    atan(0.9 * 0.5 * cos 15 deg) = 23.49 deg by hand.  A pinch whose normals tilt 23.3 deg is
    certified and one of 23.7 deg refused, at every one of 60 turns of the whole grasp.
    (Pyramids turned with the world gave either answer for either tilt, as they turned: their
    cone is between atan(0.45 cos 22.5 deg) = 22.6 deg and atan(0.45) = 24.2 deg along y.)"""
    from grasp_nodes.core.stability.certificate import certify

    mu, rng = 0.5, np.random.default_rng(5)
    limit = math.degrees(math.atan(0.9 * mu * math.cos(math.pi / 12)))
    assert limit == pytest.approx(23.49, abs=0.01)
    for tilt, holds in ((limit - 0.2, True), (limit + 0.2, False)):
        points, inward = _pinch(tilt)
        for R in _random_rotations(rng, 60):
            P, N = points @ R.T + rng.normal(scale=0.2, size=3), inward @ R.T
            cert = certify(P, N, mu, P.mean(axis=0), 0.07)
            assert cert.equilibrium == holds, (tilt, R)
            # and the independent LP on 12-sided pyramids of 0.9 mu, in the world's own axes
            if holds:
                assert equilibrium_by_linprog(P, N, mu, margin=0.9, sides=12)


def test_what_the_certificate_holds_the_independent_check_holds_too():
    """Random three-finger grasps on a 60 mm ball (normals off the surface's by up to 20 deg),
    each in a random turn of the world: every one the certificate holds passes the
    independent LP's check at 0.9 mu (12-sided pyramids in the world's axes), and every one
    the LP holds well inside the certificate's own cone (48-sided pyramids on 0.98 of
    0.9 mu cos 15 deg) the certificate holds too: it is exact in the plane of the contacts."""
    from grasp_nodes.core.stability.certificate import certify

    rng, mu = np.random.default_rng(11), 0.5
    held = both_inner = inner = 0
    for R in _random_rotations(rng, 150):
        d = rng.normal(size=(3, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        P = 0.03 * d
        N = -d + rng.uniform(0.0, 0.35) * rng.normal(size=(3, 3))
        N /= np.linalg.norm(N, axis=1, keepdims=True)
        P, N = P @ R.T, N @ R.T
        ok = certify(P, N, mu, np.zeros(3), 0.03).equilibrium
        if ok:
            held += 1
            assert equilibrium_by_linprog(P, N, mu, margin=0.9, sides=12)
        if equilibrium_by_linprog(P, N, mu, margin=0.9 * math.cos(math.pi / 12) * 0.98, sides=48):
            inner += 1
            both_inner += ok
    assert held >= 10 and inner >= 10
    assert both_inner == inner  # what holds well inside the certificate's cone, it holds
