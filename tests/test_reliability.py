"""Reliability through the graph (issue 8): bad requests, bag names, determinism, faults.

Every node runs as its own process in the test's own ROS domain on loopback; every call
has a timeout.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, NodeProcess, grasp_cmd, plan_request, planner_params, start_graph, walker_pids
from test_plan_cli import _read_bag

from grasp_nodes import interfaces as ifc
from grasp_nodes.core.errors import ResultCode
from grasp_nodes.core.geometry import rot_x, transform


def test_bad_requests_get_one_clear_error_and_the_graph_keeps_serving(graph, tmp_path, robot, default_scene):
    bags = tmp_path / "bags"
    bags.mkdir()
    outside = tmp_path / "outside.mcap"
    (bags / "link.mcap").symlink_to(outside)
    procs, cli = start_graph(graph, tmp_path, bag_dir=str(bags))
    g = graph.client
    cases = [
        (dict(object_id="no_such_object"), "no_such_object"),
        (dict(object_id="block_a", faces=[0, 1]), "three face indices"),
        (dict(object_id="block_a", faces=[0, 99, 2]), "[99] out of range"),
        (dict(object_id="block_a", faces=[-1, 0, 2]), "[-1] out of range"),
        (dict(object_id="block_a", time_budget=math.nan), "time_budget"),
        (dict(object_id="block_a", time_budget=math.inf), "time_budget"),
        (dict(object_id="block_a", time_budget=-1.0), "time_budget"),
        (dict(object_id="block_a", time_budget=1e9), "time_budget"),
        (dict(object_id="block_a", bag_name="../escape.mcap"), "not a plain file name"),
        (dict(object_id="block_a", bag_name=str(tmp_path / "abs.mcap")), "not a plain file name"),
        (dict(object_id="block_a", bag_name="sub/dir.mcap"), "not a plain file name"),
        (dict(object_id="block_a", bag_name="link.mcap"), "never overwritten"),  # a symlink out
        (dict(object_id="block_a", bag_name="plan.txt"), "must end in .mcap"),
    ]
    for fields, words in cases:
        ans = g.call(cli, plan_request(**fields), timeout=15.0)
        assert ans.error_code == -4 and words in ans.message, (fields, ans.error_code, ans.message)
        assert all(p.alive() for p in procs.values())
    assert not outside.exists() and sorted(p.name for p in bags.iterdir()) == ["link.mcap"]  # nothing recorded

    # The graph still plans, into the bag named.
    ans = g.call(cli, plan_request(object_id="block_a", time_budget=60.0, bag_name="mine.mcap"), timeout=70.0)
    assert ans.error_code == 1, ans.message
    assert Path(ans.bag_path) == bags / "mine.mcap" and set(_read_bag(bags / "mine.mcap")) == {
        t.name for t in ifc.PLAN_TOPICS}
    again = g.call(cli, plan_request(object_id="block_a", bag_name="mine.mcap"), timeout=15.0)
    assert again.error_code == -4 and "never overwritten" in again.message

    # The C-space planner refuses bad joint states and says which end is wrong.
    P = ifc.interface_class(ifc.PLAN_ARM_PATH.type)
    path_cli = g.client(ifc.PLAN_ARM_PATH, procs["cspace_planner"])
    from grasp_nodes.convert import joint_state_from_q

    names = robot.joint_names
    start = robot.full_q(default_scene.start_arm)
    goal = robot.full_q([1.0, 0.4, -2.6, 0.0, 0.0, 0.0])
    nan_start = start.copy()
    nan_start[2] = math.nan
    past_limit = start.copy()
    past_limit[1] = robot.upper[1] + 0.2
    into_table = robot.full_q(robot.arm_ik(transform(rot_x(np.pi), [0.6, -0.3, 0.375]))[0])
    for s, q, code, failure, words in [
        (nan_start, goal, -4, "", "non-finite"),
        (past_limit, goal, ResultCode.PATH_START, "start", "joint limits"),
        (into_table, goal, ResultCode.PATH_START, "start", "in collision"),
        (start, into_table, ResultCode.PATH_GOAL, "goal", "in collision"),
    ]:
        ans = g.call(path_cli, P.Request(start=joint_state_from_q(s, names), goal=joint_state_from_q(q, names)))
        assert ans.error_code == code and ans.failure == failure and words in ans.message, (ans.failure, ans.message)
    ans = g.call(path_cli, P.Request(start=joint_state_from_q(start, names), goal=joint_state_from_q(goal, names)))
    assert ans.error_code == 1 and len(ans.path.points) > 2
    assert all(p.alive() for p in procs.values())


def _same_plans(tmp_path, ros_env, scene, target, calls):
    plans = []
    for k in range(calls):
        out = tmp_path / f"{target}_call{k}.json"
        r = grasp_cmd("call", "--object", target, "--json", str(out), "--wait", "60", env=ros_env, timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
        plans.append(json.loads(out.read_text()))
    out = tmp_path / f"{target}_plan.json"
    r = grasp_cmd("plan", "--scene", str(scene), "--object", target, "--bag", str(tmp_path / f"{target}.mcap"),
                  "--json", str(out), timeout=300)
    assert r.returncode == 0, r.stderr
    plans.append(json.loads(out.read_text()))
    for p in plans:
        p.pop("timings")
    for p in plans[1:]:
        assert p == plans[0]
    return plans[0]


def test_same_request_same_plan_through_the_graph_and_in_process(graph, tmp_path, ros_env):
    """Determinism and one walk: /plan_grasp twice through the graph and `grasp plan` in one
    process give the same JSON, timings apart."""
    start_graph(graph, tmp_path, bag_dir=str(tmp_path / "bags"))
    _same_plans(tmp_path, ros_env, REPO / "config" / "scenes" / "default.yaml", "block_a", 2)


def test_graph_and_process_agree_where_the_best_candidate_is_rejected(graph, tmp_path, ros_env):
    """The same walk through the graph as in process, on targets where the walk goes past
    rejections: 'edge' (the report's single placement of its best contacts has no IK, see
    test_walk.py) and 'prism', held by a later candidate after the first ones die in the
    wrist stage."""
    scene = REPO / "tests" / "scenes" / "walk_graph.yaml"
    start_graph(graph, tmp_path, scene, bag_dir=str(tmp_path / "bags"))
    edge = _same_plans(tmp_path, ros_env, scene, "edge", 1)
    assert edge["code"] == 1 and edge["rejections"]
    prism = _same_plans(tmp_path, ros_env, scene, "prism", 1)
    expensive = {ResultCode.STILL_COLLIDING, ResultCode.TIPS_OFF, ResultCode.FINAL_COLLISION, ResultCode.JOINT_LIMITS}
    assert prism["code"] == 1 and any(r["candidate"] == 0 and (r["code"] in expensive or r["stage"] in ("approach", "path"))
                                      for r in prism["rejections"])


def test_graph_and_process_agree_on_contacts_drawn_in(graph, tmp_path, ros_env):
    """A way whose contacts the walk moved along their regions (tests/scenes/bar.yaml) crosses
    the graph as the contacts held: the same plan through /plan_grasp as in one process."""
    scene = REPO / "tests" / "scenes" / "bar.yaml"
    start_graph(graph, tmp_path, scene, bag_dir=str(tmp_path / "bags"))
    bar = _same_plans(tmp_path, ros_env, scene, "bar", 1)
    assert bar["code"] == 1 and "contacts drawn in" in bar["message"]


class Serve:
    """`grasp serve` in the background, its output collected line by line."""

    def __init__(self, env, *args: str):
        import subprocess
        import sys

        exe = Path(sys.executable).parent / "grasp"
        self.proc = subprocess.Popen([str(exe), "serve", *args], env=env, cwd=REPO, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line)

    def wait_for(self, pattern: str, timeout: float) -> re.Match:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in list(self.lines):
                m = re.search(pattern, line)
                if m:
                    return m
            time.sleep(0.1)
        raise AssertionError(f"`grasp serve` never printed {pattern!r}:\n{''.join(self.lines)}")

    def pids(self) -> dict[str, int]:
        line = self.wait_for(r"graph started: ", 30).string
        return {n: int(p) for n, p in re.findall(r"(\w+) \(pid (\d+)\)", line)}

    def stop(self):
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=30)
        except Exception:
            self.proc.kill()
            self.proc.wait()


@pytest.mark.slow
def test_stage_killed_in_the_middle_of_a_call_then_restarted(ros_env, tmp_path):
    """The approach planner is frozen (SIGSTOP) before the call reaches it and killed (SIGKILL)
    while the planner waits on it: the answer names the stage within the budget; `grasp serve`
    restarts the stage and the next call succeeds."""
    from conftest import GraphClient

    serve = Serve(ros_env, "--bag-dir", str(tmp_path / "bags"))
    client = GraphClient("fault_client")
    try:
        pids = serve.pids()
        holder = NodeProcess.__new__(NodeProcess)
        holder.proc = serve.proc
        cli = client.client(ifc.PLAN_GRASP, holder, timeout=90.0)
        first = client.call(cli, plan_request(object_id="block_a", time_budget=90.0), timeout=100.0)
        assert first.error_code == 1, first.message  # every stage is up

        victim = pids["approach_planner"]
        os.kill(victim, signal.SIGSTOP)
        killer = threading.Timer(1.5, os.kill, (victim, signal.SIGKILL))
        killer.start()
        t0 = time.monotonic()
        ans = client.call(cli, plan_request(object_id="block_a", time_budget=8.0), timeout=20.0)
        took = time.monotonic() - t0
        killer.join()
        assert ans.error_code != 1 and ans.stage == "approach" and "approach" in ans.message, ans.message
        assert took < 8.0 + 2.0, took

        restarted = serve.wait_for(r"approach_planner exited with -9; restarted it \(pid (\d+)\)", 30)
        assert int(restarted.group(1)) != victim
        # The restarted stage is up (its second "ready"), and discovered: a request sent while
        # DDS still matches the new server to the planner's client is lost, costing a stage timeout.
        end = time.monotonic() + 60
        while sum("approach_planner ready" in x for x in serve.lines) < 2 and time.monotonic() < end:
            time.sleep(0.1)
        time.sleep(3.0)
        again = client.call(cli, plan_request(object_id="block_a", time_budget=90.0), timeout=100.0)
        assert again.error_code == 1, again.message + "".join(serve.lines)
        assert again.final_state.position.tolist() == first.final_state.position.tolist()
    finally:
        client.close()
        serve.stop()


def _poll_for_partial(folder: Path, victim: NodeProcess, stop: threading.Event, seen: list) -> None:
    """Kill ``victim`` with SIGKILL the moment a partial bag appears in ``folder``."""
    while not stop.is_set():
        if any(n.endswith(".partial") for n in os.listdir(folder)):
            victim.proc.send_signal(signal.SIGKILL)
            seen.append(time.monotonic())
            return
        time.sleep(0.0005)


@pytest.mark.slow
def test_planner_killed_while_recording_leaves_every_bag_whole(graph, tmp_path):
    """SIGKILL the planner while a bag is being written: no file under a final bag name is
    truncated, every earlier bag reads back in full with rosbags, the partial file is swept
    when the planner starts again, and planning goes on."""
    bags = tmp_path / "bags"
    bags.mkdir()
    procs, cli = start_graph(graph, tmp_path, bag_dir=str(bags))
    g = graph.client
    for _ in range(2):  # the earlier bags
        assert g.call(cli, plan_request(object_id="block_a", time_budget=60.0), timeout=70.0).error_code == 1
    earlier = sorted(bags.glob("*.mcap"))
    assert len(earlier) == 2
    params = planner_params(tmp_path, bag_dir=str(bags))
    kills = 0
    for _ in range(5):  # the moment a partial bag exists is a few ms; try until it is caught
        stop, seen = threading.Event(), []
        watcher = threading.Thread(target=_poll_for_partial, args=(bags, procs["grasp_planner"], stop, seen))
        watcher.start()
        future = cli.call_async(plan_request(object_id="block_a", time_budget=60.0))
        g.executor.spin_until_future_complete(future, timeout_sec=20.0)
        stop.set()
        watcher.join()
        if seen:
            kills += 1
            procs["grasp_planner"].proc.wait(timeout=10)
        for bag in bags.glob("*.mcap"):  # every final name holds a whole bag
            assert set(_read_bag(bag)) == {t.name for t in ifc.PLAN_TOPICS}, bag
        if seen:
            break
    assert kills == 1, "the planner was never caught recording"
    assert set(earlier) <= set(bags.glob("*.mcap"))
    for bag in earlier:
        assert set(_read_bag(bag)) == {t.name for t in ifc.PLAN_TOPICS}

    # Started again, the planner sweeps the dead recorder's partial bag and plans on.
    procs["grasp_planner"] = graph.start("grasp_planner", "--params", str(params))
    cli = g.client(ifc.PLAN_GRASP, procs["grasp_planner"], timeout=90.0)
    # A restarted server is seen before DDS has matched both ways on a loaded machine: an
    # answer sent before the planner matches our reply reader is lost (CI hit that once).
    time.sleep(3.0)
    ans = g.call(cli, plan_request(object_id="block_a", time_budget=60.0), timeout=70.0)
    assert ans.error_code == 1, ans.message
    assert not list(bags.glob(".*.partial"))
    assert set(_read_bag(Path(ans.bag_path))) == {t.name for t in ifc.PLAN_TOPICS}


def test_a_walker_found_dead_before_it_took_a_request_passes_it_on():
    """A walker killed while free, whose death the pool has not yet seen when it hands it the
    next request (its process still looks alive), never says it has the request: the pool
    starts it again and another walker walks the request, which is answered with its plan,
    not INTERNAL.  (CI hit this once on a slow machine, right after every walker was killed.)
    Fake walkers over real pipes: no ROS."""
    import multiprocessing
    import queue

    from grasp_nodes.nodes import walkers

    class Process:
        def __init__(self, pid):
            self.pid, self.exitcode = pid, None

        def is_alive(self):  # the stale view: alive, though its end of the pipe is closed
            return True

    class Walker:
        def __init__(self, index):
            self.index, self.process, self.cancel = index, Process(1000 + index), threading.Event()
            self.conn, self.other = multiprocessing.Pipe()

    dead, alive = Walker(0), Walker(1)
    dead.other.close()  # killed: nothing reads or answers
    jobs = []

    def serve():
        jobs.append(alive.other.recv())
        alive.other.send(("taken", None))
        alive.other.send(("result", "the plan"))

    threading.Thread(target=serve, daemon=True).start()
    pool = walkers.WalkerPool.__new__(walkers.WalkerPool)
    pool._logger, pool._walkers = None, [dead, alive]
    pool._free, pool._to_start = queue.LifoQueue(), queue.Queue()
    pool._free.put(alive)
    pool._free.put(dead)  # last in, first out: the dead one is taken first
    assert pool.walk("block_a", None, 10.0, 5.0) == "the plan"
    assert jobs and jobs[0][0] == "block_a"
    assert pool._to_start.get_nowait() == dead.index and pool._to_start.empty()
    assert pool._free.get_nowait() is alive  # back among the free ones


@pytest.mark.slow
def test_a_walker_killed_mid_walk_is_answered_for_and_started_again(graph, tmp_path):
    """grasp_planner's walker processes (nodes/walkers.py): with the contact synthesizer
    frozen (SIGSTOP) so that a request's walk waits on it, every walker is killed; the request
    is answered at once, INTERNAL, saying its walker died, not after the stage timeout.  The
    walkers are started again and the next request gives the first one's plan.  A planner
    killed with SIGKILL takes its walkers with it."""
    procs, cli = start_graph(graph, tmp_path, bag_dir=str(tmp_path / "bags"))
    g = graph.client
    first = g.call(cli, plan_request(object_id="block_a", time_budget=60.0), timeout=70.0)
    assert first.error_code == 1, first.message
    planner = procs["grasp_planner"].proc.pid
    walkers = walker_pids(planner)
    assert len(walkers) == 3  # max_in_flight
    synthesizer = procs["contact_synthesizer"].proc.pid
    os.kill(synthesizer, signal.SIGSTOP)
    try:
        future = cli.call_async(plan_request(object_id="block_a", time_budget=60.0))
        end = time.monotonic() + 1.0
        while time.monotonic() < end:  # the request reaches a walker, which calls the frozen stage
            g.executor.spin_once(timeout_sec=0.05)
        t0 = time.monotonic()
        for pid in walkers:
            os.kill(pid, signal.SIGKILL)
        g.executor.spin_until_future_complete(future, timeout_sec=15.0)
        took = time.monotonic() - t0
        assert future.done()
        ans = future.result()
        assert ans.error_code == ResultCode.INTERNAL and "walker" in ans.message and "died" in ans.message, ans.message
        assert took < 5.0, took  # at once, not after the 20 s stage timeout
    finally:
        os.kill(synthesizer, signal.SIGCONT)
    again = g.call(cli, plan_request(object_id="block_a", time_budget=90.0), timeout=100.0)
    assert again.error_code == 1, again.message
    assert again.final_state.position.tolist() == first.final_state.position.tolist()
    end = time.monotonic() + 60
    while len(walker_pids(planner)) < 3 and time.monotonic() < end:
        time.sleep(0.2)
    restarted = walker_pids(planner)
    assert len(restarted) == 3 and not set(restarted) & set(walkers)
    procs["grasp_planner"].proc.send_signal(signal.SIGKILL)
    procs["grasp_planner"].proc.wait(timeout=10)
    end = time.monotonic() + 10
    while any(Path(f"/proc/{pid}").exists() for pid in restarted) and time.monotonic() < end:
        time.sleep(0.1)
    left = [pid for pid in restarted if Path(f"/proc/{pid}").exists()
            and Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"]
    assert not left, left
