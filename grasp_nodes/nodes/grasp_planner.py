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
The plan service sits in a callback group that admits that many callbacks; the clients'
answers come in on their own reentrant group, on executor threads kept free for them, so
a full pipeline never starves its own answers.  Every plan is latched on the /grasp/*
topics and recorded to a bag.

Goals are queued: up to ``max_in_flight`` goals plan at once on the planner's goal
threads (apart from the service's slots), the rest wait in the order they came.  A
cancel is honoured between steps of the walk; a goal cancelled while it waits ends at
once.  A cancelled goal ends ResultCode.CANCELED (code -8) naming the stage it stopped in, and
records no bag.
"""

from __future__ import annotations

import math
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from .. import interfaces as ifc
from ..bag import plan_bag_path, record_plan, sweep_partial_bags
from ..convert import candidate_from_msg, candidate_msg, joint_state_from_q, plan_messages, rejection_msg
from ..core.collision import CollisionChecker
from ..core.errors import GraspError, InvalidRequestError, ResultCode, StageTimeout, code_of, message_of
from ..core.feasibility import WristGrasp
from ..core.files import BAGS_DIR, bag_file_in
from ..core.pipeline import check_request, check_start
from ..core.types import Rejection
from ..core.walk import JointPath, PlannerConfig, walk
from .common import BoundedCallbackGroup, GraphNode, declare_string, publish_soon, run

STAGE_SERVICES = {"contacts": ifc.SYNTHESIZE_CONTACTS, "wrist": ifc.WRIST_FEASIBILITY, "approach": ifc.PLAN_APPROACH,
                  "path": ifc.PLAN_ARM_PATH}


class GraphStages:
    """The walk's four stages as calls to the stage nodes' services (messages in and out)."""

    def __init__(self, node: GraspPlannerNode):
        self.node, self.robot = node, node.robot
        self.types = {stage: ifc.interface_class(s.type) for stage, s in STAGE_SERVICES.items()}

    def _answer(self, stage: str, ans, reason: str | None = None):
        if ans.error_code == ResultCode.INVALID_REQUEST:  # a stage refusing what we sent it is our bug, said plainly
            raise InvalidRequestError(f"the {stage} stage refused the request: {ans.message}")
        return Rejection(stage, int(ans.error_code), reason or ans.message)

    def contacts(self, target, faces, max_candidates, deadline):
        ans = self.node.call("contacts", self.types["contacts"].Request(object_id=target, faces=list(faces or []),
                                                        max_candidates=max_candidates), deadline)
        if ans.error_code != ResultCode.SUCCESS:
            return self._answer("contacts", ans)
        return [candidate_from_msg(m, target) for m in ans.candidates]

    def wrist(self, target, realisation, deadline):
        h = realisation.hold
        sent = candidate_msg(realisation.candidate, quality=False)  # the wrist stage does not read it
        ans = self.node.call("wrist", self.types["wrist"].Request(object_id=target, candidate=sent,
                                                     palm_turn=h.palm_turn, height_fraction=h.height_fraction,
                                                     arm_branch=h.arm_branch), deadline)
        if ans.error_code != ResultCode.SUCCESS:
            return self._answer("wrist", ans)
        q = np.array(ans.state.position)
        T_world_palm = self.node.scene.T_world_base @ self.robot.fk(q)[self.robot.link_index["palm"]]
        held = candidate_from_msg(ans.candidate, target)
        if math.isnan(held.known_epsilon):  # the contacts as sent (not turned by 3.4): their quality, worked out once
            held.known_epsilon = realisation.candidate.epsilon
        return WristGrasp(q, held, realisation.q0, T_world_palm, [], float(ans.fingertip_error))

    def approach(self, target, grasp, deadline):
        ans = self.node.call("approach", self.types["approach"].Request(object_id=target, candidate=candidate_msg(grasp.candidate),
                                                        final_state=joint_state_from_q(grasp.q, self.robot.joint_names)),
                             deadline)
        if ans.error_code != ResultCode.SUCCESS:
            return self._answer("approach", ans)
        return JointPath(np.array([p.positions for p in ans.approach.points]))

    def path(self, q_start, q_goal, deadline):
        names = self.robot.joint_names
        ans = self.node.call("path", self.types["path"].Request(start=joint_state_from_q(q_start, names),
                                                    goal=joint_state_from_q(q_goal, names)), deadline)
        if ans.error_code != ResultCode.SUCCESS:
            return self._answer("path", ans, f"{ans.failure}: {ans.message}")
        return JointPath(np.array([p.positions for p in ans.path.points]))


class GraspPlannerNode(GraphNode, Node):
    config_classes = (PlannerConfig,)

    def __init__(self, scene_path: str | None = None, max_in_flight: int | None = None):
        Node.__init__(self, "grasp_planner")
        self.setup(scene_path, max_in_flight=max_in_flight)
        declare_string(self, "bag_dir", str(BAGS_DIR), "where plans are recorded")
        self.load_world(checker=False)
        self._local = threading.local()  # a collision checker per executor thread (FCL objects are not shared)
        clients = ReentrantCallbackGroup()
        self._stage_clients = {s: ifc.client(self, srv, callback_group=clients) for s, srv in STAGE_SERVICES.items()}
        self._pubs = {t: ifc.publisher(self, t) for t in ifc.PLAN_TOPICS}
        self.in_flight = self.get_parameter("max_in_flight").value
        self._service = ifc.service(self, ifc.PLAN_GRASP, self.on_plan, callback_group=BoundedCallbackGroup(self.in_flight))
        self._make_action_server()
        for p in sweep_partial_bags(self._bag_dir()):
            self.get_logger().warning(f"removed a partial bag left by a killed recorder: {p.name}")
        self.get_logger().info(f"grasp planner ready on scene '{self.scene.name}', {self.in_flight} requests at once")

    @property
    def checker(self) -> CollisionChecker:
        if not hasattr(self._local, "checker"):
            self._local.checker = CollisionChecker(self.robot, self.scene)
        return self._local.checker

    # ------------------------------------------------------------- calls
    def call(self, stage: str, request, deadline: float):
        """One stage call, answered within the stage timeout and the request's deadline
        (time.monotonic()), or StageTimeout naming the stage."""
        cli = self._stage_clients[stage]
        wait = min(self.get_parameter("stage_timeout").value, deadline - time.monotonic())
        if wait <= 0:
            raise StageTimeout(stage, f"time budget spent before the {stage} stage")
        if not ifc.wait_for_server(cli, wait):  # a stage still starting up may come within the budget
            raise StageTimeout(stage, f"the {stage} stage ({STAGE_SERVICES[stage].name}) is not available",
                               ResultCode.STAGE_UNAVAILABLE)
        done = threading.Event()
        future = cli.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(timeout=wait):
            cli.remove_pending_request(future)
            raise StageTimeout(stage, f"the {stage} stage did not answer within {wait:.1f} s")
        return future.result()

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
        result = walk(GraphStages(self), self.robot, self.scene, self.checker, target, faces,
                      budget - (time.monotonic() - t0), events=events, cancelled=cancelled)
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
