"""FK, Jacobians and IK of the robot model against independent computations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from grasp_nodes.core.errors import NoIKSolutionError
from grasp_nodes.core.robot import FINGERS


def _random_q(robot, rng, n=None):
    return rng.uniform(robot.lower, robot.upper, None if n is None else (n, 15))


def test_fk_all_links_matches_yourdfpy(robot, rng):
    import yourdfpy

    ref = yourdfpy.URDF.load(str(robot.urdf_path))
    for _ in range(20):
        q = _random_q(robot, rng)
        ref.update_cfg(dict(zip(robot.joint_names, q)))
        T = robot.fk(q)
        for i, link in enumerate(robot.link_names):
            assert np.abs(ref.get_transform(link, "base_link") - T[i]).max() < 1e-10, link


def test_batch_fk_equals_single_fk(robot, rng):
    Q = _random_q(robot, rng, 64)
    TB = robot.fk_batch(Q)
    for b in range(0, 64, 7):
        assert np.allclose(TB[b], robot.fk(Q[b]), atol=1e-12)


@pytest.mark.parametrize("link,point", [("flange", (0, 0, 0)), ("link_3", (0.02, 0.3, 0.15)),
                                        ("left_fingertip", (0, 0, 0)), ("thumb_link_2", (0.0, 0.01, 0.03))])
def test_jacobian_matches_finite_differences(robot, rng, link, point):
    h = 1e-6
    for _ in range(10):
        q = _random_q(robot, rng)
        J = robot.jacobian(q, link, point)
        T0 = robot.link_pose(q, link)
        p0 = T0[:3, :3] @ point + T0[:3, 3]
        for j in range(15):
            dq = np.zeros(15)
            dq[j] = h
            T1 = robot.link_pose(q + dq, link)
            p1 = T1[:3, :3] @ point + T1[:3, 3]
            dR = T1[:3, :3] @ T0[:3, :3].T  # small rotation ~ I + [w]x h
            w = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / (2 * h)
            assert np.allclose(J[:3, j], (p1 - p0) / h, atol=1e-5), (link, j)
            assert np.allclose(J[3:, j], w, atol=1e-5), (link, j)


def test_point_jacobians_match_finite_differences(robot, rng):
    # Several points on several links at once (the push-out's batch) against central
    # differences of the points' positions under FK.
    h = 1e-6
    names = ["right_fingertip", "left_link_2", "thumb_fingertip", "link_3", "palm", "base_link"]
    links = np.array([robot.link_index[n] for n in names])
    local = rng.normal(scale=0.05, size=(len(names), 3))
    for _ in range(5):
        q = _random_q(robot, rng)
        T = robot.fk(q)
        points = np.einsum("nij,nj->ni", T[links, :3, :3], local) + T[links, :3, 3]
        J = robot.point_jacobians(T, links, points)
        for j in range(15):
            dq = np.zeros(15)
            dq[j] = h
            Tp, Tm = robot.fk(q + dq), robot.fk(q - dq)
            pp = np.einsum("nij,nj->ni", Tp[links, :3, :3], local) + Tp[links, :3, 3]
            pm = np.einsum("nij,nj->ni", Tm[links, :3, :3], local) + Tm[links, :3, 3]
            assert np.allclose(J[:, :, j], (pp - pm) / (2 * h), atol=1e-6), j


def test_arm_ik_round_trips(robot, rng):
    counts = []
    for _ in range(300):
        q = robot.full_q(rng.uniform(robot.lower[:6], robot.upper[:6]))
        T = robot.link_pose(q, "flange")
        sols = robot.arm_ik(T, q[:6])
        assert 1 <= len(sols) <= 8
        assert np.allclose(sols[0], q[:6], atol=1e-6), "the original configuration is the nearest solution"
        for s in sols:
            assert robot.within_limits(robot.full_q(s))
            assert np.abs(robot.link_pose(robot.full_q(s), "flange") - T).max() < 1e-6
        counts.append(len(sols))
    assert max(counts) >= 4  # several branches show up on random poses


def test_arm_ik_finds_every_roboticstoolbox_branch(robot, rng):
    rtb = pytest.importorskip("roboticstoolbox")
    puma = rtb.models.DH.Puma560()
    checked = 0
    for _ in range(40):
        q_arm = rng.uniform(robot.lower[:6], robot.upper[:6])
        T = puma.fkine(q_arm)
        ours = robot.arm_ik(T.A)
        for cfg in ("lun", "luf", "ldn", "ldf", "run", "ruf", "rdn", "rdf"):
            sol = puma.ikine_a(T, config=cfg)
            if not sol.success:
                continue
            # Bring each of the peer's angles into our limits modulo 2 pi, if it fits.
            fitted = []
            for k, v in enumerate(sol.q):
                reps = [v + 2 * math.pi * m for m in range(-2, 3) if robot.lower[k] <= v + 2 * math.pi * m <= robot.upper[k]]
                fitted.append(reps)
            if any(not r for r in fitted):
                continue
            match = any(all(any(abs(s[k] - r) < 1e-6 for r in fitted[k]) for k in range(6)) for s in ours)
            assert match, (cfg, sol.q, ours)
            checked += 1
    assert checked > 100


def test_arm_sheet_tells_roboticstoolbox_branches_apart(robot, rng):
    """roboticstoolbox names the Puma's solutions of one pose by their shoulder (l/r), elbow
    (u/d) and wrist (n/f) letters: ``arm_sheet`` labels solutions alike exactly where their
    first two letters agree, the shoulder by the first letter alone, the same way on every
    pose (its elbow sign is the elbow angle's, so up and down swap with the shoulder), and
    the wrist centre lies clear of where the branches meet (``sheet_margin`` > 0)."""
    rtb = pytest.importorskip("roboticstoolbox")
    puma = rtb.models.DH.Puma560()
    checked = 0
    naming: dict[str, tuple[int, int]] = {}
    for _ in range(40):
        T = puma.fkine(rng.uniform(robot.lower[:6], robot.upper[:6]))
        labels: dict[str, tuple[int, int]] = {}
        for cfg in ("lun", "luf", "ldn", "ldf", "run", "ruf", "rdn", "rdf"):
            sol = puma.ikine_a(T, config=cfg)
            if sol.success:
                labels[cfg] = robot.arm_sheet(sol.q)
        if len(labels) < 8:
            continue
        for a, la in labels.items():
            assert naming.setdefault(a[:2], la) == la, (a, la, naming)
            for b, lb in labels.items():
                assert (la[0] == lb[0]) == (a[0] == b[0]), (a, b, la, lb)
                assert (la == lb) == (a[:2] == b[:2]), (a, b, la, lb)
        p_wrist = T.A[:3, 3] - robot.dh_d[5] * T.A[:3, 2]
        for la in labels.values():
            assert robot.sheet_margin(p_wrist, la[0]) > 0
        checked += 1
    assert checked > 20


def test_sheet_margin_by_hand(robot):
    """The wrist centre on the joint 1 axis' cylinder at the lateral offset, and stretched
    out, are singular; a point 0.1 m inside the cylinder's rim is 0.1 m off on that count."""
    off = abs(robot.dh_d[1] + robot.dh_d[2])  # 0.15005 m
    L = math.hypot(robot.dh_a[2], robot.dh_d[3])
    assert robot.sheet_margin(np.array([off, 0.0, 0.5]), 1) == pytest.approx(0.0, abs=1e-12)
    assert robot.sheet_margin(np.array([off - 0.1, 0.0, 0.5]), 1) == pytest.approx(-0.1)
    # Straight out ahead at shoulder height: rho = a2 + L, the elbow stretched.
    lateral = robot.dh_a[1] + L + robot.dh_a[0]
    p = np.array([off, lateral, robot.dh_d[0]])  # lateral offset along x, reach along y
    assert robot.sheet_margin(p, 1) == pytest.approx(0.0, abs=1e-9)
    assert robot.sheet_margin(p * np.array([1, 0.9, 1]), 1) > 0


def test_arm_ik_unreachable_pose_has_no_solution(robot):
    T = np.eye(4)
    T[:3, 3] = [2.0, 0.0, 0.7]  # 2 m out: beyond the 0.86 m arm
    assert robot.arm_ik(T) == []


def test_finger_ik_round_trips(robot, rng):
    for f in FINGERS:
        i = 6 + 3 * FINGERS.index(f)
        for _ in range(200):
            qf = rng.uniform(robot.lower[i:i + 3], robot.upper[i:i + 3])
            q = robot.full_q(np.zeros(6), np.zeros(9))
            q[i:i + 3] = qf
            T = robot.fk(q)
            T_palm = T[robot.link_index["palm"]]
            T_tip = T[robot.link_index[f"{f}_fingertip"]]
            p_palm = np.linalg.solve(T_palm, np.append(T_tip[:3, 3], 1.0))[:3]
            assert np.allclose(robot.finger_tip_in_palm(f, qf), p_palm, atol=1e-12)
            sols = robot.finger_ik(f, p_palm, qf)
            assert sols and np.allclose(sols[0], qf, atol=1e-7)
            for s in sols:
                assert np.all(s >= robot.lower[i:i + 3] - 1e-9) and np.all(s <= robot.upper[i:i + 3] + 1e-9)
                assert np.linalg.norm(robot.finger_tip_in_palm(f, s) - p_palm) < 1e-9


def test_hand_ik_names_the_finger_that_cannot_reach(robot):
    tips = np.array([robot.finger_tip_in_palm(f, robot.hand_open[3 * k:3 * k + 3]) for k, f in enumerate(FINGERS)])
    q_hand = robot.hand_ik(tips)
    assert np.allclose(q_hand, robot.hand_open, atol=1e-9)
    tips[2] = [0.0, 0.0, 0.5]
    with pytest.raises(NoIKSolutionError, match="thumb"):
        robot.hand_ik(tips)


def test_named_poses_include_corke_poses_with_open_hand(robot):
    assert set(robot.named_poses) >= {"qz", "qr", "qs", "qn"}
    for q in robot.named_poses.values():
        assert q.shape == (15,) and np.allclose(q[6:], robot.hand_open)


def test_joints_between_links_follow_the_tree(robot):
    """By hand: palm to base is the six arm joints; two fingertips are their fingers' joints;
    a finger's own links are joined by the joints between them."""
    names = robot.joint_names
    between = robot.joints_between(["base_link", "left_fingertip", "palm"], ["palm", "thumb_fingertip", "left_link_2"])
    assert [n for n, b in zip(names, between[0]) if b] == names[:6]
    assert {n for n, b in zip(names, between[1]) if b} == {n for n in names if n.startswith(("left_", "thumb_"))}
    assert [n for n, b in zip(names, between[2]) if b] == ["left_joint_1", "left_joint_2"]
