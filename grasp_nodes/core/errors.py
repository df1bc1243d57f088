"""The one table of result codes, and the error family of the pure core (layer: core; no ROS).

Every outcome the planner reports has a code from :class:`ResultCode`, in the style of
MoveIt's ``MoveItErrorCodes``; ``grasp_msgs/msg/ResultCode.msg`` declares the same
constants (a test holds the two equal).  Every failure the core raises on purpose is a
:class:`GraspError` carrying its code, so a node turns an exception into a response, and
the command line into an exit status, without reading its text: :func:`code_of` and
:func:`exit_status` are the only places that decide.
"""

from __future__ import annotations


class ResultCode:
    """Result codes (int): 1 for success, negative for everything else.

    -1..-9 end a whole request, -20..-54 say why one stage gave up one way of holding one
    contact candidate (a :class:`~.types.Rejection`), -99 is a bug or a numerical failure.
    """

    SUCCESS = 1
    PLANNING_FAILED = -1  # the request ran: every candidate was rejected
    INVALID_SCENE = -2  # a scene (or its mesh) that cannot be used
    INVALID_ROBOT = -3  # a robot description that cannot be loaded
    INVALID_REQUEST = -4  # an unknown object, bad numbers, out-of-range indices
    TIMED_OUT = -6  # the request's time budget ran out
    STAGE_UNAVAILABLE = -7  # a stage of the graph did not answer or is not there
    CANCELED = -8  # the goal was cancelled
    NO_CONTACTS = -20  # contacts: no stable fingertip contacts
    HELD_LIKE_FAILED = -30  # wrist: held like candidates whose ways kept failing (left until the others were tried)
    NO_IK = -31  # wrist: the arm cannot put the wrist there within its joint limits
    OUT_OF_REACH = -32  # wrist: the wrist centre lies outside the arm's workspace
    NO_HAND_IK = -33  # wrist: a finger cannot reach its contact from this palm pose
    PRUNED = -34  # wrist: the object reaches past the fingertips towards the palm (3.1)
    HAND_HITS_OBSTACLE = -35  # wrist: the palm of the ideal grasp sits inside another object
    STILL_COLLIDING = -36  # wrist: the push-out of eq. 3.12 did not free the hand and arm
    TIPS_OFF = -37  # wrist: the fingertips are off their contacts after the IK polish
    FINAL_COLLISION = -38  # wrist: the final configuration touches something
    JOINT_LIMITS = -39  # wrist: the final configuration is outside the joint limits
    STILL_ON_OBSTACLE = -40  # wrist: eq. 3.12 did not free the hand and arm, which still touch another object
    NO_DIRECTION = -41  # approach: no clear approach direction
    APPROACH_NO_IK = -42  # approach: no IK for a step of the approach
    APPROACH_TOUCHES = -43  # approach: a fingertip touches the target early
    APPROACH_COLLIDES = -44  # approach: a point between steps collides
    FINGER_CANNOT_OPEN = -45  # approach: a finger cannot open wide enough to pass the target
    PATH_START = -51  # path: the start configuration cannot be used
    PATH_GOAL = -52  # path: the goal configuration cannot be used
    PATH_NOT_CONNECTED = -53  # path: start and goal are not joined through free C-space
    PATH_VERIFICATION = -54  # path: a piece of the path collides and could not be repaired
    INTERNAL = -99  # a bug, or a numerical failure on one candidate's geometry

    @classmethod
    def names(cls) -> dict[int, str]:
        """{code: NAME} of every code."""
        return {v: k for k, v in vars(cls).items() if k.isupper() and isinstance(v, int)}


# Exit statuses of the command line, decided from the code alone.
EXIT_OK, EXIT_NO_PLAN, EXIT_BAD_INPUT, EXIT_UNAVAILABLE, EXIT_CANCELED = 0, 1, 2, 3, 130
BAD_INPUT = frozenset({ResultCode.INVALID_SCENE, ResultCode.INVALID_ROBOT, ResultCode.INVALID_REQUEST})
UNAVAILABLE = frozenset({ResultCode.STAGE_UNAVAILABLE, ResultCode.INTERNAL})


def exit_status(code: int) -> int:
    """The exit status for a result code: 0 success, 2 bad input and only bad input, 3 the
    job could not be done (a stage not there, an internal error), 130 cancelled, else 1
    (the job ran and found no answer)."""
    if code == ResultCode.SUCCESS:
        return EXIT_OK
    if code in BAD_INPUT:
        return EXIT_BAD_INPUT
    if code in UNAVAILABLE:
        return EXIT_UNAVAILABLE
    if code == ResultCode.CANCELED:
        return EXIT_CANCELED
    return EXIT_NO_PLAN


def code_of(exc: BaseException) -> int:
    """The result code of an exception: its own for a :class:`GraspError`, INTERNAL for
    anything else (a bug: the caller answers with it and keeps serving)."""
    return exc.code if isinstance(exc, GraspError) else ResultCode.INTERNAL


def message_of(exc: BaseException) -> str:
    """The sentence for people: a GraspError's message, or the type and text of a bug."""
    return exc.message if isinstance(exc, GraspError) else f"internal error: {type(exc).__name__}: {exc}"


class GraspError(Exception):
    """Base of every error the core raises on purpose; ``code`` is a :class:`ResultCode`."""

    code: int = ResultCode.PLANNING_FAILED
    stage = ""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message


class SceneError(GraspError):
    """A scene file that cannot be used; names the file, the object and the field."""

    code = ResultCode.INVALID_SCENE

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

    code = ResultCode.INVALID_ROBOT


class InvalidRequestError(GraspError):
    """A request with an unknown object, bad numbers or out-of-range indices."""

    code = ResultCode.INVALID_REQUEST


class NoIKSolutionError(GraspError):
    """No joint configuration within limits reaches the asked pose."""

    code = ResultCode.NO_IK


class StageTimeout(GraspError):
    """A stage did not answer within the request's budget (TIMED_OUT), or is not there
    (STAGE_UNAVAILABLE): the walk stops and names it."""

    def __init__(self, stage: str, message: str, code: int = ResultCode.TIMED_OUT):
        super().__init__(message)
        self.stage, self.code = stage, code


class PathError(GraspError):
    """No arm path; ``which`` is one of: start, goal, unreachable, no_path, verification."""

    CODES = {"start": ResultCode.PATH_START, "no_path": ResultCode.PATH_START, "goal": ResultCode.PATH_GOAL,
             "unreachable": ResultCode.PATH_NOT_CONNECTED, "verification": ResultCode.PATH_VERIFICATION}

    def __init__(self, which: str, message: str):
        super().__init__(message)
        self.which = which
        self.code = self.CODES.get(which, ResultCode.PATH_NOT_CONNECTED)
