"""The whole plan (layer: core): contacts, wrist, approach, arm path, in the report's order.

``plan_grasp`` checks the request and runs the one candidate walk (:mod:`.walk`) on the
stages in this process.  The grasp_planner node runs the same walk on the stage nodes.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .collision import CollisionChecker
from .cspace.planner import ArmPlanner
from .cspace.puma_map import CSpaceMap
from .errors import GraspError, InvalidRequestError
from .robot import RobotModel
from .selection import default_target
from .types import ContactCandidate, PlanResult
from .walk import InProcessStages, WalkLimits, walk
from .world import Scene


def plan_grasp(robot: RobotModel, scene: Scene, cmap: CSpaceMap, object_id: str | None = None, faces=None,
               budget: float = 30.0, checker: CollisionChecker | None = None, arm_planner: ArmPlanner | None = None,
               progress=None, candidates: list[ContactCandidate] | None = None,
               limits: WalkLimits | None = None) -> PlanResult:
    """Plan a grasp of ``object_id`` (default: the scene's default target) within ``budget`` s.

    ``candidates`` replaces the contact synthesizer's ranking (they are walked in that order).
    InvalidRequestError for a bad budget or a start pose in collision.
    """
    if not np.isfinite(budget) or budget <= 0:
        raise InvalidRequestError(f"the time budget must be a positive number of seconds, got {budget}")
    target = object_id or default_target(robot, scene)
    checker = checker or CollisionChecker(robot, scene)
    check_start(robot, scene, checker)
    if arm_planner is None:
        arm_planner = ArmPlanner(robot, scene, cmap, checker)
    stages = InProcessStages(robot, scene, checker, arm_planner)
    return walk(stages, robot, scene, checker, target, faces, budget, candidates, progress=progress, limits=limits)


def check_start(robot: RobotModel, scene: Scene, checker: CollisionChecker) -> None:
    """InvalidRequestError when the scene's start pose is in collision."""
    start_contacts = checker.contacts(robot.full_q(scene.start_arm))
    if start_contacts:
        c = start_contacts[0]
        raise InvalidRequestError(f"the start pose of scene '{scene.name}' is in collision ({c.link} with {c.other})")


def result_to_json(robot: RobotModel, friction: float, r: PlanResult) -> dict:
    """The plan in the JSON contract of `grasp plan --json` (and `grasp call --json`)."""
    def rows(a):
        return [] if a is None else np.round(np.atleast_2d(a), 9).tolist()

    c = r.candidate
    contacts: dict[str, Any] = {"fingers": ["left", "right", "thumb"], "faces": [], "points": [], "normals": [], "region_sizes": [],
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
        "rejections": [x.to_dict() for x in r.rejections],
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


__all__ = ["PlanResult", "plan_grasp", "result_to_json", "check_request", "check_start", "GraspError"]
