"""Exposed area of a target's faces (report 6.2.1, fig. 6.1) (layer: core).

A fingertip can only use the part of a face it can reach: parts of other objects
(and of the target itself) lying within a fingertip diameter in front of the face
are projected onto the face plane, grown by the fingertip radius (the sphere's
centre must stay that far from them), and removed from the face.  A face resting
on the table is covered whole; a face half hidden by a neighbouring block keeps
its free half.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import MultiPoint, Polygon
from shapely.ops import unary_union

from ..polyhedron import Polyhedron, _plane_basis

SLAB_EPS = 1e-6  # m: what lies this close behind the face plane still touches it


@dataclass
class FaceExposure:
    """One face of the target in the world frame and its reachable part.

    ``origin`` (3,), ``u`` and ``v`` (3,) span the face plane (u x v = normal);
    ``polygon`` and ``exposed`` are shapely geometries in those (u, v) coordinates, m.
    """

    index: int
    normal: np.ndarray
    offset: float
    origin: np.ndarray
    u: np.ndarray
    v: np.ndarray
    polygon: Polygon
    exposed: object  # shapely Polygon or MultiPolygon (possibly empty)

    @property
    def area(self) -> float:
        return float(self.polygon.area)

    @property
    def exposed_area(self) -> float:
        return float(self.exposed.area)

    _rings: list | None = None

    def rings(self) -> list[np.ndarray]:
        """Boundary rings (K, 2) of the exposed region (exteriors and holes), cached."""
        if self._rings is None:
            polys = [g for g in getattr(self.exposed, "geoms", [self.exposed]) if g.geom_type == "Polygon" and not g.is_empty]
            self._rings = [np.asarray(r.coords)[:-1] for g in polys for r in [g.exterior, *g.interiors]]
        return self._rings

    def cut_line(self, q0: np.ndarray, dq: np.ndarray) -> list[tuple[float, float]]:
        """Pieces (s0, s1) of the line q0 + s dq (face coordinates, dq unit) inside the exposed region.

        Even-odd crossings of the boundary; a vertex exactly on the line counts on
        the positive side, so a line through a vertex is neither lost nor doubled.
        """
        normal = np.array([-dq[1], dq[0]])
        params = []
        for ring in self.rings():
            P, Q = ring, np.roll(ring, -1, axis=0)
            hp, hq = (P - q0) @ normal, (Q - q0) @ normal
            cross = (hp >= 0) != (hq >= 0)
            if not cross.any():
                continue
            t = hp[cross] / (hp[cross] - hq[cross])
            X = P[cross] + t[:, None] * (Q[cross] - P[cross])
            params.extend(((X - q0) @ dq).tolist())
        params.sort()
        return [(params[k], params[k + 1]) for k in range(0, len(params) - 1, 2) if params[k + 1] - params[k] > 1e-6]

    def to_2d(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (N, 2) face coordinates."""
        d = np.asarray(points) - self.origin
        return np.stack([d @ self.u, d @ self.v], axis=-1)

    def to_3d(self, uv: np.ndarray) -> np.ndarray:
        """(N, 2) face coordinates -> (N, 3) world points on the face plane."""
        uv = np.atleast_2d(uv)
        return self.origin + uv[:, :1] * self.u + uv[:, 1:2] * self.v


def _clip_to_slab(tri: np.ndarray, h: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Sutherland-Hodgman: the part of a planar polygon (K, 3) with heights h (K,) inside [lo, hi]."""
    pts, hs = list(tri), list(h)
    for bound, sign in ((lo, 1.0), (hi, -1.0)):
        out_p, out_h = [], []
        n = len(pts)
        for k in range(n):
            p, q = pts[k], pts[(k + 1) % n]
            hp, hq = hs[k], hs[(k + 1) % n]
            inside_p = sign * (hp - bound) >= 0
            inside_q = sign * (hq - bound) >= 0
            if inside_p:
                out_p.append(p)
                out_h.append(hp)
            if inside_p != inside_q:
                t = (bound - hp) / (hq - hp)
                out_p.append(p + t * (q - p))
                out_h.append(bound)
        pts, hs = out_p, out_h
        if not pts:
            return np.zeros((0, 3))
    return np.array(pts)


def _shadow(solid: Polyhedron, face: FaceExposure, lo: float, hi: float):
    """Union of the projections onto the face plane of ``solid``'s surface within heights [lo, hi]."""
    tris = solid.vertices[solid.triangles()]  # (T, 3, 3)
    H = tris @ face.normal - face.offset  # (T, 3)
    keep = (H.max(axis=1) >= lo) & (H.min(axis=1) <= hi)
    if not keep.any():
        return None
    minx, miny, maxx, maxy = face.polygon.bounds
    pieces = []
    for tri, h in zip(tris[keep], H[keep]):
        part = _clip_to_slab(tri, h, lo, hi)
        if len(part) == 0:
            continue
        uv = face.to_2d(part)
        if uv[:, 0].max() < minx - 1 or uv[:, 0].min() > maxx + 1:
            continue
        pieces.append(MultiPoint(uv).convex_hull)
    return unary_union(pieces) if pieces else None


def face_exposures(target: Polyhedron, others: list[Polyhedron], fingertip_radius: float) -> list[FaceExposure]:
    """Every face of ``target`` (world frame) with the part a fingertip of that radius can reach."""
    reach = 2.0 * fingertip_radius
    out = []
    for fi, f in enumerate(target.faces):
        n = target.normals[fi]
        u, v = _plane_basis(n)
        origin = target.vertices[f[0]]
        face = FaceExposure(fi, n, float(target.offsets[fi]), origin, u, v, Polygon(), None)
        face.polygon = shapely.make_valid(Polygon(face.to_2d(target.vertices[f])))
        blockers = []
        for solid in others:
            s = _shadow(solid, face, -SLAB_EPS, reach)
            if s is not None:
                blockers.append(s)
        # The target's own surface counts only where it rises in front of the face
        # (a concave neighbour); faces meeting it at convex edges fall behind it.
        own = _shadow(target, face, 10 * SLAB_EPS, reach)
        if own is not None:
            blockers.append(own)
        exposed = face.polygon
        if blockers:
            exposed = face.polygon.difference(unary_union(blockers).buffer(fingertip_radius, quad_segs=4))
        face.exposed = exposed
        out.append(face)
    return out
