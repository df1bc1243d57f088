"""Chapter 3 of the report: a feasible wrist and hand configuration (layer: core)."""

from .pushout import PushConfig, push_out
from .stage import Rejection, WristConfig, WristGrasp, WristStageResult, feasible_grasp, wrist_stage

__all__ = ["PushConfig", "push_out", "Rejection", "WristConfig", "WristGrasp", "WristStageResult", "feasible_grasp",
           "wrist_stage"]
