"""Real objects (issue 12): the contact search and a whole plan on meshes of about 1000
triangles, made here with trimesh (no download): a bumpy 60 mm sphere (1280 triangles) and a
70 x 30 mm capsule lying on the table (1152), each placed as the object evaluation places
its meshes (on the default table, a 5 x 5 x 10 cm box beside it).  Each figure is the median over 3 fresh
loads of the scene (no cache carried from one to the next), against the issue's targets; then
the bumpy sphere with five other seeds of its noise, once each, since one mesh's plan time
depends on which candidate its walk reaches first.  Last, a scan-like mug (the evaluation's
80 mm mug cut into 8 mm triangles, its vertices moved 0.2 mm: 20 672 triangles): one nearest
point by the k-d tree against the dense search over every triangle, one inside test by the
crossings of a ray against the winding number, and its contacts and whole plan with and
without the tree's queries (TREE_TRIANGLES raised past the mesh).  Beside the bumpy sphere,
the contacts on the evaluation's everyday items of 600-1600 triangles (mugs, bowls, balls,
fruit, a salt shaker, a pitcher, a duck), placed as `make eval-everyday` places them."""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.common import Row
from bench.eval_objects import SCENE

ROOT = Path(__file__).resolve().parents[1]

OTHER_SEEDS = (1, 2, 3, 4, 5)  # bumpy spheres besides the table's (seed 12): how much one mesh's figure is luck


def _bumpy_sphere(seed: int):
    import trimesh

    rng = np.random.default_rng(seed)
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    sphere.vertices += rng.normal(scale=0.0005, size=sphere.vertices.shape)
    return sphere


def _scene_file(tmp: Path, name: str, mesh, k: int) -> Path:
    mesh.export(str(tmp / f"{name}.stl"))
    path = tmp / f"{name}.yaml"
    # Placed as the object evaluation places its meshes: on the table, a box beside it.
    path.write_text(SCENE.format(k=k, mesh=name, file=f"{name}.stl", scale=1.0, x=0.6, y=0.05,
                                 z=0.4 - float(mesh.bounds[0][2]) + 0.0005, yaw=0.3, bx=0.72, by=0.0, byaw=0.17))
    return path


def _meshes(tmp: Path) -> list[tuple[str, Path, int]]:
    import trimesh

    capsule = trimesh.creation.capsule(height=0.04, radius=0.015, count=[24, 24])
    capsule.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))  # lying down
    out = []
    for name, mesh in (("bumpy_sphere", _bumpy_sphere(12)), ("capsule", capsule)):
        out.append((name, _scene_file(tmp, name, mesh, len(out)), len(mesh.faces)))
    return out


def _contacts_then_plan(robot, cmap, path: Path, label: str) -> tuple[float, float, bool]:
    """(contacts s, whole plan s, planned) of one scene, each on a fresh load of it."""
    from grasp_nodes.core.pipeline import plan_grasp
    from grasp_nodes.core.stability import synthesize
    from grasp_nodes.core.world import load_scene

    scene = load_scene(path, robot.lower, robot.upper)
    t0 = time.perf_counter()
    found = synthesize(scene, "obj", robot.fingertip_radius)
    contacts = time.perf_counter() - t0
    scene = load_scene(path, robot.lower, robot.upper)
    t0 = time.perf_counter()
    result = plan_grasp(robot, scene, cmap, "obj")
    plan = time.perf_counter() - t0
    print(f"  {label}: contacts {contacts:.2f} s ({len(found.candidates)} candidates), plan {plan:.2f} s "
          f"({'plan' if result.ok else result.message[:60]})", file=sys.stderr, flush=True)
    return contacts, plan, bool(result.ok)


def run() -> list[Row]:
    from grasp_nodes.core.cspace.puma_map import load_or_build
    from grasp_nodes.core.robot import RobotModel

    robot = RobotModel.cached()
    cmap = load_or_build(robot, ROOT / "build" / "cache")
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for name, path, n_tri in _meshes(Path(d)):
            contacts, plans, ok = zip(*(_contacts_then_plan(robot, cmap, path, name) for _ in range(3)))
            rows.append(Row("12", f"{name} ({n_tri} triangles): contacts, median of 3 fresh loads", statistics.median(contacts),
                            "s", "target", 0.3, "< 0.3 s"))
            rows.append(Row("12", f"{name} ({n_tri} triangles): whole `grasp plan`, median of 3 ({sum(ok)} of 3 planned)",
                            statistics.median(plans), "s", "target", 2.0, "< 2 s"))
        # The same bumpy sphere with other noise: which candidate the walk reaches first, and so
        # the whole plan's time, moves with details of one mesh.
        contacts, plans, ok = zip(*(_contacts_then_plan(robot, cmap, _scene_file(Path(d), f"bumpy_{seed}", _bumpy_sphere(seed),
                                                                                  seed), f"bumpy sphere, seed {seed}")
                                    for seed in OTHER_SEEDS))
        seeds = f"{OTHER_SEEDS[0]}-{OTHER_SEEDS[-1]}"
        rows.append(Row("12", f"bumpy spheres of seeds {seeds} (1280 triangles each): contacts, median", statistics.median(contacts),
                        "s", "target", 0.3, "< 0.3 s"))
        rows.append(Row("12", f"bumpy spheres of seeds {seeds}: whole `grasp plan`, median ({sum(ok)} of {len(OTHER_SEEDS)} "
                        f"planned, worst {max(plans):.2f} s)", statistics.median(plans), "s", "target", 2.0, "< 2 s"))
        rows.extend(_everyday_rows(robot, Path(d)))
        rows.extend(_scan_rows(robot, cmap, Path(d)))
    return rows


EVERYDAY_TRIANGLES = (600, 1600)  # the everyday items of about the thousand triangles


def _everyday_rows(robot, tmp: Path) -> list[Row]:
    """Contacts (the walk's first request, one fresh load each) on the evaluation's everyday
    items of 600-1600 triangles, placed as `make eval-everyday` places them: the issue's
    target on the meshes users bring, beside the bumpy sphere's."""
    from bench.eval_objects import SEED, everyday_objects, everyday_scene
    from grasp_nodes.core.stability import synthesize
    from grasp_nodes.core.world import load_scene

    times, sizes = [], []
    for k, (name, make) in enumerate(everyday_objects().items()):
        mesh = make()
        if not EVERYDAY_TRIANGLES[0] <= len(mesh.faces) <= EVERYDAY_TRIANGLES[1]:
            continue
        scene = load_scene(everyday_scene(k, name, mesh, tmp / "everyday", SEED), robot.lower, robot.upper)
        t0 = time.perf_counter()
        found = synthesize(scene, "obj", robot.fingertip_radius)
        times.append(time.perf_counter() - t0)
        sizes.append(len(mesh.faces))
        print(f"  {name} ({len(mesh.faces)} triangles): contacts {times[-1]:.2f} s ({len(found.candidates)} candidates)",
              file=sys.stderr, flush=True)
    label = f"everyday items of {min(sizes)}-{max(sizes)} triangles ({len(times)}, placed as eval-everyday places them)"
    under = sum(t < 0.3 for t in times)
    return [Row("12", f"{label}: contacts, median ({under} of {len(times)} under 0.3 s)", statistics.median(times), "s",
                "target", 0.3, "< 0.3 s"),
            Row("12", f"{label}: contacts, worst", max(times), "s", "target", 0.3, "< 0.3 s")]


def _scan_rows(robot, cmap, tmp: Path) -> list[Row]:
    """The scan-like mug: nearest points and the whole plan, the k-d tree against the dense
    search over every triangle (TREE_TRIANGLES raised past the mesh)."""
    from bench.eval_objects import cup_mesh, scan_like
    from grasp_nodes.core import polyhedron
    from grasp_nodes.core.mesh_import import solid_from_mesh

    mesh = scan_like(cup_mesh(0.04, 0.095, handle=True), np.random.default_rng(20))
    solid, _ = solid_from_mesh(mesh.vertices, mesh.faces)
    n_tri = len(mesh.faces)
    rng = np.random.default_rng(1)
    points = mesh.vertices[rng.integers(0, len(mesh.vertices), 300)] + rng.normal(0, 0.005, (300, 3))
    every = np.arange(len(solid.triangles()))
    solid.closest_points(points[:1])  # the tree is made once per solid

    def per_point(fn) -> float:
        t0 = time.perf_counter()
        for p in points:
            fn(p[None])
        return (time.perf_counter() - t0) / len(points)

    near_tree = per_point(solid.closest_points)
    near_dense = per_point(lambda p: solid.closest_points(p, triangles=every))
    q_tree, d_tree = solid.closest_points(points)
    q_dense, d_dense = solid.closest_points(points, triangles=every)
    same = bool(np.array_equal(q_tree, q_dense) and np.array_equal(d_tree, d_dense))
    corners = solid.triangle_corners()
    inside_rays = per_point(solid.contains)
    inside_winding = per_point(lambda p: polyhedron.winding_numbers(corners, p) > 0.5)
    same_inside = bool(np.array_equal(solid.contains(points), polyhedron.winding_numbers(corners, points) > 0.5))
    path = _scene_file(tmp, "scan_mug", mesh, 9)
    contacts, plan, ok = _contacts_then_plan(robot, cmap, path, "scan-like mug")
    limit = polyhedron.TREE_TRIANGLES
    polyhedron.TREE_TRIANGLES = 10 ** 9  # every query over every triangle, as before the tree
    try:
        contacts_dense, plan_dense, ok_dense = _contacts_then_plan(robot, cmap, path, "scan-like mug, dense queries")
    finally:
        polyhedron.TREE_TRIANGLES = limit
    return [
        Row("12", f"scan-like mug ({n_tri} triangles): nearest surface point of one point (300 points; same answers: {same})",
            near_tree * 1e3, "ms", "dense test over every triangle", near_dense * 1e3, ""),
        Row("12", f"scan-like mug: inside test of one point, crossings of a ray (same answers: {same_inside})",
            inside_rays * 1e3, "ms", "winding number over every triangle", inside_winding * 1e3, ""),
        Row("12", "scan-like mug: contacts, once", contacts, "s", "the same with dense queries", contacts_dense, ""),
        Row("12", f"scan-like mug: whole `grasp plan`, once ({'planned' if ok else 'no plan'}; dense: "
            f"{'planned' if ok_dense else 'no plan'})", plan, "s", "the same with dense queries", plan_dense, ""),
    ]
