"""approach_planner node: the straight-line approach into a feasible grasp (report ch. 4)
(layer: ROS).

Service /approach_planner/plan (grasp_msgs/srv/PlanApproach); latches the last approach on
/approach_planner/approach (trajectory_msgs/JointTrajectory).
"""

from __future__ import annotations

import time

from rclpy.node import Node

from .. import interfaces as ifc
from ..convert import candidate_from_msg, pose_array_from_transforms, q_from_joint_state, trajectory_msg
from ..core.approach import ApproachConfig, plan_approach
from ..core.collision import CollisionChecker
from ..core.errors import GraspError, InvalidRequestError, Rejection
from .common import declare_float, declare_scene, load_world, publish_soon, run

SUCCESS = 1


class ApproachPlannerNode(Node):
    def __init__(self, scene_path: str | None = None):
        super().__init__("approach_planner")
        declare_scene(self, scene_path)
        declare_float(self, "distance", 0.14, 0.02, 0.5, "approach distance, m (the report: 5.5 in)")
        declare_float(self, "step", 0.005, 0.001, 0.02, "fingertip motion per step, m")
        self.robot, self.scene = load_world(self)
        self.checker = CollisionChecker(self.robot, self.scene)
        self._pub = ifc.publisher(self, ifc.LAST_APPROACH)
        self._service = ifc.service(self, ifc.PLAN_APPROACH, self.on_plan)
        self.get_logger().info(f"approach planner ready on scene '{self.scene.name}'")

    def on_plan(self, request, response):
        t0 = time.perf_counter()
        cfg = ApproachConfig(distance=self.get_parameter("distance").value, step=self.get_parameter("step").value)
        try:
            if request.object_id not in self.scene.object_ids:
                raise InvalidRequestError(f"no object '{request.object_id}' in scene '{self.scene.name}'")
            q = q_from_joint_state(request.final_state, self.robot.joint_names)
            cand = candidate_from_msg(request.candidate, request.object_id)
            out = plan_approach(self.robot, self.scene, self.checker, request.object_id, q, cand, cfg)
        except GraspError as exc:
            response.error_code, response.message = exc.code, exc.message
        else:
            if isinstance(out, Rejection):
                response.error_code, response.message = out.code, out.reason
            else:
                stamp = self.get_clock().now().to_msg()
                response.error_code, response.message = SUCCESS, f"{len(out.q)} points"
                response.approach = trajectory_msg(out.q, self.robot.joint_names, stamp)
                response.wrist_poses = pose_array_from_transforms(out.T_world_palm, stamp)
                response.theta, response.phi = float(out.theta), float(out.phi)
                publish_soon(self, self._pub, response.approach)
        response.planning_time = time.perf_counter() - t0
        return response


def main(scene_path: str | None = None) -> None:
    run(ApproachPlannerNode, scene_path)
