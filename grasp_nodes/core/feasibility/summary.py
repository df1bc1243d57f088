"""Plain-data view of the wrist stage for JSON (layer: core)."""

from __future__ import annotations

import numpy as np

from ..robot import RobotModel
from ..stability.summary import candidate_to_dict
from .stage import WristStageResult


def wrist_to_dict(robot: RobotModel, scene_name: str, object_id: str, result: WristStageResult) -> dict:
    g = result.grasp
    out = {
        "scene": scene_name,
        "object": object_id,
        "joint_names": list(robot.joint_names),
        "feasible": g is not None,
        "candidate": result.index,
        "seconds": round(result.seconds, 6),
        "rejections": [r.to_dict() for r in result.rejections],
    }
    if g is not None:
        out.update({
            "final_state": np.round(g.q, 9).tolist(),
            "start_state": np.round(g.q_start, 9).tolist(),
            "tip_error": g.tip_error,
            "adjusted": g.adjusted,
            "contacts": candidate_to_dict(g.candidate),
            "iterations": [{"arm_contacts": h.arm_contacts, "finger_contacts": h.finger_contacts,
                            "tip_error": h.tip_error, "wrist_position": np.round(h.wrist_position, 9).tolist(),
                            "wrist_ypr": np.round(h.wrist_ypr, 9).tolist()} for p in g.pushes for h in p.history],
        })
    return out
