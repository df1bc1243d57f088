"""Contact patches of a target and the part of each a fingertip can reach (report 6.2.1) (layer: core).

A *contact patch* is what the synthesizer puts a finger on.  For a polyhedron with
planar faces every face is a patch (the report's case, numbered as the faces).  For a
tessellated mesh, edge-adjacent faces whose outward normals lie within a cone of
``cone`` about the patch's seed normal form one patch: its ``normal`` is the
area-weighted mean of theirs and its ``spread`` the largest angle of a member normal
from it.  Synthesis treats a patch as a planar face on its outer plane (the plane with
that normal through the patch's outermost vertex), with every friction cone narrowed by
the spread (see synthesizer.py), so that forces found for the mean normal lie inside
the friction cone of the true normal wherever the finger lands.

Reachability is decided by the fingertip sphere, exactly: a point of the patch is
usable when the sphere of radius r touching it from outside (its centre r above the
point) clears every other object and the target itself.  In the plane of the centres
(r above the patch) the blocked set of a solid B is the section of B grown by the
sphere, B (+) ball(r).  For each triangle T of B's surface within 2r in front of the
patch that section is convex: it is the union over heights z of T's slice at z grown by
the disk of radius sqrt(z (2r - z)), so it is the convex hull of disks centred on T's
boundary.  To this the section of B itself at height r is added (a centre inside B).
Convex neighbours of the target never block (they fall behind the patch plane);
concave neighbours rising in front do.  Each convex section is bounded by its support
lines in 32 directions (each the exact largest along the triangle's edges, in closed
form), so a blocked set is exact to within 0.5 % of r outwards (conservative).
A convex face grown by the ball is convex too, so the sections of its triangles (and of
the pieces they are cut into) are replaced by their hull, one polygon per face.  Before
any of this, a patch proven blocked at every point by point-triangle distances on a grid
(:func:`_blocked_everywhere`, a crevice) is unreachable without its blocked sets.

Every geometry is made valid first and every result lies on a grid of GRID (0.1 um), so
GEOS topology errors cannot arise from nearly coincident edges: the blocked pieces are
united by GEOS's robust overlay and put on the grid (the snapped union is the fallback),
and the difference with the patch is snapped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
import shapely.errors
from shapely.geometry import Polygon

from ..geometry import norm3
from ..polyhedron import Polyhedron, _plane_basis, closest_on_triangles, reverse_edges

GRID = 1e-7  # m: snapping grid of every 2-D boolean
SLAB_EPS = 1e-6  # m: what lies this close in front of the patch plane counts as lying on it
DISK_SIDES = 32
_EMPTY = Polygon()  # a patch's polygon until it is made (shapely geometries are immutable)


@dataclass
class FaceExposure:
    """One contact patch of the target in the world frame and its reachable part.

    ``faces`` (K,) the solid's faces that make it; ``normal`` (3,) outward unit normal of
    its plane ``normal . x = offset``; ``spread`` rad, the largest angle of a member
    face's normal from ``normal`` (0 for a planar face).  ``origin`` (3,), ``u`` and
    ``v`` (3,) span the plane (u x v = normal); ``polygon`` and ``exposed`` are shapely
    geometries in those (u, v) coordinates, m: the patch projected onto its plane, and
    the points of it where the fingertip sphere is clear.
    """

    index: int
    normal: np.ndarray
    offset: float
    origin: np.ndarray
    u: np.ndarray
    v: np.ndarray
    polygon: Polygon
    _exposed: object  # shapely Polygon or MultiPolygon (possibly empty); None until first asked
    faces: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    spread: float = 0.0
    _blockers: tuple | None = field(default=None, repr=False)  # (target, others, r) to compute it from
    rim: bool = False  # a rim patch: a strip along a convex edge between two patches (see rim_patches)
    geometry_failed: bool = False  # GEOS could not work out its blocked set: taken as unreachable
    blocked_whole: bool = False  # every fingertip centre over it lies within r of one convex solid (mark_blocked_whole)
    _ahead: object = field(default=None, repr=False)  # a helper working patches out ahead (ahead.py), while one runs

    @property
    def exposed(self):
        """The reachable part of the patch, computed on first use: a request that names
        its faces, and the wrist stage's adjusted planes, compute only those patches."""
        if self._exposed is None and self._ahead is not None:
            self._ahead.fill(self)  # the helper's answer, when it has one (the same geometry)
        if self._exposed is None:
            target, others, r = self._blockers
            self._exposed = _reachable(self, target, others, r)
        return self._exposed

    @property
    def worked_out(self) -> bool:
        """Whether the reachable part has been worked out (reading ``exposed`` works it out)."""
        return self._exposed is not None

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
            h = (ring - q0) @ normal  # each corner's side of the line; the next corner's is the next value
            h_next = np.concatenate([h[1:], h[:1]])
            i = np.flatnonzero((h >= 0) != (h_next >= 0))
            if not len(i):
                continue
            j = np.where(i + 1 == len(ring), 0, i + 1)
            t = h[i] / (h[i] - h_next[i])
            X = ring[i] + t[:, None] * (ring[j] - ring[i])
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


def _along(X: np.ndarray, v: np.ndarray) -> np.ndarray:
    """X (..., 3) . v (3,), as one matrix-vector product over the rows: the same bits as
    ``X @ v``, which numpy works out as a stack of small products ten times slower."""
    return (np.ascontiguousarray(X).reshape(-1, 3) @ v).reshape(X.shape[:-1])


@dataclass
class PatchGrouping:
    """Faces of a solid grouped into contact patches: ``members`` a list of face index
    arrays, ``normals`` (P, 3) and ``spreads`` (P,) rad, patches in the order of their
    lowest face."""

    members: list[np.ndarray]
    normals: np.ndarray
    spreads: np.ndarray
    rims: list = field(default_factory=list)  # RimPatch per patch after the face patches

    @property
    def n_faces(self) -> int:
        """The face patches come first (what a request's faces index, numbered as today);
        the rim patches follow."""
        return len(self.members) - len(self.rims)


@dataclass
class RimPatch:
    """A strip along the convex edges where face patches ``between`` (A, B) meet: a fingertip
    touching there presses on the edge with a normal ``normal`` (3,) of the edge's normal
    cone, turned ``tilt`` rad from A's normal toward B's.  ``edges`` (E, 2) are the solid's
    vertex index pairs of the edge."""

    between: tuple[int, int]
    normal: np.ndarray
    tilt: float
    edges: np.ndarray


def face_adjacency(solid: Polyhedron) -> list[list[int]]:
    """For each face, the faces sharing an edge with it (sorted)."""
    a, b, face, _ = solid.directed_edges()
    across, _ = reverse_edges(a, b)
    other = np.where(across >= 0, face[across], -1)
    keep = (other >= 0) & (other != face)
    pairs = np.unique(face[keep] * len(solid.faces) + other[keep])  # sorted by face, then neighbour
    first, second = pairs // len(solid.faces), pairs % len(solid.faces)
    bounds = np.searchsorted(first, np.arange(len(solid.faces) + 1))
    second = second.tolist()
    return [second[bounds[f]:bounds[f + 1]] for f in range(len(solid.faces))]


def group_patches(solid: Polyhedron, cone: float) -> PatchGrouping:
    """Contact patches of ``solid``: every face its own patch when ``cone`` (rad) is 0;
    otherwise region growing from the largest face not yet taken, over shared edges,
    taking a face whose normal lies within ``cone`` of the seed's normal and of the
    patch's running mean normal."""
    F = len(solid.faces)
    if cone <= 0:
        return PatchGrouping([np.array([f]) for f in range(F)], solid.normals.copy(), np.zeros(F))
    adj = face_adjacency(solid)
    cos_cone = math.cos(cone)
    taken = [-1] * F
    # Python floats throughout: a 3-vector's dot product in numpy (v.dot(w), n @ m) is the
    # plain sum of the three products in order, so these are the same bits, without the
    # dispatch of a numpy call per neighbour.
    rows, areas = solid.normals.tolist(), solid.areas.tolist()
    members: list[np.ndarray] = []
    normals, spreads = [], []
    for seed in np.argsort(-solid.areas, kind="stable").tolist():
        if taken[seed] >= 0:
            continue
        k = len(members)
        taken[seed] = k
        group = [seed]
        s0, s1, s2 = rows[seed]
        w = areas[seed]
        a0, a1, a2 = s0 * w, s1 * w, s2 * w
        length = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        m0, m1, m2 = a0 / length, a1 / length, a2 / length  # the running mean normal, again only when a face joins
        frontier = [seed]
        while frontier:
            nxt = []
            for f in frontier:
                for g in adj[f]:
                    if taken[g] >= 0:
                        continue
                    n0, n1, n2 = rows[g]
                    if n0 * s0 + n1 * s1 + n2 * s2 >= cos_cone and n0 * m0 + n1 * m1 + n2 * m2 >= cos_cone:
                        taken[g] = k
                        group.append(g)
                        w = areas[g]
                        a0, a1, a2 = a0 + n0 * w, a1 + n1 * w, a2 + n2 * w
                        length = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
                        m0, m1, m2 = a0 / length, a1 / length, a2 / length
                        nxt.append(g)
            frontier = nxt
        idx = np.array(sorted(group))
        mean = np.array([m0, m1, m2])
        members.append(idx)
        normals.append(mean)
        if len(group) == 1:
            # one face (most of a scan's patches): a one-row product is the plain sum, and
            # numpy's arccos is the C library's, so Python floats give the same bits
            cos = min(max(s0 * m0 + s1 * m1 + s2 * m2, -1.0), 1.0)
            spreads.append(math.acos(cos))
        else:
            spreads.append(float(np.arccos(np.clip(solid.normals[idx] @ mean, -1.0, 1.0)).max()))
    # Number patches by their lowest face: where no faces group (planar faces further
    # apart than the cone), patch k is face k, as the request contract has it.
    order = np.argsort([int(m.min()) for m in members], kind="stable")
    return PatchGrouping([members[i] for i in order], np.array(normals)[order], np.array(spreads)[order])


RIM_TILTS_DEG = (10.0, 20.0)  # edge-contact normals, turned this far from either face's normal
RIM_WIDTH = 1e-3  # m: the strip along a rim that stands for its edge


def rim_patches(solid: Polyhedron, grouping: PatchGrouping) -> PatchGrouping:
    """``grouping`` with a rim patch appended for each convex edge between two of its face
    patches and each tilt of RIM_TILTS_DEG that lies within half the angle between them,
    from either side.

    A thin object on a table (a phone, a plate) has side faces lower than a fingertip's
    radius: a sphere touching them would sink into the table.  Pressing on the top edge
    instead, with a normal turned up from the side face's, lifts the fingertip's centre by
    r sin(tilt), and the friction cone about that normal still holds a level squeeze.
    """
    patch_of = np.full(len(solid.faces), -1)
    for k, m in enumerate(grouping.members):
        patch_of[m] = k
    owner = solid.edge_owners()
    centroids = np.array([solid.vertices[f].mean(axis=0) for f in solid.faces])
    between: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for (a, b), fa in owner.items():
        fb = owner.get((b, a))
        if fb is None:
            continue
        pa, pb = int(patch_of[fa]), int(patch_of[fb])
        if pa >= pb:  # each edge once, from the patch with the lower index
            continue
        # Convex: B's face lies behind A's face plane.
        if solid.normals[fa] @ (centroids[fb] - solid.vertices[a]) < -1e-12:
            between.setdefault((pa, pb), []).append((a, b))
    members, normals, rims = list(grouping.members), [grouping.normals], []
    for (pa, pb), edges in sorted(between.items()):
        na, nb = grouping.normals[pa], grouping.normals[pb]
        angle = math.acos(float(np.clip(na @ nb, -1.0, 1.0)))
        faces_along = np.unique([owner[e] for e in edges] + [owner[(e[1], e[0])] for e in edges])
        for first, second in ((pa, pb), (pb, pa)):
            n1, n2 = grouping.normals[first], grouping.normals[second]
            t = n2 - (n2 @ n1) * n1
            if norm3(t) < 1e-9:
                continue
            t /= norm3(t)
            for tilt in np.radians(RIM_TILTS_DEG):
                if tilt > angle / 2 + 1e-9:
                    continue
                n = math.cos(tilt) * n1 + math.sin(tilt) * t
                rims.append(RimPatch((first, second), n, float(tilt), np.array(edges)))
                members.append(faces_along)
                normals.append(n[None])
    return PatchGrouping(members, np.vstack(normals), np.concatenate([grouping.spreads, np.zeros(len(rims))]), rims)


def rim_exposures(target: Polyhedron, others: list[Polyhedron], fingertip_radius: float,
                  grouping: PatchGrouping) -> list[FaceExposure]:
    """The rim patches of ``grouping`` as patches on their own planes: each the strip of
    RIM_WIDTH about its edges on the plane through their outermost point with the rim's
    normal (a supporting plane along the edge), with the part a fingertip sphere can touch
    clear of everything worked out on first use.  A contact found on the strip is settled
    onto the real surface (synthesizer.settled), where it takes the real normal."""
    out = []
    for k, rim in enumerate(grouping.rims):
        index = grouping.n_faces + k
        n = rim.normal
        u, v = _plane_basis(n)
        ends = target.vertices[rim.edges]  # (E, 2, 3)
        offset = float((ends.reshape(-1, 3) @ n).max())
        origin = ends[0, 0] + (offset - float(ends[0, 0] @ n)) * n
        face = FaceExposure(index, n, offset, origin, u, v, _EMPTY, None, grouping.members[index], 0.0, rim=True)
        lines = shapely.multilinestrings(list(face.to_2d(ends.reshape(-1, 3)).reshape(-1, 2, 2)))
        try:
            face.polygon = _valid(shapely.buffer(lines, RIM_WIDTH / 2, cap_style="flat"))
        except shapely.errors.GEOSException:
            face.polygon = Polygon()
        face._blockers = (target, others, fingertip_radius)
        out.append(face)
    return out


_DIRS = np.stack([np.cos(np.linspace(0, 2 * math.pi, DISK_SIDES, endpoint=False)),
                  np.sin(np.linspace(0, 2 * math.pi, DISK_SIDES, endpoint=False))], axis=1)  # (D, 2)
_NEXT = np.roll(np.arange(DISK_SIDES), -1)
_DET = _DIRS[:, 0] * _DIRS[_NEXT, 1] - _DIRS[:, 1] * _DIRS[_NEXT, 0]


def _grown_sections(uv: np.ndarray, h: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """The outer DISK_SIDES-gons (T, D, 2) of the sections, at height r, of triangles with
    corners uv (T, 3, 2) at heights h (T, 3), clipped to heights [0, 2r] and grown by a
    ball of radius r.

    A section is the set of points r above the patch within r of the triangle: the union
    of disks of radius rho(z) = sqrt(z (2r - z)) about the triangle's points at heights z.
    It is convex, and its support in direction d is the largest c . d + rho(z) over the
    triangle's points c; along each level line of the triangle rho is constant, so the
    largest lies on its boundary, on an edge's part in the slab.  Along an edge the height
    is linear and rho concave in it, so that largest has a closed form: on the circle
    (z - r)^2 + rho^2 = r^2 it is the point whose normal is (k, 1) for the edge's slope
    k = (Q - P) . d / (h_Q - h_P), z = r + r k / sqrt(1 + k^2), clipped to the edge's part
    (a flat edge: its end further along d).  The polygon is bounded by the support lines of
    D directions (each touches the section, so it circumscribes it: r (1 / cos(pi / D) - 1),
    0.5 % of r, out at most).  Returns the polygons and their support values (T, D) in
    those directions (-inf for a triangle with no part in the slab).
    """
    P, Q = uv, np.roll(uv, -1, axis=1)  # (T, 3, 2) edges
    hp, hq = h, np.roll(h, -1, axis=1)  # (T, 3)
    dh = hq - hp
    flat = np.abs(dh) <= 1e-15
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = np.where(flat, -np.inf, (0.0 - hp) / dh)
        t1 = np.where(flat, np.inf, (2 * r - hp) / dh)
    lo = np.clip(np.minimum(t0, t1), 0.0, 1.0)
    hi = np.clip(np.maximum(t0, t1), 0.0, 1.0)
    inside_flat = flat & (hp >= 0) & (hp <= 2 * r)
    lo = np.where(flat, np.where(inside_flat, 0.0, 1.0), lo)
    hi = np.where(flat, np.where(inside_flat, 1.0, 0.0), hi)
    ok = hi >= lo  # (T, 3): the edge has a part inside the slab
    w = (Q - P) @ _DIRS.T  # (T, 3, D): the edge's run along each direction
    dh_ = dh[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        # r k / sqrt(1 + k^2) with k = w / dh, written without dividing by dh
        z_best = r + r * np.sign(dh_) * w / np.hypot(w, dh_)
        t_best = np.where(flat[..., None], np.where(w > 0, 1.0, 0.0), (z_best - hp[..., None]) / dh_)
    t = np.clip(np.nan_to_num(t_best, nan=0.0), lo[..., None], hi[..., None])  # (T, 3, D)
    z = hp[..., None] + t * dh_
    rho = np.sqrt(np.clip(z * (2 * r - z), 0.0, None))
    val = (P @ _DIRS.T) + t * w + rho
    # (an edge wholly above or below the slab has lo = hi at an end outside it)
    in_slab = ok[..., None] & (z >= -1e-12) & (z <= 2 * r + 1e-12)
    val = np.where(in_slab, val, -np.inf)
    support = val.max(axis=1)  # (T, D)
    a, b = support, support[:, _NEXT]
    with np.errstate(invalid="ignore"):  # a triangle with no part in the slab: -inf, dropped by the caller
        x = (a * _DIRS[_NEXT, 1] - b * _DIRS[:, 1]) / _DET
        y = (_DIRS[:, 0] * b - _DIRS[_NEXT, 0] * a) / _DET
    return np.stack([x, y], axis=2), support


def _undominated(support: np.ndarray) -> np.ndarray:
    """Which of the sections with support values ``support`` (M, D) in the common directions
    are not inside another (M,) bool: a section whose every support value is at most
    another's lies inside that one (both are the intersections of the same directions'
    half-planes), so the union is the same without it.  Of identical ones the first stays."""
    M = len(support)
    if M < 2:
        return np.ones(M, dtype=bool)
    tol = 1e-12
    inside = np.all(support[:, None, :] <= support[None, :, :] + tol, axis=2)  # inside[i, j]: i within j
    same = inside & inside.T
    later_twin = np.triu(same, 1).any(axis=0)  # i has an identical twin before it
    strictly = inside & ~same
    return ~(strictly.any(axis=1) | later_twin)


def _slice_loops(tris: np.ndarray, H: np.ndarray, level: float, face: FaceExposure):
    """The section of a closed surface's triangles (T, 3, 3), heights H (T, 3), at ``level``,
    as a shapely geometry in face coordinates (even-odd over the loops), or None."""
    above = H > level
    cross = above.any(axis=1) & ~above.all(axis=1)
    if not cross.any():
        return None
    segs = []
    for tri, h, ab in zip(tris[cross], H[cross], above[cross]):
        ends = []
        for i, j in ((0, 1), (1, 2), (2, 0)):
            if ab[i] != ab[j]:
                # interpolate from the lower vertex index so both triangles of an edge agree
                a, b = (i, j) if tuple(tri[i]) < tuple(tri[j]) else (j, i)
                s = (level - h[a]) / (h[b] - h[a])
                ends.append(tri[a] + s * (tri[b] - tri[a]))
        if len(ends) == 2:
            segs.append(face.to_2d(np.array(ends)))
    if not segs:
        return None
    lines = shapely.set_precision(shapely.linestrings(np.array(segs)), GRID)
    polys = list(shapely.get_parts(shapely.polygonize(lines)))
    if not polys:
        return None
    out = polys[0]
    for p in polys[1:]:
        out = shapely.symmetric_difference(out, p, grid_size=GRID)
    return out


def _split_near(tris: np.ndarray, labels: np.ndarray, face: FaceExposure, r: float, lo: float,
                window) -> tuple[np.ndarray, np.ndarray]:
    """The triangles (T, 3, 3) that may block the patch, cut into pieces no longer than r,
    and the label (T,) of the triangle (``labels``, one per triangle) each piece came from.

    A grown section is bounded by support lines in DISK_SIDES directions, which stand off
    a long piece by up to tan(pi / DISK_SIDES) / 2 of its length: a table top's two 1 m
    triangles would block centimetres of every side face near it.  Triangles are halved
    at their edges' midpoints (exact: the four halves are the triangle) until every edge
    is at most r, keeping only the pieces near the window and in the slab at each step,
    so the stand-off is at most 5 % of r.
    """
    minx, miny, maxx, maxy = window
    out, out_labels = [], []
    while len(tris):
        UV = np.stack([_along(tris - face.origin, face.u), _along(tris - face.origin, face.v)], axis=-1)
        H = _along(tris, face.normal) - face.offset
        near = (UV[..., 0].max(1) >= minx - r) & (UV[..., 0].min(1) <= maxx + r) \
            & (UV[..., 1].max(1) >= miny - r) & (UV[..., 1].min(1) <= maxy + r) \
            & (H.max(axis=1) > lo) & (H.min(axis=1) <= 2 * r)
        tris, labels = tris[near], labels[near]
        longest = np.linalg.norm(tris - np.roll(tris, -1, axis=1), axis=2).max(axis=1)
        out.append(tris[longest <= r])
        out_labels.append(labels[longest <= r])
        big, labels = tris[longest > r], np.tile(labels[longest > r], 4)
        a, b, c = big[:, 0], big[:, 1], big[:, 2]
        ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
        tris = np.concatenate([np.stack(t, axis=1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    if not out:
        return np.zeros((0, 3, 3)), np.zeros(0, dtype=int)
    return np.concatenate(out), np.concatenate(out_labels)


def _crosses(H: np.ndarray, r: float) -> np.ndarray:
    """Which triangles (T,) with corner heights ``H`` (T, 3) cross the height r."""
    above = H > r
    return np.asarray(above.any(axis=1) & ~above.all(axis=1))


def _blocked(solid: Polyhedron, face: FaceExposure, r: float, lo: float, window) -> list:
    """Convex pieces (shapely) of the plane r above ``face`` where a fingertip centre lies
    within r of ``solid`` or inside it."""
    minx, miny, maxx, maxy = window
    if lo <= 0 and _box_far_from_its_edges(solid, face, r, window):
        # Exact: every point within r of the box here is within r of a face's interior.  (For
        # another solid only: the target itself blocks only where it rises in front, lo > 0.)
        grown = _grown_planes_section(solid, face, r, (minx - 2 * r, miny - 2 * r, maxx + 2 * r, maxy + 2 * r))
        return [Polygon(grown)] if len(grown) >= 3 else []
    tris = solid.triangle_corners()  # (T, 3, 3)
    convex = solid.is_convex()
    H = _along(tris, face.normal) - face.offset  # (T, 3)
    # On a dense mesh only the triangles near the window can block it: those whose section
    # could reach it lie within its half-diagonal and 2r of its centre r above it (4 of the
    # tree's largest radii more, for the crossings below).  The same ones, in the same order.
    centre = face.to_3d(np.array([[(minx + maxx) / 2, (miny + maxy) / 2]]))[0] + r * face.normal
    some = solid.triangles_near(centre, 0.5 * math.hypot(maxx - minx, maxy - miny) + 2 * r, radii=3)
    H_near = H if some is None else H[some]
    in_slab = (H_near.max(axis=1) > lo) & (H_near.min(axis=1) <= 2 * r)
    keep = np.flatnonzero(in_slab) if some is None else some[in_slab]
    pieces = []
    if len(keep):
        tri_k, face_k = _split_near(tris[keep], solid.triangle_faces()[keep], face, r, lo, window)
        H_k = _along(tri_k, face.normal) - face.offset
        if len(tri_k):
            uv = np.stack([_along(tri_k - face.origin, face.u), _along(tri_k - face.origin, face.v)], axis=-1)
            G, support = _grown_sections(uv, H_k, r)  # (M, D, 2), (M, D)
            finite = np.isfinite(G).all(axis=(1, 2))
            G, support, face_k = G[finite], support[finite], face_k[finite]
            hit = (G[..., 0].max(1) >= minx) & (G[..., 0].min(1) <= maxx) & (G[..., 1].max(1) >= miny) \
                & (G[..., 1].min(1) <= maxy)
            G, support, face_k = G[hit], support[hit], face_k[hit]
            if convex:
                # Only their hull is used below: one polygon of all their corners (a line through them
                # is one geometry; a multipoint builds one per point, eight times slower).
                if len(G):
                    pieces.append(shapely.convex_hull(shapely.linestrings(G.reshape(-1, 2))))
            elif len(G):
                # A convex face grown by the ball is convex, and so is its section: the union of
                # its pieces' sections is their hull (each within 0.5 % of r of the true one,
                # so the hull is too).  A stepped mesh's walls are a few such faces cut into
                # many pieces; one polygon per face leaves the union far less to do.
                on_convex = solid.convex_faces()[face_k]
                if on_convex.any():
                    order = np.argsort(face_k[on_convex], kind="stable")
                    _, group = np.unique(face_k[on_convex][order], return_inverse=True)
                    corners = G[on_convex][order].reshape(-1, 2)
                    lines = shapely.linestrings(corners, indices=np.repeat(group, DISK_SIDES))
                    pieces.extend(shapely.convex_hull(lines).tolist())
                # Sections inside others change nothing but the union's cost.  (One inside
                # another hits the window only if that one does: filtering first keeps the
                # same sections and leaves fewer to compare.)
                rest = ~on_convex
                if rest.any():
                    pieces.extend(shapely.polygons(G[rest][_undominated(support[rest])]).tolist())
    crosses = _crosses(H_near, r)
    crossing = np.flatnonzero(crosses) if some is None else some[crosses]
    near_cross = False
    if len(crossing):
        UVc = np.stack([_along(tris[crossing] - face.origin, face.u), _along(tris[crossing] - face.origin, face.v)],
                       axis=-1)
        near_cross = bool(np.any((UVc[..., 0].max(1) >= minx - r) & (UVc[..., 0].min(1) <= maxx + r)
                                 & (UVc[..., 1].max(1) >= miny - r) & (UVc[..., 1].min(1) <= maxy + r)))
    if near_cross:
        inside = _slice_loops(tris, H, r, face)
        if inside is not None:
            pieces.append(inside)
    elif (crosses if some is None else _crosses(H, r)).any():
        # No boundary of the section comes near the patch: the patch's centres are all
        # inside the solid or all outside it; one point decides.
        if solid.contains(centre[None])[0]:
            pieces.append(shapely.box(minx - r, miny - r, maxx + r, maxy + r))
    if pieces and convex:
        # A convex solid grown by the ball is convex, and lies inside its face planes moved
        # out by r: the hull of the pieces cut by those planes is one polygon, exact along
        # the faces (a table top's edge of the blocked set is a straight line, not the
        # scalloped union of its pieces' circumscribed polygons).
        hull = shapely.convex_hull(shapely.geometrycollections(pieces))
        grown = _grown_planes_section(solid, face, r, (minx - 2 * r, miny - 2 * r, maxx + 2 * r, maxy + 2 * r))
        pieces = [shapely.intersection(hull, Polygon(grown), grid_size=GRID)] if len(grown) >= 3 else []
    return pieces


def _box_edges(solid: Polyhedron) -> np.ndarray | None:
    """The 12 edges (12, 2, 3) of ``solid`` when it is a rectangular box (six faces whose
    normals are three orthogonal axes either way), else None; computed once."""
    if "_box_edges" not in solid.__dict__:
        edges = None
        N = solid.normals
        if len(solid.faces) == 6 and len(solid.vertices) == 8 and all(len(f) == 4 for f in solid.faces):
            dots = np.abs(N @ N.T)
            if np.all((dots < 1e-9) | (dots > 1 - 1e-9)) and np.all((dots > 1 - 1e-9).sum(axis=1) == 2):
                pairs = {tuple(sorted(e)) for e in solid.edge_owners()}  # each edge once, either way round
                edges = solid.vertices[np.array(sorted(pairs))]
        solid.__dict__["_box_edges"] = edges
    return solid.__dict__["_box_edges"]


def _box_far_from_its_edges(solid: Polyhedron, face: FaceExposure, r: float, window) -> bool:
    """Whether ``solid`` is a rectangular box and the window (minx, miny, maxx, maxy) of the
    plane r above ``face`` is further than r sqrt(3) from each of its edges, with no face
    of it parallel to the patch where its plane moved out by r would run along that plane.

    Then the box's face planes moved out by r give its blocked set there exactly: a point
    inside them whose nearest point of the box is not inside a face lies within r sqrt(3) of
    an edge (each coordinate at most r past the box).  A table's top, far from its edges, is
    one straight line, without growing and uniting the pieces of its triangles.
    """
    edges = _box_edges(solid)
    if edges is None:
        return False
    h = solid.offsets - solid.normals @ face.origin  # each face plane's height along the patch normal
    along = solid.normals @ face.normal
    parallel = np.abs(np.abs(along) - 1) < 1e-9
    # moved out by r, a parallel plane's boundary lies at height h + r (same way as the patch
    # normal) or -h - r (facing it)
    moved = np.where(along > 0, h + r, -h - r)
    if np.any(parallel & (np.abs(moved - r) < 1e-6)):
        return False
    minx, miny, maxx, maxy = window
    centre = face.to_3d(np.array([[(minx + maxx) / 2, (miny + maxy) / 2]]))[0] + r * face.normal
    rho = 0.5 * math.hypot(maxx - minx, maxy - miny)
    a, b = edges[:, 0], edges[:, 1]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", centre - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    dist = np.linalg.norm(a + t[:, None] * ab - centre, axis=1)
    return bool(dist.min() > rho + math.sqrt(3) * r + 1e-6)


def _grown_planes_section(solid: Polyhedron, face: FaceExposure, r: float, box) -> np.ndarray:
    """The polygon (K, 2), in ``face`` coordinates of the plane r above it, of the points
    of ``box`` (minx, miny, maxx, maxy) inside every face plane of the convex ``solid``
    moved out by r (Sutherland-Hodgman clipping; K < 3 when nothing is left)."""
    minx, miny, maxx, maxy = box
    poly = np.array([[minx, miny], [maxx, miny], [maxx, maxy], [minx, maxy]], dtype=float)
    base = face.origin + r * face.normal
    for n, off in zip(solid.normals, solid.offsets):
        a = np.array([n @ face.u, n @ face.v])
        c = off + r - n @ base  # a . (u, v) <= c
        val = poly @ a - c
        if np.all(val <= 0):
            continue
        if np.all(val > 0):
            return np.zeros((0, 2))
        out = []
        for i in range(len(poly)):
            j = (i + 1) % len(poly)
            if val[i] <= 0:
                out.append(poly[i])
            if (val[i] <= 0) != (val[j] <= 0):
                t = val[i] / (val[i] - val[j])
                out.append(poly[i] + t * (poly[j] - poly[i]))
        poly = np.array(out)
    return poly


PROOF_SPACING = 0.25  # of r: the first grid of the cheap proof that a patch is blocked everywhere
PROOF_MAX_POINTS = 400  # a patch needing more first grid points than this is left to the exact sets
PROOF_LEVELS = 3  # times a cell without the margin it needs is halved


def _blocked_everywhere(face: FaceExposure, solids: list[Polyhedron], r: float) -> bool:
    """Whether a fingertip sphere touching ``face`` anywhere is proven to cut a surface of
    ``solids``: sufficient, not necessary (False decides nothing).

    Square cells of side s (PROOF_SPACING r at first) tile the patch's box; every point of
    the patch lies within delta = s / sqrt(2) of the centre of a cell within delta of the
    patch.  The distance from a fingertip centre (r above its point) to a surface changes
    by at most the centre's move, so when each such cell centre's fingertip centre has a
    surface within r - delta, every fingertip centre over the cell has one closer than r:
    its sphere holds a surface point, and the exact blocked set blocks all of it.  A cell
    whose centre has a surface within r but not within r - delta is halved (up to
    PROOF_LEVELS times); one whose centre has none within r ends the proof.  (The patch's
    own faces and its convex neighbours lie behind its plane, at least r from every centre:
    they never count.)  Most patches the ranking reaches on a stepped mesh of thousands of
    faces are such crevices: point-triangle distances instead of their blocked sets."""
    minx, miny, maxx, maxy = face.polygon.bounds
    s = PROOF_SPACING * r
    nx, ny = max(1, math.ceil((maxx - minx) / s)), max(1, math.ceil((maxy - miny) / s))
    if nx * ny > PROOF_MAX_POINTS:
        return False
    gx, gy = np.meshgrid(minx + s * (np.arange(nx) + 0.5), miny + s * (np.arange(ny) + 0.5))
    cells = np.stack([gx.ravel(), gy.ravel()], axis=1)
    # the triangles that may come within r of a fingertip centre over the patch's box: in
    # the slab 0 < height < 2r in front of it, and near its box
    corners = face.to_3d(np.array([[minx, miny], [maxx, maxy]])) + r * face.normal
    mid, spread = corners.mean(axis=0), 0.5 * float(np.linalg.norm(corners[1] - corners[0]))
    # (those of every solid in one array: a distance to the nearest of them is the least
    # over the solids, and one set of numpy calls serves all three)
    near_corners, near_c, near_rad = [], [], []
    for solid in solids:
        c, rad = solid.triangle_spheres()
        tris = solid.triangle_corners()
        some = solid.triangles_near(mid, spread + r)  # a dense mesh's triangles near the box; None: all
        if some is not None:
            c, rad, tris = c[some], rad[some], tris[some]
        H = _along(tris, face.normal) - face.offset
        keep = np.flatnonzero((np.linalg.norm(c - mid, axis=1) <= spread + r + rad)
                              & (H.max(axis=1) > 0.0) & (H.min(axis=1) < 2 * r))
        near_corners.append(tris[keep])
        near_c.append(c[keep])
        near_rad.append(rad[keep])
    near = (np.concatenate(near_corners), np.concatenate(near_c), np.concatenate(near_rad))
    if not len(near[0]):
        return False
    # the point deepest in the patch first: a reachable patch usually fails there
    inner = np.asarray(shapely.get_coordinates(shapely.point_on_surface(face.polygon)))
    if _nearest_surface(face, near, inner, r, r - s / math.sqrt(2))[0] >= r:
        return False
    for level in range(PROOF_LEVELS + 1):
        delta = s / math.sqrt(2)
        cells = cells[shapely.dwithin(face.polygon, shapely.points(cells), delta * (1 + 1e-9))]
        if not len(cells):
            return True
        if len(cells) > PROOF_MAX_POINTS:
            return False
        nearest = _nearest_surface(face, near, cells, r, r - delta)
        if np.any(nearest >= r) or level == PROOF_LEVELS:
            return bool(np.all(nearest < r - delta))
        halve = cells[nearest >= r - delta]
        s /= 2
        cells = (halve[:, None, :] + 0.5 * s * np.array([[-1, -1], [1, -1], [-1, 1], [1, 1]])).reshape(-1, 2)
    return False


def _nearest_surface(face: FaceExposure, near: tuple[np.ndarray, np.ndarray, np.ndarray], uv: np.ndarray,
                     r: float, enough: float) -> np.ndarray:
    """Distance (N,) from the fingertip centre r above each patch point ``uv`` (N, 2) to the
    nearest of the triangles ``near`` (their corners (T, 3, 3), bounding sphere centres
    (T, 3) and radii (T,)): exact where it is at least ``enough`` and below r, some value
    below ``enough`` where the true one is, inf where it is r or more."""
    corners, c, rad = near
    centres = face.to_3d(uv) + r * face.normal
    to_centroid = np.linalg.norm(centres[:, None] - c[None], axis=2)  # (N, T): at least the distance
    least = to_centroid.min(axis=1)
    nearest = np.where(least < enough, least, np.inf)
    # exact distances only for the centres not yet settled, to the triangles whose
    # bounding sphere comes within r (beyond r, decides nothing more than inf does)
    ii, jj = np.nonzero((to_centroid - rad[None] < r) & (nearest >= enough)[:, None])
    if len(ii):
        tri = corners[jj]
        q = closest_on_triangles(centres[ii], tri[:, 0], tri[:, 1], tri[:, 2])
        d = np.linalg.norm(q - centres[ii], axis=1)
        np.minimum.at(nearest, ii, np.where(np.isnan(d) | (d >= r), np.inf, d))
    return nearest


BLOCKED_MARGIN = 1e-6  # m: how far inside r of a convex solid every fingertip centre of a patch marked blocked lies


def mark_blocked_whole(faces: list[FaceExposure], others: list[Polyhedron], r: float) -> int:
    """Mark unreachable, before any blocked set is worked out, each patch of ``faces`` whose
    fingertip centres (r above its polygon) all lie within r of one convex solid of
    ``others``; returns how many were marked.

    The points within r of a convex solid (or inside it) form a convex set, so when the
    centres over the polygon's corners all lie in it, so does every centre over the polygon:
    every sphere touching the patch cuts that solid, and the exact blocked set would block
    all of it.  The underside of a mesh resting on the table is such patches, often half of
    its largest: marked, they neither cost a blocked set when a set of the search holds them
    nor take the bounded enumeration's places from patches a fingertip can reach (a 60 mm
    ring lying flat: its graspable outer side ranked past the caps behind its underside).
    All patches at once: the polygons' corners against each convex solid's surface."""
    todo = [f for f in faces if not f.worked_out and not f.polygon.is_empty]
    convex = [o for o in others if o.is_convex()]
    if not todo or not convex:
        return 0
    coords = [np.asarray(shapely.get_coordinates(f.polygon)) for f in todo]
    owner = np.repeat(np.arange(len(todo)), [len(c) for c in coords])
    centres = np.concatenate([f.to_3d(c) + r * f.normal for f, c in zip(todo, coords)])
    blocked = np.zeros(len(todo), dtype=bool)
    for solid in convex:
        lo, hi = solid.vertices.min(axis=0) - r, solid.vertices.max(axis=0) + r
        near = np.zeros(len(centres), dtype=bool)
        box = np.flatnonzero(np.all((centres >= lo) & (centres <= hi), axis=1))
        if len(box):
            pts = centres[box]
            inside = np.all(pts @ solid.normals.T <= solid.offsets, axis=1)
            _, dist = solid.closest_points(pts)
            near[box] = inside | (dist < r - BLOCKED_MARGIN)
        # a patch is marked when no corner of it escapes this one solid
        blocked |= np.bincount(owner, weights=~near, minlength=len(todo)) == 0
    for f in np.array(todo, dtype=object)[blocked]:
        f._exposed, f.blocked_whole = Polygon(), True
    return int(blocked.sum())


def _reachable(face: FaceExposure, target: Polyhedron, others: list[Polyhedron], r: float):
    """The points of ``face.polygon`` where the fingertip sphere is clear of ``others`` and
    of the target itself."""
    if face.polygon.is_empty:
        return Polygon()
    if _blocked_everywhere(face, [target, *others], r):
        return Polygon()
    try:
        window = face.polygon.bounds
        pieces = []
        for solid in others:
            pieces.extend(_blocked(solid, face, r, -SLAB_EPS, window))
        # The target's own surface blocks only where it rises in front of the patch
        # (a concave neighbour); faces meeting it at convex edges fall behind its plane.
        pieces.extend(_blocked(target, face, r, 10 * SLAB_EPS, window))
        if not pieces:
            return face.polygon
        pieces_arr = np.array(pieces, dtype=object)
        pieces_arr = pieces_arr[shapely.intersects(pieces_arr, face.polygon)]
        if not len(pieces_arr):
            return face.polygon
        # Only the pieces' parts over the patch matter: clipped to its box (a little larger,
        # so no new edge runs along the patch's own), a 32-gon reaching across the patch
        # keeps a few corners, and the union has far fewer crossings to work out.
        m = 4 * GRID
        # (GEOS's clipping is fast but may leave a non-convex piece invalid: repaired after.)
        clipped = shapely.make_valid(shapely.clip_by_rect(shapely.make_valid(pieces_arr), window[0] - m, window[1] - m,
                                                          window[2] + m, window[3] + m))
        return shapely.difference(face.polygon, union_of_polygons(clipped), grid_size=GRID)
    except shapely.errors.GEOSException:
        # Snapping and repair make this unreachable in practice; if GEOS still fails,
        # the patch is treated as unreachable rather than guessed at, and the result
        # says how many were (a swallowed failure once hid a bug for a day).
        face.geometry_failed = True
        return Polygon()


def union_of_polygons(geoms: np.ndarray):
    """The union, on the grid, of the polygons among the valid shapely geometries ``geoms``
    (M,): the points and lines that repair and clipping leave beside a piece's polygon
    block nothing, and an overlay given them with polygons fails ("mixed-dimension"; once
    caught by :func:`_reachable`'s handler, it made a prism's end face unreachable)."""
    parts = shapely.get_parts(geoms)
    return _union_on_grid(parts[shapely.get_type_id(parts) == shapely.GeometryType.POLYGON])


def _union_on_grid(parts: np.ndarray):
    """The union, on the grid, of the valid polygons ``parts`` (M,) (see union_of_polygons)."""
    try:
        # GEOS's robust overlay unites valid polygons without a grid at a third of the
        # snapped union's cost; the result is put on the grid after.
        out = shapely.set_precision(shapely.union_all(parts), GRID)
    except shapely.errors.GEOSException:
        return shapely.union_all(parts, grid_size=GRID)
    if out.geom_type in ("Polygon", "MultiPolygon"):
        return out
    parts = shapely.get_parts(out)  # a part that collapsed to a line on the grid
    return shapely.union_all(parts[shapely.get_type_id(parts) == shapely.GeometryType.POLYGON], grid_size=GRID)


def _valid(g):
    return shapely.set_precision(shapely.make_valid(g), GRID)


_SCALE = round(1 / GRID)  # GEOS snaps x to round(x * scale) / scale


def _on_grid(x: np.ndarray) -> np.ndarray:
    """``x`` snapped to the grid as GEOS snaps a coordinate, to the bit: Java's rounding
    (halves up, and the sign of a zero kept), then divided by the scale."""
    v = x * _SCALE
    n = np.trunc(v)
    f = np.abs(v - n)  # exact, as C's modf
    pos = v >= 0
    rounded = np.where(f < 0.5, np.where(pos, np.floor(v), np.ceil(v)),
                       np.where(f > 0.5, np.where(pos, np.ceil(v), np.floor(v)), np.where(pos, n + 1.0, n)))
    return rounded / _SCALE


def _snapped_triangle(P: np.ndarray):
    """The triangle with corners P (3, 2) on the grid, as :func:`_valid` makes it (the same
    coordinates, and the ring in the order GEOS's snapping gives: clockwise, from the
    second corner of a clockwise triangle and the third of an anticlockwise one), without
    the repair and the overlay: a third of a mesh's patches are single triangles.  None
    for a sliver whose least height is within two grid steps (snap rounding may collapse
    it to a line: :func:`_valid` decides what is left of it)."""
    (ax, ay), (bx, by), (cx, cy) = _on_grid(P).tolist()
    area2 = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    longest = max(math.hypot(bx - ax, by - ay), math.hypot(cx - bx, cy - by), math.hypot(ax - cx, ay - cy))
    if abs(area2) <= 2 * GRID * longest:  # |area2| / longest is the least height
        return None
    ring = [(bx, by), (cx, cy), (ax, ay)] if area2 < 0 else [(cx, cy), (bx, by), (ax, ay)]
    return Polygon(ring)


def patch_exposures(target: Polyhedron, others: list[Polyhedron], fingertip_radius: float,
                    grouping: PatchGrouping | None = None) -> list[FaceExposure]:
    """Every face patch of ``target`` (world frame) with the part a fingertip sphere of that
    radius can touch while clear of ``others`` and of the target itself (worked out on
    first use); the rim patches are :func:`rim_exposures`."""
    r = fingertip_radius
    grouping = grouping or group_patches(target, 0.0)
    tri_of_face = target.face_triangles()
    out = []
    n_faces = grouping.n_faces
    traced: list[tuple[FaceExposure, list[list[int]]]] = []
    for pi, (members, n) in enumerate(zip(grouping.members[:n_faces], grouping.normals[:n_faces])):
        u, v = _plane_basis(n)
        member_verts = np.unique(np.concatenate([target.faces[f] for f in members]))
        offset = float((target.vertices[member_verts] @ n).max())
        origin = target.vertices[member_verts[0]] + (offset - float(target.vertices[member_verts[0]] @ n)) * n
        face = FaceExposure(pi, n, offset, origin, u, v, _EMPTY, None, members, float(grouping.spreads[pi]))
        face._blockers = (target, others, r)
        out.append(face)
        if len(members) > 1:
            loops = _boundary_loops(target, members)
            if loops is not None:
                traced.append((face, loops))  # projected, snapped and checked below, all at once
                continue
        face.polygon = _patch_polygon(target, tri_of_face, members, face)
    for (face, _), outline in zip(traced, _traced_outlines(target, traced)):
        face.polygon = outline if outline is not None else _patch_polygon(target, tri_of_face, face.faces, face)
    return out


def _patch_polygon(target: Polyhedron, tri_of_face: list[np.ndarray], members: np.ndarray, face: FaceExposure):
    """The patch of faces ``members`` projected onto ``face``'s plane and put on the grid,
    by GEOS (valid whatever the projection: overlapping or pinched triangles included)."""
    try:
        if len(members) > 1:
            tri = target.vertices[np.concatenate([tri_of_face[f] for f in members])]
            # GEOS's robust overlay, put on the grid after (the snapped union if it fails): a
            # third of the snapped union's cost.  (A union is valid and on the grid already;
            # repairing it again changed no patch of 5283 on 52 meshes.)
            return _union_on_grid(shapely.polygons(face.to_2d(tri.reshape(-1, 3)).reshape(-1, 3, 2)))
        corners = face.to_2d(target.vertices[target.faces[members[0]]])
        triangle = _snapped_triangle(corners) if len(corners) == 3 else None
        return triangle if triangle is not None else _valid(Polygon(corners))
    except shapely.errors.GEOSException:
        return Polygon()


def _boundary_loops(target: Polyhedron, members: np.ndarray) -> list[list[int]] | None:
    """The boundary of the patch of faces ``members``: the edges of its faces whose other
    face lies outside it, chained into loops of vertex indices (anticlockwise from outside
    for the outer loop, clockwise for a hole); None where the boundary passes through a
    corner twice (the caller unites the faces with GEOS)."""
    owner = target.edge_owners()
    inside = set(members.tolist())
    after: dict[int, int] = {}
    for f in members.tolist():
        ring = target.faces[f].tolist()
        for a, b in zip(ring, ring[1:] + ring[:1]):
            if owner[(b, a)] not in inside:
                if a in after:
                    return None
                after[a] = b
    loops = []
    while after:
        start, b = after.popitem()
        loop = [start]
        while b != start:
            loop.append(b)
            b = after.pop(b, None)
            if b is None:
                return None
        loops.append(loop)
    return loops


def _traced_outlines(target: Polyhedron, traced: list[tuple[FaceExposure, list[list[int]]]]) -> list:
    """For each (patch, boundary loops) of ``traced``, its polygon on its plane and on the
    grid, or None where the caller must unite its faces with GEOS.

    Each corner is projected onto the patch's plane as :meth:`FaceExposure.to_2d` projects
    it and snapped as GEOS snaps it (:func:`_on_grid`), corners the grid made one are
    merged, and the outer loop is given clockwise, the holes anticlockwise, as GEOS's union
    gives them.  That is the union of the faces wherever their projections do not overlap;
    where they do (or the grid folds the outline, or a patch has several outer loops) the
    polygon is not valid and None is returned.  All patches at once: on a scan of a hundred
    thousand triangles, most patches two or three of them, GEOS's union and snapping cost
    80 us a patch, a few numpy calls over every loop a few us."""
    if not traced:
        return []
    loops = [loop for _, patch_loops in traced for loop in patch_loops]
    patch_of_loop = np.repeat(np.arange(len(traced)), [len(ls) for _, ls in traced])
    sizes = np.array([len(loop) for loop in loops])
    corners = np.fromiter((c for loop in loops for c in loop), dtype=np.int64, count=int(sizes.sum()))
    loop_of = np.repeat(np.arange(len(loops)), sizes)
    patch_of = patch_of_loop[loop_of]
    origins = np.array([f.origin for f, _ in traced])
    U, V = np.array([f.u for f, _ in traced]), np.array([f.v for f, _ in traced])
    d = target.vertices[corners] - origins[patch_of]
    uv = _on_grid(np.stack([np.einsum("ij,ij->i", d, U[patch_of]), np.einsum("ij,ij->i", d, V[patch_of])], axis=1))
    first = np.cumsum(sizes) - sizes
    previous = np.arange(len(corners)) - 1
    previous[first] = first + sizes - 1  # each loop's first corner follows its last
    kept = np.any(uv != uv[previous], axis=1) | (sizes[loop_of] == 1)
    uv, loop_of = uv[kept], loop_of[kept]
    sizes = np.bincount(loop_of, minlength=len(loops))
    first = np.cumsum(sizes) - sizes
    nxt = np.arange(len(uv)) + 1
    nxt[first + sizes - 1] = first  # wrapping round each loop (an empty loop has no corners)
    area2 = np.bincount(loop_of, weights=uv[:, 0] * uv[nxt, 1] - uv[nxt, 0] * uv[:, 1], minlength=len(loops))
    outer = area2 > 0
    n_loops = np.array([len(ls) for _, ls in traced])
    first_loop = np.cumsum(n_loops) - n_loops
    n_outer = np.bincount(patch_of_loop, weights=outer.astype(float), minlength=len(traced))
    n_bad = np.bincount(patch_of_loop, weights=((sizes < 3) | (area2 == 0)).astype(float), minlength=len(traced))
    usable = (n_outer == 1) & (n_bad == 0)
    # every loop reversed in place: clockwise outer loops, anticlockwise holes
    reverse = (first + sizes - 1)[loop_of] - (np.arange(len(uv)) - first[loop_of])
    uv = uv[reverse]
    out: list = [None] * len(traced)
    whole = np.flatnonzero(sizes >= 3)  # the loops a usable patch has (each at least a triangle)
    rings = np.empty(len(loops), dtype=object)
    in_whole = np.isin(loop_of, whole)
    if len(whole):
        rings[whole] = shapely.linearrings(uv[in_whole], indices=np.searchsorted(whole, loop_of[in_whole]))
    simple = np.flatnonzero(usable & (n_loops == 1))
    if len(simple):
        for k, poly in zip(simple.tolist(), shapely.polygons(rings[first_loop[simple]]).tolist()):
            out[k] = poly
    for k in np.flatnonzero(usable & (n_loops > 1)).tolist():
        js = range(first_loop[k], first_loop[k] + n_loops[k])
        shell = next(rings[j] for j in js if outer[j])
        out[k] = Polygon(shell, [rings[j] for j in js if not outer[j]])
    valid = shapely.is_valid(np.array([g if g is not None else Polygon() for g in out], dtype=object))
    return [g if g is not None and ok else None for g, ok in zip(out, valid.tolist())]
