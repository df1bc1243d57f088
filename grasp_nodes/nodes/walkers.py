"""The candidate walk through the stage nodes, and the walker processes that run it (layer: ROS).

:class:`GraphStages` is the core walk's four stages as service calls to the stage nodes.
``grasp_planner`` runs the walk in its own interpreter when it plans one request at a time.
With several requests in flight it hands each walk to a :class:`WalkerPool`: one process
per request in flight, each with its own node (``grasp_planner_walker_K``), stage clients
and collision checker.  The walk's own work (the realisations, IK and cheap tests of
:mod:`grasp_nodes.core.feasibility.realise`) is Python: in one interpreter the requests in
flight took turns under its lock, and the planner, not a stage, held up the pipeline.  A
walker sends its walk's events as they happen and the PlanResult at the end through a pipe;
a cancel is a flag it reads before every step.  The planner keeps the request checks, the
messages, the topics and the bag.
"""

from __future__ import annotations

import ctypes
import math
import multiprocessing
import os
import queue
import signal
import threading
import time
import traceback

import numpy as np

from .. import interfaces as ifc
from ..convert import candidate_from_msg, candidate_msg, joint_state_from_q
from ..core.errors import GraspError, InvalidRequestError, ResultCode, StageTimeout, code_of, message_of
from ..core.types import Rejection

STAGE_SERVICES = {"contacts": ifc.SYNTHESIZE_CONTACTS, "wrist": ifc.WRIST_FEASIBILITY, "approach": ifc.PLAN_APPROACH,
                  "path": ifc.PLAN_ARM_PATH}
PR_SET_PDEATHSIG = 1  # prctl(2)
WALKER_START_S = 120.0  # longest a walker may take to start (imports, the robot model, the scene)


class WalkerError(GraspError):
    """What a walk raised in a walker, with the code and message it has here (an exception
    is not sent across the pipe: its class may not rebuild there)."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


class StageCaller:
    """Service calls to the stage nodes from one rclpy node, each answered within the stage
    timeout and the request's deadline or StageTimeout naming the stage.  ``callback_group``
    takes the answers (the node's executor must spin while a walk waits)."""

    def __init__(self, node, callback_group=None):
        self.node = node
        self.clients = {s: ifc.client(node, srv, callback_group=callback_group) for s, srv in STAGE_SERVICES.items()}

    def call(self, stage: str, request, deadline: float, stage_timeout: float):
        """The stage's answer within ``stage_timeout`` s and the ``deadline`` (time.monotonic())."""
        cli = self.clients[stage]
        wait = min(stage_timeout, deadline - time.monotonic())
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


class GraphStages:
    """The walk's four stages as calls to the stage nodes' services (messages in and out)."""

    def __init__(self, caller: StageCaller, robot, scene, stage_timeout: float):
        self.caller, self.robot, self.scene, self.stage_timeout = caller, robot, scene, stage_timeout
        self.types = {stage: ifc.interface_class(s.type) for stage, s in STAGE_SERVICES.items()}

    def _call(self, stage: str, request, deadline: float):
        return self.caller.call(stage, request, deadline, self.stage_timeout)

    def _answer(self, stage: str, ans, reason: str | None = None):
        if ans.error_code == ResultCode.INVALID_REQUEST:  # a stage refusing what we sent it is our bug, said plainly
            raise InvalidRequestError(f"the {stage} stage refused the request: {ans.message}")
        return Rejection(stage, int(ans.error_code), reason or ans.message)

    def contacts(self, target, faces, max_candidates, deadline):
        ans = self._call("contacts", self.types["contacts"].Request(object_id=target, faces=list(faces or []),
                                                                          max_candidates=max_candidates), deadline)
        if ans.error_code != ResultCode.SUCCESS:
            return self._answer("contacts", ans)
        return [candidate_from_msg(m, target) for m in ans.candidates]

    def wrist(self, target, realisation, deadline):
        from ..core.feasibility import WristGrasp

        h = realisation.hold
        sent = candidate_msg(realisation.candidate, quality=False)  # the wrist stage does not read it
        ans = self._call("wrist", self.types["wrist"].Request(object_id=target, candidate=sent,
                                                                    palm_turn=h.palm_turn, height_fraction=h.height_fraction,
                                                                    arm_branch=h.arm_branch), deadline)
        if ans.error_code != ResultCode.SUCCESS:
            return self._answer("wrist", ans)
        q = np.array(ans.state.position)
        T_world_palm = self.scene.T_world_base @ self.robot.fk(q)[self.robot.link_index["palm"]]
        held = candidate_from_msg(ans.candidate, target)
        if math.isnan(held.known_epsilon):
            # The contacts as sent (not turned by 3.4): their quality is that of the sent
            # candidate, worked out (once) only if this grasp becomes the plan.
            held.certificate, held.known_epsilon = realisation.candidate.certificate, realisation.candidate.known_epsilon
        return WristGrasp(q, held, realisation.q0, T_world_palm, [], float(ans.fingertip_error))

    def approach(self, target, grasp, deadline):
        from ..core.walk import JointPath

        ans = self._call("approach", self.types["approach"].Request(
            object_id=target, candidate=candidate_msg(grasp.candidate),
            final_state=joint_state_from_q(grasp.q, self.robot.joint_names)), deadline)
        if ans.error_code != ResultCode.SUCCESS:
            return self._answer("approach", ans)
        return JointPath(np.array([p.positions for p in ans.approach.points]))

    def path(self, q_start, q_goal, deadline):
        from ..core.walk import JointPath

        names = self.robot.joint_names
        ans = self._call("path", self.types["path"].Request(start=joint_state_from_q(q_start, names),
                                                                  goal=joint_state_from_q(q_goal, names)), deadline)
        if ans.error_code != ResultCode.SUCCESS:
            return self._answer("path", ans, f"{ans.failure}: {ans.message}")
        return JointPath(np.array([p.positions for p in ans.path.points]))


def walk_through_graph(caller: StageCaller, robot, scene, checker, target: str, faces, budget: float,
                       stage_timeout: float, events=None, cancelled=None):
    """The core walk (:func:`grasp_nodes.core.walk.walk`) on the stage nodes, each call within
    ``stage_timeout`` s: the PlanResult."""
    from ..core.walk import walk

    return walk(GraphStages(caller, robot, scene, stage_timeout), robot, scene, checker, target, faces, budget,
                events=events, cancelled=cancelled)


# ----------------------------------------------------------------- the walker process
def _walker_main(index: int, scene_path: str, ros_args: list[str], conn, cancel, parent_pid: int) -> None:
    """One walker: a node with stage clients, spun on a thread, and walks run as the pipe asks."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from ..core.collision import CollisionChecker
    from ..core.robot import RobotModel
    from ..core.world import load_scene

    # The planner stops its walkers: they ignore Ctrl-C (sent to the whole process group),
    # and one whose planner is killed ends with it (Linux's parent-death signal).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent_pid:  # the planner died before the signal was set
        return
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=["grasp", *ros_args] if ros_args else None, signal_handler_options=SignalHandlerOptions.NO)
    try:
        # Only its stage clients: no parameter services and no /rosout publisher, so that each
        # walker adds few endpoints for every new participant's discovery to match.
        node = Node(f"grasp_planner_walker_{index}", start_parameter_services=False, enable_rosout=False)
        robot = RobotModel.cached()
        scene = load_scene(scene_path, robot.lower, robot.upper)
        checker = CollisionChecker(robot, scene)
        caller = StageCaller(node)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        threading.Thread(target=executor.spin, daemon=True).start()
        import scipy.spatial  # noqa: F401 - qhull from the first quality on (see nodes.common.run)
    except Exception as exc:  # noqa: BLE001 - the planner says why its walker did not start
        conn.send(("failed", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", None))
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            break  # the planner is gone
        if job is None:
            break
        conn.send(("taken", None))  # the planner tells a walker that died mid-walk from one found dead
        target, faces, budget, stage_timeout, wants_events = job
        try:
            # A service call has no feedback: its walk's events are not sent (pickled, piped, dropped).
            events = (lambda e: conn.send(("event", e))) if wants_events else None
            result = walk_through_graph(caller, robot, scene, checker, target, faces, budget, stage_timeout,
                                        events=events, cancelled=cancel.is_set)
            conn.send(("result", result))
        except Exception as exc:  # noqa: BLE001 - the planner answers with it; this walker goes on
            internal = code_of(exc) == ResultCode.INTERNAL
            conn.send(("error", (code_of(exc), message_of(exc), traceback.format_exc() if internal else "")))
    rclpy.try_shutdown()


class _Walker:
    def __init__(self, ctx, index: int, scene_path: str, ros_args: list[str]):
        self.index = index
        self.conn, child = ctx.Pipe()
        self.cancel = ctx.Event()
        self.process = ctx.Process(target=_walker_main, args=(index, scene_path, ros_args, child, self.cancel, os.getpid()),
                                   name=f"grasp_planner_walker_{index}", daemon=True)
        self.process.start()
        child.close()

    def wait_ready(self, timeout: float) -> None:
        if not self.conn.poll(timeout):
            raise RuntimeError(f"walker {self.index} did not start within {timeout:.0f} s")
        kind, detail = self.conn.recv()
        if kind != "ready":
            raise RuntimeError(f"walker {self.index} did not start: {detail}")


class WalkerPool:
    """``n`` walker processes; :meth:`walk` runs one request's walk on a free one (waiting
    while every one is busy) and returns its PlanResult.  A walker that dies is started
    again in the background; the request it was walking is answered at once."""

    def __init__(self, n: int, scene_path: str, ros_args: list[str], logger=None):
        self._ctx = multiprocessing.get_context("spawn")  # never fork a process holding ROS threads
        self._scene_path, self._ros_args, self._logger = scene_path, ros_args, logger
        self._walkers = [_Walker(self._ctx, k, scene_path, ros_args) for k in range(n)]  # on the node's main thread
        for w in self._walkers:
            w.wait_ready(WALKER_START_S)
        # Last in, first out: a lone client's requests go to the walker that served the last one,
        # whose caches (the scene's patches, the IK's tables) are warm, and whose clients know the stages.
        self._free: queue.LifoQueue[_Walker] = queue.LifoQueue()
        for w in self._walkers:
            self._free.put(w)
        self._to_start: queue.Queue[int] = queue.Queue()
        threading.Thread(target=self._starter, name="walker_starter", daemon=True).start()

    def walk(self, target: str, faces, budget: float, stage_timeout: float, events=None, cancelled=None):
        """The walk of one request on a walker (see :func:`grasp_nodes.core.walk.walk`);
        WalkerError with the walk's code when it raised, or INTERNAL when its walker died."""
        deadline = time.monotonic() + budget
        while True:  # a walker that died between requests is started again, and another taken
            try:
                w = self._free.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                raise WalkerError(ResultCode.TIMED_OUT, "time budget spent waiting for a free walker") from None
            if not w.process.is_alive():
                self._restart(w)
                continue
            taken = False  # the walker said it has the request
            try:
                w.cancel.clear()
                w.conn.send((target, faces, max(0.0, deadline - time.monotonic()), stage_timeout, events is not None))
                while True:
                    # A short poll: a cancel reaches the walker within 50 ms; an answer wakes this at once.
                    if w.conn.poll(0.05):
                        kind, payload = w.conn.recv()
                        if kind == "taken":
                            taken = True
                        elif kind == "event":
                            if events is not None:
                                events(payload)
                        elif kind == "result":
                            return payload
                        else:
                            code, message, text = payload
                            if text and self._logger is not None:
                                self._logger.error(f"walker {w.index}: {text}")
                            raise WalkerError(code, message)
                    elif not w.process.is_alive():
                        raise EOFError
                    if cancelled is not None and cancelled():
                        w.cancel.set()
            except (EOFError, OSError):  # the pipe closed under us: the walker died
                self._restart(w)
                w = None
                if not taken:
                    # It died while free (killed between requests, its death not yet seen when
                    # it was taken): it never had this request, which another walker takes.
                    continue
                raise WalkerError(ResultCode.INTERNAL, "internal error: the walker planning this request died "
                                  "(it is started again)") from None
            finally:
                if w is not None:
                    self._free.put(w)

    def _restart(self, dead: _Walker) -> None:
        """Have a walker started in place of a dead one; it joins the free ones when ready."""
        if self._logger is not None:
            self._logger.error(f"walker {dead.index} (pid {dead.process.pid}) died with exit code "
                               f"{dead.process.exitcode}; starting it again")
        self._to_start.put(dead.index)

    def _starter(self) -> None:
        # One thread, alive as long as the planner, starts every replacement: the parent-death
        # signal a walker sets fires when the thread that started it ends, not the process.
        while True:
            index = self._to_start.get()
            try:
                fresh = _Walker(self._ctx, index, self._scene_path, self._ros_args)
                fresh.wait_ready(WALKER_START_S)
            except Exception as exc:  # noqa: BLE001 - said, and the pool goes on with the others
                if self._logger is not None:
                    self._logger.error(f"walker {index} could not be started again: {exc}")
                continue
            self._walkers[index] = fresh
            self._free.put(fresh)

    def close(self) -> None:
        """Stop every walker (each ends after the walk it is on, if any; killed after 5 s)."""
        for w in self._walkers:
            try:
                w.conn.send(None)
            except (OSError, ValueError):
                pass  # already gone
        for w in self._walkers:
            w.process.join(timeout=5)
            if w.process.is_alive():
                w.process.kill()
                w.process.join()
