"""Closed triangle meshes (STL, OBJ, PLY) turned into one rigid solid (layer: core).

What users bring is rarely one clean surface: CAD exports weld badly (near-duplicate
vertices, slivers, T-junctions left by coplanar tessellation), and simulator assets
are often several closed bodies touching face to face.  :func:`solid_from_mesh`
accepts every mesh that is closed and consistently wound and refuses the rest with
the edge that is open or runs the wrong way:

- vertices closer than ``weld`` (1e-6 of the mesh's extent) are welded, and a triangle
  repeated with the same winding (a face exported twice) is kept once;
- a closed body facing inwards inside another body is a void (a screw hole moulded
  shut, the inside of a hollow part): it is filled, since no finger reaches it and the
  planner grasps and collides with the outside only;
- several closed bodies are united into one solid with manifold3d's robust boolean
  union, so the faces where two bodies touch disappear instead of being kept inside
  the solid;
- pieces that stay apart after the union are kept together as one rigid object:
  their shells form one :class:`Polyhedron`, collision checking sees every shell,
  and the contact synthesizer may put fingers on different pieces (they move as one);
- coplanar triangles are merged into polygonal faces where that is safe, and kept as
  triangles where it is not (see :meth:`Polyhedron.from_triangles`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np

from .polyhedron import Polyhedron, PolyhedronError, components_in_order, winding_numbers


class MeshError(PolyhedronError):
    """A mesh that does not bound a solid; the message names the edge or the problem."""


@dataclass
class MeshReport:
    """What loading did: triangles read, closed bodies found, pieces after the union."""

    triangles_in: int
    bodies: int
    pieces: int
    faces_out: int
    united: bool
    voids_filled: int = 0  # closed bodies facing inwards inside another, dropped
    triangles_dropped: int = 0  # given twice with the same winding, or collapsed by the weld
    size: tuple[float, float, float] | None = None  # m: the solid's box in the file's axes, once scaled

    def summary(self) -> str:
        """One line for a user: what was read and what the import made of it."""
        bodies = f"{self.bodies} closed bod{'y' if self.bodies == 1 else 'ies'}"
        if self.voids_filled:
            bodies += f" ({self.voids_filled} of them voids inside the others, filled)"
        text = f"{self.triangles_in} triangles, {bodies}"
        if self.triangles_dropped:
            text += f", {self.triangles_dropped} triangles dropped (given twice, or collapsed by welding)"
        if self.united:
            text += f", united into {self.pieces} piece{'' if self.pieces == 1 else 's'} (one rigid object)"
        text += f", {self.faces_out} faces"
        if self.size is not None:  # a file in other units than the scale says shows here first
            text += ", " + " x ".join(f"{v * 1000:.4g}" for v in self.size) + " mm"
        return text


def _edge_text(V: np.ndarray, a: int, b: int) -> str:
    pa, pb = V[a], V[b]
    return (f"edge {a}-{b} from ({pa[0]:.4g}, {pa[1]:.4g}, {pa[2]:.4g}) "
            f"to ({pb[0]:.4g}, {pb[1]:.4g}, {pb[2]:.4g})")


def check_closed(V: np.ndarray, F: np.ndarray) -> None:
    """Raise MeshError naming the first edge that is open, shared by more than two triangles,
    or runs the same way in two triangles.  ``V`` (N, 3), ``F`` (T, 3)."""
    directed = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    owner = np.concatenate([np.arange(len(F))] * 3)
    key = directed[:, 0].astype(np.int64) * (len(V) + 1) + directed[:, 1]
    order = np.argsort(key, kind="stable")
    ks = key[order]
    dup = np.flatnonzero(ks[1:] == ks[:-1])
    if len(dup):
        a, b = directed[order[dup[0]]]
        t1, t2 = owner[order[dup[0]]], owner[order[dup[0] + 1]]
        raise MeshError(f"{_edge_text(V, a, b)} runs the same way in triangles {t1} and {t2}: "
                        "the surface is inconsistently oriented (or the edge is shared by more than two triangles)", "file")
    rev = directed[:, 1].astype(np.int64) * (len(V) + 1) + directed[:, 0]
    pos = np.searchsorted(ks, rev)
    found = (pos < len(ks)) & (ks[np.minimum(pos, len(ks) - 1)] == rev)
    if not found.all():
        i = int(np.flatnonzero(~found)[0])
        a, b = directed[i]
        raise MeshError(f"{_edge_text(V, a, b)} of triangle {owner[i]} has no neighbouring triangle: the surface is open",
                        "file")


def signed_volume(V: np.ndarray, F: np.ndarray) -> float:
    """Volume enclosed by the triangles (T, 3), m^3; negative when they face inwards."""
    P = V[F]
    return float(np.einsum("ij,ij->i", P[:, 0], np.cross(P[:, 1], P[:, 2])).sum() / 6.0)


def _weld(V: np.ndarray, F: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Weld vertices within ``tol`` of each other (on a grid of that pitch), drop the
    triangles that collapse to a point or a repeated index."""
    keys = np.round(V / tol).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    V2 = V[first]
    F2 = inverse.reshape(-1)[F]
    ok = (F2[:, 0] != F2[:, 1]) & (F2[:, 1] != F2[:, 2]) & (F2[:, 2] != F2[:, 0])
    return V2, F2[ok]


def _without_repeats(F: np.ndarray) -> np.ndarray:
    """``F`` (T, 3) with each triangle given again with the same winding (the same corners
    in the same cyclic order) kept once, at its first place.  A closed surface never uses a
    directed edge twice, so a repeat is an export's doubled face, not geometry; a triangle
    repeated with the other winding is a membrane and left for the closure check to name."""
    if not len(F):
        return F
    turn = np.argmin(F, axis=1)  # each triangle started at its least corner: one cyclic order
    rolled = np.stack([F[np.arange(len(F)), (turn + k) % 3] for k in range(3)], axis=1)
    _, first = np.unique(rolled, axis=0, return_index=True)
    return F[np.sort(first)]


def _bodies(F: np.ndarray) -> list[np.ndarray]:
    """Triangle index sets (each increasing) of the edge-connected components of ``F``
    (T, 3), in the order of their first triangles.  Linear in T but for the sorts: an STL
    stores every triangle with its own corners, so before welding each is a body of its
    own, and 300 000 of them once took half a minute to list one at a time."""
    T = len(F)
    if not T:
        return []
    ends = np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)  # (3T, 2) each edge, either way round
    edge = ends[:, 0] * (int(F.max()) + 1) + ends[:, 1]
    owner = np.repeat(np.arange(T), 3)
    order = np.argsort(edge, kind="stable")
    shared = edge[order[1:]] == edge[order[:-1]]  # neighbours in the sort along one edge
    nodes, bounds = components_in_order(T, owner[order[:-1]][shared], owner[order[1:]][shared])
    return np.split(nodes, bounds[1:-1])


def _closed_bodies(V: np.ndarray, F: np.ndarray, tol: float):
    """(V, F, bodies): the mesh split into closed bodies, welding only where needed.

    Bodies are first taken as the file indexes them (touching bodies of an OBJ usually
    have their own vertices, and welding them together would make edges shared by four
    triangles); if one of those is not closed, near-duplicate vertices are welded over
    the whole mesh and the bodies found again.  Raises MeshError naming the edge that is
    still open or inconsistent.
    """
    F = _without_repeats(F)
    bodies = _bodies(F)
    try:
        for idx in bodies:
            check_closed(V, F[idx])
        return V, F, bodies
    except MeshError:
        pass
    V, F = _weld(V, F, tol)
    F = _without_repeats(F)  # welding can make two copies of one face the same triangle
    bodies = _bodies(F)
    for idx in bodies:
        check_closed(V, F[idx])
    return V, F, bodies


def _union(V: np.ndarray, F: np.ndarray, bodies: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The boolean union of the closed bodies (manifold3d), as vertices and triangles."""
    import manifold3d

    solids = []
    for idx in bodies:
        sub = F[idx]
        used, local = np.unique(sub, return_inverse=True)
        mesh = manifold3d.Mesh(vert_properties=V[used].astype(np.float32), tri_verts=local.reshape(-1, 3).astype(np.uint32))
        m = manifold3d.Manifold(mesh)
        if m.status() != manifold3d.Error.NoError:
            raise MeshError(f"one of its {len(bodies)} closed bodies is not a valid solid for the union ({m.status().name})", "file")
        solids.append(m)
    total = manifold3d.Manifold.batch_boolean(solids, manifold3d.OpType.Add) if len(solids) > 1 else solids[0]
    out = total.to_mesh()
    V2 = np.asarray(out.vert_properties, dtype=float)[:, :3]
    F2 = np.asarray(out.tri_verts, dtype=np.int64)
    if len(F2) < 4:
        raise MeshError(f"the union of its {len(bodies)} closed bodies is empty", "file")
    return V2, F2


def solid_from_mesh(vertices: np.ndarray, triangles: np.ndarray, scale=1.0) -> tuple[Polyhedron, MeshReport]:
    """One rigid solid from a closed, consistently wound triangle mesh.

    ``vertices`` (N, 3) in the file's units, ``triangles`` (T, 3) counter-clockwise seen
    from outside, ``scale`` a number or (3,) factors to metres.  Raises MeshError
    (a PolyhedronError) naming the open or inconsistent edge, or saying that the mesh
    is inverted or empty.
    """
    V = np.asarray(vertices, dtype=float) * np.asarray(scale, dtype=float)
    F = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if len(F) < 4 or len(V) < 4:
        raise MeshError(f"has {len(F)} triangles: not a closed surface", "file")
    if not np.all(np.isfinite(V)):
        raise MeshError("has a non-finite vertex coordinate", "file")
    if np.any(F < 0) or np.any(F >= len(V)):
        raise MeshError("has a triangle with a vertex index out of range", "file")
    extent = float(np.ptp(V, axis=0).max())
    if extent <= 0:
        raise MeshError("all vertices coincide", "file")
    n_in = len(F)
    V, F, bodies = _closed_bodies(V, F, 1e-6 * extent)
    dropped = n_in - len(F)
    bodies, voids = _without_voids(V, F, bodies)
    if voids:
        F = np.concatenate([F[idx] for idx in bodies])
        bodies = _bodies(F)
    united = False
    if len(bodies) > 1:
        for idx in bodies:
            if signed_volume(V, F[idx]) <= 0:
                raise MeshError(f"one of its {len(bodies)} closed bodies faces inwards (negative volume) and lies inside "
                                "no other: it is inverted", "file")
        V, F = _union(V, F, bodies)  # manifold3d's output is manifold: no welding after it
        check_closed(V, F)
        united = True
    vol = signed_volume(V, F)
    if vol <= 0:
        raise MeshError("is inverted: its triangles face inwards (the enclosed volume is negative)"
                        if vol < 0 else "encloses no volume", "file")
    pieces = len(_bodies(F)) if united else 1
    poly = Polyhedron.from_triangles(V, F)
    dx, dy, dz = (float(v) for v in np.ptp(poly.vertices, axis=0))
    return poly, MeshReport(n_in, len(bodies) + voids, pieces, len(poly.faces), united, voids, dropped, (dx, dy, dz))


def _without_voids(V: np.ndarray, F: np.ndarray, bodies: list[np.ndarray]) -> tuple[list[np.ndarray], int]:
    """The closed bodies less the voids, and how many voids there were: a body facing
    inwards (negative volume) most of whose corners lie inside the bodies facing outwards
    (their winding numbers summed over one half: inside one of them, or where two overlap).
    An inward body inside none is left: it is inverted."""
    if len(bodies) < 2:
        return bodies, 0
    volumes = [signed_volume(V, F[idx]) for idx in bodies]
    outer = [idx for idx, vol in zip(bodies, volumes) if vol > 0]
    if not outer:
        return bodies, 0
    outside_in = V[F[np.concatenate(outer)]]  # (T, 3, 3) every outward body's triangles
    kept, voids = [], 0
    for idx, vol in zip(bodies, volumes):
        if vol < 0:
            corners = V[np.unique(F[idx])]
            corners = corners[:: max(1, len(corners) // 64)]  # a few dozen of them decide
            if np.median(winding_numbers(outside_in, corners)) > 0.5:
                voids += 1
                continue
        kept.append(idx)
    return kept, voids


def load_mesh_file(path: str, scale=1.0) -> tuple[Polyhedron, MeshReport]:
    """Read an STL, OBJ or PLY file with trimesh (as indexed in the file, no repair) and
    make it a solid with :func:`solid_from_mesh`."""
    import trimesh

    mesh = cast(trimesh.Trimesh, trimesh.load(str(path), force="mesh", process=False))
    if not hasattr(mesh, "faces") or len(mesh.faces) == 0:
        raise MeshError("holds no triangles", "file")
    return solid_from_mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), scale)

