"""The whole plan (layer: core): contacts, wrist, approach, arm path, in the report's order.

The ranked contact candidates are walked through wrist feasibility, the approach and the
global path; a stage that rejects a candidate sends the walk to the next one, within a time
budget.  The result is the plan or the failure, with every rejection and its reason.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .approach import plan_approach
from .collision import CollisionChecker
from .cspace.planner import ArmPlanner, PathError
from .cspace.puma_map import CSpaceMap
from .errors import GraspError, InvalidRequestError
from .feasibility import feasible_grasp
from .feasibility.stage import Rejection
from .robot import RobotModel
from .selection import default_target
from .stability import synthesize
from .stability.synthesizer import ContactCandidate
from .world import Scene

SUCCESS, PLANNING_FAILED, INVALID_REQUEST, TIMED_OUT = 1, -1, -4, -6
STAGES = ("contacts", "wrist", "approach", "path")


@dataclass
class PlanResult:
    scene: str
    object_id: str
    code: int
    message: str
    stage: str = ""
    timings: dict[str, float] = field(default_factory=lambda: {s: 0.0 for s in (*STAGES, "total")})
    candidate: ContactCandidate | None = None
    final_state: np.ndarray | None = None
    approach: np.ndarray | None = None
    arm_path: np.ndarray | None = None
    rejections: list[Rejection] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.code == SUCCESS


def plan_grasp(robot: RobotModel, scene: Scene, cmap: CSpaceMap, object_id: str | None = None, faces=None,
               budget: float = 30.0, checker: CollisionChecker | None = None, arm_planner: ArmPlanner | None = None,
               progress=None,
               candidates: list[ContactCandidate] | None = None) -> PlanResult:
    """Plan a grasp of ``object_id`` (default: the scene's default target) within ``budget`` s.

    ``candidates`` replaces the contact synthesizer's ranking (they are walked in that order).
    """
    t0 = time.perf_counter()
    say = progress or (lambda s: None)
    if not np.isfinite(budget) or budget <= 0:
        raise InvalidRequestError(f"the time budget must be a positive number of seconds, got {budget}")
    target = object_id or default_target(robot, scene)
    result = PlanResult(scene.name, target, PLANNING_FAILED, "")
    deadline = t0 + budget
    checker = checker or CollisionChecker(robot, scene)
    q_start = robot.full_q(scene.start_arm)
    start_contacts = checker.contacts(q_start)
    if start_contacts:
        c = start_contacts[0]
        raise InvalidRequestError(f"the start pose of scene '{scene.name}' is in collision ({c.link} with {c.other})")
    if arm_planner is None:
        arm_planner = ArmPlanner(robot, scene, cmap, checker)

    def timed(stage, fn, *args, **kw):
        s = time.perf_counter()
        try:
            return fn(*args, **kw)
        finally:
            result.timings[stage] += time.perf_counter() - s

    if candidates is None:
        contacts = timed("contacts", synthesize, scene, target, robot.fingertip_radius, faces, deadline=deadline)
    else:
        from .stability import SynthesisResult

        contacts = SynthesisResult(target, list(candidates), [])
    say(f"contacts: {len(contacts.candidates)} candidates in {result.timings['contacts'] * 1000:.0f} ms")
    if not contacts.candidates:
        result.stage, result.message = "contacts", contacts.reason or "no stable contacts"
        result.rejections.append(Rejection("contacts", -1, result.message))
    for k, cand in enumerate(contacts.candidates):
        if time.perf_counter() > deadline:
            result.code, result.stage = TIMED_OUT, result.stage or "wrist"
            result.message = f"time budget of {budget:g} s spent after {k} candidates"
            break
        stage = "wrist"
        try:
            grasp = timed("wrist", feasible_grasp, robot, scene, checker, target, cand)
            if isinstance(grasp, str):
                result.rejections.append(Rejection("wrist", k, grasp))
                result.stage, result.message = "wrist", grasp
                continue
            stage = "approach"
            approach = timed("approach", plan_approach, robot, scene, checker, target, grasp.q, grasp.candidate)
            if isinstance(approach, str):
                result.rejections.append(Rejection("approach", k, approach))
                result.stage, result.message = "approach", approach
                continue
            stage = "path"
            try:
                path = timed("path", arm_planner.plan, q_start, approach.q[0])
            except PathError as exc:
                result.rejections.append(Rejection("path", k, f"{exc.which}: {exc.message}"))
                result.stage, result.message = "path", exc.message
                continue
        except GraspError as exc:
            result.rejections.append(Rejection(stage, k, exc.message))
            result.stage, result.message = stage, exc.message
            continue
        except (ValueError, ArithmeticError, IndexError, np.linalg.LinAlgError) as exc:
            # A numerical failure on one candidate's geometry rejects that candidate only.
            why = f"internal error on this candidate: {type(exc).__name__}: {exc}"
            result.rejections.append(Rejection(stage, k, why))
            result.stage, result.message = stage, why
            continue
        result.code, result.stage, result.message = SUCCESS, "", f"grasp of '{target}' with candidate {k}"
        result.candidate, result.final_state = grasp.candidate, grasp.q
        result.approach, result.arm_path = approach.q, path.q
        say(f"candidate {k}: feasible, approach {len(approach.q)} points, arm path {len(path.q)} points")
        break
    else:
        if contacts.candidates:
            result.message = f"no candidate of {len(contacts.candidates)} survived; last: {result.message}"
    result.timings["total"] = time.perf_counter() - t0
    return result


def result_to_json(robot: RobotModel, friction: float, r: PlanResult) -> dict:
    """The plan in the JSON contract of `grasp plan --json` (and `grasp call --json`)."""
    def rows(a):
        return [] if a is None else np.round(np.atleast_2d(a), 9).tolist()

    c = r.candidate
    contacts = {"fingers": ["left", "right", "thumb"], "faces": [], "points": [], "normals": [], "region_sizes": [],
                "plane": {"normal": [], "offset": 0.0}, "focus": None}
    if c is not None:
        contacts = {"fingers": ["left", "right", "thumb"], "faces": [int(f) for f in c.faces],
                    "points": rows(c.points), "normals": rows(c.normals), "region_sizes": np.round(c.region_sizes, 9).tolist(),
                    "plane": {"normal": np.round(c.plane_normal, 9).tolist(), "offset": round(float(c.plane_offset), 9)},
                    "focus": None if c.focus is None else np.round(c.focus, 9).tolist()}
    return {
        "scene": r.scene, "object": r.object_id, "code": r.code, "message": r.message, "stage": r.stage,
        "timings": {k: round(v, 6) for k, v in r.timings.items()},
        "friction": friction, "fingertip_radius": robot.fingertip_radius,
        "joint_names": list(robot.joint_names),
        "contacts": contacts,
        "final_state": [] if r.final_state is None else np.round(r.final_state, 9).tolist(),
        "approach": rows(r.approach),
        "arm_path": rows(r.arm_path),
        "rejections": [{"stage": x.stage, "candidate": x.candidate, "reason": x.reason} for x in r.rejections],
    }


def check_request(robot: RobotModel, scene: Scene, object_id: str | None, faces) -> str:
    """The target of a request (``object_id``, or the scene's default target when none is
    named); InvalidRequestError for an unknown object, or a face list that is not three
    faces of the target."""
    if object_id is not None and object_id not in scene.object_ids:
        raise InvalidRequestError(f"no object '{object_id}' in scene '{scene.name}' (objects: {', '.join(scene.object_ids)})")
    target = object_id or default_target(robot, scene)
    if faces is None:
        return target
    if len(faces) != 3:
        raise InvalidRequestError(f"give three face indices (left, right, thumb), got {len(faces)}")
    from .stability.synthesizer import patch_grouping

    n = len(patch_grouping(scene, target).members)
    bad = [int(f) for f in faces if not 0 <= int(f) < n]
    if bad:
        raise InvalidRequestError(f"faces {bad} out of range: object '{target}' has faces 0..{n - 1}")
    return target


__all__ = ["PlanResult", "plan_grasp", "result_to_json", "check_request", "GraspError"]
