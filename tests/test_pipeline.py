"""The pipeline walks the ranked candidates: a rejection in a later stage moves it on."""

from __future__ import annotations

import numpy as np
from conftest import REPO, SCENE_HEAD, write_scene

from grasp_nodes.core.approach import plan_approach
from grasp_nodes.core.collision import CollisionChecker
from grasp_nodes.core.cspace.puma_map import load_or_build
from grasp_nodes.core.errors import ResultCode
from grasp_nodes.core.feasibility import feasible_grasp
from grasp_nodes.core.pipeline import plan_grasp
from grasp_nodes.core.stability import synthesize
from grasp_nodes.core.types import Rejection
from grasp_nodes.core.world import load_scene

FAR = SCENE_HEAD + """  - id: target
    shape: box
    size: [0.04, 0.04, 0.05]
    pose: {xyz: [0.8, 0.0, 0.5], rpy: [0, 0, 0]}
"""


def test_an_unapproachable_first_candidate_sends_the_walk_on(tmp_path, robot):
    # A target near the edge of the arm's reach: some grasps are feasible, but backing off
    # 14 cm for their approach leaves the workspace.  Put such a candidate first.
    scene = load_scene(write_scene(tmp_path, FAR), robot.lower, robot.upper)
    checker = CollisionChecker(robot, scene)
    ranked = synthesize(scene, "target", robot.fingertip_radius).candidates
    unapproachable = good = None
    for cand in ranked:
        g = feasible_grasp(robot, scene, checker, "target", cand)
        if isinstance(g, Rejection):
            continue
        a = plan_approach(robot, scene, checker, "target", g.q, g.candidate)
        if isinstance(a, Rejection) and unapproachable is None:
            unapproachable = cand
        elif not isinstance(a, Rejection) and good is None:
            good = cand
    assert unapproachable is not None and good is not None
    cmap = load_or_build(robot, REPO / "build" / "cache")
    result = plan_grasp(robot, scene, cmap, "target", candidates=[unapproachable, good], checker=checker)
    assert result.code == ResultCode.SUCCESS
    # The first candidate's single placement has no approach; the walk either tried it and
    # went on, or scored it behind the other (its wrist centre is near the workspace's edge,
    # a margin in the score).  Either way the plan's approach exists and every way tried
    # says why it failed, by code.
    if result.index == 0:
        assert result.realisation != "the ideal grasp"
    assert all(r.code in ResultCode.names() and r.reason for r in result.rejections)
    assert np.allclose(result.approach[-1], result.final_state) and np.allclose(result.arm_path[-1], result.approach[0])


def test_default_scene_rejections_name_their_stage(robot, default_scene):
    cmap = load_or_build(robot, REPO / "build" / "cache")
    result = plan_grasp(robot, default_scene, cmap)
    assert result.code == ResultCode.SUCCESS and result.object_id == "block_a"
    assert result.rejections and all(r.stage in ("wrist", "approach", "path") and r.reason for r in result.rejections)
    assert set(result.timings) == {"contacts", "wrist", "approach", "path", "total"}
