"""The values every stage of the pipeline passes on (layer: core; no ROS).

:class:`ContactCandidate` (chapter 2's answer, what the wrist, approach and path stages
hold), :class:`Rejection` (one stage giving up one way of holding one candidate) and
:class:`PlanResult` (the outcome of one request).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import ResultCode

if TYPE_CHECKING:
    from .stability.grasp_plane import Leeway

STAGES = ("contacts", "wrist", "approach", "path")


@dataclass(frozen=True)
class Rejection:
    """One stage giving up one realisation of one contact candidate.

    ``candidate`` is the index in the contact synthesizer's ranking (-1: not about one
    candidate); ``realisation`` says which way of holding the contacts was tried
    (palm side, palm turn, plane turn, finger order, arm IK branch); ``code`` is a
    :class:`~.errors.ResultCode` and ``reason`` the sentence for people.
    """

    stage: str
    code: int
    reason: str
    candidate: int = -1
    realisation: str = ""

    @property
    def code_name(self) -> str:
        return ResultCode.names().get(self.code, str(self.code))

    def to_dict(self) -> dict:
        """The JSON form (``grasp plan --json`` and the other commands' JSON)."""
        return {"stage": self.stage, "candidate": int(self.candidate), "code": int(self.code), "reason": self.reason,
                "realisation": self.realisation}


@dataclass
class ContactCandidate:
    """One stable fingertip grasp of the target.

    Arrays are in the world frame, one row per finger (left, right, thumb):
    ``points`` surface contact points (3, 3); ``centres`` fingertip centres (3, 3),
    on the object grown by the fingertip radius and in the grasp plane;
    ``normals`` inward unit surface normals (3, 3); ``regions`` the contact region of
    each fingertip centre as a segment (3, 2, 3); ``region_sizes`` (3,) m;
    ``effective_friction`` (3,).  The grasp plane is ``plane_normal . x = plane_offset``;
    ``approach_from`` (3,) is the unit vector from the plane towards the palm.
    ``focus`` (3,) is the focus point, or None when it is at infinity and the
    forces run along ``force_direction`` (3,).
    """

    object_id: str
    faces: tuple[int, int, int]
    grasp_class: str  # parallel | nearly_parallel | convex | concave (fig. 2.10)
    method: str
    orientation: str
    plane_normal: np.ndarray
    plane_offset: float
    approach_from: np.ndarray
    focus: np.ndarray | None
    force_direction: np.ndarray | None
    points: np.ndarray
    centres: np.ndarray
    normals: np.ndarray
    regions: np.ndarray
    region_sizes: np.ndarray
    effective_friction: np.ndarray
    leeway: float
    leeway_axis: np.ndarray
    approx_smallest: float | None = None
    exact_smallest: float | None = None
    residual: float = float("nan")
    certified: bool = False
    priority: int = 1  # 0: a preferred configuration with its focus at infinity (6.2.1)
    leeway_curve: Leeway | None = field(default=None, repr=False)
    on_surface: bool = True  # False until a candidate on a nearly planar patch is settled (see settled())
    certificate: Any = field(default=None, repr=False, compare=False)  # stability.certificate.Certificate
    known_epsilon: float = 0.0  # the quality as received, for a candidate rebuilt from a message

    @property
    def epsilon(self) -> float:
        """Ferrari-Canny quality of the grasp: from its certificate (worked out on first use),
        else as received."""
        return self.certificate.epsilon if self.certificate is not None else self.known_epsilon

    @property
    def towards_palm(self) -> np.ndarray:
        """The grasp plane's normal (3,) on the side the palm comes from."""
        return self.plane_normal * np.sign(self.plane_normal @ self.approach_from)

    @property
    def smallest_region(self) -> float:
        return float(self.region_sizes.min())

    @property
    def smallest_friction(self) -> float:
        return float(self.effective_friction.min())

    def identity(self) -> tuple:
        """What tells one candidate from another on every request: its patches, contact points
        and palm side (the same contacts are two candidates, one for each side of the plane)."""
        return (tuple(int(f) for f in self.faces), tuple(np.round(np.asarray(self.points, float), 9).ravel().tolist()),
                tuple(np.round(np.asarray(self.approach_from, float), 9).tolist()))

    def rank_key(self) -> tuple:
        """Preferred configurations first (6.2.1), then the largest smallest region,
        then approaches from above (the table is below)."""
        key = self.__dict__.get("_rank_key")
        if key is None:
            key = (self.priority, -round(self.smallest_region, 6), -float(self.approach_from[2]))
            self.__dict__["_rank_key"] = key
        return key



@dataclass
class PlanResult:
    """The outcome of one request: the plan (``candidate``, ``final_state`` (15,),
    ``approach`` (N, 15), ``arm_path`` (M, 15), rad) or the failure (``code``, ``stage``,
    ``message``), with every rejection on the way and the seconds spent per stage."""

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
    grasp: Any = None  # the wrist stage's WristGrasp (in process) of the plan
    index: int = -1  # the candidate's rank
    realisation: str = ""  # how the plan holds it
    tried: int = 0  # realisations that reached the wrist stage

    @property
    def ok(self) -> bool:
        return self.code == ResultCode.SUCCESS
