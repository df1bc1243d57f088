"""wrist_feasibility node: a feasible arm and hand configuration for a contact candidate
(report ch. 3) (layer: ROS).

Service /wrist_feasibility/solve (grasp_msgs/srv/WristFeasibility); latches the last
feasible grasp on /wrist_feasibility/grasp (sensor_msgs/JointState, all 15 joints).
"""

from __future__ import annotations

import time

from rclpy.node import Node

from .. import interfaces as ifc
from ..convert import candidate_from_msg, candidate_msg, joint_state_from_q
from ..core.collision import CollisionChecker
from ..core.errors import GraspError, InvalidRequestError
from ..core.feasibility import PushConfig, WristConfig, WristGrasp, feasible_grasp
from ..core.feasibility.realise import WristHold
from .common import declare_float, declare_int, declare_scene, load_world, publish_soon, run

SUCCESS = 1


class WristFeasibilityNode(Node):
    def __init__(self, scene_path: str | None = None):
        super().__init__("wrist_feasibility")
        declare_scene(self, scene_path)
        declare_float(self, "stiffness", 2.5, 0.1, 1000.0, "joint stiffness factor of eq. 3.12")
        declare_int(self, "max_iterations", 60, 1, 10000, "push-out iterations before giving up")
        declare_int(self, "adjust_rounds", 2, 0, 10, "grasp-plane adjustments (report 3.4)")
        self.robot, self.scene = load_world(self)
        self.checker = CollisionChecker(self.robot, self.scene)
        self._grasp = ifc.publisher(self, ifc.WRIST_GRASP)
        self._service = ifc.service(self, ifc.WRIST_FEASIBILITY, self.on_solve)
        self.get_logger().info(f"wrist feasibility ready on scene '{self.scene.name}'")

    def on_solve(self, request, response):
        t0 = time.perf_counter()
        p = self.get_parameter
        cfg = WristConfig(PushConfig(stiffness=p("stiffness").value, max_iterations=p("max_iterations").value),
                          adjust_rounds=p("adjust_rounds").value)
        try:
            if request.object_id not in self.scene.object_ids:
                raise InvalidRequestError(f"no object '{request.object_id}' in scene '{self.scene.name}'")
            cand = candidate_from_msg(request.candidate, request.object_id)
            hold = hold_from_request(request)
            out = feasible_grasp(self.robot, self.scene, self.checker, request.object_id, cand, cfg, hold)
        except GraspError as exc:
            response.error_code, response.message = exc.code, exc.message
            response.planning_time = time.perf_counter() - t0
            return response
        response.planning_time = time.perf_counter() - t0
        if isinstance(out, WristGrasp):
            stamp = self.get_clock().now().to_msg()
            response.error_code, response.message = SUCCESS, "feasible"
            response.state = joint_state_from_q(out.q, self.robot.joint_names, stamp)
            response.candidate = candidate_msg(out.candidate)
            response.iterations, response.fingertip_error = out.iterations, out.tip_error
            publish_soon(self, self._grasp, response.state)
        else:
            response.error_code, response.message = out.code, out.reason
        return response


def hold_from_request(request) -> WristHold:
    """The hold of a WristFeasibility request; InvalidRequestError naming a bad field."""
    import math

    if not math.isfinite(request.palm_turn) or abs(request.palm_turn) > math.pi:
        raise InvalidRequestError(f"palm_turn must be finite and within [-pi, pi] rad, got {request.palm_turn}")
    if not math.isfinite(request.height_fraction) or not 0.0 <= request.height_fraction <= 1.0:
        raise InvalidRequestError(f"height_fraction must be in [0, 1], got {request.height_fraction}")
    if not 0 <= request.arm_branch < 8:
        raise InvalidRequestError(f"arm_branch must be in 0..7 (the Puma has at most 8 IK branches), got {request.arm_branch}")
    return WristHold(float(request.palm_turn), float(request.height_fraction), int(request.arm_branch))


def main(scene_path: str | None = None) -> None:
    run(WristFeasibilityNode, scene_path)
