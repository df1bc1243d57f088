"""The global arm path (report chapter 5): grid search, then a 15-joint path verified by the
exact collision checker (layer: core).

Joints 1-3 follow the configuration-space path; joints 4-6 and the fingers are
interpolated (the payload model leaves them free).  The conservative grid may
mark the cells of the exact start and goal blocked although those configurations
are free (the goal, the approach start, lies a few centimetres from the target):
the grid path then runs between the nearest free cells, and the pieces to and from
the exact configurations are joined and verified with the exact checker, as is
every piece of the path at a resolution of at most 1 cm of any link's motion.
"""

from __future__ import annotations

import itertools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..collision import CollisionChecker
from ..errors import PathError
from ..params import param
from ..robot import RobotModel
from ..world import Scene
from .puma_map import CSpaceMap
from .search import SeedGraph, local_control, repulsion_gradient, wavefront


@dataclass
class PathConfig:
    seed_spacing: int = param(10, "seeds every r cells (read at configure: a change needs a restart)", 1, 64,
                              read_only=True)
    growth_radius: int = param(8, "growth threshold g (read at configure: a change needs a restart)", 1, 64,
                               read_only=True)
    resolution: float = 0.01  # m of link motion between exact checks
    shortcut_tries: int = 60


@dataclass
class ArmPath:
    """``q`` (N, 15) rad from start to goal; the grid cells it followed; timings (s)."""

    q: np.ndarray
    cells: list[tuple[int, ...]]
    free_fraction: float
    seeded_steps: int
    wavefront_steps: int | None
    timings: dict[str, float] = field(default_factory=dict)


def densify(waypoints: np.ndarray, resolution: float, reach: np.ndarray) -> np.ndarray:
    """Waypoints (K, 15) with straight joint-space pieces cut so no point moves more than
    ``resolution`` (m), by the robot's ``joint_reach`` (15,) m."""
    out = [waypoints[0]]
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        n = max(1, int(math.ceil(float(np.abs(b - a) @ reach) / resolution)))
        t = np.linspace(0, 1, n + 1)[1:, None]
        out.extend(a + t * (b - a))
    return np.array(out)


# Pieces are sampled every LEVELS[0] resolutions of motion, then, where the clearance the
# certificate proves at two neighbouring samples leaves the motion between them uncovered,
# every LEVELS[1], and so on down to the resolution itself.
LEVELS = (10, 3, 1)


def _open_gaps(m: np.ndarray, t: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Of consecutive points (piece m, position t, proof reach r) along pieces, the gaps the
    two proofs leave open, as rows (m, ta, tb, ra, rb) (G, 5)."""
    same = m[:-1] == m[1:]
    open_ = same & (r[:-1] + r[1:] <= t[1:] - t[:-1])
    k = np.nonzero(open_)[0]
    return np.column_stack([m[k], t[k], t[k + 1], r[k], r[k + 1]])


def _spread(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For groups of counts[g] items: each item's group (N,) and its index within it (N,)."""
    group = np.repeat(np.arange(len(counts)), counts)
    first = np.cumsum(counts) - counts
    return group, np.arange(len(group)) - first[group]


class _PieceCheck:
    """The exact check of straight joint-space pieces A[m] to B[m] (M, 15), level by level.

    The certificate's proved clearance to the objects at a sample frees every
    configuration whose motion from it stays under that clearance (objects stand still);
    a self-collision pair's clearance bounds the motion of the joints between its two
    links.  A sample left unproved goes to FCL, and a collision ends its piece.  Between
    samples whose proofs do not cover each other the piece is sampled more finely, down to
    ``resolution``, where every sample is checked: never coarser than the resolution,
    continuous wherever the clearance proves it."""

    def __init__(self, checker: CollisionChecker, A: np.ndarray, B: np.ndarray, resolution: float):
        self.checker, self.A, self.B, self.resolution = checker, A, B, resolution
        dQ, reach_of_joint = np.abs(B - A), checker.robot.joint_reach
        self.L = dQ @ reach_of_joint  # (M,) bound on any point's motion over each piece
        self.pair_rate = dQ @ (checker.self_pair_joints * reach_of_joint).T  # (M, K) each pair's relative motion
        self.alive = np.ones(len(A), dtype=bool)
        self.gaps = np.zeros((0, 5))  # open gaps, rows (m, ta, tb, ra, rb)

    def _check(self, m: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Certificate (then FCL) at the points t (N,) of pieces m (N,); returns how far along
        its piece (a fraction of it) each point's proof reaches, and ends pieces that collide."""
        Q = self.A[m] + t[:, None] * (self.B[m] - self.A[m])
        T_all = self.checker.robot.fk_batch(Q)
        clear_obj, clear_self = self.checker.certified_clearance(Q, T_all=T_all)
        with np.errstate(divide="ignore", invalid="ignore"):
            reach_obj = np.where(clear_obj > 0, clear_obj / self.L[m], 0.0)
            reach_self = np.where(clear_self > 0, clear_self / self.pair_rate[m], 0.0)
        unproved = (clear_obj <= 0) | (clear_self.min(axis=1, initial=np.inf) <= 0)
        if unproved.any():
            self.alive &= ~self.checker.groups_hit(T_all[unproved], m[unproved], len(self.A))
        return np.minimum(reach_obj, reach_self.min(axis=1, initial=np.inf))

    def coarse(self) -> None:
        """The first level, for every piece at once."""
        n = np.maximum(1, np.ceil(self.L / (LEVELS[0] * self.resolution))).astype(int)
        m, k = _spread(n + 1)
        t = k / n[m]
        gaps = _open_gaps(m, t, self._check(m, t))
        self.gaps = gaps[self.alive[gaps[:, 0].astype(int)]]

    def finer(self, pieces) -> None:
        """The other levels for ``pieces`` (indices), all of them in each batch."""
        chosen = np.zeros(len(self.A), dtype=bool)
        chosen[list(pieces)] = True
        mine = chosen[self.gaps[:, 0].astype(int)]
        segs, self.gaps = self.gaps[mine], self.gaps[~mine]
        for level in LEVELS[1:]:
            segs = segs[self.alive[segs[:, 0].astype(int)]]
            if len(segs) == 0:
                return
            m, ta, tb, ra, rb = segs.T
            m = m.astype(int)
            f = np.maximum(1, np.ceil((tb - ta) * self.L[m] / (level * self.resolution))).astype(int)
            # Each gap's points: its two ends (proofs known) and f - 1 new ones between them.
            seg, k = _spread(f + 1)
            t = ta[seg] + (tb - ta)[seg] * k / f[seg]
            inner = (k > 0) & (k < f[seg])
            r = np.where(k == 0, ra[seg], rb[seg])
            if inner.any():
                r[inner] = self._check(m[seg][inner], t[inner])
            if level == LEVELS[-1]:
                return
            # Gaps of one segment only (no pair across two segments of the same piece).
            gaps = _open_gaps(seg, t, r)
            gaps[:, 0] = m[gaps[:, 0].astype(int)]
            segs = gaps


def pieces_free(checker: CollisionChecker, A: np.ndarray, B: np.ndarray, resolution: float) -> np.ndarray:
    """Exact check of the straight joint-space pieces A[m] to B[m] (M, 15); returns (M,) bool
    free (see :class:`_PieceCheck`)."""
    check = _PieceCheck(checker, np.atleast_2d(A), np.atleast_2d(B), resolution)
    check.coarse()
    check.finer(range(len(check.A)))
    return check.alive


def first_free_pieces(checker: CollisionChecker, A: np.ndarray, B: np.ndarray, groups: list[int],
                      resolution: float) -> dict[int, int | None]:
    """For each group, the index of its first piece (in the order given) from A[m] to B[m]
    (M, 15) that is free, or None: the coarse level for all at once, then the finer levels
    for one candidate of every group at a time."""
    check = _PieceCheck(checker, np.atleast_2d(A), np.atleast_2d(B), resolution)
    check.coarse()
    pending: dict[int, list[int]] = {}
    for m, g in enumerate(groups):
        pending.setdefault(g, []).append(m)
    found: dict[int, int | None] = {}
    while pending:
        pick = {}
        for g, ms in list(pending.items()):
            ms[:] = [m for m in ms if check.alive[m]]
            if ms:
                pick[g] = ms.pop(0)
            else:
                found[g] = None
                del pending[g]
        check.finer(list(pick.values()))
        for g, m in pick.items():
            if check.alive[m]:
                found[g] = m
                del pending[g]
    return found


def first_free_piece(checker: CollisionChecker, a: np.ndarray, ends: np.ndarray, resolution: float) -> int | None:
    """Index of the first of the pieces a (15,) to ends[m] (M, 15) that is free, or None."""
    return first_free_pieces(checker, np.repeat(a[None], len(ends), axis=0), ends, [0] * len(ends), resolution)[0]


def piece_is_free(checker: CollisionChecker, a: np.ndarray, b: np.ndarray, resolution: float) -> bool:
    """Exact check of the straight joint-space piece from a to b (15,) (see :func:`pieces_free`)."""
    return bool(pieces_free(checker, a[None], b[None], resolution)[0])


def _join_directly(free: np.ndarray, cmap: CSpaceMap, checker: CollisionChecker, qs: list[np.ndarray],
                   resolution: float, window: int = 3, tries: int = 4) -> list[list[tuple[int, ...]] | None]:
    """The first local control to try, for each configuration q of ``qs`` (15,): a straight
    piece from q to one of the nearest free cells' centres (within ``window`` cells, nearest
    by motion first, ``tries`` of them; all configurations checked together).  Returns, per
    q, [that cell] or None."""
    A, B, groups, cells = [], [], [], []
    for k, q in enumerate(qs):
        lo = np.maximum(np.array(cmap.cell_of(q)) - window, 0)
        hi = np.minimum(np.array(cmap.cell_of(q)) + window + 1, free.shape)
        sub = np.argwhere(free[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]) + lo
        centres = cmap.lo + (sub + 0.5) * cmap.cell_size
        order = np.argsort(np.abs(centres - q[:3]) @ checker.robot.joint_reach[:3])[:tries]
        for m in order:
            A.append(q)
            B.append(np.r_[centres[m], q[3:]])
            groups.append(k)
            cells.append(tuple(int(v) for v in sub[m]))
    if not A:
        return [None] * len(qs)
    found = first_free_pieces(checker, np.array(A), np.array(B), groups, resolution)
    return [[cells[j]] if (j := found.get(k)) is not None else None for k in range(len(qs))]


def _join_exactly(free: np.ndarray, cmap: CSpaceMap, checker: CollisionChecker, q: np.ndarray, resolution: float,
                  max_visits: int = 600) -> list[tuple[int, ...]] | None:
    """Local control from an exact configuration to the grid's free space, where no straight
    piece reaches a nearby free cell (:func:`_join_directly`): a breadth-first walk over
    neighbouring cells whose centres (other joints as in q) and the pieces between them the
    exact checker finds free, until a cell the grid marks free.  The walk starts from q's own
    cell when the straight piece from q to its centre is free, else from every cell of the
    block of 27 about it whose centre q reaches by a free piece (the arm near the table at an
    approach's start: its own cell's centre may be half a cell of elbow away, into the table,
    while a neighbour's lies clear).  Returns the cells from the first to that free cell, or
    None."""
    own = cmap.cell_of(q)
    centre = lambda c: np.r_[cmap.centre_of(c), q[3:]]  # noqa: E731
    shape = free.shape
    starts = [own]
    if not piece_is_free(checker, q, centre(own), resolution):
        block = [tuple(int(v) for v in np.add(own, d)) for d in itertools.product((-1, 0, 1), repeat=3) if any(d)]
        block = [c for c in block if all(0 <= c[k] < shape[k] for k in range(3))]
        if not block:
            return None
        reached = pieces_free(checker, np.array([q] * len(block)), np.array([centre(c) for c in block]), resolution)
        starts = [c for c, ok in zip(block, reached) if ok]
        if not starts:
            return None
    prev: dict[tuple[int, ...], tuple[int, ...] | None] = {c: None for c in starts}
    queue = list(starts)
    for cell in queue:
        if free[cell]:
            path = [cell]
            while (back := prev[path[-1]]) is not None:
                path.append(back)
            return path[::-1]
        if len(prev) > max_visits:
            break
        nbs = []
        for axis in range(3):
            for step in (-1, 1):
                moved = list(cell)
                moved[axis] += step
                nb = tuple(moved)
                if nb not in prev and all(0 <= nb[k] < shape[k] for k in range(3)):
                    nbs.append(nb)
        if not nbs:
            continue
        # All the pieces out of this cell in one batch for the checker.
        ok = pieces_free(checker, np.array([centre(cell)] * len(nbs)), np.array([centre(nb) for nb in nbs]), resolution)
        for row in np.array(nbs)[ok]:
            nb = tuple(int(v) for v in row)
            prev[nb] = cell
            queue.append(nb)
    return None


def lift(q3: np.ndarray, q_start: np.ndarray, q_goal: np.ndarray) -> np.ndarray:
    """15-joint waypoints (K, 15) from a path of joints 1-3 (K, 3) rad: the other joints
    go from q_start's to q_goal's in proportion to the distance travelled in joints 1-3
    (the payload model leaves them free)."""
    lengths = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(q3, axis=0), axis=1))]
    frac = lengths / lengths[-1] if lengths[-1] > 0 else np.linspace(0.0, 1.0, len(q3))
    rest = q_start[3:][None] + frac[:, None] * (q_goal[3:] - q_start[3:])[None]
    return np.hstack([q3, rest])


def verify_waypoints(checker: CollisionChecker, way: np.ndarray, config: PathConfig | None = None) -> np.ndarray:
    """Any 15-joint waypoints (K, 15) checked piece by piece as :meth:`ArmPlanner.plan` checks
    its own, densified to the resolution (a piece that collides is repaired or reported)."""
    return _verified(checker, way, np.zeros(len(way) - 1, dtype=bool), config or PathConfig())


class ArmPlanner:
    """The global planner of one scene: the free C-space (from the precomputed map and the
    scene's occupancy), its seed graph and repulsion field are computed once, at construction; each
    :meth:`plan` is then a query: join the exact start and goal to the grid, walk the seed
    graph, shortcut and verify.  ``prepare_time`` (s) is what construction took."""

    def __init__(self, robot: RobotModel, scene: Scene, cmap: CSpaceMap, checker: CollisionChecker,
                 config: PathConfig | None = None, free: np.ndarray | None = None):
        t0 = time.perf_counter()
        self.robot, self.scene, self.cmap, self.checker = robot, scene, cmap, checker
        self.config = config or PathConfig()
        self.free = cmap.free_method_1(cmap.occupancy(scene)) if free is None else free
        self.graph = SeedGraph(self.free, self.config.seed_spacing, self.config.growth_radius)
        self.repulsion = repulsion_gradient(self.free)
        self.prepare_time = time.perf_counter() - t0

    def _check_end(self, name: str, q: np.ndarray) -> None:
        if not self.robot.within_limits(q):
            raise PathError("unreachable" if name == "goal" else name, f"the {name} configuration is outside the joint limits")
        if self.checker.in_collision(q):
            c = max(self.checker.contacts(q), key=lambda c: c.depth)
            raise PathError(name, f"the {name} configuration is in collision ({c.link} with {c.other}, "
                                  f"{c.depth * 1000:.1f} mm)")

    def plan(self, q_start: np.ndarray, q_goal: np.ndarray, compare_wavefront: bool = False) -> ArmPath:
        """A verified 15-joint path from q_start to q_goal (15,) rad; PathError saying which check failed."""
        cfg, cmap, checker, free = self.config, self.cmap, self.checker, self.free
        t0 = time.perf_counter()
        timings: dict[str, float] = {}
        self._check_end("start", q_start)
        self._check_end("goal", q_goal)
        # The conservative grid may block the exact start's and goal's own cells: join them to
        # free space by local control checked exactly.
        s_join, g_join = _join_directly(free, cmap, checker, [q_start, q_goal], cfg.resolution)
        s_join = s_join or _join_exactly(free, cmap, checker, q_start, cfg.resolution)
        g_join = g_join or _join_exactly(free, cmap, checker, q_goal, cfg.resolution)
        if s_join is None:
            raise PathError("no_path", "the start cannot be joined to the free configuration space")
        if g_join is None:
            raise PathError("unreachable", "the goal cannot be joined to the free configuration space")
        t1 = time.perf_counter()
        timings["joins"] = t1 - t0
        grid_path, seeds, hops = self.graph.path(s_join[-1], g_join[-1])
        timings["search"] = time.perf_counter() - t1
        wf_steps = wavefront(free, s_join[-1], g_join[-1]).steps if compare_wavefront else None
        if grid_path is None:
            raise PathError("unreachable", "the goal's region of free configuration space is not connected to the start's")
        # Waypoints: exact start, grid cell centres (joints 1-3), exact goal; the other joints
        # are interpolated along the way.
        # Straight from seed to seed under the repulsion field's local control (5.3), the
        # complete grid path where a hop would meet an occupied cell.
        grid_path = local_control(free, seeds, grid_path, grads=self.repulsion)
        cells = s_join[:-1] + grid_path + g_join[::-1][1:]
        centres = cmap.lo + (np.array(cells) + 0.5) * cmap.cell_size
        way = lift(np.vstack([q_start[:3], centres, q_goal[:3]]), q_start, q_goal)
        t2 = time.perf_counter()
        way, proved = _shortcut(checker, way, cfg)
        path = _verified(checker, way, proved, cfg)
        timings["verify"] = time.perf_counter() - t2
        timings["total"] = time.perf_counter() - t0
        return ArmPath(path, cells, float(free.mean()), self.graph.build_steps + hops, wf_steps, timings)


def plan_arm_path(robot: RobotModel, scene: Scene, cmap: CSpaceMap, checker: CollisionChecker, q_start: np.ndarray,
                  q_goal: np.ndarray, config: PathConfig | None = None, free: np.ndarray | None = None,
                  compare_wavefront: bool = False) -> ArmPath:
    """One query of a fresh :class:`ArmPlanner` (free C-space and seed graph included in the timings)."""
    t0 = time.perf_counter()
    planner = ArmPlanner(robot, scene, cmap, checker, config, free)
    path = planner.plan(q_start, q_goal, compare_wavefront)
    path.timings["cspace"] = planner.prepare_time
    path.timings["total"] = time.perf_counter() - t0
    return path


def _shortcut(checker: CollisionChecker, way: np.ndarray, cfg: PathConfig) -> tuple[np.ndarray, np.ndarray]:
    """Greedy shortcuts: from each kept waypoint, the farthest later one joined by a free piece,
    among the last waypoint and the points halfway towards it (all tried in one batch).
    Returns the kept waypoints (K, 15) and which of their K - 1 pieces were proved free."""
    kept, proved = [0], []
    i, tries = 0, 0
    n = len(way)
    while i < n - 1:
        js = [n - 1]
        while js[-1] > i + 1:
            js.append(i + 1 + (js[-1] - i - 1) // 2)
        js = js[: max(1, cfg.shortcut_tries - tries)]
        tries += len(js)
        m = first_free_piece(checker, way[i], way[js], cfg.resolution)
        j, good = (js[m], True) if m is not None else (i + 1, False)
        kept.append(j)
        proved.append(good)
        i = j
    return way[kept], np.array(proved, dtype=bool)


def _verified(checker: CollisionChecker, way: np.ndarray, proved: np.ndarray, cfg: PathConfig) -> np.ndarray:
    """The path densified to the resolution, every piece checked exactly (those not ``proved``
    already); a failing piece is repaired by a detour through a nearby free configuration
    (joints 1-3 moved by up to two cells), or reported."""
    out = [way[0]]
    ok = proved.copy()
    if (~ok).any():
        ok[~ok] = pieces_free(checker, way[:-1][~ok], way[1:][~ok], cfg.resolution)
    for a, b, free in zip(way[:-1], way[1:], ok):
        if free:
            out.extend(densify(np.array([a, b]), cfg.resolution, checker.robot.joint_reach)[1:])
            continue
        mid = (a + b) / 2
        repaired = False
        for scale in (0.05, 0.1, 0.2):
            for d in np.vstack([np.eye(3), -np.eye(3)]):
                m = mid.copy()
                m[:3] += scale * d
                if (not checker.in_collision(m) and piece_is_free(checker, a, m, cfg.resolution)
                        and piece_is_free(checker, m, b, cfg.resolution)):
                    out.extend(densify(np.array([a, m, b]), cfg.resolution, checker.robot.joint_reach)[1:])
                    repaired = True
                    break
            if repaired:
                break
        if not repaired:
            raise PathError("verification", f"a piece of the grid path collides and could not be repaired near "
                                            f"q = {np.round(mid[:3], 3).tolist()}")
    return np.array(out)
