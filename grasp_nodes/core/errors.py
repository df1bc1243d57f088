"""Error family of the pure core (layer: core; no ROS imports).

Every failure the planner reports is a :class:`GraspError`. Each subclass carries a
``code`` in the style of MoveIt's ``MoveItErrorCodes`` so that nodes can map an
exception to a response code without inspecting its text.
"""

from __future__ import annotations


class GraspError(Exception):
    """Base of every error the core raises on purpose."""

    code = -1  # FAILURE
    stage = ""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message


class SceneError(GraspError):
    """A scene file that cannot be used; names the file, the object and the field."""

    code = -2  # INVALID_SCENE (planning-scene errors in MoveIt's style)

    def __init__(self, file: str, message: str, obj: str | None = None, field: str | None = None):
        where = [f"scene {file}"]
        if obj is not None:
            where.append(f"object '{obj}'")
        if field is not None:
            where.append(f"field '{field}'")
        super().__init__(f"{', '.join(where)}: {message}")
        self.file, self.obj, self.field = file, obj, field


class URDFError(GraspError):
    """A robot description that cannot be loaded or lacks a structure we rely on."""

    code = -3


class InvalidRequestError(GraspError):
    """A request with an unknown object, bad numbers or out-of-range indices."""

    code = -4  # INVALID_GOAL_CONSTRAINTS-like


class NoIKSolutionError(GraspError):
    """No joint configuration within limits reaches the asked pose."""

    code = -31  # MoveIt's NO_IK_SOLUTION
