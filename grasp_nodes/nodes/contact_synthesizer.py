"""contact_synthesizer node: ranked stable fingertip contacts (report ch. 2) (layer: ROS).

Service /contact_synthesizer/synthesize (grasp_msgs/srv/SynthesizeContacts);
latches the best candidate's contacts on /grasp/contacts (PoseArray, left, right,
thumb; z axis the inward normal).
"""

from __future__ import annotations

from rclpy.node import Node

from .. import interfaces as ifc
from ..convert import candidate_msg, contacts_pose_array
from ..core.errors import InvalidRequestError, ResultCode
from ..core.stability import SynthesisConfig, synthesize
from .common import GraphNode, config_from, publish_soon, run


class ContactSynthesizerNode(GraphNode, Node):
    config_classes = (SynthesisConfig,)

    def __init__(self, scene_path: str | None = None):
        Node.__init__(self, "contact_synthesizer")
        self.setup(scene_path)
        self.load_world(checker=False)
        self._contacts = ifc.publisher(self, ifc.CONTACTS)
        self._service = self.serve(ifc.SYNTHESIZE_CONTACTS, self.on_synthesize)
        self.ready()

    def on_synthesize(self, request, response) -> None:
        if request.max_candidates < 0:
            raise InvalidRequestError(f"max_candidates must not be negative, got {request.max_candidates}")
        cfg = config_from(self, SynthesisConfig)
        if request.max_candidates:
            cfg.max_candidates = request.max_candidates
        result = synthesize(self.scene, request.object_id, self.robot.fingertip_radius, list(request.faces) or None, cfg)
        response.candidates = [candidate_msg(c) for c in result.candidates]
        response.dropped_by_certificate = result.dropped_by_certificate
        if result.candidates:
            response.error_code = ResultCode.SUCCESS
            response.message = f"{len(result.candidates)} candidates"
            publish_soon(self, self._contacts, contacts_pose_array(result.candidates[0], self.get_clock().now().to_msg()))
        else:
            response.error_code, response.message = ResultCode.NO_CONTACTS, result.reason


def main(scene_path: str | None = None) -> None:
    run(ContactSynthesizerNode, scene_path)
