"""Cartesian free space and the precomputed configuration-space map of the Puma (report 5.1, 5.2)
(layer: core; numpy only).

Configuration space is joints 1-3 over their limits (default 64 x 32 x 32 cells).
Links 1-3 are enclosed in capsules (segment plus radius), and the wrist with the
whole hand is a payload sphere about the wrist centre that encloses it in every
orientation of joints 4-6 and every finger configuration, so one map serves every
plan.  The map lists, for every configuration cell and every capsule, the voxels
its axis passes through at sampled configurations inside the cell; the obstacles
are grown instead (as 5.1 grows them so voxel centres can be tested), by the
capsule's radius, the motion possible between samples and the voxel quantisation,
so a cell marked free is free everywhere inside its joint ranges.

Cartesian space is voxels in the base_link frame (scene independent), covering the
reach of the arm with its payload.
"""

from __future__ import annotations

import hashlib
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import GraspError, ResultCode
from ..geometry import invert_transform
from ..robot import PAYLOAD_LINKS_FROM, RobotModel
from ..world import Scene

ARM_LINKS = ("link_1", "link_2", "link_3")
MAP_VERSION = 2


@dataclass(frozen=True)
class Capsule:
    """A segment from ``a`` to ``b`` (3,) in ``link``'s frame, grown by ``radius`` (m)."""

    link: str
    a: tuple
    b: tuple
    radius: float


def capsules_of(robot: RobotModel) -> list[Capsule]:
    """Capsules enclosing links 1-3 (one per primitive), and the payload sphere.

    A cylinder becomes its axis with its radius grown to cover the end discs'
    corners; a box its longest axis with the half-diagonal of its cross-section.
    """
    out = []
    for link in ARM_LINKS:
        for p in robot.collision[link]:
            T = p.T_link_shape
            if p.kind == "cylinder":
                r, length = p.dims
                axis, half, radius = T[:3, 2], length / 2, r
            elif p.kind == "box":
                k = int(np.argmax(p.dims))
                others = [d for i, d in enumerate(p.dims) if i != k]
                axis, half, radius = T[:3, k], p.dims[k] / 2, 0.5 * math.hypot(*others)
            else:
                axis, half, radius = T[:3, 2], 0.0, p.dims[0]
            c = T[:3, 3]
            out.append(Capsule(link, tuple(c - half * axis), tuple(c + half * axis), float(radius)))
    out.append(Capsule("link_5", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), payload_radius(robot)))
    return out


def payload_radius(robot: RobotModel) -> float:
    """Radius (m) of the sphere about the wrist centre enclosing links 4 onwards in every
    configuration of joints 4-15 (the robot model computes it once and keeps it in its cache)."""
    return robot.payload_radius(PAYLOAD_LINKS_FROM)


@dataclass
class MapSpec:
    cells: tuple[int, ...] = (64, 32, 32)
    voxels: int = 64  # per axis
    sub: int = 2  # sampled configurations per joint inside a cell
    point_spacing: float = 0.5  # along a capsule axis, in voxels


def squared_distance_within(occupied: np.ndarray, reach: int) -> np.ndarray:
    """Squared distance (voxels^2) from each voxel of ``occupied`` (n, n, n) to the nearest
    occupied one: exact wherever it is at most ``reach`` voxels, never below the truth.

    The squared distance is separable (the minimum over one axis of the minima over the
    others plus that axis' offset squared), and each 1-D pass looks ``reach`` voxels
    either way.  Where the true distance is at most ``reach``, every axis offset of the
    nearest occupied voxel is too, so the passes find it; elsewhere they find some
    occupied voxel or none.  Thresholds up to ``reach`` therefore give the exact free
    space, at 3 x 2 reach array passes (scipy.ndimage's transform costs 0.15 s to import).
    """
    far = np.float32(3 * (occupied.shape[0] + reach) ** 2 + 1)
    f = np.where(occupied, np.float32(0.0), far)
    for axis in range(3):
        g = f.copy()
        for d in range(1, reach + 1):
            lo, hi = [slice(None)] * 3, [slice(None)] * 3
            lo[axis], hi[axis] = slice(None, -d), slice(d, None)
            step = np.float32(d * d)
            np.minimum(g[tuple(hi)], f[tuple(lo)] + step, out=g[tuple(hi)])
            np.minimum(g[tuple(lo)], f[tuple(hi)] + step, out=g[tuple(lo)])
        f = g
    return f


class CSpaceMap:
    """The precomputed map (CSR per capsule) with its grids.

    ``lo``, ``hi`` (3,) joint ranges (rad); ``origin`` (3,) and ``voxel`` (m) the
    Cartesian grid in base_link; ``indptr[k]`` (C+1,), ``indices[k]`` (nnz,) the voxels
    (flat index) capsule k's axis covers for each flat C-cell; ``threshold[k]`` (m)
    how close an obstacle may come to a listed voxel's centre before the cell is blocked.
    """

    def __init__(self, spec, lo, hi, origin, voxel, capsules, indptr, indices, threshold, key):
        self.spec, self.lo, self.hi, self.origin, self.voxel = spec, lo, hi, origin, voxel
        self.capsules, self.indptr, self.indices, self.threshold, self.key = capsules, indptr, indices, threshold, key

    @property
    def shape(self) -> tuple[int, ...]:
        return self.spec.cells

    @property
    def cell_size(self) -> np.ndarray:
        return (self.hi - self.lo) / np.array(self.spec.cells)

    def cell_of(self, q3) -> tuple[int, ...]:
        k = np.floor((np.asarray(q3[:3], float) - self.lo) / self.cell_size).astype(int)
        return tuple(int(v) for v in np.clip(k, 0, np.array(self.spec.cells) - 1))

    def centre_of(self, cell) -> np.ndarray:
        return self.lo + (np.asarray(cell, float) + 0.5) * self.cell_size

    # ----------------------------------------------------------- free space
    def occupancy(self, scene: Scene, exclude: tuple[str, ...] = ()) -> np.ndarray:
        """Voxels (n, n, n) whose centre lies in an object grown by half a voxel diagonal (5.1):
        one vectorised pass per object, in the base_link frame."""
        n = self.spec.voxels
        occ = np.zeros((n, n, n), dtype=bool)
        T_base_world = invert_transform(scene.T_world_base)
        h = self.voxel * math.sqrt(3) / 2
        for obj in scene.objects:
            if obj.id in exclude:
                continue
            V = obj.solid.vertices @ T_base_world[:3, :3].T + T_base_world[:3, 3]
            # Only the voxels of the object's grown bounding box are tested.
            lo = np.clip(np.floor((V.min(0) - h - self.origin) / self.voxel).astype(int), 0, n)
            hi = np.clip(np.ceil((V.max(0) + h - self.origin) / self.voxel).astype(int) + 1, 0, n)
            if np.any(hi <= lo):
                continue
            axes = [self.origin[k] + (np.arange(lo[k], hi[k]) + 0.5) * self.voxel for k in range(3)]
            P = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
            N = obj.solid.normals @ T_base_world[:3, :3].T
            off = obj.solid.offsets + N @ T_base_world[:3, 3]
            if obj.solid.is_convex():
                inside = np.all(P @ N.T - off <= h, axis=1)
            else:
                # The voxel centres taken into the world (distances are the same there), not
                # the solid into base_link: a moved Polyhedron is validated again, 70 ms on a
                # 900-face mesh.
                P_world = P @ scene.T_world_base[:3, :3].T + scene.T_world_base[:3, 3]
                _, dist = obj.solid.closest_points(P_world)
                inside = obj.solid.contains(P_world) | (dist <= h)
            block = occ[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]
            block |= inside.reshape(block.shape)
        return occ

    def clearance(self, occupied: np.ndarray, up_to: float = math.inf) -> np.ndarray:
        """Distance (m, flat) from each voxel centre to the nearest occupied voxel centre,
        exact wherever it is at most ``up_to`` m (elsewhere it is larger than ``up_to``)."""
        if not occupied.any():
            return np.full(occupied.size, np.inf)
        reach = self.spec.voxels if not math.isfinite(up_to) else int(up_to / self.voxel)
        return np.sqrt(squared_distance_within(occupied, reach)).ravel() * self.voxel

    def free_method_1(self, occupied: np.ndarray) -> np.ndarray:
        """Each configuration cell asks the voxels on its lists (method 1)."""
        dist = self.clearance(occupied, float(np.max(self.threshold)))
        blocked = np.zeros(len(self.indptr[0]) - 1, dtype=bool)
        for k, (indptr, indices) in enumerate(zip(self.indptr, self.indices)):
            # Which voxels are too close for this capsule (one pass over the voxels); then the
            # entries of the cells' lists that hold one, and the cells those entries are in.
            near = dist <= self.threshold[k]
            hits = np.flatnonzero(near[indices])
            blocked[np.searchsorted(indptr, hits, side="right") - 1] = True
        return ~blocked.reshape(self.shape)

    def free_method_2(self, occupied: np.ndarray) -> np.ndarray:
        """Each voxel too close to an obstacle marks the configurations on its list (method 2)."""
        dist = self.clearance(occupied, float(np.max(self.threshold)))
        blocked = np.zeros(len(self.indptr[0]) - 1, dtype=bool)
        for k in range(len(self.capsules)):
            t_indptr, t_indices = self.transposed(k)
            for v in np.nonzero(dist <= self.threshold[k])[0]:
                blocked[t_indices[t_indptr[v]:t_indptr[v + 1]]] = True
        return ~blocked.reshape(self.shape)

    def transposed(self, k: int):
        """Voxel -> configuration cells lists of capsule k (CSR), built once."""
        if not hasattr(self, "_transposed"):
            self._transposed: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        if k not in self._transposed:
            rows = np.repeat(np.arange(len(self.indptr[k]) - 1), np.diff(self.indptr[k]))
            order = np.argsort(self.indices[k], kind="stable")
            t_indptr = np.searchsorted(self.indices[k][order], np.arange(self.spec.voxels ** 3 + 1))
            self._transposed[k] = (t_indptr, rows[order].astype(np.int32))
        return self._transposed[k]

    # ------------------------------------------------------------- storage
    def save(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        arrays = {f"indptr_{k}": v for k, v in enumerate(self.indptr)}
        arrays.update({f"indices_{k}": v for k, v in enumerate(self.indices)})
        np.savez(tmp, lo=self.lo, hi=self.hi, origin=self.origin, voxel=self.voxel, threshold=self.threshold,
                 key=np.array(self.key), **arrays)
        tmp.replace(path)  # complete or absent, never half-written


def map_key(robot: RobotModel, spec: MapSpec, capsules: list[Capsule]) -> str:
    h = hashlib.sha256()
    h.update(robot.urdf_text.encode())
    h.update(repr((MAP_VERSION, spec, [(c.link, c.a, c.b, round(c.radius, 9)) for c in capsules])).encode())
    return h.hexdigest()[:16]


def build_map(robot: RobotModel, spec: MapSpec | None = None, progress=None) -> CSpaceMap:
    """Compute the map: for every configuration cell, the voxels every capsule's axis meets."""
    spec = spec or MapSpec()
    caps = capsules_of(robot)
    lo, hi = robot.lower[:3].copy(), robot.upper[:3].copy()
    n1, n2, n3 = spec.cells
    cell = (hi - lo) / np.array(spec.cells)
    shoulder = np.array([0.0, 0.0, robot.dh_d[0]])
    reach = robot.dh_a[1] + math.hypot(robot.dh_a[2], robot.dh_d[3]) + abs(robot.dh_d[2]) + caps[-1].radius + 0.05
    origin = shoulder - reach
    voxel = 2 * reach / spec.voxels
    nv = spec.voxels
    # Points along each capsule axis, every point_spacing voxels.
    pts_per = [max(2, int(math.ceil(np.linalg.norm(np.subtract(c.b, c.a)) / (spec.point_spacing * voxel))) + 1)
               for c in caps]
    link_of = [robot.link_index[c.link] for c in caps]
    offs = (np.arange(spec.sub) + 0.5) / spec.sub - 0.5
    subs = np.stack(np.meshgrid(offs, offs, offs, indexing="ij"), -1).reshape(-1, 3)  # (S, 3)
    rows: list[list] = [[] for _ in caps]
    total = n1 * n2 * n3
    t0 = time.perf_counter()
    chunk = n2 * n3  # one joint-1 slice at a time
    for i1 in range(n1):
        ii = np.stack(np.meshgrid([i1], np.arange(n2), np.arange(n3), indexing="ij"), -1).reshape(-1, 3)
        q3 = lo + (ii[:, None, :] + 0.5 + subs[None]) * cell  # (chunk, S, 3)
        Q = np.zeros((q3.shape[0] * q3.shape[1], 15))
        Q[:, :3] = q3.reshape(-1, 3)
        T = robot.fk_batch(Q)
        for k, c in enumerate(caps):
            t = np.linspace(0.0, 1.0, pts_per[k])[:, None]
            local = np.asarray(c.a) + t * (np.asarray(c.b) - np.asarray(c.a))  # (P, 3)
            Tl = T[:, link_of[k]]
            W = np.einsum("bij,pj->bpi", Tl[:, :3, :3], local) + Tl[:, None, :3, 3]  # (chunk*S, P, 3)
            v = np.floor((W - origin) / voxel).astype(np.int64)
            inside = np.all((v >= 0) & (v < nv), axis=-1)
            flat = np.where(inside, (v[..., 0] * nv + v[..., 1]) * nv + v[..., 2], -1)
            flat = flat.reshape(chunk, -1)
            cells = np.repeat(np.arange(chunk)[:, None] + i1 * chunk, flat.shape[1], axis=1)
            keys = np.unique(cells[flat >= 0] * (nv ** 3) + flat[flat >= 0])
            rows[k].append(keys)
        if progress is not None and (i1 % 8 == 7 or i1 == n1 - 1):
            progress(f"cspace map: {(i1 + 1) * chunk}/{total} cells, {time.perf_counter() - t0:.1f} s")
    indptr, indices, threshold = [], [], []
    # Motion possible between samples: each joint at most half a sample step from one.
    Qr = np.random.default_rng(1).uniform(robot.lower, robot.upper, (2000, 15))
    Qr[:, 3:] = 0.0
    Tr = robot.fk_batch(Qr)
    for k, c in enumerate(caps):
        keys = np.concatenate(rows[k])
        cells_k, vox_k = keys // (nv ** 3), keys % (nv ** 3)
        indptr.append(np.searchsorted(cells_k, np.arange(total + 1)).astype(np.int64))
        indices.append(vox_k.astype(np.int32))
        # rho_j: largest distance of the capsule's points from joint j's axis line.
        ends = np.stack([np.asarray(c.a), np.asarray(c.b)])
        W = np.einsum("bij,pj->bpi", Tr[:, link_of[k], :3, :3], ends) + Tr[:, link_of[k], None, :3, 3]
        motion = 0.0
        for j in range(3):
            Tj = Tr[:, robot.link_index[f"link_{j + 1}"]]
            z, o = Tj[:, :3, 2], Tj[:, :3, 3]
            rel = W - o[:, None, :]
            along = np.einsum("bpi,bi->bp", rel, z)
            rho = np.linalg.norm(rel - along[..., None] * z[:, None, :], axis=-1).max()
            motion += rho * cell[j] / (2 * spec.sub)
        spacing = np.linalg.norm(np.subtract(c.b, c.a)) / max(1, pts_per[k] - 1)
        threshold.append(c.radius + motion + spacing / 2 + voxel * math.sqrt(3))
    key = map_key(robot, spec, caps)
    return CSpaceMap(spec, lo, hi, origin, voxel, caps, indptr, indices, np.array(threshold), key)


class MapError(GraspError):
    """The precomputed map is missing or damaged and may not be built here."""

    code = ResultCode.STAGE_UNAVAILABLE


def load_or_build(robot: RobotModel, cache_dir: Path, spec: MapSpec | None = None, progress=None,
                  build: bool = True) -> CSpaceMap:
    """The cached map for this URDF, resolution and payload, built (and cached) when missing
    or damaged; with ``build`` False a missing or damaged map raises MapError instead."""
    spec = spec or MapSpec()
    caps = capsules_of(robot)
    key = map_key(robot, spec, caps)
    path = cache_dir / f"cspace_map_{key}.npz"
    problem = f"no map {path.name} in {cache_dir}"
    if path.is_file():
        try:
            with np.load(path) as z:
                k = len(caps)
                m = CSpaceMap(spec, z["lo"], z["hi"], z["origin"], float(z["voxel"]), caps,
                              [z[f"indptr_{i}"] for i in range(k)], [z[f"indices_{i}"] for i in range(k)],
                              z["threshold"], str(z["key"]))
            if m.key == key:
                return m
            problem = f"map {path} holds key {m.key}, not {key}"
        except (OSError, KeyError, ValueError, EOFError) as exc:  # a damaged cache is rebuilt
            problem = f"map {path} is damaged ({type(exc).__name__}: {exc})"
    if not build:
        raise MapError(problem)
    m = build_map(robot, spec, progress or (lambda s: print(s, file=sys.stderr, flush=True)))
    m.save(path)
    return m
