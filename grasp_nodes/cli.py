"""The ``grasp`` command (layer: application).

Exit status: 0 on success, 1 when the job ran but found no answer, 2 on bad input
(one message on stderr naming what was wrong).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .core.errors import GraspError, InvalidRequestError
from .core.paths import DEFAULT_SCENE

EXIT_OK, EXIT_NO_PLAN, EXIT_BAD_INPUT = 0, 1, 2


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
    from .core.world import load_scene

    robot = RobotModel()
    return robot, load_scene(scene_path, robot.lower, robot.upper)


def cmd_plan(args) -> int:
    """Load and check the robot and the scene, and summarise them (planning arrives with later stages)."""
    from .core.collision import CollisionChecker
    from .core.selection import default_target

    robot, scene = _load(args.scene)
    target = args.object or default_target(robot, scene)
    if target not in scene.object_ids:
        raise InvalidRequestError(f"no object '{target}' in scene '{scene.name}' (objects: {', '.join(scene.object_ids)})")
    checker = CollisionChecker(robot, scene)
    q0 = robot.full_q(scene.start_arm)
    contacts = checker.contacts(q0)
    print(f"robot  {robot.urdf_path.name}: {len(robot.joint_names)} joints, {len(robot.link_names)} links, "
          f"fingertip radius {robot.fingertip_radius * 1000:.1f} mm")
    print(f"scene  '{scene.name}' ({scene.path}): friction {scene.friction:g}, {len(scene.objects)} objects")
    for o in scene.objects:
        c = o.solid.centroid()
        mark = "  <- target" if o.id == target else ""
        print(f"  {o.id:12s} {o.shape:10s} {len(o.solid.faces):3d} faces  {o.solid.volume() * 1e6:10.1f} cm^3  "
              f"at ({c[0]:+.3f}, {c[1]:+.3f}, {c[2]:+.3f}) m{mark}")
    T = scene.T_world_base @ robot.link_pose(q0, "palm")
    print(f"start  arm {np.round(scene.start_arm, 4).tolist()} rad, hand open; palm at "
          f"({T[0, 3]:+.3f}, {T[1, 3]:+.3f}, {T[2, 3]:+.3f}) m")
    if contacts:
        for c in contacts:
            print(f"  contact: {c.link} with {c.other}, depth {c.depth * 1000:.1f} mm", file=sys.stderr)
        raise InvalidRequestError(f"the start pose of scene '{scene.name}' is in collision ({len(contacts)} contacts)")
    print("start  collision-free")
    return EXIT_OK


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


def cmd_world(args) -> int:
    """Run the world_model node (serves /check_state) until Ctrl-C."""
    from .nodes import world_model

    _load(args.scene)  # refuse a bad scene with exit 2 before starting ROS
    world_model.main(args.scene)
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="grasp", description="Task-level grasp planning for a Puma 560 with a Salisbury hand.")
    sub = p.add_subparsers(dest="command", required=True)

    sp = sub.add_parser("plan", help="plan a grasp (now: load and check the scene and robot, print a summary)")
    sp.add_argument("--scene", default=str(DEFAULT_SCENE), help="scene YAML (default: %(default)s)")
    sp.add_argument("--object", help="target object id (default: the scene's first object small enough to grasp)")
    sp.set_defaults(func=cmd_plan)

    sc = sub.add_parser("check", help="check one configuration for limits and collisions")
    sc.add_argument("--scene", default=str(DEFAULT_SCENE))
    sc.add_argument("--q", required=True, help="q1,...,q6 (hand open) or all 15 joints, rad")
    sc.add_argument("--target", help="object whose fingertip contacts are allowed")
    sc.set_defaults(func=cmd_check)

    sv = sub.add_parser("scene", help="draw the scene and the robot to a PNG")
    sv.add_argument("--scene", default=str(DEFAULT_SCENE))
    sv.add_argument("--q", help="q1,...,q6 (hand open) or all 15 joints, rad (default: the start pose)")
    sv.add_argument("--png", required=True)
    sv.set_defaults(func=cmd_scene)

    sw = sub.add_parser("world", help="run the world_model node (/check_state, /robot_description)")
    sw.add_argument("--scene", default=str(DEFAULT_SCENE))
    sw.set_defaults(func=cmd_world)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if hasattr(args, "scene") and args.scene is not None:
        args.scene = str(Path(args.scene))
    try:
        return args.func(args)
    except GraspError as exc:
        print(f"grasp {args.command}: error: {exc.message}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
