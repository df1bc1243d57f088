"""What every node shares: parameters with descriptors and ranges, and the spin loop (layer: ROS)."""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult


def declare_int(node, name: str, default: int, lo: int, hi: int, description: str, read_only: bool = False):
    desc = ParameterDescriptor(description=description, read_only=read_only,
                               integer_range=[IntegerRange(from_value=lo, to_value=hi, step=1)])
    return node.declare_parameter(name, default, desc)


def declare_float(node, name: str, default: float, lo: float, hi: float, description: str, read_only: bool = False):
    desc = ParameterDescriptor(description=description, read_only=read_only,
                               floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi, step=0.0)])
    return node.declare_parameter(name, float(default), desc)


def declare_string(node, name: str, default: str, description: str, read_only: bool = True):
    return node.declare_parameter(name, default, ParameterDescriptor(description=description, read_only=read_only))


def declare_scene(node, scene_path: str | None) -> None:
    """The read-only ``scene`` parameter every node of the graph takes."""
    from ..core.paths import DEFAULT_SCENE

    declare_string(node, "scene", scene_path or str(DEFAULT_SCENE), "scene YAML file (config/scenes schema)")


def load_world(node):
    """(robot model, scene) for the node's ``scene`` parameter; SceneError on a bad scene."""
    from ..core.robot import RobotModel
    from ..core.world import load_scene

    robot = RobotModel.cached()
    return robot, load_scene(node.get_parameter("scene").value, robot.lower, robot.upper)


def accept(ok: bool = True, reason: str = "") -> SetParametersResult:
    return SetParametersResult(successful=ok, reason=reason)


ROS_ARGS: list[str] = []  # e.g. ["--ros-args", "--params-file", FILE], set by `grasp node --params`


def publish_soon(node, publisher, msg) -> None:
    """Publish ``msg`` from a one-shot timer, right after the running callback: a service's
    answer is not held up by serialising a large message (a 600-point path) a second time
    for its latched topic."""
    timer = None

    def fire():
        timer.cancel()
        node.destroy_timer(timer)
        publisher.publish(msg)

    timer = node.create_timer(0.0, fire)


class BoundedCallbackGroup:
    """A callback group that lets at most ``limit`` of its callbacks run at once (rclpy has
    one for 1 and one for any number).  Built on demand so this module imports without rclpy."""

    def __new__(cls, limit: int):
        import threading

        from rclpy.callback_groups import CallbackGroup

        class _Bounded(CallbackGroup):
            def __init__(self):
                super().__init__()
                self._lock, self._running, self.limit = threading.Lock(), 0, limit

            def can_execute(self, entity):
                with self._lock:
                    return self._running < self.limit

            def beginning_execution(self, entity):
                with self._lock:
                    if self._running < self.limit:
                        self._running += 1
                        return True
                return False

            def ending_execution(self, entity):
                with self._lock:
                    self._running -= 1

        return _Bounded()


def run(factory, *args) -> None:
    """Init ROS, spin the node ``factory(*args)`` until Ctrl-C or shutdown, clean up."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=["grasp", *ROS_ARGS] if ROS_ARGS else None)
    try:
        rclpy.spin(factory(*args))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()
