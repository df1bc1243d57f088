"""The Puma's configuration-space map (report 5.1, 5.2) and the verified arm path."""

from __future__ import annotations

import numpy as np
import pytest
import yourdfpy
from conftest import REPO
from independent import link_origins, links_inside_objects

from grasp_nodes.core.collision import CollisionChecker
from grasp_nodes.core.cspace.exact import PayloadChecker
from grasp_nodes.core.cspace.planner import piece_is_free, plan_arm_path
from grasp_nodes.core.cspace.puma_map import load_or_build
from grasp_nodes.core.errors import PathError
from grasp_nodes.core.geometry import rot_x, transform
from grasp_nodes.core.world import load_scene

CACHE = REPO / "build" / "cache"
WALL = REPO / "tests" / "scenes" / "wall.yaml"


@pytest.fixture(scope="session")
def cmap(robot):
    return load_or_build(robot, CACHE)


def test_map_shape_and_cache(robot, cmap, tmp_path):
    assert cmap.shape == (64, 32, 32)
    assert np.allclose(cmap.lo, robot.lower[:3]) and np.allclose(cmap.hi, robot.upper[:3])
    again = load_or_build(robot, CACHE)
    assert again.key == cmap.key and all(np.array_equal(a, b) for a, b in zip(again.indices, cmap.indices))
    # A damaged cache file is rebuilt, not trusted (small map to keep this quick).
    from grasp_nodes.core.cspace.puma_map import MapSpec

    small = MapSpec(cells=(8, 4, 4), voxels=16)
    m = load_or_build(robot, tmp_path, small, progress=lambda s: None)
    path = next(tmp_path.glob("cspace_map_*.npz"))
    path.write_bytes(b"garbage")
    m2 = load_or_build(robot, tmp_path, small, progress=lambda s: None)
    assert m2.key == m.key and all(np.array_equal(a, b) for a, b in zip(m2.indices, m.indices))


@pytest.mark.parametrize("scene_file", ["config/scenes/default.yaml", "tests/scenes/wall.yaml"])
def test_methods_agree_and_the_map_is_conservative(robot, cmap, scene_file):
    scene = load_scene(REPO / scene_file, robot.lower, robot.upper)
    occ = cmap.occupancy(scene)
    free1, free2 = cmap.free_method_1(occ), cmap.free_method_2(occ)
    assert np.array_equal(free1, free2)
    assert 0.3 < free1.mean() < 1.0
    exact = PayloadChecker(robot, scene)
    rng = np.random.default_rng(11)
    cells = np.argwhere(free1)
    for c in cells[rng.choice(len(cells), 2000)]:
        q3 = cmap.centre_of(c) + rng.uniform(-0.5, 0.5, 3) * cmap.cell_size  # anywhere in the cell
        assert not exact.in_collision(q3), (c, q3)


def test_wall_forces_a_detour_and_the_path_is_free(robot, cmap, rng):
    scene = load_scene(WALL, robot.lower, robot.upper)
    checker = CollisionChecker(robot, scene)
    q0 = robot.full_q(scene.start_arm)
    q1 = robot.full_q([1.0, 0.4, -2.6, 0, 0, 0])
    assert not piece_is_free(checker, q0, q1, 0.01)  # straight across hits the wall
    path = plan_arm_path(robot, scene, cmap, checker, q0, q1)
    assert np.allclose(path.q[0], q0) and np.allclose(path.q[-1], q1)
    assert np.all(path.q >= robot.lower - 1e-9) and np.all(path.q <= robot.upper + 1e-9)
    urdf = yourdfpy.URDF.load(str(robot.urdf_path))
    origins = np.array([link_origins(urdf, q) for q in path.q])
    assert np.linalg.norm(np.diff(origins, axis=0), axis=2).max() <= 0.01 + 1e-9  # 1 cm resolution
    for q in path.q[::4]:
        assert links_inside_objects(urdf, scene, q, rng) == []


def test_path_errors_say_which(robot, cmap, default_scene):
    checker = CollisionChecker(robot, default_scene)
    q0 = robot.full_q(default_scene.start_arm)
    into_table = robot.full_q(robot.arm_ik(transform(rot_x(np.pi), [0.6, -0.3, 0.375]))[0])
    with pytest.raises(PathError) as e:
        plan_arm_path(robot, default_scene, cmap, checker, q0, into_table)
    assert e.value.which == "goal" and "table" in e.value.message
    with pytest.raises(PathError) as e:
        plan_arm_path(robot, default_scene, cmap, checker, into_table, q0)
    assert e.value.which == "start"
    beyond = q0.copy()
    beyond[4] = 3.0
    with pytest.raises(PathError) as e:
        plan_arm_path(robot, default_scene, cmap, checker, q0, beyond)
    assert e.value.which == "unreachable"


def test_occupancy_of_a_non_convex_mesh_with_the_base_moved(robot, cmap, tmp_path):
    """Voxels (5.1) whose centre lies in a non-convex mesh grown by half a voxel diagonal,
    with the robot's base moved and turned: the voxel centres, put into the world by hand,
    against trimesh's inside test and its distance to every triangle."""
    import math

    import trimesh

    outline = [(0, 0), (0.12, 0), (0.12, 0.04), (0.04, 0.04), (0.04, 0.12), (0, 0.12)]  # an L, 12 cm
    ell = trimesh.creation.extrude_polygon(trimesh.path.polygons.Polygon(outline), 0.06)
    (tmp_path / "ell.stl").write_bytes(trimesh.exchange.stl.export_stl(ell))
    yaw, base = 0.4, np.array([0.1, -0.2, 0.05])
    (tmp_path / "s.yaml").write_text(f"""
name: moved
friction: 0.5
robot:
  base: {{xyz: [{base[0]}, {base[1]}, {base[2]}], rpy: [0, 0, {yaw}]}}
  start: [0, 1.5708, -1.5708, 0, 0, 0]
objects:
  - id: ell
    shape: mesh
    file: ell.stl
    pose: {{xyz: [0.55, 0.1, 0.3], rpy: [0, 0, 0.7]}}
""")
    scene = load_scene(tmp_path / "s.yaml", robot.lower, robot.upper)
    assert not scene.object("ell").solid.is_convex()
    occ = cmap.occupancy(scene)
    n = cmap.spec.voxels
    idx = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    centres_base = cmap.origin + (idx + 0.5) * cmap.voxel
    c, s = math.cos(yaw), math.sin(yaw)
    centres_world = centres_base @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T + base
    world_ell = ell.copy()
    world_ell.apply_transform(scene.object("ell").T_world_object)
    h = cmap.voxel * math.sqrt(3) / 2
    lo, hi = world_ell.bounds
    near = np.all((centres_world >= lo - h) & (centres_world <= hi + h), axis=1)
    assert not occ.ravel()[~near].any()
    pts = centres_world[near]
    tri = world_ell.triangles
    dist = np.array([np.linalg.norm(trimesh.triangles.closest_point(tri, np.repeat(p[None], len(tri), 0)) - p, axis=1).min()
                     for p in pts])
    truth = world_ell.contains(pts) | (dist <= h)
    assert truth.sum() >= 8
    assert np.array_equal(occ.ravel()[near], truth)


def test_a_goal_whose_own_cell_centre_is_blocked_is_joined_through_a_neighbour(robot, cmap, rng, tmp_path):
    """The exact join of a configuration to the grid's free space starts from its own cell's
    centre, and from the block of 27 cells about it when the piece to that centre collides.
    The case is an approach's start on the walk scenes (a 27 x 27 x 160 mm box standing
    behind others, seed 7): the hand 140 mm from the box and low over the table, the elbow
    at -3.36 rad.  By the exact checker the straight piece from it to its own cell's centre
    collides and no piece reaches a free cell within three cells (the first join), which is
    where the join gave up; now the path is found, joins the start to that goal exactly,
    stays within the joint limits, and no sampled point of any link lies inside an object
    along it (the test's own check)."""
    from bench.walk_scenes import write_scenes
    from grasp_nodes.core.cspace.planner import ArmPlanner, _join_directly

    ws = next(w for w in write_scenes(tmp_path, 7) if w.name == "tall_1")
    scene = load_scene(ws.path, robot.lower, robot.upper)
    checker = CollisionChecker(robot, scene)
    planner = ArmPlanner(robot, scene, cmap, checker)
    q_goal = np.array([0.9408, 0.50637, -3.364557, 1.686529, 1.604415, 1.289338, -1.058073, 0.047287, 0.644863,
                       1.058073, 0.047287, 0.644863, 0.0, -0.314913, 0.892742])
    own = cmap.cell_of(q_goal)
    assert not checker.in_collision(q_goal)
    assert not piece_is_free(checker, q_goal, np.r_[cmap.centre_of(own), q_goal[3:]], planner.config.resolution)
    assert _join_directly(planner.free, cmap, checker, [q_goal], planner.config.resolution) == [None]
    q_start = robot.full_q(scene.start_arm)
    path = planner.plan(q_start, q_goal)
    assert np.allclose(path.q[0], q_start, atol=1e-12) and np.allclose(path.q[-1], q_goal, atol=1e-12)
    assert np.all(path.q >= robot.lower - 1e-9) and np.all(path.q <= robot.upper + 1e-9)
    urdf = yourdfpy.URDF.load(str(robot.urdf_path))
    for q in path.q[::3]:
        assert links_inside_objects(urdf, scene, q, rng) == []
