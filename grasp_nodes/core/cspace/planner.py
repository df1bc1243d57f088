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

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..collision import CollisionChecker
from ..errors import GraspError
from ..robot import RobotModel
from ..world import Scene
from .puma_map import CSpaceMap
from .search import seeded_search, wavefront

# Largest distance (m) of any robot point from each joint's axis, over all
# configurations: bounds the Cartesian motion of a joint-space step.
REACH_BOUND = np.array([1.35, 1.15, 0.75, 0.3, 0.3, 0.3] + [0.12] * 9)


class PathError(GraspError):
    """No arm path; ``which`` is one of: start, goal, unreachable, no_path, verification."""

    code = -2

    def __init__(self, which: str, message: str):
        super().__init__(message)
        self.which = which


@dataclass
class PathConfig:
    spacing: int = 10  # seeds every r cells
    radius: int = 8  # growth threshold g
    resolution: float = 0.01  # m of link motion between exact checks
    shortcut_tries: int = 60


@dataclass
class ArmPath:
    """``q`` (N, 15) rad from start to goal; the grid cells it followed; timings (s)."""

    q: np.ndarray
    cells: list[tuple[int, int, int]]
    free_fraction: float
    seeded_steps: int
    wavefront_steps: int | None
    timings: dict[str, float] = field(default_factory=dict)


def motion_bound(dq: np.ndarray) -> float:
    """Upper bound (m) on how far any robot point moves for a joint change dq (15,)."""
    return float(np.abs(dq) @ REACH_BOUND)


def densify(waypoints: np.ndarray, resolution: float) -> np.ndarray:
    """Waypoints (K, 15) with straight joint-space pieces cut so no point moves more than ``resolution``."""
    out = [waypoints[0]]
    for a, b in zip(waypoints[:-1], waypoints[1:]):
        n = max(1, int(math.ceil(motion_bound(b - a) / resolution)))
        t = np.linspace(0, 1, n + 1)[1:, None]
        out.extend(a + t * (b - a))
    return np.array(out)


def piece_is_free(checker: CollisionChecker, a: np.ndarray, b: np.ndarray, resolution: float) -> bool:
    """Exact check of the straight joint-space piece from a to b at the given resolution."""
    Q = densify(np.array([a, b]), resolution)
    return not checker.in_collision_batch(Q).any()


def _join_exactly(free: np.ndarray, cmap: CSpaceMap, checker: CollisionChecker, q: np.ndarray, resolution: float,
                  max_visits: int = 600) -> list[tuple[int, int, int]] | None:
    """Local control from an exact configuration to the grid's free space: a breadth-first walk
    over neighbouring cells whose centres (other joints as in q) and the pieces between them
    the exact checker finds free, until a cell the grid marks free.  Returns the cells from
    q's own cell to that free cell, or None."""
    start = cmap.cell_of(q)
    centre = lambda c: np.r_[cmap.centre_of(c), q[3:]]  # noqa: E731
    if not piece_is_free(checker, q, centre(start), resolution):
        return None
    prev = {start: None}
    queue = [start]
    shape = free.shape
    for cell in queue:
        if free[cell]:
            path = [cell]
            while prev[path[-1]] is not None:
                path.append(prev[path[-1]])
            return path[::-1]
        if len(prev) > max_visits:
            break
        for axis in range(3):
            for step in (-1, 1):
                nb = list(cell)
                nb[axis] += step
                nb = tuple(nb)
                if nb in prev or not all(0 <= nb[k] < shape[k] for k in range(3)):
                    continue
                if piece_is_free(checker, centre(cell), centre(nb), resolution):
                    prev[nb] = cell
                    queue.append(nb)
    return None


def plan_arm_path(robot: RobotModel, scene: Scene, cmap: CSpaceMap, checker: CollisionChecker, q_start: np.ndarray,
                  q_goal: np.ndarray, config: PathConfig | None = None, free: np.ndarray | None = None,
                  compare_wavefront: bool = False) -> ArmPath:
    """A verified 15-joint path from q_start to q_goal; PathError saying which check failed."""
    cfg = config or PathConfig()
    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    for name, q in (("start", q_start), ("goal", q_goal)):
        if not robot.within_limits(q):
            raise PathError("unreachable" if name == "goal" else name, f"the {name} configuration is outside the joint limits")
        contacts = checker.contacts(q)
        if contacts:
            c = max(contacts, key=lambda c: c.depth)
            raise PathError(name, f"the {name} configuration is in collision ({c.link} with {c.other}, "
                                  f"{c.depth * 1000:.1f} mm)")
    if free is None:
        free = cmap.free_method_1(cmap.occupancy(scene))
    timings["cspace"] = time.perf_counter() - t0
    # The conservative grid may block the exact start's and goal's own cells: join them to
    # free space by local control checked exactly.
    s_join = _join_exactly(free, cmap, checker, q_start, cfg.resolution)
    g_join = _join_exactly(free, cmap, checker, q_goal, cfg.resolution)
    if s_join is None:
        raise PathError("no_path", "the start cannot be joined to the free configuration space")
    if g_join is None:
        raise PathError("unreachable", "the goal cannot be joined to the free configuration space")
    t1 = time.perf_counter()
    sd = seeded_search(free, s_join[-1], g_join[-1], cfg.spacing, cfg.radius)
    timings["search"] = time.perf_counter() - t1
    wf_steps = wavefront(free, s_join[-1], g_join[-1]).steps if compare_wavefront else None
    if sd.path is None:
        raise PathError("unreachable", "the goal's region of free configuration space is not connected to the start's")
    # Waypoints: exact start, grid cell centres (joints 1-3), exact goal; the other joints
    # are interpolated along the way.
    cells = s_join[:-1] + sd.path + g_join[::-1][1:]
    centres = np.array([cmap.centre_of(c) for c in cells])
    lengths = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(centres, axis=0), axis=1))]
    frac = lengths / lengths[-1] if lengths[-1] > 0 else np.zeros(len(cells))
    rest = q_start[3:][None] + frac[:, None] * (q_goal[3:] - q_start[3:])[None]
    way = np.vstack([q_start, np.hstack([centres, rest]), q_goal])
    t2 = time.perf_counter()
    way = _shortcut(checker, way, cfg)
    path = _verified(checker, way, cfg)
    timings["verify"] = time.perf_counter() - t2
    timings["total"] = time.perf_counter() - t0
    return ArmPath(path, cells, float(free.mean()), sd.steps, wf_steps, timings)


def _shortcut(checker: CollisionChecker, way: np.ndarray, cfg: PathConfig) -> np.ndarray:
    """Greedy shortcuts: from each kept waypoint, the farthest later one joined by a free piece."""
    kept = [0]
    i, tries = 0, 0
    n = len(way)
    while i < n - 1:
        j = n - 1
        while j > i + 1 and tries < cfg.shortcut_tries:
            tries += 1
            if piece_is_free(checker, way[i], way[j], cfg.resolution):
                break
            j = i + 1 + (j - i - 1) // 2
        if tries >= cfg.shortcut_tries:
            j = i + 1
        kept.append(j)
        i = j
    return way[kept]


def _verified(checker: CollisionChecker, way: np.ndarray, cfg: PathConfig) -> np.ndarray:
    """The densified path with every point checked exactly; a failing piece is repaired by a
    detour through a nearby free configuration (joints 1-3 moved by up to two cells), or reported."""
    out = [way[0]]
    for a, b in zip(way[:-1], way[1:]):
        if piece_is_free(checker, a, b, cfg.resolution):
            out.extend(densify(np.array([a, b]), cfg.resolution)[1:])
            continue
        mid = (a + b) / 2
        repaired = False
        for scale in (0.05, 0.1, 0.2):
            for d in np.vstack([np.eye(3), -np.eye(3)]):
                m = mid.copy()
                m[:3] += scale * d
                if (not checker.in_collision(m) and piece_is_free(checker, a, m, cfg.resolution)
                        and piece_is_free(checker, m, b, cfg.resolution)):
                    out.extend(densify(np.array([a, m, b]), cfg.resolution)[1:])
                    repaired = True
                    break
            if repaired:
                break
        if not repaired:
            raise PathError("verification", f"a piece of the grid path collides and could not be repaired near "
                                            f"q = {np.round(mid[:3], 3).tolist()}")
    return np.array(out)
