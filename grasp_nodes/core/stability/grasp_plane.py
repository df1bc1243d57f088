"""The grasp plane (report 2.1): natural orientation, effective friction, leeway, offset (layer: core).

Normals are outward unit normals of the contact faces, (3, 3), one row per finger
(left, right, thumb).  Plane normals ``a`` are unit vectors; the plane is
``a . x = offset``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry import cross3
from ..polyhedron import _plane_basis

RANK_TOL = 1e-6  # relative singular value below which N loses rank


def normal_rank(normals: np.ndarray, tol: float = RANK_TOL) -> int:
    """Rank of the normal matrix N (eq. 2.2)."""
    s = np.linalg.svd(np.asarray(normals, dtype=float), compute_uv=False)
    return int(np.sum(s > tol * s[0]))


def effective_friction(mu: float, normals: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Effective coefficient of friction of each contact edge in the plane with normal a.

    sqrt(mu^2 cos^2 theta - sin^2 theta), theta the angle of the face normal from
    the plane (fig. 2.5; eq. 2.1 rewritten); 0 where the plane cuts the face outside
    its friction cone.  Returns (3,).
    """
    s = np.abs(np.asarray(normals) @ a)
    c2 = np.clip(1.0 - s * s, 0.0, 1.0)
    return np.sqrt(np.clip(mu * mu * c2 - s * s, 0.0, None))


def natural_orientation(normals: np.ndarray) -> tuple[int, np.ndarray]:
    """(rank, plane normal) of the natural orientation (2.1.1).

    rank 1: any plane containing the common normal (one of the family);
    rank 2: the plane spanned by the two independent normals;
    rank 3: the plane with N a = 1 (eq. 2.3), equal angles to all three normals.
    """
    N = np.asarray(normals, dtype=float)
    rank = normal_rank(N)
    if rank == 1:
        u, _ = _plane_basis(N[0])
        return 1, u
    if rank == 2:
        pairs = [(0, 1), (0, 2), (1, 2)]
        crosses = [cross3(N[i], N[j]) for i, j in pairs]
        k = int(np.argmax([np.linalg.norm(c) for c in crosses]))
        return 2, crosses[k] / np.linalg.norm(crosses[k])
    a = np.linalg.solve(N, np.ones(3))
    return 3, a / np.linalg.norm(a)


def rotate_plane(a: np.ndarray, axis: np.ndarray, beta: float) -> np.ndarray:
    """Plane normal a turned by beta about an axis lying in the plane."""
    return a * math.cos(beta) + cross3(axis, a) * math.sin(beta)


@dataclass
class Leeway:
    """Leeway(alpha) (fig. 2.10): how far (rad) the plane turns about the in-plane axis
    at angle alpha before some effective friction reaches zero, capped at pi/2.

    alphas (A,) rad; values (A,) rad; e1, e2 (3,) the in-plane basis alpha is measured in.
    """

    alphas: np.ndarray
    values: np.ndarray
    e1: np.ndarray
    e2: np.ndarray

    def axis(self, alpha: float) -> np.ndarray:
        return math.cos(alpha) * self.e1 + math.sin(alpha) * self.e2

    @property
    def best(self) -> tuple[float, float]:
        """(alpha, leeway) of the axis with the largest leeway.

        Where a band of axes all reach the cap of 90 degrees, the middle of the band
        (circular mean of the doubled angles): for parallel faces that is the common
        normal itself, about which the family turns without tilting any normal.
        """
        top = self.values.max()
        band = self.alphas[self.values >= top - 1e-9]
        z = np.exp(2j * band).mean()
        alpha = (float(np.angle(z)) / 2) % math.pi if abs(z) > 1e-9 else float(band[0])
        return alpha, float(top)


_AXIS_ANGLES: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _axis_angles(n_alpha: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(alphas, cos alphas, sin alphas), each (n_alpha,), over [0, pi), made once per count."""
    if n_alpha not in _AXIS_ANGLES:
        alphas = np.linspace(0.0, math.pi, n_alpha, endpoint=False)
        _AXIS_ANGLES[n_alpha] = (alphas, np.cos(alphas), np.sin(alphas))
    return _AXIS_ANGLES[n_alpha]


def leeway(mu: float, normals: np.ndarray, a: np.ndarray, n_alpha: int = 180) -> Leeway:
    """Leeway of the plane with normal a at n_alpha axis angles in [0, pi), in closed form.

    Turning by beta about the in-plane axis u gives a(beta) = a cos beta + (u x a) sin beta,
    so n_i . a(beta) = p cos beta + q sin beta = R cos(beta - phi); the leeway is the
    smallest |beta| at which some |n_i . a(beta)| reaches sin(atan mu).  With theta = beta
    - phi, |cos theta| >= sin(atan mu) / R on the bands of half-width w = arccos(sin(atan
    mu) / R) about k pi; starting inside a gap (at beta = 0 every |n_i . a| is below the
    limit), the turn meets the next band at k pi - w, k the least with k pi - w > -phi.
    """
    e1, e2 = _plane_basis(a)
    alphas, cos_alpha, sin_alpha = _axis_angles(n_alpha)
    limit = mu / math.sqrt(1.0 + mu * mu)
    N = np.asarray(normals, dtype=float)
    p = N @ a  # (3,) the same at every axis
    # q = (u x a) . n_i for the axis u = cos alpha e1 + sin alpha e2, and e1 x e2 = a, so
    # u x a = sin alpha e1 - cos alpha e2: (A, 3) from the normals' two in-plane components
    q = np.outer(sin_alpha, N @ e1) - np.outer(cos_alpha, N @ e2)
    R = np.hypot(p, q)  # the same for either sign of the turn (q or -q)
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.arccos(np.clip(limit / R, -1, 1))
    phi_one = np.arctan2(q, np.broadcast_to(p, q.shape))
    phi = np.stack([phi_one, -phi_one])  # (2, A, 3): turning either way (atan2 is odd in its first argument)
    beta = (np.floor((w - phi) / math.pi) + 1) * math.pi - w + phi  # the next band's start
    beta = np.where((R >= limit) & (beta > 1e-12), beta, math.pi / 2)
    out = np.minimum(math.pi / 2, beta.min(axis=(0, 2)))
    out = np.where(np.any(np.abs(p) >= limit), 0.0, out)
    return Leeway(alphas, out, e1, e2)


def candidate_orientations(mu: float, normals: np.ndarray, per_family: int = 6) -> tuple[int, list[tuple[np.ndarray, str]], Leeway]:
    """Plane normals to try for a finger-to-face mapping (2.1.1), with their labels.

    The natural orientation first; where the leeway about some axis reaches 90
    degrees (parallel and nearly parallel faces) the family of planes about that
    axis, divided into ``per_family`` representatives; where it is smaller but
    useful, the natural plane turned half the leeway each way.
    """
    rank, a0 = natural_orientation(normals)
    lw = leeway(mu, normals, a0)
    alpha, best = lw.best
    out = [(a0, "natural")]
    axis = lw.axis(alpha)
    if best >= math.pi / 2 - 1e-9:
        for k in range(1, per_family):
            out.append((rotate_plane(a0, axis, k * math.pi / per_family), f"family {k}/{per_family}"))
    elif best >= math.radians(10):
        out.append((rotate_plane(a0, axis, best / 2), "leeway +1/2"))
        out.append((rotate_plane(a0, axis, -best / 2), "leeway -1/2"))
    return rank, out, lw
