"""Contact synthesis (report chapter 2 with the finger-to-face search of 6.2.1) (layer: core).

For a target object: its faces' exposed areas; every finger-to-face mapping
(left, right, thumb; two fingers may share a face), weeded and ranked; for each,
the candidate grasp planes (orientation and both approach offsets), the contact
edges on the object grown by the fingertip radius, the focus point and the
contact points and regions.  Every candidate returned has passed the independent
equilibrium certificate.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
import os
import time
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import permutations

import numpy as np
import shapely

from ..errors import InvalidRequestError
from ..geometry import cross_rows
from ..params import param
from ..polyhedron import Polyhedron, _plane_basis
from ..types import ContactCandidate
from ..world import Scene
from . import ahead
from .ahead import MIN_PATCHES as AHEAD_MIN_PATCHES
from .ahead import ReachAhead, spare_core
from .certificate import certify
from .exposure import FaceExposure, PatchGrouping, group_patches, mark_blocked_whole, patch_exposures, rim_exposures, rim_patches
from .grasp_plane import candidate_orientations
from .planar import (
    Edge,
    concave_pair,
    contact_interval,
    focus_concave_approx,
    focus_convex_approx,
    focus_exact,
    force_direction,
    nearly_parallel_contacts,
    parallel_deviation,
    sizes_at,
)

FINGER_ORDER = ("left", "right", "thumb")


@dataclass
class SynthesisConfig:
    """Tunables of the contact synthesizer (SI units)."""

    per_family: int = param(4, "representative planes of a family of grasp planes (the report: 4 to 8)", 2, 12)
    nearly_parallel_deg: float = param(20.0, "force lines within this of their best fit have their focus at infinity, deg",
                                       0.0, 45.0)
    nominal_depth: float = param(0.015, "grasp plane this far in from the approach end of its offset range, m", 0.0, 0.1)
    min_reachable_area: float = 1e-6  # m^2: a patch with less reachable area than this is not used
    max_candidates: int = param(24, "candidates returned per request that asks for none", 1, 200)
    certificate_margin: float = 0.9  # equilibrium forces must lie in cones of this times mu
    patch_cone_deg: float = 10.0  # mesh triangles whose normals lie within this of a patch's form one patch
    max_span: float = 0.12  # m: three contacts further apart than this are beyond the hand
    max_solved_sets: int = 400  # finger-to-patch sets solved at most per request (best-first)
    # On curved patches a set's bound (its patches' diameters) stays well above the regions
    # the certificate's friction lets through (a 70 mm sphere: bounds 14 mm, regions 11 mm),
    # so an exact best-first search would solve every set.  There, solving stops once the
    # sets left could beat the kept candidates by at most this fraction; planar patches
    # (the report's case) are searched exactly.
    curved_region_slack: float = 0.5
    # Work reachable parts out ahead of the search in a helper process when the machine has a
    # core to spare (ahead.py); False keeps the search to one process (a batch worker's).
    reach_ahead: bool = True


@dataclass
class SynthesisResult:
    object_id: str
    candidates: list[ContactCandidate]
    exposures: list[FaceExposure]
    mappings_considered: int = 0
    weeded: dict[str, int] = field(default_factory=dict)
    dropped_by_certificate: int = 0
    reason: str = ""
    seconds: float = 0.0
    sealed: list[int] = field(default_factory=list)  # patches known to lie in a pocket closed all round (this scene's so far)
    patch_cone_deg: float = 0.0  # the cone the target's face patches were grouped in (0: every face its own)
    reached_ahead: int = 0  # patches whose reachable part the helper on the other core worked out (ahead.py)

    def weed(self, why: str) -> None:
        self.weeded[why] = self.weeded.get(why, 0) + 1


def opposition_margins(N: np.ndarray) -> np.ndarray:
    """max over unit w of min_i n_i . w for each normal triple (M, 3, 3): how far the outward
    normals lie inside one half-space; (M,).  See :func:`opposition_margins_gram`."""
    return opposition_margins_gram(np.einsum("mk,mk->m", N[:, 0], N[:, 1]), np.einsum("mk,mk->m", N[:, 0], N[:, 2]),
                                   np.einsum("mk,mk->m", N[:, 1], N[:, 2]))


def opposition_margins_gram(g_ab: np.ndarray, g_ac: np.ndarray, g_bc: np.ndarray) -> np.ndarray:
    """The opposition margin (M,) of unit normal triples given by their pairwise cosines
    (M,) each: max over unit w of min_i n_i . w.

    If it exceeds sin(atan mu) no forces inside the friction cones can sum to zero.  The
    optimum of this smallest-enclosing-cap problem is equidistant from one, two or three of
    the normals, and each candidate's value needs only the cosines: w = n_a gives
    min(g_ab, g_ac); the bisector of n_a and n_b gives min(1 + g_ab, g_ac + g_bc) /
    sqrt(2 + 2 g_ab); the direction with n_i . w equal for all three (w along N^-1 1) gives
    1 / sqrt(1' G^-1 1) = sqrt(det G / 1' adj(G) 1) for the Gram matrix G, which falls to 0
    as the normals become coplanar (w then normal to their plane).  No 3 x 3 solves: the
    enumeration asks this of a few hundred thousand sets per mesh.
    """
    values = [np.minimum(g_ab, g_ac), np.minimum(g_ab, g_bc), np.minimum(g_ac, g_bc)]
    for g_ij, g_ki, g_kj in ((g_ab, g_ac, g_bc), (g_ac, g_ab, g_bc), (g_bc, g_ab, g_ac)):
        length = np.sqrt(np.maximum(2.0 + 2.0 * g_ij, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            values.append(np.where(length > 1e-9, np.minimum(1.0 + g_ij, g_ki + g_kj) / length, -np.inf))
    det = 1.0 + 2.0 * g_ab * g_ac * g_bc - g_ab ** 2 - g_ac ** 2 - g_bc ** 2
    cofactors = (3.0 - g_ab ** 2 - g_ac ** 2 - g_bc ** 2
                 + 2.0 * (g_ac * g_bc - g_ab + g_ab * g_bc - g_ac + g_ab * g_ac - g_bc))  # 1' adj(G) 1
    with np.errstate(divide="ignore", invalid="ignore"):
        values.append(np.where(cofactors > 1e-12, np.sqrt(np.maximum(det, 0.0) / cofactors), -np.inf))
    return np.max(values, axis=0)


class _PlaneFrame:
    """2-D coordinates in a grasp plane: origin (3,), basis e1, e2 (3,)."""

    def __init__(self, a: np.ndarray, offset: float, through: np.ndarray):
        self.a = a
        self.origin = through + (offset - float(a @ through)) * a
        self.e1, self.e2 = _plane_basis(a)

    def to_3d(self, p: np.ndarray) -> np.ndarray:
        return self.origin + p[0] * self.e1 + p[1] * self.e2

    def vec_3d(self, v: np.ndarray) -> np.ndarray:
        return v[0] * self.e1 + v[1] * self.e2


def _contact_edge(face: FaceExposure, frame: _PlaneFrame, radius: float, mu_eff: float) -> Edge | None:
    """Cross-section of the grown face (the face moved out by ``radius``) with the grasp plane."""
    # In Python floats: a few dozen products on 3-vectors, where numpy's per-call cost is
    # most of the synthesizer's time per plane.
    ax, ay, az = frame.a.tolist()
    nx, ny, nz = face.normal.tolist()
    tx, ty, tz = ay * nz - az * ny, az * nx - ax * nz, ax * ny - ay * nx  # along the edge: a x n
    sin2 = tx * tx + ty * ty + tz * tz
    if sin2 < 1e-18:
        return None  # the plane is parallel to the face
    length = math.sqrt(sin2)
    tx, ty, tz = tx / length, ty / length, tz / length
    # The point of the line a.x = c, n.x = d nearest the origin.
    ox, oy, oz = frame.origin.tolist()
    c, d, an = ax * ox + ay * oy + az * oz, face.offset + radius, ax * nx + ay * ny + az * nz
    ka, kn = (c - d * an) / sin2, (d - c * an) / sin2
    x0 = (ka * ax + kn * nx, ka * ay + kn * ny, ka * az + kn * nz)
    # Move onto the face itself to cut its exposed region, then back out.
    (fx, fy, fz), (ux, uy, uz), (vx, vy, vz) = face.origin.tolist(), face.u.tolist(), face.v.tolist()
    px, py, pz = x0[0] - radius * nx - fx, x0[1] - radius * ny - fy, x0[2] - radius * nz - fz
    du, dv = tx * ux + ty * uy + tz * uz, tx * vx + ty * vy + tz * vz
    dl = math.hypot(du, dv)
    segs = face.cut_line(np.array([px * ux + py * uy + pz * uz, px * vx + py * vy + pz * vz]), np.array([du / dl, dv / dl]))
    if not segs:
        return None
    (e1x, e1y, e1z), (e2x, e2y, e2z) = frame.e1.tolist(), frame.e2.tolist()
    mx, my, mz = nx - an * ax, ny - an * ay, nz - an * az  # the face normal's part in the plane
    m1, m2 = mx * e1x + my * e1y + mz * e1z, mx * e2x + my * e2y + mz * e2z
    t1, t2 = tx * e1x + ty * e1y + tz * e1z, tx * e2x + ty * e2y + tz * e2z
    ml, tl = math.hypot(m1, m2), math.hypot(t1, t2)
    qx, qy, qz = x0[0] - ox, x0[1] - oy, x0[2] - oz
    return Edge(np.array([qx * e1x + qy * e1y + qz * e1z, qx * e2x + qy * e2y + qz * e2z]), np.array([t1 / tl, t2 / tl]),
                np.array([m1 / ml, m2 / ml]), np.array(segs), mu_eff)


def _single(edges: list[Edge]) -> int:
    """The finger opposing the other two: its normal agrees least with the others'."""
    score = [sum(edges[i].m @ edges[j].m for j in range(3) if j != i) for i in range(3)]
    return int(np.argmin(score))


def _solve_plane(edges: list[Edge], rank: int, cfg: SynthesisConfig, bound: float):
    """(class, method, focus2d | None, g2d | None, intervals, approx_smallest, exact_smallest) or None."""
    single = _single(edges)
    g = force_direction(edges, single)
    dev = parallel_deviation(edges, single, g)
    pair = None  # the concave pair of edges, when there is one
    if rank == 1 or dev.max() <= math.radians(cfg.nearly_parallel_deg):
        cls = "parallel" if rank == 1 else "nearly_parallel"
        sol = nearly_parallel_contacts(edges, single)
        if sol is not None and sol.smallest > 0:
            return cls, "infinity", None, sol.g, sol.intervals, None, None
    else:
        pair = concave_pair(edges)
        cls = "concave" if pair else "convex"
    approx = focus_concave_approx(edges, pair) if cls == "concave" and pair is not None else focus_convex_approx(edges)
    approx_smallest = float(sizes_at(edges, approx).min()) if approx is not None else 0.0
    exact = focus_exact(edges, bound)
    if exact is None or exact[1] <= 1e-9:
        return None
    f, exact_smallest = exact
    intervals = [contact_interval(e, f) for e in edges]
    return cls, "exact", f, None, intervals, approx_smallest, exact_smallest


@dataclass
class _Context:
    """What every mapping of one target shares: the solid, its patches (``exposures``),
    their normals (P, 3), spreads (P,) rad and narrowed friction coefficients (P,),
    the fingertip radius, the scene's friction and the other objects' solids."""

    solid: Polyhedron
    exposures: list[FaceExposure]
    r: float
    mu: float
    cfg: SynthesisConfig
    centroid: np.ndarray
    object_id: str = ""
    others: list = field(default_factory=list)
    # Per-patch answers of _normal_lines and sealed, kept with the scene's patches so that the
    # walk's later requests (and the rim patches' context) do not ask again.
    lines_of: dict[int, tuple[np.ndarray, np.ndarray] | None] = field(default_factory=dict, repr=False)
    sealed_of: dict[int, bool] = field(default_factory=dict, repr=False)

    def __post_init__(self):
        self.radius = float(np.linalg.norm(self.solid.vertices - self.centroid, axis=1).max())
        self.normals = np.array([e.normal for e in self.exposures]).reshape(-1, 3)
        self.spreads = np.array([e.spread for e in self.exposures])
        self.mus = narrowed_friction(self.mu, self.spreads)
        self.rims = np.array([e.rim for e in self.exposures], dtype=bool)  # (P,) the rim patches
        self._lifted: dict[int, np.ndarray] = {}

    def _normal_lines(self, patches: list[int]) -> dict[int, tuple[np.ndarray, np.ndarray] | None]:
        """For each of ``patches``, a few fingertip centres over it (S, 3) (those over its
        representative point and its outline's corners moved halfway to it) and whether
        each one's line out along the normal meets the target again (S,); None for a rim
        patch or one without area, and on a convex target (no line out of it meets it
        again).  Worked out in one batch per call, once per patch; ``enclosed`` and
        ``sealed`` both read them."""
        todo = [f for f in patches if f not in self.lines_of]
        if todo:
            convex = self.solid.is_convex()
            for f in todo:
                self.lines_of[f] = None
            faces = [] if convex else [f for f in todo if not self.exposures[f].rim and not self.exposures[f].polygon.is_empty]
            if faces:
                uv, which = _patch_samples([self.exposures[f].polygon for f in faces])
                shown = np.asarray(faces)[which]
                if len(shown):
                    E = [self.exposures[f] for f in shown]
                    centres = np.stack([e.to_3d(p) + self.r * e.normal for e, p in zip(E, uv)])
                    hit = self.solid.rays_hit(centres, self.normals[shown])
                    for k, f in enumerate(shown.tolist()):
                        self.lines_of[f] = (centres[k], hit[k])
        return {f: self.lines_of[f] for f in patches}

    def enclosed(self, patches: np.ndarray) -> np.ndarray:
        """Which of ``patches`` (M,) open only onto the target itself, (M,) bool: from each of
        a few fingertip centres over the patch (``_normal_lines``), the line out along the
        normal meets the target again.  The inside of a mug's wall, the floor of a slot: a
        fingertip sphere fits there, but a finger comes in only past the rest of the object,
        and the palm beside the grasp plane cannot take it there.  Never on a convex target
        or a rim patch."""
        patches = np.asarray(patches, dtype=int)
        lines = self._normal_lines(patches.tolist())
        return np.array([line is not None and bool(line[1].all()) for line in (lines[f] for f in patches.tolist())],
                        dtype=bool)

    def sealed(self, f: int) -> bool:
        """Whether patch ``f`` lies in a pocket closed all round: from each of its fingertip
        centres (``_normal_lines``), every line out into the half-space it faces
        (SEALED_DIRECTIONS) meets the target, the table or another object, and some meet the
        target.  The inside of a bowl or a cup standing upside down on the table: a fingertip
        sphere fits there and touches nothing, but no finger can come in.  Never on a convex
        target; worked out once per patch."""
        if f not in self.sealed_of:
            self.settle_sealed(np.array([f]), whole=True)
        return self.sealed_of[f]

    def settle_sealed(self, patches: np.ndarray, whole: bool = False) -> None:
        """Work out ``sealed`` for many patches at once, as far as the lines along their
        normals go (on most patches one of them meets nothing, and that settles it) or, with
        ``whole``, to the end.  The search settles the patches of its sets this way, a few
        hundred on a stepped mesh, before it asks of them one at a time; the other
        directions are asked per patch, as few come to that."""
        todo = [int(f) for f in patches if int(f) not in self.sealed_of]
        lines = self._normal_lines(todo)
        for f in todo:
            if lines[f] is None:
                self.sealed_of[f] = False
        known = [(f, line) for f, line in lines.items() if line is not None]
        if not known:
            return
        shown = np.array([f for f, _ in known], dtype=int)
        centres = np.stack([line[0] for _, line in known])  # (M, S, 3)
        normal_hits = np.stack([line[1] for _, line in known])  # (M, S)
        tilt, turn = np.array(SEALED_DIRECTIONS).T  # (D,) each
        undecided = np.ones(len(shown), dtype=bool)
        meets_target = np.zeros(len(shown), dtype=bool)
        for chosen in (slice(0, 1), slice(1, None)) if whole else (slice(0, 1),):  # the normal first
            rows = np.flatnonzero(undecided)
            if not len(rows):
                break
            n = self.normals[shown[rows]]  # (m, 3)
            if chosen.start == 0:  # SEALED_DIRECTIONS[0] is the normal: its lines are known
                D = n[:, None, :]
                blocked = normal_hits[rows]  # a copy: fancy indexing
            else:
                u, v = (np.array(b) for b in zip(*(_plane_basis(x) for x in n)))
                t, a = tilt[chosen][None, :, None], turn[chosen][None, :, None]
                D = np.cos(t) * n[:, None] + np.sin(t) * (np.cos(a) * u[:, None] + np.sin(a) * v[:, None])  # (m, d, 3)
                blocked = None
            m, d = D.shape[:2]
            origins = np.repeat(centres[rows], d, axis=0)  # a bundle per (patch, direction)
            flat = D.reshape(-1, 3)
            if blocked is None:
                blocked = self.solid.rays_hit(origins, flat)  # (m d, S)
            meets_target[rows] |= blocked.reshape(m, -1).any(axis=1)
            for solid in self.others:
                open_rays = ~blocked.all(axis=1)
                if not open_rays.any():
                    break
                blocked[open_rays] |= solid.rays_hit(origins[open_rays], flat[open_rays])
            closed = blocked.reshape(m, -1).all(axis=1)
            for f in shown[rows[~closed]]:
                self.sealed_of[int(f)] = False
            undecided[rows[~closed]] = False
        if whole:
            for f, meets in zip(shown[undecided], meets_target[undecided]):
                self.sealed_of[int(f)] = bool(meets)

    def lifted_rings(self, f: int) -> np.ndarray:
        """The corners (K, 3) of patch f's reachable part moved out by the fingertip radius along
        its normal: where a fingertip centre on it can be; made once per patch."""
        if f not in self._lifted:
            e = self.exposures[f]
            self._lifted[f] = e.to_3d(np.vstack(e.rings())) + self.r * self.normals[f]
        return self._lifted[f]


ENCLOSED_SAMPLES = 4  # outline corners whose lines out decide, besides the representative point
# Lines out of a fingertip centre that decide whether its patch is sealed off, as (angle from
# the normal, azimuth) rad: the normal, and eight azimuths at 45, 70 and 90 degrees (the last
# along the patch, which finds a deep glass's mouth from the foot of its wall).
SEALED_DIRECTIONS = [(0.0, 0.0)] + [(math.radians(t), 2 * math.pi * k / 8) for t in (45, 70, 90) for k in range(8)]


def _patch_samples(polygons: list) -> tuple[np.ndarray, np.ndarray]:
    """Points (M, 1 + ENCLOSED_SAMPLES, 2) over patch polygons: each one's representative
    point, and corners of its (largest part's) outline spread along it, moved halfway to
    that point; and which of ``polygons`` they are of (M,), those with area."""
    geoms = np.array(polygons, dtype=object)
    parts = shapely.get_parts(geoms, return_index=True)
    part_geoms, owner = parts
    is_poly = (shapely.get_type_id(part_geoms) == shapely.GeometryType.POLYGON) & ~shapely.is_empty(part_geoms)
    part_geoms, owner = part_geoms[is_poly], owner[is_poly]
    # the largest part of each polygon
    order = np.lexsort((-shapely.area(part_geoms), owner))
    first = np.ones(len(order), dtype=bool)
    first[1:] = owner[order][1:] != owner[order][:-1]
    largest, which = part_geoms[order][first], owner[order][first]
    inner = shapely.get_coordinates(shapely.point_on_surface(geoms[which]))
    ring_xy, ring_of = shapely.get_coordinates(shapely.get_exterior_ring(largest), return_index=True)
    counts = np.bincount(ring_of, minlength=len(largest)) - 1  # the closing corner repeats the first
    ok = (counts > 0) & (len(inner) == len(largest))
    if not ok.any():
        return np.zeros((0, 1 + ENCLOSED_SAMPLES, 2)), np.zeros(0, dtype=int)
    starts = np.concatenate([[0], np.cumsum(counts + 1)[:-1]])
    # a fixed count of corners each (a triangle's repeat), so the bundles stack into one array
    pick = starts[:, None] + np.round(np.linspace(0, 1, ENCLOSED_SAMPLES)[None] * np.maximum(counts - 1, 0)[:, None]).astype(int)
    corners = ring_xy[pick[ok]]  # (M, S, 2)
    centre = inner[ok][:, None]
    return np.concatenate([centre, 0.5 * (corners + centre)], axis=1), which[ok]


def narrowed_friction(mu: float, spread) -> np.ndarray:
    """Friction coefficient of a cone narrowed by ``spread`` (rad): tan(atan mu - spread), >= 0.

    A force inside the narrowed cone about a patch's mean normal lies inside the real
    friction cone about any normal within ``spread`` of it.
    """
    return np.tan(np.clip(math.atan(mu) - np.asarray(spread, dtype=float), 0.0, None))


def _cone(scene: Scene, object_id: str, cfg: SynthesisConfig) -> float:
    """The patch cone (rad) of an object: for a mesh its scene's ``patch_cone_deg`` or the
    configured one, 0 (every face its own patch) for polyhedra and boxes.  Every stage reads
    it from the scene, so a request's patch indices mean the same patches in each."""
    target = scene.object(object_id)
    if target.shape != "mesh":
        return 0.0
    return math.radians(cfg.patch_cone_deg if target.patch_cone_deg is None else target.patch_cone_deg)


def face_patches(scene: Scene, object_id: str, config: SynthesisConfig | None = None) -> PatchGrouping:
    """The face patches of an object, once per scene: the first ``n_faces`` patches of
    :func:`patch_grouping`, numbered the same, without its rim patches (which the search
    needs only when no grasp on the faces is found)."""
    cone = _cone(scene, object_id, config or SynthesisConfig())
    cache = scene.__dict__.setdefault("_grouping_cache", {})
    if (object_id, cone, "faces") not in cache:
        cache[(object_id, cone, "faces")] = group_patches(scene.object(object_id).solid, cone)
    return cache[(object_id, cone, "faces")]


def patch_grouping(scene: Scene, object_id: str, config: SynthesisConfig | None = None) -> PatchGrouping:
    """The contact patches of an object (what ``faces`` in a request index), once per scene:
    its face patches, then its rim patches."""
    cone = _cone(scene, object_id, config or SynthesisConfig())
    cache = scene.__dict__.setdefault("_grouping_cache", {})
    if (object_id, cone) not in cache:
        cache[(object_id, cone)] = rim_patches(scene.object(object_id).solid, face_patches(scene, object_id, config))
    return cache[(object_id, cone)]


def _names_rims(scene: Scene, object_id: str, cfg: SynthesisConfig, faces) -> bool:
    """Whether the patches a request names (None: it names none) include a rim patch."""
    return faces is not None and max(faces) >= face_patches(scene, object_id, cfg).n_faces


def _context(scene: Scene, object_id: str, fingertip_radius: float, cfg: SynthesisConfig, rims: bool = False) -> _Context:
    """The shared context of a target, over its face patches or, with ``rims``, its face and
    rim patches; the exposures are made once per scene, object, radius and cone (the wrist
    stage asks again for every adjusted plane), and the two share the face patches'."""
    target = scene.object(object_id)
    others = [o.solid for o in scene.objects if o.id != object_id]
    cache = scene.__dict__.setdefault("_patch_cache", {})
    key = (object_id, round(fingertip_radius, 12), round(_cone(scene, object_id, cfg), 12))
    if key not in cache:
        cache[key] = patch_exposures(target.solid, others, fingertip_radius, face_patches(scene, object_id, cfg))
        mark_blocked_whole(cache[key], others, fingertip_radius)
    exposures = cache[key]
    if rims:
        if key + ("rims",) not in cache:
            cache[key + ("rims",)] = rim_exposures(target.solid, others, fingertip_radius,
                                                   patch_grouping(scene, object_id, cfg))
            mark_blocked_whole(cache[key + ("rims",)], others, fingertip_radius)
        exposures = exposures + cache[key + ("rims",)]
    return _Context(target.solid, exposures, fingertip_radius, scene.friction, cfg, target.solid.centroid(), object_id, others,
                    cache.setdefault(key + ("lines",), {}), cache.setdefault(key + ("sealed",), {}))


def _near(solid, centres: np.ndarray, reach: float):
    """The solid restricted to the triangles that may come within ``reach`` of the centres,
    as a callable giving closest points and distances (exact for those within reach)."""
    c, rad = solid.triangle_spheres()
    d = np.linalg.norm(c[None] - centres[:, None], axis=2).min(axis=0)
    keep = np.flatnonzero(d <= reach + rad)
    if len(keep) == 0:
        keep = np.arange(len(c))
    return lambda pts: solid.closest_points(pts, keep)


def settle_on_surface(solid, centres: np.ndarray, axes: np.ndarray, r: float, iterations: int = 8):
    """Move fingertip centres (3, 3) along their patch normals ``axes`` (3, 3) until each
    sphere of radius r touches the real surface of ``solid``.

    Returns (centres, surface points, outward unit normals at them), each (3, 3); the
    normal is the direction from the point to the centre, which is the surface normal
    on a face and lies in the normal cone on an edge or at a vertex.
    """
    c = np.array(centres, dtype=float)
    # A settled centre moves at most a quarter radius (more is refused by the caller), so
    # the triangles within 2 r of the centres hold every nearest point that matters.
    closest = _near(solid, c, 2 * r)
    p, d = closest(c)
    for _ in range(iterations):
        err = d - r
        if np.all(np.abs(err) < 1e-9):
            break  # p and d are those of c
        c = c - err[:, None] * axes
        p, d = closest(c)
    return c, p, (c - p) / np.maximum(d, 1e-15)[:, None]


def sphere_clearance(solid, others: list, centres: np.ndarray, r: float) -> np.ndarray:
    """Smallest gap (3,) m between each fingertip sphere (centres (3, 3), radius r) and the
    other solids, or how far it sinks into the target (negative), by exact point-triangle
    distances: the check of a settled contact, which the plane-based regions only approximate."""
    _, d_t = _near(solid, centres, 2 * r)(centres)
    gap = np.where(solid.contains(centres), -d_t - r, d_t - r)
    for o in others:
        _, d = _near(o, centres, 2 * r)(centres)
        gap = np.minimum(gap, np.where(o.contains(centres), -d - r, d - r))
    return gap


def _facing_gaps(ctx: _Context, patches: np.ndarray, others: np.ndarray | None = None,
                 corners: dict | None = None) -> np.ndarray:
    """Lower bounds (U, V), m, on the distance between any point of patch i of ``patches``
    (U,) and any point of patch j of ``others`` (V,) (default: ``patches``): how far apart
    their surfaces lie along the normal of either (a projection onto a unit vector shortens
    every distance).  Exact over the patches' own triangles (a linear function's extremes
    over them are at their corners).  Two long sides of a book 150 mm apart: their bounding
    circles overlap, these gaps do not.  ``corners`` keeps each patch's corner vertices
    between calls."""
    solid = ctx.solid
    corners = {} if corners is None else corners

    def extents(ps: np.ndarray):
        # every patch's corners (K, 3), grouped by patch from ``starts``, and each patch's
        # least and most along its own normal
        for p in ps.tolist():
            if p not in corners:
                corners[p] = np.unique(np.concatenate([solid.faces[f] for f in ctx.exposures[p].faces]))
        own = [corners[p] for p in ps.tolist()]
        V = solid.vertices[np.concatenate(own)]
        counts = np.array([len(c) for c in own])
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        along_own = np.einsum("ij,ij->i", np.repeat(ctx.normals[ps], counts, axis=0), V)
        return V, starts, np.minimum.reduceat(along_own, starts), np.maximum.reduceat(along_own, starts)

    def separations(ps, qs_V, qs_starts, own_lo, own_hi):
        # separation of each patch of qs from each patch of ps along the normal of the latter
        along = ctx.normals[ps] @ qs_V.T  # (|ps|, K)
        lo = np.minimum.reduceat(along, qs_starts, axis=1)
        hi = np.maximum.reduceat(along, qs_starts, axis=1)
        return np.maximum(lo - own_hi[:, None], own_lo[:, None] - hi)

    patches = np.asarray(patches, dtype=int)
    V_p, starts_p, lo_p, hi_p = extents(patches)
    if others is None:
        along = separations(patches, V_p, starts_p, lo_p, hi_p)
        return np.maximum(np.maximum(along, along.T), 0.0)
    others = np.asarray(others, dtype=int)
    V_q, starts_q, lo_q, hi_q = extents(others)
    along_p = separations(patches, V_q, starts_q, lo_p, hi_p)  # (U, V) along the normals of patches
    along_q = separations(others, V_p, starts_p, lo_q, hi_q)  # (V, U) along the normals of others
    return np.maximum(np.maximum(along_p, along_q.T), 0.0)


def _outline_points(face: FaceExposure, exposed: bool = False) -> np.ndarray:
    """Boundary points (K, 2) of the whole patch (reachable or not), or of its reachable part."""
    geom = face.exposed if exposed else face.polygon
    polys = [g for g in getattr(geom, "geoms", [geom]) if g.geom_type == "Polygon" and not g.is_empty]
    if not polys:
        return np.zeros((0, 2))
    return np.vstack([np.asarray(g.exterior.coords) for g in polys])


def _diameter(face: FaceExposure, exposed: bool = False) -> float:
    """Largest distance between two points of the patch (or, with ``exposed``, of its
    reachable part), m (0 if empty): an upper bound on the size of any contact region on it."""
    P = _outline_points(face, exposed)
    return _farthest_apart(P, P) if len(P) >= 2 else 0.0


def _diameters(exposures: list[FaceExposure]) -> np.ndarray:
    """:func:`_diameter` of every patch (P,), m, in a few numpy calls over all their corners
    (a scan's forty thousand patches one by one took a second).  A hole's corners lie inside
    the outline's hull, so taking them too changes no largest distance."""
    if not exposures:
        return np.zeros(0)
    polygons = np.array([e.polygon for e in exposures], dtype=object)
    xy, owner = shapely.get_coordinates(polygons, return_index=True)
    counts = np.bincount(owner, minlength=len(exposures))
    # (lines left by a repair, and outlines of many corners, one at a time as before)
    alone = ~np.isin(shapely.get_type_id(polygons), (shapely.GeometryType.POLYGON, shapely.GeometryType.MULTIPOLYGON))
    alone |= counts > 64
    keep = ~alone[owner]
    xy, owner = xy[keep], owner[keep]
    counts = np.bincount(owner, minlength=len(exposures))
    first = np.cumsum(counts) - counts
    # every ordered pair of corners of one patch: (sum of counts^2) pairs
    pairs_of = np.repeat(np.arange(len(exposures)), counts * counts)
    start = np.repeat(np.cumsum(counts * counts) - counts * counts, counts * counts)
    k = np.arange(len(pairs_of)) - start
    c = counts[pairs_of]
    i, j = first[pairs_of] + k // np.maximum(c, 1), first[pairs_of] + k % np.maximum(c, 1)
    d = np.sqrt(((xy[i] - xy[j]) ** 2).sum(-1))
    out = np.zeros(len(exposures))
    if len(d):
        np.maximum.at(out, pairs_of, d)  # (a patch of one corner pairs it with itself: 0)
    for f in np.flatnonzero(alone).tolist():
        out[f] = _diameter(exposures[f])
    return out


def _farthest_apart(A: np.ndarray, B: np.ndarray) -> float:
    """The largest distance between a point of A (K, d) and one of B (L, d); 0 when either is empty."""
    if not len(A) or not len(B):
        return 0.0
    return float(np.sqrt(((A[:, None, :] - B[None, :, :]) ** 2).sum(-1)).max())


@dataclass
class _PlaneJob:
    """One grasp plane of a finger-to-patch set (an orientation and the side the palm comes
    from) not solved yet, with an upper bound (m) on the smallest region it can give."""

    bound: float
    a: np.ndarray
    label: str
    mu_eff: np.ndarray
    side: float
    offset: float
    widths: np.ndarray  # (3,) m: each patch's reachable part along its contact edge
    edges: list = field(default_factory=lambda: [None] * 3)  # the contact edges cut so far
    frame: _PlaneFrame | None = None  # the plane's 2-D coordinates, once an edge is cut


def _beats(bound: float, floor: float | None) -> bool:
    """Whether a region bound (m) may still reach the floor: ``floor`` is the need-th kept
    candidate's smallest region rounded as ``ContactCandidate.rank_key`` rounds it, or None
    (nothing can be ruled out).  1 nm covers the rounding of the regions' own arithmetic."""
    return floor is None or round(bound + 1e-9, 6) >= floor


class _SetSolution:
    """The candidates of one finger-to-patch set, solved plane by plane as the ranking needs them.

    A candidate's smallest region is at most the shortest of its three contact edges'
    longest pieces (every region lies in one piece of its edge), and a piece at most the
    width of its patch's reachable part along the edge.  On meshes the ranking's bound for
    a set (its patches' diameters) is far above what the set gives, while these bounds are
    mostly met: over twelve evaluation meshes the smallest region equalled the shortest
    piece in most solved planes.  So ``advance`` solves only the planes whose bound reaches
    the floor the search has come to, and the rest wait (``bound``) with their set back in
    the queue; the ranking is the same as if every plane had been solved.
    """

    def __init__(self, mapping, priority: int, ctx: _Context, planes=None, sides=(1.0, -1.0)):
        self.mapping, self.priority, self.ctx = tuple(mapping), priority, ctx
        cfg = ctx.cfg
        idx = list(mapping)
        self.N = N = ctx.normals[idx]
        mu = ctx.mus[idx]  # (3,) friction narrowed by each patch's normal spread
        # Candidates on curved or rim patches are settled onto the real surface before certifying.
        self.curved = bool(ctx.spreads[idx].max() > 0 or ctx.rims[idx].any())
        self.rank, orientations, self.lw = candidate_orientations(float(mu.min()), N, cfg.per_family)
        if planes is not None:
            orientations = planes
        self.found: list[ContactCandidate] = []
        self.pending: list[_PlaneJob] = []
        # Where a fingertip centre can be on each patch: its reachable outline moved out by r.
        lifted = [ctx.lifted_rings(f) for f in mapping]
        if not orientations:
            return
        # Every plane at once (O planes): each edge's effective friction (3, O), the heights
        # over which the plane cuts all three lifted patches, and the width of each patch's
        # reachable part along its edge, the line a x n_i (O, 3).
        A = np.array([a for a, _ in orientations])
        cos_n = np.abs(N @ A.T)  # each normal against each plane normal
        mu_eff_all = np.sqrt(np.clip(mu[:, None] * mu[:, None] * np.clip(1.0 - cos_n * cos_n, 0.0, 1.0) - cos_n * cos_n, 0.0, None))
        heights = [V @ A.T for V in lifted]  # (K_i, O)
        lo = np.max([h.min(axis=0) for h in heights], axis=0)
        hi = np.min([h.max(axis=0) for h in heights], axis=0)
        along = cross_rows(A[:, None, :], N[None, :, :])  # (O, 3, 3)
        length = np.sqrt((along * along).sum(axis=2))  # (O, 3)
        all_widths = np.full((len(A), 3), math.inf)
        for i, V in enumerate(lifted):
            ok = length[:, i] > 1e-9
            s = V @ (along[:, i, :] / np.where(ok, length[:, i], 1.0)[:, None]).T  # (K_i, O)
            all_widths[:, i] = np.where(ok, s.max(axis=0) - s.min(axis=0), math.inf)
        for k, (a, label) in enumerate(orientations):
            mu_eff = mu_eff_all[:, k]
            if mu_eff.min() <= 1e-9 or hi[k] - lo[k] < 1e-4:
                continue
            widths = all_widths[k]  # along each edge, the patch's reachable part is at most this wide
            for side in sides:
                depth = min(cfg.nominal_depth, (hi[k] - lo[k]) / 2)
                offset = float(hi[k] - depth if side > 0 else lo[k] + depth)
                self.pending.append(_PlaneJob(float(widths.min()), a, label, mu_eff, side, offset, widths))

    @property
    def bound(self) -> float:
        """The best smallest region a plane not solved yet may give, m (-inf when none waits)."""
        return max((job.bound for job in self.pending), default=-math.inf)

    def advance(self, floor: float | None) -> list[ContactCandidate]:
        """Solve the waiting planes whose bound reaches ``floor`` (see :func:`_beats`); the
        new candidates, also appended to ``found``."""
        ctx, r = self.ctx, self.ctx.r
        new, waiting = [], []
        for job in self.pending:
            if not _beats(job.bound, floor):
                waiting.append(job)
                continue
            # The edges are cut narrowest patch first, and the plane waits as soon as its
            # bound (now through an edge's longest piece) falls below the floor.
            if job.frame is None:
                job.frame = _PlaneFrame(job.a, job.offset, ctx.centroid)
            frame = job.frame
            missed = False
            for i in np.argsort(job.widths, kind="stable"):
                if job.edges[i] is not None:
                    continue
                edge = _contact_edge(ctx.exposures[self.mapping[i]], frame, r, float(job.mu_eff[i]))
                if edge is None:
                    missed = True  # the plane misses a patch: no candidate
                    break
                job.edges[i] = edge
                job.bound = min(job.bound, float((edge.segs[:, 1] - edge.segs[:, 0]).max()))
                if not _beats(job.bound, floor):
                    break
            if missed:
                continue
            if not _beats(job.bound, floor):
                waiting.append(job)
                continue
            cand = self._solve(job)
            if cand is not None:
                new.append(cand)
        self.pending = waiting
        self.found.extend(new)
        return new

    def _solve(self, job: _PlaneJob) -> ContactCandidate | None:
        ctx, r, N, edges = self.ctx, self.ctx.r, self.N, job.edges  # all three cut by advance()
        sol = _solve_plane(edges, self.rank, ctx.cfg, bound=20 * ctx.radius + 1.0)
        if sol is None:
            return None
        cls, method, f2, g2, intervals, approx_s, exact_s = sol
        frame = job.frame
        assert frame is not None
        # frame.to_3d(e.point(s)) at both ends of each interval, in Python floats (the same
        # elementwise products and sums as the numpy expressions)
        o, e1, e2 = frame.origin.tolist(), frame.e1.tolist(), frame.e2.tolist()
        ends = []
        for e, interval in zip(edges, intervals):
            (px, py), (tx, ty) = e.P.tolist(), e.t.tolist()
            for s_ in interval:
                u_, v_ = px + float(s_) * tx, py + float(s_) * ty
                ends.append([o[k] + u_ * e1[k] + v_ * e2[k] for k in range(3)])
        regions = np.array(ends).reshape(3, 2, 3)
        if not np.all(np.isfinite(regions)):
            return None
        regions = apart_in_regions(regions, 2 * r)
        sizes = np.linalg.norm(regions[:, 1] - regions[:, 0], axis=1)
        if sizes.min() <= 1e-6:
            return None
        centres = regions.mean(axis=1)
        alpha_best, leeway_best = self.lw.best
        return ContactCandidate(
            ctx.object_id, self.mapping, cls, method, job.label, job.a.copy(), float(job.offset), job.side * job.a,
            None if f2 is None else frame.to_3d(f2), None if g2 is None else frame.vec_3d(g2),
            centres - r * N, centres, -N.copy(), regions, sizes, job.mu_eff.copy(),
            float(leeway_best), self.lw.axis(alpha_best), approx_s, exact_s,
            priority=self.priority if method == "infinity" else 1, leeway_curve=self.lw, on_surface=not self.curved)


# Why solved candidates were refused; the result's reason lists them when none is left.
OPPOSE_KEY = "faces cannot oppose (normals within one half-space past the friction angle)"
TIPS_OVERLAP = "two fingertip spheres would overlap (centres closer than two radii)"
NOT_ENUMERATED = "mappings never enumerated (each holds a patch smaller than every set the search came down to)"
TIPS_OVERLAP_EVERYWHERE = "sets whose fingertips would overlap wherever on the patches they touch (not solved)"
NO_PLANE_CUTS = "no grasp plane cuts all three faces with contact segments"
PATCH_BULGES = "the patch bulges too far from its plane at a contact"
SETTLED_SINKS = "a settled fingertip sphere sinks into the target or touches another object"
NO_SURFACE = "a fingertip found no surface to settle on"
SEALED_KEY = ("patches in a pocket closed all round (no line out of a fingertip centre there misses the target, "
              "the table and the other objects)")
GEOMETRY_FAILED = "patches whose blocked set the 2-D geometry could not work out (taken as unreachable)"
WIDENED = "search again over twice as many of the largest patches, the first finding none (bounded search)"
WIDEN_CAPS = 2  # how many times as many of the largest patches the second search takes
MAX_BOUNDED_SETS = 4  # sets bounded by their grasp planes before solving, at most, per set of the budget
SOLVE_REFUSALS = (TIPS_OVERLAP, NO_PLANE_CUTS, PATCH_BULGES, SETTLED_SINKS, NO_SURFACE)


def _closest_pair(centres: np.ndarray) -> float:
    """Smallest distance between two of the three fingertip centres (3, 3), m."""
    # in Python floats: the same sums of squares in the same order as np.linalg.norm
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = centres.tolist()

    def dist(dx: float, dy: float, dz: float) -> float:
        return math.sqrt(dx * dx + dy * dy + dz * dz)

    return min(dist(ax - bx, ay - by, az - bz), dist(ax - cx, ay - cy, az - cz), dist(bx - cx, by - cy, bz - cz))


# Where along its region each fingertip may be put to keep the spheres apart: fractions of
# the region from its first end (eighths).
_ALONG = np.linspace(0.0, 1.0, 9)


def apart_in_regions(regions: np.ndarray, two_r: float) -> np.ndarray:
    """The regions (3, 2, 3) (each a segment of fingertip centres, m) the contacts are given:
    their own when the spheres (of radius two_r / 2) clear each other at the middles, else
    pieces of them centred on places where the spheres clear, chosen on a grid of eighths
    along each region so that the smallest piece is as long as it can be; the regions
    unchanged when no such place leaves a piece (the candidate is then refused for overlap).

    Each contact of the report (2.3) may lie anywhere in its own region, so a piece of a
    region is a region too, and a piece centred on the contact is what the contact can err
    by either way: the ranking takes the smallest piece, as it takes the smallest region.
    On a thin standing cylinder two fingers on neighbouring facets have regions side by side
    along the axis: their middles put the spheres into each other, one above the other they
    clear."""
    mid = regions.mean(axis=1)
    if _closest_pair(mid) >= two_r - 1e-9:
        return regions
    a, d = regions[:, 0], regions[:, 1] - regions[:, 0]  # (3, 3) each
    P = a[:, None, :] + _ALONG[None, :, None] * d[:, None, :]  # (3, 9, 3): each finger's places
    # Each pair's distances over its two fingers' places (9, 9); a place of all three clears
    # when all three pairs do.
    D01 = np.linalg.norm(P[0][:, None] - P[1][None], axis=2)
    D02 = np.linalg.norm(P[0][:, None] - P[2][None], axis=2)
    D12 = np.linalg.norm(P[1][:, None] - P[2][None], axis=2)
    clear = (D01[:, :, None] >= two_r - 1e-9) & (D02[:, None, :] >= two_r - 1e-9) & (D12[None, :, :] >= two_r - 1e-9)
    half = np.minimum(_ALONG, 1.0 - _ALONG)  # (9,): how far a piece reaches either way, of the region
    piece = 2 * half[None, :] * np.linalg.norm(d, axis=1)[:, None]  # (3, 9), m
    smallest = np.minimum(np.minimum(piece[0][:, None, None], piece[1][None, :, None]), piece[2][None, None, :])
    total = piece[0][:, None, None] + piece[1][None, :, None] + piece[2][None, None, :]
    ok = clear & (smallest > 1e-6)
    if not ok.any():
        return regions
    # The largest smallest piece; of those, the largest pieces in all (a finger that need not
    # move keeps its whole region), then the first (the places run from the regions' first ends).
    score = np.where(ok, np.round(smallest, 9), -np.inf)
    best = ok & (score == score.max())
    i, j, k = np.unravel_index(int(np.argmax(np.where(best, total, -np.inf))), ok.shape)
    t = np.array([_ALONG[i], _ALONG[j], _ALONG[k]])
    h = np.array([half[i], half[j], half[k]])
    centre = a + t[:, None] * d
    return np.stack([centre - h[:, None] * d, centre + h[:, None] * d], axis=1)


def settled(cand: ContactCandidate, ctx: _Context) -> str:
    """Put a candidate on a nearly planar patch onto the real surface, in place; the
    reason it cannot be used, or "" when it can.  A candidate whose fingertip spheres
    would overlap each other is refused here too, planar or not.

    Each fingertip moves along its patch normal until its sphere touches the real
    surface, and the candidate takes the real normal there; the certificate then
    decides on those.  Done only for the candidates the ranking reaches (settling
    moves every region of a candidate by one offset, so it leaves the ranking as it is).
    """
    r = ctx.r
    if _closest_pair(cand.centres) < 2 * r - 1e-9:
        # Two fingertip spheres this close would overlap: no hand can put them there (the
        # push-out holds the fingertips, so it could only fail after 60 iterations).
        # Touching spheres are allowed, as the report's thirds of a chord of 6 r give.
        return TIPS_OVERLAP
    if cand.on_surface:
        return ""
    # A relabelled copy of a canonical candidate takes the canonical one's settling in its own
    # row order: settling works row by row, so those are the copy's own numbers; the orderings
    # of a set, and the walk's later requests for more, settle it once.
    canonical, slot = cand.__dict__.get("_canonical", (cand, [0, 1, 2]))
    if "_settled" not in canonical.__dict__:
        canonical.__dict__["_settled"] = _settle(canonical, ctx)
    done = canonical.__dict__["_settled"]
    if isinstance(done, str):
        return done
    new_centres, points, outward = (x[slot] for x in done)
    cand.regions = cand.regions + (new_centres - cand.centres)[:, None, :]
    cand.centres, cand.points, cand.normals = new_centres, points, -outward
    cand.on_surface = True
    return ""


def _settle(cand: ContactCandidate, ctx: _Context) -> str | tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The settled fingertip centres, surface points and outward normals (3, 3) each of a
    candidate (which it leaves as it is), or the reason it cannot be settled."""
    r = ctx.r
    new_centres, points, outward = settle_on_surface(ctx.solid, cand.centres, -cand.normals, r)
    if not (np.all(np.isfinite(new_centres)) and np.all(np.isfinite(points))):
        return NO_SURFACE
    if np.max(np.linalg.norm(new_centres - cand.centres, axis=1)) > 0.25 * r:
        return PATCH_BULGES
    if sphere_clearance(ctx.solid, ctx.others, new_centres, r).min() < -1e-3 * r:
        return SETTLED_SINKS
    return new_centres, points, outward


def _relabelled(cands: list[ContactCandidate], mapping, out: list) -> None:
    """Append to ``out`` the candidates of a canonical (sorted) set with their rows
    relabelled for ``mapping``, one of its orderings.

    Stability depends on where the contacts are, not on which finger makes them, so
    the mappings (A, A, B), (A, B, A) and (B, A, A) share one solution.
    """
    order = sorted(range(3), key=lambda i: (mapping[i], i))
    # row i of the relabelled candidate is row slot[i] of the canonical one
    slot = [0] * 3
    for k, i in enumerate(order):
        slot[i] = k
    for c in cands:
        copy = dataclasses.replace(
            c, faces=tuple(mapping), points=c.points[slot], centres=c.centres[slot], normals=c.normals[slot],
            regions=c.regions[slot], region_sizes=c.region_sizes[slot], effective_friction=c.effective_friction[slot])
        copy.__dict__["_canonical"] = (c, slot)  # settled() settles the canonical candidate once for all its copies
        out.append(copy)


def contacts_in_plane(scene: Scene, object_id: str, fingertip_radius: float, faces, plane_normal: np.ndarray,
                      approach_from: np.ndarray, config: SynthesisConfig | None = None) -> ContactCandidate | None:
    """The certified candidate of one mapping in one given plane orientation, approached from
    the side of ``approach_from``, or None (report 3.4: contacts in an adjusted grasp plane)."""
    cfg = config or SynthesisConfig()
    ctx = _context(scene, object_id, fingertip_radius, cfg, rims=_names_rims(scene, object_id, cfg, faces))
    a = np.asarray(plane_normal, float) / np.linalg.norm(plane_normal)
    side = 1.0 if a @ approach_from >= 0 else -1.0
    for cand in _SetSolution(tuple(faces), 1, ctx, planes=[(a, "adjusted")], sides=(side,)).advance(None):
        if _settled_and_certified(cand, ctx, cfg):
            return cand
    return None


def _settled_and_certified(cand: ContactCandidate, ctx: _Context, cfg: SynthesisConfig) -> bool:
    """Whether ``cand``, settled onto the real surface (:func:`settled`), passes the
    equilibrium certificate; its certificate, residual and ``certified`` are set from it.
    The search's own test (in ``_search``) also shares certificates between relabelled
    candidates and counts what it drops."""
    if settled(cand, ctx):
        return False
    cert = certify(cand.points, cand.normals, ctx.mu, ctx.centroid, ctx.radius, cfg.certificate_margin)
    cand.certificate, cand.residual, cand.certified = cert, cert.residual, cert.equilibrium
    return cert.equilibrium


def _nearest_on_segments(segments: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The point (K, 3) of each segment (K, 2, 3) nearest x (3,)."""
    a, b = segments[:, 0], segments[:, 1]
    ab = b - a
    t = np.clip(np.einsum("kj,kj->k", x - a, ab) / np.maximum(np.einsum("kj,kj->k", ab, ab), 1e-30), 0.0, 1.0)
    return a + t[:, None] * ab


DRAWN_IN_FRACTIONS = (1.0, 0.5)  # of the way to the drawn-in centres: all of it, else half


def contacts_drawn_in(scene: Scene, object_id: str, fingertip_radius: float, cand: ContactCandidate,
                      config: SynthesisConfig | None = None) -> ContactCandidate | None:
    """The candidate with its fingertip centres moved along their contact regions towards
    one another, or None when that moves none of them by a millimetre or leaves no certified
    contacts.  Every point of a region holds the grasp (chapter 2: the regions are chosen so),
    and the report takes their middles; on a long object the middles of the outer thirds lie
    two thirds of its length apart, beyond the fingers' reach, while the regions' inner ends
    are a third apart.  Each centre goes to the point of its region nearest the centres'
    mean, three times over; the fingertips are then settled onto the real surface and the
    contacts certified again (and, if the spheres would overlap or the certificate fails, the
    same half way)."""
    cfg = config or SynthesisConfig()
    ctx = _context(scene, object_id, fingertip_radius, cfg, rims=_names_rims(scene, object_id, cfg, cand.faces))
    drawn = cand.centres.copy()
    for _ in range(3):
        drawn = _nearest_on_segments(cand.regions, drawn.mean(axis=0))
    if np.linalg.norm(drawn - cand.centres, axis=1).max() < 1e-3:
        return None
    curved = bool(ctx.spreads[list(cand.faces)].max() > 0)
    for fraction in DRAWN_IN_FRACTIONS:
        centres = cand.centres + fraction * (drawn - cand.centres)
        moved = dataclasses.replace(cand, centres=centres, points=centres + fingertip_radius * cand.normals,
                                    on_surface=not curved, certificate=None, residual=float("nan"), certified=False)
        if _settled_and_certified(moved, ctx, cfg):
            return moved
    return None


def _preferred_sets_gram(g_ab: np.ndarray, g_ac: np.ndarray, g_bc: np.ndarray, cfg: SynthesisConfig) -> np.ndarray:
    """Whether each unit normal triple, given by its pairwise cosines (S,) each, is a
    preferred configuration (6.2.1): two opposing nearly parallel faces, or two nearly
    parallel faces opposing a third; (S,) bool.

    The single finger (the one whose normal agrees least with the other two) gets the sign
    -1, the others +1; every signed normal must lie within ``nearly_parallel_deg`` of their
    mean direction g = sum_i s_i n_i.  Without the (S, 3, 3) normals: n_i . g = h_i =
    sum_j s_j g_ij and |g|^2 = sum_i s_i h_i, so signed normal i's cosine to g is
    s_i h_i / |g|."""
    single = np.argmin(np.stack([g_ab + g_ac, g_ab + g_bc, g_ac + g_bc], axis=1), axis=1)  # the first on a tie
    s_a, s_b, s_c = (np.where(single == k, -1.0, 1.0) for k in range(3))
    h_a = s_a + s_b * g_ab + s_c * g_ac
    h_b = s_a * g_ab + s_b + s_c * g_bc
    h_c = s_a * g_ac + s_b * g_bc + s_c
    signed = np.minimum(np.minimum(s_a * h_a, s_b * h_b), s_c * h_c)
    length = np.sqrt(np.maximum(s_a * h_a + s_b * h_b + s_c * h_c, 1e-24))
    return np.degrees(np.arccos(np.clip(signed / length, -1, 1))) <= cfg.nearly_parallel_deg


def _rank_order(sets: np.ndarray, bounds: np.ndarray) -> np.ndarray:
    """The order (S,) of canonical sets (S, 3) by their bounds (S,), highest first, and on a
    tie by their kind ((a, a, b), then (a, b, b), then (a, b, c)) and patches: the order
    the enumeration of every set at once gives (the pairs of patches, then the triples,
    each in the order of their patches), whatever tiers the sets came in."""
    kind = np.where(sets[:, 0] == sets[:, 1], 0, np.where(sets[:, 1] == sets[:, 2], 1, 2))
    return np.lexsort((sets[:, 2], sets[:, 1], sets[:, 0], kind, -bounds))


class _Enumeration:
    """The canonical finger-to-patch sets (a <= b <= c) of one target per group (preferred
    configurations of 6.2.1 or not), with their bounds, enumerated tier by tier as a search
    comes down to them.

    A set's bound is the smallest of its patches' diameters, each shared among the fingers
    on it.  Patches are taken largest first: the first tier holds the FIRST_TIER largest,
    each later one TIER_GROWTH times as many as all before it.  A set holding a patch
    outside the tiers enumerated so far has a bound of at most that patch's diameter (the
    ``threshold``), so a search takes every set above the threshold before any other, and
    asks for the next tier (:meth:`expand`) only when what it has left has come down to it.
    On a mesh of hundreds of patches whose ranking stops among its largest fifty, the sets
    among those are all that is enumerated.  The order a search sees is that of enumerating
    every tier at once (:func:`_rank_order`).

    Each tier's sets pass the same tests: within the hand's span (bounding spheres of the
    patches' outlines, and their faces' separation along their normals), then the normals'
    cap test against the narrowed friction cones.  Whether a patch is reachable (its exact
    2-D blocked set, the costly part) is decided only when a set on it comes up.  The
    enumeration is bounded: pairs of patches (the (a, a, b) and (a, b, b) sets) among the
    largest ``k_pairs`` (MAX_PAIR_SETS worth), three distinct patches among the largest
    ``k_triples`` (MAX_TRIPLE_SETS worth); a set left out holds a patch smaller than every
    patch kept.  Cost: O(K^3) for the K largest patches the ranking reaches (K <= 98 for the
    triples, 283 for the pairs), then a constant per set solved and per patch reached.
    """

    FIRST_TIER = 48
    TIER_GROWTH = 4 / 3

    def __init__(self, ctx: _Context, diameters: np.ndarray, cfg: SynthesisConfig, rims_only: bool,
                 max_pair_sets: int, max_triple_sets: int, faces=None):
        self.ctx, self.cfg, self.rims_only, self.diameters = ctx, cfg, rims_only, diameters
        self.n_mult = 0  # ordered mappings of the sets enumerated
        self.refused = 0  # of those, refused by the cap test
        self.faces_only = 0  # ordered mappings the rim search leaves to the face search (within the span, not in n_mult)
        self.bounds: dict[bool, np.ndarray] = {True: np.zeros(0), False: np.zeros(0)}
        self.sets: dict[bool, np.ndarray] = {True: np.zeros((0, 3), dtype=int), False: np.zeros((0, 3), dtype=int)}
        self._corners: dict = {}
        if faces is not None:
            self.candidates = np.array(sorted(set(faces)))
            self.small = self.beyond_caps = self.k_pairs = self.k_triples = 0
            self.ranked, self.done = self.candidates[:0], 0
            for want, (bounds, sets) in self._classify(np.array([sorted(faces)]), np.array([1])).items():
                self.bounds[want], self.sets[want] = bounds, sets
            return
        areas = np.array([e.area for e in ctx.exposures])
        # (a patch every fingertip over which cuts a convex solid is unreachable, known at once)
        blocked = np.array([e.blocked_whole for e in ctx.exposures], dtype=bool)
        self.candidates = np.flatnonzero((areas >= cfg.min_reachable_area) & ~blocked)
        self.small = len(ctx.exposures) - len(self.candidates)
        by_size = self.candidates[np.argsort(-diameters[self.candidates], kind="stable")]
        U = len(by_size)
        self.k_pairs = min(U, int(math.sqrt(max_pair_sets)) + 1)
        self.k_triples = min(U, int(round((6 * max_triple_sets) ** (1 / 3))) + 1)
        self.beyond_caps = U - self.k_pairs
        self.ranked = by_size[:self.k_pairs]  # the patches the sets are made of, largest first
        self.done = 0  # the first ``done`` of them are enumerated
        # the span test's data of the patches enumerated, in their order in ``ranked``
        self._centre, self._rad = np.zeros((0, 3)), np.zeros(0)
        self._near = np.zeros((0, 0), dtype=bool)

    @property
    def threshold(self) -> float:
        """The largest bound a set not yet enumerated may have, m (-inf once all are)."""
        return float(self.diameters[self.ranked[self.done]]) if self.done < len(self.ranked) else -math.inf

    @staticmethod
    def _mappings(P: int, T: int) -> int:
        """Ordered finger-to-patch mappings, near or not, of two fingers on one of P patches
        and one on another, and of three on three distinct patches of T."""
        return P * (P - 1) * 3 + T * (T - 1) * (T - 2)

    def left_out(self) -> bool:
        """Whether the caps left patches out of some sets (the bounded search)."""
        return self.beyond_caps > 0 or self.k_triples < self.k_pairs

    @property
    def all_mappings(self) -> int:
        """The ordered mappings within the caps (SynthesisResult.mappings_considered)."""
        return self._mappings(self.k_pairs, self.k_triples)

    @property
    def enumerated_mappings(self) -> int:
        """The ordered mappings among the patches enumerated so far, near or not."""
        return self._mappings(min(self.done, self.k_pairs), min(self.done, self.k_triples))

    def expand(self) -> dict | None:
        """Enumerate the next tier: {group: (bounds (S,), sets (S, 3))} of its sets that pass
        the tests, each in rank order; None when every tier is enumerated."""
        lo = self.done
        hi = min(len(self.ranked), max(self.FIRST_TIER, math.ceil(lo * self.TIER_GROWTH)))
        if hi <= lo:
            return None
        ctx, span = self.ctx, self.cfg.max_span
        new, top = self.ranked[lo:hi], self.ranked[:hi]
        pts = [ctx.exposures[f].to_3d(_outline_points(ctx.exposures[f])) for f in new]
        centre = np.array([p.mean(axis=0) for p in pts]).reshape(-1, 3)
        rad = np.array([np.linalg.norm(p - c, axis=1).max() for p, c in zip(pts, centre)])
        self._centre, self._rad = np.concatenate([self._centre, centre]), np.concatenate([self._rad, rad])
        # the new patches against all enumerated ones (themselves too)
        gap = np.linalg.norm(centre[:, None] - self._centre[None], axis=2) - rad[:, None] - self._rad[None]
        block = (gap <= span) & (_facing_gaps(ctx, new, top, self._corners) <= span)
        block[np.arange(hi - lo), lo + np.arange(hi - lo)] = False
        near = np.zeros((hi, hi), dtype=bool)
        near[:lo, :lo] = self._near
        near[lo:, :] = block
        near[:, lo:] = block.T
        self._near = near
        self.done = hi
        out = []
        # pairs of patches with one new: ranks i < j, j new
        ii, jj = np.nonzero(np.triu(near, 1)[:, lo:])
        if len(ii):
            p, q = top[ii], top[lo + jj]
            a, b = np.minimum(p, q), np.maximum(p, q)
            out.append(np.stack([a, a, b], axis=1))
            out.append(np.stack([a, b, b], axis=1))
        # three distinct patches among the largest k_triples, one of them new: ranks i < j < k, k new
        T = min(hi, self.k_triples)
        if T > lo:
            sub = np.triu(near[:T, :T], 1)
            a, b, c = np.nonzero(sub[:, :, None] & sub[None, :, lo:T] & sub[:, None, lo:T])
            if len(a):
                out.append(np.sort(top[np.stack([a, b, lo + c], axis=1)], axis=1))
        sets = np.concatenate(out) if out else np.zeros((0, 3), dtype=int)
        mult = np.where(sets[:, 1] == sets[:, 0], 3, np.where(sets[:, 1] == sets[:, 2], 3, 6))
        if self.rims_only and len(sets):  # the sets of face patches alone were searched already
            with_rim = ctx.rims[sets].any(axis=1)
            self.faces_only += int(mult[~with_rim].sum())
            sets, mult = sets[with_rim], mult[with_rim]
        if not len(sets):
            return {True: (np.zeros(0), sets), False: (np.zeros(0), sets)}
        return self._classify(sets, mult)

    def _classify(self, sets: np.ndarray, mult: np.ndarray) -> dict:
        """The cap test, the groups and the bounds of canonical sets (S, 3) standing for
        ``mult`` (S,) ordered mappings each: {group: (bounds, sets)}, each in rank order."""
        ctx = self.ctx
        # The cap test needs each set's three pairwise cosines: looked up in the Gram matrix of
        # the patches the sets use (the same products as per set), not gathered as (S, 3, 3)
        # normals for a few hundred thousand sets.
        # (np.unique's sort of every index, by a table over the patches instead: the same
        # sorted patches and local indices)
        is_used = np.zeros(len(ctx.exposures), dtype=bool)
        is_used[sets.ravel()] = True
        used = np.flatnonzero(is_used)
        position = np.cumsum(is_used) - 1
        a, b, c = position[sets[:, 0]], position[sets[:, 1]], position[sets[:, 2]]
        N_used = ctx.normals[used]
        gram = np.einsum("ik,jk->ij", N_used, N_used)
        sines = np.sin(np.arctan(ctx.mus[used]))  # sin(atan mu) rises with mu: the least of a set's is its least mu's
        friction_sine = np.minimum(np.minimum(sines[a], sines[b]), sines[c])
        g_ab, g_ac, g_bc = gram[a, b], gram[a, c], gram[b, c]
        opposed = opposition_margins_gram(g_ab, g_ac, g_bc) < friction_sine
        self.n_mult += int(mult.sum())
        self.refused += int(mult[~opposed].sum())
        sets = sets[opposed]
        # A preferred configuration (6.2.1) on a patch enclosed by the target itself ranks
        # with the rest: a hand reaches the outside of a mug before the inside of its wall.
        used = np.unique(sets)
        enclosed = np.zeros(len(ctx.exposures), dtype=bool)
        enclosed[used] = ctx.enclosed(used)
        ctx.settle_sealed(used)  # at once, before the search asks of them one at a time
        preferred = (_preferred_sets_gram(g_ab[opposed], g_ac[opposed], g_bc[opposed], self.cfg)
                     & ~enclosed[sets].any(axis=1))
        counts = np.stack([(sets == sets[:, [k]]).sum(axis=1) for k in range(3)], axis=1)
        bound = (self.diameters[sets] / counts).min(axis=1)
        out = {}
        for want in (True, False):
            idx = np.flatnonzero(preferred == want)
            order = _rank_order(sets[idx], bound[idx])
            out[want] = (bound[idx][order], sets[idx][order])
        return out


class _SetQueue:
    """A search's walk through the canonical finger-to-patch sets of an :class:`_Enumeration`,
    per group (preferred configurations of 6.2.1 or not), highest region bound first.

    The enumeration is shared by the requests on one scene (the walk asks again for more
    candidates, and the wrist stage asks too), and each queue has its own place in it: a
    tier is enumerated when a queue's next set has come down to its threshold, and merged
    into the sets after that place, so a later request finds it enumerated.  With ``faces``
    the queue holds that set.
    """

    MAX_PAIR_SETS = 80_000
    MAX_TRIPLE_SETS = 150_000

    def __init__(self, ctx: _Context, diameters: np.ndarray, cfg: SynthesisConfig, result: SynthesisResult,
                 reachable, faces=None, deadline: float | None = None, rims_only: bool = False,
                 enumerations: dict | None = None, widen: int = 1):
        self.ctx, self.cfg, self.result, self.reachable = ctx, cfg, result, reachable
        # ``widen`` times as many of the largest patches in the bounded enumeration
        pair_sets, triple_sets = self.MAX_PAIR_SETS * widen ** 2, self.MAX_TRIPLE_SETS * widen ** 3
        self.deadline, self.timed_out = deadline, False
        self.exposed_diameters: dict[int, float] = {}
        self._farthest: dict[tuple[int, int], float] = {}
        self.rekeyed: dict[bool, list] = {True: [], False: []}  # heaps of (-bound, seq, set, whole-patch bound)
        self._seq = 0
        self._top = (True, True)
        self.pos = {True: 0, False: 0}
        self.given = faces is not None
        self.refused_patches: set[int] = set()
        self._refused_mask = np.zeros(len(ctx.exposures), dtype=bool)  # the same patches, for array tests
        # The enumeration depends on the patches and the tunables only: the walk's later
        # requests for more candidates (and the wrist stage's) take it from ``enumerations``.
        key = (ctx.object_id, round(ctx.r, 12), ctx.mu, len(ctx.exposures), rims_only, cfg.max_span,
               cfg.min_reachable_area, cfg.nearly_parallel_deg, pair_sets, triple_sets)
        if faces is not None:
            self.enum = _Enumeration(ctx, diameters, cfg, rims_only, pair_sets, triple_sets, faces)
        elif enumerations is not None and key in enumerations:
            self.enum = enumerations[key]
        else:
            self.enum = _Enumeration(ctx, diameters, cfg, rims_only, pair_sets, triple_sets)
            if enumerations is not None:
                if len(enumerations) > 64:  # a long-running node keeps a bounded cache
                    enumerations.clear()
                enumerations[key] = self.enum
        self._count_refused(self.enum.refused)  # what earlier requests' tiers refused counts in this one too
        self.bounds, self.sets = self.enum.bounds, self.enum.sets  # shared: a tier merged in shows in both
        # (preferred, set) -> (its _SetSolution, whether made just now), given by the search
        self.solution_of: Callable[[bool, tuple[int, ...]], tuple[_SetSolution, bool]] | None = None
        self.made = 0  # solutions made by _planes_bound in this request

    def _count_refused(self, n: int) -> None:
        if n:
            w = self.result.weeded
            w[OPPOSE_KEY] = w.get(OPPOSE_KEY, 0) + n

    def _expand(self) -> bool:
        """Enumerate the next tier and merge its sets into those after this queue's place in
        each group; False when every tier is enumerated."""
        before = self.enum.refused
        new = self.enum.expand()
        if new is None:
            return False
        self._count_refused(self.enum.refused - before)
        for want, (bounds, sets) in new.items():
            k = self.pos[want]
            rest_b = np.concatenate([self.bounds[want][k:], bounds])
            rest_s = np.concatenate([self.sets[want][k:], sets])
            order = _rank_order(rest_s, rest_b)
            self.bounds[want] = np.concatenate([self.bounds[want][:k], rest_b[order]])
            self.sets[want] = np.concatenate([self.sets[want][:k], rest_s[order]])
        return True

    def _tips_must_overlap(self, patches: tuple[int, ...]) -> bool:
        """Whether two fingers of the set would have their centres closer than two radii
        wherever on their patches they touch (the farthest two centres can be apart is the
        largest distance between their patches' lifted reachable rings: a hole's corners lie
        within the outline's hull, so they never make it larger), so that every candidate of
        the set would be refused for overlapping fingertips: pruned before solving."""
        ctx = self.ctx
        two_r = 2 * ctx.r - 1e-9
        for i, j in ((0, 1), (0, 2), (1, 2)):
            key = (min(patches[i], patches[j]), max(patches[i], patches[j]))
            if key not in self._farthest:
                self._farthest[key] = _farthest_apart(ctx.lifted_rings(key[0]), ctx.lifted_rings(key[1]))
            if self._farthest[key] < two_r:
                return True
        return False

    def _exposed_bound(self, patches: tuple[int, ...]) -> float:
        """The bound of a set from its patches' reachable parts (known once reachability is)."""
        bound = math.inf
        for f in set(patches):
            if f not in self.exposed_diameters:
                self.exposed_diameters[f] = _diameter(self.ctx.exposures[f], exposed=True)
            bound = min(bound, self.exposed_diameters[f] / patches.count(f))
        return bound

    def peek(self, preferred: bool):
        """(bound, set, bound by whole patches) of the best set of the group not yet taken
        whose patches a fingertip can reach, or None when none is left.

        A set comes up by the bound of its whole patches; once they are known reachable its
        bound is taken again from their reachable parts (every region lies in one), and a
        set whose bound drops waits in ``rekeyed`` for its turn, so the order stays exact."""
        bounds, sets, heap = self.bounds[preferred], self.sets[preferred], self.rekeyed[preferred]
        while True:
            if self.deadline is not None and time.perf_counter() > self.deadline:
                self.timed_out = True  # reachability can cost seconds on a big mesh: stop here
                return None
            k = self._skip_refused(preferred)
            best = max(float(bounds[k]) if k < len(bounds) else -math.inf, -heap[0][0] if heap else -math.inf)
            if best <= self.enum.threshold and self._expand():
                # a set of the next tier may beat or tie what is left: enumerate it first
                bounds, sets = self.bounds[preferred], self.sets[preferred]
                continue
            from_list = k < len(bounds) and (not heap or bounds[k] >= -heap[0][0])
            if from_list:
                bound, patches, checked = float(bounds[k]), tuple(sets[k].tolist()), False
                loose = bound
            elif heap:
                bound, patches, checked, loose = -heap[0][0], heap[0][2], True, heap[0][3]
            else:
                return None
            if not checked:
                if set(patches) & self.refused_patches:
                    self.pos[preferred] += 1
                    continue
                bad = [f for f in sorted(set(patches)) if not self.reachable(f)]
                if bad:
                    self.refused_patches.update(bad)
                    self._refused_mask[bad] = True
                    self.pos[preferred] += 1
                    continue
                if self._tips_must_overlap(patches):
                    self.result.weed(TIPS_OVERLAP_EVERYWHERE)
                    self.pos[preferred] += 1
                    continue
                tight = self._exposed_bound(patches)
                if tight < bound - 1e-12:
                    self.pos[preferred] += 1
                    self.requeue(preferred, patches, tight, bound)
                    continue
            planes = self._planes_bound(preferred, patches)
            if planes is not None and planes < bound - 1e-12:
                # Its grasp planes' bound, lower: it waits for its turn by that, uncounted.
                if from_list:
                    self.pos[preferred] += 1
                else:
                    heapq.heappop(heap)
                if planes > -math.inf:
                    self.requeue(preferred, patches, planes, loose)
                else:
                    self.result.weed(NO_PLANE_CUTS)
                continue
            self._top = (preferred, from_list)
            return bound, patches, loose

    def _planes_bound(self, preferred: bool, patches: tuple[int, ...]) -> float | None:
        """The bound of a set not yet taken in this request from its grasp planes (its
        :class:`_SetSolution` made, see there), -inf when no plane cuts all three patches,
        or None once MAX_BOUNDED_SETS times the budget have been made so (then sets come up
        by their patches' bounds alone, as taking them counts against the budget).

        On a faceted surface of revolution the patches are long strips, and the sets of
        three strips on different columns are bounded by the strips' lengths, while a plane
        cuts at least one of them across: a 55 mm pepper mill's best three-column sets have
        50 mm bounds and 7.6 mm regions, the two fingers on one strip against the thumb
        opposite 25 mm bounds and 13 mm regions, and the budget went on the former.  A set's
        planes are known before it is solved; only solving counts against the budget."""
        if self.solution_of is None or self.made >= MAX_BOUNDED_SETS * self.cfg.max_solved_sets:
            return None
        if self.ctx.spreads[list(patches)].max() > 0 or self.ctx.rims[list(patches)].any():
            # Curved patches are searched within a slack of their whole patches' bound
            # (SynthesisConfig.curved_region_slack): their order stays that bound's.
            return None
        solution, fresh = self.solution_of(preferred, patches)
        self.made += fresh
        if solution.found:  # solved in an earlier request: its candidates are pooled when it is taken
            return None
        return solution.bound

    def _skip_refused(self, preferred: bool) -> int:
        """Move the group's place in its list past the sets holding a patch already refused
        (index of the next set to look at).  A refused patch stays refused, so these sets
        would each be passed over in turn; on a stepped mesh most of a list is such sets
        (a few hundred thousand a request), and one array test per chunk replaces a set
        intersection per set."""
        k, sets = self.pos[preferred], self.sets[preferred]
        if not self.refused_patches:
            return k
        step = 64
        while k < len(sets):
            bad = self._refused_mask[sets[k:k + step]].any(axis=1)
            first_ok = int(np.argmin(bad))
            if not bad[first_ok]:
                k += first_ok
                break
            k += len(bad)
            step = min(2 * step, 65536)
        self.pos[preferred] = k
        return k

    def requeue(self, preferred: bool, patches: tuple[int, ...], bound: float, loose: float) -> None:
        """Put a set back by a lower bound (its reachable parts', or that of the grasp planes
        still waiting, see _SetSolution), keeping its bound by whole patches ``loose``."""
        self._seq += 1
        heapq.heappush(self.rekeyed[preferred], (-bound, self._seq, tuple(patches), loose))

    def pop(self, preferred: bool) -> tuple[int, int, int]:
        top = self.peek(preferred)
        assert top is not None and self._top[0] == preferred
        if self._top[1]:
            self.pos[preferred] += 1
        else:
            heapq.heappop(self.rekeyed[preferred])
        return top[1]

    def waiting(self) -> int:
        return sum(len(self.bounds[g]) - self.pos[g] + len(self.rekeyed[g]) for g in (True, False))

    def account(self) -> None:
        """Put the counts of what was weeded, and what was never examined, into the result."""
        w = self.result.weeded
        failed = sum(e.geometry_failed for e in self.ctx.exposures)
        if failed:
            w[GEOMETRY_FAILED] = failed
        sealed = sum(self.ctx.sealed_of.get(f, False) for f in self.refused_patches)  # those refused as sealed
        enum = self.enum
        unreachable = (0 if self.given else enum.small) + len(self.refused_patches) - sealed
        if unreachable or not self.given:
            w["patch no fingertip sphere can touch clear of everything"] = unreachable
        if sealed:
            w[SEALED_KEY] = sealed
        if self.given:
            self.result.mappings_considered += enum.n_mult
            return
        examined = sum(e.worked_out for e in self.ctx.exposures)
        P, T = enum.k_pairs, enum.k_triples
        n_all = enum.all_mappings
        n_far = enum.enumerated_mappings - enum.n_mult - enum.faces_only
        if n_far > 0:
            w["contacts further apart than the hand's span"] = n_far
        if n_all > enum.enumerated_mappings:
            w[NOT_ENUMERATED] = n_all - enum.enumerated_mappings
        self.result.mappings_considered += n_all
        if T < P:
            w[f"patches beyond the largest {T} not in three-patch sets (bounded search)"] = P - T
        if enum.beyond_caps:
            w["patches left out beyond the largest (bounded search)"] = enum.beyond_caps
        left = len(enum.candidates) - examined - enum.beyond_caps
        if left > 0:
            w["patches whose reachability was never needed (no set on them came up)"] = left


class _Pool:
    """A group's solved candidates in rank order (:meth:`ContactCandidate.rank_key`), each
    standing for its copies relabelled for every mapping of its set.

    Stability depends on where the contacts are, not on which finger makes them, so a set's
    mappings share its candidates, and a search pools thousands of copies of which it reads
    a few dozen.  An entry holds the candidates of one set taken that share a rank key, with
    the set's mappings; its copies (made when first read) run mapping by mapping, each over
    the candidates in the order solved, and entries of equal keys keep the order they came
    in: the order the copies had when each was inserted on its own into a sorted list.
    """

    def __init__(self) -> None:
        # [(rank key, arrival), candidates, mappings, copies or None] of each entry, sorted
        self._entries: list[list] = []
        self._arrivals = 0
        self.count = 0  # copies pooled (kept, not summed: the search asks at every set)

    def __len__(self) -> int:
        return self.count

    @staticmethod
    def _size(entry: list) -> int:
        """How many copies an entry stands for."""
        return len(entry[3]) if entry[3] is not None else len(entry[1]) * len(entry[2])

    def add(self, new: list[ContactCandidate], mappings: list[tuple[int, int, int]]) -> None:
        """Pool the candidates ``new`` of a canonical set, relabelled for each of ``mappings``."""
        by_key: dict[tuple, list[ContactCandidate]] = {}
        for c in new:
            by_key.setdefault(c.rank_key(), []).append(c)
        for key, cands in by_key.items():
            self._arrivals += 1
            entry = [(key, self._arrivals), cands, mappings, None]
            self._entries.insert(bisect_right(self._entries, entry[0], key=lambda e: e[0]), entry)
            self.count += self._size(entry)

    def nth(self, n: int) -> ContactCandidate:
        """The candidate whose copy is n-th in rank order (the copy's priority and smallest
        region are its own; its rows are not relabelled)."""
        for entry in self._entries:
            size = self._size(entry)
            if n < size:
                return entry[3][n] if entry[3] is not None else entry[1][n % len(entry[1])]
            n -= size
        raise IndexError(n)

    def first_certified(self, need: int, certified) -> list[ContactCandidate]:
        """The first ``need`` copies in rank order that ``certified`` accepts (it is asked of
        each copy in turn until then)."""
        ok: list[ContactCandidate] = []
        for entry in self._entries:
            if len(ok) >= need:
                break
            if entry[3] is None:
                copies: list[ContactCandidate] = []
                for mapping in entry[2]:
                    _relabelled(entry[1], mapping, copies)
                entry[3] = copies
            for c in entry[3]:
                if len(ok) >= need:
                    break
                if certified(c):
                    ok.append(c)
        return ok

    def drop_refused(self) -> None:
        """Leave out the copies refused so far (the others, read or not, stay in order)."""
        for entry in self._entries:
            if entry[3] is not None:
                entry[3] = [c for c in entry[3] if c.certified or np.isnan(c.residual)]
        self._entries = [e for e in self._entries if e[3] is None or e[3]]
        self.count = sum(map(self._size, self._entries))


@dataclass
class _Group:
    """The search's state in one group of sets (preferred configurations or the rest): its
    candidates' best priority, how many it must keep, the pool of solved candidates in rank
    order and the sets that came up in this request."""

    preferred: bool
    priority: int
    need: int
    pool: _Pool = field(default_factory=_Pool)
    taken: dict = field(default_factory=dict)  # canonical set -> its bound by whole patches, m

    def floor(self) -> float | None:
        """The need-th pooled candidate's smallest region as the ranking rounds it: a plane
        whose bound is below it cannot place a candidate among the first need (see _beats).
        None while fewer are pooled, or when the need-th has a lower priority than this
        group's best (an exact focus among preferred sets), which any region of it beats."""
        if len(self.pool) < self.need:
            return None
        nth = self.pool.nth(self.need - 1)
        if nth.priority > self.priority:
            return None
        return round(nth.smallest_region, 6)


def _reach_ahead(ctx: _Context, cfg: SynthesisConfig, diameters: np.ndarray) -> ReachAhead | None:
    """A helper working out the patches' reachable parts largest first (the order the search
    asks for them), or None where it cannot gain (see ahead.py)."""
    if not (cfg.reach_ahead and ahead.ENABLED) or len(ctx.exposures) < AHEAD_MIN_PATCHES or not hasattr(os, "fork"):
        return None
    order = [ctx.exposures[f] for f in np.argsort(-diameters, kind="stable").tolist()]
    order = [face for face in order if not face.worked_out]
    if len(order) < AHEAD_MIN_PATCHES // 4 or not spare_core():
        return None
    try:
        return ReachAhead(order)
    except OSError:  # no process or pipe to be had: the search works alone
        return None


def _search(ctx: _Context, cfg: SynthesisConfig, result: SynthesisResult, faces, deadline: float | None,
            solved: dict, certificates: dict, rims_only: bool, enumerations: dict | None = None, widen: int = 1):
    """The best-first search of one synthesis over the patches of ``ctx`` (with
    ``rims_only``, over the sets that hold a rim patch): (the certified candidates kept,
    the queue).  ``solved`` keeps each set's solution across requests, ``certificates``
    each set of contacts' certificate within this one."""
    diameters = _diameters(ctx.exposures)
    # The search asks for reachable parts largest patch first: a helper works the next ones
    # out on the other core meanwhile (ahead.py; the same parts, so the same search).
    helper = None if rims_only or faces is not None else _reach_ahead(ctx, cfg, diameters)
    try:
        return _best_first(ctx, cfg, result, faces, deadline, solved, certificates, rims_only, enumerations, diameters,
                           widen)
    finally:
        if helper is not None:
            result.reached_ahead += helper.taken
            helper.close()


def _best_first(ctx: _Context, cfg: SynthesisConfig, result: SynthesisResult, faces, deadline: float | None,
                solved: dict, certificates: dict, rims_only: bool, enumerations: dict | None, diameters: np.ndarray,
                widen: int = 1):
    """:func:`_search` itself, given the patches' diameters (P,), m."""
    exposures, mu = ctx.exposures, ctx.mu
    min_area = cfg.min_reachable_area

    def reachable(f: int) -> bool:
        return exposures[f].exposed_area >= min_area and not ctx.sealed(f)

    queue = _SetQueue(ctx, diameters, cfg, result, reachable, faces, deadline, rims_only=rims_only,
                      enumerations=enumerations, widen=widen)

    def solution_of(preferred: bool, canonical: tuple[int, ...]) -> tuple[_SetSolution, bool]:
        # (the set's solution, whether made just now); made once per scene (``solved``)
        solution = solved.get(canonical)
        if solution is not None:
            return solution, False
        solution = solved[canonical] = _SetSolution(canonical, 0 if preferred else 1, ctx)
        return solution, True

    queue.solution_of = solution_of

    def mappings_of(canonical) -> list[tuple[int, int, int]]:
        if faces is not None:
            return [faces]
        return sorted(set(permutations(canonical)))

    # Preferred sets (6.2.1) rank above all others; within a group, sets are solved in
    # order of an upper bound on their smallest region (no region exceeds the diameter
    # of its patch, shared between the fingers on it), and solving stops once that
    # bound falls below the worst of the candidates already kept: the ranking is the
    # same as if every set had been solved.

    def certified(cand: ContactCandidate) -> bool:
        # Candidates that differ only in which finger takes which contact share one
        # certificate: it depends on the set of contacts, not on their labels.
        if np.isnan(cand.residual):
            why = settled(cand, ctx)
            if why:
                cand.residual, cand.certified = float("inf"), False
                result.weed(why)
                return False
            key = tuple(sorted(tuple(round(float(v), 9) for v in np.concatenate([p, n]))
                               for p, n in zip(cand.points, cand.normals)))
            if key not in certificates:
                certificates[key] = certify(cand.points, cand.normals, mu, ctx.centroid, ctx.radius, cfg.certificate_margin)
            cert = certificates[key]
            cand.certificate, cand.residual, cand.certified = cert, cert.residual, cert.equilibrium
            if not cand.certified:
                result.dropped_by_certificate += 1
        return cand.certified

    budget = cfg.max_solved_sets  # sets taken at most in this request

    def take(group: _Group, canonical: tuple[int, ...], loose: float) -> None:
        # Solve what the ranking needs of a set that came up and pool its candidates; a set
        # with planes left waiting goes back into the queue by their bound, and keeps its
        # bound by whole patches (``loose``, which the curved slack reads).
        nonlocal budget
        solution, _ = solution_of(group.preferred, canonical)
        new = solution.advance(group.floor())
        if canonical not in group.taken:  # first time up in this request: what earlier requests solved too
            group.taken[canonical] = loose
            budget -= 1
            new = solution.found
        group.pool.add(new, mappings_of(canonical))
        if solution.pending:
            queue.requeue(group.preferred, canonical, solution.bound, group.taken[canonical])
        elif not solution.found:
            result.weed(NO_PLANE_CUTS)

    def waiting_in_taken(group: _Group) -> list[tuple[float, tuple[int, ...]]]:
        return [(solved[c].bound, c) for c in group.taken if solved[c].pending]

    kept: list[ContactCandidate] = []
    out_of_time = False
    for want_preferred, priority in ((True, 0), (False, 1)):
        need = cfg.max_candidates - len(kept)
        if need <= 0:
            break
        group = _Group(want_preferred, priority, need)
        ok: list[ContactCandidate] = []
        while True:
            # Solve sets until the bound of the next is below the need-th best so far.
            while True:
                top = queue.peek(want_preferred)
                if top is None:
                    break
                if deadline is not None and time.perf_counter() > deadline:
                    result.weeded["sets left unsolved when the time budget ran out"] = queue.waiting()
                    out_of_time = True
                    break
                if len(group.pool) >= need:
                    # Exact: no region of the set can beat the need-th kept.  On curved patches,
                    # also when by its whole patches it could beat it by at most the slack.
                    worst_kept = group.pool.nth(need - 1).smallest_region
                    slack = cfg.curved_region_slack if ctx.spreads[list(top[1])].max() > 0 else 0.0
                    if top[0] < worst_kept - 1e-12 or (slack and top[2] < worst_kept * (1.0 + slack) - 1e-12):
                        break
                if budget <= 0 and top[1] not in group.taken:
                    break  # no new set once the budget is spent
                queue.pop(want_preferred)
                take(group, top[1], top[2])
            # Whatever stopped the solving (the next set's bound, the budget), the planes still
            # waiting in the sets taken are solved as far as the ranking needs them, best bound
            # first: each set taken is searched as if it had been solved whole when it came up.
            while not out_of_time and (waiting := waiting_in_taken(group)):
                bound, canonical = max(waiting)
                if not _beats(bound, group.floor()):
                    break
                take(group, canonical, group.taken[canonical])
            # Certify in rank order; a refusal frees a place, which may need more solving.
            before = len(group.pool)
            ok = group.pool.first_certified(need, certified)
            group.pool.drop_refused()
            # Nothing refused: the bound that stopped the solving stands.  Something refused:
            # the need-th place may now be worse, and a set left unsolved may beat it, so the
            # solving loop checks its bound again (even with need candidates in hand).
            if (out_of_time or len(group.pool) == before or queue.peek(want_preferred) is None
                    or (budget <= 0 and not waiting_in_taken(group))):
                break
        kept.extend(ok[:need])
        if out_of_time:
            break
    if budget <= 0 and not out_of_time:
        result.weeded[f"sets left unsolved after the first {cfg.max_solved_sets}"] = 1
    return kept, queue


def _search_widening(ctx: _Context, cfg: SynthesisConfig, result: SynthesisResult, faces, deadline: float | None,
                     solved: dict, certificates: dict, rims_only: bool, enumerations: dict):
    """:func:`_search`, and when it finds nothing while its caps left patches out, the same
    search once more over WIDEN_CAPS times as many of the largest patches.

    The bounded enumeration takes the largest patches whatever their reachability; on a mesh
    of many small patches most of those may be unreachable (a 44 mm VHACD teddy: 1527 of its
    2417 patches), leaving no set to solve while smaller reachable patches were never
    enumerated.  The same holds for a thin object's rims, each a sliver beside the faces (a
    395-triangle blob of the evaluation held only there).  The second search holds every set
    of the first: its counts replace the first's."""
    weeded, mappings, dropped = dict(result.weeded), result.mappings_considered, result.dropped_by_certificate
    kept, queue = _search(ctx, cfg, result, faces, deadline, solved, certificates, rims_only=rims_only,
                          enumerations=enumerations)
    if kept or faces is not None or not queue.enum.left_out() or queue.timed_out:
        return kept, queue
    result.weeded, result.mappings_considered, result.dropped_by_certificate = weeded, mappings, dropped
    result.weeded[WIDENED] = result.weeded.get(WIDENED, 0) + 1
    return _search(ctx, cfg, result, faces, deadline, solved, certificates, rims_only=rims_only,
                   enumerations=enumerations, widen=WIDEN_CAPS)


def synthesize(scene: Scene, object_id: str, fingertip_radius: float, faces=None,
               config: SynthesisConfig | None = None, deadline: float | None = None) -> SynthesisResult:
    """Ranked stable contact candidates for ``object_id``.

    ``faces``: three patch indices (left, right, thumb) or None to enumerate; for a
    polyhedron with planar faces the patches are its faces.  Raises InvalidRequestError
    for an unknown object or patch index; a request that cannot succeed (no friction,
    patches that cannot oppose) gives an empty result with the reason.

    Cost: with P patches of which U are reachable, the sets of patches are O(U^3) but
    are enumerated only among pairs within the hand's span, a tier of the largest patches
    at a time as the ranking reaches them (:class:`_Enumeration`), pruned in one vectorised
    pass per tier (opposition of the normals against the narrowed friction cones), and solved
    best-first by an upper bound on their smallest region, at most
    ``max_solved_sets`` of them; each solve is a constant number of 3-variable LPs.
    ``deadline`` (time.perf_counter() seconds) stops solving early, keeping what was found.
    """
    t0 = time.perf_counter()
    cfg = config or SynthesisConfig()
    if object_id not in scene.object_ids:
        raise InvalidRequestError(f"no object '{object_id}' in scene '{scene.name}' (objects: {', '.join(scene.object_ids)})")
    if faces is not None:
        faces = tuple(int(f) for f in faces)
        if len(faces) != 3:
            raise InvalidRequestError(f"give three face indices (left, right, thumb), got {len(faces)}")
        nf = len(patch_grouping(scene, object_id, cfg).members)
        bad = [f for f in faces if not 0 <= f < nf]
        if bad:
            raise InvalidRequestError(f"face index {bad[0]} out of range: object '{object_id}' has faces 0..{nf - 1}")
    ctx = _context(scene, object_id, fingertip_radius, cfg, rims=_names_rims(scene, object_id, cfg, faces))
    cone = _cone(scene, object_id, cfg)
    result = SynthesisResult(object_id, [], ctx.exposures, patch_cone_deg=math.degrees(cone))
    mu = scene.friction
    if mu <= 0:
        result.reason = "friction is zero: hard fingertip contacts need friction for a non-marginal equilibrium"
        result.seconds = time.perf_counter() - t0
        return result
    min_area = cfg.min_reachable_area

    if faces is not None:
        for f in set(faces):
            if ctx.exposures[f].exposed_area < min_area:
                result.reason = (f"face {f} of '{object_id}' has {ctx.exposures[f].exposed_area * 1e4:.2f} cm^2 where a "
                                 f"fingertip sphere touches it clear of everything (needs {min_area * 1e4:.2f} cm^2)")
                result.seconds = time.perf_counter() - t0
                return result
            if ctx.sealed(f):
                result.reason = (f"face {f} of '{object_id}' lies in a pocket closed all round: every line out of a "
                                 f"fingertip centre on it meets '{object_id}', the table or another object")
                result.sealed = [f]
                result.seconds = time.perf_counter() - t0
                return result
    # The walk asks again for more candidates (24, 48, ...): each set of patches is solved
    # once per scene, object, fingertip and the tunables the solution depends on.
    solved: dict = scene.__dict__.setdefault("_solved_sets", {}).setdefault(
        (object_id, round(fingertip_radius, 12), cone, cfg.per_family, cfg.nearly_parallel_deg,
         cfg.nominal_depth, scene.friction), {})
    if len(solved) > 20_000:  # a long-running node keeps a bounded cache
        solved.clear()
    certificates: dict = {}
    enumerations: dict = scene.__dict__.setdefault("_set_enumerations", {})
    kept, queue = _search_widening(ctx, cfg, result, faces, deadline, solved, certificates, False, enumerations)
    if not kept and faces is None and patch_grouping(scene, object_id, cfg).rims:
        # No grasp on the faces: press on convex edges too (a thin object's rims).
        ctx = _context(scene, object_id, fingertip_radius, cfg, rims=True)
        result.exposures = ctx.exposures
        queue.account()
        kept, queue = _search_widening(ctx, cfg, result, faces, deadline, solved, certificates, True, enumerations)
    queue.account()
    if queue.timed_out and "sets left unsolved when the time budget ran out" not in result.weeded:
        result.weeded["sets left unsolved when the time budget ran out"] = queue.waiting()
    result.candidates = sorted(kept, key=ContactCandidate.rank_key)
    result.sealed = sorted(f for f, closed in ctx.sealed_of.items() if closed)
    if not result.candidates and not result.reason:
        if faces is not None and result.weeded:
            result.reason = next(iter(result.weeded))
        else:
            result.reason = "no finger-to-face mapping gives contact segments that pass the equilibrium certificate"
            why = {k: v for k, v in result.weeded.items() if v and k in SOLVE_REFUSALS}
            if result.dropped_by_certificate:
                why["refused by the equilibrium certificate"] = result.dropped_by_certificate
            if not why:
                # Nothing was solved: say what weeded every mapping out before solving.
                why = {k: v for k, v in result.weeded.items() if v and "never needed" not in k}
                result.reason += f" (of {result.mappings_considered} mappings, none was left to solve"
                result.reason += (": " + "; ".join(f"{v} {k}" for k, v in sorted(why.items(), key=lambda kv: -kv[1]))
                                  if why else "") + ")"
            else:
                result.reason += " (" + "; ".join(f"{v} {k}" for k, v in sorted(why.items(), key=lambda kv: -kv[1])) + ")"
    result.seconds = time.perf_counter() - t0
    return result
