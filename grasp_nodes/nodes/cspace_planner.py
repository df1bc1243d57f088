"""cspace_planner node: the global arm path (report ch. 5) (layer: ROS).

A lifecycle node: configure loads the robot, the scene and the precomputed map (built
and cached on first use); activate offers /cspace_planner/plan
(grasp_msgs/srv/PlanArmPath) and latches the last path on /cspace_planner/path.
"""

from __future__ import annotations

import time

from rclpy.lifecycle import LifecycleNode, State, TransitionCallbackReturn

from .. import interfaces as ifc
from ..convert import q_from_joint_state, trajectory_msg
from ..core.collision import CollisionChecker
from ..core.cspace.planner import ArmPlanner, PathConfig, PathError
from ..core.cspace.puma_map import load_or_build
from ..core.errors import GraspError, Reject
from ..core.paths import REPO_ROOT
from ..core.walk import PATH_CODES
from .common import declare_int, declare_scene, declare_string, load_world, publish_soon, run

SUCCESS = 1


class CSpacePlannerNode(LifecycleNode):
    def __init__(self, scene_path: str | None = None):
        super().__init__("cspace_planner")
        declare_scene(self, scene_path)
        declare_string(self, "cache_dir", str(REPO_ROOT / "build" / "cache"), "where the precomputed map is cached")
        declare_int(self, "seed_spacing", 10, 1, 64, "seeds every r cells (read at configure: a change needs a restart)",
                    read_only=True)
        declare_int(self, "growth_radius", 8, 1, 64, "growth threshold g (read at configure: a change needs a restart)",
                    read_only=True)
        self._service = None
        self._path_pub = None

    def on_configure(self, state: State) -> TransitionCallbackReturn:
        from pathlib import Path

        self.robot, self.scene = load_world(self)
        self.checker = CollisionChecker(self.robot, self.scene)
        self.cmap = load_or_build(self.robot, Path(self.get_parameter("cache_dir").value),
                                  progress=lambda s: self.get_logger().info(s))
        p = self.get_parameter
        self.planner = ArmPlanner(self.robot, self.scene, self.cmap, self.checker,
                                  PathConfig(spacing=p("seed_spacing").value, radius=p("growth_radius").value))
        self._path_pub = ifc.publisher(self, ifc.CSPACE_PATH)
        self.get_logger().info(f"configured: map {self.cmap.key}, {self.planner.free.mean():.0%} of C-space free, "
                               f"planner ready in {self.planner.prepare_time * 1000:.0f} ms")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: State) -> TransitionCallbackReturn:
        self._service = ifc.service(self, ifc.PLAN_ARM_PATH, self.on_plan)
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: State) -> TransitionCallbackReturn:
        if self._service is not None:
            self.destroy_service(self._service)
            self._service = None
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: State) -> TransitionCallbackReturn:
        self.cmap = self.planner = None
        return TransitionCallbackReturn.SUCCESS

    def on_plan(self, request, response):
        t0 = time.perf_counter()
        try:
            q0 = q_from_joint_state(request.start, self.robot.joint_names)
            q1 = q_from_joint_state(request.goal, self.robot.joint_names)
            path = self.planner.plan(q0, q1)
        except PathError as exc:
            response.error_code = PATH_CODES.get(exc.which, Reject.PATH_NOT_CONNECTED)
            response.failure, response.message = exc.which, exc.message
        except GraspError as exc:
            response.error_code, response.message = exc.code, exc.message
        else:
            response.error_code, response.message = SUCCESS, f"{len(path.q)} points"
            response.path = trajectory_msg(path.q, self.robot.joint_names, self.get_clock().now().to_msg())
            publish_soon(self, self._path_pub, response.path)
        response.planning_time = time.perf_counter() - t0
        return response


def _configured(scene_path):
    node = CSpacePlannerNode(scene_path)
    node.trigger_configure()
    node.trigger_activate()
    return node


def main(scene_path: str | None = None) -> None:
    run(_configured, scene_path)
