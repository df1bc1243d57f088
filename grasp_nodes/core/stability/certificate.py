"""An independent certificate of a fingertip grasp (layer: core).

Shares nothing with the planar synthesis: it looks only at the three surface
contact points, their inward normals and the friction coefficient, in 3-D.

* Equilibrium: do contact forces exist strictly inside the friction cones (cones
  of ``margin * mu``, as inscribed pyramids) with zero total force and torque on
  the object, every finger pushing?  Solved as non-negative least squares on the
  pyramid generators, with each finger's generator weights summing to at least one.
* Quality: the Ferrari-Canny epsilon, the radius of the largest origin-centred
  ball inside the convex hull of the contact wrenches of unit contact force along
  the edges of six-sided pyramids inscribed in the cones of ``mu``, torques divided
  by the object's radius.

The pyramids are turned with the grasp, not with the world: three forces in equilibrium
lie in one plane, which holds their three points of contact (their lines meet in a point
or are parallel), so only each cone's cut by the plane of the contacts matters.  Each
pyramid has its first edge along that plane and, besides its own edges, the two lines
where the plane cuts its cone; so it holds that cut whole, and the answer is the same
however the object is turned.  (Pyramids turned with the world let a pen lying on the
table be held at one yaw and refused at another: its pinch needs forces 1.1 degrees
inside the cones, which an eight-sided pyramid gives or takes away as it turns.)  The
cone the equilibrium is found in is that of ``margin * mu`` shrunk to the circle inside
a pyramid of CHECK_SIDES sides on it: forces found in it lie inside every such pyramid on
the cone of ``margin * mu``, however that one is turned, so a check of the grasp by one
finds them too.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from functools import cached_property
from itertools import combinations

import numpy as np

from ..geometry import cross3, cross_rows, norm3
from ..lp import nnls


@dataclass
class Certificate:
    """The certificate of one set of contacts: ``equilibrium``, the ``residual`` of its
    least-squares problem (dimensionless) and the Ferrari-Canny ``epsilon`` (<= 0 when
    the grasp is not force-closed), worked out on first use from the contacts kept here."""

    equilibrium: bool
    residual: float
    points: np.ndarray = field(repr=False)  # (3, 3) m
    normals_in: np.ndarray = field(repr=False)  # (3, 3)
    mu: float = 0.0
    centre: np.ndarray = field(default_factory=lambda: np.zeros(3), repr=False)
    radius: float = 1.0

    @cached_property
    def epsilon(self) -> float:
        if self.mu <= 0:
            return 0.0
        return epsilon_quality(self.points, self.normals_in, self.mu, self.centre, self.radius, 6)


CHECK_SIDES = 12  # the fewest sides of a pyramid on the cone of margin * mu that must hold the forces found


def contact_plane(points: np.ndarray) -> np.ndarray | None:
    """Unit normal (3,) of the plane through three contact points (3, 3), or None when they
    lie (nearly) on one line."""
    points = np.asarray(points, dtype=float)
    ab, ac = points[1] - points[0], points[2] - points[0]
    c = cross3(ab, ac)
    size = max(norm3(ab), norm3(ac), 1e-12)
    length = norm3(c)
    return c / length if length > 1e-6 * size * size else None


def cone_generators(normal_in: np.ndarray, mu: float, sides: int = 8, plane: np.ndarray | None = None,
                    cuts: bool = True) -> np.ndarray:
    """Edges (sides, 3) of the pyramid inscribed in the cone of half-angle atan(mu) about
    normal_in (3,); for normals (k, 3), the edges of each cone (k, sides, 3).

    With ``plane`` (3,), the unit normal of the contacts' plane: the first edge lies along
    that plane (where the plane holds the cone's axis), and, with ``cuts``, each pyramid gets
    two edges more (k, sides + 2, 3), the lines where the plane cuts its cone (two copies of
    its first edge where the plane misses the cone but at its apex)."""
    n = np.asarray(normal_in, dtype=float)
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    a = np.where((np.abs(n[..., 0]) < 0.9)[..., None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    u = cross_rows(n, a)
    if plane is not None:
        along = cross_rows(np.broadcast_to(plane, n.shape), n)  # in the plane and across the cone's axis
        s = np.linalg.norm(along, axis=-1, keepdims=True)  # sine of the axis' angle from the plane's normal
        u = np.where(s > 1e-9, along, u)
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    v = cross_rows(n, u)
    ang = 2 * np.pi * np.arange(sides) / sides
    G = n[..., None, :] + mu * (np.cos(ang)[:, None] * u[..., None, :] + np.sin(ang)[:, None] * v[..., None, :])
    if plane is None or not cuts:
        return G
    # n + mu (cos t u + sin t v) lies in the plane where n . c + mu sin t (v . c) = 0, with
    # u . c = 0 and v . c = |c x n| = s.
    t = n @ np.asarray(plane, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        sin_t = -t / (mu * s[..., 0])
    meets = np.abs(sin_t) <= 1.0  # the plane cuts the cone along two lines
    first = np.arcsin(np.clip(sin_t, -1.0, 1.0))
    cut = np.stack([first, np.pi - first], axis=-1)  # (..., 2)
    G_cut = n[..., None, :] + mu * (np.cos(cut)[..., None] * u[..., None, :] + np.sin(cut)[..., None] * v[..., None, :])
    G_cut = np.where(meets[..., None, None], G_cut, G[..., :1, :])
    return np.concatenate([G, G_cut], axis=-2)


def _wrenches(points: np.ndarray, normals_in: np.ndarray, mu: float, centre: np.ndarray, radius: float, sides: int,
              cuts: bool = True):
    """Each contact's wrenches (S, 6) along its pyramid's edges, the pyramids turned with the
    contacts' plane (``cone_generators``); without ``cuts``, the pyramids' own edges only."""
    plane = contact_plane(points) if len(points) == 3 else None
    G = cone_generators(normals_in, mu, sides, plane, cuts)  # (k, S, 3)
    torques = cross_rows((points - centre)[:, None, :], G) / radius
    return list(np.concatenate([G, torques], axis=2))  # per contact (S, 6)


def certify(points: np.ndarray, normals_in: np.ndarray, mu: float, centre: np.ndarray, radius: float,
            margin: float = 0.9, sides: int = 8, tol: float = 1e-9) -> Certificate:
    """Certificate of the grasp with contacts ``points`` (3, 3), inward unit normals (3, 3).

    ``centre`` (3,) and ``radius`` (m) scale torques; ``margin`` shrinks the cones
    for the equilibrium test so that the forces found are strictly inside.
    """
    points, normals_in = np.asarray(points, float), np.asarray(normals_in, float)
    if mu <= 0:
        return Certificate(False, float("inf"), points, normals_in)
    W = _wrenches(points, normals_in, margin * mu * math.cos(math.pi / CHECK_SIDES), centre, radius, sides)
    k, S = len(W), len(W[0])
    # Unknowns: weights (k * S) >= 0 and slacks (k) >= 0.  Rows: the 6 wrench sums
    # are 0; each finger's weights sum to 1 + its slack (every finger pushes, by any amount >= 1).
    A = np.zeros((6 + k, k * S + k))
    b = np.zeros(6 + k)
    for i, Wi in enumerate(W):
        A[:6, i * S:(i + 1) * S] = Wi.T
        A[6 + i, i * S:(i + 1) * S] = 1.0
        A[6 + i, k * S + i] = -1.0
        b[6 + i] = 1.0
    _, residual = nnls(A, b)
    # The quality (on first use) takes six-sided pyramids: its 6-D hull costs half the eight-sided one's.
    return Certificate(bool(residual < tol), float(residual), points, normals_in, mu, np.asarray(centre, float), radius)


def epsilon_quality(points: np.ndarray, normals_in: np.ndarray, mu: float, centre: np.ndarray, radius: float,
                    sides: int = 8) -> float:
    """Ferrari-Canny epsilon (L1 grasp: unit normal force per finger) with polyhedral cones:
    the distance from the origin to the nearest facet of the hull of the contact wrenches
    (0 when the origin is not strictly inside it)."""
    W = np.vstack(_wrenches(np.asarray(points, float), np.asarray(normals_in, float), mu, centre, radius, sides,
                            cuts=False))
    W = W / np.linalg.norm(W[:, :3], axis=1, keepdims=True) * 1.0  # unit force magnitude along each generator
    global _ENUMERATED
    if "scipy.spatial" not in sys.modules and len(W) <= 18 and _ENUMERATED < ENUMERATE_AT_MOST:
        # A cold command asks for one or two: enumerating the facets (20 ms each) is cheaper
        # than importing qhull (0.25 s once).  A process that asks for more imports qhull.
        _ENUMERATED += 1
        return hull_inradius(W)
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(W)
    except QhullError:
        return 0.0  # the wrenches do not span the wrench space
    # Facet equations: normal . x + offset <= 0 inside; distance of origin = -offset.
    return float(max(0.0, np.min(-hull.equations[:, -1])))


_SUBSETS: dict[tuple[int, int], np.ndarray] = {}
ENUMERATE_AT_MOST = 8  # qualities worked out by facet enumeration before a process takes qhull
_ENUMERATED = 0


def hull_inradius(W: np.ndarray, tol: float = 1e-9) -> float:
    """Distance from the origin to the boundary of the convex hull of the points W (K, d),
    0 when the origin is not strictly inside, by enumerating every d-subset of the points.

    A facet not through the origin is a plane n . x = 1 through d of the points with every
    point on one side: all n . w <= 1 (the origin inside that half-space; its distance is
    1 / |n|), or all n . w >= 1 (the origin outside the hull).  C(18, 6) = 18564 subsets
    for three contacts of six generators: one batched solve.
    """
    K, d = W.shape
    if (K, d) not in _SUBSETS:
        _SUBSETS[(K, d)] = np.array(list(combinations(range(K), d)), dtype=np.intp)
    M = W[_SUBSETS[(K, d)]]  # (S, d, d): the rows of each subset
    scale = max(1.0, float(np.abs(W).max()))
    ok = np.abs(np.linalg.det(M)) > 1e-12 * scale ** d
    if not ok.any():
        return 0.0  # the points do not span the space
    n = np.linalg.solve(M[ok], np.ones((int(ok.sum()), d, 1)))[..., 0]  # (S', d)
    side = n @ W.T  # (S', K)
    inner = np.all(side <= 1 + tol, axis=1)
    if np.any(np.all(side >= 1 - tol, axis=1)) or not inner.any():
        return 0.0
    return float(1.0 / np.linalg.norm(n[inner], axis=1).max())
