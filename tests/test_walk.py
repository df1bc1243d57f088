"""The one candidate walk (issue 13): typed rejections, realisations, and the walk going on."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import yourdfpy
from conftest import REPO
from independent import links_inside_objects

from grasp_nodes.core.collision import CollisionChecker
from grasp_nodes.core.cspace.puma_map import load_or_build
from grasp_nodes.core.errors import ResultCode
from grasp_nodes.core.feasibility import feasible_grasp
from grasp_nodes.core.feasibility.ideal import HandGeometry
from grasp_nodes.core.feasibility.realise import Holder, finger_orders
from grasp_nodes.core.pipeline import plan_grasp
from grasp_nodes.core.stability import SynthesisConfig, synthesize
from grasp_nodes.core.types import Rejection
from grasp_nodes.core.walk import InProcessStages, WalkLimits, walk
from grasp_nodes.core.world import load_scene


@pytest.fixture(scope="module")
def cmap(robot):
    return load_or_build(robot, REPO / "build" / "cache")


def _check_plan(robot, scene, result, rng):
    """The plan by yourdfpy FK and sampled link surfaces: within limits, no link inside an
    object (fingertips on the target excused), the paths joined end to end."""
    urdf = yourdfpy.URDF.load(str(robot.urdf_path))
    names = urdf.actuated_joint_names
    lims = np.array([[urdf.joint_map[n].limit.lower, urdf.joint_map[n].limit.upper] for n in names])
    skip = {(f"{f}_fingertip", result.object_id) for f in ("left", "right", "thumb")}
    for q in (result.final_state, result.approach[0], result.arm_path[0]):
        assert np.all(q >= lims[:, 0] - 1e-9) and np.all(q <= lims[:, 1] + 1e-9)
        assert links_inside_objects(urdf, scene, q, rng, tol=1e-3, skip=skip) == []
    assert np.allclose(result.approach[-1], result.final_state) and np.allclose(result.arm_path[-1], result.approach[0])


def test_a_later_way_of_holding_the_best_contacts_succeeds(robot, cmap, rng):
    scene = load_scene(REPO / "tests" / "scenes" / "near_edge.yaml", robot.lower, robot.upper)
    checker = CollisionChecker(robot, scene)
    best = synthesize(scene, "target", robot.fingertip_radius).candidates[0]
    # The report's single placement of the best contacts: no arm IK within the limits.
    first = feasible_grasp(robot, scene, checker, "target", best)
    assert isinstance(first, Rejection) and first.code == ResultCode.NO_IK
    T_base_palm = np.linalg.inv(scene.T_world_base) @ _ideal_palm(robot, best)
    assert robot.arm_ik(T_base_palm) == []  # checked again by the closed-form IK itself
    result = plan_grasp(robot, scene, cmap, "target", checker=checker)
    assert result.code == ResultCode.SUCCESS and result.index == 0, result.message
    assert result.realisation != "the ideal grasp"
    ideal = [r for r in result.rejections if r.candidate == 0 and r.realisation == "the ideal grasp"]
    assert ideal and ideal[0].code == ResultCode.NO_IK
    _check_plan(robot, scene, result, rng)
    # The contacts held are the best candidate's faces, in a turned plane or another finger order.
    assert sorted(result.candidate.faces) == sorted(best.faces)


def _ideal_palm(robot, cand):
    from grasp_nodes.core.feasibility.ideal import starting_palm_pose, uncrossed

    hand = HandGeometry.of(robot)
    return starting_palm_pose(uncrossed(cand, hand), hand)[0]


class _FirstApproachFails(InProcessStages):
    """The in-process stages with the first approach call answered by a rejection, as a dead
    approach_planner would answer: the walk must go on to another realisation."""

    calls = 0

    def approach(self, target, grasp, deadline):
        self.calls += 1
        if self.calls == 1:
            return Rejection("approach", ResultCode.APPROACH_COLLIDES, "injected by the test")
        return super().approach(target, grasp, deadline)


def test_a_rejected_approach_sends_the_walk_on(robot, cmap, default_scene, rng):
    from grasp_nodes.core.cspace.planner import ArmPlanner

    checker = CollisionChecker(robot, default_scene)
    stages = _FirstApproachFails(robot, default_scene, checker, ArmPlanner(robot, default_scene, cmap, checker))
    result = walk(stages, robot, default_scene, checker, "block_a")
    assert result.code == ResultCode.SUCCESS
    injected = [r for r in result.rejections if r.reason == "injected by the test"]
    assert len(injected) == 1 and injected[0].stage == "approach" and injected[0].code == ResultCode.APPROACH_COLLIDES
    assert result.tried >= 2
    _check_plan(robot, default_scene, result, rng)


def test_rejections_are_typed(robot, cmap, tmp_path):
    # Out of reach: one rejection for the whole request, by code; no candidate is walked.
    text = (REPO / "tests" / "scenes" / "near_edge.yaml").read_text().replace("[0.482, 0.0459, 0.435]", "[1.6, 0.0, 0.435]")
    far = tmp_path / "far.yaml"
    far.write_text(text + """  - id: far_table
    shape: box
    size: [0.4, 1.0, 0.05]
    pose: {xyz: [1.6, 0, 0.375], rpy: [0, 0, 0]}
""")
    scene = load_scene(far, robot.lower, robot.upper)
    result = plan_grasp(robot, scene, cmap, "target")
    assert result.code != ResultCode.SUCCESS and result.stage == "wrist"
    assert [(r.stage, r.code, r.candidate) for r in result.rejections] == [("wrist", ResultCode.OUT_OF_REACH, -1)]
    # Every code has a name, and grasp_msgs declares the same numbers.
    from grasp_msgs.msg import ResultCode as ResultCodeMsg

    for code, name in ResultCode.names().items():
        assert getattr(ResultCodeMsg, name) == code


def test_realisations_cover_the_ways_to_hold(robot, default_scene):
    checker = CollisionChecker(robot, default_scene)
    cand = synthesize(default_scene, "block_a", robot.fingertip_radius).candidates[0]
    holder = Holder(robot, default_scene, checker, "block_a")
    holder.best_region = cand.smallest_region
    specs = holder.specs(cand)
    assert {s.side for s in specs} == {1, -1}  # the palm on either side of the grasp plane
    assert len({s.order for s in specs}) == len(finger_orders(cand, HandGeometry.of(robot)))
    made = []
    for s in specs:
        out = holder.realise(cand, s, 0.0)
        if isinstance(out, list):
            made.extend(out)
    assert len({r.hold.arm_branch for r in made}) > 1  # several Puma IK branches
    assert len({round(r.hold.palm_turn, 6) for r in made}) > 1  # several palm turns
    for r in made:  # each realisation's ideal configuration is what its hold says
        q = r.q0
        assert robot.within_limits(q)
        sols = robot.arm_ik(np.linalg.inv(default_scene.T_world_base) @ (default_scene.T_world_base @ robot.fk(q)[
            robot.link_index["palm"]]), robot.full_q(default_scene.start_arm)[:6])
        assert np.allclose(sols[r.hold.arm_branch], q[:6], atol=1e-6)
    scores = [r.score for r in made]
    assert all(np.isfinite(scores)) and min(scores) >= 0


def test_swapped_fingers_swap_in_a_turned_plane_too(robot, default_scene):
    # Two fingers on one face may swap in every plane, not only the candidate's own: in the
    # palm-on-the-other-side and the turned planes the swapped way holds the same contacts
    # with those two fingers exchanged (it was once the unswapped way a second time).
    checker = CollisionChecker(robot, default_scene)
    hand = HandGeometry.of(robot)
    cands = synthesize(default_scene, "block_a", robot.fingertip_radius).candidates
    cand = next(c for c in cands if len(finger_orders(c, hand)) > 1)
    holder = Holder(robot, default_scene, checker, "block_a")
    specs = holder.specs(cand)
    checked = 0
    for s in specs:
        if s.order == (0, 1, 2) or (s.side > 0 and s.tilt == 0.0):
            continue
        same_plane = next(t for t in specs if t.order == (0, 1, 2) and t.side == s.side and t.tilt == s.tilt
                          and t.drawn == s.drawn)
        swapped, plain = holder.held(cand, s), holder.held(cand, same_plane)
        if plain is None:
            assert swapped is None
            continue
        o = list(s.order)
        assert swapped.faces == plain.faces  # the order swaps fingers over a shared face only
        assert np.array_equal(swapped.points, plain.points[o]) and np.array_equal(swapped.normals, plain.normals[o])
        assert not np.array_equal(swapped.points, plain.points)  # a real swap: two different contacts
        checked += 1
    assert checked


def test_fingers_on_the_same_patches_in_other_orders_share_a_turned_plane(robot, default_scene):
    # The wedge's candidates on patches (0, 1, 3) in all six finger orders ask for the same
    # turned planes; the holder finds each plane's contacts once and gives every candidate
    # them in its own rows: row i on patch faces[i], the same three contacts for every
    # order, in equilibrium (an LP that shares no code with the planner) and in the plane.
    from independent import equilibrium_by_linprog

    from grasp_nodes.core.geometry import rotate_about

    checker = CollisionChecker(robot, default_scene)
    # (64: the two planes of (0, 1, 3) rank 37th-48th, and a plane whose exact focus is one of
    # several equal optima may give a candidate that ranks among them)
    cands = synthesize(default_scene, "wedge", robot.fingertip_radius,
                       config=dataclasses.replace(SynthesisConfig(), max_candidates=64)).candidates
    orders = [c for c in cands if sorted(c.faces) == [0, 1, 3]]
    assert len({c.faces for c in orders}) == 6
    holder = Holder(robot, default_scene, checker, "wedge")
    wedge = default_scene.object("wedge").solid
    planes: dict[tuple, list] = {}  # (the turned plane normal (rounded), side) -> (candidate, held)
    for cand in orders:
        for spec in holder.specs(cand):
            if spec.order != (0, 1, 2) or spec.drawn or (spec.side > 0 and spec.tilt == 0.0) or spec.turns != (0.0,):
                continue
            a = rotate_about(cand.towards_palm, cand.leeway_axis / np.linalg.norm(cand.leeway_axis), spec.tilt)
            # (a plane and the side the palm comes from: a candidate on the far side of the same
            # plane, its towards_palm the other way, asks with the other sign of both)
            planes.setdefault((tuple(np.round(a, 6)), spec.side), []).append((cand, holder.held(cand, spec)))
    checked = 0
    for got in planes.values():
        if len(got) < 6 or got[0][1] is None:
            continue
        assert all(h is not None for _, h in got)
        by_patch = [{f: tuple(np.round(h.points[i], 12)) for i, f in enumerate(h.faces)} for _, h in got]
        assert all(b == by_patch[0] for b in by_patch)  # the same contacts, each finger on its own patch
        for cand, h in got:
            assert h.faces == cand.faces
            _, dist = wedge.closest_points(h.points)
            assert dist.max() < 1e-6
            assert abs((h.centres - h.centres.mean(axis=0)) @ h.plane_normal).max() < 1e-9  # fingertip centres
            assert equilibrium_by_linprog(h.points, h.normals, default_scene.friction * 0.9)
        checked += 1
    assert checked >= 2
    assert len(holder._in_plane) == len(planes)  # each plane's contacts found once


def test_same_request_same_plan_with_given_candidates(robot, cmap, default_scene):
    # The walk is deterministic: the same request twice gives the same plan.
    a = plan_grasp(robot, default_scene, cmap)
    b = plan_grasp(robot, default_scene, cmap)
    assert a.code == b.code == ResultCode.SUCCESS and a.index == b.index and a.realisation == b.realisation
    assert np.array_equal(a.final_state, b.final_state) and np.array_equal(a.arm_path, b.arm_path)
    assert [dataclasses.astuple(r) for r in a.rejections] == [dataclasses.astuple(r) for r in b.rejections]


def test_reach_bounds_hold_in_every_sampled_configuration(robot, rng):
    # The walk refuses a candidate whose patch is beyond the arm's reach plus the hand's;
    # that is only right if no configuration within the limits reaches further.  yourdfpy FK.
    from grasp_nodes.core.feasibility.realise import reach_bounds

    shoulder, arm, hand = reach_bounds(robot)
    urdf = yourdfpy.URDF.load(str(robot.urdf_path))
    names = urdf.actuated_joint_names
    lo = np.array([urdf.joint_map[n].limit.lower for n in names])
    hi = np.array([urdf.joint_map[n].limit.upper for n in names])
    far_arm = far_hand = 0.0
    for _ in range(400):
        urdf.update_cfg(dict(zip(names, rng.uniform(lo, hi))))
        wrist = urdf.get_transform("link_6", "base_link")[:3, 3]  # the wrist centre: the last three axes meet
        far_arm = max(far_arm, float(np.linalg.norm(wrist - shoulder)))
        for f in ("left", "right", "thumb"):
            tip = urdf.get_transform(f"{f}_fingertip", "base_link")[:3, 3]
            far_hand = max(far_hand, float(np.linalg.norm(tip - wrist)))
    assert far_arm <= arm + 1e-9 and far_hand <= hand + 1e-9
    assert far_arm > 0.8 * arm and far_hand > 0.8 * hand  # and the bounds are not loose


def test_just_beyond_reach_is_answered_quickly_by_candidate(robot, cmap, tmp_path):
    # On the table's far corner: inside the target-wide bound, beyond every candidate's.
    text = (REPO / "tests" / "scenes" / "near_edge.yaml").read_text().replace(
        "pose: {xyz: [0.482, 0.0459, 0.435], rpy: [0, 0, 0.0154]}", "pose: {xyz: [1.0225, 0.3956, 0.425], rpy: [0, 0, -0.4288]}")
    path = tmp_path / "beyond.yaml"
    path.write_text(text.replace("size: [0.046386, 0.046386, 0.07]", "size: [0.04, 0.04, 0.05]"))
    scene = load_scene(path, robot.lower, robot.upper)
    result = plan_grasp(robot, scene, cmap, "target")
    # No way reaches the wrist stage: each is refused by a cheap test, most candidates whole.
    assert result.code != ResultCode.SUCCESS and result.tried == 0
    cheap = {ResultCode.OUT_OF_REACH, ResultCode.NO_IK, ResultCode.NO_HAND_IK, ResultCode.NO_CONTACTS, ResultCode.PRUNED}
    assert result.rejections and all(r.code in cheap for r in result.rejections)
    whole = {r.candidate for r in result.rejections if r.realisation == "every way"}
    assert len(whole) > len({r.candidate for r in result.rejections}) / 2


def test_cancel_stops_the_walk_at_the_end_of_the_step_it_came_in(robot, cmap):
    """A cancel asked for in the middle of a long walk (a cube caged by posts: its ways die
    in the push-out and the approach for about 15 s) stops it within 100 ms of the end of the
    step that was running, with code ResultCode.CANCELED and the stage it was in; the events
    came for every step before."""
    import time

    from grasp_nodes.core.cspace.planner import ArmPlanner
    from grasp_nodes.core.types import STAGES

    scene = load_scene(REPO / "tests" / "scenes" / "cage.yaml", robot.lower, robot.upper)
    checker = CollisionChecker(robot, scene)
    stages = InProcessStages(robot, scene, checker, ArmPlanner(robot, scene, cmap, checker))
    seen, asked = [], []

    def events(e):
        seen.append((time.monotonic(), e))
        if e.tried >= 2 and not asked:
            asked.append(time.monotonic())

    result = walk(stages, robot, scene, checker, "cube", budget=60.0, events=events, cancelled=lambda: bool(asked))
    t_end = time.monotonic()
    assert result.code == ResultCode.CANCELED and result.stage in STAGES and "cancelled" in result.message
    assert result.timings["total"] < 30.0  # well before the budget
    step_end = seen[-1][0]  # the step running when the cancel came reported its end last
    assert step_end >= asked[0] and t_end - step_end < 0.1
    stages_seen = {e.stage for _, e in seen}
    assert {"contacts", "wrist"} <= stages_seen
    # each event's last rejection is one the result lists, in the same order
    listed = [(r.stage, r.code, r.reason) for r in result.rejections]
    told = [(e.last_rejection.stage, e.last_rejection.code, e.last_rejection.reason) for _, e in seen if e.last_rejection]
    assert told and all(t in listed for t in told)
    assert [listed.index(t) for t in told] == sorted(listed.index(t) for t in told)


BLOCKED_SIDE_COS = float(np.cos(np.radians(80)))


class _BlockedFromOneSide(InProcessStages):
    """The in-process stages with an obstacle in the hand's way from one side: every
    approach whose hand comes from within 80 degrees of the first one asked for is refused
    with NO_DIRECTION (what the approach planner says when the hand cylinder meets an
    object in every direction it searches); the others are planned for real."""

    def __init__(self, *args):
        super().__init__(*args)
        self.asked: list[np.ndarray] = []
        self.blocked_side: np.ndarray | None = None

    def approach(self, target, grasp, deadline):
        side = np.asarray(grasp.candidate.approach_from, float)
        side = side / np.linalg.norm(side)
        self.asked.append(side)
        if self.blocked_side is None:
            self.blocked_side = side
        if side @ self.blocked_side >= BLOCKED_SIDE_COS:
            return Rejection("approach", ResultCode.NO_DIRECTION, "injected by the test: the hand cylinder meets an object")
        return super().approach(target, grasp, deadline)


def test_a_blocked_approach_moves_back_every_way_in_from_that_side(robot, cmap, default_scene, rng, monkeypatch):
    """Once an approach is refused for an obstacle in the hand's way, the ways of any
    candidate whose hand comes in within 15 degrees of it move back: the walk asks the
    blocked side fewer times before it plans from another side than it does when only the
    failing candidate's own ways move back (W_BLOCKED 0)."""
    from grasp_nodes.core import walk as walk_module
    from grasp_nodes.core.cspace.planner import ArmPlanner

    checker = CollisionChecker(robot, default_scene)
    planner = ArmPlanner(robot, default_scene, cmap, checker)
    cone = BLOCKED_SIDE_COS

    def run():
        stages = _BlockedFromOneSide(robot, default_scene, checker, planner)
        result = walk(stages, robot, default_scene, checker, "block_a", budget=60.0)
        refused = sum(bool(a @ stages.blocked_side >= cone) for a in stages.asked)
        return refused, result, stages.blocked_side

    learned, result, blocked_side = run()
    assert result.code == ResultCode.SUCCESS, result.message
    side = np.asarray(result.candidate.approach_from, float)
    assert side @ blocked_side < cone * np.linalg.norm(side)  # planned from another side
    _check_plan(robot, default_scene, result, rng)
    monkeypatch.setattr(walk_module, "W_BLOCKED", 0.0)
    unlearned, result_0, _ = run()
    assert result_0.code == ResultCode.SUCCESS
    assert 1 <= learned < unlearned, (learned, unlearned)


BAR = REPO / "tests" / "scenes" / "bar.yaml"


def test_contacts_drawn_in_along_their_regions_hold_a_long_bar(robot, cmap, tmp_path, rng, monkeypatch):
    """Two fingers on one long side of a 300 mm bar and the thumb on the other: the report
    takes the middles of the regions, the outer thirds' at 200 mm apart (by hand: a sixth and
    five sixths of the chord), beyond the fingers' reach from any palm pose.  Drawn in along
    their regions they lie at the regions' inner ends, 100 mm apart, still on their regions
    and in equilibrium (by an LP that shares no code with the planner); the plan holds the
    bar so and passes the independent checks.  Without drawing in, no way to hold those contacts survives."""
    from independent import equilibrium_by_linprog

    from grasp_nodes.core.feasibility import realise
    from grasp_nodes.core.stability.synthesizer import contacts_drawn_in

    scene = load_scene(BAR, robot.lower, robot.upper)
    best = synthesize(scene, "bar", robot.fingertip_radius).candidates[0]

    def spread(c):
        return max(np.linalg.norm(c.centres[i] - c.centres[j]) for i in range(3) for j in range(3))

    assert abs(spread(best) - 0.2) < 1e-6
    drawn = contacts_drawn_in(scene, "bar", robot.fingertip_radius, best)
    assert abs(spread(drawn) - 0.1) < 1e-6
    for i in range(3):  # each centre on its region's segment
        a, b = best.regions[i]
        t = np.clip((drawn.centres[i] - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        assert np.linalg.norm(a + t * (b - a) - drawn.centres[i]) < 1e-9
    assert np.allclose(drawn.points, drawn.centres + robot.fingertip_radius * drawn.normals)
    assert equilibrium_by_linprog(drawn.points, drawn.normals, scene.friction, margin=0.9)

    result = plan_grasp(robot, scene, cmap, "bar")
    assert result.code == ResultCode.SUCCESS, result.message
    assert "contacts drawn in" in result.realisation
    assert equilibrium_by_linprog(result.candidate.points, result.candidate.normals, scene.friction, margin=0.9)
    _check_plan(robot, scene, result, rng)
    reached = [r for r in result.rejections if r.code == ResultCode.NO_HAND_IK]
    assert reached, "the report's contacts were refused for a finger that cannot reach them"

    monkeypatch.setattr(realise, "DRAWN_MIN_REGION", np.inf)
    scene = load_scene(BAR, robot.lower, robot.upper)
    best = synthesize(scene, "bar", robot.fingertip_radius).candidates[0]
    assert plan_grasp(robot, scene, cmap, "bar", candidates=[best]).code != ResultCode.SUCCESS


def _turned_about_vertical(cand, angle: float, pivot: np.ndarray, order=(0, 1, 2), lift: float = 0.0):
    """A copy of ``cand`` turned by ``angle`` about the vertical line through ``pivot`` (3,),
    its fingers taken in ``order`` and lifted by ``lift`` m: the same grasp of a body of
    revolution turned about its axis."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    idx = list(order)
    up = np.array([0.0, 0.0, lift])
    return dataclasses.replace(cand, points=((cand.points - pivot) @ R.T + pivot + up)[idx],
                               centres=((cand.centres - pivot) @ R.T + pivot + up)[idx],
                               normals=(cand.normals @ R.T)[idx], approach_from=R @ cand.approach_from)


def test_candidates_held_alike_are_one_grasp_turned_about_the_vertical(default_scene, robot):
    """The walk's contact shape is the same for a candidate turned about any vertical line,
    with its fingers in any order (to 1e-12), and tells apart the same grasp 5 mm higher; the
    distances are the contacts' (by hand from the points)."""
    from grasp_nodes.core.walk import ALIKE_TOL, _AlikeClasses, contact_shape

    cand = synthesize(default_scene, "block_a", robot.fingertip_radius).candidates[0]
    shape = contact_shape(cand)
    P = cand.points
    by_hand = sorted([np.linalg.norm(P[0] - P[1]), np.linalg.norm(P[0] - P[2]), np.linalg.norm(P[1] - P[2])])
    assert np.allclose(shape[:3], by_hand, atol=1e-15) and np.allclose(shape[3:6], np.sort(P[:, 2]))
    pivot = np.array([0.3, -0.2, 0.0])
    turned = [_turned_about_vertical(cand, a, pivot, order) for a, order in
              ((0.7, (0, 1, 2)), (2.9, (2, 0, 1)), (-1.3, (1, 0, 2)))]
    for t in turned:
        assert np.abs(contact_shape(t) - shape).max() < 1e-12
    higher = _turned_about_vertical(cand, 0.7, pivot, lift=0.005)
    assert np.abs(contact_shape(higher) - shape)[3:6] == pytest.approx([0.005] * 3, abs=1e-12)
    assert (np.abs(contact_shape(higher) - shape) > ALIKE_TOL).any()
    classes = _AlikeClasses()
    assert [classes.class_of(k, c) for k, c in enumerate([cand, *turned, higher])] == [0, 0, 0, 0, 1]
    assert classes.first == [0, 4]


@pytest.mark.slow  # two walks on a 900-triangle jar, one of them until its 30 s budget
def test_a_jar_is_held_once_its_grasps_turned_about_its_axis_have_failed(tmp_path, robot, cmap):
    """A 90 x 115 mm jar with a lid 2 mm wider, standing on the table.  Its best candidates by
    region size (two fingers on one side facet, the thumb on the opposite one, the grasp
    plane through the axis) are one grasp turned about the axis: the first 192, the walk's
    whole pool before, are each candidate 0 turned about a vertical line or mirrored
    (checked by fitting the turn: the points within 3 mm in some finger order), and every way of holding them fails in the
    wrist stage.  The walk leaves the rest of them untried once such ways have failed
    ``alike_tries`` times, asks for more candidates past them, and holds the jar another
    way; the plan passes the object evaluation's independent checks."""
    import itertools
    import json

    import trimesh
    import yourdfpy
    from conftest import TABLE_SCENE, write_scene

    from bench.eval_objects import verify
    from grasp_nodes.core.pipeline import result_to_json

    jar = trimesh.creation.cylinder(radius=0.045, height=0.1, sections=48).union(
        trimesh.creation.cylinder(radius=0.047, height=0.015, sections=48).apply_translation((0, 0, 0.0575)))
    jar.export(str(tmp_path / "jar.stl"))
    path = write_scene(tmp_path, "name: jar\n" + TABLE_SCENE + f"""  - id: jar
    shape: mesh
    file: jar.stl
    scale: 1
    pose: {{xyz: [0.6, 0.0, {0.4 - jar.bounds[0][2]:.6f}], rpy: [0, 0, 0.4]}}
""")
    scene = load_scene(path, robot.lower, robot.upper)
    ranked = synthesize(scene, "jar", robot.fingertip_radius, None,
                        dataclasses.replace(SynthesisConfig(), max_candidates=192)).candidates
    assert len(ranked) == 192
    P0 = ranked[0].points[:, :2] - ranked[0].points[:, :2].mean(axis=0)
    for cand in ranked:
        best = math.inf
        # The turn about a vertical line (or the mirror) that best maps candidate 0 onto it,
        # fitted for each finger order: 2-D Procrustes on the centred points.
        for order, mirror in itertools.product(itertools.permutations(range(3)), (1.0, -1.0)):
            Q = cand.points[list(order), :2] * [mirror, 1.0]
            Q = Q - Q.mean(axis=0)
            angle = math.atan2((P0[:, 0] * Q[:, 1] - P0[:, 1] * Q[:, 0]).sum(), np.einsum("ij,ij->", P0, Q))
            c, s = math.cos(angle), math.sin(angle)
            fit = np.abs(P0 @ np.array([[c, s], [-s, c]]) - Q).max()
            heights = np.abs(ranked[0].points[:, 2] - cand.points[list(order), 2]).max()
            best = min(best, max(fit, heights))
        assert best < 3e-3

    said: list[str] = []
    result = plan_grasp(robot, scene, cmap, "jar", budget=30.0, progress=said.append)
    assert result.code == ResultCode.SUCCESS, result.message
    assert any("held like candidate 0 failed" in line for line in said), said  # the user is told, once a class
    left = [r for r in result.rejections if r.code == ResultCode.HELD_LIKE_FAILED]
    assert len(left) > 100 and all(r.stage == "wrist" and 0 < r.candidate for r in left)
    assert result.index >= 192  # beyond the pool the walk used to stop at
    plan = json.loads(json.dumps(result_to_json(robot, scene.friction, result)))
    urdf = yourdfpy.URDF.load(str(robot.urdf_path), build_collision_scene_graph=False, load_meshes=False)
    assert verify(plan, scene, path, urdf, np.random.default_rng(3)) == []


def test_candidates_held_alike_are_left_until_the_others_have_been_tried(robot, default_scene):
    """Thirty candidates of one contact shape (the best one with the palm from the arm's side,
    the k-th moved 0.1k mm along the grasp plane's normal, its contacts staying on their
    faces: the walk makes one way only once), and a wrist stage that refuses
    every way ("still colliding", a stand-in) until the walk says it is trying the copies it
    left, and then holds them as the real stage does.  Once the copies have failed 18 times
    between them the untried ones are left (-30); when nothing else is left to try they are
    tried after all, so the walk ends with the grasp of a copy it had left, not "no plan"."""
    scene = default_scene
    checker = CollisionChecker(robot, scene)
    best = synthesize(scene, "block_a", robot.fingertip_radius).candidates[0]
    if best.approach_from[0] > 0:  # from beyond the block: no IK for its own ways
        best = dataclasses.replace(best, approach_from=-best.approach_from)
    shift = 1e-4 * best.plane_normal
    copies = [dataclasses.replace(best, points=best.points + k * shift, centres=best.centres + k * shift)
              for k in range(30)]
    real = InProcessStages(robot, scene, checker)
    said: list[str] = []

    class Stages:
        contacts = real.contacts

        @staticmethod
        def wrist(target, realisation, deadline):
            if any("every other candidate tried" in line for line in said):
                return real.wrist(target, realisation, deadline)
            return Rejection("wrist", ResultCode.STILL_COLLIDING, "a stand-in refusal")

    result = walk(Stages(), robot, scene, checker, "block_a", candidates=copies, budget=60.0, through="wrist",
                  progress=said.append)
    assert result.code == ResultCode.SUCCESS, result.message
    left = {r.candidate for r in result.rejections if r.code == ResultCode.HELD_LIKE_FAILED}
    refused = [r for r in result.rejections if r.code == ResultCode.STILL_COLLIDING]
    assert len(refused) >= 18 and len(left) >= 15 and result.index in left
    assert not any(r.candidate == result.index for r in refused)  # left untried before, held now


def test_ways_stuck_on_an_obstacle_leave_no_candidate_held_alike(robot, default_scene):
    """The thirty copies of the test above, and a wrist stage that refuses the first 25 ways
    as stuck on another object (STILL_ON_OBSTACLE, a stand-in) and then holds them as the
    real stage does.  An obstacle beside the target blocks some of the copies turned about
    the vertical and not others, so those refusals count against no contact shape: no copy
    is left as held alike (-30), where 18 refusals as still colliding leave the rest (the
    test above), and the walk holds the copy that comes after the 25 refused ways."""
    scene = default_scene
    checker = CollisionChecker(robot, scene)
    best = synthesize(scene, "block_a", robot.fingertip_radius).candidates[0]
    if best.approach_from[0] > 0:
        best = dataclasses.replace(best, approach_from=-best.approach_from)
    shift = 1e-4 * best.plane_normal
    copies = [dataclasses.replace(best, points=best.points + k * shift, centres=best.centres + k * shift)
              for k in range(30)]
    real = InProcessStages(robot, scene, checker)
    calls = []

    class Stages:
        contacts = real.contacts

        @staticmethod
        def wrist(target, realisation, deadline):
            calls.append(realisation)
            if len(calls) <= 25:
                return Rejection("wrist", ResultCode.STILL_ON_OBSTACLE, "a stand-in refusal")
            return real.wrist(target, realisation, deadline)

    result = walk(Stages(), robot, scene, checker, "block_a", candidates=copies, budget=60.0, through="wrist")
    assert result.code == ResultCode.SUCCESS, result.message
    assert not [r for r in result.rejections if r.code == ResultCode.HELD_LIKE_FAILED]
    assert len([r for r in result.rejections if r.code == ResultCode.STILL_ON_OBSTACLE]) == 25
    assert result.tried > 25


def _held_as(real) -> tuple:
    """What a realisation gives the wrist stage, compared by content: the contacts as held
    (finger rows: patches, points, regions), the leeway, the hand's side, the palm turn,
    height and arm branch (rounded to micrometres and microradians)."""
    c = real.candidate
    return (tuple(c.faces), tuple(np.round(c.points, 6).ravel()), tuple(np.round(c.regions, 6).ravel()),
            round(c.leeway, 6), tuple(np.round(c.approach_from, 6)),
            round(real.hold.palm_turn, 6), real.hold.height_fraction, real.hold.arm_branch)


def test_a_candidate_and_its_other_side_make_each_way_once(robot, default_scene):
    """On curved patches the synthesizer makes one set of contacts into two candidates, one
    for each side of the grasp plane, and one's "palm on the other side" holds what the
    other holds itself (on the bumpy sphere of bench/bench_meshes.py).  Here the twin is
    what the best candidate's other side holds.  With every way refused by a stand-in wrist
    stage (and no candidate given up), walking the pair tries every way that walking each
    alone tries, and none twice."""
    from grasp_nodes.core.feasibility.realise import HoldSpec

    scene = default_scene
    checker = CollisionChecker(robot, scene)
    best = synthesize(scene, "block_a", robot.fingertip_radius).candidates[0]
    twin = Holder(robot, scene, checker, "block_a").held(best, HoldSpec((0, 1, 2), -1, 0.0))
    real = InProcessStages(robot, scene, checker)
    endless = WalkLimits(tries=10**6, alike_tries=10**6)

    def tried(cands) -> list[tuple]:
        seen: list[tuple] = []

        class Stages:
            contacts = real.contacts

            @staticmethod
            def wrist(target, realisation, deadline):
                seen.append(_held_as(realisation))
                return Rejection("wrist", ResultCode.STILL_COLLIDING, "a stand-in refusal")

        result = walk(Stages(), robot, scene, checker, "block_a", candidates=cands, budget=120.0, through="wrist",
                      limits=endless)
        assert result.code == ResultCode.PLANNING_FAILED, result.message
        return seen

    alone = set(tried([best])) | set(tried([twin]))
    both = tried([best, twin])
    assert len(both) == len(set(both))  # no way twice
    assert set(both) == alone  # and none lost
    assert len(tried([best])) + len(tried([twin])) > len(both)  # the pair shares ways


def test_a_new_candidate_ranked_first_is_walked_from_its_place(default_scene, robot):
    """A longer list may rank a candidate the shorter one did not hold ahead of those it did
    (on curved patches the search ranks within a slack).  The walk keeps the places of the
    candidates it holds and ranks the newcomer by its place in the longer list (by hand:
    the list [A, B0..B7, C] after a pool [B0..B7] adds A at rank 0 and C at rank 9), so its
    ways are not walked after those of every candidate before it."""
    from grasp_nodes.core.walk import newcomers

    ranked = synthesize(default_scene, "block_a", robot.fingertip_radius,
                        config=dataclasses.replace(SynthesisConfig(), max_candidates=10)).candidates
    a, bs, c = ranked[0], ranked[1:9], ranked[9]
    copies = [dataclasses.replace(b) for b in bs]  # the same candidates, as a new request returns them
    got = newcomers(bs, [a] + copies + [c])
    assert [(x is a, x is c, rank) for x, rank in got] == [(True, False, 0.0), (False, True, 9.0)]
    # A list that only adds at its end ranks the added ones at their places in the pool.
    assert [rank for _, rank in newcomers(bs, copies + [a, c])] == [8.0, 9.0]
