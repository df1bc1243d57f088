"""Exact solution of tiny linear programs by vertex enumeration (layer: core; numpy only).

The contact-point problems of chapter 2 are LPs in three variables with a dozen or
two constraints.  A general LP solver spends most of its time in set-up at that
size; enumerating every triple of constraints, solving the 3x3 systems in one
batched call and keeping the best feasible vertex is exact (the optimum of a
bounded LP over a pointed polyhedron is attained at a vertex) and fast.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from .geometry import cross_rows

_TRIPLES: dict[int, np.ndarray] = {}


def _triples(m: int) -> np.ndarray:
    if m not in _TRIPLES:
        _TRIPLES[m] = np.array(list(combinations(range(m), 3)), dtype=int).reshape(-1, 3)
    return _TRIPLES[m]


def maximize_3d_batch(c: np.ndarray, A: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Solve L programs of the same size at once: A (L, m, 3), b (L, m).

    Returns values (L,) (-inf where infeasible) and maximisers (L, 3).
    """
    L, m, _ = A.shape
    T = _triples(m)
    r1, r2, r3 = A[:, T[:, 0]], A[:, T[:, 1]], A[:, T[:, 2]]  # (L, K, 3) rows of each 3x3 system
    b1, b2, b3 = b[:, T[:, 0]], b[:, T[:, 1]], b[:, T[:, 2]]
    # Cramer's rule through cross products: far cheaper than LAPACK per tiny system.
    c23, c31, c12 = cross_rows(r2, r3), cross_rows(r3, r1), cross_rows(r1, r2)
    det = np.einsum("lkj,lkj->lk", r1, c23)
    ok = np.abs(det) > 1e-12
    safe = np.where(ok, det, 1.0)
    Z = (b1[..., None] * c23 + b2[..., None] * c31 + b3[..., None] * c12) / safe[..., None]  # (L, K, 3)
    scale = 1.0 + np.abs(b).max(axis=1)  # (L,)
    # every vertex against every row at once, as a batched matrix product (a third faster
    # than the einsum it replaces; the rounding differs at 1e-16, far inside the tolerance)
    slack = Z @ A.transpose(0, 2, 1) - b[:, None, :]
    feasible = ok & np.all(slack <= tol * scale[:, None, None], axis=2)
    vals = np.where(feasible, Z @ c, -np.inf)  # (L, K)
    k = np.argmax(vals, axis=1)
    rows = np.arange(L)
    return vals[rows, k], Z[rows, k]


def nnls(A: np.ndarray, b: np.ndarray, max_iter: int | None = None) -> tuple[np.ndarray, float]:
    """Non-negative least squares, min |A x - b| over x >= 0: A (m, n), b (m,).

    Returns (x (n,), residual norm).  Lawson and Hanson's active-set method (Solving Least
    Squares Problems, 1974, ch. 23), which terminates in finitely many steps; written
    here because the equilibrium certificate solves one of these of size 9 x 27 per
    candidate, and importing scipy.optimize for it costs 0.15 s of every cold command.
    """
    A, b = np.asarray(A, dtype=float), np.asarray(b, dtype=float)
    m, n = A.shape
    x = np.zeros(n)
    passive = np.zeros(n, dtype=bool)
    tol = 10 * np.finfo(float).eps * max(m, n) * max(1.0, float(np.abs(A).sum(axis=0).max()))
    w = A.T @ b
    for _ in range(max_iter or 3 * n):
        free = ~passive
        if not free.any() or w[free].max() <= tol:
            break
        passive[int(np.argmax(np.where(free, w, -np.inf)))] = True
        while True:
            s = np.zeros(n)
            s[passive] = np.linalg.lstsq(A[:, passive], b, rcond=None)[0]
            if s[passive].min() > tol:
                x = s
                break
            # Step from x toward s as far as x stays non-negative, and drop what reaches 0.
            shrink = passive & (s <= tol)
            alpha = float(np.min(x[shrink] / np.maximum(x[shrink] - s[shrink], 1e-300)))
            x = x + alpha * (s - x)
            passive &= x > tol
            x[~passive] = 0.0
            if not passive.any():
                break
        w = A.T @ (b - A @ x)
    return x, float(np.linalg.norm(A @ x - b))
