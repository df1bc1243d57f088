"""Node parameters are declared with ranges: out-of-range values are refused, in-range ones taken."""

from __future__ import annotations

import pytest


@pytest.mark.parametrize("factory,name,bad,good", [
    ("contact_synthesizer:ContactSynthesizerNode", "max_candidates", 1000, 10),
    ("wrist_feasibility:WristFeasibilityNode", "stiffness", -1.0, 5.0),
    ("approach_planner:ApproachPlannerNode", "distance", 2.0, 0.1),
    ("grasp_planner:GraspPlannerNode", "stage_timeout", 0.0, 5.0),
])
def test_parameter_ranges(ros_env, factory, name, bad, good):
    import importlib

    import rclpy
    from rclpy.parameter import Parameter

    module, cls = factory.split(":")
    rclpy.init()
    try:
        node = getattr(importlib.import_module(f"grasp_nodes.nodes.{module}"), cls)()
        refused = node.set_parameters([Parameter(name, value=bad)])[0]
        assert not refused.successful and node.get_parameter(name).value != bad
        taken = node.set_parameters([Parameter(name, value=good)])[0]
        assert taken.successful and node.get_parameter(name).value == good
        scene = node.set_parameters([Parameter("scene", value="/etc/passwd")])[0]
        assert not scene.successful  # the scene is read-only once loaded
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
