"""Chapter 4 of the report: near reachability, the approach into the grasp (layer: core)."""

from .straight_line import Approach, ApproachConfig, plan_approach

__all__ = ["Approach", "ApproachConfig", "plan_approach"]
