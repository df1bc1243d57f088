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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import nnls
from scipy.spatial import ConvexHull, QhullError


@dataclass
class Certificate:
    equilibrium: bool
    residual: float  # of the equilibrium least-squares problem (dimensionless)
    epsilon: float  # Ferrari-Canny quality; <= 0 when the grasp is not force-closed


def cone_generators(normal_in: np.ndarray, mu: float, sides: int = 8) -> np.ndarray:
    """Edges (sides, 3) of the pyramid inscribed in the cone of half-angle atan(mu) about normal_in."""
    n = normal_in / np.linalg.norm(normal_in)
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    ang = 2 * np.pi * np.arange(sides) / sides
    return n + mu * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)


def _wrenches(points: np.ndarray, normals_in: np.ndarray, mu: float, centre: np.ndarray, radius: float, sides: int):
    cols = []
    for p, n in zip(points, normals_in):
        G = cone_generators(n, mu, sides)
        cols.append(np.hstack([G, np.cross(p - centre, G) / radius]))
    return cols  # per contact (sides, 6)


def certify(points: np.ndarray, normals_in: np.ndarray, mu: float, centre: np.ndarray, radius: float,
            margin: float = 0.9, sides: int = 8, tol: float = 1e-9) -> Certificate:
    """Certificate of the grasp with contacts ``points`` (3, 3), inward unit normals (3, 3).

    ``centre`` (3,) and ``radius`` (m) scale torques; ``margin`` shrinks the cones
    for the equilibrium test so that the forces found are strictly inside.
    """
    points, normals_in = np.asarray(points, float), np.asarray(normals_in, float)
    if mu <= 0:
        return Certificate(False, float("inf"), 0.0)
    W = _wrenches(points, normals_in, margin * mu, centre, radius, sides)
    k = len(W)
    # Unknowns: weights (k * sides) >= 0 and slacks (k) >= 0.  Rows: the 6 wrench sums
    # are 0; each finger's weights sum to 1 + its slack (every finger pushes, by any amount >= 1).
    A = np.zeros((6 + k, k * sides + k))
    b = np.zeros(6 + k)
    for i, Wi in enumerate(W):
        A[:6, i * sides:(i + 1) * sides] = Wi.T
        A[6 + i, i * sides:(i + 1) * sides] = 1.0
        A[6 + i, k * sides + i] = -1.0
        b[6 + i] = 1.0
    _, residual = nnls(A, b)
    equilibrium = residual < tol
    # The quality uses six-sided pyramids: its 6-D hull costs half the eight-sided one's.
    return Certificate(bool(equilibrium), float(residual), epsilon_quality(points, normals_in, mu, centre, radius, 6))


def epsilon_quality(points: np.ndarray, normals_in: np.ndarray, mu: float, centre: np.ndarray, radius: float,
                    sides: int = 8) -> float:
    """Ferrari-Canny epsilon (L1 grasp: unit normal force per finger) with polyhedral cones."""
    W = np.vstack(_wrenches(np.asarray(points, float), np.asarray(normals_in, float), mu, centre, radius, sides))
    W = W / np.linalg.norm(W[:, :3], axis=1, keepdims=True) * 1.0  # unit force magnitude along each generator
    try:
        hull = ConvexHull(W)
    except QhullError:
        return 0.0  # the wrenches do not span the wrench space
    # Facet equations: normal . x + offset <= 0 inside; distance of origin = -offset.
    return float(max(0.0, np.min(-hull.equations[:, -1])))
