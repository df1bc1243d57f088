"""Shared fixtures: one robot model and the default scene per session, seeded RNGs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


@pytest.fixture(scope="session")
def robot():
    from grasp_nodes.core.robot import RobotModel

    return RobotModel()


@pytest.fixture(scope="session")
def default_scene(robot):
    from grasp_nodes.core.files import DEFAULT_SCENE
    from grasp_nodes.core.world import load_scene

    return load_scene(DEFAULT_SCENE, robot.lower, robot.upper)


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


# The head of a scene (friction, the arm at its start) and of one on the default table:
# tests add their objects below it.
SCENE_HEAD = """
friction: 0.5
robot:
  base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
  start: [0, 1.5708, -1.5708, 0, 0, 0]
objects:
"""
TABLE_SCENE = SCENE_HEAD + """  - id: table
    shape: box
    size: [0.6, 1.0, 0.05]
    pose: {xyz: [0.75, 0, 0.375], rpy: [0, 0, 0]}
"""


def write_scene(tmp_path: Path, text: str, name: str = "scene.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture(scope="session")
def ros_domain_id():
    """A ROS domain of our own for the whole test session (domain_coordinator hands it out)."""
    import domain_coordinator

    with domain_coordinator.domain_id() as domain:
        yield domain


@pytest.fixture
def ros_env(ros_domain_id):
    """Environment for graph tests: own domain, loopback discovery only."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(ros_domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["PYTHONUNBUFFERED"] = "1"
    old = {k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")}
    os.environ.update({k: env[k] for k in old})
    yield env
    for k, v in old.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


def grasp_cmd(*args: str, env=None, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run the installed ``grasp`` console script."""
    exe = Path(sys.executable).parent / "grasp"
    return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=timeout, env=env, cwd=REPO)


class NodeProcess:
    """A node of the graph started as its own process with ``grasp node NAME``."""

    def __init__(self, name: str, env: dict, *args: str):
        import subprocess as sp

        exe = Path(sys.executable).parent / "grasp"
        self.proc = sp.Popen([str(exe), "node", name, *args], env=env, cwd=REPO, stdout=sp.PIPE, stderr=sp.STDOUT,
                             text=True)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


class GraphClient:
    """A test-side rclpy node with helpers that always time out."""

    def __init__(self, name: str = "test_client"):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        rclpy.init()
        self.node = rclpy.create_node(name)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)

    def client(self, srv, process: NodeProcess, timeout: float = 30.0):
        import time

        from grasp_nodes import interfaces as ifc

        cli = ifc.client(self.node, srv)
        deadline = time.monotonic() + timeout
        while not ifc.wait_for_server(cli, 0.5):
            assert process.alive(), process.proc.stdout.read()
            assert time.monotonic() < deadline, f"{srv.name} never appeared"
        return cli

    def call(self, cli, request, timeout: float = 10.0):
        future = cli.call_async(request)
        self.executor.spin_until_future_complete(future, timeout_sec=timeout)
        assert future.done(), "no answer within the timeout"
        return future.result()

    def latest(self, topic, timeout: float = 10.0):
        """The latched message on ``topic``."""
        import time

        from grasp_nodes import interfaces as ifc

        got = []
        sub = ifc.subscription(self.node, topic, got.append)
        deadline = time.monotonic() + timeout
        while not got and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.1)
        self.node.destroy_subscription(sub)
        return got[-1] if got else None

    def close(self) -> None:
        import rclpy

        self.node.destroy_node()
        rclpy.try_shutdown()


STAGE_NODES = ("contact_synthesizer", "wrist_feasibility", "approach_planner", "cspace_planner")


def planner_params(tmp_path: Path, **values) -> Path:
    """A grasp_planner parameter file: the shipped defaults with ``values`` over them."""
    import yaml

    params = yaml.safe_load((REPO / "config" / "nodes" / "grasp_planner.yaml").read_text())
    params["grasp_planner"]["ros__parameters"].update(values)
    path = tmp_path / "grasp_planner.yaml"
    path.write_text(yaml.safe_dump(params))
    return path


def start_graph(graph, tmp_path: Path, scene: Path | None = None, **planner_values):
    """The four stage nodes and grasp_planner as processes on ``scene`` (default: the default
    scene; planner parameters: the shipped ones with ``planner_values`` over them), every
    service up before the first call; returns (processes by name, a /plan_grasp client)."""
    from grasp_nodes import interfaces as ifc

    services = {"contact_synthesizer": ifc.SYNTHESIZE_CONTACTS, "wrist_feasibility": ifc.WRIST_FEASIBILITY,
                "approach_planner": ifc.PLAN_APPROACH, "cspace_planner": ifc.PLAN_ARM_PATH}
    where = ("--scene", str(scene)) if scene is not None else ()
    procs = {n: graph.start(n, *where) for n in STAGE_NODES}
    procs["grasp_planner"] = graph.start("grasp_planner", *where, "--params", str(planner_params(tmp_path, **planner_values)))
    g = graph.client
    cli = g.client(ifc.PLAN_GRASP, procs["grasp_planner"], timeout=90.0)
    for name in STAGE_NODES:
        g.client(services[name], procs[name], timeout=90.0)
    return procs, cli


def walker_pids(pid: int) -> list[int]:
    """The walker processes (grasp_nodes/nodes/walkers.py) of the planner process ``pid``,
    in start order: its children started by multiprocessing's spawn, not its resource tracker."""
    kids = []
    for task in Path(f"/proc/{pid}/task").iterdir():  # a child is listed under the thread that started it
        try:
            kids += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass  # the thread ended meanwhile
    kids.sort()
    out = []
    for c in kids:
        try:
            if "spawn_main" in Path(f"/proc/{c}/cmdline").read_text():
                out.append(c)
        except OSError:
            pass  # gone meanwhile
    return out


def plan_request(**fields):
    """A grasp_msgs/srv/PlanGrasp request."""
    from grasp_nodes import interfaces as ifc

    return ifc.interface_class(ifc.PLAN_GRASP.type).Request(**fields)


@pytest.fixture
def graph(ros_env):
    """Start nodes with graph.start(name); a client; everything stopped afterwards."""

    class Graph:
        def __init__(self):
            self.processes: list[NodeProcess] = []
            self.client = GraphClient()

        def start(self, name: str, *args: str) -> NodeProcess:
            p = NodeProcess(name, ros_env, *args)
            self.processes.append(p)
            return p

    g = Graph()
    try:
        yield g
    finally:
        for p in g.processes:
            p.stop()
        g.client.close()
