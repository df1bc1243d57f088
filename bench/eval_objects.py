"""``python -m bench.eval_objects``: plan grasps on real meshes and check every plan independently.

The object set is fixed and seeded: meshes from ``pybullet_data`` (shipped inside the
``pybullet`` wheel on PyPI; the wheel is downloaded once and the meshes extracted into
``build/cache/pybullet_data``, nothing is committed and pybullet is never imported).
Each object is scaled so that its largest side is 4-8 cm and rests on the default
scene's table in front of the arm (x 0.55-0.68 m, y within 0.12 m, random yaw), with a
5 x 5 x 10 cm box beside it, friction 0.5.  Each plan is checked by
``tests/independent.py``, which shares no code with the planner:

- contacts on the mesh surface within 1.5 mm (trimesh proximity on the raw triangles);
- inward normals within 3 degrees of the surface normal cone at the point;
- equilibrium at 0.9 mu by an LP (HiGHS);
- fingertip spheres clear of the other objects (exact box distances) and outside the target,
  to 20 um (TIP_CLEARANCE_TOL);
- final configuration, approach and arm path (every joint step at most 0.01 rad)
  free of the objects: yourdfpy FK, sampled primitive surfaces, trimesh inside tests.

The plans are made by ``grasp batch``'s engine (:func:`grasp_nodes.batch.run_batch`, on a
local Ray instance with ``--jobs`` workers, or a cluster with ``--address``), whose JSON
and bags stay in ``build/eval_objects/batch``; the checks run after, ``--jobs`` at a time.
It prints verified / planned but failing a check / no plan / errors, with median and p95
times, and writes ``build/eval_objects/summary.jsonl`` and ``RESULTS.md`` there.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
CACHE = REPO / "build" / "cache"
PYBULLET = "pybullet==3.2.7"
SEED = 20261215  # the default placements (and pybullet_data draw) of every evaluation
SIZES = (0.04, 0.08)  # m: the range of each object's largest side in the set
TABLE_TOP = 0.4  # m, the default scene's table: size [0.6, 1.0, 0.05] centred at z 0.375
# Closed meshes from the top level of pybullet_data, besides the random blobs.
NAMED = ["bunny.obj", "duck_vhacd.obj", "teddy2_VHACD_CHs.obj", "objects/mug_col.obj", "cube.obj",
         "sphere_smooth.obj", "soccerball.obj", "stone.obj"]


def pybullet_data() -> Path:
    """The extracted meshes of pybullet_data (downloaded once, cached)."""
    root = CACHE / "pybullet_data"
    if (root / ".complete").exists():
        return root
    wheels = CACHE / "wheels"
    wheels.mkdir(parents=True, exist_ok=True)
    if not list(wheels.glob("pybullet-*.whl")):
        print(f"downloading {PYBULLET} (about 100 MB, once) ...", file=sys.stderr, flush=True)
        subprocess.run([sys.executable, "-m", "pip", "download", "-q", "--no-deps", PYBULLET, "-d", str(wheels)], check=True)
    wheel = sorted(wheels.glob("pybullet-*.whl"))[-1]
    tmp = root.with_suffix(".part")
    shutil.rmtree(tmp, ignore_errors=True)
    with zipfile.ZipFile(wheel) as z:
        for name in z.namelist():
            if name.startswith("pybullet_data/") and name.endswith(".obj"):
                z.extract(name, tmp.parent / "pb_extract")
    shutil.rmtree(root, ignore_errors=True)
    (tmp.parent / "pb_extract" / "pybullet_data").rename(root)
    shutil.rmtree(tmp.parent / "pb_extract", ignore_errors=True)
    (root / ".complete").write_text(wheel.name)
    return root


def other_meshes(data: Path) -> list[str]:
    """Every other ``.obj`` of pybullet_data (robot links, toys, props), relative to it: not
    the blobs, not the named meshes, not the ground planes."""
    skip = set(NAMED) | {"plane.obj", "plane100.obj", "plane_transparent.obj"}
    found = sorted(str(p.relative_to(data)) for p in data.rglob("*.obj") if "random_urdfs" not in p.parts)
    return [m for m in found if m not in skip]


def object_set(n: int, seed: int) -> list[str]:
    """``n`` mesh files relative to pybullet_data: the named closed meshes, then seeded blobs."""
    rng = np.random.default_rng(seed)
    blobs = [f"random_urdfs/{i:03d}/{i:03d}.obj" for i in rng.permutation(1000)]
    return (NAMED + blobs)[:n]


SCENE = """# object evaluation scene {k}: {mesh}
name: eval_{k:03d}
friction: 0.5
robot:
  base: {{xyz: [0, 0, 0], rpy: [0, 0, 0]}}
  start: [0, 1.5708, -1.5708, 0, 0, 0]
objects:
  - id: table
    shape: box
    size: [0.6, 1.0, 0.05]
    pose: {{xyz: [0.75, 0, 0.375], rpy: [0, 0, 0]}}
  - id: obj
    shape: mesh
    file: {file}
    scale: {scale:.9g}
    pose: {{xyz: [{x:.6f}, {y:.6f}, {z:.6f}], rpy: [0, 0, {yaw:.6f}]}}
  - id: box
    shape: box
    size: [0.05, 0.05, 0.1]
    pose: {{xyz: [{bx:.6f}, {by:.6f}, 0.45], rpy: [0, 0, {byaw:.6f}]}}
"""


def make_scene(k: int, mesh_rel: str, data: Path, out: Path, rng, sizes: tuple[float, float] = SIZES) -> Path:
    """Write scene k for one mesh into ``out`` (the mesh copied beside it), scaled so that
    its largest side is drawn from ``sizes`` (m)."""
    import trimesh

    src = data / mesh_rel
    mesh = trimesh.load(str(src), force="mesh", process=True)
    scale = float(rng.uniform(*sizes) / np.asarray(mesh.extents, float).max())
    folder = out / f"{k:03d}"
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, folder / f"{k:03d}.obj")
    return place_scene(k, mesh_rel, mesh, scale, folder / f"{k:03d}.obj", rng)


def place_scene(k: int, label: str, mesh, scale: float, mesh_file: Path, rng) -> Path:
    """Write scene k beside ``mesh_file`` (the file of ``mesh``, trimesh, at ``scale``): the
    object on the default table at a random place and yaw, the 5 x 5 x 10 cm box beside it."""
    yaw = float(rng.uniform(-math.pi, math.pi))
    x, y = float(rng.uniform(0.55, 0.68)), float(rng.uniform(-0.12, 0.12))
    lo = np.asarray(mesh.bounds[0]) * scale
    hi = np.asarray(mesh.bounds[1]) * scale
    z = TABLE_TOP - lo[2]
    # the box beside it: outside the object's circle in the table plane, 1-4 cm away
    corners = np.array([[a, b] for a in (lo[0], hi[0]) for b in (lo[1], hi[1])])
    radius = float(np.linalg.norm(corners, axis=1).max())
    side = float(rng.uniform(-math.pi, math.pi))
    dist = radius + 0.0354 + float(rng.uniform(0.01, 0.04))
    bx, by = x + dist * math.cos(side), y + dist * math.sin(side)
    path = mesh_file.parent / "scene.yaml"
    path.write_text(SCENE.format(k=k, mesh=label, file=mesh_file.name, scale=scale, x=x, y=y, z=z, yaw=yaw, bx=bx, by=by,
                                 byaw=float(rng.uniform(0, math.pi))))
    return path


def cup_mesh(outer: float, height: float, wall: float = 0.004, handle: bool = False, sections: int = 48):
    """A cup (trimesh), centred on the origin: a cylinder of ``outer`` radius and ``height``
    with a bore ``wall`` thinner, open at the top, its floor ``wall`` thick (m); with
    ``handle``, a 25 mm ring of 6 mm section on its +x side."""
    import trimesh
    from trimesh.creation import cylinder, torus

    body = cylinder(radius=outer, height=height, sections=sections)
    bore = cylinder(radius=outer - wall, height=height, sections=sections)
    bore.apply_translation((0, 0, wall))
    mesh = body.difference(bore)
    if handle:
        ring = torus(0.025, 0.006, major_sections=32, minor_sections=12)
        ring.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (1, 0, 0)))
        ring.apply_translation((outer + 0.005, 0, 0))
        mesh = mesh.union(ring)
    return mesh


def everyday_objects() -> dict:
    """Everyday items at their true sizes (m), made with trimesh (no download): name ->
    a function giving the closed mesh, standing or lying as such an item rests."""
    import trimesh
    from trimesh.creation import annulus, box, capsule, cone, cylinder, icosphere, revolve, torus

    def turned(mesh, axis, angle=math.pi / 2):
        mesh.apply_transform(trimesh.transformations.rotation_matrix(angle, axis))
        return mesh

    def scaled(mesh, factors):
        mesh.apply_scale(factors)
        return mesh

    def moved(mesh, offset):
        mesh.apply_translation(offset)
        return mesh

    def bowl():
        shell = icosphere(subdivisions=3, radius=0.08).difference(icosphere(subdivisions=3, radius=0.074))
        top = box(extents=(0.3, 0.3, 0.3))
        top.apply_translation((0, 0, 0.13))
        return shell.difference(top)

    def ring(major, minor):  # a ring standing up in the x-z plane
        return turned(torus(major, minor, major_sections=32, minor_sections=10), (1, 0, 0))

    def lidded(radius, height, lid_radius, lid_height, sections=48):  # a jar, a thermos: a lid a little wider
        return cylinder(radius=radius, height=height, sections=sections).union(
            moved(cylinder(radius=lid_radius, height=lid_height, sections=sections), (0, 0, (height + lid_height) / 2)))

    def turned_profile(rz):  # a body of revolution from its (radius, height) profile, bottom to top
        return revolve(np.array(rz, dtype=float), sections=48)

    def prism_on_base(width, height, length):  # a triangular prism along x, lying on its rectangular base
        return trimesh.convex.convex_hull([(x, y, 0.0) for x in (-length / 2, length / 2) for y in (-width / 2, width / 2)]
                                          + [(x, 0.0, height) for x in (-length / 2, length / 2)])

    return {
        "mug (80 mm, handle)": lambda: cup_mesh(0.04, 0.095, handle=True),
        "glass (70 x 120 mm)": lambda: cup_mesh(0.035, 0.12, wall=0.003),
        "bowl (155 mm)": bowl,
        "bottle (70 x 220 mm)": lambda: cylinder(radius=0.035, height=0.22, sections=64),
        "can standing (66 x 120 mm)": lambda: cylinder(radius=0.033, height=0.12, sections=48),
        "can lying": lambda: turned(cylinder(radius=0.033, height=0.12, sections=48), (1, 0, 0)),
        "cereal box (190 x 70 x 270 mm)": lambda: box(extents=(0.19, 0.07, 0.27)),
        "brick (200 x 100 x 60 mm)": lambda: box(extents=(0.2, 0.1, 0.06)),
        "book lying flat (150 x 220 x 30 mm)": lambda: box(extents=(0.15, 0.22, 0.03)),
        "apple (80 mm)": lambda: icosphere(subdivisions=3, radius=0.04),
        "tennis ball (66 mm)": lambda: icosphere(subdivisions=3, radius=0.033),
        "marker lying (18 x 130 mm)": lambda: turned(cylinder(radius=0.009, height=0.13, sections=24), (0, 1, 0)),
        "banana-like capsule (36 x 176 mm)": lambda: turned(capsule(height=0.14, radius=0.018, count=[24, 24]), (0, 1, 0)),
        "donut (116 mm)": lambda: torus(0.04, 0.018, major_sections=48, minor_sections=16),
        "cone (80 x 150 mm)": lambda: cone(radius=0.04, height=0.15, sections=48),
        "box of tissues (240 x 120 x 90 mm)": lambda: box(extents=(0.24, 0.12, 0.09)),
        # After the YCB object set's kinds and sizes: boxes, cans, bottles, fruit, balls,
        # tools, cups lying and upside down (a bowl upside down seals its inside off).
        "cracker box (160 x 60 x 210 mm)": lambda: box(extents=(0.16, 0.06, 0.21)),
        "sugar box (90 x 40 x 175 mm)": lambda: box(extents=(0.09, 0.04, 0.175)),
        "tuna can (85 x 33 mm)": lambda: cylinder(radius=0.0425, height=0.033, sections=48),
        "pudding box lying (110 x 90 x 35 mm)": lambda: box(extents=(0.11, 0.09, 0.035)),
        "gelatin box lying (85 x 73 x 28 mm)": lambda: box(extents=(0.085, 0.073, 0.028)),
        "mustard bottle (elliptic, 95 x 58 x 190 mm)": lambda: scaled(cylinder(radius=0.5, height=1.0, sections=48),
                                                                      (0.095, 0.058, 0.19)),
        "pitcher (140 x 240 mm, handle)": lambda: cup_mesh(0.07, 0.24, handle=True),
        "wood block (85 x 85 x 200 mm)": lambda: box(extents=(0.085, 0.085, 0.2)),
        "foam brick (50 x 75 x 50 mm)": lambda: box(extents=(0.05, 0.075, 0.05)),
        "golf ball (43 mm)": lambda: icosphere(subdivisions=3, radius=0.0215),
        "baseball (73 mm)": lambda: icosphere(subdivisions=3, radius=0.0365),
        "softball (96 mm)": lambda: icosphere(subdivisions=3, radius=0.048),
        "pear (66 x 95 mm)": lambda: icosphere(subdivisions=3, radius=0.033).union(
            moved(icosphere(subdivisions=3, radius=0.022), (0, 0, 0.04))),
        "lemon lying (68 x 50 x 50 mm)": lambda: scaled(icosphere(subdivisions=3, radius=0.5), (0.068, 0.05, 0.05)),
        "puzzle cube (57 mm)": lambda: box(extents=(0.057, 0.057, 0.057)),
        "bleach bottle (100 x 65 x 250 mm)": lambda: box(extents=(0.1, 0.065, 0.25)),
        "plate (260 x 20 mm)": lambda: cylinder(radius=0.13, height=0.02, sections=64),
        "bowl upside down (155 mm)": lambda: turned(bowl(), (1, 0, 0), math.pi),
        "mug lying": lambda: turned(cup_mesh(0.04, 0.095, handle=True), (1, 0, 0)),
        "mug upside down": lambda: turned(cup_mesh(0.04, 0.095, handle=True), (1, 0, 0), math.pi),
        "spatula-like bar (300 x 25 x 15 mm)": lambda: box(extents=(0.3, 0.025, 0.015)),
        "hammer (250 mm handle, 100 mm head)": lambda: box(extents=(0.25, 0.025, 0.02)).union(
            moved(box(extents=(0.03, 0.1, 0.03)), (0.11, 0, 0.005))),
        "drill-like (body 180 mm, grip 130 mm)": lambda: box(extents=(0.18, 0.06, 0.07)).union(
            moved(box(extents=(0.05, 0.05, 0.13)), (-0.04, 0, -0.09))),
        "espresso cup (60 x 60 mm)": lambda: cup_mesh(0.03, 0.06),
        "die (16 mm)": lambda: box(extents=(0.016, 0.016, 0.016)),
        "padlock (50 x 25 x 40 mm, shackle)": lambda: box(extents=(0.05, 0.025, 0.04)).union(
            moved(ring(0.016, 0.004), (0, 0, 0.024))),
        "egg lying (45 x 60 mm)": lambda: turned(scaled(icosphere(subdivisions=3, radius=0.5), (0.045, 0.045, 0.06)),
                                                 (0, 1, 0)),
        "wine bottle (76 x 300 mm)": lambda: cylinder(radius=0.038, height=0.3, sections=64),
        # Held out while the walk learned to leave candidates held alike (2026-12-17): lids
        # a little wider than their bodies, bodies of revolution, small tools and toys, and
        # two that no fingertip grasp holds at mu 0.5 (a pyramid, a pencil lying flat).
        "jar with lid (90 x 100, lid 94 x 15 mm)": lambda: lidded(0.045, 0.1, 0.047, 0.015),
        "jar with lid (100 x 120, lid 104 x 20 mm)": lambda: lidded(0.05, 0.12, 0.052, 0.02, sections=64),
        "thermos (70 x 200, cap 74 x 50 mm)": lambda: lidded(0.035, 0.2, 0.037, 0.05),
        "pill bottle (35 x 60, cap 38 x 20 mm)": lambda: lidded(0.0175, 0.06, 0.019, 0.02, sections=32),
        "bottle with a cap (70 x 200, cap 28 x 30 mm)": lambda: lidded(0.035, 0.2, 0.014, 0.03),
        "soup can with rims (66 x 100 mm)": lambda: cylinder(radius=0.033, height=0.1, sections=48).union(
            moved(cylinder(radius=0.034, height=0.004, sections=48), (0, 0, 0.048))).union(
            moved(cylinder(radius=0.034, height=0.004, sections=48), (0, 0, -0.048))),
        "vase (110 x 200, neck 50 mm)": lambda: turned_profile(
            [[0, 0], [0.04, 0], [0.055, 0.06], [0.045, 0.13], [0.025, 0.17], [0.03, 0.2], [0, 0.2]]),
        "wine glass (80 x 200 mm, stem)": lambda: turned_profile(
            [[0, 0], [0.035, 0], [0.035, 0.004], [0.005, 0.008], [0.005, 0.09], [0.04, 0.13], [0.04, 0.2],
             [0.037, 0.2], [0.037, 0.135], [0, 0.1]]),
        "bowl upright (120 mm)": lambda: turned_profile(
            [[0, 0], [0.03, 0], [0.06, 0.05], [0.056, 0.05], [0.027, 0.004], [0, 0.004]]),
        "mug (90 mm, handle)": lambda: cup_mesh(0.045, 0.1, handle=True),
        "salt shaker (40 x 90 mm, dome)": lambda: cylinder(radius=0.02, height=0.07, sections=32).union(
            moved(icosphere(subdivisions=3, radius=0.02), (0, 0, 0.035))),
        "teapot (140 mm, spout, handle)": lambda: scaled(icosphere(subdivisions=3, radius=0.5), (0.14, 0.14, 0.11)).union(
            moved(turned(cylinder(radius=0.008, height=0.07, sections=16), (0, 1, 0), 1.0), (0.09, 0, 0.02))).union(
            moved(ring(0.03, 0.006), (-0.075, 0, 0.0))),
        "tape roll lying (100 x 50 mm, 70 mm bore)": lambda: annulus(r_min=0.035, r_max=0.05, height=0.05, sections=48),
        "smartphone lying (150 x 72 x 8 mm)": lambda: box(extents=(0.15, 0.072, 0.008)),
        "screwdriver lying (25 x 100 handle, 6 x 100 shaft)": lambda: turned(
            cylinder(radius=0.0125, height=0.1, sections=24), (0, 1, 0)).union(
            moved(turned(cylinder(radius=0.003, height=0.1, sections=12), (0, 1, 0)), (0.1, 0, 0))),
        "dumbbell lying (70 mm plates)": lambda: turned(cylinder(radius=0.015, height=0.12, sections=24), (0, 1, 0)).union(
            moved(turned(cylinder(radius=0.035, height=0.04, sections=32), (0, 1, 0)), (0.08, 0, 0))).union(
            moved(turned(cylinder(radius=0.035, height=0.04, sections=32), (0, 1, 0)), (-0.08, 0, 0))),
        "rubber duck (90 mm body, 44 mm head)": lambda: scaled(icosphere(subdivisions=3, radius=0.5),
                                                              (0.09, 0.07, 0.06)).union(
            moved(icosphere(subdivisions=2, radius=0.022), (0.03, 0, 0.04))),
        "toy car (100 x 45 x 40 mm)": lambda: box(extents=(0.1, 0.045, 0.02)).union(
            moved(box(extents=(0.05, 0.04, 0.02)), (-0.01, 0, 0.02))),
        "two-tier cake (200 / 120 mm)": lambda: cylinder(radius=0.1, height=0.06, sections=64).union(
            moved(cylinder(radius=0.06, height=0.06, sections=64), (0, 0, 0.06))),
        "wedge lying on its base (150 x 40 x 30 mm)": lambda: prism_on_base(0.04, 0.03, 0.15),
        "pyramid (80 mm base, 60 mm high)": lambda: cone(radius=0.057, height=0.06, sections=4),
        "pencil lying (8 x 180 mm, hexagonal)": lambda: turned(cylinder(radius=0.004, height=0.18, sections=6), (0, 1, 0)),
    }


SCAN_EDGE = 0.008  # m: the longest edge a scan-like item's triangles keep
SCAN_NOISE = 2e-4  # m: the standard deviation of each vertex's move along its normal


def scan_like(mesh, rng, edge: float = SCAN_EDGE, noise: float = SCAN_NOISE):
    """``mesh`` (trimesh) as a scanner gives it back: cut into triangles no longer than
    ``edge`` and every vertex moved along its normal by a normal draw of ``noise`` (m).
    The same closed surface, thousands of triangles where the item had hundreds, no two
    of them coplanar (a box's sides become gently curved patches)."""
    import trimesh

    v, f = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces, max_edge=edge)
    out = trimesh.Trimesh(v, f, process=True)
    out.vertices = out.vertices + out.vertex_normals * rng.normal(0.0, noise, (len(out.vertices), 1))
    return out


def everyday_scene(k: int, name: str, mesh, out: Path, seed: int) -> Path:
    """Everyday item k (``mesh``, trimesh) written as ``out/kkk/kkk.stl`` and placed beside
    it as the evaluation places it at ``seed``; the scene's path."""
    folder = out / f"{k:03d}"
    folder.mkdir(parents=True, exist_ok=True)
    mesh.export(str(folder / f"{k:03d}.stl"))
    return place_scene(k, name, mesh, 1.0, folder / f"{k:03d}.stl", np.random.default_rng([seed, k]))


def everyday_scenes(out: Path, seed: int, scans: bool = False) -> list[tuple[str, Path]]:
    """(name, scene) of each everyday item, its STL written beside its scene; with
    ``scans``, each item as :func:`scan_like` makes it (the same placements)."""
    scenes = []
    for k, (name, make) in enumerate(everyday_objects().items()):
        mesh = make()
        if scans:
            mesh = scan_like(mesh, np.random.default_rng([seed, k, 2]))
        scenes.append((name, everyday_scene(k, name, mesh, out, seed)))
    return scenes


# m: how far a fingertip sphere may reach into the target or another object.  The planner's
# blocked sets are conservative and it refuses a settled contact whose sphere sinks 1e-3 r
# (10 um) or more; the true surface and its planner's import may differ by a rounding.
TIP_CLEARANCE_TOL = 2e-5


def verify(plan: dict, scene, scene_path: Path, urdf, rng) -> list[str]:
    """Independent checks of one plan; the list of failures (empty when verified)."""
    import yaml
    from independent import MeshTruth, box_signed_distance, densify, equilibrium_by_linprog, robot_points

    doc = yaml.safe_load(scene_path.read_text())
    raw = next(o for o in doc["objects"] if o["id"] == plan["object"])
    target = scene.object(plan["object"])
    truth = MeshTruth(scene_path.parent / raw["file"], raw["scale"], target.T_world_object)
    fails = []
    c = plan["contacts"]
    P, N_in = np.array(c["points"]), np.array(c["normals"])
    r = plan["fingertip_radius"]
    d, _ = truth.distance(P)
    if d.max() > 1.5e-3:
        fails.append(f"contact {int(np.argmax(d))} lies {d.max() * 1000:.2f} mm off the surface")
    for i in range(3):
        err = truth.normal_error_deg(P[i], -N_in[i])
        if err > 3.0:
            fails.append(f"contact {i}'s normal is {err:.1f} deg off the surface's")
    if not equilibrium_by_linprog(P, N_in, plan["friction"], margin=0.9):
        fails.append("no equilibrium at 0.9 mu (HiGHS)")
    centres = P - r * N_in
    dc, _ = truth.distance(centres)
    if truth.inside(centres).any() or dc.min() < r - TIP_CLEARANCE_TOL:
        fails.append(f"a fingertip sphere sinks {max(0.0, r - dc.min()) * 1000:.3f} mm into the target")
    others = [o for o in scene.objects if o.id != plan["object"]]
    for o in others:
        if o.shape != "box":
            fails.append(f"'{o.id}' is a {o.shape}: the checks measure the other objects as boxes")
            continue
        gap = box_signed_distance(centres, o.size, o.T_world_object)
        if gap.min() < r - TIP_CLEARANCE_TOL:
            fails.append(f"a fingertip centre is {gap.min() * 1000:.3f} mm from '{o.id}' (radius {r * 1000:.1f} mm)")
    configs = np.vstack([densify(np.array(plan["arm_path"])), densify(np.array(plan["approach"])),
                         np.array(plan["final_state"])[None]])
    names = plan["joint_names"]
    T = scene.T_world_base
    for q in configs[:: max(1, len(configs) // 400)]:
        pts, links = robot_points(urdf, dict(zip(names, q)), rng)
        W = pts @ T[:3, :3].T + T[:3, 3]
        for o in others:
            inside = np.all(W @ o.solid.normals.T - o.solid.offsets < -5e-4, axis=1)
            if inside.any():
                fails.append(f"link {links[int(np.argmax(inside))]} inside '{o.id}'")
                break
        inside = truth.inside(W)
        if inside.any():
            dd, _ = truth.distance(W[inside])
            if dd.max() > 1e-3:
                fails.append(f"link {links[int(np.flatnonzero(inside)[np.argmax(dd)])]} {dd.max() * 1000:.1f} mm inside the target")
        if fails:
            break
    return fails


_WORKER: dict = {}


def _worker_init() -> None:
    """Load the robot model and the URDF (for the independent checks) once per checking process."""
    import yourdfpy

    from grasp_nodes.core.robot import RobotModel

    robot = RobotModel.cached()
    _WORKER.update(robot=robot, urdf=yourdfpy.URDF.load(str(robot.urdf_path), build_collision_scene_graph=False,
                                                        load_meshes=False))


def check(job: tuple) -> dict:
    """The evaluation row of object ``k`` from its batch summary line: the plan in its JSON
    checked by the independent checks."""
    k, mesh_rel, path, line, out, seed = job
    from grasp_nodes.core.errors import code_of, message_of
    from grasp_nodes.core.world import load_scene

    if not _WORKER:
        _worker_init()
    robot, urdf = _WORKER["robot"], _WORKER["urdf"]
    row = {"k": k, "mesh": mesh_rel, "scene": str(path), "seconds": line.get("seconds", 0.0), "code": line["code"],
           "stage": line.get("stage", ""), "message": line["message"], "timings": line.get("timings", {}),
           "worker": line.get("worker", "")}
    if line["outcome"] == "error":
        row["outcome"] = "error"
        return row
    try:
        plan = json.loads((Path(out) / line["json"]).read_text())
        scene = load_scene(path, robot.lower, robot.upper)
        row["faces"] = len(scene.object("obj").solid.faces)
        if plan["code"] == 1:
            fails = verify(plan, scene, path, urdf, np.random.default_rng([seed, k, 1]))
            row["outcome"] = "verified" if not fails else "failed check"
            row["checks"] = fails
        else:
            row["outcome"] = "no plan"
            row["rejections"] = plan.get("rejections", [])[:40]
    except Exception as exc:  # noqa: BLE001 - an evaluation reports a crash as a row, it does not stop
        row.update(outcome="error", message=message_of(exc), code=code_of(exc))
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.eval_objects", description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=104, help="objects (default 104)")
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--budget", type=float, default=30.0, help="time budget of each plan, s")
    ap.add_argument("--jobs", type=int, default=1, help="batch workers and checking processes (default 1: plan times "
                                                         "are one core's)")
    ap.add_argument("--address", help="plan on this Ray cluster (auto, host:port, ray://host:port) instead of locally")
    ap.add_argument("--resume", action="store_true", help="keep the batch's earlier rows (default: plan every object again)")
    ap.add_argument("--out", help="where the scenes, plans and table go (default build/eval_objects, or "
                                  "build/eval_everyday with --everyday, build/eval_scans with --scans, build/eval_others "
                                  "with --others)")
    ap.add_argument("--everyday", action="store_true",
                    help="plan instead on 66 everyday items at their true sizes made with trimesh (mugs, a glass, jars, "
                         "bowls, bottles, cans, boxes, fruit, balls, tools, ...), placed as the meshes are")
    ap.add_argument("--scans", action="store_true",
                    help="plan instead on the everyday items as a scanner gives them back: cut into triangles of at most "
                         f"{SCAN_EDGE * 1000:.0f} mm, every vertex moved {SCAN_NOISE * 1000:.1f} mm (sd) along its normal "
                         "(thousands to 100 000 triangles each), placed as the everyday items are")
    ap.add_argument("--others", action="store_true",
                    help="plan instead on every other .obj of pybullet_data (106 robot links, toys and props, open ones "
                         "among them: those are refused with their edge), placed as the meshes are")
    ap.add_argument("--only", type=int, nargs="*", help="run only these object numbers")
    ap.add_argument("--sizes", type=float, nargs=2, default=SIZES, metavar=("LO", "HI"),
                    help="largest side of each object drawn from [LO, HI] m (default 0.04 0.08, the issue's set; "
                         "everyday items are larger: try 0.08 0.16 with another --out)")
    args = ap.parse_args(argv)
    from grasp_nodes.batch import BatchRow, run_batch
    from grasp_nodes.core.cspace.puma_map import load_or_build
    from grasp_nodes.core.robot import RobotModel

    default = ("eval_everyday" if args.everyday else "eval_scans" if args.scans else "eval_others" if args.others
               else "eval_objects")
    out = Path(args.out if args.out else REPO / "build" / default)
    out.mkdir(parents=True, exist_ok=True)
    load_or_build(RobotModel.cached(), CACHE)  # build the map once, before any worker needs it
    objects, rows = {}, []
    if args.everyday or args.scans:
        scenes = everyday_scenes(out / "scenes", args.seed, scans=args.scans)
    else:
        data = pybullet_data()
        scenes = [(mesh_rel, make_scene(k, mesh_rel, data, out / "scenes", np.random.default_rng([args.seed, k]),
                                        tuple(args.sizes)))
                  for k, mesh_rel in enumerate(other_meshes(data) if args.others else object_set(args.n, args.seed))]
    for k, (mesh_rel, path) in enumerate(scenes):
        if not args.only or k in args.only:
            objects[f"{k:03d}"] = (k, mesh_rel, path)
            rows.append(BatchRow(f"{k:03d}", str(path.resolve()), "obj", None, args.budget))
    batch_out = out / "batch"
    if batch_out.exists() and not args.resume:
        shutil.rmtree(batch_out)
    # The plans: `grasp batch`'s engine, one worker per job (a local Ray instance unless --address).
    run_batch(rows, batch_out, workers=args.jobs, address=args.address, cache_dir=CACHE)
    lines = {}
    for text in (batch_out / "summary.jsonl").read_text().splitlines():
        line = json.loads(text)
        lines[line["row"]] = line
    jobs = [(*objects[key], lines[key], batch_out, args.seed) for key in objects if key in lines]
    print(f"checking {len(jobs)} rows independently ...", file=sys.stderr, flush=True)
    if args.jobs > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(args.jobs, initializer=_worker_init) as pool:
            checked = list(pool.map(check, jobs))
    else:
        checked = list(map(check, jobs))
    checked.sort(key=lambda r: r["k"])
    with (out / "summary.jsonl").open("w") as summary:
        for row in checked:
            summary.write(json.dumps(row) + "\n")
            print(f"[{row['k']:3d}] {row['mesh']:36s} {row['outcome']:12s} {row['seconds']:6.2f} s  "
                  f"{row.get('stage', '')} {row.get('message', '')[:90]} {'; '.join(row.get('checks', []))}",
                  file=sys.stderr, flush=True)
    table = results_table(checked)
    print(table)
    (out / "RESULTS.md").write_text(table + "\n")
    return 0


def results_table(rows: list[dict]) -> str:
    t = np.array([r["seconds"] for r in rows]) if rows else np.zeros(1)
    count = {k: sum(r["outcome"] == k for r in rows) for k in ("verified", "failed check", "no plan", "error")}
    lines = ["| objects | verified | planned but failing a check | no plan | errors | median | p95 |",
             "|---|---|---|---|---|---|---|",
             f"| {len(rows)} | {count['verified']} ({100 * count['verified'] / max(1, len(rows)):.0f} %) | "
             f"{count['failed check']} | {count['no plan']} | {count['error']} | {np.median(t):.2f} s | "
             f"{np.percentile(t, 95):.2f} s |"]
    stages: dict[str, int] = {}
    for r in rows:
        if r["outcome"] == "no plan":
            stages[r.get("stage") or "?"] = stages.get(r.get("stage") or "?", 0) + 1
    if stages:
        lines.append("")
        lines.append("No plan, by stage: " + ", ".join(f"{k} {v}" for k, v in sorted(stages.items())))
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
