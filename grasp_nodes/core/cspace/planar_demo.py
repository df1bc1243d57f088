"""The two-dimensional example of fig. 5.4: a two-link planar arm (layer: core; numpy only).

Cartesian space and configuration space are both 64 x 64.  The precomputed map lists,
for every configuration cell, the Cartesian cells the arm can cover anywhere inside
that cell's joint ranges (sampled sub-configurations, each sample's points grown by
the motion possible between samples, the link radius and half a cell, so the map is
conservative).  Free configuration space is built from it by both of the report's
methods, and searched by the seeded search with local control between seeds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .search import local_control, seeded_search, wavefront


@dataclass
class TwoLinkWorld:
    l1: float = 1.0  # m
    l2: float = 0.8
    link_radius: float = 0.04
    extent: float = 2.0  # Cartesian grid covers [-extent, extent]^2
    n: int = 64  # cells per axis, both spaces
    obstacles: tuple = ((1.15, 0.35, 1.55, 0.75),)  # axis-aligned boxes (xmin, ymin, xmax, ymax), m

    @property
    def cell(self) -> float:
        return 2 * self.extent / self.n

    @property
    def joint_cell(self) -> float:
        return 2 * math.pi / self.n

    def joint_centre(self, idx) -> np.ndarray:
        return -math.pi + (np.asarray(idx, float) + 0.5) * self.joint_cell

    def joint_index(self, q) -> tuple[int, int]:
        k = np.floor((np.asarray(q) + math.pi) / self.joint_cell).astype(int) % self.n
        return int(k[0]), int(k[1])

    def link_points(self, q: np.ndarray, per_link: int = 12) -> np.ndarray:
        """Points along both links (K, 2) for configurations q (..., 2)."""
        q = np.atleast_2d(q)
        t = np.linspace(0, 1, per_link)
        elbow = np.stack([self.l1 * np.cos(q[:, 0]), self.l1 * np.sin(q[:, 0])], -1)
        tip = elbow + np.stack([self.l2 * np.cos(q[:, 0] + q[:, 1]), self.l2 * np.sin(q[:, 0] + q[:, 1])], -1)
        a = t[None, :, None] * elbow[:, None, :]
        b = elbow[:, None, :] + t[None, :, None] * (tip - elbow)[:, None, :]
        return np.concatenate([a, b], axis=1)  # (B, 2 per_link, 2)

    def occupancy(self) -> np.ndarray:
        """Cartesian cells (n, n) overlapping an obstacle."""
        edges = -self.extent + np.arange(self.n + 1) * self.cell
        lo, hi = edges[:-1], edges[1:]
        occ = np.zeros((self.n, self.n), dtype=bool)
        for x0, y0, x1, y1 in self.obstacles:
            occ |= ((hi > x0) & (lo < x1))[:, None] & ((hi > y0) & (lo < y1))[None, :]
        return occ

    def build_map(self, sub: int = 3) -> tuple[np.ndarray, np.ndarray]:
        """Method-1 map in CSR form: C-cell c covers Cartesian cells indices[indptr[c]:indptr[c+1]]."""
        n = self.n
        offs = (np.arange(sub) + 0.5) / sub - 0.5  # sub-configurations inside a cell
        ii, jj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        base = self.joint_centre(np.stack([ii.ravel(), jj.ravel()], -1))  # (n^2, 2)
        # Motion of any arm point between neighbouring samples: bounded by reach x joint step.
        step = self.joint_cell / sub
        sweep = (self.l1 + self.l2) * step + self.l2 * step
        margin = sweep / 2 + self.link_radius + self.cell * math.sqrt(2) / 2
        grow = int(math.ceil(margin / self.cell))
        if n > 64:  # the map is kept as a dense (n^2, n^2) matrix: 16 MB at n = 64
            raise ValueError(f"the two-link demo builds its map for at most 64 x 64 cells, not {n} x {n}")
        covered = np.zeros((n * n, n * n), dtype=bool)
        for a in offs:
            for b in offs:
                q = base + np.array([a, b]) * self.joint_cell
                P = self.link_points(q)  # (n^2, K, 2)
                k = np.floor((P + self.extent) / self.cell).astype(int)
                for dx in range(-grow, grow + 1):
                    for dy in range(-grow, grow + 1):
                        kx, ky = k[..., 0] + dx, k[..., 1] + dy
                        # a cell counts when its centre lies within the margin of the point
                        cx = -self.extent + (kx + 0.5) * self.cell
                        cy = -self.extent + (ky + 0.5) * self.cell
                        near = np.hypot(cx - P[..., 0], cy - P[..., 1]) <= margin
                        ok = near & (kx >= 0) & (kx < n) & (ky >= 0) & (ky < n)
                        rows = np.broadcast_to(np.arange(n * n)[:, None], kx.shape)
                        covered[rows[ok], (kx * n + ky)[ok]] = True
        indptr = np.concatenate([[0], np.cumsum(covered.sum(axis=1))])
        indices = np.nonzero(covered)[1]
        return indptr, indices


def free_by_method_1(indptr: np.ndarray, indices: np.ndarray, occupied: np.ndarray) -> np.ndarray:
    """Each configuration cell asks its Cartesian cells: free iff none is occupied."""
    hit = occupied.ravel()[indices].astype(np.int64)
    counts = np.add.reduceat(np.append(hit, 0), indptr[:-1]) if len(hit) else np.zeros(len(indptr) - 1, int)
    counts = np.where(np.diff(indptr) > 0, counts, 0)
    return counts == 0


def free_by_method_2(indptr: np.ndarray, indices: np.ndarray, occupied: np.ndarray) -> np.ndarray:
    """Each occupied Cartesian cell marks the configurations it blocks (the transposed map)."""
    rows = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))
    order = np.argsort(indices, kind="stable")
    t_indices = rows[order]
    t_indptr = np.searchsorted(indices[order], np.arange(occupied.size + 1))
    blocked = np.zeros(len(indptr) - 1, dtype=bool)
    for cell in np.nonzero(occupied.ravel())[0]:
        blocked[t_indices[t_indptr[cell]:t_indptr[cell + 1]]] = True
    return ~blocked


@dataclass
class DemoResult:
    world: TwoLinkWorld
    occupied: np.ndarray
    free: np.ndarray  # (n, n) configuration cells
    start: tuple[int, int]
    goal: tuple[int, int]
    seeded: object
    executed: list[tuple[int, ...]]  # configuration cells the arm passes through
    wavefront_steps: int


def run_demo(world: TwoLinkWorld | None = None, start_q=(math.pi / 2 - 0.15, 0.15), goal_q=(-0.5, 1.4)) -> DemoResult:
    world = world or TwoLinkWorld()
    occ = world.occupancy()
    indptr, indices = world.build_map()
    free = free_by_method_1(indptr, indices, occ).reshape(world.n, world.n)
    s, g = world.joint_index(start_q), world.joint_index(goal_q)
    sd = seeded_search(free, s, g, spacing=10, radius=8)
    wf = wavefront(free, s, g)
    executed = (local_control(free, [sd.seeds[k] for k in sd.seed_path], sd.path)
                if sd.path is not None and sd.seed_path is not None else [])
    return DemoResult(world, occ, free, s, g, sd, executed, wf.steps)
