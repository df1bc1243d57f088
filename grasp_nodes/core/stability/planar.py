"""The planar problem in the grasp plane: focus point and contact segments (report 2.2-2.4) (layer: core).

Each contact edge is a line in 2-D grasp-plane coordinates with a point ``P``, unit
tangent ``t``, unit outward normal ``m`` and one or more collinear pieces
``segs`` (K, 2) given as parameters along ``t`` from ``P`` (a non-convex face cuts
into several pieces).  A focus point ``f`` projects each edge's friction cone,
of half-width ``mu`` (the effective coefficient), back onto the edge: the
potential contact segment is ``[u0 - mu d, u0 + mu d]`` about the foot ``u0`` of f,
``d`` the distance of f from the line; the contact segment is its intersection
with the edge, and its size that of the largest piece.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import product

import numpy as np

from ..geometry import norm3
from ..lp import maximize_3d_batch


@dataclass
class Edge:
    P: np.ndarray  # (2,)
    t: np.ndarray  # (2,) unit tangent
    m: np.ndarray  # (2,) unit outward normal (in-plane part of the face normal)
    segs: np.ndarray  # (K, 2) parameter intervals along t, sorted
    mu: float  # effective coefficient of friction in the plane

    def point(self, s: float) -> np.ndarray:
        return self.P + s * self.t

    @property
    def extent(self) -> tuple[float, float]:
        return float(self.segs[:, 0].min()), float(self.segs[:, 1].max())


def contact_interval(edge: Edge, f: np.ndarray) -> tuple[float, float]:
    """The valid contact segment (lo, hi) on ``edge`` for focus ``f``: the largest piece
    of (potential segment) x (edge).  lo > hi when there is none."""
    rel = np.asarray(f) - edge.P
    u0, d = float(rel @ edge.t), abs(float(rel @ edge.m))
    lo, hi = u0 - edge.mu * d, u0 + edge.mu * d
    best = (1.0, 0.0)
    for a, b in edge.segs:
        x, y = max(a, lo), min(b, hi)
        if y - x > best[1] - best[0]:
            best = (x, y)
    return best


def sizes_at(edges: list[Edge], f: np.ndarray) -> np.ndarray:
    """Contact segment sizes (3,) at focus f (m); 0 where an edge has none."""
    return np.array([max(0.0, b - a) for a, b in (contact_interval(e, f) for e in edges)])


# ------------------------------------------------------------------ approximations
def focus_convex_approx(edges: list[Edge]) -> np.ndarray | None:
    """The report's convex focus: equidistant from the three edge lines, distances
    weighted by effective friction (2.2.1), as if the edges were infinite."""
    A = np.array([[e.mu * e.m[0], e.mu * e.m[1], 1.0] for e in edges])
    b = np.array([e.mu * float(e.P @ e.m) for e in edges])
    if abs(np.linalg.det(A)) < 1e-14:
        return None
    sol = np.linalg.solve(A, b)  # mu_i (P_i - f) . m_i = D for all i
    return sol[:2] if sol[2] > 0 else None


def _line_intersection(e1: Edge, e2: Edge) -> np.ndarray | None:
    M = np.array([e1.m, e2.m])
    if abs(np.linalg.det(M)) < 1e-12:
        return None
    return np.linalg.solve(M, np.array([e1.P @ e1.m, e2.P @ e2.m]))


def focus_concave_approx(edges: list[Edge], pair: tuple[int, int]) -> np.ndarray | None:
    """The report's concave focus: on the (friction-weighted) bisector of the two
    concave edges, outside them, where one contact segment first reaches the outer
    vertex of its edge (fig. 2.16)."""
    A, B = edges[pair[0]], edges[pair[1]]
    X = _line_intersection(A, B)
    if X is None:
        return None
    w = A.mu * A.m - B.mu * B.m  # points with mu_A d_A = mu_B d_B lie along w's perpendicular
    w = np.array([-w[1], w[0]])
    if norm3(w) < 1e-12:
        return None
    w /= norm3(w)
    if w @ A.m < 0:
        w = -w
    if w @ A.m <= 0 or w @ B.m <= 0:
        return None  # the bisector does not leave through the outside of both edges
    steps = []
    for e in (A, B):
        uX = float((X - e.P) @ e.t)
        ends = e.segs.ravel()
        outer = float(ends[np.argmax(np.abs(ends - uX))])
        side = 1.0 if outer > uX else -1.0
        # end of the potential segment towards the outer vertex: u0(s) + side mu d(s)
        du0 = float(w @ e.t)
        dd = float(w @ e.m)
        rate = du0 + side * e.mu * dd
        if side * rate > 1e-12:
            steps.append((outer - uX) / rate)
    steps = [s for s in steps if s > 0]
    if not steps:
        return None
    return X + min(steps) * w


# --------------------------------------------------------------------- exact focus
def focus_exact(edges: list[Edge], bound: float) -> tuple[np.ndarray, float] | None:
    """The focus maximising the smallest contact segment, exactly.

    On each side of each edge line, the length of (potential segment) x (piece)
    is min(b - a, b - u0 + mu d, u0 + mu d - a, 2 mu d): a minimum of functions
    linear in f, hence concave.  So for every choice of side and piece per edge,
    max min_i size_i is a linear program in (f_x, f_y, t); the best over all
    choices is the global optimum over the piecewise-linear regions of fig. 2.14.
    ``bound`` (m) boxes the focus in.  Returns (focus (2,), smallest segment).
    """
    # Each edge's rows depend only on its side and piece: made once per (side, piece),
    # in Python floats (the same products and sums, in the same order, as on the 2-vectors).
    blocks = []
    for e in edges:
        Pt, Pm = float(e.P @ e.t), float(e.P @ e.m)  # numpy's dot, as before (not a Python sum: other bits)
        blocks.append({(sgn, k): _focus_rows(e, Pt, Pm, sgn, k) for sgn in (1.0, -1.0) for k in range(len(e.segs))})
    programs_A, programs_b = [], []
    choices = [range(len(e.segs)) for e in edges]
    for sides in product((1.0, -1.0), repeat=len(edges)):
        for pieces in product(*choices):
            # t <= b - a for every edge's piece is one row, t <= the shortest piece: the same
            # feasible set with 13 rows instead of 15 (286 vertices to try instead of 455).
            rows, rhs = [[0.0, 0.0, 1.0]], [math.inf]
            for block, sgn, k in zip(blocks, sides, pieces):
                piece, r_, b_ = block[(sgn, k)]
                rhs[0] = min(rhs[0], piece)
                rows += r_
                rhs += b_
            programs_A.append(rows)
            programs_b.append(rhs)
    vals, Z = maximize_3d_batch(np.array([0.0, 0.0, 1.0]), np.array(programs_A, float), np.array(programs_b, float))
    vals = np.where(np.abs(Z[:, :2]).max(axis=1) <= bound, vals, -np.inf)
    k = int(np.argmax(vals))
    if not np.isfinite(vals[k]):
        return None
    return Z[k, :2], float(vals[k])


def _focus_rows(e: Edge, Pt: float, Pm: float, sgn: float, k: int) -> tuple[float, list, list]:
    """(b - a, rows (4, 3), right-hand sides (4,)) of ``focus_exact``'s program for edge
    ``e`` (``Pt``, ``Pm``: P . t and P . m) on side ``sgn`` of its line with piece k [a, b],
    as floats and lists of floats; the row t <= b - a is shared by the three edges."""
    a, b = (float(x) for x in e.segs[k])
    (tx, ty), (mx, my) = e.t.tolist(), e.m.tolist()
    mu = float(e.mu)
    # u0 = (f - P) . t = ut . f + uc ;  d = sgn (f - P) . m = dt . f + dc
    uc = -Pt
    dtx, dty = sgn * mx, sgn * my
    dc = -sgn * Pm
    g1 = (tx - mu * dtx, ty - mu * dty)  # t <= b - u0 + mu d
    g2 = (-tx - mu * dtx, -ty - mu * dty)  # t <= u0 + mu d - a
    g3 = (-2 * mu * dtx, -2 * mu * dty)  # t <= 2 mu d
    rows = [[g1[0], g1[1], 1.0], [g2[0], g2[1], 1.0], [g3[0], g3[1], 1.0],
            [-dtx, -dty, 0.0]]  # d >= 0: f on this side of the line
    return b - a, rows, [b - uc + mu * dc, -a + uc + mu * dc, 2 * mu * dc, dc]


# -------------------------------------------------------------- nearly parallel
@dataclass
class ParallelSolution:
    """Contacts for a focus at infinity: force direction g (2,), intervals per edge
    (parameters along each edge's t) and the smallest region size (m)."""

    g: np.ndarray
    intervals: list[tuple[float, float]]
    smallest: float


def force_direction(edges: list[Edge], single: int) -> np.ndarray:
    """Best fit to the three edge normals with the opposing one negated (fig. 2.13)."""
    g = np.sum([e.m if i != single else -e.m for i, e in enumerate(edges)], axis=0)
    return g / norm3(g)


def parallel_deviation(edges: list[Edge], single: int, g: np.ndarray) -> np.ndarray:
    """Angle (rad) between each edge's force line and g, (3,)."""
    return np.array([math.acos(np.clip((e.m if i != single else -e.m) @ g, -1, 1)) for i, e in enumerate(edges)])


def nearly_parallel_contacts(edges: list[Edge], single: int) -> ParallelSolution | None:
    """The two-degree-of-freedom optimisation of fig. 2.17.

    Forces are parallel to g; the single (opposing) finger's region lies between
    dividing lines at x <= y across the force direction, one upper finger's region
    on either side.  Each region's length along its edge is concave in (x, y), so
    max-min is an LP per ordering of the upper fingers and choice of pieces.
    """
    g = force_direction(edges, single)
    if np.any(parallel_deviation(edges, single, g) >= np.array([math.atan(e.mu) for e in edges])):
        return None  # some edge cannot push along g without slipping
    gp = np.array([-g[1], g[0]])  # across the force direction
    upper = [i for i in range(3) if i != single]
    programs, layouts = [], []
    for first, second in (upper, upper[::-1]):
        for pieces in product(*[range(len(e.segs)) for e in edges]):
            spans, scale = [], []
            for i, e in enumerate(edges):
                a, b = e.segs[pieces[i]]
                wa, wb = float(e.point(a) @ gp), float(e.point(b) @ gp)
                c = abs(float(e.t @ gp))
                if c < 1e-9:
                    break  # an edge along the force direction gives no width
                spans.append((min(wa, wb), max(wa, wb)))
                scale.append(1.0 / c)
            else:
                (a1, b1), (a3, b3), (a2, b2) = spans[first], spans[single], spans[second]
                c1, c3, c2 = scale[first], scale[single], scale[second]
                # variables (x, y, t): first finger in [a1, min(b1, x)], single in
                # [max(a3, x), min(b3, y)], second in [max(a2, y), b2]; lengths scaled by c.
                # No bounding box is needed: t is bounded above and the rows span R^3.
                # (t below each finger's whole span is one row, t below the least of them.)
                A = [[0, 0, 1], [-c1, 0, 1],
                     [c3, 0, 1], [0, -c3, 1], [c3, -c3, 1],
                     [0, c2, 1],
                     [1, -1, 0]]
                b = [min(c1 * (b1 - a1), c3 * (b3 - a3), c2 * (b2 - a2)), -c1 * a1,
                     c3 * b3, -c3 * a3, 0.0,
                     c2 * b2,
                     0.0]
                programs.append((A, b))
                layouts.append((first, second, spans))
    if not programs:
        return None
    vals, Z = maximize_3d_batch(np.array([0.0, 0.0, 1.0]), np.array([p[0] for p in programs], float),
                                np.array([p[1] for p in programs], float))
    k = int(np.argmax(vals))
    if not np.isfinite(vals[k]) or vals[k] <= 0:
        return None
    first, second, spans = layouts[k]
    (a1, b1), (a3, b3), (a2, b2) = spans[first], spans[single], spans[second]
    x, y = Z[k, 0], Z[k, 1]
    w_int = {first: (a1, min(b1, x)), single: (max(a3, x), min(b3, y)), second: (max(a2, y), b2)}
    intervals = []
    for i, e in enumerate(edges):
        wlo, whi = w_int[i]
        # back from the across-force coordinate to the parameter along the edge
        s0, kk = float(e.point(0.0) @ gp), float(e.t @ gp)
        p, q = (wlo - s0) / kk, (whi - s0) / kk
        intervals.append((min(p, q), max(p, q)))
    return ParallelSolution(g, intervals, float(vals[k]))


# -------------------------------------------------------------- classification
def concave_pair(edges: list[Edge], tol: float = 1e-7) -> tuple[int, int] | None:
    """The pair of edges each lying (partly) outside the other's inner half-plane
    (they meet at a reflex corner), or None when the edges can bound a convex polygon."""
    def outside(i: int, j: int) -> bool:
        lo, hi = edges[i].extent
        ends = np.array([edges[i].point(lo), edges[i].point(hi)])
        return bool(np.max((ends - edges[j].P) @ edges[j].m) > tol)

    for i, j in ((0, 1), (0, 2), (1, 2)):
        if outside(i, j) and outside(j, i):
            return (i, j)
    return None
