"""Wavefront and seeded search (report 5.3) on random grids, against each other and scipy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from grasp_nodes.core.cspace.search import SeedGraph, local_control, repulsion, seeded_search, wavefront


def _valid(path, free):
    assert all(free[c] for c in path)
    for a, b in zip(path[:-1], path[1:]):
        assert sum(abs(x - y) for x, y in zip(a, b)) == 1  # face neighbours


def _random_grid(rng, shape, density):
    free = rng.uniform(size=shape) > density
    cells = np.argwhere(free)
    s, g = (tuple(int(v) for v in cells[k]) for k in rng.choice(len(cells), 2, replace=False))
    return free, s, g


@pytest.mark.parametrize("shape,density", [((64, 64), 0.3), ((64, 64), 0.45), ((24, 16, 16), 0.35), ((24, 16, 16), 0.5)])
def test_paths_exist_exactly_when_connected(shape, density):
    rng = np.random.default_rng(hash(shape) % 2**32 + int(density * 100))
    for _ in range(25):
        free, s, g = _random_grid(rng, shape, density)
        # Independent truth: connected components with face connectivity.
        comp, _ = ndimage.label(free, structure=ndimage.generate_binary_structure(len(shape), 1))
        connected = comp[s] == comp[g]
        wf = wavefront(free, s, g)
        sd = seeded_search(free, s, g, spacing=5 if len(shape) == 3 else 10, radius=4 if len(shape) == 3 else 8)
        assert (wf.path is not None) == connected
        assert (sd.path is not None) == connected  # the seeded search finds a path whenever the wavefront does
        if connected:
            _valid(wf.path, free)
            _valid(sd.path, free)
            assert wf.path[0] == s and wf.path[-1] == g and sd.path[0] == s and sd.path[-1] == g
            # The wavefront's path is a shortest one: its length is the distance.
            assert len(wf.path) - 1 == wf.distance[g]


@pytest.mark.parametrize("shape,density", [((64, 64), 0.4), ((24, 16, 16), 0.45)])
def test_one_seed_graph_answers_many_queries_exactly_when_connected(shape, density):
    """The seed graph grown once per free space (the planner's multi-query form) against
    scipy's connected components, for 40 start/goal pairs on each of 5 grids."""
    rng = np.random.default_rng(7 + len(shape))
    spacing, radius = (5, 4) if len(shape) == 3 else (10, 8)
    for _ in range(5):
        free = rng.uniform(size=shape) > density
        comp, _ = ndimage.label(free, structure=ndimage.generate_binary_structure(len(shape), 1))
        graph = SeedGraph(free, spacing, radius)
        cells = np.argwhere(free)
        for _ in range(40):
            s, g = (tuple(int(v) for v in cells[k]) for k in rng.choice(len(cells), 2, replace=False))
            path, _, _ = graph.path(s, g)
            assert (path is not None) == (comp[s] == comp[g])
            if path is not None:
                _valid(path, free)
                assert path[0] == s and path[-1] == g
                assert len(set(path)) == len(path)  # no cell visited twice


def test_local_control_between_seeds_stays_free_in_three_dimensions():
    """The repulsion-field local control of 5.3 on 3-D grids: every cell it visits is free,
    it runs from start to goal, and in open space it moves straight (fewer cells than the
    face-by-face grid path)."""
    rng = np.random.default_rng(11)
    open_grid = np.ones((40, 20, 20), dtype=bool)
    cells, seeds, _ = SeedGraph(open_grid, 5, 4).path((1, 1, 1), (38, 18, 18))
    straight = local_control(open_grid, seeds, cells)
    assert straight[0] == (1, 1, 1) and straight[-1] == (38, 18, 18) and len(straight) < len(cells)
    for _ in range(10):
        free = rng.uniform(size=(24, 16, 16)) > 0.3
        comp, _ = ndimage.label(free, structure=ndimage.generate_binary_structure(3, 1))
        graph = SeedGraph(free, 5, 4)
        pts = np.argwhere(free)
        s, g = (tuple(int(v) for v in pts[k]) for k in rng.choice(len(pts), 2, replace=False))
        cells, seeds, _ = graph.path(s, g)
        if cells is None:
            continue
        out = local_control(free, seeds, cells)
        assert out[0] == s and out[-1] == g and all(free[c] for c in out)


def test_wavefront_distance_matches_hand_count():
    free = np.ones((5, 5), dtype=bool)
    free[1:4, 2] = False  # a wall in the middle column
    wf = wavefront(free, (2, 0), (2, 4))
    assert wf.distance[2, 4] == 8  # around the wall: up 2, across 4, down 2
    assert len(wf.path) == 9


def test_seeded_search_takes_fewer_parallel_steps_on_a_long_path():
    free = np.ones((200, 40), dtype=bool)
    # Start and goal on the seed lattice, so the growth to radius 8 connects them.
    wf = wavefront(free, (0, 0), (190, 30))
    sd = seeded_search(free, (0, 0), (190, 30), spacing=10, radius=8)
    assert sd.path is not None and not sd.grown_fully
    assert wf.steps / sd.steps > 4  # the report: almost a factor r (10) for long paths


def test_repulsion_field_two_steps():
    free = np.ones((7, 7), dtype=bool)
    free[3, 3] = False
    f = repulsion(free)
    assert f[3, 3] == 1 and f[3, 4] == 0.5 and f[3, 5] == 0.25 and f[3, 6] == 0 and f[4, 4] == 0.25
