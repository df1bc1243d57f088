"""approach_planner node: the straight-line approach into a feasible grasp (report ch. 4)
(layer: ROS).

Service /approach_planner/plan (grasp_msgs/srv/PlanApproach); latches the last approach on
/approach_planner/approach (trajectory_msgs/JointTrajectory).
"""

from __future__ import annotations

from rclpy.node import Node

from .. import interfaces as ifc
from ..convert import candidate_from_msg, pose_array_from_transforms, q_from_joint_state, trajectory_msg
from ..core.approach import ApproachConfig, plan_approach
from ..core.errors import InvalidRequestError, ResultCode
from ..core.types import Rejection
from .common import GraphNode, config_from, publish_soon, run


class ApproachPlannerNode(GraphNode, Node):
    config_classes = (ApproachConfig,)

    def __init__(self, scene_path: str | None = None):
        Node.__init__(self, "approach_planner")
        self.setup(scene_path)
        self.load_world()
        self._pub = ifc.publisher(self, ifc.LAST_APPROACH)
        self._service = self.serve(ifc.PLAN_APPROACH, self.on_plan)
        self.ready()

    def on_plan(self, request, response) -> None:
        if request.object_id not in self.scene.object_ids:
            raise InvalidRequestError(f"no object '{request.object_id}' in scene '{self.scene.name}'")
        q = q_from_joint_state(request.final_state, self.robot.joint_names)
        cand = candidate_from_msg(request.candidate, request.object_id)
        out = plan_approach(self.robot, self.scene, self.checker, request.object_id, q, cand,
                            config_from(self, ApproachConfig))
        if isinstance(out, Rejection):
            response.error_code, response.message = out.code, out.reason
            return
        stamp = self.get_clock().now().to_msg()
        response.error_code, response.message = ResultCode.SUCCESS, f"{len(out.q)} points"
        response.approach = trajectory_msg(out.q, self.robot.joint_names, stamp)
        response.wrist_poses = pose_array_from_transforms(out.T_world_palm, stamp)
        response.theta, response.phi = float(out.theta), float(out.phi)
        publish_soon(self, self._pub, response.approach)


def main(scene_path: str | None = None) -> None:
    run(ApproachPlannerNode, scene_path)
