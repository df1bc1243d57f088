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

from . import interfaces as ifc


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
            sent = self._action.send_goal_async(goal, feedback_callback=feedback)
            if not self._spin_until(sent.done, 10.0):
                raise RuntimeError(f"the planner did not answer the goal within 10 s ({ifc.PLAN_GRASP_ACTION.name})")
            if not sent.result().accepted:
                raise RuntimeError("the planner refused the goal")
            handle = sent.result()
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
