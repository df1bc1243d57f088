"""The wrist feasibility stage (report chapter 3) (layer: core).

For one contact candidate: prune (3.1), place the wrist for the ideal grasp and
solve the arm and finger IK (3.2), push out of collision with the fingertips held
(3.3), and, when the wrist had to move and the grasp plane has leeway, turn the
plane towards the fingers' first-joint plane, recompute the contacts and repeat
(3.4).  A final finger IK puts the fingertip centres back on their contacts.  The
stage walks the ranked candidates until one succeeds, keeping every rejection.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..collision import CollisionChecker
from ..geometry import invert_transform
from ..robot import FINGERS, RobotModel
from ..stability.synthesizer import ContactCandidate, contacts_in_plane
from ..world import Scene
from .ideal import HandGeometry, ik_for_palm, prune_reason, starting_palm_pose, uncrossed
from .pushout import PushConfig, PushResult, fingertip_centres, push_out

TIP_TOLERANCE = 1e-3  # m: fingertip centres this close to their contacts count as on them


@dataclass
class WristConfig:
    push: PushConfig = field(default_factory=PushConfig)
    adjust_rounds: int = 2  # grasp-plane adjustments (3.4) per candidate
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
class Rejection:
    stage: str
    candidate: int
    reason: str


@dataclass
class WristStageResult:
    grasp: WristGrasp | None
    index: int  # of the candidate that succeeded, -1 if none
    rejections: list[Rejection]
    seconds: float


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


def _check_final(robot: RobotModel, checker: CollisionChecker, q: np.ndarray, target: str) -> str | None:
    if not robot.within_limits(q):
        return "joint limits: the final configuration is outside the joint limits"
    contacts = checker.contacts(q, target=target)
    if contacts:
        c = max(contacts, key=lambda c: c.depth)
        return f"{len(contacts)} contacts remain after the IK polish ({c.link} with {c.other}, {c.depth * 1000:.1f} mm)"
    return None


def feasible_grasp(robot: RobotModel, scene: Scene, checker: CollisionChecker, object_id: str,
                   cand: ContactCandidate, config: WristConfig | None = None) -> WristGrasp | str:
    """A feasible grasp for one candidate, or the reason there is none."""
    cfg = config or WristConfig()
    hand = HandGeometry.of(robot)
    obj = scene.object(object_id)
    why = prune_reason(obj, cand, hand, robot.fingertip_radius)
    if why:
        return why
    q_ref = robot.full_q(scene.start_arm)
    pushes: list[PushResult] = []
    current = uncrossed(cand, hand)
    adjusted = 0
    last_reason = ""
    for _round in range(cfg.adjust_rounds + 1):
        T_palm0, _height = starting_palm_pose(current, hand)
        q0, why = ik_for_palm(robot, scene.T_world_base, T_palm0, current.centres, q_ref)
        if q0 is None:
            # Closer in, the fingers bend more: try a lower first-joint plane before giving up.
            for frac in (0.8, 0.6):
                T_palm0, _ = starting_palm_pose(current, hand, height=hand.l1 + frac * (_height - hand.l1))
                q0, why2 = ik_for_palm(robot, scene.T_world_base, T_palm0, current.centres, q_ref)
                if q0 is not None:
                    break
            if q0 is None:
                return why
        pushed = push_out(robot, checker, q0, current.centres, object_id, cfg.push)
        pushes.append(pushed)
        q, err = _polish(robot, checker, pushed.q, current.centres)
        if pushed.free and err <= TIP_TOLERANCE:
            bad = _check_final(robot, checker, q, object_id)
            if bad is None:
                T = checker.T_world_base @ robot.fk(q)[robot.link_index["palm"]]
                return WristGrasp(q, current, q0, T, pushes, err, adjusted)
            last_reason = bad
        elif not pushed.free:
            h = pushed.history[-1]
            last_reason = (f"still colliding after {cfg.push.max_iterations} iterations "
                           f"({h.arm_contacts} arm and {sum(h.finger_contacts.values())} finger contacts)")
        else:
            last_reason = f"fingertips {err * 1000:.1f} mm off their contacts after the IK polish"
        # 3.4: turn the grasp plane towards the first-joint plane of where the wrist went.
        T_now = checker.T_world_base @ robot.fk(pushed.q)[robot.link_index["palm"]]
        toward = -T_now[:3, 2]  # the palm axis, as an approach_from direction
        a = current.plane_normal * np.sign(current.plane_normal @ current.approach_from)
        angle = math.acos(float(np.clip(a @ toward, -1, 1)))
        if angle < math.radians(cfg.adjust_min_deg) or current.leeway < math.radians(cfg.adjust_min_leeway_deg):
            break
        turn = min(angle, 0.9 * current.leeway)
        axis = np.cross(a, toward)
        if np.linalg.norm(axis) < 1e-9:
            break
        axis /= np.linalg.norm(axis)
        new_a = a * math.cos(turn) + np.cross(axis, a) * math.sin(turn)
        nxt = contacts_in_plane(scene, object_id, robot.fingertip_radius, current.faces, new_a, new_a)
        if nxt is None:
            break
        nxt.leeway = max(0.0, current.leeway - turn)
        current = uncrossed(nxt, hand)
        adjusted += 1
    return last_reason


def wrist_stage(robot: RobotModel, scene: Scene, object_id: str, candidates: list[ContactCandidate],
                config: WristConfig | None = None, checker: CollisionChecker | None = None,
                deadline: float | None = None) -> WristStageResult:
    """Walk the ranked candidates until one gives a feasible grasp; every rejection is kept."""
    t0 = time.perf_counter()
    checker = checker or CollisionChecker(robot, scene)
    rejections: list[Rejection] = []
    for k, cand in enumerate(candidates):
        if deadline is not None and time.monotonic() > deadline:
            rejections.append(Rejection("wrist", k, "time budget spent before this candidate"))
            break
        out = feasible_grasp(robot, scene, checker, object_id, cand, config)
        if isinstance(out, WristGrasp):
            return WristStageResult(out, k, rejections, time.perf_counter() - t0)
        rejections.append(Rejection("wrist", k, out))
    return WristStageResult(None, -1, rejections, time.perf_counter() - t0)
