"""The one shape of a node of the graph (layer: ROS): the ``scene`` parameter, the robot
and scene it loads, parameters declared from the core's config dataclasses, guarded
service callbacks that turn any exception into a coded answer, and the spin loop."""

from __future__ import annotations

import time
import traceback

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from .. import interfaces as ifc
from ..core.errors import ResultCode, code_of, message_of
from ..core.params import Param, params_of

ROS_ARGS: list[str] = []  # e.g. ["--ros-args", "--params-file", FILE], set by `grasp node --params`


def declare(node, p: Param, default=None) -> None:
    """Declare one parameter with its description, range and read-only flag."""
    value = p.default if default is None else default
    desc = ParameterDescriptor(description=p.spec.description, read_only=p.spec.read_only)
    if isinstance(value, bool) or p.spec.lo is None:
        pass
    elif isinstance(value, int):
        desc.integer_range = [IntegerRange(from_value=int(p.spec.lo), to_value=int(p.spec.hi), step=1)]
    else:
        value = float(value)
        desc.floating_point_range = [FloatingPointRange(from_value=float(p.spec.lo), to_value=float(p.spec.hi), step=0.0)]
    node.declare_parameter(p.name, value, desc)


def declare_config(node, config_class, **defaults) -> None:
    """Declare every :func:`~grasp_nodes.core.params.param` field of ``config_class``;
    ``defaults`` override a field's default (a constructor argument)."""
    for p in params_of(config_class):
        declare(node, p, defaults.get(p.name))


def config_from(node, config_class, **fields):
    """An instance of ``config_class`` from the node's current parameter values."""
    values = {p.name: node.get_parameter(p.name).value for p in params_of(config_class)}
    return config_class(**values, **fields)


def declare_value(node, name: str, default: str | bool, description: str, read_only: bool = True) -> None:
    """Declare a string or bool parameter that no config dataclass holds (the ROS layer's own)."""
    node.declare_parameter(name, default, ParameterDescriptor(description=description, read_only=read_only))


class GraphNode:
    """What every node of the graph does first (a mixin for ``rclpy`` Node and LifecycleNode):
    declare ``scene`` and its config classes' parameters; :meth:`load_world` loads the robot
    and the scene; :meth:`serve` offers a service whose callback is guarded."""

    config_classes: tuple = ()

    def setup(self, scene_path: str | None, **defaults) -> None:
        from ..core.files import DEFAULT_SCENE

        declare_value(self, "scene", scene_path or str(DEFAULT_SCENE), "scene YAML file (config/scenes schema)")
        for cls in self.config_classes:
            declare_config(self, cls, **defaults)

    def load_world(self, checker: bool = True) -> None:
        """``robot``, ``scene`` (for the ``scene`` parameter; SceneError on a bad one) and,
        with ``checker``, a collision checker over them."""
        from ..core.robot import RobotModel
        from ..core.world import load_scene

        self.robot = RobotModel.cached()
        self.scene = load_scene(self.get_parameter("scene").value, self.robot.lower, self.robot.upper)
        if checker:
            from ..core.collision import CollisionChecker

            self.checker = CollisionChecker(self.robot, self.scene)

    def serve(self, spec: ifc.Service, handler, **kwargs):
        """The service ``spec`` answered by ``handler(request, response)``, guarded: an
        exception becomes the answer's ``error_code`` and ``message`` by the one table of
        :mod:`grasp_nodes.core.errors` (a bug is logged with its traceback, and the node
        keeps serving), and ``planning_time`` is filled when the answer has one."""

        def callback(request, response):
            t0 = time.perf_counter()
            try:
                handler(request, response)
            except Exception as exc:  # noqa: BLE001 - every failure is answered, none kills the node
                response.error_code, response.message = code_of(exc), message_of(exc)
                if code_of(exc) == ResultCode.INTERNAL:
                    self.get_logger().error(f"{spec.name}: {traceback.format_exc()}")
            if hasattr(response, "planning_time"):
                response.planning_time = time.perf_counter() - t0
            return response

        return ifc.service(self, spec, callback, **kwargs)

    def ready(self) -> None:
        self.get_logger().info(f"{self.get_name()} ready on scene '{self.scene.name}'")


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


def run(factory, *args, threads: int | None = None) -> None:
    """Init ROS, spin the node ``factory(*args)`` until Ctrl-C or shutdown, clean up; with
    ``threads``, on a multi-threaded executor of that many threads (``threads(node)`` if callable)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

    rclpy.init(args=["grasp", *ROS_ARGS] if ROS_ARGS else None)
    # A node serves for long: it takes qhull now, not after working out its first requests'
    # qualities by facet enumeration (20 ms each), which only a cold command gains from.
    import scipy.spatial  # noqa: F401
    try:
        node = factory(*args)
        if threads is None:
            rclpy.spin(node)
        else:
            executor = MultiThreadedExecutor(num_threads=threads(node) if callable(threads) else threads)
            executor.add_node(node)
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()
