"""Polyhedra with planar polygonal faces (layer: core; numpy only).

A :class:`Polyhedron` is the shape every scene object becomes: vertices (V, 3) in
metres, faces as lists of vertex indices counter-clockwise seen from outside, and
per-face outward unit normals and plane offsets (n . x = offset on the face).
Faces may be non-convex and the solid may be non-convex; faces must be planar and
the surface closed and consistently oriented.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import GraspError, ResultCode
from .geometry import cross_rows, norm3


class PolyhedronError(GraspError):
    """Raised with a message naming the offending face or edge; the loader adds file/object."""

    code = ResultCode.INVALID_SCENE

    def __init__(self, message: str, field: str):
        super().__init__(message)
        self.field = field


def _face_planes(V: np.ndarray, faces: list) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """For each face (index arrays of at least three valid vertices of V (N, 3)): its unit
    normal (F, 3) by Newell's area vector (normal times twice the area: per component, the sum
    over its edges (p, q) of (p_y - q_y)(p_z + q_z) and its cycles), plane offset (F,) (the
    mean of its vertices'), twice its area (F,) and its vertices' largest distance from that
    plane (F,), m.

    Faces of one length are done together, with the arithmetic of a loop over the faces (each
    edge sum in order, the vector norm's dot, each projection), so the values are the same
    (a mesh's thousand triangles, validated again whenever the solid is moved)."""
    F = len(faces)
    normals, offsets, area2, deviation = np.zeros((F, 3)), np.zeros(F), np.zeros(F), np.zeros(F)
    lengths = np.array([len(f) for f in faces])
    for k in np.unique(lengths).tolist():
        idx = np.flatnonzero(lengths == k)
        P = V[np.array([faces[i] for i in idx.tolist()])]  # (M, k, 3)
        nxt = np.roll(P, -1, axis=1)
        area_vec = np.stack([((P[..., 1] - nxt[..., 1]) * (P[..., 2] + nxt[..., 2])).sum(axis=1),
                             ((P[..., 2] - nxt[..., 2]) * (P[..., 0] + nxt[..., 0])).sum(axis=1),
                             ((P[..., 0] - nxt[..., 0]) * (P[..., 1] + nxt[..., 1])).sum(axis=1)], axis=1)
        a2 = np.sqrt(np.vecdot(area_vec, area_vec))  # vecdot: the dot product np.linalg.norm takes of a vector
        with np.errstate(divide="ignore", invalid="ignore"):
            n = area_vec / a2[:, None]
        d = np.matmul(P, n[:, :, None])[..., 0]  # (M, k)
        off = d.mean(axis=1)
        normals[idx], offsets[idx], area2[idx] = n, off, a2
        deviation[idx] = np.abs(d - off[:, None]).max(axis=1)
    return normals, offsets, area2, deviation


def _plane_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (3,) spanning the plane with normal n, with u x v = n."""
    # Python floats: the same double products as numpy scalars, at a fraction of the cost
    n0, n1, n2 = (float(x) for x in n)
    a0, a1, a2 = (1.0, 0.0, 0.0) if abs(n0) < 0.9 else (0.0, 1.0, 0.0)
    u = np.array([n1 * a2 - n2 * a1, n2 * a0 - n0 * a2, n0 * a1 - n1 * a0])
    u /= norm3(u)
    u0, u1, u2 = u.tolist()
    return u, np.array([n1 * u2 - n2 * u1, n2 * u0 - n0 * u2, n0 * u1 - n1 * u0])


def triangulate_polygon(points2d: np.ndarray) -> list[tuple[int, int, int]]:
    """Ear-clipping triangulation of a simple counter-clockwise polygon (N, 2).

    Returns index triples, counter-clockwise.  Handles non-convex polygons; O(N^2).
    """
    # Python floats: the same double arithmetic as numpy scalars, without their cost
    pts = [tuple(p) for p in np.asarray(points2d, dtype=float).tolist()]
    idx = list(range(len(pts)))
    tris: list[tuple[int, int, int]] = []

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    guard = 0
    while len(idx) > 3 and guard < 10 * len(pts) ** 2:
        guard += 1
        n = len(idx)
        for k in range(n):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % n]
            a, b, c = pts[i0], pts[i1], pts[i2]
            if cross(a, b, c) <= 1e-14:  # reflex or collinear corner: not an ear
                if abs(cross(a, b, c)) <= 1e-14 and n > 3:
                    # a collinear vertex contributes no area; drop it from the outline
                    pass
                else:
                    continue
            inside = False
            for j in idx:
                if j in (i0, i1, i2):
                    continue
                p = pts[j]
                if cross(a, b, p) >= -1e-14 and cross(b, c, p) >= -1e-14 and cross(c, a, p) >= -1e-14:
                    inside = True
                    break
            if inside:
                continue
            if abs(cross(a, b, c)) > 1e-14:
                tris.append((i0, i1, i2))
            idx.pop(k)
            break
        else:
            break  # no ear found: polygon not simple; stop rather than loop forever
    if len(idx) == 3:
        a, b, c = (pts[i] for i in idx)
        if abs(cross(a, b, c)) > 1e-14:
            tris.append((idx[0], idx[1], idx[2]))
    return tris


# Point-triangle pairs worked out at once by contains and closest_points: a block of points
# at a time, so that a scan of 100 000 triangles asked about a thousand points does not
# make (N, T, 3) temporaries of gigabytes (each pair costs about 30 doubles of them).
PAIRS_PER_BLOCK = 2_000_000


PLANES_PER_BLOCK = 256  # face planes is_convex tests at once
DENSE_TRIANGLES = 32  # closest_points tests this few triangles exactly without bounding them first
TREE_TRIANGLES = 2048  # closest_points finds the triangles near a point in a k-d tree beyond this many
TREE_RADIUS_FACTOR = 4.0  # triangles larger than this many median radii are tested densely, not in the tree
RAY_TILT = np.array([0.0123, 0.0171, 0.0097])  # tilts the rays of inside tests off the axes (and a CAD mesh's edges)


def _points_per_block(n_triangles: int) -> int:
    return max(1, PAIRS_PER_BLOCK // max(n_triangles, 1))


def winding_numbers(tris: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Generalised winding number (N,) of the closed triangles ``tris`` (T, 3, 3), wound
    counter-clockwise from outside, about each of ``points`` (N, 3): 1 inside, 0 outside."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    step = _points_per_block(len(tris))
    if len(points) > step:
        return np.concatenate([winding_numbers(tris, points[i:i + step]) for i in range(0, len(points), step)])
    # corners relative to each point, one (N, T) array per coordinate: the triple product
    # and the dot products written out (np.cross and einsum cost a third more here)
    ax, ay, az = (tris[None, :, 0, k] - points[:, None, k] for k in range(3))
    bx, by, bz = (tris[None, :, 1, k] - points[:, None, k] for k in range(3))
    cx, cy, cz = (tris[None, :, 2, k] - points[:, None, k] for k in range(3))
    la, lb, lc = np.sqrt(ax * ax + ay * ay + az * az), np.sqrt(bx * bx + by * by + bz * bz), \
        np.sqrt(cx * cx + cy * cy + cz * cz)
    det = ax * (by * cz - bz * cy) + ay * (bz * cx - bx * cz) + az * (bx * cy - by * cx)
    den = la * lb * lc + (ax * bx + ay * by + az * bz) * lc + (bx * cx + by * cy + bz * cz) * la \
        + (cx * ax + cy * ay + cz * az) * lb
    return np.arctan2(det, den).sum(axis=1) / (2.0 * np.pi)  # solid angles (Van Oosterom and Strackee)


def closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Nearest point (..., 3) to ``p`` of the triangle with corners ``a``, ``b``, ``c``, all
    (..., 3) broadcast together (Ericson, Real-Time Collision Detection 5.1.5); NaN in the
    interior case of a zero-area triangle."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.sum(ab * ap, -1), np.sum(ac * ap, -1)
    bp = p - b
    d3, d4 = np.sum(ab * bp, -1), np.sum(ac * bp, -1)
    cp = p - c
    d5, d6 = np.sum(ab * cp, -1), np.sum(ac * cp, -1)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        v = vb * denom
        w = vc * denom
        q = a + ab * v[..., None] + ac * w[..., None]  # interior of the face
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    regions = [
        ((d1 <= 0) & (d2 <= 0), a + 0 * q),
        ((d3 >= 0) & (d4 <= d3), b + 0 * q),
        ((d6 >= 0) & (d5 <= d6), c + 0 * q),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * t_ab[..., None]),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * t_ac[..., None]),
        ((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), b + (c - b) * t_bc[..., None]),
    ]
    done = np.zeros(q.shape[:-1], dtype=bool)
    for mask, point in regions:
        take = mask & ~done
        q = np.where(take[..., None], point, q)
        done |= take
    return q


def components_in_order(n: int, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The connected components of the graph on ``n`` nodes with edges a[i] - b[i] (each
    (E,)), numbered in the order of their least node: (nodes (n,) sorted by component and
    ascending within one, bounds (C + 1,)), component k being nodes[bounds[k]:bounds[k + 1]].
    scipy's connected components; linear but for the sorts."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if not n:
        return np.zeros(0, dtype=np.int64), np.zeros(1, dtype=np.int64)
    count, labels = connected_components(coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(n, n)),
                                         directed=False)
    first = np.full(count, n)
    np.minimum.at(first, labels, np.arange(n))
    rank = np.empty(count, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(count)
    component = rank[labels]
    return np.argsort(component, kind="stable"), np.searchsorted(np.sort(component), np.arange(count + 1))


def reverse_edges(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For directed edges a[i] -> b[i] (E,) of vertex indices: the index (E,) of the last
    edge b[i] -> a[i] among them (-1 where there is none), and whether each edge is the last
    with its own ends (E,) bool (a surface that is closed and consistently wound has each
    once).  One sort of the edges."""
    a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
    if not len(a):
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool)
    n = int(max(a.max(), b.max())) + 1
    code = a * n + b
    order = np.argsort(code, kind="stable")
    sorted_code = code[order]
    last_sorted = np.r_[sorted_code[1:] != sorted_code[:-1], True]
    is_last = np.zeros(len(a), dtype=bool)
    is_last[order[last_sorted]] = True
    keys, at_key = sorted_code[last_sorted], order[last_sorted]  # each pair of ends once, by its last edge
    at = np.minimum(np.searchsorted(keys, b * n + a), len(keys) - 1)
    return np.where(keys[at] == b * n + a, at_key[at], -1), is_last


def _coplanar_regions(tris: np.ndarray, n: np.ndarray, off: np.ndarray, sliver: np.ndarray, host: np.ndarray,
                      scale: float) -> list[list[int]]:
    """The regions of :meth:`Polyhedron.from_triangles`: triangles (T, 3) joined across each
    edge whose two triangles have unit normals ``n`` (T, 3) within 1e-9 of each other (as a
    cosine) and plane offsets ``off`` (T,) within 1e-7 of ``scale`` (slivers joining none
    that way), and each sliver with its ``host``; as lists of triangle indices, ascending,
    the regions in the order of their first triangle.  One sort of the directed edges and
    scipy's connected components (a 300 000-triangle scan's loop over its edges took 4 s)."""
    T = len(tris)
    owner = np.repeat(np.arange(T), 3)
    across, is_last = reverse_edges(tris.reshape(-1), tris[:, [1, 2, 0]].reshape(-1))
    pair = is_last & (across >= 0)  # each directed edge once, by its last triangle, as a dict of them would
    t, u = owner[pair], owner[across[pair]]
    ok = ~sliver[t] & ~sliver[u]
    t, u = t[ok], u[ok]
    joined = (np.einsum("ij,ij->i", n[t], n[u]) > 1 - 1e-9) & (np.abs(off[t] - off[u]) < 1e-7 * scale)
    nodes, bounds = components_in_order(T, np.concatenate([t[joined], np.arange(T)]), np.concatenate([u[joined], host]))
    members = nodes.tolist()
    return [members[bounds[k]:bounds[k + 1]] for k in range(len(bounds) - 1)]


def _moller_trumbore(o: np.ndarray, d: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray, ...]:
    """(det, u, v, t), each (M,), of each ray o[i] + t d[i] against triangle tris[i] (o and d
    (M, 3), tris (M, 3, 3)), row by row: the ray meets the plane at barycentric (u, v),
    parameter t; det = -d . (e1 x e2), positive where the ray enters through the triangle's
    front (NaN and inf where det is 0)."""
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    pvec = cross_rows(d, e2)
    det = np.einsum("nk,nk->n", e1, pvec)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        tvec = o - tris[:, 0]
        u = np.einsum("nk,nk->n", tvec, pvec) * inv
        qvec = cross_rows(tvec, e1)
        v = np.einsum("nk,nk->n", d, qvec) * inv
        t = np.einsum("nk,nk->n", e2, qvec) * inv
    return det, u, v, t


def _ray_meets_triangle(o: np.ndarray, d: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Whether each ray o[i] + t d[i], t > 0, meets triangle tris[i] (its edges included),
    (M,) bool, o and d (M, 3), tris (M, 3, 3): Moller-Trumbore, row by row."""
    det, u, v, t = _moller_trumbore(o, d, tris)
    with np.errstate(invalid="ignore"):
        return (np.abs(det) > 1e-18) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)


def _nearest_of(points: np.ndarray, tris: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest point (N, 3) of the triangles ``tris`` (T, 3, 3) to each of ``points`` (N, 3)
    and the distances (N,), over (point, triangle) pairs ``rows``, ``cols`` (K,) sorted by
    point then triangle that hold every triangle nearest to each point (the first nearest
    triangle's point is the answer)."""
    p = points[rows]
    corners = tris[cols]
    q = closest_on_triangles(p, corners[:, 0], corners[:, 1], corners[:, 2])  # (K, 3)
    dist = np.linalg.norm(q - p, axis=-1)  # (K,)
    # A zero-area triangle (a sliver a mesh may carry) gives 0/0 in its interior
    # case; its edges belong to its neighbours too, so it can simply be skipped.
    dist = np.where(np.isnan(dist), np.inf, dist)
    nearest = np.full(len(points), np.inf)
    np.minimum.at(nearest, rows, dist)
    at_nearest = np.flatnonzero(dist == nearest[rows])
    _, first = np.unique(rows[at_nearest], return_index=True)
    k = at_nearest[first]  # per point, its first triangle at the nearest distance
    return q[k], dist[k]


@dataclass
class Polyhedron:
    """A closed polyhedral surface.

    vertices: (V, 3) m.  faces: list of index arrays, counter-clockwise from outside.
    normals: (F, 3) outward unit normals.  offsets: (F,) with normals[f] . x = offsets[f]
    on face f.  areas: (F,) m^2.
    """

    vertices: np.ndarray
    faces: list  # (F,) index arrays or lists, counter-clockwise from outside
    normals: np.ndarray = field(init=False)
    offsets: np.ndarray = field(init=False)
    areas: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=float)
        self.faces = [np.asarray(f, dtype=int) for f in self.faces]
        self.validate()

    # -------------------------------------------------------------- checks
    def validate(self, edge_owners: dict | None = None) -> None:
        """Check indices, planarity, closure and orientation; raise PolyhedronError.

        ``edge_owners``: the directed edges of the same faces already checked closed and
        consistent (a rigid move of a checked solid): the index and edge checks, a Python
        loop over every face, are not run again; the planes, areas and volume are."""
        V = self.vertices
        if V.ndim != 2 or V.shape[1] != 3 or len(V) < 4:
            raise PolyhedronError("needs at least four vertices of three coordinates each", "vertices")
        if not np.all(np.isfinite(V)):
            raise PolyhedronError("has a non-finite coordinate", "vertices")
        if len(self.faces) < 4:
            raise PolyhedronError("needs at least four faces", "faces")
        extent = float(np.ptp(V, axis=0).max())
        if extent <= 0:
            raise PolyhedronError("all vertices coincide", "vertices")
        tol = 1e-6 * max(extent, 1e-3)
        plane_tol = 10 * tol  # 0.6 um on a 6 cm object: what a merged mesh face may deviate
        if edge_owners is not None:
            # A rigid move keeps every area and every face's flatness, but not the box's
            # longest side the tolerances scale with (a 75 mm square plate turned 140 degrees
            # about the vertical: 107 mm), so a solid checked where it was made could fail
            # where it is put (a 0.4 um triangle of a united random_urdfs blob did).  Moved,
            # it is held to tolerances from its size about its vertices' mean, which a move
            # keeps, and that stay looser than the first check's in every pose: that size is
            # at least the box's longest side and at most 2 sqrt(3) times it.
            size = 2.0 * float(np.sqrt(((V - self.centroid()) ** 2).sum(axis=1).max()))
            tol = 1e-6 * max(size, 1e-3) / 4
            plane_tol = 10 * 1e-6 * max(size, 1e-3) * 4
        # Each face's checks in turn, the first failure named: its vertex indices first, then
        # (for the faces before it, all at once) its area and planarity.
        bad_indices: tuple[int, str] | None = None
        for fi, f in enumerate(self.faces if edge_owners is None else ()):
            fl = f.tolist()
            if f.ndim != 1 or len(f) < 3:
                bad_indices = fi, f"face {fi} has fewer than three vertices"
            elif min(fl) < 0 or max(fl) >= len(V):
                bad_indices = fi, f"face {fi} has a vertex index out of range 0..{len(V) - 1}"
            elif len(set(fl)) != len(fl):
                bad_indices = fi, f"face {fi} repeats a vertex"
            if bad_indices is not None:
                break
        normals, offsets, area2, deviation = _face_planes(V, self.faces[:bad_indices[0]] if bad_indices else self.faces)
        for fi in np.flatnonzero((area2 <= tol * tol) | (deviation > plane_tol))[:1].tolist():
            if area2[fi] <= tol * tol:
                raise PolyhedronError(f"face {fi} has no area", f"faces[{fi}]")
            raise PolyhedronError(f"face {fi} is not planar (a vertex lies {deviation[fi]:.3g} m off its plane)",
                                  f"faces[{fi}]")
        if bad_indices is not None:
            raise PolyhedronError(bad_indices[1], f"faces[{bad_indices[0]}]")
        areas = 0.5 * area2
        self.__dict__["_edge_owners"] = self._closed_edges() if edge_owners is None else edge_owners  # see edge_owners
        self.normals = np.array(normals)
        self.offsets = np.array(offsets)
        self.areas = np.array(areas)
        if self.volume() <= 0:
            raise PolyhedronError("faces are clockwise seen from outside (the volume is negative)", "faces")

    def _closed_edges(self) -> dict[tuple[int, int], int]:
        """Directed edge -> its face, checked: every directed edge once, its reverse once."""
        directed: dict[tuple[int, int], int] = {}
        for fi, f in enumerate(self.faces):
            fl = f.tolist()
            for key in zip(fl, fl[1:] + fl[:1]):
                if key in directed:
                    raise PolyhedronError(
                        f"edge {key[0]}-{key[1]} runs the same way in faces {directed[key]} and {fi}: inconsistently oriented",
                        f"faces[{fi}]")
                directed[key] = fi
        for (a, b), fi in directed.items():
            if (b, a) not in directed:
                raise PolyhedronError(f"edge {a}-{b} of face {fi} has no neighbouring face: the surface is open", f"faces[{fi}]")
        return directed

    # ------------------------------------------------------------ geometry
    def volume(self) -> float:
        """Enclosed volume, m^3 (divergence theorem over the faces)."""
        return float(sum(a * o for a, o in zip(self.areas, self.offsets)) / 3.0)

    def centroid(self) -> np.ndarray:
        """Centre of the vertices (3,) (not the centre of mass)."""
        return self.vertices.mean(axis=0)

    def is_convex(self, tol: float = 1e-7) -> bool:
        """Whether every vertex lies on the inner side of every face plane, to ``tol`` of the
        solid's size; computed once per tolerance (V x F work for a convex solid, asked at
        every approach step).  A mesh stored in single precision (every STL) has its vertices
        up to about 1e-8 of its size off the planes fitted to its merged faces (a 68 mm
        capsule: 1.3 nm), which 1e-9 called concave; 1e-7 of the size (7 nm on 7 cm) holds
        no fingertip."""
        cache = self.__dict__.setdefault("_is_convex", {})
        if tol not in cache:
            scale = max(float(np.ptp(self.vertices, axis=0).max()), 1e-3)
            limit = tol * scale + 1e-12
            # First the corner of each face just past each edge against the plane of the face
            # across that edge: a reflex edge shows one outside, and a mesh with none is tested
            # whole.  Then face planes a block at a time: a non-convex mesh shows a vertex
            # outside one of the first few (the whole (V, F) product of a 9000-face scan took
            # 2 s and 300 MB; a convex bottle's neck, 100 000 faces in, took 0.4 s to find).
            convex = not self._reflex_corner(limit)
            for start in range(0, len(self.normals), PLANES_PER_BLOCK) if convex else ():
                end = start + PLANES_PER_BLOCK
                dist = self.vertices @ self.normals[start:end].T - self.offsets[start:end]
                if dist.max() > limit:
                    convex = False
                    break
            cache[tol] = convex
        return cache[tol]

    def _reflex_corner(self, limit: float) -> bool:
        """Whether, across some edge, the corner of the next face just past the edge lies
        more than ``limit`` (m) outside the face's plane: then some vertex does, and the
        solid is not convex.  One sort of the directed edges."""
        a, b, face, after = self.directed_edges()
        across, _ = reverse_edges(a, b)
        ok = across >= 0
        past = after[across[ok]]  # across edge (a, b) of a face: its neighbour's corner after a
        dist = (self.vertices[past] * self.normals[face[ok]]).sum(axis=1) - self.offsets[face[ok]]
        return bool(len(dist) and dist.max() > limit)

    def directed_edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every face's edges as arrays (E,) each: from vertex a to vertex b, counter-clockwise
        from outside, of face ``face``, whose next corner after b is ``after``."""
        sizes = np.array([len(f) for f in self.faces])
        a = np.concatenate(self.faces).astype(np.int64)
        start, size = np.repeat(np.cumsum(sizes) - sizes, sizes), np.repeat(sizes, sizes)
        pos = np.arange(len(a)) - start
        return a, a[start + (pos + 1) % size], np.repeat(np.arange(len(self.faces)), sizes), a[start + (pos + 2) % size]

    def face_triangles(self) -> list[np.ndarray]:
        """Triangulation of each face, a (k, 3) array of vertex indices per face,
        counter-clockwise from outside; computed once."""
        cached = self.__dict__.get("_face_triangles")
        if cached is not None:
            return cached
        out = []
        for f, n in zip(self.faces, self.normals):
            if len(f) == 3:
                out.append(f.reshape(1, 3).copy())
                continue
            u, v = _plane_basis(n)
            P = self.vertices[f]
            pts2 = np.stack([P @ u, P @ v], axis=1)
            out.append(np.array([(f[a], f[b], f[c]) for a, b, c in triangulate_polygon(pts2)], dtype=int).reshape(-1, 3))
        self.__dict__["_face_triangles"] = out
        return out

    def triangles(self) -> np.ndarray:
        """Triangulation of the faces, (T, 3) vertex indices, counter-clockwise from outside."""
        cached = self.__dict__.get("_triangles")
        if cached is None:
            cached = np.concatenate(self.face_triangles()).astype(int)
            self.__dict__["_triangles"] = cached
        return cached

    def triangle_faces(self) -> np.ndarray:
        """The face (T,) each triangle of :meth:`triangles` belongs to; computed once."""
        cached = self.__dict__.get("_triangle_faces")
        if cached is None:
            cached = np.repeat(np.arange(len(self.faces)), [len(t) for t in self.face_triangles()])
            self.__dict__["_triangle_faces"] = cached
        return cached

    def edge_owners(self) -> dict[tuple[int, int], int]:
        """The face of each directed edge (a, b) (vertex indices, counter-clockwise from
        outside), as :meth:`validate` found them; each edge's reverse is there too."""
        if "_edge_owners" not in self.__dict__:
            self.validate()
        return self.__dict__["_edge_owners"]

    def convex_faces(self) -> np.ndarray:
        """Whether each face (F,) is a convex polygon: every corner turns the way of the
        face's normal, to 1e-9 of its squared extent (a straight corner, a T-junction,
        counts as convex); computed once."""
        cached = self.__dict__.get("_convex_faces")
        if cached is None:
            out = []
            for f, n in zip(self.faces, self.normals):
                if len(f) == 3:
                    # A triangle turns one way at every corner (a sliver turns by nothing):
                    # convex, as the test below finds, without it (most faces of a mesh).
                    out.append(True)
                    continue
                P = self.vertices[f]
                turn = cross_rows(P - np.roll(P, 1, axis=0), np.roll(P, -1, axis=0) - P) @ n  # (k,) m^2
                scale = float(np.ptp(P, axis=0).max()) ** 2
                out.append(bool(turn.min() >= -1e-9 * scale))
            cached = np.array(out, dtype=bool)
            self.__dict__["_convex_faces"] = cached
        return cached

    def triangle_corners(self) -> np.ndarray:
        """Corners (T, 3, 3) of the triangulation, m; computed once."""
        cached = self.__dict__.get("_triangle_corners")
        if cached is None:
            cached = self.vertices[self.triangles()]
            self.__dict__["_triangle_corners"] = cached
        return cached

    def triangle_spheres(self) -> tuple[np.ndarray, np.ndarray]:
        """Centroids (T, 3) and bounding radii (T,) of the triangles, m; computed once."""
        cached = self.__dict__.get("_triangle_spheres")
        if cached is None:
            tris = self.triangle_corners()
            c = tris.mean(axis=1)
            cached = (c, np.linalg.norm(tris - c[:, None], axis=2).max(axis=1))
            self.__dict__["_triangle_spheres"] = cached
        return cached

    def rays_hit(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Whether each ray of a bundle, origins[i, k] + t directions[i], t > 0, meets the
        surface (N, K) bool; ``origins`` (N, K, 3), unit ``directions`` (N, 3): the K rays of
        a bundle are parallel and start near its first.

        A bundle keeps the triangles whose bounding sphere comes within its rays' spread of
        its first ray, in front of it; its rays are tested exactly against those
        (Moller-Trumbore, the triangle's edges included).  On a dense mesh (see
        :meth:`_rays_by_tree`) the triangles near each ray come from the k-d tree of their
        centroids instead (:meth:`_ray_pairs`): the same answer."""
        O = np.asarray(origins, dtype=float).reshape(len(origins), -1, 3)
        D = np.asarray(directions, dtype=float).reshape(-1, 3)
        K = O.shape[1]
        hit = np.zeros((len(O), K), dtype=bool)
        c, rad = self.triangle_spheres()
        if self._rays_by_tree() and len(O):
            rays, jj = self._ray_pairs(O.reshape(-1, 3), np.repeat(D, K, axis=0))
            ok = _ray_meets_triangle(O.reshape(-1, 3)[rays], D[rays // K], self.triangle_corners()[jj])
            hit.reshape(-1)[rays[ok]] = True
            return hit
        step = max(1, (1 << 20) // max(len(c), 1))  # bundles a block: (N, T) arrays of a million entries
        if len(O) > step:
            return np.concatenate([self.rays_hit(O[i:i + step], D[i:i + step]) for i in range(0, len(O), step)])
        spread = np.linalg.norm(O - O[:, :1], axis=2).max(axis=1)  # (N,)
        o = O[:, 0]
        # (c - o) . d and |c - o|^2 as products of the (N, 3) and (T, 3) rows (a pruning test:
        # the rounding of the expanded square is far below the spheres' radii)
        along = D @ c.T - np.einsum("nk,nk->n", o, D)[:, None]
        perp2 = (c * c).sum(axis=1)[None] - 2.0 * (o @ c.T) + (o * o).sum(axis=1)[:, None] - along ** 2
        reach = spread[:, None] + rad[None]
        ii, jj = np.nonzero((along > -reach) & (perp2 <= reach ** 2))
        if not len(ii):
            return hit
        ii, kk, jj = np.repeat(ii, K), np.tile(np.arange(K), len(jj)), np.repeat(jj, K)
        ok = _ray_meets_triangle(O[ii, kk], D[ii], self.triangle_corners()[jj])
        hit[ii[ok], kk[ok]] = True
        return hit

    def _box_and_ball(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """(least corner (3,), greatest corner (3,), the box's centre (3,), the radius about
        it holding every vertex, a little over), m; computed once."""
        cached = self.__dict__.get("_box_ball")
        if cached is None:
            lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
            centre = 0.5 * (lo + hi)
            cached = (lo, hi, centre, float(np.linalg.norm(self.vertices - centre, axis=1).max()) * (1 + 1e-9) + 1e-12)
            self.__dict__["_box_ball"] = cached
        return cached

    def _rays_by_tree(self) -> bool:
        """Whether rays are better cut from the k-d tree than tested against every triangle:
        beyond TREE_TRIANGLES, when a ray's samples (every r_max along about the ball's
        diameter 2 R0, each holding the centroids within 1.5 r_max: on a surface about
        1.1 T r_max / R0 pairs in all) and the large triangles, tested with every ray, come
        to under an eighth of the mesh.  A scan's even triangles pass (the pitcher: 3 400 of
        84 000); a hull of a few large triangles (r_max a third of R0) or a body with
        thousands of large ones beside small ones does not, and keeps the dense test."""
        cached = self.__dict__.get("_rays_tree")
        if cached is None:
            cached = False
            if len(self.triangle_spheres()[0]) > TREE_TRIANGLES:
                _, in_tree, r_max, large = self._centroid_tree()
                per_ray = 1.1 * len(in_tree) * r_max / self._box_and_ball()[3] + len(large)
                cached = 8 * per_ray < len(self.triangle_spheres()[0])
            self.__dict__["_rays_tree"] = cached
        return cached

    def _ray_pairs(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(ray, triangle) pairs (M,), (M,) holding every triangle each ray o[i] + t d[i],
        t > 0, can meet (o, d (R, 3), d unit), from the k-d tree of the centroids.

        A ray meets the triangles only inside the ball about the vertices' box centre that
        holds them all, so it is sampled every h = the tree's largest triangle radius
        r_max from its origin to where it leaves the ball; a point where it meets a triangle
        lies within h / 2 of a sample and within the triangle's radius of its centroid, so
        the centroid lies within h / 2 + r_max of a sample.  The pairs found so are kept
        where the ray passes within the triangle's radius of the centroid, in front of it,
        as the dense test keeps them; the few large triangles go with every ray."""
        tree, in_tree, r_max, large = self._centroid_tree()
        centroids, radii = self.triangle_spheres()
        _, _, centre, R0 = self._box_and_ball()
        w = o - centre
        b = (w * d).sum(axis=1)
        disc = b * b - ((w * w).sum(axis=1) - R0 * R0)
        t_exit = np.where(disc >= 0, -b + np.sqrt(np.maximum(disc, 0.0)), -1.0)
        h = max(r_max, 1e-6)
        n = np.where(t_exit > 0, np.ceil(t_exit / h).astype(np.int64) + 1, 0)
        ray_of = np.repeat(np.arange(len(o)), n)
        k = np.arange(len(ray_of)) - np.repeat(np.cumsum(n) - n, n)
        samples = o[ray_of] + (k * h)[:, None] * d[ray_of]
        rays, cols = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        if len(samples):
            from scipy.spatial import cKDTree

            near = cKDTree(samples).sparse_distance_matrix(tree, 0.5 * h + r_max + 1e-9, output_type="ndarray")
            rays, cols = ray_of[near["i"]], in_tree[near["j"]]
        if len(large):
            rays = np.concatenate([rays, np.repeat(np.arange(len(o)), len(large))])
            cols = np.concatenate([cols, np.tile(large, len(o))])
        # the dense test's sphere filter first (a sample's ball holds many triangles the ray
        # passes far from), then each pair once
        rel = centroids[cols] - o[rays]
        along = np.einsum("ij,ij->i", rel, d[rays])
        perp2 = np.einsum("ij,ij->i", rel, rel) - along ** 2
        reach = radii[cols] * (1 + 1e-9) + 1e-12
        keep = (along > -reach) & (perp2 <= reach ** 2)
        key = np.unique(rays[keep] * len(centroids) + cols[keep])
        return key // len(centroids), key % len(centroids)

    def transformed(self, T: np.ndarray) -> Polyhedron:
        """The same solid moved by the rigid transform T (4, 4)."""
        # The same faces, so the same closed, consistent edges: only the geometry is checked
        # again (a 300 000-triangle scan's edge checks took 0.5 s per placement).  The edge
        # table is shared, not copied: it is only ever read.
        moved = object.__new__(Polyhedron)
        moved.vertices = self.vertices @ T[:3, :3].T + T[:3, 3]
        moved.faces = [f.copy() for f in self.faces]
        moved.validate(edge_owners=self.edge_owners())
        return moved

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Whether each of ``points`` (N, 3) lies inside the solid (generalised winding number).

        Exact for any closed surface, even one that passes through itself (a noisy scan's
        creases do).  The side of the nearest point's pseudo-normal, tried for dense meshes,
        was wrong there: docs/real_objects.md, "Dense meshes".  On a dense mesh (see
        :meth:`_rays_by_tree`) the winding number is counted along a ray instead
        (:meth:`_winding_by_rays`), the same integer away from the surface, and worked out
        in full near it."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if self._rays_by_tree() and len(points):
            return self._winding_by_rays(points) > 0.5
        return winding_numbers(self.triangle_corners(), points) > 0.5

    def _winding_by_rays(self, points: np.ndarray) -> np.ndarray:
        """The winding number (N,) of the closed surface about each of ``points`` (N, 3), as
        the signed count of its crossings of one ray from the point (+1 where the ray leaves
        through a triangle, -1 where it enters): for a closed, consistently wound surface
        that is the generalised winding number wherever the point is off the surface, an
        integer.  Each ray leaves through the nearest side of the mesh's box, tilted off the
        axes, its triangles from the k-d tree (:meth:`_ray_pairs`).  Where a ray passes
        within 1e-9 of a triangle's edge (in its barycentric coordinates), grazes a triangle
        or starts within 1 nm of one, the count could go either way, and the point's
        winding number is worked out in full (:func:`winding_numbers`): a fingertip centre
        asks of a 100 000-triangle scan in 1 ms instead of 20."""
        lo, hi, _, _ = self._box_and_ball()
        side = np.argmin(np.concatenate([points - lo, hi - points], axis=1), axis=1)  # -x -y -z +x +y +z
        d = np.zeros_like(points)
        d[np.arange(len(points)), side % 3] = np.where(side < 3, -1.0, 1.0)
        d += RAY_TILT
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        rays, cols = self._ray_pairs(points, d)
        tris = self.triangle_corners()[cols]
        det, u, v, t = _moller_trumbore(points[rays], d[rays], tris)
        scale = np.linalg.norm(tris[:, 1] - tris[:, 0], axis=1) * np.linalg.norm(tris[:, 2] - tris[:, 0], axis=1)
        eps = 1e-9
        with np.errstate(invalid="ignore"):
            grazing = ~(np.abs(det) > 1e-9 * scale)
            across = (u > -eps) & (v > -eps) & (u + v < 1 + eps) & (t > -1e-9)
            doubtful = grazing | (across & ((u < eps) | (v < eps) | (u + v > 1 - eps) | (t < 1e-9)))
        hit = ~grazing & across & ~doubtful
        w = np.bincount(rays[hit], weights=-np.sign(det[hit]), minlength=len(points))
        redo = np.zeros(len(points), dtype=bool)
        redo[rays[doubtful]] = True
        if redo.any():
            w[redo] = winding_numbers(self.triangle_corners(), points[redo])
        return w

    def closest_points(self, points: np.ndarray, triangles=None) -> tuple[np.ndarray, np.ndarray]:
        """Nearest surface point (N, 3) to each of ``points`` (N, 3), and the distances (N,).

        Exact point-triangle distance (Ericson, Real-Time Collision Detection 5.1.5)
        over the face triangulation (or the triangles of index array ``triangles``
        only), vectorised over points and triangles; on a mesh of more than
        TREE_TRIANGLES triangles, over those a k-d tree of their centroids finds near
        each point (the same answer, to the bit).
        """
        tris = self.triangle_corners()
        centroids, radii = self.triangle_spheres()
        if triangles is not None:
            tris, centroids, radii = tris[triangles], centroids[triangles], radii[triangles]
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        if triangles is None and len(tris) > TREE_TRIANGLES and len(points):
            rows, cols, to_centroid, upper = self._near_pairs(points)
            # Every triangle whose lower bound reaches a point's upper bound (1 nm over it for
            # rounding): any nearest triangle among them, the first of them too.
            keep = to_centroid - radii[cols] <= upper[rows] + 1e-9
            return _nearest_of(points, tris, rows[keep], cols[keep])
        step = _points_per_block(len(tris))
        if len(points) > step:
            parts = [self.closest_points(points[i:i + step], triangles) for i in range(0, len(points), step)]
            return np.concatenate([q for q, _ in parts]), np.concatenate([d for _, d in parts])
        if len(tris) <= DENSE_TRIANGLES:
            p = points[:, None, :]  # (N, 1, 3)
            q = closest_on_triangles(p, tris[None, :, 0], tris[None, :, 1], tris[None, :, 2])  # (N, T, 3)
            dist = np.linalg.norm(q - p, axis=-1)  # (N, T)
            dist = np.where(np.isnan(dist), np.inf, dist)  # a zero-area triangle: see below
            k = np.argmin(dist, axis=1)
            return q[np.arange(len(k)), k], dist[np.arange(len(k)), k]
        # Each triangle lies in its bounding sphere, so its distance from a point is at least
        # the distance to the centroid less the radius, and at most that plus the radius: the
        # exact test is needed only for the triangles whose lower bound reaches the least
        # upper bound (1 nm over it for rounding), every triangle at the nearest distance
        # among them, so the answer (the first nearest triangle's point) is the same.
        to_centroid = np.sqrt(((points[:, None, :] - centroids[None]) ** 2).sum(axis=-1))  # (N, T)
        least_upper = (to_centroid + radii).min(axis=1)
        rows, cols = np.nonzero(to_centroid - radii <= least_upper[:, None] + 1e-9)  # row-major: cols ascending per row
        return _nearest_of(points, tris, rows, cols)

    def _centroid_tree(self):
        """(k-d tree, the triangles in it (T1,), their largest radius, the others (T2,)): a
        tree over the centroids of the triangles up to ``TREE_RADIUS_FACTOR`` times the
        median radius; the few larger ones (a cylinder's long sides) are kept out of it, to
        be tested against every query.  Built once."""
        cached = self.__dict__.get("_centroid_kdtree")
        if cached is None:
            from scipy.spatial import cKDTree

            centroids, radii = self.triangle_spheres()
            small = radii <= TREE_RADIUS_FACTOR * float(np.median(radii))
            in_tree, large = np.flatnonzero(small), np.flatnonzero(~small)
            cached = (cKDTree(centroids[in_tree]), in_tree, float(radii[in_tree].max()), large)
            self.__dict__["_centroid_kdtree"] = cached
        return cached

    def triangles_near(self, point: np.ndarray, radius: float, radii: int = 0) -> np.ndarray | None:
        """Every triangle (sorted indices) whose bounding sphere may come within ``radius``
        (m) and ``radii`` times its own radius of ``point`` (3,), and more; None on a mesh of
        TREE_TRIANGLES triangles or fewer (test them all).  A caller filters these as it
        would filter every triangle, in the same order, and gets the same ones: a blocked set
        near one patch of a 100 000-triangle scan need not look at the other end of it."""
        if len(self.triangle_spheres()[0]) <= TREE_TRIANGLES:
            return None
        tree, in_tree, r_max, large = self._centroid_tree()  # (the large ones are always taken)
        found = in_tree[np.asarray(tree.query_ball_point(point, radius + (1 + radii) * r_max + 1e-9), dtype=np.int64)]
        return np.sort(np.concatenate([found, large]))

    def _near_pairs(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(point, triangle) pairs (K,), (K,), sorted by point then triangle, holding every
        triangle whose bounding sphere comes within an upper bound (N,) of each point's
        distance to the surface, with their centroid distances (K,) and the bounds: from a
        k-d tree over the centroids of the triangles up to ``TREE_RADIUS_FACTOR`` times the
        median radius (a dense scan's), and the few larger ones (a cylinder's long sides)
        with every point.  The bound is the exact distance to the triangle of the nearest
        centroid (a dense scan's nearest triangle is usually that one or a neighbour)."""
        tris = self.triangle_corners()
        centroids, radii = self.triangle_spheres()
        tree, in_tree, r_max, large = self._centroid_tree()
        d_first, i_first = tree.query(points)
        first = in_tree[i_first]
        q = closest_on_triangles(points, tris[first, 0], tris[first, 1], tris[first, 2])
        exact = np.linalg.norm(q - points, axis=-1)
        upper = np.where(np.isnan(exact), d_first + radii[first], exact)  # a zero-area triangle: its sphere's bound
        if len(large):
            to_large = np.sqrt(((points[:, None, :] - centroids[large][None]) ** 2).sum(axis=-1))
            upper = np.minimum(upper, (to_large + radii[large]).min(axis=1))
        # A triangle whose lower bound (centroid distance less radius) reaches the bound has
        # its centroid within the bound plus the largest radius in the tree.
        lists = tree.query_ball_point(points, upper + r_max + 1e-9)
        counts = np.fromiter((len(x) for x in lists), dtype=np.int64, count=len(points))
        rows = np.repeat(np.arange(len(points)), counts)
        cols = in_tree[np.fromiter((j for x in lists for j in x), dtype=np.int64, count=int(counts.sum()))]
        if len(large):
            rows = np.concatenate([rows, np.repeat(np.arange(len(points)), len(large))])
            cols = np.concatenate([cols, np.tile(large, len(points))])
        order = np.lexsort((cols, rows))
        rows, cols = rows[order], cols[order]
        to_centroid = np.sqrt(((points[rows] - centroids[cols]) ** 2).sum(axis=-1))
        return rows, cols, to_centroid, upper

    @classmethod
    def box(cls, size) -> Polyhedron:
        """Axis-aligned box centred at the origin with full side lengths size (3,), m."""
        hx, hy, hz = (0.5 * float(s) for s in size)
        V = np.array([[x, y, z] for z in (-hz, hz) for y in (-hy, hy) for x in (-hx, hx)])
        faces = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
        return cls(V, faces)

    @classmethod
    def from_triangles(cls, vertices: np.ndarray, triangles: np.ndarray) -> Polyhedron:
        """Merge coplanar edge-adjacent triangles (T, 3) into polygonal faces, safely.

        - A sliver (a triangle of no area: three collinear vertices, as CAD exporters
          leave at T-junctions) is never dropped, which would open the surface: it joins
          the face across its longest edge, where it only adds a collinear vertex.
        - A merged region whose outline is not one simple loop (a face with a hole, or
          two regions touching at a vertex) keeps its triangles.
        - If the merged faces still fail validation (planarity drifting along a chain of
          nearly coplanar triangles), every region keeps its triangles.
        """
        V = np.asarray(vertices, dtype=float)
        tris = np.asarray(triangles, dtype=int).reshape(-1, 3)
        P = V[tris]
        nvec = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
        norms = np.linalg.norm(nvec, axis=1)
        scale = max(float(np.ptp(V, axis=0).max()), 1e-3)
        sliver = norms <= 1e-12 * scale * scale
        n = nvec / np.where(sliver, 1.0, norms)[:, None]
        off = np.einsum("ij,ij->i", n, V[tris[:, 0]])
        # host[t]: the non-sliver triangle a sliver t is attached to (itself otherwise)
        host = list(range(len(tris)))
        pending = [t for t in np.flatnonzero(sliver).tolist()]
        edge_owner: dict[tuple[int, int], int] = {}
        for t, (a, b, c) in enumerate(tris.tolist() if pending else ()):  # (needed only for slivers)
            for e in ((a, b), (b, c), (c, a)):
                edge_owner[e] = t
        for _ in range(len(pending) + 1):
            if not pending:
                break
            left = []
            for t in pending:
                a, b, c = tris[t].tolist()
                by_length = sorted(((a, b), (b, c), (c, a)), key=lambda e: -float(np.linalg.norm(V[e[0]] - V[e[1]])))
                for e in by_length:
                    u = edge_owner.get((e[1], e[0]))
                    if u is not None and not sliver[host[u]]:
                        host[t] = host[u]
                        break
                else:
                    left.append(t)
            if len(left) == len(pending):
                break
            pending = left
        if pending:
            raise PolyhedronError(f"triangle {pending[0]} has no area and no neighbour with area", f"faces[{pending[0]}]")
        groups = _coplanar_regions(tris, n, off, sliver, np.array(host), scale)

        def outline(members: list[int]) -> list[int] | None:
            """The boundary of the triangles as one simple loop of vertex indices, or None."""
            edges = {(int(e[0]), int(e[1])) for t in members for e in
                     ((tris[t][0], tris[t][1]), (tris[t][1], tris[t][2]), (tris[t][2], tris[t][0]))}
            boundary = [(a, b) for (a, b) in edges if (b, a) not in edges]
            nxt: dict[int, int] = {}
            for a, b in boundary:
                if a in nxt:
                    return None
                nxt[a] = b
            if not boundary:
                return None
            loop: list[int] = []
            start = v = boundary[0][0]
            while True:
                loop.append(v)
                v = nxt[v]
                if v == start or len(loop) > len(boundary):
                    break
            return loop if len(loop) == len(boundary) else None

        def cells(members: list[int]) -> list[list[int]]:
            """Each triangle of a region with its slivers, as one polygon each."""
            by_host: dict[int, list[int]] = {}
            for t in members:
                by_host.setdefault(host[t], []).append(t)
            out = []
            for h, ts in by_host.items():
                loop = outline(ts) if len(ts) > 1 else list(map(int, tris[h]))
                if loop is None:
                    raise PolyhedronError(f"triangle {h} and the slivers beside it do not form one face", f"faces[{h}]")
                out.append(loop)
            return out

        merged: list[list[int]] = []
        corners = tris.tolist()
        for members in groups:
            loop = outline(members) if len(members) > 1 else corners[members[0]]
            merged.extend([loop] if loop is not None else cells(members))
        try:
            return cls(V, merged)
        except PolyhedronError:
            return cls(V, [f for members in groups for f in cells(members)])
