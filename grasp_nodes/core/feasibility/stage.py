"""The wrist feasibility stage (report chapter 3) (layer: core).

For one contact candidate: prune (3.1), place the wrist for the ideal grasp and
solve the arm and finger IK (3.2), push out of collision with the fingertips held
(3.3), and, when the wrist had to move and the grasp plane has leeway, turn the
plane towards the fingers' first-joint plane, recompute the contacts and repeat
(3.4).  A final finger IK puts the fingertip centres back on their contacts.  The
stage walks the ranked candidates until one succeeds, keeping every rejection.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..collision import CollisionChecker
from ..errors import ResultCode
from ..geometry import invert_transform, rotate_about
from ..params import param
from ..robot import FINGERS, RobotModel
from ..stability.synthesizer import contacts_in_plane
from ..types import ContactCandidate, Rejection
from ..world import Scene
from .ideal import HandGeometry, hold_palm_pose, ik_for_palm, prune_reason, starting_palm_pose, uncrossed
from .pushout import PushConfig, PushResult, fingertip_centres, push_out
from .realise import HEIGHT_FRACTIONS, WristHold

TIP_TOLERANCE = 1e-3  # m: fingertip centres this close to their contacts count as on them


@dataclass
class WristConfig:
    push: PushConfig = field(default_factory=PushConfig)
    adjust_rounds: int = param(2, "grasp-plane adjustments per candidate (report 3.4)", 0, 10)
    adjust_min_deg: float = 2.0  # wrist turned less than this: no adjustment
    adjust_min_leeway_deg: float = 10.0  # the report adjusts only planes with real leeway


@dataclass
class WristGrasp:
    """A feasible grasp: all 15 joints ``q`` (rad), the candidate it holds (perhaps adjusted),
    the starting configuration, the palm pose T_world_palm (4, 4) and the push-out history."""

    q: np.ndarray
    candidate: ContactCandidate
    q_start: np.ndarray
    T_world_palm: np.ndarray
    pushes: list[PushResult]
    tip_error: float
    adjusted: int = 0

    @property
    def iterations(self) -> int:
        return sum(p.iterations for p in self.pushes)


@dataclass
class WristStageResult:
    grasp: WristGrasp | None
    index: int  # of the candidate that succeeded, -1 if none
    rejections: list[Rejection]
    seconds: float
    realisation: str = ""  # how the grasp holds the candidate


# Iterations before the stall test applies to a push whose end turns the grasp plane
# (docs/walk.md, "Turning pushes stall after 30": no push that ended free would have stopped).
TURN_STALL_AFTER = 30


def _polish(robot: RobotModel, checker: CollisionChecker, q: np.ndarray, centres: np.ndarray) -> tuple[np.ndarray, float]:
    """Finger IK at the current wrist, nearest the current fingers: tips back on their contacts."""
    T = robot.fk(q)
    T_world_palm = checker.T_world_base @ T[robot.link_index["palm"]]
    T_palm_world = invert_transform(T_world_palm)
    tips = (T_palm_world[:3, :3] @ centres.T).T + T_palm_world[:3, 3]
    q2 = q.copy()
    for i, f in enumerate(FINGERS):
        sols = robot.finger_ik(f, tips[i], q[6 + 3 * i:9 + 3 * i])
        if sols:
            q2[6 + 3 * i:9 + 3 * i] = sols[0]
    err = float(np.linalg.norm(fingertip_centres(robot, checker.T_world_base, robot.fk(q2)) - centres))
    return q2, err


def _check_final(robot: RobotModel, checker: CollisionChecker, q: np.ndarray, target: str) -> Rejection | None:
    if not robot.within_limits(q):
        return Rejection("wrist", ResultCode.JOINT_LIMITS, "joint limits: the final configuration is outside the joint limits")
    contacts = checker.contacts(q, target=target)
    if contacts:
        c = max(contacts, key=lambda c: c.depth)
        return Rejection("wrist", ResultCode.FINAL_COLLISION, f"{len(contacts)} contacts remain after the IK polish "
                         f"({c.link} with {c.other}, {c.depth * 1000:.1f} mm)")
    return None


def _ideal_configuration(robot: RobotModel, scene: Scene, hand: HandGeometry, cand: ContactCandidate, q_ref: np.ndarray,
                         hold: WristHold) -> tuple[np.ndarray | None, Rejection | None]:
    """Steps 1-4 of 3.2 and the IK, as ``hold`` says: (q0, None) or (None, the rejection)."""
    _, height = starting_palm_pose(cand, hand)
    fractions = HEIGHT_FRACTIONS if hold.height_fraction <= 0 else (hold.height_fraction,)
    why = None
    for frac in fractions:  # closer in, the fingers bend more
        T_palm0 = hold_palm_pose(cand, hand, hold.palm_turn, frac, height)
        q0, why = ik_for_palm(robot, scene.T_world_base, T_palm0, cand.centres, q_ref, hold.arm_branch)
        if q0 is not None:
            return q0, None
    return None, why


def feasible_grasp(robot: RobotModel, scene: Scene, checker: CollisionChecker, object_id: str,
                   cand: ContactCandidate, config: WristConfig | None = None,
                   hold: WristHold | None = None) -> WristGrasp | Rejection:
    """A feasible grasp for one candidate, or why there is none.

    ``hold`` None is the report's single placement: fingers uncrossed over shared faces,
    the ideal palm turn, the first IK branch.  A :class:`WristHold` (from the walk's
    realisations) takes the candidate's finger order as given and places the hand as it says.
    """
    cfg = config or WristConfig()
    hand = HandGeometry.of(robot)
    obj = scene.object(object_id)
    pruned = prune_reason(obj, cand, hand, robot.fingertip_radius)
    if pruned:
        return Rejection("wrist", ResultCode.PRUNED, pruned)
    q_ref = robot.full_q(scene.start_arm)
    pushes: list[PushResult] = []
    current = uncrossed(cand, hand) if hold is None else cand
    hold = hold or WristHold()
    adjusted = 0
    last: Rejection | None = None
    for _round in range(cfg.adjust_rounds + 1):
        q0, why = _ideal_configuration(robot, scene, hand, current, q_ref, hold)
        if q0 is None:
            assert why is not None  # _ideal_configuration gives a configuration or its rejection
            return last if last is not None and _round else why
        # Later rounds (3.4) keep to the branch the first one took.
        q_ref, hold = q0, dataclasses.replace(hold, arm_branch=0)
        # A push whose end turns the plane (3.4) runs longer before the stall test applies:
        # where the wrist went says where to turn (docs/walk.md, "Stalled pushes turn the
        # plane too").
        will_turn = _round < cfg.adjust_rounds and current.leeway >= math.radians(cfg.adjust_min_leeway_deg)
        push_cfg = (dataclasses.replace(cfg.push, stall_after=max(cfg.push.stall_after, TURN_STALL_AFTER))
                    if will_turn else cfg.push)
        pushed = push_out(robot, checker, q0, current.centres, object_id, push_cfg)
        pushes.append(pushed)
        q, err = _polish(robot, checker, pushed.q, current.centres)
        if pushed.free and err <= TIP_TOLERANCE:
            bad = _check_final(robot, checker, q, object_id)
            if bad is None:
                T = checker.T_world_base @ robot.fk(q)[robot.link_index["palm"]]
                return WristGrasp(q, current, q0, T, pushes, err, adjusted)
            last = bad
        elif not pushed.free:
            # Stuck on another object (not the target, not what it stands on): the same
            # contacts held from elsewhere may clear it, so the walk keeps it apart (walk.py).
            on_obstacle = pushed.touching - {object_id} - scene.supports(object_id)
            last = Rejection("wrist", ResultCode.STILL_ON_OBSTACLE if on_obstacle else ResultCode.STILL_COLLIDING,
                             pushed.why_not_free())
        else:
            last = Rejection("wrist", ResultCode.TIPS_OFF, f"fingertips {err * 1000:.1f} mm off their contacts after the IK polish")
        # 3.4: turn the grasp plane towards the first-joint plane of where the wrist went.
        T_now = checker.T_world_base @ robot.fk(pushed.q)[robot.link_index["palm"]]
        toward = -T_now[:3, 2]  # the palm axis, as an approach_from direction
        a = current.towards_palm
        angle = math.acos(float(np.clip(a @ toward, -1, 1)))
        if angle < math.radians(cfg.adjust_min_deg) or current.leeway < math.radians(cfg.adjust_min_leeway_deg):
            break
        turn = min(angle, 0.9 * current.leeway)
        axis = np.cross(a, toward)
        if np.linalg.norm(axis) < 1e-9:
            break
        axis /= np.linalg.norm(axis)
        new_a = rotate_about(a, axis, turn)
        nxt = contacts_in_plane(scene, object_id, robot.fingertip_radius, current.faces, new_a, new_a)
        if nxt is None:
            break
        nxt.leeway = max(0.0, current.leeway - turn)
        current = uncrossed(nxt, hand)
        adjusted += 1
    assert last is not None  # every round that did not return set it
    return last


def wrist_stage(robot: RobotModel, scene: Scene, object_id: str, candidates: list[ContactCandidate],
                config: WristConfig | None = None, checker: CollisionChecker | None = None,
                deadline: float | None = None) -> WristStageResult:
    """Walk the ranked candidates and their realisations through the wrist stage alone
    (the plan's own walk, stopped after this stage) until one gives a feasible grasp."""
    from ..walk import InProcessStages, walk

    t0 = time.perf_counter()
    checker = checker or CollisionChecker(robot, scene)
    stages = InProcessStages(robot, scene, checker, wrist_config=config)
    budget = 1e9 if deadline is None else max(1e-3, deadline - time.perf_counter())
    out = walk(stages, robot, scene, checker, object_id, candidates=candidates, budget=budget, through="wrist")
    rejections = [r for r in out.rejections if r.stage == "wrist"]
    return WristStageResult(out.grasp, out.index, rejections, time.perf_counter() - t0, out.realisation)
