"""The /plan_grasp action (issue 15): feedback per stage, the same answer as the service,
cancel mid-plan, `grasp call` under Ctrl-C, and the `grasp param` and `grasp bag info` tools."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from conftest import REPO, grasp_cmd, start_graph
from test_plan_cli import _read_bag

from grasp_nodes import interfaces as ifc

CAGE = REPO / "tests" / "scenes" / "cage.yaml"


class ActionCaller:
    """A test-side action client of /plan_grasp on the graph fixture's node (every wait bounded)."""

    def __init__(self, g):
        from rclpy.action import ActionClient

        self.g, self.Action = g, ifc.interface_class(ifc.PLAN_GRASP_ACTION.type)
        self.client = ActionClient(g.node, self.Action, ifc.PLAN_GRASP_ACTION.name)
        assert self.client.wait_for_server(timeout_sec=60.0), "the /plan_grasp action never appeared"
        time.sleep(ifc.SERVER_SETTLE_S)

    def spin_until(self, done, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while not done() and time.monotonic() < end:
            self.g.executor.spin_once(timeout_sec=0.02)
        return done()

    def send(self, feedback: list, **fields):
        sent = self.client.send_goal_async(self.Action.Goal(**fields),
                                           feedback_callback=lambda m: feedback.append((time.monotonic(), m.feedback)))
        assert self.spin_until(sent.done, 20.0) and sent.result().accepted
        return sent.result()


def _same_answer(a, b) -> None:
    assert (a.error_code, a.message, a.stage) == (b.error_code, b.message, b.stage)
    assert np.allclose(a.final_state.position, b.final_state.position)
    assert np.allclose([p.positions for p in a.approach.points], [p.positions for p in b.approach.points])
    assert np.allclose([p.positions for p in a.arm_path.points], [p.positions for p in b.arm_path.points])
    assert [(r.stage, r.code, r.candidate, r.reason) for r in a.rejections] == \
        [(r.stage, r.code, r.candidate, r.reason) for r in b.rejections]


def test_action_feedback_and_result_equal_the_service(graph, tmp_path):
    """A goal gets feedback for every stage, then a result equal to the service's answer for
    the same request; `grasp param` reads and refuses parameters of the running planner."""
    bags = tmp_path / "bags"
    bags.mkdir()
    procs, cli = start_graph(graph, tmp_path, bag_dir=str(bags))
    from action_msgs.msg import GoalStatus

    from grasp_nodes.client import GraspClient

    g = graph.client
    client = GraspClient(g.node, spin=lambda t: g.executor.spin_once(timeout_sec=t))
    assert client.wait_until_ready(60.0) and client.wait_until_ready(60.0, service=True)

    class Feedback(list):  # the client's progress hook, recording every feedback message
        def show(self, fb):
            self.append((time.monotonic(), fb))

        def end(self):
            pass

    feedback = Feedback()
    result = client.plan("block_a", budget=60.0, progress=feedback)
    assert client.last_status == GoalStatus.STATUS_SUCCEEDED
    assert result.error_code == 1, result.message
    assert {fb.stage for _, fb in feedback} == {"contacts", "wrist", "approach", "path"}
    assert all(b.elapsed >= a.elapsed for (_, a), (_, b) in zip(feedback, feedback[1:]))
    assert max(fb.candidates for _, fb in feedback) >= 1
    ans = client.plan_by_service("block_a", budget=60.0)
    _same_answer(result, ans)
    assert client.latched_result(ans).error_code == 1  # the latched /grasp/result of that plan came
    assert set(_read_bag(Path(result.bag_path))) == {t.name for t in ifc.PLAN_TOPICS}

    # grasp param over the planner's standard parameter services
    env = None
    out = grasp_cmd("param", "describe", "grasp_planner", "stage_timeout", env=env, timeout=60)
    assert out.returncode == 0 and "Range: [0.1, 600]" in out.stdout and "Read only: no" in out.stdout, out.stderr
    before = grasp_cmd("param", "get", "grasp_planner", "stage_timeout", timeout=60).stdout.strip()
    bad = grasp_cmd("param", "set", "grasp_planner", "stage_timeout", "1000", timeout=60)
    assert bad.returncode == 2 and "allowed range [0.1, 600]" in bad.stderr and bad.stderr.count("\n") == 1
    assert grasp_cmd("param", "get", "grasp_planner", "stage_timeout", timeout=60).stdout.strip() == before == "20.0"
    ro = grasp_cmd("param", "set", "grasp_planner", "max_in_flight", "2", timeout=60)
    assert ro.returncode == 2 and "read-only" in ro.stderr
    ok = grasp_cmd("param", "set", "grasp_planner", "stage_timeout", "25", timeout=60)
    assert ok.returncode == 0 and grasp_cmd("param", "get", "grasp_planner", "stage_timeout", timeout=60).stdout.strip() == "25.0"
    names = grasp_cmd("param", "list", "grasp_planner", timeout=60).stdout.split()
    assert {"bag_dir", "default_budget", "max_in_flight", "scene", "stage_timeout"} <= set(names)


def test_cancel_mid_plan_and_ctrl_c_of_grasp_call(graph, tmp_path, ros_env):
    """A goal on a long plan (a caged cube: its ways die in the push-out and the approach for
    about 15 s, 60 s budget)
    cancelled mid-walk ends ResultCode.CANCELED naming its stage, soon after the step that was running;
    a second goal queues behind it (one slot) and, cancelled while waiting, ends at once;
    the planner serves the next goal; `grasp call` under SIGINT exits 130 after the planner
    confirms, and the planner logs the cancel.  Every bag in the folder reads whole."""
    from action_msgs.msg import GoalStatus

    bags = tmp_path / "bags"
    bags.mkdir()
    procs, _cli = start_graph(graph, tmp_path, scene=CAGE, bag_dir=str(bags), max_in_flight=1)
    g = graph.client
    caller = ActionCaller(g)
    feedback: list = []
    handle = caller.send(feedback, object_id="cube", time_budget=60.0)
    assert caller.spin_until(lambda: any(fb.tried >= 2 for _, fb in feedback), 60.0), "the walk never got going"

    # The policy: goals queue.  With one slot a second goal waits (no feedback), and cancelled
    # while it waits it ends at once, never having planned.
    queued_fb: list = []
    queued = caller.send(queued_fb, object_id="cube", time_budget=60.0)
    caller.spin_until(lambda: False, 1.0)
    assert queued_fb == []
    t0 = time.monotonic()
    queued.cancel_goal_async()
    qres = queued.get_result_async()
    assert caller.spin_until(qres.done, 10.0) and time.monotonic() - t0 < 2.0
    assert qres.result().status == GoalStatus.STATUS_CANCELED and "waiting" in qres.result().result.message
    assert queued_fb == [] and qres.result().result.stage == ""

    t_cancel = time.monotonic()
    cancel = handle.cancel_goal_async()
    got = handle.get_result_async()
    assert caller.spin_until(got.done, 20.0)
    t_done = time.monotonic()
    assert got.result().status == GoalStatus.STATUS_CANCELED
    res = got.result().result
    # (the walk fetches more candidates as it goes: the contacts stage may be the one running)
    assert res.error_code == -8 and res.stage in ("contacts", "wrist", "approach") and "cancelled" in res.message
    assert cancel.done()
    # Within a step's end: the walk reported the end of the step that was running, then
    # stopped; allow the DDS delivery of two messages on a loaded two-core machine.
    last_fb = max(t for t, _ in feedback)
    assert t_done - max(t_cancel, last_fb) < 1.0, (t_done - t_cancel, t_done - last_fb)
    assert res.bag_path == "" and not list(bags.glob("*.mcap"))  # a cancelled goal records no bag

    # the next goal is served (a short budget: it ends ResultCode.TIMED_OUT, with its bag)
    nxt: list = []
    h2 = caller.send(nxt, object_id="cube", time_budget=2.0)
    got2 = h2.get_result_async()
    assert caller.spin_until(got2.done, 30.0)
    assert got2.result().result.error_code == -6 and Path(got2.result().result.bag_path).is_file()

    # grasp call, Ctrl-C in the middle: exit 130 after the planner confirms
    exe = Path(sys.executable).parent / "grasp"
    call = subprocess.Popen([str(exe), "call", "--object", "cube", "--budget", "60", "--wait", "30"], env=ros_env,
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line, end = "", time.monotonic() + 60
        while "[wrist]" not in line and time.monotonic() < end:
            line = call.stderr.readline()
            assert line or call.poll() is None, "grasp call ended early"
        assert "[wrist]" in line, "no progress line on stderr"
        call.send_signal(signal.SIGINT)
        _, err = call.communicate(timeout=30)
    finally:
        if call.poll() is None:
            call.kill()
    assert call.returncode == 130, err
    assert "cancelled" in err
    procs["grasp_planner"].stop()
    log = procs["grasp_planner"].proc.stdout.read()
    assert log.count("cancel requested") == 3 and log.count("cancelled in the") == 2 and "while waiting" in log
    for bag in bags.glob("*.mcap"):  # every bag reads to its end; a plan without a grasp has no grasp topics
        assert {"/grasp/result", "/grasp/markers", "/robot_description"} <= set(_read_bag(bag)), bag


def test_bag_info_agrees_with_rosbags():
    """`grasp bag info` on the golden bag: the topics, counts and types rosbags reads, and the result."""
    from rosbags.highlevel import AnyReader

    bag = REPO / "bags" / "golden" / "default_block_a.mcap"
    out = grasp_cmd("bag", "info", str(bag), timeout=60)
    assert out.returncode == 0, out.stderr
    with AnyReader([bag]) as reader:
        truth = {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
        start, end = reader.start_time, reader.end_time
        result = next(reader.deserialize(raw, con.msgtype) for con, _t, raw in reader.messages()
                      if con.topic == "/grasp/result")
    rows = {}
    for line in out.stdout.splitlines():
        parts = line.split()
        if parts and parts[0].startswith("/"):
            rows[parts[0]] = (parts[1], int(parts[3]))
            assert "qos reliable, transient_local, keep_last 1" in line
    assert rows == truth
    assert f"Messages:  {sum(n for _, n in truth.values())}" in out.stdout
    def sec(ns):
        return f"{ns // 10**9}.{ns % 10**9:09d}"

    # rosbags' end time is one past the last message's
    assert f"({sec(start)})" in out.stdout and f"({sec(end - 1)})" in out.stdout
    assert f"Duration:  {sec(end - 1 - start)} s" in out.stdout
    assert f"Result:    code {result.error_code}: {result.message}" in out.stdout
    bad = grasp_cmd("bag", "info", str(REPO / "bags" / "README.md"), timeout=60)
    assert bad.returncode == 2 and "not a readable MCAP file" in bad.stderr


def test_a_lost_goal_answer_is_recovered_from_the_action_status(ros_env, monkeypatch):
    """Fast DDS may drop the answer to a goal whose client it has not matched yet, while the
    goal itself arrives and is planned (interfaces.SERVER_SETTLE_S).  GraspClient then finds
    the goal in the action's latched status and asks for its result by the goal's id: with the
    first goal answer dropped on the client's side, the plan comes back, and the server ran
    the goal once."""
    import rclpy
    from action_msgs.msg import GoalStatus
    from rclpy.action import ActionServer
    from rclpy.executors import SingleThreadedExecutor

    import grasp_nodes.client as gc
    from grasp_nodes import interfaces as ifc

    monkeypatch.setattr(gc, "GOAL_ANSWER_S", 0.5)
    Action = ifc.interface_class(ifc.PLAN_GRASP_ACTION.type)
    executed: list[str] = []

    def execute(handle):
        executed.append(handle.request.object_id)
        handle.succeed()
        return Action.Result(error_code=1, message=f"planned {handle.request.object_id}")

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        server_node = rclpy.create_node("fake_planner", context=ctx)
        client_node = rclpy.create_node("lost_answer_client", context=ctx)
        server = ActionServer(server_node, Action, ifc.PLAN_GRASP_ACTION.name, execute)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(server_node)
        executor.add_node(client_node)
        client = gc.GraspClient(client_node, spin=lambda t: executor.spin_once(timeout_sec=t))
        real_execute = client._action.execute
        dropped: list = []

        async def dropping_the_first_answer(taken_data):
            if "goal" in taken_data and not dropped:
                dropped.append(taken_data.pop("goal"))
            return await real_execute(taken_data)

        monkeypatch.setattr(client._action, "execute", dropping_the_first_answer)
        assert client.wait_until_ready(10.0)
        answer = client.plan("block_a", budget=5.0)
        assert len(dropped) == 1 and executed == ["block_a"]
        assert answer.error_code == 1 and answer.message == "planned block_a"
        assert client.last_status == GoalStatus.STATUS_SUCCEEDED
        # The next goal is answered as usual.
        assert client.plan("block_b", budget=5.0).message == "planned block_b" and executed == ["block_a", "block_b"]
        server.destroy()
    finally:
        rclpy.shutdown(context=ctx)
