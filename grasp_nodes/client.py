"""GraspClient: "plan grasp for object X" from Python (layer: ROS), in the spirit of
nav2_simple_commander's BasicNavigator.  The command line (``grasp call``), the tests and
the benchmarks use it.

    client = GraspClient(node)
    if client.wait_until_ready(30.0):
        answer = client.plan("block_a", budget=30.0, progress=ProgressLine())
        result_msg = client.latched_result(answer)   # its /grasp/result

``plan`` sends a /plan_grasp action goal (feedback per stage and candidate; Ctrl-C cancels
it when ``cancel_on_sigint``), ``plan_by_service`` calls the plain service; both return the
answer (the action result or the service response: the same fields).  The client keeps
the latched /grasp/result of every plan (:meth:`latched_result`).
"""

from __future__ import annotations

import signal
import sys
import time
import uuid

from . import interfaces as ifc

# How long a goal's answer may take before the client also looks for the goal in the
# action's status (its answer lost, see GraspClient._held_goal), and how much longer it
# waits for either, s.
GOAL_ANSWER_S = 3.0
GOAL_STATUS_S = 12.0


class Interrupted(Exception):
    """Ctrl-C: the goal was cancelled (``confirmed``: the planner said so) with this result."""

    def __init__(self, answer, confirmed: bool):
        super().__init__("interrupted")
        self.answer, self.confirmed = answer, confirmed


class ProgressLine:
    """One line on stderr, rewritten in place on a terminal, else a line per stage change."""

    def __init__(self, stream=sys.stderr):
        self.stream, self.tty, self.last = stream, stream.isatty(), None

    def show(self, fb) -> None:
        text = f"[{fb.stage}] candidate {fb.candidate}, {fb.tried} tried, {fb.elapsed:5.1f} s"
        if fb.last_rejection.code:
            text += f"; last: {fb.last_rejection.reason[:60]}"
        if self.tty:
            self.stream.write("\r" + text[:110].ljust(110))
            self.stream.flush()
        elif (fb.stage, fb.candidate) != self.last:
            print(text, file=self.stream, flush=True)
        self.last = (fb.stage, fb.candidate)

    def end(self) -> None:
        if self.tty and self.last is not None:
            self.stream.write("\n")
            self.stream.flush()


class GraspClient:
    """A client of the grasp planner on ``node``, an rclpy node this client spins while it
    waits (with ``spin(timeout_s)``, default ``rclpy.spin_once``: pass the executor's
    ``spin_once`` when the node belongs to one).  ``last_status`` is the action status
    (action_msgs/GoalStatus) of the last goal."""

    def __init__(self, node, spin=None):
        from rclpy.action import ActionClient

        self.node, self._spin, self.last_status = node, spin, None
        self.Action = ifc.interface_class(ifc.PLAN_GRASP_ACTION.type)
        self.Service = ifc.interface_class(ifc.PLAN_GRASP.type)
        self._action = ActionClient(node, self.Action, ifc.PLAN_GRASP_ACTION.name)
        self._service = ifc.client(node, ifc.PLAN_GRASP)
        # The goals the planner's action status has listed: goal id bytes -> acceptance stamp.
        self._listed: dict[bytes, object] = {}
        self._status_sub = ifc.action_status_subscription(node, ifc.PLAN_GRASP_ACTION, self._note_statuses)
        # Subscribed before any call: the latched result of an earlier plan arrives first and
        # is told from this one's by its stage times and message.
        self.results: list = []
        self._sub = ifc.subscription(node, ifc.RESULT, self.results.append)

    def wait_until_ready(self, timeout: float, service: bool = False) -> bool:
        """Whether the planner's action (or service) came up within ``timeout`` s."""
        if service:
            return ifc.wait_for_server(self._service, timeout)
        if not self._action.wait_for_server(timeout_sec=timeout):
            return False
        time.sleep(ifc.SERVER_SETTLE_S)
        return True

    def plan(self, object_id: str = "", faces=(), budget: float = 30.0, bag_name: str = "",
             progress: ProgressLine | None = None, cancel_on_sigint: bool = False):
        """Send a PlanGrasp goal and wait for its result (at most the budget and 15 s more:
        TimeoutError after).  With ``cancel_on_sigint``, Ctrl-C cancels the goal and raises
        :class:`Interrupted` once the planner has confirmed (or after 10 s without)."""
        goal = self.Action.Goal(object_id=object_id or "", faces=list(faces or []), time_budget=float(budget),
                                bag_name=bag_name or "")
        interrupted: list[bool] = []
        old = signal.signal(signal.SIGINT, lambda *_: interrupted.append(True)) if cancel_on_sigint else None
        try:
            feedback = (lambda m: progress.show(m.feedback)) if progress is not None else None
            from unique_identifier_msgs.msg import UUID

            goal_id = UUID(uuid=list(uuid.uuid4().bytes))
            sent = self._action.send_goal_async(goal, feedback_callback=feedback, goal_uuid=goal_id)
            if not self._spin_until(sent.done, GOAL_ANSWER_S):
                key = bytes(goal_id.uuid)
                self._spin_until(lambda: sent.done() or key in self._listed, GOAL_STATUS_S)
            if sent.done():
                if not sent.result().accepted:
                    raise RuntimeError("the planner refused the goal")
                handle = sent.result()
            else:
                handle = self._held_goal(goal_id)
                if handle is None:
                    raise RuntimeError(f"the planner did not answer the goal within {GOAL_ANSWER_S + GOAL_STATUS_S:g} s "
                                       f"({ifc.PLAN_GRASP_ACTION.name})")
            got = handle.get_result_async()
            self._spin_until(got.done, budget + 15.0, stop=lambda: bool(interrupted))
            if not got.done() and interrupted:
                cancel = handle.cancel_goal_async()
                self._spin_until(cancel.done, 10.0)
                confirmed = self._spin_until(got.done, 10.0)
                raise Interrupted(got.result().result if got.done() else None, confirmed)
            if not got.done():
                raise TimeoutError("no result within the time budget")
            self.last_status = got.result().status
            return got.result().result
        finally:
            if old is not None:
                signal.signal(signal.SIGINT, old)
            if progress is not None:
                progress.end()

    def _note_statuses(self, msg) -> None:
        for status in msg.status_list:
            self._listed.setdefault(bytes(status.goal_info.goal_id.uuid), status.goal_info.stamp)

    def _held_goal(self, goal_id):
        """A handle on goal ``goal_id`` (unique_identifier_msgs/UUID) when the planner holds
        it though its answer never came, else None.  Fast DDS drops a server's answer to a
        client whose response reader it has not matched yet (interfaces.SERVER_SETTLE_S),
        while the goal itself arrives and is planned; the action's status then lists it
        (latched, so a reader matched late still gets it), and the result is asked for by
        the goal's id as usual.  The goal is never sent twice, so it is never planned twice."""
        from rclpy.action.client import ClientGoalHandle

        key = bytes(goal_id.uuid)
        if key not in self._listed:
            return None
        answer = self.Action.Impl.SendGoalService.Response(accepted=True, stamp=self._listed[key])
        return ClientGoalHandle(self._action, goal_id, answer)

    def plan_by_service(self, object_id: str = "", faces=(), budget: float = 30.0, bag_name: str = ""):
        """Call the PlanGrasp service and wait for the answer (TimeoutError after the budget and 15 s)."""
        future = self._service.call_async(self.Service.Request(object_id=object_id or "", faces=list(faces or []),
                                                               time_budget=float(budget), bag_name=bag_name or ""))
        if not self._spin_until(future.done, budget + 15.0):
            self._service.remove_pending_request(future)
            raise TimeoutError("no answer within the time budget")
        return future.result()

    def latched_result(self, answer, timeout: float = 5.0):
        """The /grasp/result message of this answer, or None when it did not come."""
        def mine():
            return [r for r in self.results if list(r.stage_times) == list(answer.stage_times)
                    and r.message == answer.message]

        self._spin_until(lambda: bool(mine()), timeout)
        got = mine()
        return got[-1] if got else None

    def _spin_until(self, done, timeout: float, stop=None) -> bool:
        import rclpy

        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline or (stop is not None and stop()):
                return False
            if self._spin is not None:
                self._spin(0.05)
            else:
                rclpy.spin_once(self.node, timeout_sec=0.05)
        return True
