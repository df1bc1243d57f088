"""The one table of result codes: the message and the core agree, every error has its code,
exit statuses follow from the code alone, and a bug in a callback is answered, not fatal."""

from __future__ import annotations

import pytest

from grasp_nodes.core import errors
from grasp_nodes.core.errors import ResultCode, exit_status


def _constants(cls) -> dict[str, int]:
    return {k: v for k, v in vars(cls).items() if k.isupper() and isinstance(v, int)}


def test_result_code_message_mirrors_the_core():
    from grasp_msgs.msg import ResultCode as Msg

    assert _constants(Msg) == _constants(ResultCode)
    assert len(set(_constants(ResultCode).values())) == len(_constants(ResultCode))  # no number twice


def test_every_error_class_has_its_own_code_and_exit_status():
    from grasp_nodes.core.cspace.puma_map import MapError
    from grasp_nodes.core.polyhedron import PolyhedronError

    assert errors.SceneError("f", "m").code == ResultCode.INVALID_SCENE
    assert errors.URDFError("m").code == ResultCode.INVALID_ROBOT
    assert errors.InvalidRequestError("m").code == ResultCode.INVALID_REQUEST
    assert PolyhedronError("m", "faces").code == ResultCode.INVALID_SCENE
    assert MapError("m").code == ResultCode.STAGE_UNAVAILABLE
    assert errors.StageTimeout("wrist", "m").code == ResultCode.TIMED_OUT
    assert errors.StageTimeout("wrist", "m", ResultCode.STAGE_UNAVAILABLE).code == ResultCode.STAGE_UNAVAILABLE
    # PathError no longer shares INVALID_SCENE's -2: each failure has its path code
    assert {w: errors.PathError(w, "m").code for w in ("start", "goal", "unreachable", "verification")} == {
        "start": -51, "goal": -52, "unreachable": -53, "verification": -54}
    assert errors.code_of(ZeroDivisionError("x")) == ResultCode.INTERNAL
    assert "ZeroDivisionError" in errors.message_of(ZeroDivisionError("x"))
    # exit 2 means bad input and only bad input
    assert [c for c in _constants(ResultCode).values() if exit_status(c) == 2] == [-2, -3, -4]
    assert exit_status(1) == 0 and exit_status(-8) == 130 and exit_status(-7) == 3 and exit_status(-99) == 3
    assert all(exit_status(c) == 1 for c in (-1, -6, -20, -31, -36, -44, -53))


def test_unknown_object_is_a_request_error(default_scene):
    with pytest.raises(errors.InvalidRequestError, match="no object 'nope'"):
        default_scene.object("nope")


def test_a_bug_in_a_callback_is_answered_and_the_node_keeps_serving(ros_env):
    """The guarded service callback of every node: an exception that is not a GraspError
    becomes INTERNAL with its type in the message; the next request is served."""
    import rclpy

    from grasp_nodes import interfaces as ifc
    from grasp_nodes.nodes.contact_synthesizer import ContactSynthesizerNode

    rclpy.init()
    try:
        node = ContactSynthesizerNode()
        Srv = ifc.interface_class(ifc.SYNTHESIZE_CONTACTS.type)
        calls = []

        def broken(request, response):
            calls.append(request.object_id)
            if len(calls) == 1:
                raise ZeroDivisionError("injected")
            node.on_synthesize(request, response)

        srv = node.serve(ifc.Service("/test/synthesize", ifc.SYNTHESIZE_CONTACTS.type), broken)
        bad = srv.callback(Srv.Request(object_id="block_a"), Srv.Response())
        assert bad.error_code == ResultCode.INTERNAL and "ZeroDivisionError: injected" in bad.message
        assert bad.planning_time > 0
        ok = srv.callback(Srv.Request(object_id="block_a"), Srv.Response())
        assert ok.error_code == ResultCode.SUCCESS and len(ok.candidates) > 0
        refused = srv.callback(Srv.Request(object_id="nope"), Srv.Response())
        assert refused.error_code == ResultCode.INVALID_REQUEST and "nope" in refused.message
        node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_grasp_call_without_a_graph_is_not_bad_input(ros_env):
    """No planner to talk to: exit 3 (could not be done), one message, never 2."""
    from conftest import grasp_cmd

    r = grasp_cmd("call", "--object", "block_a", "--wait", "1", env=ros_env, timeout=60)
    assert r.returncode == 3 and "is not available" in r.stderr and r.stderr.count("\n") == 1, r.stderr
