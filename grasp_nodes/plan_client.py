"""Clients of /plan_grasp for the command line (layer: ROS): the action, with a live
progress line and Ctrl-C as cancel, and the plain service.

Both return the answer (the service response or the action result, which carry the same
fields) and the latched /grasp/result of that plan, for the JSON contract.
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


def _spin_until(node, done, deadline: float, stop=None) -> bool:
    import rclpy

    while not done():
        if time.monotonic() > deadline or (stop is not None and stop()):
            return False
        rclpy.spin_once(node, timeout_sec=0.05)
    return True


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


def call_action(node, fields: dict, wait: float, budget: float, progress: ProgressLine | None = None):
    """Send a PlanGrasp goal and wait for its result; Ctrl-C cancels it (raises Interrupted
    once the planner has confirmed, or after 10 s without confirmation)."""
    from rclpy.action import ActionClient

    Action = ifc.interface_class(ifc.PLAN_GRASP_ACTION.type)
    client = ActionClient(node, Action, ifc.PLAN_GRASP_ACTION.name)
    if not client.wait_for_server(timeout_sec=wait):
        return None
    time.sleep(ifc.SERVER_SETTLE_S)
    interrupted = []
    old = signal.signal(signal.SIGINT, lambda *_: interrupted.append(True))
    try:
        feedback = (lambda m: progress.show(m.feedback)) if progress is not None else None
        sent = client.send_goal_async(Action.Goal(**fields), feedback_callback=feedback)
        if not _spin_until(node, sent.done, time.monotonic() + 10.0) or not sent.result().accepted:
            raise RuntimeError("the planner did not accept the goal")
        handle = sent.result()
        got = handle.get_result_async()
        _spin_until(node, got.done, time.monotonic() + budget + 15.0, stop=lambda: bool(interrupted))
        if not got.done() and interrupted:
            cancel = handle.cancel_goal_async()
            _spin_until(node, cancel.done, time.monotonic() + 10.0)
            confirmed = _spin_until(node, got.done, time.monotonic() + 10.0)
            raise Interrupted(got.result().result if got.done() else None, confirmed)
        if not got.done():
            raise TimeoutError("no result within the time budget")
        return got.result().result
    finally:
        signal.signal(signal.SIGINT, old)
        if progress is not None:
            progress.end()


def call_service(node, fields: dict, wait: float, budget: float):
    """Call the PlanGrasp service and wait for the answer (None when it is not up)."""
    cli = ifc.client(node, ifc.PLAN_GRASP)
    if not ifc.wait_for_server(cli, wait):
        return None
    future = cli.call_async(ifc.interface_class(ifc.PLAN_GRASP.type).Request(**fields))
    if not _spin_until(node, future.done, time.monotonic() + budget + 15.0):
        raise TimeoutError("no answer within the time budget")
    return future.result()


def latched_result(node, results: list, ans, timeout: float = 5.0):
    """The /grasp/result message of this answer (told from an earlier plan's latched one by
    its stage times and message), or None."""
    def mine():
        return [r for r in results if list(r.stage_times) == list(ans.stage_times) and r.message == ans.message]

    _spin_until(node, lambda: bool(mine()), time.monotonic() + timeout)
    got = mine()
    return got[-1] if got else None
