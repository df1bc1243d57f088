"""Wrist feasibility (report chapter 3), checked by code that shares nothing with the stage:
forward kinematics by yourdfpy, collisions by sampling the URDF's primitives against the
objects' face planes."""

from __future__ import annotations

import numpy as np
import pytest
import yourdfpy
from conftest import REPO, TABLE_SCENE
from independent import surface_points

from grasp_nodes.core.collision import CollisionChecker
from grasp_nodes.core.errors import ResultCode
from grasp_nodes.core.feasibility import PushConfig, WristGrasp, feasible_grasp, push_out, wrist_stage
from grasp_nodes.core.feasibility.ideal import HandGeometry, ik_for_palm, starting_palm_pose, uncrossed
from grasp_nodes.core.feasibility.pushout import fingertip_centres, step
from grasp_nodes.core.stability import synthesize
from grasp_nodes.core.world import load_scene

FIG_3_5 = REPO / "tests" / "scenes" / "fig_3_5.yaml"


@pytest.fixture(scope="module")
def urdf():
    return yourdfpy.URDF.load(str(REPO / "urdf" / "puma560_salisbury.urdf"))


def independent_check(urdf, scene, q, target, centres, rng, tol=5e-4):
    """Joint limits, fingertips on their contacts and no link inside any object, by yourdfpy FK
    and point sampling of the URDF's own collision primitives against the objects' face planes."""
    names = urdf.actuated_joint_names
    lims = np.array([[urdf.joint_map[n].limit.lower, urdf.joint_map[n].limit.upper] for n in names])
    assert np.all(q >= lims[:, 0] - 1e-9) and np.all(q <= lims[:, 1] + 1e-9), "outside the joint limits"
    urdf.update_cfg(q)
    T_wb = scene.T_world_base
    for k, f in enumerate(("left", "right", "thumb")):
        tip = (T_wb @ urdf.get_transform(f"{f}_fingertip", "base_link"))[:3, 3]
        assert np.linalg.norm(tip - centres[k]) < 1e-3, f"{f} fingertip {np.linalg.norm(tip - centres[k]) * 1000:.2f} mm off"
    for link in urdf.robot.links:
        T_wl = T_wb @ urdf.get_transform(link.name, "base_link")
        for col in link.collisions:
            P = surface_points(col.geometry, rng, 200) @ col.origin[:3, :3].T + col.origin[:3, 3]
            W = P @ T_wl[:3, :3].T + T_wl[:3, 3]
            for obj in scene.objects:
                inside = np.all(W @ obj.solid.normals.T - obj.solid.offsets < -tol, axis=1)
                assert not inside.any(), f"{link.name} inside {obj.id}"


def _fig_candidate(robot):
    scene = load_scene(FIG_3_5, robot.lower, robot.upper)
    t = scene.object("target").solid
    py, my = (int(np.argmax(t.normals @ v)) for v in ([0, 1, 0], [0, -1, 0]))
    result = synthesize(scene, "target", robot.fingertip_radius, faces=(py, py, my))
    side = [c for c in result.candidates if c.approach_from @ [-1, 0, 0] > 0.99]  # from the robot's side
    assert side
    return scene, uncrossed(side[0], HandGeometry.of(robot))


def test_fig_3_5_push_out_leaves_table_and_block(robot, urdf, rng):
    scene, cand = _fig_candidate(robot)
    checker = CollisionChecker(robot, scene)
    T0, _ = starting_palm_pose(cand, HandGeometry.of(robot))
    q0, why = ik_for_palm(robot, scene.T_world_base, T0, cand.centres, robot.full_q(scene.start_arm))
    assert q0 is not None, why
    start = checker.contacts(q0, target="target")
    assert ("palm", "table") in {(c.link, c.other) for c in start}  # the wrist meets the table
    assert any(c.other == "block" and c.link.startswith(("left", "right")) for c in start)  # upper fingers meet the block
    out = feasible_grasp(robot, scene, checker, "target", cand)
    assert isinstance(out, WristGrasp), out
    independent_check(urdf, scene, out.q, "target", out.candidate.centres, rng)
    hist = [h for p in out.pushes for h in p.history]
    assert hist[-1].wrist_position[2] > hist[0].wrist_position[2] + 0.01  # up from the table
    assert hist[-1].wrist_position[1] < hist[0].wrist_position[1] - 0.005  # away from the block (at +y)
    assert hist[0].arm_contacts > 0 and hist[-1].arm_contacts == 0


def test_fingertip_error_falls_with_the_square_of_stiffness_fig_3_7(robot):
    scene, cand = _fig_candidate(robot)
    checker = CollisionChecker(robot, scene)
    T0, _ = starting_palm_pose(cand, HandGeometry.of(robot))
    q0, _ = ik_for_palm(robot, scene.T_world_base, T0, cand.centres, robot.full_q(scene.start_arm))
    errors = []
    for k in (2.5, 5.0, 10.0, 20.0):
        q1, _, _ = step(robot, checker, q0, cand.centres, "target", PushConfig(stiffness=k, max_step=10.0))
        errors.append(np.linalg.norm(fingertip_centres(robot, scene.T_world_base, robot.fk(q1)) - cand.centres))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 3.0) & (ratios < 5.5)), ratios  # doubling K quarters the drift
    iterations = [push_out(robot, checker, q0, cand.centres, "target", PushConfig(stiffness=k, max_iterations=400)).iterations
                  for k in (2.5, 10.0)]
    assert iterations[0] < iterations[1]  # lower stiffness, fewer iterations


def _eq_3_12_written_out(robot, checker, q, target_centres, target, cfg):
    """One step of eq. 3.12 contact by contact: each contact's Jacobian from
    RobotModel.jacobian (not the batched point_jacobians the step uses), its force rotated on
    its own, the joint-limit torques, and the fingertip-constrained solve with inv()."""
    T = robot.fk(q)
    R_bw = np.linalg.inv(checker.T_world_base)
    tau = np.zeros(15)
    for c in checker.contacts(q, target=target, T_links=T):
        p_base = R_bw[:3, :3] @ c.point + R_bw[:3, 3]
        for link, n in [(c.link, c.normal)] + ([(c.other, -c.normal)] if c.self_collision else []):
            T_l = T[robot.link_index[link]]
            p_link = T_l[:3, :3].T @ (p_base - T_l[:3, 3])
            J = robot.jacobian(q, link, p_link, T_all=T)[:3]
            tau += J.T @ (R_bw[:3, :3] @ (cfg.force * n))
    for j in range(15):
        lo, hi = q[j] - robot.lower[j], robot.upper[j] - q[j]
        if lo < cfg.limit_cutoff:
            tau[j] += cfg.limit_weight * (cfg.limit_cutoff / max(lo, 1e-3)) ** 2
        if hi < cfg.limit_cutoff:
            tau[j] -= cfg.limit_weight * (cfg.limit_cutoff / max(hi, 1e-3)) ** 2
    Kinv = np.eye(15) / (cfg.stiffness * cfg.base_stiffness)
    Jt = np.vstack([checker.T_world_base[:3, :3] @ robot.jacobian(q, f"{f}_fingertip", T_all=T)[:3]
                    for f in ("left", "right", "thumb")])
    tips = np.array([(checker.T_world_base @ T[robot.link_index[f"{f}_fingertip"]])[:3, 3]
                     for f in ("left", "right", "thumb")])
    dx = (target_centres - tips).ravel()
    d = Kinv @ tau + Kinv @ Jt.T @ np.linalg.inv(Jt @ Kinv @ Jt.T) @ (dx - Jt @ Kinv @ tau)
    if np.abs(d).max() > cfg.max_step:
        d *= cfg.max_step / np.abs(d).max()
    return np.clip(q + d, robot.lower, robot.upper)


def test_one_push_step_is_eq_3_12_contact_by_contact(robot):
    """The step's arrays (contacts rotated together, one Jacobian call) against eq. 3.12
    written out contact by contact: at fig. 3.5's ideal grasp (the palm on the table, fingers in
    the block) and with the hand curled so that two fingers meet (a self contact pushes both
    links), the step lands where the written-out equation does."""
    scene, cand = _fig_candidate(robot)
    checker = CollisionChecker(robot, scene)
    T0, _ = starting_palm_pose(cand, HandGeometry.of(robot))
    q0, _ = ik_for_palm(robot, scene.T_world_base, T0, cand.centres, robot.full_q(scene.start_arm))
    curled = q0.copy()
    curled[6:] = [0.43, -0.723, -2.163, -1.519, 0.984, 1.945, 0.335, 0.721, 0.206]
    for q, self_contact in ((q0, False), (curled, True)):
        contacts = checker.contacts(q, target="target")
        assert contacts and any(c.self_collision for c in contacts) == self_contact
        for cfg in (PushConfig(), PushConfig(stiffness=10.0, max_step=10.0)):
            q1, record, free = step(robot, checker, q, cand.centres, "target", cfg)
            assert not free and record.arm_contacts + sum(record.finger_contacts.values()) == len(contacts)
            assert np.allclose(q1, _eq_3_12_written_out(robot, checker, q, cand.centres, "target", cfg), atol=1e-9)
            assert not np.array_equal(q1, q)


def test_default_scene_stage_returns_a_checked_grasp(robot, urdf, default_scene, rng):
    contacts = synthesize(default_scene, "block_a", robot.fingertip_radius)
    result = wrist_stage(robot, default_scene, "block_a", contacts.candidates)
    assert result.grasp is not None
    # Every way tried before the grasp says why it failed, with a code.  (Ways of later
    # candidates may come first: the walk is best-first over all of them.)
    assert all(0 <= r.candidate < len(contacts.candidates) and r.reason and r.code in ResultCode.names()
               for r in result.rejections)
    independent_check(urdf, default_scene, result.grasp.q, "block_a", result.grasp.candidate.centres, rng)


def _single_box_scene(tmp_path, robot, xyz, extra=""):
    text = f"""
friction: 0.5
robot:
  base: {{xyz: [0, 0, 0], rpy: [0, 0, 0]}}
  start: [0, 1.5708, -1.5708, 0, 0, 0]
objects:
  - id: target
    shape: box
    size: [0.04, 0.04, 0.05]
    pose: {{xyz: {list(xyz)}, rpy: [0, 0, 0]}}
{extra}"""
    path = tmp_path / "s.yaml"
    path.write_text(text)
    return load_scene(path, robot.lower, robot.upper)


def test_target_out_of_reach_is_rejected(tmp_path, robot):
    scene = _single_box_scene(tmp_path, robot, [2.0, 0.0, 0.5])
    contacts = synthesize(scene, "target", robot.fingertip_radius)
    result = wrist_stage(robot, scene, "target", contacts.candidates)
    assert result.grasp is None and result.rejections
    assert all(r.code == ResultCode.OUT_OF_REACH for r in result.rejections)


def test_candidate_that_only_fits_past_a_joint_limit(robot, default_scene):
    # The best-ranked candidates of block_a put the palm on the far side of the block; the
    # arm reaches there only with joints past their limits.
    import copy

    contacts = synthesize(default_scene, "block_a", robot.fingertip_radius)
    result = wrist_stage(robot, default_scene, "block_a", contacts.candidates)
    limited = [r for r in result.rejections if r.code == ResultCode.NO_IK and r.realisation == "the ideal grasp"]
    assert limited
    cand = uncrossed(contacts.candidates[limited[0].candidate], HandGeometry.of(robot))
    T0, _ = starting_palm_pose(cand, HandGeometry.of(robot))
    T_base_palm = np.linalg.inv(default_scene.T_world_base) @ T0
    assert robot.arm_ik(T_base_palm) == []
    unlimited = copy.copy(robot)
    unlimited.lower, unlimited.upper = np.full(15, -2 * np.pi), np.full(15, 2 * np.pi)
    sols = unlimited.arm_ik(T_base_palm)
    assert sols  # reachable by the geometry: only the limits stop it
    assert all(not robot.within_limits(robot.full_q(q)) for q in sols)


def test_enclosed_object_ends_in_rejection(tmp_path, robot):
    walls = ""
    for k, (x, y, sx, sy) in enumerate([(0.6 + 0.045, 0, 0.01, 0.1), (0.6 - 0.045, 0, 0.01, 0.1),
                                        (0.6, 0.045, 0.1, 0.01), (0.6, -0.045, 0.1, 0.01)]):
        walls += f"""  - id: wall_{k}
    shape: box
    size: [{sx}, {sy}, 0.12]
    pose: {{xyz: [{x}, {y}, 0.46], rpy: [0, 0, 0]}}
"""
    scene = _single_box_scene(tmp_path, robot, [0.6, 0.0, 0.425], walls)
    contacts = synthesize(scene, "target", robot.fingertip_radius)
    result = wrist_stage(robot, scene, "target", contacts.candidates[:6])
    # Every candidate is tried; each is given up after its ways fail the push-out a few times.
    assert result.grasp is None and {r.candidate for r in result.rejections} == set(range(min(6, len(contacts.candidates))))
    for r in result.rejections:
        assert r.reason and r.code in ResultCode.names()  # every way says why
    assert {r.code for r in result.rejections} & {ResultCode.STILL_COLLIDING, ResultCode.PRUNED, ResultCode.NO_IK}


def test_pruning_when_the_object_is_taller_than_the_fingers(tmp_path, robot):
    # Gripped from above, 1.5 cm below its top: a 5 cm block fits in the hand, a 30 cm
    # post (same contacts) would run into the palm (fig. 3.1).
    from grasp_nodes.core.feasibility.ideal import prune_reason
    from grasp_nodes.core.stability.synthesizer import contacts_in_plane

    scene = _single_box_scene(tmp_path, robot, [0.6, 0.0, 0.55])
    t = scene.objects[0].solid
    px, mx = (int(np.argmax(t.normals @ v)) for v in ([1, 0, 0], [-1, 0, 0]))
    up = np.array([0.0, 0.0, 1.0])
    cand = contacts_in_plane(scene, "target", robot.fingertip_radius, (px, px, mx), up, up)
    assert cand is not None
    hand = HandGeometry.of(robot)
    assert prune_reason(scene.objects[0], cand, hand, robot.fingertip_radius) is None
    tall = scene.objects[0]
    tall.solid.vertices[:, 2] += np.where(tall.solid.vertices[:, 2] > 0.55, 0.25, 0.0)
    reason = prune_reason(tall, cand, hand, robot.fingertip_radius)
    assert reason is not None and "reaches" in reason  # prune_reason is the 3.1 test itself, a sentence
    extent = float(reason.split("reaches ")[1].split(" mm")[0])
    assert abs(extent - 265) <= 1  # 1.5 cm above the contacts plus the 25 cm added


def test_a_stalled_push_out_gives_up_early_and_a_free_one_is_untouched(robot):
    """The stall test (PushConfig.stall_window): a push of the cage scene's first candidate
    that ends in collision after the full iteration limit without it stops sooner, still in
    collision, at a depth it had already reached; the fig. 3.6 push that ends free takes
    the same steps to the same configuration with and without it, at the default stiffness
    and at stiffer ones (which take proportionally more iterations)."""
    import dataclasses

    limit = PushConfig(stall_window=0)
    stalling = PushConfig()
    assert stalling.stall_window > 0
    scene = load_scene(REPO / "tests" / "scenes" / "cage.yaml", robot.lower, robot.upper)
    checker = CollisionChecker(robot, scene)
    hand = HandGeometry.of(robot)
    failing = None
    for cand in synthesize(scene, "cube", robot.fingertip_radius).candidates:
        T0, _ = starting_palm_pose(cand, hand)
        q0, _ = ik_for_palm(robot, scene.T_world_base, T0, cand.centres, robot.full_q(scene.start_arm))
        if q0 is None:
            continue
        full = push_out(robot, checker, q0, cand.centres, "cube", limit)
        if not full.free:
            failing = (q0, cand, full)
            break
    assert failing is not None
    q0, cand, full = failing
    assert full.iterations == limit.max_iterations + 1 and not full.stalled
    early = push_out(robot, checker, q0, cand.centres, "cube", stalling)
    assert early.stalled and not early.free and early.iterations < full.iterations
    assert early.iterations > stalling.stall_after
    assert checker.contacts(early.q, target="cube")  # still in collision where it stopped
    # what it saw up to where it stopped is what the full push saw
    assert [h.depth for h in early.history] == [h.depth for h in full.history[:early.iterations]]
    assert "no longer falling" in early.why_not_free()

    fig_scene, fig_cand = _fig_candidate(robot)
    fig_checker = CollisionChecker(robot, fig_scene)
    T0, _ = starting_palm_pose(fig_cand, hand)
    q0, _ = ik_for_palm(robot, fig_scene.T_world_base, T0, fig_cand.centres, robot.full_q(fig_scene.start_arm))
    for k in (2.5, 10.0, 20.0):  # a stiff push starts slowly: the test waits longer
        free = [push_out(robot, fig_checker, q0, fig_cand.centres, "target", dataclasses.replace(c, stiffness=k,
                                                                                              max_iterations=400))
                for c in (limit, stalling)]
        assert free[0].free and free[1].free and free[0].iterations == free[1].iterations
        assert np.array_equal(free[0].q, free[1].q)


CAN_SCENE = TABLE_SCENE + """  - id: can
    shape: mesh
    file: can.stl
    pose: {xyz: [0.5599, 0.0508, 0.46], rpy: [0, 0, 1.3437]}
"""
CAN_BOX = """  - id: box
    shape: box
    size: [0.05, 0.05, 0.1]
    pose: {xyz: [0.4816, -0.0014, 0.45], rpy: [0, 0, 0.6245]}
"""


def test_a_push_out_stuck_on_an_object_beside_the_target_says_so(tmp_path, robot, urdf, rng):
    """A 66 x 120 mm can of 128 facets standing on the table, and a 5 x 5 x 10 cm box beside
    it on the arm's side, as the object evaluation places them (a held-out probe's scene).
    The can's best candidate (two fingers on one side, the thumb on the other, the palm from
    the arm) is held without the box, and that grasp passes the independent check there; put
    the box back and the same configuration has link points inside the box (yourdfpy's FK,
    sampled link surfaces against the box's face planes).  With the box, the wrist stage
    refuses the candidate as STILL_ON_OBSTACLE naming the box, not STILL_COLLIDING, so the
    walk does not count it against the candidates held like it (walk.py)."""
    import trimesh

    trimesh.creation.cylinder(radius=0.033, height=0.12, sections=128).export(str(tmp_path / "can.stl"))
    scenes = {}
    for key, box in (("bare", ""), ("box", CAN_BOX)):
        (tmp_path / f"{key}.yaml").write_text(CAN_SCENE + box)
        scenes[key] = load_scene(tmp_path / f"{key}.yaml", robot.lower, robot.upper)
    assert scenes["box"].supports("can") == {"table"}
    best = synthesize(scenes["bare"], "can", robot.fingertip_radius).candidates[0]
    assert best.approach_from[0] < -0.9  # the palm comes from the arm's side, where the box is
    held = feasible_grasp(robot, scenes["bare"], CollisionChecker(robot, scenes["bare"]), "can", best)
    assert isinstance(held, WristGrasp), held
    independent_check(urdf, scenes["bare"], held.q, "can", held.candidate.centres, rng)
    box = scenes["box"].object("box").solid
    urdf.update_cfg(held.q)
    inside = 0
    for link in urdf.robot.links:
        T_wl = scenes["box"].T_world_base @ urdf.get_transform(link.name, "base_link")
        for col in link.collisions:
            P = surface_points(col.geometry, rng, 400) @ col.origin[:3, :3].T + col.origin[:3, 3]
            W = P @ T_wl[:3, :3].T + T_wl[:3, 3]
            inside += int(np.all(W @ box.normals.T - box.offsets < -1e-3, axis=1).sum())
    assert inside > 0  # the box is in the hand's way there
    with_box = synthesize(scenes["box"], "can", robot.fingertip_radius).candidates[0]
    assert with_box.faces == best.faces and np.allclose(with_box.points, best.points)
    refused = feasible_grasp(robot, scenes["box"], CollisionChecker(robot, scenes["box"]), "can", with_box)
    assert not isinstance(refused, WristGrasp)
    assert refused.code == ResultCode.STILL_ON_OBSTACLE and "'box'" in refused.reason, refused
