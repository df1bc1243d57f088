"""Which object a request means when it names none (layer: core)."""

from __future__ import annotations

import numpy as np

from .errors import InvalidRequestError
from .robot import FINGERS, RobotModel
from .world import Scene


def hand_span(robot: RobotModel) -> float:
    """Largest distance (m) across which two fingertips can face each other: twice the
    reach of a finger from the palm axis (knuckle circle radius plus links 2 and 3)."""
    reach = [float(np.linalg.norm(robot.fingers[f].T_palm_base[:2, 3])) + robot.fingers[f].l2 + robot.fingers[f].l3
             for f in FINGERS]
    return 2.0 * min(reach)


def graspable_objects(robot: RobotModel, scene: Scene) -> list[str]:
    """The objects, in the scene file's order, whose bounding box fits within the hand's span."""
    span = hand_span(robot)
    out = []
    for o in scene.objects:
        extent = np.ptp(o.solid.vertices, axis=0)
        if float(np.sort(extent)[:2].max()) < span and float(np.linalg.norm(extent)) < 1.5 * span:
            out.append(o.id)
    return out


def default_target(robot: RobotModel, scene: Scene) -> str:
    """The first object in the scene file whose bounding box fits within the hand's span."""
    graspable = graspable_objects(robot, scene)
    if graspable:
        return graspable[0]
    span = hand_span(robot)
    raise InvalidRequestError(f"scene '{scene.name}' has no object small enough for the hand (span {span:.3f} m); name one with --object")
