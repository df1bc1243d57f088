"""wrist_feasibility node: a feasible arm and hand configuration for a contact candidate
(report ch. 3) (layer: ROS).

Service /wrist_feasibility/solve (grasp_msgs/srv/WristFeasibility); latches the last
feasible grasp on /wrist_feasibility/grasp (sensor_msgs/JointState, all 15 joints).
"""

from __future__ import annotations

import math

from rclpy.node import Node

from .. import interfaces as ifc
from ..convert import candidate_from_msg, candidate_msg, joint_state_from_q
from ..core.errors import InvalidRequestError, ResultCode
from ..core.feasibility import PushConfig, WristConfig, WristGrasp, feasible_grasp
from ..core.feasibility.realise import WristHold
from .common import GraphNode, config_from, publish_soon, run


class WristFeasibilityNode(GraphNode, Node):
    config_classes = (PushConfig, WristConfig)

    def __init__(self, scene_path: str | None = None):
        Node.__init__(self, "wrist_feasibility")
        self.setup(scene_path)
        self.load_world()
        self._grasp = ifc.publisher(self, ifc.WRIST_GRASP)
        self._service = self.serve(ifc.WRIST_FEASIBILITY, self.on_solve)
        self.ready()

    def on_solve(self, request, response) -> None:
        cfg = config_from(self, WristConfig, push=config_from(self, PushConfig))
        if request.object_id not in self.scene.object_ids:
            raise InvalidRequestError(f"no object '{request.object_id}' in scene '{self.scene.name}'")
        cand = candidate_from_msg(request.candidate, request.object_id)
        out = feasible_grasp(self.robot, self.scene, self.checker, request.object_id, cand, cfg, hold_from_request(request))
        if not isinstance(out, WristGrasp):
            response.error_code, response.message = out.code, out.reason
            return
        response.error_code, response.message = ResultCode.SUCCESS, "feasible"
        response.state = joint_state_from_q(out.q, self.robot.joint_names, self.get_clock().now().to_msg())
        response.candidate = candidate_msg(out.candidate)
        response.iterations, response.fingertip_error = out.iterations, out.tip_error
        publish_soon(self, self._grasp, response.state)


def hold_from_request(request) -> WristHold:
    """The hold of a WristFeasibility request; InvalidRequestError naming a bad field."""
    if not math.isfinite(request.palm_turn) or abs(request.palm_turn) > math.pi:
        raise InvalidRequestError(f"palm_turn must be finite and within [-pi, pi] rad, got {request.palm_turn}")
    if not math.isfinite(request.height_fraction) or not 0.0 <= request.height_fraction <= 1.0:
        raise InvalidRequestError(f"height_fraction must be in [0, 1], got {request.height_fraction}")
    if not 0 <= request.arm_branch < 8:
        raise InvalidRequestError(f"arm_branch must be in 0..7 (the Puma has at most 8 IK branches), got {request.arm_branch}")
    return WristHold(float(request.palm_turn), float(request.height_fraction), int(request.arm_branch))


def main(scene_path: str | None = None) -> None:
    run(WristFeasibilityNode, scene_path)
