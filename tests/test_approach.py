"""The approach into the grasp (report chapter 4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yourdfpy
from conftest import REPO
from independent import links_inside_objects

from grasp_nodes.core.approach import plan_approach
from grasp_nodes.core.approach.direction import DirectionSearch, wrist_frame
from grasp_nodes.core.approach.straight_line import open_around
from grasp_nodes.core.collision import CollisionChecker
from grasp_nodes.core.errors import ResultCode
from grasp_nodes.core.feasibility import feasible_grasp, wrist_stage
from grasp_nodes.core.feasibility.ideal import HandGeometry, uncrossed
from grasp_nodes.core.geometry import transform
from grasp_nodes.core.polyhedron import Polyhedron
from grasp_nodes.core.stability import synthesize
from grasp_nodes.core.stability.synthesizer import contacts_in_plane
from grasp_nodes.core.types import Rejection
from grasp_nodes.core.world import Scene, SceneObject, load_scene


def _top_grasp(robot, scene, target="target"):
    t = scene.object(target).solid
    px, mx = (int(np.argmax(t.normals @ v)) for v in ([1, 0, 0], [-1, 0, 0]))
    up = np.array([0.0, 0.0, 1.0])
    cand = contacts_in_plane(scene, target, robot.fingertip_radius, (px, px, mx), up, up)
    checker = CollisionChecker(robot, scene)
    g = feasible_grasp(robot, scene, checker, target, uncrossed(cand, HandGeometry.of(robot)))
    assert not isinstance(g, Rejection), g
    return checker, g


def test_obstacle_above_tilts_the_approach(robot):
    scene = load_scene(REPO / "tests" / "scenes" / "obstacle_above.yaml", robot.lower, robot.upper)
    _, g = _top_grasp(robot, scene)
    frame = wrist_frame(robot, scene.T_world_base, g.q)
    search = DirectionSearch(scene, frame)
    assert not search.cylinder_clear(frame.direction(0.0, 0.0))  # straight back out hits the shelf
    theta, phi, d, clear = search.search(5.0)
    assert phi > 0 and clear >= search.length
    assert search.cylinder_clear(d)  # the exact cylinder agrees the chosen direction is clear
    # The report's grown objects overcompensate: some directions it refuses are in fact clear.
    _, _, grown, exact = search.clear_map(10.0)
    refused = grown < search.length
    assert (refused & (exact >= search.length)).any()
    assert not ((~refused) & (exact < search.length)).any()  # but it never accepts a blocked one


def test_grown_clear_distance_by_hand():
    box = Polyhedron.box([0.2, 0.2, 0.2])
    scene = Scene("t", REPO / "t.yaml", 0.5, np.eye(4), np.zeros(6),
                  [SceneObject("b", "box", box, transform(np.eye(3), [1.0, 0, 0]), size=np.array([0.2, 0.2, 0.2]))])
    from grasp_nodes.core.approach.direction import WristFrame

    frame = WristFrame(np.eye(4), 0.05)
    s = DirectionSearch(scene, frame, 0.14)
    # Along +x the grown box (face at 0.9 - 0.05) is 0.85 m away; along -x nothing.
    assert math.isclose(s.clear_distance_grown(np.array([1.0, 0, 0])), 0.85, abs_tol=1e-12)
    assert s.clear_distance_grown(np.array([-1.0, 0, 0])) == 1.0
    assert math.isclose(s.clear_distance_exact(np.array([1.0, 0, 0])), 0.9, abs_tol=0.002)


def test_open_around_by_hand():
    box = Polyhedron.box([0.1, 0.1, 0.1])  # faces at +-0.05
    tip = np.array([0.0, 0.04, 0.0])  # inside the box
    o = open_around(box, tip, np.array([0.0, 1.0, 0.0]), clearance=0.02)
    assert math.isclose(o, 0.05 + 0.02 - 0.04, abs_tol=1e-6)
    assert open_around(box, tip, np.array([0.0, 1.0, 0.0]), clearance=0.02, limit=0.01) is None


def test_open_around_a_non_convex_solid_with_its_hull(rng):
    """On a non-convex solid a tip at least the clearance outside a hull plane is outside
    without the per-triangle tests: the openings are those without the hull, and trimesh
    puts each opened tip outside the grown solid and a micrometre less open inside it."""
    import trimesh

    from grasp_nodes.core.certify import hull_planes

    bar = trimesh.creation.box(extents=[0.1, 0.04, 0.04], transform=transform(np.eye(3), [0.05, 0, 0.02]))
    post = trimesh.creation.box(extents=[0.02, 0.07, 0.07], transform=transform(np.eye(3), [0.01, 0.015, 0.035]))
    m = trimesh.boolean.union([bar, post])
    ell = Polyhedron.from_triangles(m.vertices, m.faces)
    assert not ell.is_convex()
    hull = hull_planes(ell.vertices)
    opened = 0
    for _ in range(60):
        tip = rng.uniform([-0.02, -0.04, -0.02], [0.12, 0.08, 0.09])
        outward = rng.normal(size=3)
        outward /= np.linalg.norm(outward)
        a = open_around(ell, tip, outward, 0.015, limit=0.15)
        assert a == open_around(ell, tip, outward, 0.015, limit=0.15, hull=hull)
        if a:
            opened += 1
            for o, outside in ((a, True), (a - 1e-6, False)):
                p = tip + o * outward
                # trimesh's distance to every triangle (its pruned query can come out long)
                d = np.linalg.norm(trimesh.triangles.closest_point(m.triangles, np.repeat(p[None], len(m.faces), 0)) - p,
                                   axis=1).min()
                assert (not m.contains(p[None])[0] and d >= 0.015 - 1e-9) == outside, (tip, outward, o, d)
    assert opened >= 10


def _ell(stem: float):
    """An L: a bar with a stem sticking out sideways (+y) and up at one end, one solid."""
    import trimesh

    bar = trimesh.creation.box(extents=[0.1, 0.04, 0.04], transform=transform(np.eye(3), [0.05, 0, 0.02]))
    post = trimesh.creation.box(extents=[0.02, 0.04 + stem, 0.07], transform=transform(np.eye(3), [0.01, stem / 2, 0.035]))
    m = trimesh.boolean.union([bar, post])
    poly = Polyhedron.from_triangles(m.vertices, m.faces)
    return Scene("L", REPO / "L.yaml", 0.5, np.eye(4), np.array([0, 1.5708, -1.5708, 0, 0, 0]),
                 [SceneObject("L", "mesh", poly, transform(np.eye(3), [0.5, 0.0, 0.7]))])


@pytest.mark.parametrize("stem,opens", [(0.03, True), (0.12, False)])
def test_example_2_thumb_opens_around_the_stem(robot, stem, opens):
    # Fig. 4.7: coming in at 45 degrees from the stem's side, the thumb (on the bar's +y face)
    # must open around the stem; a long stem is more than the thumb can clear.
    scene = _ell(stem)
    solid = scene.object("L").solid

    def face(n, xmin):
        ks = [k for k in range(len(solid.faces)) if solid.normals[k] @ n > 0.99
              and solid.vertices[solid.faces[k]][:, 0].min() >= xmin - 1e-9]
        return max(ks, key=lambda k: solid.areas[k])

    up = np.array([0.0, 0.0, 1.0])
    cand = contacts_in_plane(scene, "L", robot.fingertip_radius, (face([0, -1, 0], 0.5), face([0, -1, 0], 0.5),
                                                                   face([0, 1, 0], 0.52)), up, up)
    checker = CollisionChecker(robot, scene)
    g = feasible_grasp(robot, scene, checker, "L", uncrossed(cand, HandGeometry.of(robot)))
    assert not isinstance(g, Rejection), g
    out = plan_approach(robot, scene, checker, "L", g.q, g.candidate, direction=(math.pi / 2, math.radians(45)))
    if opens:
        assert not isinstance(out, Rejection), out
        assert out.opening[:, 2].max() > stem  # the thumb opened past the stem
        assert np.allclose(out.q[-1], g.q)
    else:
        assert isinstance(out, Rejection) and out.code == ResultCode.FINGER_CANNOT_OPEN


def test_default_scene_approach_is_free_and_ends_on_the_contacts(robot, default_scene, rng):
    # The grasp the whole walk chooses (its wrist stage alone may choose one without an approach).
    from grasp_nodes.core.cspace.puma_map import load_or_build
    from grasp_nodes.core.pipeline import plan_grasp

    checker = CollisionChecker(robot, default_scene)
    plan = plan_grasp(robot, default_scene, load_or_build(robot, REPO / "build" / "cache"), "block_a", checker=checker)
    out = plan_approach(robot, default_scene, checker, "block_a", plan.final_state, plan.candidate)
    assert not isinstance(out, Rejection), out
    assert np.allclose(out.q[-1], plan.final_state)
    assert np.all(out.q >= robot.lower - 1e-9) and np.all(out.q <= robot.upper + 1e-9)
    urdf = yourdfpy.URDF.load(str(robot.urdf_path))
    skip = {(f"{f}_fingertip", "block_a") for f in ("left", "right", "thumb")}
    for q in out.q[::3]:
        assert links_inside_objects(urdf, default_scene, q, rng, tol=1e-3, skip=skip) == []
    # Fingertips by yourdfpy's FK: never inside the target by more than 1 mm, on their contacts at the end.
    solid = default_scene.object("block_a").solid
    for k, q in enumerate(out.q):
        urdf.update_cfg(q)
        for f in ("left", "right", "thumb"):
            c = (default_scene.T_world_base @ urdf.get_transform(f"{f}_fingertip", "base_link"))[:3, 3]
            depth = np.min(solid.offsets + robot.fingertip_radius - solid.normals @ c)
            assert depth < 1e-3, (k, f, depth)


def test_example_1_local_control_moves_the_wrist_off_the_block(robot, rng):
    # Fig. 4.4: the straight approach would brush the block beside the target; eq. 3.12 with
    # the fingertips held moves the wrist away from it and the approach ends free.
    from grasp_nodes.core.approach import ApproachConfig
    from grasp_nodes.core.feasibility.pushout import PushConfig

    scene = load_scene(REPO / "tests" / "scenes" / "fig_4_4.yaml", robot.lower, robot.upper)
    checker = CollisionChecker(robot, scene)
    contacts = synthesize(scene, "target", robot.fingertip_radius)
    w = wrist_stage(robot, scene, "target", contacts.candidates[:12], checker=checker)
    assert w.grasp is not None
    rigid = plan_approach(robot, scene, checker, "target", w.grasp.q, w.grasp.candidate,
                          ApproachConfig(push=PushConfig(max_iterations=0)))
    assert isinstance(rigid, Rejection) and rigid.code == ResultCode.APPROACH_COLLIDES  # without local control it hits the block
    out = plan_approach(robot, scene, checker, "target", w.grasp.q, w.grasp.candidate)
    assert not isinstance(out, Rejection), out
    assert out.pushes.sum() > 0
    P = out.T_world_palm[:, :3, 3]
    straight = P[0] + np.outer(np.linspace(0, 1, len(P)), P[-1] - P[0])
    block_x = scene.object("block").T_world_object[0, 3]
    k = int(np.argmax(np.linalg.norm(P - straight, axis=1)))
    assert np.linalg.norm(P[k] - straight[k]) > 0.002
    assert np.sign(P[k, 0] - straight[k, 0]) == -np.sign(block_x - P[k, 0])  # away from the block
    urdf = yourdfpy.URDF.load(str(robot.urdf_path))
    skip = {(f"{f}_fingertip", "target") for f in ("left", "right", "thumb")}
    for q in out.q[::2]:
        assert links_inside_objects(urdf, scene, q, rng, tol=1e-3, skip=skip) == []


def test_a_finger_flipping_its_elbow_between_steps_is_checked_on_the_way(robot):
    """Two approach steps with the same palm and fingertips, the left finger's elbow on
    either side (finger_ik's two solutions): its middle link swings through what is beside
    it while tip and palm stay.  A 6 mm pin where yourdfpy puts that link halfway between
    the steps, clear of both ends, is found by densify_segment.  (Checking only the
    fingertips' and the palm's motion inserted no point between the two and passed it.)"""
    from grasp_nodes.core.approach.straight_line import densify_segment

    a_left = np.array([0.5, 0.4, 1.2])
    tip = robot.finger_tip_in_palm("left", a_left)
    b_left = next(s for s in robot.finger_ik("left", tip, a_left) if abs(s[2] - a_left[2]) > 1.0)
    q_a = robot.full_q(np.array([0.0, 1.5708, -1.5708, 0.0, 0.0, 0.0]))
    q_b = q_a.copy()
    q_a[6:9], q_b[6:9] = a_left, b_left
    urdf = yourdfpy.URDF.load(str(robot.urdf_path))
    names = list(urdf.actuated_joint_names)
    urdf.update_cfg(dict(zip(names, (q_a + q_b) / 2)))
    mid = urdf.get_transform("left_link_3", "base_link")[:3, 3]  # base = world here
    post = Polyhedron.box([0.006] * 3)
    scene = Scene("flip", REPO / "flip.yaml", 0.5, np.eye(4), q_a[:6],
                  [SceneObject("post", "box", post, transform(np.eye(3), mid), size=np.full(3, 0.006)),
                   SceneObject("target", "box", Polyhedron.box([0.05] * 3), transform(np.eye(3), [1.5, 0, 0]),
                               size=np.full(3, 0.05))])
    checker = CollisionChecker(robot, scene)
    assert not checker.contacts(q_a) and not checker.contacts(q_b)  # both steps are clear
    assert checker.contacts((q_a + q_b) / 2)  # the link passes through the post halfway
    out = densify_segment(robot, checker, "target", q_a, q_b, 0.005)
    assert isinstance(out, Rejection) and out.code == ResultCode.APPROACH_COLLIDES and "post" in out.reason


def test_a_wrist_turned_over_between_steps_is_refused(robot, default_scene):
    """Two approach steps that are one hand pose on two of the Puma's IK branches (joints 4
    and 6 turned by pi, joint 5 to minus itself): by yourdfpy every link is where it was, to
    1e-9 m, so where the links are at the two steps says nothing, yet halfway the fingertips
    are far from there (over 5 cm: the hand swings round through whatever is near).  The
    approach's interpolation refuses such a segment with APPROACH_NO_IK instead of taking it
    unchecked (a held-out spray bottle's plan put a fingertip 15 mm into its target so)."""
    from grasp_nodes.core.approach.straight_line import densify_segment

    q_a = robot.full_q(np.array([0.0, 1.5708, -1.5708, -1.0, 0.6, -1.0]))
    q_b = q_a.copy()
    q_b[3:6] = [-1.0 + math.pi, -0.6, -1.0 + math.pi]
    urdf = yourdfpy.URDF.load(str(robot.urdf_path))
    names = list(urdf.actuated_joint_names)

    def tip(q):
        urdf.update_cfg(dict(zip(names, q)))
        return np.array([urdf.get_transform(f"{f}_fingertip", "base_link")[:3, 3] for f in ("left", "right", "thumb")])

    assert np.abs(tip(q_a) - tip(q_b)).max() < 1e-9
    assert np.linalg.norm(tip((q_a + q_b) / 2) - tip(q_a), axis=1).max() > 0.05
    checker = CollisionChecker(robot, default_scene)
    assert not checker.contacts(q_a) and not checker.contacts(q_b)
    out = densify_segment(robot, checker, "block_a", q_a, q_b, 0.005)
    assert isinstance(out, Rejection) and out.code == ResultCode.APPROACH_NO_IK and "IK branch" in out.reason
    # An ordinary step (each joint a hundredth of a radian) is interpolated and kept.
    step = densify_segment(robot, checker, "block_a", q_a, q_a + 0.01, 0.005)
    assert not isinstance(step, Rejection) and np.allclose(step[-1], q_a + 0.01)


def test_a_failure_at_the_contacts_costs_a_few_steps(robot, default_scene, monkeypatch):
    """Approaches fail where the fingers close round the target, so the steps are made from
    the contacts outwards: the first segment checked is the one into the grasp, and when it
    fails the approach is refused after the far end and two steps per build (coarse, then
    fine) are placed (the whole builds place 30 and 59 on this grasp)."""
    import grasp_nodes.core.approach.straight_line as sl
    from grasp_nodes.core.cspace.puma_map import load_or_build
    from grasp_nodes.core.pipeline import plan_grasp

    checker = CollisionChecker(robot, default_scene)
    plan = plan_grasp(robot, default_scene, load_or_build(robot, REPO / "build" / "cache"), "block_a", checker=checker)
    assert plan.ok
    placed, ends = [], []
    real_place = sl._place_hand
    monkeypatch.setattr(sl, "_place_hand", lambda *a: (placed.append(1), real_place(*a))[1])

    def failing(robot_, checker_, object_id, a, b, resolution):
        ends.append(b)
        return Rejection("approach", ResultCode.APPROACH_COLLIDES, "a point between approach steps collides (test)")

    monkeypatch.setattr(sl, "densify_segment", failing)
    out = plan_approach(robot, default_scene, checker, "block_a", plan.final_state, plan.candidate)
    assert isinstance(out, Rejection) and out.code == ResultCode.APPROACH_COLLIDES
    assert len(ends) == 2 and all(np.array_equal(b, plan.final_state) for b in ends)  # coarse, then fine: into the grasp
    assert len(placed) == 1 + 2 + 2


def test_an_arm_branch_left_behind_is_told_by_a_peer_walk(robot, rng):
    """``_branch_left_behind`` says no continuous arm motion joins a grasp to its approach's
    far end when the far end's nearest IK solution is on another shoulder or elbow branch and
    the grasp's branch has no solution there within the limits.  roboticstoolbox's closed-form
    IK walked along the wrist centre's line in 1 mm steps, on the grasp's configuration letters
    (either wrist), finds a point where that branch is outside the joint limits in every such
    case (177 of 3000 random grasps and 14 cm lines had a far end so)."""
    from grasp_nodes.core.approach.straight_line import _branch_left_behind

    rtb = pytest.importorskip("roboticstoolbox")
    puma = rtb.models.DH.Puma560()
    lo, hi = robot.lower[:6], robot.upper[:6]

    def fits(q) -> bool:  # some representative of each angle within our limits
        return all(any(lo[k] - 1e-9 <= v + 2 * math.pi * m <= hi[k] + 1e-9 for m in range(-2, 3)) for k, v in enumerate(q))

    def letters_of(q_arm, T) -> str:  # the peer's shoulder and elbow letters of one solution
        for cfg in ("lun", "luf", "ldn", "ldf", "run", "ruf", "rdn", "rdf"):
            sol = puma.ikine_a(T, config=cfg)
            if sol.success and np.allclose(np.angle(np.exp(1j * (sol.q - q_arm))), 0.0, atol=1e-6):
                return cfg[:2]
        raise AssertionError(f"no configuration letters reproduce {q_arm}")

    told = kept = 0
    w_len = 0.14
    for _ in range(400):
        q_grasp = rng.uniform(lo, hi)
        T_grasp = robot.arm_fk(q_grasp)
        w_dir = rng.normal(size=3)
        w_dir /= np.linalg.norm(w_dir)
        T_far = T_grasp.copy()
        T_far[:3, 3] += w_len * w_dir
        sols = robot.arm_ik(T_far, q_grasp)
        if not sols:
            continue
        left = _branch_left_behind(robot, np.eye(4), robot.full_q(q_grasp), robot.full_q(sols[0]), T_grasp, w_dir,
                                   w_len, np.array([0.0, 0.0, 1.0]), 0.0, 0.005)
        if left:
            letters = letters_of(q_grasp, T_grasp)
            outside = False
            for lam in np.linspace(0.0, w_len, 141):
                T = T_grasp.copy()
                T[:3, 3] += lam * w_dir
                ok = [fits(s.q) for s in (puma.ikine_a(T, config=letters + w) for w in "nf") if s.success]
                if not any(ok):
                    outside = True
                    break
            assert outside, (q_grasp, w_dir)
            told += 1
        else:
            kept += 1
    assert told >= 10 and kept >= 100, (told, kept)
