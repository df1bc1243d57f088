"""Collision checking on cases computed by hand, and against an analytic sphere-box test."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SCENE_HEAD, write_scene

from grasp_nodes.core.collision import CollisionChecker
from grasp_nodes.core.geometry import rot_x, transform
from grasp_nodes.core.world import load_scene

HEADER = SCENE_HEAD


def _box(oid, size, xyz, rpy=(0, 0, 0)):
    return (f"  - id: {oid}\n    shape: box\n    size: {list(size)}\n"
            f"    pose: {{xyz: {list(map(float, xyz))}, rpy: {list(map(float, rpy))}}}\n")


@pytest.fixture(scope="module")
def hand_down(robot):
    """Arm with the flange pointing straight down at (0.5, 0, 0.5) m, fingers straight."""
    sols = robot.arm_ik(transform(rot_x(math.pi), [0.5, 0.0, 0.5]))
    assert sols
    return robot.full_q(sols[0], robot.hand_poses["straight"])


def _tip(robot, q, finger="left"):
    return robot.link_pose(q, f"{finger}_fingertip")[:3, 3]


def test_fingertip_pressing_into_a_box_top(tmp_path, robot, hand_down):
    r = robot.fingertip_radius
    p = _tip(robot, hand_down)
    depth = 0.003
    # A 1 cm block whose top face is (r - depth) below the fingertip centre.
    centre = p + [0, 0, -(r - depth) - 0.005]
    scene = load_scene(write_scene(tmp_path, HEADER + _box("block", (0.01, 0.01, 0.01), centre)), robot.lower, robot.upper)
    contacts = CollisionChecker(robot, scene).contacts(hand_down)
    assert {c.link for c in contacts} == {"left_fingertip"}
    c = max(contacts, key=lambda c: c.depth)
    assert c.other == "block"
    assert abs(c.depth - depth) < 1e-4
    assert np.allclose(c.normal, [0, 0, 1], atol=1e-3)  # from the block towards the fingertip
    assert np.linalg.norm(c.point[:2] - p[:2]) < 1e-3 and p[2] - r - 1e-3 <= c.point[2] <= p[2] - r + depth + 1e-3


def test_contact_normal_on_a_tilted_face(tmp_path, robot, hand_down):
    r = robot.fingertip_radius
    p = _tip(robot, hand_down)
    tilt = math.radians(30)
    n = np.array([0, -math.sin(tilt), math.cos(tilt)])  # top normal of a box rolled 30 deg about x
    depth, half = 0.002, 0.01
    centre = p - n * (r - depth + half)
    scene = load_scene(write_scene(tmp_path, HEADER + _box("w", (0.02, 0.02, 2 * half), centre, (tilt, 0, 0))),
                       robot.lower, robot.upper)
    contacts = [c for c in CollisionChecker(robot, scene).contacts(hand_down) if c.link == "left_fingertip"]
    assert contacts
    c = max(contacts, key=lambda c: c.depth)
    assert abs(c.depth - depth) < 1e-4
    assert np.allclose(c.normal, n, atol=1e-3)


def test_free_configuration_and_start_pose(robot, default_scene):
    checker = CollisionChecker(robot, default_scene)
    q0 = robot.full_q(default_scene.start_arm)
    assert checker.contacts(q0) == []
    assert not checker.in_collision(q0)


def test_wrist_inside_the_table(robot, default_scene):
    # Flange (= wrist centre, the link_5 sphere's centre) pointing down at mid-thickness
    # of the 5 cm table top: the sphere must move 2.5 cm plus its radius to get out.
    sols = robot.arm_ik(transform(rot_x(math.pi), [0.6, -0.3, 0.375]))
    assert sols
    q = robot.full_q(sols[0])
    checker = CollisionChecker(robot, default_scene)
    assert checker.in_collision(q)
    wrist = [c for c in checker.contacts(q) if c.link == "link_5" and c.other == "table"]
    radius = robot.collision["link_5"][0].dims[0]
    assert wrist and abs(max(c.depth for c in wrist) - (0.025 + radius)) < 1e-3
    assert abs(abs(wrist[0].normal[2]) - 1) < 1e-3


def test_fingertips_touching_each_other(robot, default_scene):
    # Both fingertips aimed 1 cm apart at the point midway between the left and right knuckles.
    kl = robot.fingers["left"].T_palm_base[:3, 3]
    kr = robot.fingers["right"].T_palm_base[:3, 3]
    m = 0.5 * (kl + kr) + [0, 0, 0.06]
    q_hand = robot.hand_ik(np.array([m + [0, 0.005, 0], m - [0, 0.005, 0],
                                     robot.finger_tip_in_palm("thumb", robot.hand_open[6:])]))
    q = robot.full_q(default_scene.start_arm, q_hand)
    contacts = CollisionChecker(robot, default_scene).contacts(q)
    tips = [c for c in contacts if {c.link, c.other} == {"left_fingertip", "right_fingertip"}]
    assert tips and tips[0].self_collision
    assert abs(tips[0].depth - (2 * robot.fingertip_radius - 0.01)) < 1e-4


def test_target_fingertip_contacts_are_asked_for_separately(tmp_path, robot, hand_down):
    r = robot.fingertip_radius
    p = _tip(robot, hand_down)
    scene = load_scene(write_scene(tmp_path, HEADER + _box("target", (0.01, 0.01, 0.01), p + [0, 0, -r + 0.002 - 0.005])),
                       robot.lower, robot.upper)
    checker = CollisionChecker(robot, scene)
    assert checker.in_collision(hand_down)
    assert not checker.in_collision(hand_down, target="target")
    assert checker.contacts(hand_down, target="target") == []
    tips = checker.fingertip_contacts(hand_down, "target")
    assert {c.link for c in tips} == {"left_fingertip"} and abs(max(c.depth for c in tips) - 0.002) < 1e-4


def _sphere_box_overlap(centre, radius, T_world_box, size):
    """Analytic: distance from the sphere centre to the box (in the box frame) below the radius."""
    local = T_world_box[:3, :3].T @ (centre - T_world_box[:3, 3])
    half = np.asarray(size) / 2
    d = np.linalg.norm(np.maximum(np.abs(local) - half, 0.0))
    return d < radius


def test_fingertip_collisions_agree_with_analytic_sphere_box(tmp_path, robot, hand_down, rng):
    p = _tip(robot, hand_down)
    size = (0.04, 0.03, 0.02)
    scene = load_scene(write_scene(tmp_path, HEADER + _box("b", size, p + [0.0, 0.0, -0.03], (0.2, -0.1, 0.4))),
                       robot.lower, robot.upper)
    checker = CollisionChecker(robot, scene)
    T_box = scene.object("b").T_world_object
    agree = hits = 0
    for _ in range(400):
        q = hand_down + np.concatenate([rng.normal(0, 0.03, 6), rng.normal(0, 0.3, 9)])
        q = np.clip(q, robot.lower, robot.upper)
        fk = {f: robot.link_pose(q, f"{f}_fingertip")[:3, 3] for f in ("left", "right", "thumb")}
        truth = {f"{f}_fingertip" for f, c in fk.items() if _sphere_box_overlap(c, robot.fingertip_radius, T_box, size)}
        found = {c.link for c in checker.fingertip_contacts(q, "b")}
        # Within a hair of touching either answer is right; count only clear cases.
        margin_ok = all(abs(np.linalg.norm(np.maximum(np.abs(T_box[:3, :3].T @ (c - T_box[:3, 3])) - np.array(size) / 2, 0))
                            - robot.fingertip_radius) > 1e-6 for c in fk.values())
        if margin_ok:
            assert found == truth
            agree += 1
            hits += bool(truth)
    assert agree > 350 and hits > 20


def test_batch_query_matches_single_queries(robot, default_scene, rng):
    checker = CollisionChecker(robot, default_scene)
    Q = rng.uniform(robot.lower, robot.upper, (200, 15))
    batch = checker.in_collision_batch(Q)
    single = np.array([checker.in_collision(q) for q in Q])
    contacts = np.array([bool(checker.contacts(q)) for q in Q])
    assert np.array_equal(batch, single) and np.array_equal(single, contacts)
    assert 0 < batch.sum() < len(Q)


def test_link_inside_a_non_convex_solid_is_found(tmp_path, robot, hand_down):
    # A thick L-shaped solid (non-convex) whose long arm swallows the left fingertip whole.
    p = _tip(robot, hand_down)
    s = 0.1
    outline = [(0, 0), (3 * s, 0), (3 * s, s), (s, s), (s, 3 * s), (0, 3 * s)]
    V = [[x, y, 0] for x, y in outline] + [[x, y, s] for x, y in outline]
    faces = [[5, 4, 3, 2, 1, 0], [6, 7, 8, 9, 10, 11]] + [[a, (a + 1) % 6, (a + 1) % 6 + 6, a + 6] for a in range(6)]
    origin = p - [2 * s, 0.5 * s, 0.5 * s]
    text = HEADER + (f"  - id: ell\n    shape: polyhedron\n    vertices: {V}\n    faces: {faces}\n"
                     f"    pose: {{xyz: {list(map(float, origin))}, rpy: [0, 0, 0]}}\n")
    scene = load_scene(write_scene(tmp_path, text), robot.lower, robot.upper)
    assert not scene.object("ell").local.is_convex()
    checker = CollisionChecker(robot, scene)
    tip = [c for c in checker.contacts(hand_down) if c.link == "left_fingertip"]
    assert tip and tip[0].depth > 0.03
    assert checker.in_collision(hand_down)


def test_the_bounding_sphere_prefilter_drops_no_contact(tmp_path, robot, hand_down, rng):
    """Before FCL is asked, a primitive must meet an object's box and its bounding sphere.
    With the sphere test made vacuous (an infinite radius) every configuration gives the same
    contacts, link by link and point by point, on a round mesh and a box, for 300 hand poses
    scattered about them; and the test does skip pairs (a sphere cuts off its box's corners)."""
    import trimesh

    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.04)
    ball.export(str(tmp_path / "ball.stl"))
    p = _tip(robot, hand_down)
    text = HEADER + (f"  - id: ball\n    shape: mesh\n    file: ball.stl\n"
                     f"    pose: {{xyz: {list(map(float, p + [0.0, 0.0, -0.03]))}, rpy: [0, 0, 0]}}\n"
                     + _box("slab", (0.04, 0.08, 0.02), p + [0.065, 0.0, -0.02]))
    scene = load_scene(write_scene(tmp_path, text), robot.lower, robot.upper)
    checker = CollisionChecker(robot, scene)
    vacuous = CollisionChecker(robot, scene)
    vacuous._obj_radius = np.full_like(vacuous._obj_radius, np.inf)
    skipped, touched = 0, set()
    for _ in range(300):
        q = hand_down + rng.normal(scale=[0.08] * 6 + [0.3] * 9)
        q = np.clip(q, robot.lower, robot.upper)
        T = checker.primitive_poses(q)
        skipped += len(vacuous._candidates(T)) - len(checker._candidates(T))
        ours, theirs = checker.contacts(q), vacuous.contacts(q)
        touched |= {c.other for c in ours}
        assert [(c.link, c.other) for c in ours] == [(c.link, c.other) for c in theirs]
        for a, b in zip(ours, theirs):
            assert np.array_equal(a.point, b.point) and a.depth == b.depth
        assert checker.in_collision(q) == vacuous.in_collision(q)
    assert skipped > 0 and {"ball", "slab"} <= touched  # the poses do touch both
