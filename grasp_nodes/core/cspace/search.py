"""Searching a tessellated configuration space (report 5.3) (layer: core; numpy only).

Grids are boolean arrays of any dimension, True where free; neighbours share a
face (4-connected in 2-D, 6-connected in 3-D).  Each expansion step below is one
"parallel step" of the report's Connection Machine: every frontier cell at once,
done here as whole-array numpy operations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

UNSEEN = -1


def _neighbours(shape: tuple[int, ...]):
    """Offsets of the face neighbours, (2n, n)."""
    n = len(shape)
    out = []
    for axis in range(n):
        for s in (-1, 1):
            d = [0] * n
            d[axis] = s
            out.append(tuple(d))
    return out


def _shift(a: np.ndarray, d: tuple[int, ...], fill):
    """b[x] = a[x - d] (cells shifted by d), with ``fill`` where it comes from outside."""
    b = np.full_like(a, fill)
    src, dst = [], []
    for k in d:
        if k > 0:
            src.append(slice(0, -k))
            dst.append(slice(k, None))
        elif k < 0:
            src.append(slice(-k, None))
            dst.append(slice(0, k))
        else:
            src.append(slice(None))
            dst.append(slice(None))
    b[tuple(dst)] = a[tuple(src)]
    return b


@dataclass
class WavefrontResult:
    distance: np.ndarray  # steps from the start, UNSEEN where unreached
    path: list[tuple[int, ...]] | None
    steps: int  # parallel expansion steps taken


def wavefront(free: np.ndarray, start: tuple[int, ...], goal: tuple[int, ...]) -> WavefrontResult:
    """Count distances outwards from the start until the goal is reached, then trace the
    path back from the goal down the distances (fig. 5.3)."""
    dist = np.full(free.shape, UNSEEN, dtype=np.int64)
    if not free[start] or not free[goal]:
        return WavefrontResult(dist, None, 0)
    dist[start] = 0
    frontier = np.zeros(free.shape, dtype=bool)
    frontier[start] = True
    offsets = _neighbours(free.shape)
    step = 0
    while frontier.any() and dist[goal] == UNSEEN:
        step += 1
        grown = np.zeros_like(frontier)
        for d in offsets:
            grown |= _shift(frontier, d, False)
        frontier = grown & free & (dist == UNSEEN)
        dist[frontier] = step
    if dist[goal] == UNSEEN:
        return WavefrontResult(dist, None, step)
    return WavefrontResult(dist, _descend(dist, goal, offsets)[::-1], step)


def _descend(dist: np.ndarray, cell: tuple[int, ...], offsets) -> list[tuple[int, ...]]:
    """From ``cell`` down the distance field to its 0, cell by cell."""
    path = [cell]
    while dist[cell] > 0:
        for d in offsets:
            nxt = tuple(c + k for c, k in zip(cell, d))
            if all(0 <= c < s for c, s in zip(nxt, dist.shape)) and dist[nxt] == dist[cell] - 1:
                cell = nxt
                break
        path.append(cell)
    return path


@dataclass
class SeededResult:
    labels: np.ndarray  # seed index owning each cell, UNSEEN where no growth reached
    seeds: list[tuple[int, ...]]
    edges: dict[tuple[int, int], tuple[tuple[int, ...], tuple[int, ...]]]  # seed pair -> meeting cells
    seed_path: list[int] | None  # seeds from the start's to the goal's
    path: list[tuple[int, ...]] | None  # the complete path at the fine resolution
    steps: int  # parallel steps: growth plus the search over the seed graph
    grown_fully: bool  # growth had to run past the radius threshold to connect


class _Growth:
    """Cells grown from seeds all at once (5.3): which seed owns each cell, at what
    distance, and one meeting pair of cells for every two seeds whose growths touch."""

    def __init__(self, free: np.ndarray, seeds: list[tuple[int, ...]]):
        self.free, self.seeds = free, seeds
        self.labels = np.full(free.shape, UNSEEN, dtype=np.int64)
        self.dist = np.full(free.shape, UNSEEN, dtype=np.int64)
        for k, s in enumerate(seeds):
            self.labels[s], self.dist[s] = k, 0
        self.offsets = _neighbours(free.shape)
        self.edges: dict[tuple[int, int], tuple[tuple[int, ...], tuple[int, ...]]] = {}
        self.steps = 0

    def grow(self, limit: int | None) -> None:
        """Grow every seed's region one cell a parallel step, to distance ``limit`` (None: until nothing is left)."""
        labels, dist, shape = self.labels, self.dist, self.free.shape
        frontier = dist == dist.max()
        while True:
            level = int(dist.max())
            if limit is not None and level >= limit:
                return
            new_labels = np.full(shape, UNSEEN, dtype=np.int64)
            for d in self.offsets:
                moved = _shift(np.where(frontier, labels, UNSEEN), d, UNSEEN)
                take = (moved != UNSEEN) & (new_labels == UNSEEN)
                new_labels[take] = moved[take]
            fresh = (new_labels != UNSEEN) & self.free & (labels == UNSEEN)
            if not fresh.any():
                return
            labels[fresh] = new_labels[fresh]
            dist[fresh] = level + 1
            frontier = fresh
            self.steps += 1

    def connect(self) -> None:
        """Every pair of neighbouring cells owned by different seeds joins those seeds; keep one
        meeting pair per seed pair (found with array operations, not a loop over cells)."""
        labels, n = self.labels, len(self.seeds)
        for d in self.offsets:
            other = _shift(labels, d, UNSEEN)
            meet = (labels != UNSEEN) & (other != UNSEEN) & (labels != other)
            if not meet.any():
                continue
            cells = np.argwhere(meet)
            a = labels[meet]
            b = other[meet]
            lo, hi = np.minimum(a, b), np.maximum(a, b)
            keys, first = np.unique(lo * n + hi, return_index=True)
            for key, k in zip(keys.tolist(), first.tolist()):
                pair = (key // n, key % n)
                if pair in self.edges:
                    continue
                cell = tuple(int(v) for v in cells[k])
                src = tuple(c - o for c, o in zip(cell, d))
                self.edges[pair] = (cell, src) if int(a[k]) == pair[0] else (src, cell)

    def recover(self, seed_path: list[int]) -> list[tuple[int, ...]]:
        """The complete fine path along a path of seeds."""
        if len(seed_path) == 1:
            return [self.seeds[seed_path[0]]]
        return _recover(seed_path, self.edges, self.labels, self.dist, self.offsets)


def _grid_seeds(free: np.ndarray, spacing: int) -> list[tuple[int, ...]]:
    """Free cells every ``spacing`` cells along each axis."""
    grid = np.stack(np.meshgrid(*[np.arange(0, s, spacing) for s in free.shape], indexing="ij"), -1)
    return [tuple(int(v) for v in c) for c in grid.reshape(-1, free.ndim) if free[tuple(c)]]


def seeded_search(free: np.ndarray, start: tuple[int, ...], goal: tuple[int, ...], spacing: int = 10,
                  radius: int = 8) -> SeededResult:
    """The seeded search of 5.3: seeds every ``spacing`` cells (and at start and goal), grown
    from all seeds at once to ``radius``; a connection wherever two growths meet; the graph
    of seeds searched for a path; the complete path recovered from the growth's distances.

    If the growth stopped at ``radius`` leaves start and goal unconnected, it resumes until
    every reachable cell belongs to a seed, so a path is found exactly when one exists.
    """
    if not free[start] or not free[goal]:
        return SeededResult(np.full(free.shape, UNSEEN, dtype=np.int64), [], {}, None, None, 0, False)
    seeds = _grid_seeds(free, spacing)
    for special in (start, goal):
        if special not in seeds:
            seeds.append(special)
    g = _Growth(free, seeds)
    s_idx, g_idx = seeds.index(start), seeds.index(goal)
    grown_fully = False
    for limit in (radius, None):
        g.grow(limit)
        g.connect()
        seed_path = _graph_path(len(seeds), g.edges, s_idx, g_idx)
        if seed_path is not None:
            break
        grown_fully = True
    else:
        return SeededResult(g.labels, seeds, g.edges, None, None, g.steps, grown_fully)
    steps = g.steps + len(seed_path)  # the search over the seed graph, one step per hop
    return SeededResult(g.labels, seeds, g.edges, seed_path, g.recover(seed_path), steps, grown_fully)


class SeedGraph:
    """The seeded search split as a multi-query planner splits it: seeds every ``spacing``
    cells grown once per free space (to ``radius``, then on until every cell reachable from
    a seed is owned, so the graph's connectivity is the free space's), and each query
    only walks from its start down to the owning seed, over the seed graph, and up to
    its goal.  ``build_steps`` counts the growth's parallel steps."""

    def __init__(self, free: np.ndarray, spacing: int = 10, radius: int = 8):
        self.free = free
        self._g = _Growth(free, _grid_seeds(free, spacing))
        self._g.grow(radius)
        self._g.connect()
        self._g.grow(None)
        self._g.connect()
        self.build_steps = self._g.steps
        n = len(self._g.seeds)
        self._adj: dict[int, list[int]] = {k: [] for k in range(n)}
        for a, b in self._g.edges:
            self._adj[a].append(b)
            self._adj[b].append(a)

    def path(self, start: tuple[int, ...], goal: tuple[int, ...]) -> tuple[list[tuple[int, ...]] | None,
                                                                             list[tuple[int, ...]], int]:
        """(cells from start to goal or None, the seeds passed with start and goal at the
        ends, hops over the seed graph).  Falls back to a single-query :func:`seeded_search`
        when start or goal lies in a pocket of free space that holds no seed."""
        g = self._g
        if not self.free[start] or not self.free[goal]:
            return None, [], 0
        a, b = int(g.labels[start]), int(g.labels[goal])
        if a == UNSEEN or b == UNSEEN:
            found = seeded_search(self.free, start, goal)
            seeds = [found.seeds[k] for k in found.seed_path] if found.seed_path is not None else []
            return found.path, seeds, found.steps
        seed_path = _graph_path(len(g.seeds), g.edges, a, b, self._adj)
        if seed_path is None:
            return None, [], 0
        cells = _to_seed(start, g.labels, g.dist, g.offsets) + g.recover(seed_path)[1:] + \
            _to_seed(goal, g.labels, g.dist, g.offsets)[::-1][1:]
        seeds = [start] + [g.seeds[k] for k in seed_path] + [goal]
        return _without_loops(cells), [c for k, c in enumerate(seeds) if k == 0 or c != seeds[k - 1]], len(seed_path)


def _without_loops(cells: list[tuple[int, ...]]) -> list[tuple[int, ...]]:
    """The path with every revisit cut out (the walk down to a seed and back up again)."""
    out: list[tuple[int, ...]] = []
    where: dict[tuple[int, ...], int] = {}
    for c in cells:
        if c in where:
            k = where[c]
            for gone in out[k + 1:]:
                del where[gone]
            del out[k + 1:]
            continue
        where[c] = len(out)
        out.append(c)
    return out


def _graph_path(n: int, edges, start: int, goal: int, adj: dict[int, list[int]] | None = None) -> list[int] | None:
    """Breadth-first search over the seed graph."""
    if adj is None:
        adj = {k: [] for k in range(n)}
        for a, b in edges:
            adj[a].append(b)
            adj[b].append(a)
    prev = {start: start}
    queue = [start]
    for node in queue:
        if node == goal:
            break
        for nb in sorted(adj[node]):
            if nb not in prev:
                prev[nb] = node
                queue.append(nb)
    if goal not in prev:
        return None
    path = [goal]
    while path[-1] != start:
        path.append(prev[path[-1]])
    return path[::-1]


def _to_seed(cell, labels, dist, offsets) -> list[tuple[int, ...]]:
    """From a cell down its own seed's growth distances to the seed."""
    path = [cell]
    lab = labels[cell]
    while dist[cell] > 0:
        for d in offsets:
            nxt = tuple(c + k for c, k in zip(cell, d))
            if all(0 <= c < s for c, s in zip(nxt, dist.shape)) and labels[nxt] == lab and dist[nxt] == dist[cell] - 1:
                cell = nxt
                break
        path.append(cell)
    return path


def _recover(seed_path, edges, labels, dist, offsets) -> list[tuple[int, ...]]:
    """The complete fine path: through each connection's meeting cells, back to the seeds."""
    cells: list[tuple[int, ...]] = []
    for a, b in zip(seed_path[:-1], seed_path[1:]):
        ca, cb = edges[(min(a, b), max(a, b))]
        if a > b:
            ca, cb = cb, ca
        leg = _to_seed(ca, labels, dist, offsets)[::-1] + _to_seed(cb, labels, dist, offsets)
        cells.extend(leg if not cells else leg[1:])
    return cells


def repulsion_gradient(free: np.ndarray) -> list[np.ndarray]:
    """The gradient of :func:`repulsion` two steps deep, one array per grid axis."""
    field = repulsion(free, 2)
    return np.gradient(field) if free.ndim > 1 else [np.gradient(field)]


def local_control(free: np.ndarray, seeds: list[tuple[int, ...]], fine: list[tuple[int, ...]], per_hop: int = 40,
                  push: float = 1.5, grads: list[np.ndarray] | None = None) -> list[tuple[int, ...]]:
    """Straight moves from seed to seed with local control (5.3): a repulsion field two
    steps deep (:func:`repulsion`) pushes the motion off occupied cells, less and less
    towards the next seed (twice as many steps as the hop's longest axis, at most
    ``per_hop``); a hop that still meets an occupied cell follows the complete path ``fine``
    (which passes through every seed) instead.  Any grid dimension; returns
    the cells visited, without repeats in a row.  ``grads``: :func:`repulsion_gradient` of
    ``free``, if computed already."""
    grads = repulsion_gradient(free) if grads is None else grads
    hi = [n - 1 for n in free.shape]
    where = {c: k for k, c in enumerate(fine)}

    def cell_at(p):  # plain floats: a handful of dimensions, hundreds of steps
        return tuple(min(max(int(round(x)), 0), h) for x, h in zip(p, hi))

    out: list[tuple[int, ...]] = [seeds[0]]
    for a, b in zip(seeds[:-1], seeds[1:]):
        steps = max(per_hop // 4, min(per_hop, 2 * max(abs(x - y) for x, y in zip(a, b))))
        pos, hop = [float(x) for x in a], []
        for k in range(1, steps + 1):
            t = k / steps
            c = cell_at(pos)
            pos = [x + (y - x) * t - push * float(gr[c]) * (1 - t) for x, y, gr in zip(a, b, grads)]
            hop.append(cell_at(pos))
        if not all(free[c] for c in hop):
            if not (a in where and b in where and where[a] <= where[b]):
                return list(fine)  # no piece of the complete path to fall back on: all of it
            hop = fine[where[a] + 1:where[b] + 1]
        out.extend(c for c in hop if c != out[-1])
    return out


def repulsion(free: np.ndarray, steps: int = 2) -> np.ndarray:
    """A potential field from occupied cells, propagated ``steps`` cells outwards (5.3):
    1 on occupied cells, halving with each step of propagation, 0 beyond."""
    field = (~free).astype(float)
    level = ~free
    for k in range(1, steps + 1):
        grown = level.copy()
        for d in _neighbours(free.shape):
            grown |= _shift(level, d, False)
        ring = grown & ~level
        field[ring] = 0.5 ** k
        level = grown
    return field
