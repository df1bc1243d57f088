"""grasp_planner node: "plan grasp for object X" through the stage nodes (layer: ROS).

Service /plan_grasp (grasp_msgs/srv/PlanGrasp).  It calls the contact synthesizer, then for
each candidate the wrist feasibility, approach and C-space planner services, every call
with a timeout inside the request's time budget, so a stuck or dead stage gives an error
answer naming it, never a hang.  Clients live in their own reentrant callback group and the
node spins in a multi-threaded executor: the service callback waits on events, not on
spin_until_future_complete.  Every plan is latched on the /grasp/* topics and recorded to
a bag.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node

from .. import interfaces as ifc
from ..bag import BagRecorder, sweep_partial_bags
from ..convert import candidate_from_msg, joint_state_from_q, plan_messages
from ..core.errors import GraspError, InvalidRequestError
from ..core.feasibility.stage import Rejection
from ..core.paths import BAGS_DIR, bag_file_in
from ..core.pipeline import PLANNING_FAILED, SUCCESS, TIMED_OUT, PlanResult, check_request
from .common import declare_float, declare_int, declare_scene, declare_string, load_world, publish_soon

STAGE_SERVICES = {"contacts": ifc.SYNTHESIZE_CONTACTS, "wrist": ifc.WRIST_FEASIBILITY, "approach": ifc.PLAN_APPROACH,
                  "path": ifc.PLAN_ARM_PATH}


class StageTimeout(GraspError):
    code = TIMED_OUT

    def __init__(self, stage: str, message: str):
        super().__init__(message)
        self.stage = stage


class GraspPlannerNode(Node):
    def __init__(self, scene_path: str | None = None):
        super().__init__("grasp_planner")
        declare_scene(self, scene_path)
        declare_string(self, "bag_dir", str(BAGS_DIR), "where plans are recorded")
        declare_float(self, "default_budget", 30.0, 0.1, 600.0, "time budget of a request that gives none, s")
        declare_float(self, "stage_timeout", 20.0, 0.1, 600.0, "longest wait for one stage call, s")
        declare_int(self, "max_candidates", 12, 1, 200, "contact candidates tried per plan")
        self.robot, self.scene = load_world(self)
        group = ReentrantCallbackGroup()
        self._stage_clients = {s: ifc.client(self, srv, callback_group=group) for s, srv in STAGE_SERVICES.items()}
        self._pubs = {t: ifc.publisher(self, t) for t in ifc.PLAN_TOPICS}
        self._service = ifc.service(self, ifc.PLAN_GRASP, self.on_plan, callback_group=MutuallyExclusiveCallbackGroup())
        for p in sweep_partial_bags(self._bag_dir()):
            self.get_logger().warning(f"removed a partial bag left by a killed recorder: {p.name}")
        self.get_logger().info(f"grasp planner ready on scene '{self.scene.name}'")

    # ------------------------------------------------------------- calls
    def _call(self, stage: str, request, deadline: float):
        cli = self._stage_clients[stage]
        wait = min(self.get_parameter("stage_timeout").value, deadline - time.monotonic())
        if wait <= 0:
            raise StageTimeout(stage, f"time budget spent before the {stage} stage")
        if not ifc.wait_for_server(cli, wait):  # a stage still starting up may come within the budget
            raise StageTimeout(stage, f"the {stage} stage ({STAGE_SERVICES[stage].name}) is not available")
        done = threading.Event()
        future = cli.call_async(request)
        future.add_done_callback(lambda _f: done.set())
        if not done.wait(timeout=wait):
            cli.remove_pending_request(future)
            raise StageTimeout(stage, f"the {stage} stage did not answer within {wait:.1f} s")
        return future.result()

    def on_plan(self, request, response):
        t0 = time.monotonic()
        budget = request.time_budget or self.get_parameter("default_budget").value
        try:
            if not np.isfinite(budget) or budget <= 0 or budget > 3600:
                raise InvalidRequestError(f"time_budget must be in (0, 3600] s, got {request.time_budget}")
            faces = list(request.faces) or None
            target = check_request(self.robot, self.scene, request.object_id or None, faces)
            bag = bag_file_in(self._bag_dir(), request.bag_name) if request.bag_name else None
        except GraspError as exc:
            response.error_code, response.message = exc.code, exc.message
            return response
        result = PlanResult(self.scene.name, target, PLANNING_FAILED, "")
        try:
            self._plan(result, target, faces, t0 + budget)
        except StageTimeout as exc:
            result.code, result.stage, result.message = TIMED_OUT, exc.stage, exc.message
        result.timings["total"] = time.monotonic() - t0
        self._answer(result, response, bag)
        return response

    def _plan(self, result: PlanResult, target: str, faces, deadline: float) -> None:
        S, W, A, P = (ifc.interface_class(s.type) for s in STAGE_SERVICES.values())
        timings = result.timings

        def timed(stage, req):
            s = time.monotonic()
            try:
                return self._call(stage, req, deadline)
            finally:
                timings[stage] += time.monotonic() - s

        ans = timed("contacts", S.Request(object_id=target, faces=faces or [],
                                          max_candidates=self.get_parameter("max_candidates").value))
        if ans.error_code != SUCCESS:
            result.stage, result.message = "contacts", ans.message
            result.rejections.append(Rejection("contacts", -1, ans.message))
            return
        start = self.robot.full_q(self.scene.start_arm)
        for k, cmsg in enumerate(ans.candidates):
            w = timed("wrist", W.Request(object_id=target, candidate=cmsg))
            if w.error_code != SUCCESS:
                result.rejections.append(Rejection("wrist", k, w.message))
                result.stage, result.message = "wrist", w.message
                continue
            a = timed("approach", A.Request(object_id=target, final_state=w.state, candidate=w.candidate))
            if a.error_code != SUCCESS:
                result.rejections.append(Rejection("approach", k, a.message))
                result.stage, result.message = "approach", a.message
                continue
            approach = np.array([p.positions for p in a.approach.points])
            p = timed("path", P.Request(start=joint_state_from_q(start, self.robot.joint_names),
                                        goal=joint_state_from_q(approach[0], self.robot.joint_names)))
            if p.error_code != SUCCESS:
                result.rejections.append(Rejection("path", k, f"{p.failure}: {p.message}"))
                result.stage, result.message = "path", p.message
                continue
            result.code, result.stage, result.message = SUCCESS, "", f"grasp of '{target}' with candidate {k}"
            result.candidate = candidate_from_msg(w.candidate, target)
            result.final_state = np.array(w.state.position)
            result.approach = approach
            result.arm_path = np.array([pt.positions for pt in p.path.points])
            return
        result.message = f"no candidate of {len(ans.candidates)} survived; last: {result.message}"

    def _bag_dir(self) -> Path:
        return Path(self.get_parameter("bag_dir").value)

    def _answer(self, result: PlanResult, response, bag: Path | None) -> None:
        msgs = plan_messages(self.robot, self.scene, result, self.get_clock().now().to_msg())
        bag = bag or self._bag_dir() / (
            f"{self.scene.name}_{result.object_id}_{time.strftime('%Y%m%d-%H%M%S')}_{time.monotonic_ns() % 10**6:06d}.mcap")
        rec = BagRecorder(bag)
        try:
            for topic, msg in msgs.items():
                rec.write(topic, msg)
            response.bag_path = str(rec.close())
        except Exception as exc:  # a bag that cannot be written is reported, the plan still answered
            rec.abort()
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
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

    from .common import ROS_ARGS

    rclpy.init(args=["grasp", *ROS_ARGS] if ROS_ARGS else None)
    try:
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(GraspPlannerNode(scene_path))
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()
