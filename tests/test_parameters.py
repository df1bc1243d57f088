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


def test_parameter_files_match_the_config_dataclasses():
    """config/nodes/<node>.yaml sets exactly the parameters the node declares from its core
    config classes, each to the class's default and within its range (read with PyYAML, not
    with the code that declares them)."""
    import yaml
    from conftest import REPO

    from grasp_nodes.core.params import params_of
    from grasp_nodes.graph import NODES

    for entry in NODES:
        module = __import__(f"grasp_nodes.nodes.{entry.name}", fromlist=["x"])
        node_class = next(v for v in vars(module).values() if isinstance(v, type) and v.__module__ == module.__name__
                          and hasattr(v, "config_classes"))
        declared = {p.name: p for cls in node_class.config_classes for p in params_of(cls)}
        text = yaml.safe_load(entry.params_file.read_text())
        assert list(text) == [entry.name], entry.params_file
        written = text[entry.name]["ros__parameters"] or {}
        assert set(written) == set(declared), (entry.name, set(written) ^ set(declared))
        for name, value in written.items():
            p = declared[name]
            assert value == p.default and type(value) is type(p.default), (entry.name, name, value, p.default)
            assert p.spec.lo <= value <= p.spec.hi and p.spec.description
    assert (REPO / "config" / "nodes").is_dir()


def test_cspace_lifecycle_is_honest(ros_env, tmp_path, robot):
    """Configure fails, saying why, on a missing or damaged map when it may not build one;
    with the map it succeeds, and cleanup frees the map and the planner."""
    import shutil

    import rclpy
    from rclpy.lifecycle import TransitionCallbackReturn
    from rclpy.parameter import Parameter

    from grasp_nodes.core.cspace.puma_map import load_or_build
    from grasp_nodes.core.files import REPO_ROOT
    from grasp_nodes.nodes.cspace_planner import CSpacePlannerNode

    good = load_or_build(robot, REPO_ROOT / "build" / "cache")
    rclpy.init()
    try:
        node = CSpacePlannerNode()
        node.set_parameters([Parameter("cache_dir", value=str(tmp_path)), Parameter("build_map", value=False)])
        assert node.trigger_configure() == TransitionCallbackReturn.FAILURE  # no map there
        assert node.cmap is None and node.planner is None
        damaged = tmp_path / f"cspace_map_{good.key}.npz"
        damaged.write_bytes(b"not a map")
        assert node.trigger_configure() == TransitionCallbackReturn.FAILURE
        shutil.copyfile(REPO_ROOT / "build" / "cache" / f"cspace_map_{good.key}.npz", damaged)
        assert node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert node.cmap is not None and node.planner is not None
        assert node.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
        assert node.cmap is None and node.planner is None and node._path_pub is None
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
