"""Chapter 3 of the report: a feasible wrist and hand configuration (layer: core)."""

from ..types import Rejection
from .pushout import PushConfig, push_out
from .stage import WristConfig, WristGrasp, WristStageResult, feasible_grasp, wrist_stage

__all__ = ["PushConfig", "push_out", "Rejection", "WristConfig", "WristGrasp", "WristStageResult", "feasible_grasp",
           "wrist_stage"]
