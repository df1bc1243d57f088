"""The two-link example of fig. 5.4: the map's two methods agree, the map is conservative
(checked by exact segment-box distances), and the path found is free."""

from __future__ import annotations

import math

import numpy as np
from conftest import grasp_cmd

from grasp_nodes.core.cspace.planar_demo import TwoLinkWorld, free_by_method_1, free_by_method_2, run_demo


def _segment_box_distance(p, q, box, samples=200):
    """Distance from a segment to an axis-aligned box, by dense sampling of the segment."""
    x0, y0, x1, y1 = box
    t = np.linspace(0, 1, samples)[:, None]
    P = p + t * (q - p)
    dx = np.maximum(np.maximum(x0 - P[:, 0], 0), P[:, 0] - x1)
    dy = np.maximum(np.maximum(y0 - P[:, 1], 0), P[:, 1] - y1)
    return float(np.hypot(dx, dy).min())


def test_methods_agree_and_the_map_is_conservative():
    w = TwoLinkWorld()
    occ = w.occupancy()
    indptr, indices = w.build_map()
    f1 = free_by_method_1(indptr, indices, occ)
    f2 = free_by_method_2(indptr, indices, occ)
    assert np.array_equal(f1, f2)
    free = f1.reshape(w.n, w.n)
    assert 0.5 < free.mean() < 1.0
    rng = np.random.default_rng(3)
    cells = np.argwhere(free)
    checked = 0
    for c in cells[rng.choice(len(cells), 3000)]:
        q = w.joint_centre(c) + rng.uniform(-0.5, 0.5, 2) * w.joint_cell  # anywhere inside the cell
        elbow = np.array([w.l1 * math.cos(q[0]), w.l1 * math.sin(q[0])])
        tip = elbow + w.l2 * np.array([math.cos(q[0] + q[1]), math.sin(q[0] + q[1])])
        for box in w.obstacles:
            assert _segment_box_distance(np.zeros(2), elbow, box) > w.link_radius
            assert _segment_box_distance(elbow, tip, box) > w.link_radius
        checked += 1
    assert checked == 3000


def test_demo_path_goes_around_the_block():
    r = run_demo()
    assert r.seeded.path is not None and r.seeded.path[0] == r.start and r.seeded.path[-1] == r.goal
    assert all(r.free[c] for c in r.seeded.path) and all(r.free[c] for c in r.executed)
    assert r.executed[-1] == r.goal
    assert r.seeded.steps < r.wavefront_steps  # the seeded search needs fewer parallel steps


def test_cli_cspace_demo(tmp_path):
    png = tmp_path / "d.png"
    result = grasp_cmd("cspace-demo", "--png", str(png))
    assert result.returncode == 0, result.stderr
    assert "seeded" in result.stdout and png.stat().st_size > 10000
