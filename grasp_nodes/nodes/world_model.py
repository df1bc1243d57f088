"""world_model node: serves /check_state and latches /robot_description (layer: ROS).

Loads the robot and the scene named by the ``scene`` parameter; converts each
request, asks the core's collision checker, converts the answer back.
"""

from __future__ import annotations

from rclpy.node import Node
from std_msgs.msg import String

from .. import interfaces as ifc
from ..convert import point_msg, q_from_joint_state
from ..core.errors import InvalidRequestError, ResultCode
from ..core.world import scene_warnings
from .common import GraphNode, run


class WorldModelNode(GraphNode, Node):
    def __init__(self, scene_path: str | None = None):
        Node.__init__(self, "world_model")
        self.setup(scene_path)
        self.load_world()
        for warning in scene_warnings(self.scene):  # the graph's one owner of the scene says it once
            self.get_logger().warning(warning)
        self._description = ifc.publisher(self, ifc.ROBOT_DESCRIPTION)
        self._description.publish(String(data=self.robot.urdf_text))
        self._service = self.serve(ifc.CHECK_STATE, self.on_check_state)
        self.ready()

    def on_check_state(self, request, response) -> None:
        response.valid = False
        q = q_from_joint_state(request.state, self.robot.joint_names)
        target = request.target_id or None
        if target is not None and target not in self.scene.object_ids:
            raise InvalidRequestError(f"unknown target_id '{target}' (objects: {', '.join(self.scene.object_ids)})")
        contacts = self.checker.contacts(q, target=target)
        response.error_code = ResultCode.SUCCESS
        response.within_limits = self.robot.within_limits(q)
        response.valid = response.within_limits and not contacts
        response.links = [c.link for c in contacts]
        response.others = [c.other for c in contacts]
        response.depths = [c.depth for c in contacts]
        response.points = [point_msg(c.point) for c in contacts]
        response.message = "valid" if response.valid else (
            f"{len(contacts)} contacts" + ("" if response.within_limits else ", outside joint limits"))


def main(scene_path: str | None = None) -> None:
    run(WorldModelNode, scene_path)
