"""The small numerical kernels the core writes itself instead of importing scipy for
them (a cold command would pay 0.4 s of imports), against scipy as the peer."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import ndimage
from scipy.optimize import nnls as scipy_nnls
from scipy.spatial import ConvexHull, QhullError

from grasp_nodes.core.cspace.puma_map import squared_distance_within
from grasp_nodes.core.lp import nnls
from grasp_nodes.core.stability.certificate import certify, epsilon_quality, hull_inradius


@pytest.mark.parametrize("seed", range(4))
def test_nnls_matches_scipy(seed):
    rng = np.random.default_rng(seed)
    for k in range(60):
        A = rng.normal(size=(9, 27))
        # Half the right-hand sides are reachable (residual 0), half are not.
        b = A @ (np.abs(rng.normal(size=27)) * (rng.random(27) < 0.3)) if k % 2 else rng.normal(size=9)
        x, residual = nnls(A, b)
        x_ref, residual_ref = scipy_nnls(A, b)
        assert np.all(x >= 0)
        assert residual == pytest.approx(residual_ref, abs=1e-9)
        assert np.linalg.norm(A @ x - b) == pytest.approx(residual, abs=1e-12)


def _qhull_inradius(W):
    try:
        return max(0.0, float(np.min(-ConvexHull(W).equations[:, -1])))
    except QhullError:
        return 0.0


def test_hull_inradius_matches_qhull():
    rng = np.random.default_rng(3)
    inside = 0
    for _ in range(40):
        W = rng.normal(size=(18, 6)) + rng.uniform(0.0, 1.2)  # the origin inside some, outside others
        ours = hull_inradius(W)
        assert ours == pytest.approx(_qhull_inradius(W), abs=1e-9)
        inside += ours > 0
    assert 5 < inside < 40
    assert hull_inradius(np.hstack([rng.normal(size=(18, 5)), np.zeros((18, 1))])) == 0.0  # flat: no interior


def test_grasp_quality_the_same_either_way():
    """Three contacts on a 4 cm cube (two opposite faces and the top): the epsilon of the
    facet enumeration equals qhull's, and the certificate works it out on first use."""
    points = np.array([[0.02, 0.0, 0.005], [-0.02, 0.0, 0.005], [0.0, 0.0, 0.02]])
    inward = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    cert = certify(points, inward, 0.5, np.zeros(3), 0.035)
    assert cert.equilibrium
    from grasp_nodes.core.stability import certificate

    W = np.vstack(certificate._wrenches(points, inward, 0.5, np.zeros(3), 0.035, 6))
    W = W / np.linalg.norm(W[:, :3], axis=1, keepdims=True)
    assert cert.epsilon == pytest.approx(_qhull_inradius(W), abs=1e-12)
    assert epsilon_quality(points, inward, 0.5, np.zeros(3), 0.035, 6) == pytest.approx(cert.epsilon, abs=1e-12)


@pytest.mark.parametrize("density", [0.0005, 0.01])
def test_windowed_distance_transform_matches_scipy(density):
    rng = np.random.default_rng(7)
    occupied = rng.random((40, 40, 40)) < density
    reach = 6
    ours = squared_distance_within(occupied, reach)
    exact = ndimage.distance_transform_edt(~occupied) ** 2
    within = exact <= reach ** 2
    assert within.any() and (~within).any()
    np.testing.assert_allclose(ours[within], exact[within], atol=1e-4)
    assert np.all(ours[~within] > reach ** 2)  # beyond the reach: above it, so no threshold up to it is met


def test_a_default_plan_imports_no_scipy(tmp_path):
    """`grasp plan` on the default scene (boxes) runs without importing scipy at all: its
    start-up is part of what a user waits for."""
    code = ("import sys; from grasp_nodes.cli import main; "
            f"rc = main(['plan', '--bag', {str(tmp_path / 'p.mcap')!r}]); "
            "print('SCIPY', any(m == 'scipy' or m.startswith('scipy.') for m in sys.modules)); sys.exit(rc)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "SCIPY False" in out.stdout


def test_opposition_margin_matches_a_search_over_the_sphere():
    """max over unit w of min_i n_i . w for normal triples, against a dense sampling of the
    sphere (independent of the closed form's candidate directions)."""
    from grasp_nodes.core.stability.synthesizer import opposition_margins

    rng = np.random.default_rng(12)
    N = rng.normal(size=(40, 3, 3))
    N[:20] += np.array([0.0, 0.0, 2.0])  # half of them bunched, half spread out
    N /= np.linalg.norm(N, axis=2, keepdims=True)
    W = rng.normal(size=(200_000, 3))
    W /= np.linalg.norm(W, axis=1, keepdims=True)
    sampled = np.array([(W @ n.T).min(axis=1).max() for n in N])
    ours = opposition_margins(N)
    assert np.all(ours >= sampled - 1e-9)  # no sample beats the optimum
    assert np.all(ours <= sampled + 0.01)  # and the samples come within their spacing of it
    assert ours.min() < 0.35 and ours.max() > 0.8  # (three vectors always share an open half-space)


def test_preferred_configurations_from_the_pairwise_cosines_alone():
    """6.2.1's preferred configurations (two opposing nearly parallel faces, or two nearly
    parallel faces opposing a third), told from the three pairwise cosines as the
    enumeration asks them, against the definition worked out on the normals themselves:
    the finger whose normal agrees least with the others' is negated, and every signed
    normal must lie within nearly_parallel_deg of their mean.  By hand: a box's opposite
    faces (and a pinch on one face against its opposite) are preferred; faces at 120
    degrees, or a face and one 40 degrees off opposite, are not."""
    from grasp_nodes.core.stability.synthesizer import SynthesisConfig, _preferred_sets_gram

    cfg = SynthesisConfig()
    limit = cfg.nearly_parallel_deg

    def by_definition(n: np.ndarray) -> bool:
        agree = [sum(float(n[i] @ n[j]) for j in range(3) if j != i) for i in range(3)]
        signs = np.ones(3)
        signs[int(np.argmin(agree))] = -1.0
        signed = n * signs[:, None]
        mean = signed.sum(axis=0) / np.linalg.norm(signed.sum(axis=0))
        return max(math.degrees(math.acos(min(1.0, float(s @ mean)))) for s in signed) <= limit

    def ours(n: np.ndarray) -> bool:
        return bool(_preferred_sets_gram(np.array([n[0] @ n[1]]), np.array([n[0] @ n[2]]), np.array([n[1] @ n[2]]),
                                         cfg)[0])

    x, y, z = np.eye(3)
    tilt = math.radians(40.0)
    assert ours(np.array([x, x, -x])) and ours(np.array([x, -x, -x])) and ours(np.array([z, -z, z]))
    angles = np.radians([0.0, 120.0, 240.0])
    assert not ours(np.stack([np.cos(angles), np.sin(angles), np.zeros(3)], axis=1))
    assert not ours(np.array([x, x, -(math.cos(tilt) * x + math.sin(tilt) * y)]))
    rng = np.random.default_rng(4)
    axis = rng.normal(size=(3000, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    sets = np.stack([axis, axis, -axis], axis=1) * rng.choice([-1.0, 1.0], size=(3000, 3, 1))
    sets += rng.normal(scale=0.12, size=sets.shape)  # about half within the limit
    sets /= np.linalg.norm(sets, axis=2, keepdims=True)
    expected = np.array([by_definition(n) for n in sets])
    got = np.array([ours(n) for n in sets])
    assert 0.2 < expected.mean() < 0.8
    assert np.array_equal(got, expected)


def test_opposition_margin_by_hand_for_coplanar_and_shared_normals():
    """Three coplanar normals 120 degrees apart sum to zero, so min_i n_i . w <= 0 for every
    w, and w normal to their plane gives 0: the margin is 0.  Two fingers on one face and
    one on a face at angle t: the margin is cos(t / 2) (the bisector).  From the pairwise
    cosines alone, as the enumeration asks it."""
    from grasp_nodes.core.stability.synthesizer import opposition_margins, opposition_margins_gram

    angles = np.radians([0.0, 120.0, 240.0])
    star = np.stack([np.cos(angles), np.sin(angles), np.zeros(3)], axis=1)[None]
    assert abs(opposition_margins(star)[0]) < 1e-7  # the square root of a determinant at rounding level
    t = np.radians([30.0, 100.0, 170.0])
    shared = opposition_margins_gram(np.ones(3), np.cos(t), np.cos(t))
    np.testing.assert_allclose(shared, np.cos(t / 2), atol=1e-12)


def test_a_triangle_on_the_grid_is_the_polygon_geos_snapping_gives():
    """A single-triangle patch is put on the grid without GEOS: its coordinates rounded as
    GEOS rounds them (Java's rounding, halves up, the sign of a zero kept) and its ring in
    the order GEOS's snapping leaves it, checked against shapely's set_precision on random
    coordinates (with exact halves of the grid and signed zeros among them) and triangles
    of either winding; a sliver thinner than two grid steps is left to GEOS (which may
    collapse it), and a fat one never is."""
    import shapely
    from shapely.geometry import Polygon

    from grasp_nodes.core.stability.exposure import GRID, _on_grid, _snapped_triangle, _valid

    rng = np.random.default_rng(11)
    x = np.concatenate([rng.normal(size=20000) * rng.choice([1e-8, 1e-5, 1e-2, 1.0], size=20000),
                        (rng.integers(-500, 500, size=5000) + 0.5) * GRID, [0.0, -0.0, 0.5 * GRID, -0.5 * GRID]])
    snapped = shapely.get_x(shapely.set_precision(shapely.points(x, np.zeros_like(x)), GRID))
    ours = _on_grid(x)
    assert np.array_equal(ours, snapped) and np.array_equal(np.signbit(ours), np.signbit(snapped))
    fat = slivers = 0
    for k in range(2000):
        P = rng.normal(size=(3, 2)) * rng.choice([1e-6, 1e-3, 3e-2]) + rng.normal(size=2) * 0.05
        if k % 5 == 0:  # nearly collinear: the third corner a little off the line of the others
            P[2] = P[0] + rng.uniform(-2, 3) * (P[1] - P[0]) + rng.normal(size=2) * 1e-7
        fast = _snapped_triangle(P)
        if fast is None:
            slivers += 1
            continue
        fat += 1
        reference = _valid(Polygon(P))
        assert np.array_equal(np.asarray(fast.exterior.coords), np.asarray(reference.exterior.coords))
    assert fat > 1500 and slivers > 100


def test_heights_along_a_normal_are_those_of_the_batched_product():
    """The exposure's heights of triangle corners along a unit vector, as one product over
    the rows, give the same bits as numpy's batched product of the (T, 3, 3) stack."""
    from grasp_nodes.core.stability.exposure import _along

    rng = np.random.default_rng(12)
    for size in (1, 7, 130, 1280, 4001):
        tris = rng.normal(size=(size, 3, 3)) * rng.uniform(1e-3, 1.0) + rng.normal(size=3)
        v = rng.normal(size=3)
        v /= np.linalg.norm(v)
        assert np.array_equal(_along(tris, v), tris @ v)
        assert np.array_equal(_along(tris - tris[0, 0], v), (tris - tris[0, 0]) @ v)


def _blas_threads(code: str, env: dict) -> int:
    """OpenBLAS's thread count in a fresh interpreter that runs ``code`` first, as the
    library numpy loaded reports it."""
    probe = code + """
import ctypes, glob, os, numpy
lib = ctypes.CDLL(glob.glob(os.path.join(os.path.dirname(numpy.__file__) + '.libs', 'libscipy_openblas64_*.so'))[0])
print(lib.scipy_openblas_get_num_threads64_())
"""
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env, timeout=60)
    assert out.returncode == 0, out.stderr
    return int(out.stdout.split()[-1])


def test_one_blas_thread_unless_the_user_sets_more():
    """Importing grasp_nodes first leaves OpenBLAS one thread (the planner's products are
    small; a second thread spins for CPU the other processes need); a user's own
    OPENBLAS_NUM_THREADS is kept, and so is numpy's default when numpy came first."""
    import os

    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    assert _blas_threads("import grasp_nodes", env) == 1
    assert _blas_threads("import grasp_nodes", env | {"OPENBLAS_NUM_THREADS": "2"}) == 2
    untouched = _blas_threads("import numpy, grasp_nodes", env)  # OpenBLAS's own default: a thread per core
    assert untouched == 1 if len(os.sched_getaffinity(0)) == 1 else untouched > 1
