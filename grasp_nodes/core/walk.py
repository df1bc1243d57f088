"""The candidate walk (layer: core): the one road from a request to a plan.

The contact synthesizer ranks stable contact candidates (chapter 2).  Each candidate can be
held in several ways (:mod:`.feasibility.realise`): finger order, palm side, plane turn,
palm turn, arm IK branch.  The walk is best-first over all of them, by one score (contact
quality plus the margins of cheap tests, see realise.py), and made lazily: a candidate's
ways are made when the walk reaches its rank, a way's IK branches when the walk reaches
the way.  Each realisation that passes the cheap tests goes through the expensive stages in
the report's order, wrist feasibility (chapter 3), approach (chapter 4) and the arm path
(chapter 5), and the first to pass them all is the plan.  There is no fixed number of
candidates: when the walk has used every candidate it asked for, it asks for twice as many,
until the synthesizer has no more or the time budget is spent.

The stages are called through a :class:`Stages` object: :class:`InProcessStages` calls the
core directly (``grasp plan``); the grasp_planner node calls the stage nodes' services.  The
walk is the same, so the same request gives the same plan either way.  Every stage outcome
is a value or a :class:`~.errors.Rejection` (stage, candidate, code, reason).
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import math
import time
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from .collision import CollisionChecker
from .errors import GraspError, PathError, ResultCode, StageTimeout
from .feasibility.realise import W_FAILED, W_RANK, Holder, Realisation, reach_bounds
from .params import param
from .robot import RobotModel
from .types import ContactCandidate, PlanResult, Rejection
from .world import Scene


@dataclass(frozen=True)
class WalkEvent:
    """What the walk is doing, for feedback: the stage entered (or just left), the index of
    the candidate tried (-1 before the first), realisations that reached the wrist stage,
    candidates ranked so far, the latest rejection (or None) and seconds since the start."""

    stage: str
    candidate: int
    tried: int
    candidates: int
    last_rejection: Rejection | None
    elapsed: float
    text: str


class Cancelled(Exception):
    """Raised inside the walk when its ``cancelled`` callable says so; never escapes it."""

    def __init__(self, stage: str):
        super().__init__(stage)
        self.stage = stage


@dataclass
class JointPath:
    """A joint-space path ``q`` (N, 15), rad: what the walk needs of an approach or arm path."""

    q: np.ndarray


@dataclass
class PlannerConfig:
    """Tunables of the grasp planner that runs the walk through the graph (SI units)."""

    default_budget: float = param(30.0, "time budget of a request that gives none, s", 0.1, 600.0)
    stage_timeout: float = param(20.0, "longest wait for one stage call, s", 0.1, 600.0)
    max_in_flight: int = param(3, "requests planned at once (read at start)", 1, 16, read_only=True)


@dataclass
class WalkLimits:
    """How the walk asks for candidates: ``first`` at once, doubling until it has ``most``
    that it walks (or ``deepest`` in all); a candidate whose ways have failed the expensive
    stages ``tries`` times is given up (its ways fail together: the same faces among the
    same neighbours); once candidates held alike (:func:`contact_shape`) have failed
    ``alike_tries`` times between them, the rest of them are left until every other
    candidate has been tried, and do not count towards ``most``."""

    first: int = 24
    most: int = 192
    deepest: int = 1536
    tries: int = 6
    alike_tries: int = 18


class Stages(Protocol):
    """The four stages as the walk calls them; ``deadline`` is a time.monotonic() instant."""

    def contacts(self, target: str, faces, max_candidates: int, deadline: float) -> list[ContactCandidate] | Rejection:
        ...

    def wrist(self, target: str, realisation: Realisation, deadline: float):  # -> WristGrasp | Rejection
        ...

    def approach(self, target: str, grasp, deadline: float):  # -> Approach (with .q) | Rejection
        ...

    def path(self, q_start: np.ndarray, q_goal: np.ndarray, deadline: float):  # -> ArmPath (with .q) | Rejection
        ...


class InProcessStages:
    """The stages as core calls in this process (``grasp plan``, tests, benchmarks)."""

    def __init__(self, robot: RobotModel, scene: Scene, checker: CollisionChecker, arm_planner=None,
                 synthesis=None, wrist_config=None, approach_config=None):
        self.robot, self.scene, self.checker, self.arm_planner = robot, scene, checker, arm_planner
        self.synthesis, self.wrist_config, self.approach_config = synthesis, wrist_config, approach_config

    def contacts(self, target, faces, max_candidates, deadline):
        from .stability import SynthesisConfig, synthesize

        cfg = dataclasses.replace(self.synthesis or SynthesisConfig(), max_candidates=max_candidates)
        res = synthesize(self.scene, target, self.robot.fingertip_radius, faces, cfg,
                         deadline=time.perf_counter() + (deadline - time.monotonic()))
        return res.candidates or Rejection("contacts", ResultCode.NO_CONTACTS, res.reason or "no stable contacts")

    def wrist(self, target, realisation, deadline):
        from .feasibility import feasible_grasp

        return feasible_grasp(self.robot, self.scene, self.checker, target, realisation.candidate, self.wrist_config,
                              realisation.hold)

    def approach(self, target, grasp, deadline):
        from .approach import plan_approach

        return plan_approach(self.robot, self.scene, self.checker, target, grasp.q, grasp.candidate, self.approach_config)

    def path(self, q_start, q_goal, deadline):
        try:
            return self.arm_planner.plan(q_start, q_goal)
        except PathError as exc:
            return Rejection("path", exc.code, f"{exc.which}: {exc.message}")


def out_of_reach(robot: RobotModel, scene: Scene, target: str) -> Rejection | None:
    """The whole target beyond anything the arm and hand can touch (a bound, checked in
    microseconds): the nearest vertex is further from the shoulder than the wrist centre
    reaches plus the longest the hand can be from the wrist centre to a fingertip."""
    shoulder, arm, hand = reach_bounds(robot)
    hand += robot.fingertip_radius
    V = scene.object(target).solid.vertices
    V_base = (np.linalg.inv(scene.T_world_base) @ np.c_[V, np.ones(len(V))].T).T[:, :3]
    nearest = float(np.linalg.norm(V_base - shoulder, axis=1).min())
    if nearest > arm + hand:
        return Rejection("wrist", ResultCode.OUT_OF_REACH,
                         f"'{target}' is out of reach: its nearest point is {nearest:.2f} m from the shoulder; the arm "
                         f"reaches {arm:.2f} m and the hand {hand:.2f} m beyond")
    return None


INTERNAL_ERRORS = (ValueError, ArithmeticError, IndexError, np.linalg.LinAlgError)

# Two candidates are held alike when every entry of their contact shapes lies within these
# of each other: 3 mm for the distances and heights, 0.1 for the vertical components of the
# normals and of the palm's direction (about 6 degrees at the horizontal).
ALIKE_TOL = np.array([3e-3] * 6 + [0.1] * 4)


def contact_shape(cand: ContactCandidate) -> np.ndarray:
    """What the hand meets when it holds ``cand``, up to a turn about the vertical and the
    fingers' order, (10,): the contacts' three distances apart and their three heights (m),
    each sorted, the vertical components of the three inward normals, sorted, and the
    vertical component of the line from the grasp plane to the palm, unsigned.

    A body of revolution standing on the table (a jar, a bottle, a can), a cube's sides and
    a sphere give hundreds of candidates that are one grasp turned about the vertical: the
    same contact triangle, heights and attitude to the table, so the same fingers meet the
    same surface and the same table, and their ways fail alike.  The finger orders and palm
    sides of one candidate are among its own ways (realise.py), so the shape leaves them
    out.  Obstacles and the arm's reach differ between the turned copies, which is why
    several of them are tried before the rest are left (WalkLimits.alike_tries)."""
    P, N = cand.points, cand.normals
    d = np.linalg.norm(P[[0, 0, 1]] - P[[1, 2, 2]], axis=1)
    return np.r_[np.sort(d), np.sort(P[:, 2]), np.sort(N[:, 2]), abs(float(cand.approach_from[2]))]


class _AlikeClasses:
    """Candidates grouped by :func:`contact_shape` (each joins the first class within
    ALIKE_TOL of its first member), with the expensive failures of each class."""

    def __init__(self) -> None:
        self.shapes: list[np.ndarray] = []
        self.first: list[int] = []
        self.failures: list[int] = []
        self.of: dict[int, int] = {}
        self.left: set[int] = set()  # the classes whose untried members are left

    def class_of(self, k: int, cand: ContactCandidate) -> int:
        if k not in self.of:
            shape = contact_shape(cand)
            hit = (np.flatnonzero((np.abs(np.stack(self.shapes) - shape) <= ALIKE_TOL).all(axis=1)) if self.shapes
                   else np.zeros(0, dtype=int))
            if len(hit):
                self.of[k] = int(hit[0])
            else:
                self.of[k] = len(self.shapes)
                self.shapes.append(shape)
                self.first.append(k)
                self.failures.append(0)
        return self.of[k]


def newcomers(pool: list[ContactCandidate], got: list[ContactCandidate]) -> list[tuple[ContactCandidate, float]]:
    """The candidates of a longer list ``got`` that ``pool`` does not hold (by
    :meth:`ContactCandidate.identity`), each with its rank: its place in ``got``, or its
    place in the pool once appended when that is sooner.  The candidates walked keep their
    places (the walk's counts are by place); one that the longer list ranks ahead of some of
    them is walked from the place that list gives it."""
    held = {c.identity() for c in pool}
    out: list[tuple[ContactCandidate, float]] = []
    for place, c in enumerate(got):
        if c.identity() not in held:
            out.append((c, float(min(place, len(pool) + len(out)))))
    return out


# Expensive refusals that belong to the target's shape and the table, so that a candidate
# held alike meets them too; a blocked approach or a push-out stuck on another object (an
# obstacle in the hand's way, STILL_ON_OBSTACLE) and the arm path (the rest of the workcell)
# are left out.
ALIKE_FAILURES = frozenset({ResultCode.STILL_COLLIDING, ResultCode.TIPS_OFF, ResultCode.FINAL_COLLISION,
                            ResultCode.JOINT_LIMITS, ResultCode.APPROACH_TOUCHES, ResultCode.FINGER_CANNOT_OPEN,
                            ResultCode.APPROACH_COLLIDES, ResultCode.APPROACH_NO_IK})


def walk(stages: Stages, robot: RobotModel, scene: Scene, checker: CollisionChecker, target: str, faces=None,
         budget: float = 30.0, candidates: list[ContactCandidate] | None = None, through: str = "path",
         progress=None, limits: WalkLimits | None = None, events=None, cancelled=None) -> PlanResult:
    """Walk ``target``'s candidates and their realisations, best first, through the stages up
    to ``through`` ("wrist" or "path"), within ``budget`` s.  ``candidates`` replaces the
    synthesizer's ranking.  The result holds the plan or the failure and every rejection.

    ``events`` is called with a :class:`WalkEvent` as each stage is entered and left (a
    ROS action's feedback); ``cancelled()`` is asked before every step, and once it is
    true the walk stops there with code ResultCode.CANCELED and the stage it was in.
    """
    t0 = time.monotonic()
    deadline = t0 + budget
    say = progress or (lambda s: None)
    lim = limits or WalkLimits()
    result = PlanResult(scene.name, target, ResultCode.PLANNING_FAILED, "")
    timings = result.timings
    current: dict[str, Any] = {"stage": "contacts", "candidate": -1, "pool": 0}

    def tell(stage: str, k: int, text: str) -> None:
        current["stage"] = stage
        if events is not None:
            last = result.rejections[-1] if result.rejections else None
            events(WalkEvent(stage, k, result.tried, current["pool"], last, time.monotonic() - t0, text))

    def timed(stage, fn, *args):
        if cancelled is not None and cancelled():
            raise Cancelled(stage)
        k = current["candidate"]
        tell(stage, k, f"{stage}: candidate {k}" if k >= 0 else stage)
        s = time.monotonic()
        try:
            return fn(*args)
        finally:
            timings[stage] += time.monotonic() - s
            if events is not None:
                tell(stage, k, f"{stage} done in {(time.monotonic() - s) * 1000:.0f} ms")

    def reject(r: Rejection, k: int = -1, label: str = "", expensive: bool = False) -> None:
        result.rejections.append(dataclasses.replace(r, candidate=k, realisation=label))
        result.stage, result.message = r.stage, r.reason
        if expensive:
            failures[k] = failures.get(k, 0) + 1
            if r.code in ALIKE_FAILURES:
                alike.failures[alike.class_of(k, pool[k])] += 1

    def left_as_alike(k: int) -> bool:
        """Whether candidate k, not tried yet, is held like candidates that failed
        ``alike_tries`` times between them (then it is listed so, once, and left until
        :func:`retry_left`)."""
        if retrying_left:
            return False
        if k in skipped:
            return True
        if failures.get(k, 0):
            return False
        c = alike.class_of(k, pool[k])
        if alike.failures[c] < lim.alike_tries:
            return False
        if c not in alike.left:
            alike.left.add(c)
            say(f"candidates held like candidate {alike.first[c]} failed {alike.failures[c]} times between them: "
                "the rest of them are left until every other candidate has been tried")
        skipped.add(k)
        # Listed, but not the walk's last word: that stays the refusal of a way that was tried.
        result.rejections.append(Rejection(
            "wrist", ResultCode.HELD_LIKE_FAILED, f"held like candidate {alike.first[c]} (the same contact distances, "
            f"heights and attitude to the table, turned about the vertical), whose like ways failed {alike.failures[c]} "
            "times: left until every other candidate had been tried", candidate=k))
        return True

    try:
        far = out_of_reach(robot, scene, target)
        if far is not None:
            reject(far)
            return _finish(result, t0)
        failures: dict[int, int] = {}
        alike, skipped = _AlikeClasses(), set[int]()
        retrying_left = False

        def retry_left() -> bool:
            # Leaving candidates held alike orders the walk; it does not refuse them: once
            # every other candidate has been tried, those left are tried too, in rank order.
            nonlocal retrying_left
            if retrying_left or not skipped:
                return False
            retrying_left = True
            say(f"every other candidate tried: trying the {len(skipped)} left as held like ones that kept failing")
            for k in sorted(skipped):
                heap.append((W_RANK * rank[k], next(seq), "left", k))
            heapq.heapify(heap)
            return True

        ways_made: set[tuple] = set()  # Holder.way_key of every way made
        blocked: list[np.ndarray] = []  # the hand's directions (3,) of the approaches refused for an obstacle
        floor: float | None = None  # the least margin penalty of the ways made so far
        pool: list[ContactCandidate] = []
        rank: list[float] = []  # each pool candidate's place in the ranking (the score's rank term)
        expanded: set[int] = set()  # the pool candidates whose ways were made
        heap: list = []
        seq = itertools.count()
        asked, exhausted = 0, False

        def fetch(n: int) -> None:
            nonlocal asked, exhausted
            if candidates is not None:
                pool[:] = list(candidates)
                rank[:] = [float(k) for k in range(len(pool))]
                exhausted = True
                return
            got = timed("contacts", stages.contacts, target, faces, n, deadline)
            asked = n
            if isinstance(got, Rejection):
                if not pool:
                    reject(got)
                exhausted = True
                return
            # On curved patches the search ranks within a slack (SynthesisConfig.curved_region_slack),
            # so a longer list may put a new candidate among the first ones.
            for c, place in newcomers(pool, got):
                k = len(pool)
                pool.append(c)
                rank.append(place)
                if place < k:
                    # Ranked ahead of candidates already in the pool: it is walked from the
                    # place the longer list gives it, not after every candidate before it.
                    heapq.heappush(heap, (W_RANK * place, next(seq), "placed", k))
            exhausted = len(got) < n or n >= lim.deepest

        # (a scan's contact search takes seconds: say what is being searched before it starts)
        say(f"contacts: ranking fingertip contacts on '{target}' ({len(scene.object(target).solid.faces)} faces) ...")
        fetch(lim.first)
        current["pool"] = len(pool)
        say(f"contacts: {len(pool)} candidates in {timings['contacts'] * 1000:.0f} ms")
        holder = Holder(robot, scene, checker, target)
        holder.best_region = max((c.smallest_region for c in pool), default=0.0)
        if pool:
            heap.append((0.0, next(seq), "candidate", 0))
        q_start = robot.full_q(scene.start_arm)
        while heap or retry_left():
            if time.monotonic() > deadline:
                result.code, result.stage = ResultCode.TIMED_OUT, result.stage or "wrist"
                result.message = (f"time budget of {budget:g} s spent after {result.tried} realisations of "
                                  f"{len(pool)} candidates; last: {result.message}")
                return _finish(result, t0)
            if cancelled is not None and cancelled():
                raise Cancelled(current["stage"])
            score, _, kind, item = heapq.heappop(heap)
            if kind == "spec" and floor is not None and item[2] < floor:
                # Made ways so far all carried at least ``floor`` of margin penalty: expect
                # as much of this one before paying for its tests.
                heapq.heappush(heap, (score + floor - item[2], next(seq), "spec", (item[0], item[1], floor)))
                continue
            if kind == "realisation":
                # The ways to hold one candidate fail together (the same faces, the same
                # neighbours): each expensive rejection of a candidate moves its other ways back.
                # So do the ways of any candidate whose hand comes in where an approach was
                # blocked (an obstacle in the hand's way, not the target's faces).
                k, real, seen, seen_blocked = item
                if failures.get(k, 0) >= lim.tries or left_as_alike(k):
                    continue
                n_blocked = _blocked_nearby(blocked, real.candidate.approach_from)
                if failures.get(k, 0) > seen or n_blocked > seen_blocked:
                    later = score + W_FAILED * (failures.get(k, 0) - seen) + W_BLOCKED * (n_blocked - seen_blocked)
                    heapq.heappush(heap, (later, next(seq), "realisation", (k, real, failures.get(k, 0), n_blocked)))
                    continue
            if kind in ("candidate", "placed", "left"):
                k = item
                if kind == "candidate" and k >= len(pool) and not exhausted and len(pool) - len(skipped) < lim.most:
                    fetch(min(2 * asked, lim.deepest))
                    current["pool"] = len(pool)
                    say(f"contacts: {len(pool)} candidates ({len(skipped)} left untried as held alike), "
                        f"{timings['contacts'] * 1000:.0f} ms in all")
                if k >= len(pool):
                    continue
                if kind == "candidate":
                    heapq.heappush(heap, (W_RANK * (k + 1), next(seq), "candidate", k + 1))
                if kind != "left" and k in expanded:  # placed ahead when it came in
                    continue
                expanded.add(k)
                if left_as_alike(k):
                    continue
                far = holder.candidate_out_of_reach(pool[k])
                if far is not None:
                    reject(far, k, far.realisation)
                    continue
                for spec in holder.specs(pool[k]):
                    heapq.heappush(heap, (W_RANK * rank[k] + spec.prior, next(seq), "spec", (k, spec, 0.0)))
                continue
            if kind == "spec":
                k, spec, _ = item
                if left_as_alike(k):
                    continue
                way = holder.way_key(pool[k], spec)
                if way is not None:
                    if way in ways_made:  # made for another candidate already
                        continue
                    ways_made.add(way)
                current["candidate"] = k
                try:
                    made = timed("wrist", holder.realise, pool[k], spec, W_RANK * rank[k])
                except INTERNAL_ERRORS as exc:
                    made = Rejection("wrist", ResultCode.INTERNAL, f"internal error: {type(exc).__name__}: {exc}")
                if isinstance(made, Rejection):
                    reject(made, k, made.realisation or spec.label())
                elif made is not None:
                    base = W_RANK * rank[k] + spec.prior
                    least = min(r.score - base for r in made)
                    floor = least if floor is None else min(floor, least)
                    for real in made:
                        n_blocked = _blocked_nearby(blocked, real.candidate.approach_from)
                        later = real.score + W_FAILED * failures.get(k, 0) + W_BLOCKED * n_blocked
                        heapq.heappush(heap, (later, next(seq), "realisation", (k, real, failures.get(k, 0), n_blocked)))
                continue
            result.tried += 1
            current["candidate"] = k
            stage = "wrist"
            try:
                grasp = timed("wrist", stages.wrist, target, real, deadline)
                if isinstance(grasp, Rejection):
                    reject(grasp, k, real.label, True)
                    if grasp.code in BLOCKED_WRIST:
                        blocked.append(np.asarray(real.candidate.approach_from, float))
                    continue
                if through == "wrist":
                    result.grasp, result.index, result.realisation = grasp, k, real.label
                    result.candidate, result.final_state = grasp.candidate, grasp.q
                    break
                stage = "approach"
                approach = timed("approach", stages.approach, target, grasp, deadline)
                if isinstance(approach, Rejection):
                    reject(approach, k, real.label, True)
                    if approach.code in BLOCKED_APPROACH:
                        blocked.append(np.asarray(real.candidate.approach_from, float))
                    continue
                stage = "path"
                path = timed("path", stages.path, q_start, approach.q[0], deadline)
                if isinstance(path, Rejection):
                    reject(path, k, real.label, True)
                    continue
            except (StageTimeout, Cancelled):
                raise
            except GraspError as exc:
                reject(Rejection(stage, exc.code, exc.message), k, real.label, True)
                continue
            except INTERNAL_ERRORS as exc:
                # A numerical failure on one candidate's geometry rejects that realisation only.
                reject(Rejection(stage, ResultCode.INTERNAL, f"internal error: {type(exc).__name__}: {exc}"), k, real.label, True)
                continue
            result.grasp, result.index, result.realisation = grasp, k, real.label
            result.candidate, result.final_state = grasp.candidate, grasp.q
            result.approach, result.arm_path = approach.q, path.q
            say(f"candidate {k} ({real.label}): feasible, approach {len(approach.q)} points, "
                f"arm path {len(path.q)} points")
            break
        else:
            if pool:
                result.message = (f"no way to hold any of {len(pool)} candidates survived ({result.tried} reached "
                                  f"the wrist stage); last: {result.message}")
            return _finish(result, t0)
    except StageTimeout as exc:
        result.code, result.stage, result.message = ResultCode.TIMED_OUT, exc.stage, exc.message
        return _finish(result, t0)
    except Cancelled as exc:
        result.code, result.stage = ResultCode.CANCELED, exc.stage
        result.message = (f"cancelled in the {exc.stage} stage after {result.tried} realisations of "
                          f"{current['pool']} candidates")
        return _finish(result, t0)
    result.code, result.stage = ResultCode.SUCCESS, ""
    result.message = f"grasp of '{target}' with candidate {result.index} ({result.realisation})"
    return _finish(result, t0)


# Approach refusals that say the hand's way in is blocked, whatever the candidate: no clear
# direction for the hand cylinder.  (No IK along the way in and a colliding step were tried
# too: they moved back the ways between two obstacles, README "How the walk orders the ways".)
BLOCKED_APPROACH = frozenset({ResultCode.NO_DIRECTION})
# Wrist refusals that say the same of the hand's place: the push-out ended on another object.
BLOCKED_WRIST = frozenset({ResultCode.STILL_ON_OBSTACLE})
W_BLOCKED = 0.3  # added to a way for each blocked approach within BLOCKED_CONE_DEG of its hand's direction
BLOCKED_CONE_DEG = 15.0
BLOCKED_CONE_COS = math.cos(math.radians(BLOCKED_CONE_DEG))


def _blocked_nearby(blocked: list[np.ndarray], approach_from: np.ndarray) -> int:
    """How many of the blocked approach directions lie within BLOCKED_CONE_DEG of ``approach_from`` (3,)."""
    if not blocked:
        return 0
    d = np.asarray(approach_from, float)
    return int(np.count_nonzero(np.stack(blocked) @ d >= BLOCKED_CONE_COS * np.linalg.norm(d)))


def _finish(result: PlanResult, t0: float) -> PlanResult:
    result.timings["total"] = time.monotonic() - t0
    return result
