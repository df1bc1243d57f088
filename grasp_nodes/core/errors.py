"""Error family of the pure core (layer: core; no ROS imports).

Every failure the planner reports is a :class:`GraspError`. Each subclass carries a
``code`` in the style of MoveIt's ``MoveItErrorCodes`` so that nodes can map an
exception to a response code without inspecting its text.
"""

from __future__ import annotations

from dataclasses import dataclass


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


# ----------------------------------------------------------------------------- rejections
# Why one realisation of a contact candidate was given up.  The codes are part of the
# message contract: grasp_msgs/msg/StageRejection.msg declares the same numbers.
class Reject:
    """Rejection codes (int), by stage.  Negative, in the MoveIt style of the request codes."""

    TIMED_OUT = -6  # the request's time budget ran out before this candidate
    STAGE_UNAVAILABLE = -7  # a stage of the graph did not answer
    NO_CONTACTS = -20  # contacts: no stable fingertip contacts
    NO_IK = -31  # wrist: the arm cannot put the wrist there within its joint limits
    OUT_OF_REACH = -32  # wrist: the wrist centre lies outside the arm's workspace
    NO_HAND_IK = -33  # wrist: a finger cannot reach its contact from this palm pose
    PRUNED = -34  # wrist: the object reaches past the fingertips towards the palm (3.1)
    HAND_HITS_OBSTACLE = -35  # wrist: the palm of the ideal grasp sits inside another object
    STILL_COLLIDING = -36  # wrist: the push-out of eq. 3.12 did not free the hand and arm
    TIPS_OFF = -37  # wrist: the fingertips are off their contacts after the IK polish
    FINAL_COLLISION = -38  # wrist: the final configuration touches something
    JOINT_LIMITS = -39  # wrist: the final configuration is outside the joint limits
    NO_DIRECTION = -41  # approach: no clear approach direction
    APPROACH_NO_IK = -42  # approach: no IK for a step of the approach
    APPROACH_TOUCHES = -43  # approach: a fingertip touches the target early
    APPROACH_COLLIDES = -44  # approach: a point between steps collides
    FINGER_CANNOT_OPEN = -45  # approach: a finger cannot open wide enough to pass the target
    PATH_START = -51  # path: the start configuration cannot be used
    PATH_GOAL = -52  # path: the goal configuration cannot be used
    PATH_NOT_CONNECTED = -53  # path: start and goal are not joined through free C-space
    PATH_VERIFICATION = -54  # path: a piece of the path collides and could not be repaired
    INTERNAL = -99  # a numerical failure on this candidate's geometry

    @classmethod
    def names(cls) -> dict[int, str]:
        """{code: NAME} of every rejection code."""
        return {v: k for k, v in vars(cls).items() if k.isupper() and isinstance(v, int)}


@dataclass(frozen=True)
class Rejection:
    """One stage giving up one realisation of one contact candidate.

    ``candidate`` is the index in the contact synthesizer's ranking (-1: not about one
    candidate); ``realisation`` says which way of holding the contacts was tried
    (palm side, palm turn, plane turn, finger order, arm IK branch); ``code`` is a
    :class:`Reject` code and ``reason`` the sentence for people.
    """

    stage: str
    code: int
    reason: str
    candidate: int = -1
    realisation: str = ""

    @property
    def code_name(self) -> str:
        return Reject.names().get(self.code, str(self.code))

    def to_dict(self) -> dict:
        """The JSON form (``grasp plan --json`` and the other commands' JSON)."""
        return {"stage": self.stage, "candidate": int(self.candidate), "code": int(self.code), "reason": self.reason,
                "realisation": self.realisation}
