"""A vectorised proof that configurations are collision-free, in front of FCL (layer: core; numpy, scipy).

Checking a path at 1 cm of link motion means hundreds of configurations, and FCL
answers one pair at a time from Python.  Most of those configurations are far from
touching anything, and a cheap sufficient test proves it for a whole batch at once,
by separating axes:

* The support of each robot primitive along a unit direction n (how far it reaches
  from its centre) is exact: a box ``sum_i |n.R_i| e_i``, a cylinder
  ``|n.z| L/2 + r sqrt(1 - (n.z)^2)``, a sphere ``r``.
* An object is convex or replaced by its convex hull (which contains it).  A robot
  primitive and an object are apart if some axis separates their projections: the
  object's face normals (then the gap is also a lower bound on their distance) and
  the primitive's own axes.
* Two robot primitives are apart if one of their 3 + 3 axes, the 9 cross products
  or the line between their centres separates them.

The test never claims "free" for a configuration in collision (each axis is a
proof); it may fail to prove a free one, and those go to FCL.  It shares no code
with FCL's narrow phase; tests compare the two on random configurations.
"""

from __future__ import annotations

import numpy as np


def hull_planes(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outward unit normals (F, 3) and offsets (F,) of the convex hull of vertices (V, 3) m:
    the hull is {x : normals @ x <= offsets}."""
    from scipy.spatial import ConvexHull

    eq = ConvexHull(vertices).equations  # n . x + c <= 0 inside
    return eq[:, :3].copy(), -eq[:, 3].copy()


def solid_hull_planes(solid) -> tuple[np.ndarray, np.ndarray]:
    """The hull planes (normals (F, 3), offsets (F,)) of a Solid: a convex one's own faces,
    else the hull of its vertices (scipy, imported only then)."""
    if solid.is_convex():
        return solid.normals, solid.offsets
    return hull_planes(solid.vertices)


def support_terms(kind: str, dims) -> tuple[np.ndarray, float, float]:
    """(e (3,), disc radius, ball radius) m of a 'box' (full sizes), 'cylinder' (radius,
    length, axis z) or 'sphere' (radius): the support along unit n in the primitive's
    axes R is ``sum_i |n.R_i| e_i + disc sqrt(1 - (n.R_z)^2) + ball``."""
    if kind == "box":
        return 0.5 * np.asarray(dims, dtype=float), 0.0, 0.0
    if kind == "cylinder":
        return np.array([0.0, 0.0, 0.5 * float(dims[1])]), float(dims[0]), 0.0
    return np.zeros(3), 0.0, float(dims[0])


class FreeCertificate:
    """The batch test for one robot's primitives in one scene.

    primitives: (kind, dims) per robot primitive; objects: each object's world vertices
    (V, 3) m; self_pairs (K, 2) primitive indices checked for self-collision; hulls each
    object's convex hull planes (normals (F, 3), offsets (F,)), from solid_hull_planes.  Pairs
    whose bounding spheres (and an object's bounding box) do not meet are apart at
    once; only the others are tested on axes.
    """

    def __init__(self, primitives: list[tuple[str, tuple[float, ...]]], objects: list[np.ndarray],
                 self_pairs: np.ndarray, hulls: list[tuple[np.ndarray, np.ndarray]]):
        terms = [support_terms(k, d) for k, d in primitives]
        self.half = np.array([t[0] for t in terms]).reshape(-1, 3)  # (P, 3)
        self.disc = np.array([t[1] for t in terms])  # (P,)
        self.ball = np.array([t[2] for t in terms])  # (P,)
        self.radius = np.linalg.norm(self.half + self.disc[:, None] * np.array([1.0, 0.0, 0.0]), axis=1) + self.ball
        # Along its own axis i a primitive reaches e_i, plus the disc radius across a
        # cylinder's axis, plus the ball radius.
        self.own_reach = self.half + self.disc[:, None] * np.array([1.0, 1.0, 0.0]) + self.ball[:, None]  # (P, 3)
        self.vertices = [np.asarray(v, dtype=float) for v in objects]
        self.planes = list(hulls)  # each object's hull planes (normals, offsets): solid_hull_planes
        self.lo = np.array([v.min(axis=0) for v in self.vertices]).reshape(-1, 3)
        self.hi = np.array([v.max(axis=0) for v in self.vertices]).reshape(-1, 3)
        self.self_pairs = np.asarray(self_pairs, dtype=int).reshape(-1, 2)
        self._pair_reach = self.radius[self.self_pairs[:, 0]] + self.radius[self.self_pairs[:, 1]]

    def _support(self, R: np.ndarray, n: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Supports (N, A) of primitives idx (N,) with axes R (N, 3, 3) along unit axes n (N, A, 3)."""
        dots = np.abs(n @ R)  # (N, A, 3): |n . R_i|
        return (dots @ self.half[idx][:, :, None])[..., 0] + self.disc[idx][:, None] * np.sqrt(
            np.clip(1.0 - dots[..., 2] ** 2, 0.0, 1.0)) + self.ball[idx][:, None]

    def _separation(self, axes: np.ndarray, delta: np.ndarray, Ra: np.ndarray, Rb: np.ndarray, i: np.ndarray,
                    j: np.ndarray) -> np.ndarray:
        """(N,) the largest gap between primitives i and j (N,) along any of axes (N, A, 3)
        (not yet unit; zero-length ones are skipped); delta (N, 3) joins their centres."""
        norm = np.sqrt((axes * axes).sum(axis=2, keepdims=True))
        usable = norm[..., 0] > 1e-9
        axes = axes / np.where(usable[..., None], norm, 1.0)
        sep = np.abs((axes @ delta[:, :, None])[..., 0]) - self._support(Ra, axes, i) - self._support(Rb, axes, j)
        return np.where(usable, sep, -np.inf).max(axis=1)

    def object_clearance(self, T_prims: np.ndarray, excused: np.ndarray | None = None) -> np.ndarray:
        """Lower bounds (B,) m on the distance from the robot to every object; <= 0 where some
        primitive could not be proved apart from some object (it may or may not touch).
        ``excused`` (P, K) bool marks pairs not to count (a fingertip and its grasp target).

        T_prims: (B, P, 4, 4) world poses of the primitives."""
        B = T_prims.shape[0]
        if not self.vertices:
            return np.full(B, np.inf)
        c = T_prims[..., :3, 3]
        # Bounding sphere to the object's bounding box: a distance bound for far pairs.
        out_of_box = np.maximum(np.maximum(self.lo - c[:, :, None], c[:, :, None] - self.hi), 0.0)  # (B, P, K, 3)
        gaps = np.sqrt((out_of_box * out_of_box).sum(axis=3)) - self.radius[None, :, None]  # (B, P, K)
        if excused is not None:
            gaps[:, excused] = np.inf
        for k, (normals, offsets) in enumerate(self.planes):
            b, p = np.nonzero(gaps[:, :, k] <= 0.0)
            if len(b) == 0:
                continue
            T = T_prims[b, p]  # (N, 4, 4)
            R = T[:, :3, :3]
            # The object's face normals: the primitive wholly outside one face plane.
            gap = (T[:, :3, 3] @ normals.T - self._support(R, np.broadcast_to(normals, (len(b),) + normals.shape), p)
                   - offsets).max(axis=1)
            # The primitive's own axes: its extent against the object's vertices' projections.
            todo = gap <= 0.0
            if todo.any():
                Rt = R[todo]
                proj = self.vertices[k] @ Rt  # (N', V, 3)
                centre = np.einsum("nki,nk->ni", Rt, T[todo, :3, 3])
                reach = self.own_reach[p[todo]]
                gap[todo] = np.maximum(proj.min(axis=1) - (centre + reach), (centre - reach) - proj.max(axis=1)).max(axis=1)
            gaps[b, p, k] = gap
        return gaps.min(axis=(1, 2))

    def self_clearance(self, T_prims: np.ndarray, constant: np.ndarray | None = None) -> np.ndarray:
        """Lower bounds (B, K) m on the distance between the primitives of each self-collision
        pair; <= 0 where the pair is not separated on any of its 16 test axes (3 + 3 own
        axes, their 9 cross products, the line between the centres).  ``constant`` (K,) bool
        marks pairs whose relative pose is the same in the whole batch (none of the joints
        between them moves): those are computed once."""
        if constant is not None and constant.any():
            gaps = np.empty((T_prims.shape[0], len(self.self_pairs)))
            gaps[:, constant] = self._pair_gaps(T_prims[:1], np.nonzero(constant)[0])[0]
            if not constant.all():
                gaps[:, ~constant] = self._pair_gaps(T_prims, np.nonzero(~constant)[0])
            return gaps
        return self._pair_gaps(T_prims, np.arange(len(self.self_pairs)))

    def _pair_gaps(self, T_prims: np.ndarray, which: np.ndarray) -> np.ndarray:
        """:meth:`self_clearance` for the self-collision pairs ``which`` (indices), (B, len(which))."""
        B = T_prims.shape[0]
        pairs = self.self_pairs[which]
        if len(pairs) == 0:
            return np.full((B, 0), np.inf)
        c = T_prims[..., :3, 3]
        i, j = pairs[:, 0], pairs[:, 1]
        # Bounding spheres first, coordinate by coordinate (5x faster than on (B, K, 3) rows).
        x, y, z = np.moveaxis(c, 2, 0)
        gaps = (np.sqrt((x[:, j] - x[:, i]) ** 2 + (y[:, j] - y[:, i]) ** 2 + (z[:, j] - z[:, i]) ** 2)
                - self._pair_reach[which])
        b, k = np.nonzero(gaps <= 0.0)  # (B, K) near pairs
        if len(b) == 0:
            return gaps
        i, j = i[k], j[k]
        Ra, Rb = T_prims[b, i, :3, :3], T_prims[b, j, :3, :3]  # (N, 3, 3)
        delta = c[b, j] - c[b, i]  # (N, 3)
        A, Bx = np.swapaxes(Ra, 1, 2), np.swapaxes(Rb, 1, 2)  # rows are the axes
        # The 7 cheap axes first (own axes, centre line); the 9 cross products only for
        # the pairs those leave unseparated.
        sep = self._separation(np.concatenate([A, Bx, delta[:, None, :]], axis=1), delta, Ra, Rb, i, j)
        todo = sep <= 0.0
        if todo.any():
            a_, b_ = A[todo][:, :, None, :], Bx[todo][:, None, :, :]  # the 9 cross products, written out
            cross = np.stack([a_[..., 1] * b_[..., 2] - a_[..., 2] * b_[..., 1],
                              a_[..., 2] * b_[..., 0] - a_[..., 0] * b_[..., 2],
                              a_[..., 0] * b_[..., 1] - a_[..., 1] * b_[..., 0]], axis=-1).reshape(-1, 9, 3)
            sep[todo] = np.maximum(sep[todo], self._separation(cross, delta[todo], Ra[todo], Rb[todo], i[todo], j[todo]))
        gaps[b, k] = sep
        return gaps
