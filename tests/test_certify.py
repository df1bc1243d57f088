"""The vectorised free-space certificate (core/certify.py) against FCL's own distance and
collision queries, and the path-piece check built on it against dense exact sampling."""

from __future__ import annotations

import fcl
import numpy as np
import pytest
from shapes import box, prism, scene_of

from grasp_nodes.core.collision import CollisionChecker
from grasp_nodes.core.cspace.planner import first_free_piece, pieces_free
from grasp_nodes.core.geometry import rot_x, rot_z, transform

L_OUTLINE = [[0, 0], [0.2, 0], [0.2, 0.06], [0.06, 0.06], [0.06, 0.2], [0, 0.2]]  # non-convex


def _pose(R, xyz):
    return transform(R, xyz)


@pytest.fixture(scope="module")
def convex_scene():
    objects = {"tilted_box": box([0.25, 0.1, 0.3]), "wedge": prism([[0, 0], [0.2, 0], [0, 0.15]], 0.2),
               "slab": box([0.3, 0.4, 0.05])}
    poses = {"tilted_box": _pose(rot_z(0.6) @ rot_x(0.4), [0.45, 0.25, 0.55]),
             "wedge": _pose(rot_z(-0.8), [0.35, -0.35, 0.35]), "slab": _pose(np.eye(3), [0.6, 0.0, 0.1])}
    return scene_of(objects, poses=poses)


@pytest.fixture(scope="module")
def l_scene():
    return scene_of({"ell": prism(L_OUTLINE, 0.25)}, poses={"ell": _pose(rot_z(0.3), [0.4, 0.1, 0.45])})


def _fcl_primitive(p):
    if p.kind == "box":
        return fcl.Box(*p.dims)
    if p.kind == "cylinder":
        return fcl.Cylinder(p.dims[0], p.dims[1])
    return fcl.Sphere(p.dims[0])


def _fcl_object(o):
    """The object as FCL's convex shape, built here from the vertices and faces."""
    flat = []
    for f in o.solid.faces:
        flat += [len(f)] + list(f)
    return fcl.CollisionObject(fcl.Convex(o.solid.vertices.copy(), len(o.solid.faces), np.array(flat, dtype=np.int64)),
                               fcl.Transform())


def _near_configs(robot, rng, n):
    """Random arm configurations; the hand open, each finger joint moved by up to 0.4 rad
    (fingers over their whole range collide with each other nearly always)."""
    q = robot.lower + rng.random((n, len(robot.lower))) * (robot.upper - robot.lower)
    q[:, 6:] = np.clip(robot.hand_open + rng.uniform(-0.4, 0.4, (n, 9)), robot.lower[6:], robot.upper[6:])
    return q


def test_object_clearance_never_exceeds_fcl_distance(robot, convex_scene, rng):
    checker = CollisionChecker(robot, convex_scene)
    Q = _near_configs(robot, rng, 800)
    clear_obj, _ = checker.certified_clearance(Q)
    prims = [p for link in robot.link_names for p in robot.collision[link]]
    objs = [_fcl_object(o) for o in convex_scene.objects]
    proved = 0
    for q, c in zip(Q, clear_obj):
        T = robot.fk(q)
        true = np.inf
        for p in prims:
            Tp = T[robot.link_index[p.link]] @ p.T_link_shape
            po = fcl.CollisionObject(_fcl_primitive(p), fcl.Transform(Tp[:3, :3], Tp[:3, 3]))
            for o in objs:
                true = min(true, fcl.distance(po, o, fcl.DistanceRequest(), fcl.DistanceResult()))
        assert c <= max(true, 0.0) + 1e-6, (q, c, true)
        proved += c > 0
    # The certificate is of use: it proves most of these (mostly free) configurations.
    assert proved > 0.5 * len(Q)


def test_self_clearance_never_exceeds_fcl_distance(robot, convex_scene, rng):
    checker = CollisionChecker(robot, convex_scene)
    Q = _near_configs(robot, rng, 300)
    _, clear_self = checker.certified_clearance(Q)
    prims = [p for link in robot.link_names for p in robot.collision[link]]
    pairs = checker.certificate.self_pairs
    for q, row in zip(Q, clear_self):
        T = robot.fk(q)
        objs = []
        for p in prims:
            Tp = T[robot.link_index[p.link]] @ p.T_link_shape
            objs.append(fcl.CollisionObject(_fcl_primitive(p), fcl.Transform(Tp[:3, :3], Tp[:3, 3])))
        for (i, j), c in zip(pairs, row):
            if c > 0:
                true = fcl.distance(objs[i], objs[j], fcl.DistanceRequest(), fcl.DistanceResult())
                assert c <= true + 1e-6, (q, prims[i].link, prims[j].link, c, true)


@pytest.mark.parametrize("scene_name", ["convex_scene", "l_scene"])
def test_batch_answers_equal_fcl_one_by_one(robot, scene_name, request, rng):
    scene = request.getfixturevalue(scene_name)
    checker = CollisionChecker(robot, scene)
    Q = _near_configs(robot, rng, 1500)
    batch = checker.in_collision_batch(Q)
    single = np.array([checker.in_collision(q) for q in Q])  # FCL for every pair, no certificate
    assert (batch == single).all()
    assert 0 < single.sum() < len(Q)


def test_pieces_free_never_passes_a_piece_dense_sampling_finds_colliding(robot, l_scene, rng):
    checker = CollisionChecker(robot, l_scene)
    A = _near_configs(robot, rng, 120)
    B = A + rng.normal(scale=0.25, size=A.shape)
    B = np.clip(B, robot.lower, robot.upper)
    ok = pieces_free(checker, A, B, 0.01)
    dense_hit = []
    for a, b in zip(A, B):
        n = int(np.ceil(np.abs(b - a) @ robot.joint_reach / 0.002)) + 1  # 2 mm of motion
        dense_hit.append(any(checker.in_collision(a + t * (b - a)) for t in np.linspace(0, 1, n)))
    dense_hit = np.array(dense_hit)
    assert not (ok & dense_hit).any()
    assert ok.sum() > 0 and dense_hit.sum() > 0


def test_first_free_piece_is_the_first_piece_pieces_free_passes(robot, l_scene, rng):
    checker = CollisionChecker(robot, l_scene)
    for a in _near_configs(robot, rng, 30):
        if checker.in_collision(a):
            continue
        ends = np.clip(a + rng.normal(scale=0.4, size=(6, 15)), robot.lower, robot.upper)
        ok = pieces_free(checker, np.repeat(a[None], 6, axis=0), ends, 0.01)
        m = first_free_piece(checker, a, ends, 0.01)
        assert m == (int(np.argmax(ok)) if ok.any() else None)


def _surface_samples(p) -> np.ndarray:
    """Points (N, 3) on the primitive in its own frame: box corners, cylinder rims, sphere poles."""
    if p.kind == "box":
        return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * np.asarray(p.dims) / 2
    if p.kind == "cylinder":
        r, h = p.dims
        a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        return np.array([[r * np.cos(t), r * np.sin(t), z] for t in a for z in (-h / 2, h / 2)])
    return np.vstack([np.eye(3), -np.eye(3)]) * p.dims[0]


def test_joint_reach_bounds_how_far_any_robot_point_moves(robot, rng):
    """Along a straight joint-space piece, no point of any primitive moves further than
    abs(dq) @ joint_reach: checked by following sampled points through FK in small steps."""
    prims = [p for link in robot.link_names for p in robot.collision[link]]
    local = [np.c_[_surface_samples(p), np.ones(len(_surface_samples(p)))] @ p.T_link_shape.T for p in prims]
    for _ in range(40):
        a = robot.lower + rng.random(15) * (robot.upper - robot.lower)
        b = np.clip(a + rng.normal(scale=0.5, size=15), robot.lower, robot.upper)
        T = robot.fk_batch(a + np.linspace(0, 1, 200)[:, None] * (b - a))  # (200, L, 4, 4)
        travelled = 0.0
        for p, pts in zip(prims, local):
            world = T[:, robot.link_index[p.link]] @ pts.T  # (200, 4, N)
            travelled = max(travelled, float(np.linalg.norm(np.diff(world[:, :3], axis=0), axis=1).sum(axis=0).max()))
        assert travelled <= np.abs(b - a) @ robot.joint_reach + 1e-9


def test_pairs_whose_joints_do_not_move_are_computed_once_with_the_same_answer(robot, convex_scene, rng):
    """A batch with the hand fixed (a transit): the self-collision gaps the checker computes
    once for the whole batch equal those computed configuration by configuration."""
    checker = CollisionChecker(robot, convex_scene)
    Q = _near_configs(robot, rng, 50)
    Q[:, 3:] = Q[0, 3:]  # wrist and fingers fixed: every hand pair's relative pose is constant
    _, batch = checker.certified_clearance(Q)
    one_by_one = np.vstack([checker.certified_clearance(q[None])[1] for q in Q])
    assert np.allclose(batch, one_by_one, atol=1e-12)
