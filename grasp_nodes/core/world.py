"""World model: scenes loaded from YAML and validated (layer: core).

A scene holds the friction coefficient, the robot's base pose and start pose, and
objects that become :class:`~grasp_nodes.core.polyhedron.Polyhedron` solids in the
world frame ``world``.  Loading either returns a complete :class:`Scene` or raises
one :class:`~grasp_nodes.core.errors.SceneError` naming the file, the object and the
field; nothing is half-loaded.  YAML is read with ``yaml.safe_load`` only, and a
mesh file must lie inside the scene file's folder.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import yaml

from .errors import InvalidRequestError, SceneError
from .geometry import transform_from_xyz_rpy
from .polyhedron import Polyhedron, PolyhedronError

if TYPE_CHECKING:
    from .mesh_import import MeshReport  # imported when a mesh is loaded (world files of boxes need none of it)

SCENE_FIELDS = {"name", "friction", "robot", "objects"}
ROBOT_FIELDS = {"base", "start"}
POSE_FIELDS = {"xyz", "rpy"}
SHAPE_FIELDS = {"box": {"size"}, "polyhedron": {"vertices", "faces"}, "mesh": {"file", "scale", "patch_cone_deg"}}
# scale: a number or [sx, sy, sz] from the file's units to metres; patch_cone_deg: the cone of
# triangle normals that form one contact patch (default SynthesisConfig.patch_cone_deg)
OPTIONAL_FIELDS = {"mesh": {"scale", "patch_cone_deg"}}
MAX_PATCH_CONE_DEG = 45.0  # a patch wider than this leaves no friction at any usable coefficient
MAX_COORDINATE = 1.0e3  # m; a scene object further away than this is a typo, not a scene
MAX_MESH_SIDE = 10.0  # m; a mesh larger than this is in other units (a robot cell is a few metres across)


@dataclass
class SceneObject:
    """One object of a scene.

    ``local`` is the solid in its own frame, ``T_world_object`` (4, 4) places it, and
    ``solid`` is the same solid in the world frame.  ``size`` (3,) is set for boxes.
    """

    id: str
    shape: str
    local: Polyhedron
    T_world_object: np.ndarray
    size: np.ndarray | None = None
    source: str | None = None
    mesh_report: MeshReport | None = None  # for a mesh: what its import read and made of it
    patch_cone_deg: float | None = None  # for a mesh: its contact patches' cone, deg (None: the synthesizer's)

    def __post_init__(self) -> None:
        self.solid = self.local.transformed(self.T_world_object)


@dataclass
class Scene:
    """A validated scene; ``start_arm`` (6,) rad, ``T_world_base`` (4, 4)."""

    name: str
    path: Path
    friction: float
    T_world_base: np.ndarray
    start_arm: np.ndarray
    objects: list[SceneObject]
    notes: list[str] = field(default_factory=list)  # what loading found odd but usable (see scene_warnings)
    _supports: dict[str, frozenset[str]] = field(default_factory=dict, repr=False, compare=False)  # supports(), once an object

    def object(self, object_id: str) -> SceneObject:
        """The object with this id; InvalidRequestError names the ids that exist."""
        for o in self.objects:
            if o.id == object_id:
                return o
        raise InvalidRequestError(f"no object '{object_id}' in scene '{self.name}' (objects: {', '.join(o.id for o in self.objects)})")

    @property
    def object_ids(self) -> list[str]:
        return [o.id for o in self.objects]

    def supports(self, object_id: str) -> frozenset[str]:
        """The ids of the objects ``object_id`` stands on: each whose top lies within
        SUPPORT_TOL of the object's lowest point, under its footprint (bounding boxes).

        What the hand meets there is the same all round the object (the table under a
        can), unlike an object beside it; the walk tells the two apart (walk.py).  Asked at
        every push-out that ends in collision, it is worked out once per object."""
        if object_id in self._supports:
            return self._supports[object_id]
        V = self.object(object_id).solid.vertices
        lo, hi = V.min(axis=0), V.max(axis=0)
        out = []
        for o in self.objects:
            if o.id == object_id:
                continue
            W = o.solid.vertices
            o_lo, o_hi = W.min(axis=0), W.max(axis=0)
            if (abs(o_hi[2] - lo[2]) <= SUPPORT_TOL and np.all(o_lo[:2] <= hi[:2]) and np.all(lo[:2] <= o_hi[:2])):
                out.append(o.id)
        self._supports[object_id] = frozenset(out)
        return self._supports[object_id]


SUPPORT_TOL = 5e-3  # m: an object this close under another's lowest point is what it stands on
OVERLAP_TOL = 1e-3  # m: objects sunk this far into each other are reported (rigid objects cannot be)
OVERLAP_POINTS = 2000  # vertices of one object tested inside another at most (evenly spread)


def overlaps(scene: Scene, tol: float = OVERLAP_TOL) -> list[tuple[str, str, float]]:
    """(object, other, depth m) for each ordered pair of objects where a vertex of the first
    lies more than ``tol`` inside the second, with the deepest such vertex's distance to the
    second's surface.  Rigid objects cannot sink into each other, so this is a pose to
    check: a mesh whose origin is its centre, placed at the table's height, stands half in
    the table.  (Vertices only: a sliver across an edge is not found; a warning, not a test.)"""
    out = []
    boxes = [(o.solid.vertices.min(axis=0) - tol, o.solid.vertices.max(axis=0) + tol) for o in scene.objects]
    for a in scene.objects:
        for b, (lo, hi) in zip(scene.objects, boxes):
            if a is b:
                continue
            V = a.solid.vertices
            V = V[np.all((V > lo) & (V < hi), axis=1)]
            if not len(V):
                continue
            if len(V) > OVERLAP_POINTS:
                V = V[np.linspace(0, len(V) - 1, OVERLAP_POINTS).astype(int)]
            if b.solid.is_convex():
                # inside a convex solid, the distance to its surface is that to the nearest face plane
                depth = -(V @ b.solid.normals.T - b.solid.offsets).max(axis=1)
            else:
                inside = b.solid.contains(V)
                if not inside.any():
                    continue
                depth = b.solid.closest_points(V[inside])[1]  # nearest points only for the vertices inside
            if depth.max() > tol:
                out.append((a.id, b.id, float(depth.max())))
    return out


def scene_warnings(scene: Scene) -> list[str]:
    """What a user should check in a scene that loads: what loading noted (angles that look
    like degrees) and objects sunk into each other."""
    return scene.notes + [f"object '{a}' sinks {depth * 1000:.1f} mm into '{b}' (its deepest vertex): check its pose "
            f"(a mesh's origin is often its centre, not its base)" for a, b, depth in overlaps(scene)]


class _Reader:
    """Field access that turns every problem into a SceneError with its location."""

    def __init__(self, path: Path):
        self.path = path
        self.notes: list[str] = []

    def fail(self, message: str, obj: str | None = None, fld: str | None = None) -> SceneError:
        return SceneError(str(self.path), message, obj, fld)

    def mapping(self, value, fields: set[str], obj: str | None, where: str | None,
                optional: set[str] | frozenset[str] = frozenset()) -> dict:
        if not isinstance(value, dict):
            raise self.fail(f"must be a mapping with fields {sorted(fields)}", obj, where)
        for key in value:
            if key not in fields:
                hint = _closest(str(key), fields)
                raise self.fail(f"unknown field '{key}'" + (f" (did you mean '{hint}'?)" if hint else ""), obj,
                                f"{where}.{key}" if where else str(key))
        for key in sorted(fields - set(optional)):
            if key not in value:
                raise self.fail("missing", obj, f"{where}.{key}" if where else key)
        return value

    def number(self, value, obj, fld, positive: bool = False, nonnegative: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(f"must be a number, got {type(value).__name__} {value!r}", obj, fld)
        x = float(value)
        if not math.isfinite(x):
            raise self.fail(f"must be finite, got {value!r}", obj, fld)
        if abs(x) > MAX_COORDINATE * 1e3:
            raise self.fail(f"is implausibly large ({value!r})", obj, fld)
        if positive and x <= 0:
            raise self.fail(f"must be positive, got {value!r}", obj, fld)
        if nonnegative and x < 0:
            raise self.fail(f"must not be negative, got {value!r}", obj, fld)
        return x

    def vector(self, value, n: int, obj, fld, positive: bool = False, limit: float | None = None) -> np.ndarray:
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.fail(f"must be a list of {n} numbers, got {value!r}", obj, fld)
        v = np.array([self.number(x, obj, f"{fld}[{i}]", positive=positive) for i, x in enumerate(value)])
        if limit is not None and np.abs(v).max() > limit:
            raise self.fail(f"has a value beyond {limit:g} ({value!r})", obj, fld)
        return v

    def pose(self, value, obj, fld) -> np.ndarray:
        p = self.mapping(value, POSE_FIELDS, obj, fld)
        xyz = self.vector(p["xyz"], 3, obj, f"{fld}.xyz", limit=MAX_COORDINATE)
        rpy = self.vector(p["rpy"], 3, obj, f"{fld}.rpy", limit=100.0)
        if np.abs(rpy).max() > 2 * math.pi + 1e-6:
            # No turn needs an angle past a whole one: [0, 0, 90] is a yaw of 90 degrees meant
            # and of 90 rad (116.6 degrees) read.
            where = f"object '{obj}' {fld}" if obj is not None else fld
            self.notes.append(f"{where}.rpy [{', '.join(f'{a:g}' for a in rpy)}] has angles past 2 pi: rpy is in radians "
                              f"(90 degrees is 1.5708), taken as given")
        return transform_from_xyz_rpy(xyz, rpy)


def _closest(word: str, options: set[str]) -> str | None:
    import difflib

    m = difflib.get_close_matches(word, sorted(options), n=1, cutoff=0.6)
    return m[0] if m else None


def load_scene(path: str | Path, lower: np.ndarray | None = None, upper: np.ndarray | None = None) -> Scene:
    """Load and validate a scene file.

    ``lower``/``upper`` (6,) or (15,) are the joint limits the start pose must lie
    within (default: the robot model's).  Raises SceneError on any problem.
    """
    path = Path(path)
    r = _Reader(path)
    if not path.is_file():
        raise r.fail("file not found")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise r.fail(f"is not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise r.fail(f"cannot be read: {exc}") from None
    doc = r.mapping(doc, SCENE_FIELDS, None, None, optional={"name"})
    name = doc.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise r.fail("must be a non-empty string", None, "name")
    friction = r.number(doc["friction"], None, "friction", nonnegative=True)
    robot = r.mapping(doc["robot"], ROBOT_FIELDS, None, "robot")
    T_world_base = r.pose(robot["base"], None, "robot.base")
    start = r.vector(robot["start"], 6, None, "robot.start")
    if lower is None or upper is None:

        model = _default_model()
        lower, upper = model.lower, model.upper
    for k in range(6):
        if not (lower[k] - 1e-9 <= start[k] <= upper[k] + 1e-9):
            raise r.fail(
                f"joint_{k + 1} = {start[k]:.4f} rad is outside its limits [{lower[k]:.4f}, {upper[k]:.4f}]",
                None, f"robot.start[{k}]")
    if not isinstance(doc["objects"], list):
        raise r.fail("must be a list of objects", None, "objects")
    objects: list[SceneObject] = []
    seen: set[str] = set()
    for i, raw in enumerate(doc["objects"]):
        oid = raw.get("id") if isinstance(raw, dict) else None
        label = oid if isinstance(oid, str) and oid else f"#{i}"
        if not isinstance(raw, dict):
            raise r.fail("must be a mapping", label, f"objects[{i}]")
        if not isinstance(oid, str) or not oid.strip():
            raise r.fail("must be a non-empty string", label, "id")
        if oid in seen:
            raise r.fail(f"duplicate id '{oid}'", label, "id")
        seen.add(oid)
        shape = raw.get("shape")
        if not isinstance(shape, str) or shape not in SHAPE_FIELDS:
            hint = _closest(str(shape), set(SHAPE_FIELDS))
            raise r.fail(f"unknown shape {shape!r}; one of {sorted(SHAPE_FIELDS)}" + (f" (did you mean '{hint}'?)" if hint else ""),
                         label, "shape")
        r.mapping(raw, {"id", "shape", "pose"} | SHAPE_FIELDS[shape], label, None, optional=OPTIONAL_FIELDS.get(shape, set()))
        T = r.pose(raw["pose"], label, "pose")
        objects.append(_object(r, raw, oid, shape, T, path))
    return Scene(name, path, friction, T_world_base, start, objects, r.notes)


_MODEL_CACHE: dict = {}


def _default_model():
    from .robot import RobotModel

    if "m" not in _MODEL_CACHE:
        _MODEL_CACHE["m"] = RobotModel.cached()
    return _MODEL_CACHE["m"]


def _object(r: _Reader, raw: dict, oid: str, shape: str, T: np.ndarray, path: Path) -> SceneObject:
    try:
        if shape == "box":
            size = r.vector(raw["size"], 3, oid, "size", positive=True, limit=MAX_COORDINATE)
            return SceneObject(oid, shape, Polyhedron.box(size), T, size=size)
        if shape == "polyhedron":
            verts = raw["vertices"]
            if not isinstance(verts, list) or not verts:
                raise r.fail("must be a list of [x, y, z] vertices", oid, "vertices")
            V = np.array([r.vector(v, 3, oid, f"vertices[{k}]", limit=MAX_COORDINATE) for k, v in enumerate(verts)])
            faces = raw["faces"]
            if not isinstance(faces, list) or not faces:
                raise r.fail("must be a list of faces (lists of vertex indices)", oid, "faces")
            F = []
            for k, f in enumerate(faces):
                if not isinstance(f, list) or not all(isinstance(i, int) and not isinstance(i, bool) for i in f):
                    raise r.fail("must be a list of integer vertex indices", oid, f"faces[{k}]")
                F.append(f)
            return SceneObject(oid, shape, Polyhedron(V, F), T)
        scale = raw.get("scale", 1.0)
        if isinstance(scale, list):
            scale = r.vector(scale, 3, oid, "scale", positive=True, limit=MAX_COORDINATE)
        else:
            scale = r.number(scale, oid, "scale", positive=True)
        solid, report = _load_mesh(r, raw["file"], oid, path, scale)
        side = max(report.size) if report.size is not None else 0.0
        if side > MAX_MESH_SIDE:
            # A CAD export in millimetres read as metres: an 80 mm mug 80 m across, with the
            # robot inside it and the C-space map's set-up running for minutes.
            raise r.fail(f"mesh '{raw['file']}' is {side:.4g} m across at scale {raw.get('scale', 1.0)}; scene units "
                         f"are metres (a file in millimetres needs scale: 0.001, centimetres 0.01, inches 0.0254)",
                         oid, "scale")
        cone = None
        if "patch_cone_deg" in raw:
            cone = r.number(raw["patch_cone_deg"], oid, "patch_cone_deg", nonnegative=True)
            if cone > MAX_PATCH_CONE_DEG:
                raise r.fail(f"must be at most {MAX_PATCH_CONE_DEG:g} degrees (a patch's friction cone is narrowed by "
                             f"its normals' spread), got {raw['patch_cone_deg']!r}", oid, "patch_cone_deg")
        return SceneObject(oid, shape, solid, T, source=str(raw["file"]), mesh_report=report, patch_cone_deg=cone)
    except PolyhedronError as exc:
        raise r.fail(str(exc), oid, exc.field) from None


def _load_mesh(r: _Reader, fname, oid: str, scene_path: Path, scale=1.0) -> tuple[Polyhedron, MeshReport]:
    """A closed, consistently wound triangle mesh file as one solid (see core/mesh_import.py),
    with the import's report."""
    if not isinstance(fname, str) or not fname:
        raise r.fail("must be a file name relative to the scene file", oid, "file")
    folder = scene_path.resolve().parent
    if Path(fname).is_absolute():
        raise r.fail(f"'{fname}' is absolute; mesh files must be given relative to the scene's folder", oid, "file")
    target = (folder / fname).resolve()  # resolves symlinks too
    if folder not in target.parents:
        raise r.fail(f"'{fname}' points outside the scene's folder {folder}", oid, "file")
    if not target.is_file():
        raise r.fail(f"mesh file '{fname}' not found", oid, "file")
    from .mesh_import import load_mesh_file

    try:
        return load_mesh_file(str(target), scale)
    except PolyhedronError as exc:
        raise r.fail(f"mesh '{fname}' {exc}", oid, "file") from None
    except Exception as exc:  # trimesh raises a variety of errors for unreadable files
        raise r.fail(f"mesh file '{fname}' cannot be read: {exc}", oid, "file") from None
