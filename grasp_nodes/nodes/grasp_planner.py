"""grasp_planner node: "plan grasp for object X" through the stage nodes (layer: ROS).

Action /plan_grasp (grasp_msgs/action/PlanGrasp), with feedback per stage and candidate
and cancel, and the service /plan_grasp (grasp_msgs/srv/PlanGrasp) for simple callers,
on the same code.  It runs the core's one candidate walk
(:mod:`grasp_nodes.core.walk`, the same as ``grasp plan``) with stages that are service
calls to the contact synthesizer, wrist feasibility, approach and C-space planner nodes,
every call with a timeout inside the request's time budget, so a stuck or dead stage gives
an error answer naming it, never a hang.

Several requests are in flight at once (``max_in_flight``): while one request's wrist
stage works, another's approach or arm path can, so the stage processes form a pipeline.
The plan service sits in a callback group that admits that many callbacks; each request's
walk runs in a walker process of its own (:mod:`.walkers`), since the walk's own work is
Python and one interpreter would take the requests in turn.  With one request in flight
the walk runs here, its stage answers on their own reentrant group.  Every plan is latched
on the /grasp/* topics and recorded to a bag, here.

Goals are queued: up to ``max_in_flight`` goals plan at once on the planner's goal
threads (apart from the service's slots), the rest wait in the order they came.  A
cancel is honoured between steps of the walk; a goal cancelled while it waits ends at
once.  A cancelled goal ends ResultCode.CANCELED (code -8) naming the stage it stopped in, and
records no bag.
"""

from __future__ import annotations

import threading
import time
import traceback
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from .. import interfaces as ifc
from ..bag import plan_bag_path, record_plan, sweep_partial_bags
from ..convert import plan_messages, rejection_msg
from ..core.collision import CollisionChecker
from ..core.errors import GraspError, InvalidRequestError, ResultCode, code_of, message_of
from ..core.files import BAGS_DIR, bag_file_in
from ..core.pipeline import check_request, check_start
from ..core.walk import PlannerConfig
from . import common
from .common import BoundedCallbackGroup, GraphNode, declare_value, publish_soon, run
from .walkers import StageCaller, WalkerPool, walk_through_graph


class GraspPlannerNode(GraphNode, Node):
    config_classes = (PlannerConfig,)

    def __init__(self, scene_path: str | None = None, max_in_flight: int | None = None):
        Node.__init__(self, "grasp_planner")
        self.setup(scene_path, max_in_flight=max_in_flight)
        declare_value(self, "bag_dir", str(BAGS_DIR), "where plans are recorded")
        self.load_world(checker=False)
        self._local = threading.local()  # a collision checker per executor thread (FCL objects are not shared)
        self._pubs = {t: ifc.publisher(self, t) for t in ifc.PLAN_TOPICS}
        self.in_flight = self.get_parameter("max_in_flight").value
        declare_value(self, "walker_processes", True, "with more than one request in flight, walk each in a walker "
                     "process of its own (false: on this process's threads, as `grasp serve --single-process` does)")
        self._walkers = None
        if self.in_flight > 1 and self.get_parameter("walker_processes").value:  # see nodes/walkers.py
            self.get_logger().info(f"starting {self.in_flight} walker processes ...")
            self._walkers = WalkerPool(self.in_flight, self.get_parameter("scene").value, common.ROS_ARGS,
                                       self.get_logger())
        else:  # one request at a time: its walk runs here, its stage answers on their own group
            self._caller = StageCaller(self, callback_group=ReentrantCallbackGroup())
        self._service = ifc.service(self, ifc.PLAN_GRASP, self.on_plan, callback_group=BoundedCallbackGroup(self.in_flight))
        self._make_action_server()
        for p in sweep_partial_bags(self._bag_dir()):
            self.get_logger().warning(f"removed a partial bag left by a killed recorder: {p.name}")
        how = ("one request at a time" if self.in_flight == 1 else f"{self.in_flight} requests at once, "
               + ("each walked in a walker process" if self._walkers is not None else "walked on this process's threads"))
        self.get_logger().info(f"grasp planner ready on scene '{self.scene.name}', {how}")

    @property
    def checker(self) -> CollisionChecker:
        if not hasattr(self._local, "checker"):
            self._local.checker = CollisionChecker(self.robot, self.scene)
        return self._local.checker

    def destroy_node(self):
        if self._walkers is not None:
            self._walkers.close()
        super().destroy_node()

    def on_plan(self, request, response):
        return self._plan(request, response)

    def _plan(self, request, response, events=None, cancelled=None):
        """Plan one request (a service request or an action goal) into ``response`` (the
        service response or the action result: the same fields)."""
        t0 = time.monotonic()
        budget = request.time_budget or self.get_parameter("default_budget").value
        try:
            if not np.isfinite(budget) or budget <= 0 or budget > 3600:
                raise InvalidRequestError(f"time_budget must be in (0, 3600] s, got {request.time_budget}")
            faces = list(request.faces) or None
            target = check_request(self.robot, self.scene, request.object_id or None, faces)
            check_start(self.robot, self.scene, self.checker)
            bag = bag_file_in(self._bag_dir(), request.bag_name) if request.bag_name else None
        except GraspError as exc:  # a bad request is answered with its code; a bug is not hidden here
            response.error_code, response.message = code_of(exc), message_of(exc)
            return response
        left, stage_timeout = budget - (time.monotonic() - t0), self.get_parameter("stage_timeout").value
        try:
            if self._walkers is not None:
                result = self._walkers.walk(target, faces, left, stage_timeout, events=events, cancelled=cancelled)
            else:
                result = walk_through_graph(self._caller, self.robot, self.scene, self.checker, target, faces, left,
                                            stage_timeout, events=events, cancelled=cancelled)
        except Exception as exc:  # noqa: BLE001 - answered with its code; a bug is logged and the node goes on
            if code_of(exc) == ResultCode.INTERNAL:
                self.get_logger().error(traceback.format_exc())
            response.error_code, response.message = code_of(exc), message_of(exc)
            return response
        result.timings["total"] = time.monotonic() - t0
        self._answer(result, response, bag, record=result.code != ResultCode.CANCELED)
        return response

    # ------------------------------------------------------------ action
    def _make_action_server(self) -> None:
        from rclpy.action import ActionServer, GoalResponse

        self._Action = ifc.interface_class(ifc.PLAN_GRASP_ACTION.type)
        self._goal_pool = ThreadPoolExecutor(self.in_flight, thread_name_prefix="grasp_goal")
        self._waiting: dict[bytes, object] = {}  # goal id -> its job, while it waits for a thread
        self._action = ActionServer(self, self._Action, ifc.PLAN_GRASP_ACTION.name, execute_callback=self.on_goal,
                                    goal_callback=lambda _goal: GoalResponse.ACCEPT, cancel_callback=self.on_cancel,
                                    callback_group=ReentrantCallbackGroup())

    def on_cancel(self, goal_handle):
        from rclpy.action import CancelResponse

        gid = bytes(goal_handle.goal_id.uuid)
        self.get_logger().info(f"goal {gid.hex()[:8]}: cancel requested")
        job = self._waiting.get(gid)
        if job is not None:
            job.cancel()  # still waiting for a thread: it never starts
        return CancelResponse.ACCEPT

    async def on_goal(self, goal_handle):
        """Run one goal on the goal threads; this coroutine waits without holding an executor thread."""
        from rclpy.task import Future

        gid = bytes(goal_handle.goal_id.uuid)
        done = Future(executor=self.executor)
        result = self._Action.Result()

        def run():
            self._waiting.pop(gid, None)
            return self._plan(goal_handle.request, result, events=lambda e: self._feedback(goal_handle, e),
                              cancelled=lambda: goal_handle.is_cancel_requested)

        # A done callback makes set_result (on the goal thread) hand a task to the executor,
        # which wakes it to resume this coroutine; without one the coroutine would wait for
        # whatever else woke the executor next.
        done.add_done_callback(lambda _f: None)
        job = self._goal_pool.submit(run)
        self._waiting[gid] = job
        job.add_done_callback(lambda _j: done.set_result(True))
        await done
        self._waiting.pop(gid, None)
        if job.cancelled():
            result.error_code, result.stage = ResultCode.CANCELED, ""
            result.message = "cancelled while waiting for a free planning slot"
        elif job.exception() is not None:
            exc = job.exception()
            result.error_code, result.message = code_of(exc), message_of(exc)
        if result.error_code == ResultCode.CANCELED:
            self.get_logger().info(f"goal {gid.hex()[:8]}: {result.message}")
            goal_handle.canceled()
        elif result.error_code == ResultCode.SUCCESS:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return result

    def _feedback(self, goal_handle, event) -> None:
        fb = self._Action.Feedback(stage=event.stage, candidate=int(event.candidate), tried=int(event.tried),
                                   candidates=int(event.candidates), elapsed=float(event.elapsed), text=event.text)
        if event.last_rejection is not None:
            fb.last_rejection = rejection_msg(event.last_rejection)
        goal_handle.publish_feedback(fb)

    def _bag_dir(self) -> Path:
        return Path(self.get_parameter("bag_dir").value)

    def _answer(self, result, response, bag: Path | None, record: bool = True) -> None:
        msgs = plan_messages(self.robot, self.scene, result, self.get_clock().now().to_msg())
        if record:
            try:
                response.bag_path = str(record_plan(bag or plan_bag_path(self._bag_dir(), self.scene.name,
                                                                         result.object_id), msgs))
            except Exception as exc:  # noqa: BLE001 - a bag that cannot be written is reported, the plan still answered
                self.get_logger().error(f"bag not written: {exc}")
            for topic, msg in msgs.items():
                publish_soon(self, self._pubs[topic], msg)
        res = msgs[ifc.RESULT]
        response.error_code, response.message, response.stage = res.error_code, res.message, res.stage
        response.stage_names, response.stage_times = res.stage_names, res.stage_times
        response.rejections = res.rejections
        if ifc.CONTACTS in msgs:
            response.contacts = msgs[ifc.CONTACTS]
        if ifc.FINAL_STATE in msgs:
            response.final_state = msgs[ifc.FINAL_STATE]
        if ifc.APPROACH in msgs:
            response.approach = msgs[ifc.APPROACH]
        if ifc.ARM_PATH in msgs:
            response.arm_path = msgs[ifc.ARM_PATH]


def main(scene_path: str | None = None) -> None:
    # One thread per request in flight, and two more for the stages' answers and timers.
    run(GraspPlannerNode, scene_path, threads=lambda node: node.in_flight + 2)
