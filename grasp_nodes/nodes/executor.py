"""The executor: follows a plan from its topics and checks every step (layer: ROS).

Subscribes to /grasp/arm_path, /grasp/approach and /grasp/result (all latched), steps
through the arm path and then the approach publishing /joint_states at a set rate, and
checks each step against the scene with the collision checker: the fingertips may touch
the target only at the last step.  Reports success or the first bad step.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from rclpy.node import Node

from .. import interfaces as ifc
from ..convert import joint_state_from_q
from ..core.params import param
from .common import GraphNode


@dataclass
class ExecutorConfig:
    rate: float = param(200.0, "joint states published per second", 1.0, 10000.0)


class ExecutorNode(GraphNode, Node):
    config_classes = (ExecutorConfig,)

    def __init__(self, scene_path: str | None = None, rate: float | None = None):
        Node.__init__(self, "executor")
        self.setup(scene_path, rate=rate)
        self.load_world()
        self.got: dict[str, object] = {}
        for topic in (ifc.ARM_PATH, ifc.APPROACH, ifc.RESULT):
            ifc.subscription(self, topic, lambda m, name=topic.name: self.got.__setitem__(name, m))
        self._states = ifc.publisher(self, ifc.JOINT_STATES)

    def ready(self) -> bool:
        return all(t.name in self.got for t in (ifc.ARM_PATH, ifc.APPROACH, ifc.RESULT))

    def check_step(self, q: np.ndarray, target: str, last: bool) -> str | None:
        """Why step q is bad, or None."""
        if not self.robot.within_limits(q, tol=1e-6):
            return "outside the joint limits"
        contacts = self.checker.contacts(q, target=target)
        if contacts:
            c = max(contacts, key=lambda c: c.depth)
            return f"{c.link} collides with {c.other} ({c.depth * 1000:.1f} mm)"
        if not last:
            tips = [c for c in self.checker.fingertip_contacts(q, target) if c.depth > 1e-3]
            if tips:
                return f"{tips[0].link} presses into {target} before the last step"
        return None

    def execute(self) -> tuple[bool, str]:
        """Step through the plan; (success, message naming the first bad step)."""
        target = self.got[ifc.RESULT.name].object_id
        steps = [("arm_path", p.positions) for p in self.got[ifc.ARM_PATH.name].points]
        steps += [("approach", p.positions) for p in self.got[ifc.APPROACH.name].points]
        if not steps:
            return False, "the plan has no steps"
        period = 1.0 / self.get_parameter("rate").value
        for k, (part, pos) in enumerate(steps):
            q = np.array(pos, dtype=float)
            why = self.check_step(q, target, k == len(steps) - 1)
            if why is not None:
                return False, f"step {k} ({part}) is bad: {why}"
            self._states.publish(joint_state_from_q(q, self.robot.joint_names, self.get_clock().now().to_msg()))
            time.sleep(period)
        return True, f"executed {len(steps)} steps"
