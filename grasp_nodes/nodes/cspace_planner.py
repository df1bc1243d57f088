"""cspace_planner node: the global arm path (report ch. 5) (layer: ROS).

A lifecycle node.  Configure loads the robot, the scene and the precomputed map (built and
cached on first use unless ``build_map`` is false) and fails, logging why, when any of
them cannot be had; activate offers /cspace_planner/plan (grasp_msgs/srv/PlanArmPath) and
latches the last path on /cspace_planner/path; deactivate withdraws the service; cleanup
frees the map, the planner and the publisher.
"""

from __future__ import annotations

import traceback
from pathlib import Path

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.lifecycle import LifecycleNode, State, TransitionCallbackReturn

from .. import interfaces as ifc
from ..convert import q_from_joint_state, trajectory_msg
from ..core.cspace.planner import ArmPlanner, PathConfig
from ..core.cspace.puma_map import load_or_build
from ..core.errors import GraspError, PathError, ResultCode, message_of
from ..core.files import REPO_ROOT
from .common import GraphNode, config_from, declare_value, publish_soon, run


class CSpacePlannerNode(GraphNode, LifecycleNode):
    config_classes = (PathConfig,)

    def __init__(self, scene_path: str | None = None):
        LifecycleNode.__init__(self, "cspace_planner")
        self.setup(scene_path)
        # Both read at configure: a change takes effect at the next configure.
        declare_value(self, "cache_dir", str(REPO_ROOT / "build" / "cache"), "where the precomputed map is cached",
                       read_only=False)
        self.declare_parameter("build_map", True, ParameterDescriptor(
            description="build (and cache) the map when it is missing or damaged; if false, configure fails instead"))
        self._service = self._path_pub = self.cmap = self.planner = None

    def on_configure(self, state: State) -> TransitionCallbackReturn:
        try:
            self.load_world()
            self.cmap = load_or_build(self.robot, Path(self.get_parameter("cache_dir").value),
                                      progress=lambda s: self.get_logger().info(s),
                                      build=self.get_parameter("build_map").value)
            self.planner = ArmPlanner(self.robot, self.scene, self.cmap, self.checker, config_from(self, PathConfig))
        except Exception as exc:  # noqa: BLE001 - configure fails and says why; the node stays up
            # A GraspError (a bad scene, a missing map) is said in one line; a bug with its traceback.
            detail = "" if isinstance(exc, GraspError) else "\n" + traceback.format_exc()
            self.get_logger().error(f"configure failed: {message_of(exc)}{detail}")
            self.cmap = self.planner = None
            return TransitionCallbackReturn.FAILURE
        self._path_pub = ifc.publisher(self, ifc.CSPACE_PATH)
        self.get_logger().info(f"configured: map {self.cmap.key}, {self.planner.free.mean():.0%} of C-space free, "
                               f"planner ready in {self.planner.prepare_time * 1000:.0f} ms")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        self._service = self.serve(ifc.PLAN_ARM_PATH, self.on_plan)
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        if self._service is not None:
            self.destroy_service(self._service)
            self._service = None
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        if self._path_pub is not None:
            self.destroy_publisher(self._path_pub)
        self._path_pub = self.cmap = self.planner = None
        return TransitionCallbackReturn.SUCCESS

    def on_plan(self, request, response) -> None:
        q0 = q_from_joint_state(request.start, self.robot.joint_names)
        q1 = q_from_joint_state(request.goal, self.robot.joint_names)
        try:
            path = self.planner.plan(q0, q1)
        except PathError as exc:
            response.failure = exc.which
            raise
        response.error_code, response.message = ResultCode.SUCCESS, f"{len(path.q)} points"
        response.path = trajectory_msg(path.q, self.robot.joint_names, self.get_clock().now().to_msg())
        publish_soon(self, self._path_pub, response.path)

    @classmethod
    def started(cls, scene_path: str | None = None) -> CSpacePlannerNode:
        """A node taken through configure and activate, as a launch file would; one whose
        configure failed stays unconfigured (and says why), its service not offered."""
        node = cls(scene_path)
        if node.trigger_configure() == TransitionCallbackReturn.SUCCESS:
            node.trigger_activate()
        return node


def main(scene_path: str | None = None) -> None:
    run(CSpacePlannerNode.started, scene_path)
