"""contact_synthesizer node: ranked stable fingertip contacts (report ch. 2) (layer: ROS).

Service /contact_synthesizer/synthesize (grasp_msgs/srv/SynthesizeContacts);
latches the best candidate's contacts on /grasp/contacts (PoseArray, left, right,
thumb; z axis the inward normal).
"""

from __future__ import annotations

import time

from rclpy.node import Node

from .. import interfaces as ifc
from ..convert import candidate_msg, contacts_pose_array
from ..core.errors import GraspError, Reject
from ..core.stability import SynthesisConfig, synthesize
from .common import declare_float, declare_int, declare_scene, load_world, publish_soon, run

SUCCESS = 1


class ContactSynthesizerNode(Node):
    def __init__(self, scene_path: str | None = None):
        super().__init__("contact_synthesizer")
        declare_scene(self, scene_path)
        declare_int(self, "max_candidates", 24, 1, 200, "candidates returned per request")
        declare_int(self, "per_family", 4, 2, 12, "representative planes of a family of grasp planes")
        declare_float(self, "nearly_parallel_deg", 20.0, 0.0, 45.0, "nearly-parallel tolerance, deg")
        declare_float(self, "nominal_depth", 0.015, 0.0, 0.1, "grasp plane depth from the approach end, m")
        self.robot, self.scene = load_world(self)
        self._contacts = ifc.publisher(self, ifc.CONTACTS)
        self._service = ifc.service(self, ifc.SYNTHESIZE_CONTACTS, self.on_synthesize)
        self.get_logger().info(f"contact synthesizer ready on scene '{self.scene.name}'")

    def _config(self, max_candidates: int) -> SynthesisConfig:
        p = self.get_parameter
        return SynthesisConfig(per_family=p("per_family").value, nearly_parallel_deg=p("nearly_parallel_deg").value,
                               nominal_depth=p("nominal_depth").value,
                               max_candidates=max_candidates or p("max_candidates").value)

    def on_synthesize(self, request, response):
        t0 = time.perf_counter()
        try:
            faces = list(request.faces) or None
            if request.max_candidates < 0:
                raise GraspError("max_candidates must not be negative")
            result = synthesize(self.scene, request.object_id, self.robot.fingertip_radius, faces,
                                self._config(request.max_candidates))
        except GraspError as exc:
            response.error_code, response.message = exc.code, exc.message
            response.planning_time = time.perf_counter() - t0
            return response
        response.candidates = [candidate_msg(c) for c in result.candidates]
        response.dropped_by_certificate = result.dropped_by_certificate
        response.planning_time = time.perf_counter() - t0
        if result.candidates:
            response.error_code = SUCCESS
            response.message = f"{len(result.candidates)} candidates"
            publish_soon(self, self._contacts, contacts_pose_array(result.candidates[0], self.get_clock().now().to_msg()))
        else:
            response.error_code, response.message = Reject.NO_CONTACTS, result.reason
        return response


def main(scene_path: str | None = None) -> None:
    run(ContactSynthesizerNode, scene_path)
