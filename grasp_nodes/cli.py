"""The ``grasp`` command (layer: application): parses arguments, calls the core or a
client, prints.  The graph and its supervisor are in :mod:`.graph`, the plan client in
:mod:`.client`, bags in :mod:`.bag`, messages in :mod:`.convert`.

Exit status (:func:`grasp_nodes.core.errors.exit_status`, from the result code): 0 on
success, 1 when the job ran but found no answer, 2 on bad input and only bad input (one
message on stderr naming what was wrong), 3 when it could not be done (the graph not up,
an internal error), 130 when cancelled.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from .core.errors import EXIT_CANCELED, EXIT_NO_PLAN, EXIT_OK, GraspError, InvalidRequestError, ResultCode, exit_status
from .core.files import DEFAULT_SCENE


def _parse_floats(text: str, what: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise InvalidRequestError(f"{what}: expected comma-separated numbers, got '{text}'") from None
    if not np.all(np.isfinite(values)):
        raise InvalidRequestError(f"{what}: values must be finite, got '{text}'")
    return values


def _load(scene_path: str):
    from .core.robot import RobotModel
    from .core.world import load_scene, scene_warnings

    robot = RobotModel.cached()
    scene = load_scene(scene_path, robot.lower, robot.upper)
    for warning in scene_warnings(scene):
        print(f"warning: {warning}", file=sys.stderr)
    return robot, scene


def cmd_plan(args) -> int:
    """Plan a grasp: contacts, wrist, approach, arm path; write the bag, JSON and picture."""
    from .bag import plan_bag_path, record_plan
    from .convert import plan_messages
    from .core.cspace.puma_map import load_or_build
    from .core.files import BAGS_DIR, REPO_ROOT
    from .core.pipeline import check_request, plan_grasp, result_to_json

    t0 = time.perf_counter()
    robot, scene = _load(args.scene)
    print(f"  scene '{scene.name}': {len(scene.objects)} objects loaded in {(time.perf_counter() - t0) * 1000:.0f} ms",
          file=sys.stderr)
    faces = _parse_faces(args.faces)
    target = check_request(robot, scene, args.object, faces)
    cmap = load_or_build(robot, REPO_ROOT / "build" / "cache")
    result = plan_grasp(robot, scene, cmap, target, faces, args.budget,
                        progress=lambda s: print(f"  {s}", file=sys.stderr))
    bag = record_plan(Path(args.bag) if args.bag else plan_bag_path(BAGS_DIR, scene.name, target),
                      plan_messages(robot, scene, result))
    c = result.candidate
    print(f"object   '{target}' in scene '{scene.name}'")
    if result.ok:
        print(f"faces    left {c.faces[0]}, right {c.faces[1]}, thumb {c.faces[2]} ({c.grasp_class}); smallest contact region "
              f"{c.smallest_region * 1000:.1f} mm")
        print(f"path     {len(result.arm_path)} arm-path points, {len(result.approach)} approach points")
    else:
        print(f"no plan  ({result.stage}): {result.message}")
    if result.ok:
        print(f"held    candidate {result.index} ({result.realisation})")
    left = {r.candidate for r in result.rejections if r.code == ResultCode.HELD_LIKE_FAILED}
    alike = len(left - {r.candidate for r in result.rejections if r.code != ResultCode.HELD_LIKE_FAILED})
    print(f"rejected {len(result.rejections)} ways to hold {len({r.candidate for r in result.rejections if r.candidate >= 0})} "
          f"candidates on the way ({result.tried} reached the wrist stage"
          + (f"; {alike} candidates left untried as held like ones that kept failing" if alike else "") + ")")
    print("times    " + ", ".join(f"{k} {v * 1000:.0f} ms" for k, v in result.timings.items()))
    print(f"bag      {bag}")
    if args.json:
        _write_json(args.json, result_to_json(robot, scene.friction, result))
        print(f"json     {args.json}")
    if args.png:
        from .viz.plan_plot import draw_plan

        print(f"picture  {draw_plan(robot, scene, result, args.png)}")
    return EXIT_OK if result.ok else EXIT_NO_PLAN


def cmd_check(args) -> int:
    """Check one configuration against the scene: limits and contacts."""
    from .core.collision import CollisionChecker

    robot, scene = _load(args.scene)
    q = _parse_floats(args.q, "--q")
    if len(q) == 6:
        q = robot.full_q(q)
    if len(q) != 15:
        raise InvalidRequestError(f"--q: give 6 arm joints or all 15 joints, got {len(q)} values")
    if args.target and args.target not in scene.object_ids:
        raise InvalidRequestError(f"--target: no object '{args.target}' in scene '{scene.name}'")
    checker = CollisionChecker(robot, scene)
    within = robot.within_limits(q)
    contacts = checker.contacts(q, target=args.target)
    for c in contacts:
        print(f"{c.link:18s} {'self ' if c.self_collision else ''}{c.other:14s} depth {c.depth * 1000:7.2f} mm  "
              f"at ({c.point[0]:+.3f}, {c.point[1]:+.3f}, {c.point[2]:+.3f})")
    print(f"within limits: {within}; contacts: {len(contacts)}")
    return EXIT_OK if within and not contacts else EXIT_NO_PLAN


def cmd_scene(args) -> int:
    """Draw the scene and the robot (at the start pose, or --q) to a PNG."""
    from .core.selection import default_target
    from .viz.scene_plot import draw_scene

    robot, scene = _load(args.scene)
    q = robot.full_q(scene.start_arm)
    if args.q:
        q = _parse_floats(args.q, "--q")
        q = robot.full_q(q) if len(q) == 6 else q
        if len(q) != 15:
            raise InvalidRequestError(f"--q: give 6 arm joints or all 15 joints, got {len(q)} values")
    out = draw_scene(robot, scene, q, args.png, target=default_target(robot, scene))
    print(f"wrote {out}")
    return EXIT_OK


def _parse_faces(text: str | None):
    if text is None:
        return None
    try:
        faces = [int(v) for v in text.split(",")]
    except ValueError:
        raise InvalidRequestError(f"--faces: expected three integers L,R,T, got '{text}'") from None
    if len(faces) != 3:
        raise InvalidRequestError(f"--faces: expected three face indices L,R,T, got {len(faces)}")
    return faces


def _write_json(path: str, data: dict) -> None:
    import json

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(out)  # never a half-written file under the final name


def cmd_contacts(args) -> int:
    """Rank stable fingertip contacts on an object (report chapter 2)."""
    from .core.selection import default_target
    from .core.stability import synthesize
    from .core.stability.summary import format_patches, format_table, result_to_dict

    robot, scene = _load(args.scene)
    target = args.object or default_target(robot, scene)
    print(f"  contacts: ranking fingertip contacts on '{target}' ({len(scene.object(target).solid.faces)} faces) ...",
          file=sys.stderr)
    result = synthesize(scene, target, robot.fingertip_radius, _parse_faces(args.faces))
    print(f"object '{target}' in scene '{scene.name}', friction {scene.friction:g}, fingertip radius "
          f"{robot.fingertip_radius * 1000:.1f} mm")
    report = scene.object(target).mesh_report
    if report is not None:
        print(f"mesh '{scene.object(target).source}': {report.summary()}")
    print(format_patches(result, every=True if args.all_patches else None))
    print(f"{result.mappings_considered} finger-to-face mappings; weeded: "
          + (", ".join(f"{v} {k}" for k, v in result.weeded.items() if v) or "none")
          + f"; dropped by the equilibrium certificate: {result.dropped_by_certificate}; {result.seconds * 1000:.1f} ms"
          + (f" ({result.reached_ahead} reachable parts worked out ahead on another core)" if result.reached_ahead else ""))
    if result.candidates:
        print(format_table(result))
        gains = [(c.exact_smallest, c.approx_smallest) for c in result.candidates if c.exact_smallest is not None]
        if gains:
            ex, ap = sum(g[0] for g in gains) / len(gains), sum(g[1] for g in gains) / len(gains)
            print(f"exact focus vs the report's approximation (finite-focus candidates): smallest region "
                  f"{ex * 1000:.1f} mm vs {ap * 1000:.1f} mm on average")
    else:
        print(f"no candidate: {result.reason}")
    if args.json:
        _write_json(args.json, result_to_dict(result, scene.name, scene.friction, robot.fingertip_radius,
                                              every=True if args.all_patches else None))
        print(f"wrote {args.json}")
    if args.png and result.candidates:
        from .viz.contacts_plot import draw_candidate

        best = result.candidates[0]
        others = [o.solid for o in scene.objects if o.id != target]
        draw_candidate(scene.object(target).solid, best, scene.friction, args.png,
                       f"'{target}': best of {len(result.candidates)} candidates, patches {best.faces}", others,
                       exposures=result.exposures, sealed=result.sealed)
        print(f"wrote {args.png}")
    return EXIT_OK if result.candidates else EXIT_NO_PLAN


def cmd_wrist(args) -> int:
    """Contacts, then a feasible wrist and hand configuration (report chapter 3)."""
    from .core.feasibility import wrist_stage
    from .core.feasibility.summary import wrist_to_dict
    from .core.selection import default_target
    from .core.stability import synthesize

    robot, scene = _load(args.scene)
    target = args.object or default_target(robot, scene)
    contacts = synthesize(scene, target, robot.fingertip_radius, _parse_faces(args.faces))
    if not contacts.candidates:
        print(f"no contact candidate: {contacts.reason}")
        return EXIT_NO_PLAN
    result = wrist_stage(robot, scene, target, contacts.candidates)
    for rej in result.rejections:
        print(f"candidate {rej.candidate:2d} ({rej.realisation}) rejected [{rej.code_name}]: {rej.reason}")
    g = result.grasp
    if g is not None:
        print(f"candidate {result.index} feasible ({result.realisation}): {g.iterations} push-out iterations, {g.adjusted} grasp-plane "
              f"adjustments, fingertip error {g.tip_error * 1000:.3f} mm, {result.seconds * 1000:.0f} ms")
        print("q = " + ", ".join(f"{v:.4f}" for v in g.q))
        for k, h in enumerate(h for p in g.pushes for h in p.history):
            print(f"  iteration {k:2d}: arm {h.arm_contacts:2d}  " + "  ".join(f"{f} {n:2d}" for f, n in h.finger_contacts.items())
                  + f"  tip error {h.tip_error * 1000:6.3f} mm  wrist ({h.wrist_position[0]:+.3f}, {h.wrist_position[1]:+.3f}, "
                  f"{h.wrist_position[2]:+.3f})")
    else:
        print(f"no feasible grasp among {len(contacts.candidates)} candidates ({result.seconds * 1000:.0f} ms)")
    if args.json:
        _write_json(args.json, wrist_to_dict(robot, scene.name, target, result))
        print(f"wrote {args.json}")
    if args.png and g is not None:
        from .viz.wrist_plot import draw_wrist

        draw_wrist(robot, scene, target, g, args.png)
        print(f"wrote {args.png}")
    return EXIT_OK if g is not None else EXIT_NO_PLAN


def cmd_cspace_demo(args) -> int:
    """The two-dimensional example of fig. 5.4: map, both C-space methods, seeded search, picture."""
    from .core.cspace.planar_demo import run_demo
    from .viz.cspace_plot import draw_demo

    r = run_demo()
    if r.seeded.path is None:
        print("no path between the start and goal configurations")
        return EXIT_NO_PLAN
    print(f"free configuration cells: {int(r.free.sum())} of {r.free.size}; seeds: {len(r.seeded.seeds)}; "
          f"path through {len(r.seeded.seed_path)} seeds, {len(r.seeded.path)} cells")
    print(f"parallel steps: seeded {r.seeded.steps}, plain wavefront {r.wavefront_steps} "
          f"(speed-up {r.wavefront_steps / max(1, r.seeded.steps):.1f}x)")
    if args.png:
        print(f"wrote {draw_demo(r, args.png)}")
    return EXIT_OK


def cmd_path(args) -> int:
    """A verified arm path from the scene's start pose to a goal (report chapter 5)."""
    from .core.collision import CollisionChecker
    from .core.cspace.planner import plan_arm_path
    from .core.cspace.puma_map import load_or_build
    from .core.errors import PathError
    from .core.files import REPO_ROOT

    robot, scene = _load(args.scene)
    goal = _parse_floats(args.goal, "--goal")
    if len(goal) not in (6, 15):
        raise InvalidRequestError(f"--goal: give 6 arm joints or all 15 joints, got {len(goal)} values")
    q_goal = robot.full_q(goal) if len(goal) == 6 else goal
    q_start = robot.full_q(scene.start_arm)
    cmap = load_or_build(robot, REPO_ROOT / "build" / "cache")
    checker = CollisionChecker(robot, scene)
    free = cmap.free_method_1(cmap.occupancy(scene))
    try:
        path = plan_arm_path(robot, scene, cmap, checker, q_start, q_goal, free=free, compare_wavefront=True)
    except PathError as exc:
        print(f"no path ({exc.which}): {exc.message}")
        if exc.which in ("start", "goal"):
            raise InvalidRequestError(exc.message) from None
        return EXIT_NO_PLAN
    t = path.timings
    print(f"path of {len(path.q)} points through {len(path.cells)} grid cells; {path.free_fraction:.0%} of C-space free")
    print(f"parallel steps: seeded {path.seeded_steps}, plain wavefront {path.wavefront_steps}")
    print("times (ms): " + ", ".join(f"{k} {v * 1000:.1f}" for k, v in t.items()))
    if args.json:
        _write_json(args.json, {"scene": scene.name, "joint_names": robot.joint_names,
                                "path": np.round(path.q, 9).tolist(), "cells": [list(c) for c in path.cells],
                                "timings": t})
        print(f"wrote {args.json}")
    if args.png:
        from .viz.path_plot import draw_path

        print(f"wrote {draw_path(robot, scene, cmap, free, path, args.png)}")
    return EXIT_OK


def cmd_approach(args) -> int:
    """Contacts, a feasible grasp, then the approach into it (report chapter 4)."""
    from .core.approach import plan_approach
    from .core.approach.direction import DirectionSearch, wrist_frame
    from .core.collision import CollisionChecker
    from .core.feasibility import wrist_stage
    from .core.selection import default_target
    from .core.stability import synthesize
    from .core.types import Rejection

    robot, scene = _load(args.scene)
    target = args.object or default_target(robot, scene)
    contacts = synthesize(scene, target, robot.fingertip_radius, _parse_faces(args.faces))
    checker = CollisionChecker(robot, scene)
    wrist = wrist_stage(robot, scene, target, contacts.candidates, checker=checker)
    if wrist.grasp is None:
        print("no feasible grasp: " + "; ".join(r.reason for r in wrist.rejections[-3:]))
        return EXIT_NO_PLAN
    ap = plan_approach(robot, scene, checker, target, wrist.grasp.q, wrist.grasp.candidate)
    if isinstance(ap, Rejection):
        print(f"no approach [{ap.code_name}]: {ap.reason}")
        return EXIT_NO_PLAN
    print(f"approach direction theta {np.degrees(ap.theta):.0f} deg, phi {np.degrees(ap.phi):.0f} deg"
          + (" (origin moved out of a grown object)" if ap.moved_origin else ""))
    print(f"{len(ap.q)} points checked at 5 mm; push-out iterations {int(ap.pushes.sum())}; largest finger opening "
          f"{ap.opening.max() * 1000:.1f} mm")
    if args.json:
        _write_json(args.json, {"scene": scene.name, "object": target, "joint_names": robot.joint_names,
                                "approach": np.round(ap.q, 9).tolist(), "theta": ap.theta, "phi": ap.phi,
                                "direction": np.round(ap.direction, 9).tolist()})
        print(f"wrote {args.json}")
    if args.png:
        from .viz.approach_plot import draw_approach

        search = DirectionSearch(scene, wrist_frame(robot, scene.T_world_base, wrist.grasp.q))
        print(f"wrote {draw_approach(robot, scene, target, ap, search.clear_map(10.0), args.png)}")
    return EXIT_OK


def cmd_serve(args) -> int:
    """Start the graph, each node its own process (or all in one), until Ctrl-C."""
    from . import graph

    _load(args.scene)  # refuse a bad scene with exit 2 before starting anything
    if args.single_process:
        graph.serve_single_process(args.scene, args.bag_dir)
    else:
        graph.serve(args.scene, args.bag_dir)
    return EXIT_OK


def cmd_call(args) -> int:
    """Plan through a running graph: the /plan_grasp action with a progress line (Ctrl-C
    cancels the goal), or with --service the plain service; print the answer, write JSON
    and copy the bag."""
    import shutil

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from . import interfaces as ifc
    from .client import GraspClient, Interrupted, ProgressLine

    request = dict(object_id=args.object or "", faces=_parse_faces(args.faces) or [], budget=float(args.budget),
                   bag_name=args.bag_name or "")
    what = ifc.PLAN_GRASP.name + (" service" if args.service else " action")
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)  # Ctrl-C is ours: it cancels the goal
    try:
        client = GraspClient(rclpy.create_node("grasp_call"))
        if not client.wait_until_ready(args.wait, service=args.service):
            print(f"grasp call: error: {what} is not available (is `grasp serve` running?)", file=sys.stderr)
            return exit_status(ResultCode.STAGE_UNAVAILABLE)
        try:
            if args.service:
                ans = client.plan_by_service(**request)
            else:
                ans = client.plan(**request, progress=ProgressLine(), cancel_on_sigint=True)
        except Interrupted as exc:
            if exc.confirmed and exc.answer is not None:
                print(f"cancelled: {exc.answer.message}", file=sys.stderr)
            else:
                print("cancel sent; the planner did not confirm within 10 s", file=sys.stderr)
            return EXIT_CANCELED
        except (TimeoutError, RuntimeError) as exc:
            print(f"grasp call: error: {exc}", file=sys.stderr)
            return EXIT_NO_PLAN
        refused = exit_status(ans.error_code) == exit_status(ResultCode.INVALID_REQUEST)
        got = client.latched_result(ans) if not refused else None
    finally:
        rclpy.try_shutdown()
    print(f"code {ans.error_code}: {ans.message}" + (f" (stage {ans.stage})" if ans.stage else ""))
    print("times " + ", ".join(f"{n} {t * 1000:.0f} ms" for n, t in zip(ans.stage_names, ans.stage_times)))
    print(f"bag  {ans.bag_path}")
    if args.bag and ans.bag_path:
        shutil.copyfile(ans.bag_path, args.bag)
        print(f"copied to {args.bag}")
    if args.json and not refused:  # a refused request has no plan to write, as `grasp plan`
        if got is None:
            print("grasp call: error: /grasp/result was not received; no JSON written", file=sys.stderr)
            return EXIT_NO_PLAN
        from .convert import result_from_answer
        from .core.pipeline import result_to_json
        from .core.robot import RobotModel

        _write_json(args.json, result_to_json(RobotModel.cached(), got.friction, result_from_answer(ans, got)))
        print(f"json {args.json}")
    return exit_status(ans.error_code)


def cmd_batch(args) -> int:
    """Plan every row of a manifest (or a folder of scenes) on Ray; JSON, bags and a summary in --out."""
    from .batch import batch_exit_status, read_manifest, run_batch

    if args.workers is not None and args.workers < 1:
        raise InvalidRequestError(f"--workers must be at least 1, got {args.workers}")
    if args.retries < 0:
        raise InvalidRequestError(f"--retries must not be negative, got {args.retries}")
    rows = read_manifest(args.manifest, default_budget=args.budget)  # refused whole before anything starts
    counts = run_batch(rows, args.out, workers=args.workers, retries=args.retries, address=args.address)
    print(f"{len(rows)} rows: {counts['plan']} planned, {counts['no plan']} no plan, {counts['error']} errors, "
          f"{counts['skipped']} skipped (already in the summary)" + ("; interrupted" if counts["interrupted"] else ""))
    print(f"summary  {Path(args.out) / 'summary.jsonl'}")
    return batch_exit_status(counts)


def cmd_bag_info(args) -> int:
    """`ros2 bag info` for our bags, with the plan's result."""
    from .replay import bag_info, format_bag_info

    path = Path(args.bag)
    if not path.is_file():
        raise InvalidRequestError(f"no bag file {path}")
    try:
        print(format_bag_info(bag_info(path)))
    except ValueError as exc:
        raise InvalidRequestError(str(exc)) from exc
    return EXIT_OK


def cmd_param(args) -> int:
    """`ros2 param list|get|set|describe` for a running node of the graph."""
    import rclpy

    from .param_client import ParamClient, ParamError, describe_text

    if args.action in ("get", "set") and not args.name:
        raise InvalidRequestError(f"grasp param {args.action} needs a parameter name")
    if args.action == "set" and args.value is None:
        raise InvalidRequestError("grasp param set needs a value")
    rclpy.init()
    try:
        pc = ParamClient(rclpy.create_node("grasp_param"), args.node, timeout=args.wait)
        if args.action == "list":
            print("\n".join(pc.names()))
        elif args.action == "get":
            print(pc.get(args.name))
        elif args.action == "describe":
            names = [args.name] if args.name else pc.names()
            print("\n".join(describe_text(d) for d in pc.describe(names)))
        else:
            print(f"{args.name} = {pc.set(args.name, args.value)}")
    except ParamError as exc:
        raise InvalidRequestError(str(exc)) from None
    finally:
        rclpy.try_shutdown()
    return EXIT_OK


def cmd_replay(args) -> int:
    """Publish a bag's messages with their recorded QoS and timing."""
    import rclpy

    from .replay import replay

    if not Path(args.bag).is_file():
        raise InvalidRequestError(f"bag {args.bag}: file not found")
    rclpy.init()
    try:
        node = rclpy.create_node("grasp_replay")
        n = replay(node, args.bag, args.rate, args.hold, spin=lambda t: rclpy.spin_once(node, timeout_sec=t))
        print(f"replayed {n} messages from {args.bag}")
    finally:
        rclpy.try_shutdown()
    return EXIT_OK


def cmd_execute(args) -> int:
    """Wait for a plan on its topics, step through it publishing /joint_states, check every step."""
    import time as _time

    import rclpy

    from .nodes.executor import ExecutorNode

    _load(args.scene)
    rclpy.init()
    try:
        node = ExecutorNode(args.scene, args.rate)
        end = _time.monotonic() + args.timeout
        while not node.ready() and _time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
        if not node.ready():
            print(f"grasp execute: error: no plan on /grasp/arm_path, /grasp/approach, /grasp/result within {args.timeout:g} s",
                  file=sys.stderr)
            return EXIT_NO_PLAN
        ok, message = node.execute()
    finally:
        rclpy.try_shutdown()
    print(("success: " if ok else "failure: ") + message)
    return EXIT_OK if ok else EXIT_NO_PLAN


def cmd_render(args) -> int:
    """Draw a recorded plan (scene, start, grasp, contacts, palm path) from its bag."""
    from .convert import plan_from_bag
    from .replay import read_bag
    from .viz.plan_plot import draw_plan

    if not Path(args.bag).is_file():
        raise InvalidRequestError(f"bag {args.bag}: file not found")
    robot, scene = _load(args.scene)
    result = plan_from_bag({t.name: m for t, _s, m in read_bag(args.bag)})
    if result is None:
        raise InvalidRequestError(f"bag {args.bag}: no /grasp/result message")
    print(f"wrote {draw_plan(robot, scene, result, args.png)}")
    return EXIT_OK


def cmd_node(args) -> int:
    """Run one node of the graph in this process until Ctrl-C."""
    import importlib

    from .graph import node_entry

    _load(args.scene)  # refuse a bad scene with exit 2 before starting ROS
    from .nodes import common

    entry = node_entry(args.name)
    params = args.params
    if params is None:
        params = str(entry.params_file) if entry.params_file.is_file() else None
    if params is not None:
        if not Path(params).is_file():
            raise InvalidRequestError(f"--params: {params} not found")
        common.ROS_ARGS[:] = ["--ros-args", "--params-file", params]
    if args.bag_dir:
        if not entry.records_bags:
            raise InvalidRequestError("--bag-dir: only grasp_planner records bags")
        common.ROS_ARGS[:] = (common.ROS_ARGS or ["--ros-args"]) + ["-p", f"bag_dir:={Path(args.bag_dir).resolve()}"]
    importlib.import_module(f".nodes.{args.name}", __package__).main(args.scene)
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    from .graph import NODE_NAMES

    p = argparse.ArgumentParser(prog="grasp", description="Task-level grasp planning for a Puma 560 with a Salisbury hand.")
    sub = p.add_subparsers(dest="command", required=True)

    plan_cmd = sub.add_parser("plan", help="plan a grasp: contacts, wrist, approach, arm path; bag, JSON, picture")
    plan_cmd.add_argument("--scene", default=str(DEFAULT_SCENE), help="scene YAML (default: %(default)s)")
    plan_cmd.add_argument("--object", help="target object id (default: the scene's first object small enough to grasp)")
    plan_cmd.add_argument("--faces", help="face indices for left,right,thumb (default: enumerate every mapping)")
    plan_cmd.add_argument("--budget", type=float, default=30.0, help="time budget, s (default: %(default)s)")
    plan_cmd.add_argument("--bag", help="where to record the plan (default: bags/<scene>_<object>_<time>.mcap)")
    plan_cmd.add_argument("--json", help="write the plan as JSON")
    plan_cmd.add_argument("--png", help="draw the plan")
    plan_cmd.set_defaults(func=cmd_plan)

    check_cmd = sub.add_parser("check", help="check one configuration for limits and collisions")
    check_cmd.add_argument("--scene", default=str(DEFAULT_SCENE))
    check_cmd.add_argument("--q", required=True, help="q1,...,q6 (hand open) or all 15 joints, rad")
    check_cmd.add_argument("--target", help="object whose fingertip contacts are allowed")
    check_cmd.set_defaults(func=cmd_check)

    scene_cmd = sub.add_parser("scene", help="draw the scene and the robot to a PNG")
    scene_cmd.add_argument("--scene", default=str(DEFAULT_SCENE))
    scene_cmd.add_argument("--q", help="q1,...,q6 (hand open) or all 15 joints, rad (default: the start pose)")
    scene_cmd.add_argument("--png", required=True)
    scene_cmd.set_defaults(func=cmd_scene)

    def target_job(name: str, help_text: str, json_help: str, png_help: str, func) -> None:
        job = sub.add_parser(name, help=help_text)
        job.add_argument("--scene", default=str(DEFAULT_SCENE))
        job.add_argument("--object", help="target object id (default: the scene's default target)")
        job.add_argument("--faces", help="face indices for left,right,thumb (default: enumerate every mapping)")
        job.add_argument("--json", help=json_help)
        job.add_argument("--png", help=png_help)
        job.set_defaults(func=func)

    target_job("contacts", "rank stable fingertip contacts on an object (report ch. 2)",
               "write the ranked candidates as JSON", "draw the best candidate", cmd_contacts)
    sub.choices["contacts"].add_argument(
        "--all-patches", action="store_true",
        help="work out every patch's reachable part for the listing and the JSON (default: on a mesh of more than "
             "500 patches, only those the search reached)")
    target_job("approach", "contacts, a feasible grasp and the approach into it (report ch. 4)",
               "write the approach as JSON", "draw the hand frames, the clear-distance map and the plots", cmd_approach)
    target_job("wrist", "a feasible wrist and hand configuration for the best contacts (report ch. 3)",
               "write the result as JSON", "draw the start and final configurations and the wrist by iteration", cmd_wrist)

    path_cmd = sub.add_parser("path", help="an arm path from the scene's start pose to a goal (report ch. 5)")
    path_cmd.add_argument("--scene", default=str(DEFAULT_SCENE))
    path_cmd.add_argument("--goal", required=True, help="q1,...,q6 (hand open) or all 15 joints, rad")
    path_cmd.add_argument("--json", help="write the path as JSON")
    path_cmd.add_argument("--png", help="draw C-space slices with the path and the arm along it")
    path_cmd.set_defaults(func=cmd_path)

    demo_cmd = sub.add_parser("cspace-demo", help="the two-link example of fig. 5.4 (report ch. 5)")
    demo_cmd.add_argument("--png", help="draw the six panes of fig. 5.4")
    demo_cmd.set_defaults(func=cmd_cspace_demo)

    serve_cmd = sub.add_parser("serve", help="start the graph: every stage node and grasp_planner, until Ctrl-C")
    serve_cmd.add_argument("--scene", default=str(DEFAULT_SCENE))
    serve_cmd.add_argument("--single-process", action="store_true", help="all nodes in one process and executor")
    serve_cmd.add_argument("--bag-dir", help="where grasp_planner records plans (default: bags/)")
    serve_cmd.set_defaults(func=cmd_serve)

    call_cmd = sub.add_parser("call", help="plan through a running graph: the /plan_grasp action (Ctrl-C cancels)")
    call_cmd.add_argument("--object", help="target object id (default: the scene's default target)")
    call_cmd.add_argument("--faces", help="face indices for left,right,thumb")
    call_cmd.add_argument("--budget", type=float, default=30.0, help="time budget, s (default: %(default)s)")
    call_cmd.add_argument("--wait", type=float, default=30.0, help="how long to wait for the service, s")
    call_cmd.add_argument("--bag", help="copy the recorded bag here")
    call_cmd.add_argument("--bag-name", help="file name (*.mcap) for the bag in the planner's bag folder")
    call_cmd.add_argument("--json", help="write the plan as JSON (the `grasp plan` contract)")
    call_cmd.add_argument("--service", action="store_true", help="call the /plan_grasp service instead (no progress, no cancel)")
    call_cmd.set_defaults(func=cmd_call)

    batch_cmd = sub.add_parser("batch", help="plan every row of a manifest (or every graspable object of a folder of "
                                             "scenes) on Ray: JSON, bags and summary.jsonl in --out")
    batch_cmd.add_argument("manifest", help="rows as JSON lines (*.jsonl) or a YAML list, or a folder of scene YAMLs")
    batch_cmd.add_argument("--out", required=True, help="folder for rows/<key>.json, rows/<key>.mcap and summary.jsonl")
    batch_cmd.add_argument("--address", help="a running Ray cluster: auto, host:port or ray://host:port "
                                             "(default: a local Ray instance, one worker per core)")
    batch_cmd.add_argument("--workers", type=int, help="workers (default: one per core of this machine)")
    batch_cmd.add_argument("--retries", type=int, default=2, help="retries of a row whose worker dies or that raises")
    batch_cmd.add_argument("--budget", type=float, default=30.0, help="time budget of a row that gives none, s")
    batch_cmd.set_defaults(func=cmd_batch)

    bag_cmd = sub.add_parser("bag", help="bag tools: `grasp bag info BAG` (as ros2 bag info, with the plan's result)")
    bag_sub_cmd = bag_cmd.add_subparsers(dest="bag_command", required=True)
    bag_info_cmd = bag_sub_cmd.add_parser("info", help="duration, start and end, each topic's type, count and QoS, the plan's result")
    bag_info_cmd.add_argument("bag")
    bag_info_cmd.set_defaults(func=cmd_bag_info)

    param_cmd = sub.add_parser("param", help="a running node's parameters: list | get NAME | set NAME VALUE | describe [NAME]")
    param_cmd.add_argument("action", choices=("list", "get", "set", "describe"))
    param_cmd.add_argument("node", help="node name, e.g. grasp_planner")
    param_cmd.add_argument("name", nargs="?")
    param_cmd.add_argument("value", nargs="?")
    param_cmd.add_argument("--wait", type=float, default=10.0, help="how long to wait for the node, s")
    param_cmd.set_defaults(func=cmd_param)

    replay_cmd = sub.add_parser("replay", help="publish a bag's messages with their recorded QoS and timing")
    replay_cmd.add_argument("bag")
    replay_cmd.add_argument("--rate", type=float, default=1.0, help="playback speed factor")
    replay_cmd.add_argument("--hold", type=float, default=3.0, help="keep the latched topics up this long after, s")
    replay_cmd.set_defaults(func=cmd_replay)

    execute_cmd = sub.add_parser("execute", help="follow the plan on /grasp/* publishing /joint_states, checking every step")
    execute_cmd.add_argument("--scene", default=str(DEFAULT_SCENE))
    execute_cmd.add_argument("--rate", type=float, default=200.0, help="steps per second")
    execute_cmd.add_argument("--timeout", type=float, default=30.0, help="how long to wait for a plan, s")
    execute_cmd.set_defaults(func=cmd_execute)

    render_cmd = sub.add_parser("render", help="draw a recorded plan from its bag")
    render_cmd.add_argument("bag")
    render_cmd.add_argument("--scene", default=str(DEFAULT_SCENE))
    render_cmd.add_argument("--png", required=True)
    render_cmd.set_defaults(func=cmd_render)

    node_cmd = sub.add_parser("node", help="run one node of the graph: " + ", ".join(NODE_NAMES))
    node_cmd.add_argument("name", choices=NODE_NAMES)
    node_cmd.add_argument("--scene", default=str(DEFAULT_SCENE))
    node_cmd.add_argument("--params", help="ROS 2 parameter file (default: config/nodes/NAME.yaml)")
    node_cmd.add_argument("--bag-dir", help="grasp_planner: where plans are recorded (default: bags/)")
    node_cmd.set_defaults(func=cmd_node)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if hasattr(args, "scene") and args.scene is not None:
        args.scene = str(Path(args.scene))
    try:
        return args.func(args)
    except GraspError as exc:
        print(f"grasp {args.command}: error: {exc.message}", file=sys.stderr)
        return exit_status(exc.code)
    except KeyboardInterrupt:
        return EXIT_CANCELED


if __name__ == "__main__":
    sys.exit(main())
