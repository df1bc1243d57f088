"""Ways to hold one contact candidate, made lazily, cheapest tests first (layer: core).

The report (3.2) places the wrist once per contact candidate.  The same contacts can be
held in other ways, and when the first is blocked another often is not:

- fingers that share a face may swap: stability does not care which finger is which;
- the palm may come from either side of the grasp plane;
- the grasp plane may turn within its leeway (3.4) before the candidate is given up;
- the fingertips may move along their contact regions towards one another (every point of
  a region holds the grasp; the report takes their middles, which on a long object lie
  beyond the fingers' reach);
- the palm may turn about its axis, the knuckles elsewhere on their circle (the thumb
  opposite another point of the contact circle);
- the Puma reaches most wrist poses in several IK branches (shoulder, elbow, wrist flips).

Each way is tried only after tests that cost microseconds to a millisecond: the wrist
centre against the Puma's workspace, the arm's IK within its limits, the fingers' IK, and
the palm against the other objects (the table).  What passes gets a score, lower first:

    score = W_RANK * rank                                  the synthesizer's order
          + W_REGION * (1 - region / best region)          contact quality
          + W_ORDER * finger order + W_SIDE * [other side] + W_TILT * |tilt| / leeway
          + W_DRAWN * [contacts drawn in along their regions]
          + W_TURN * |palm turn| / 25 deg                  how far from the report's ideal
          + W_TRAVEL * |q_arm - q_start|                   rad, the IK branch's distance
          + W_LIMIT * max(0, 1 - limit margin / 0.2 rad)   joints near their limits
          + W_REACH * max(0, 1 - reach margin / 5 cm)      wrist centre near the workspace's edge
          + W_TOUCH * contacts of the ideal configuration  what eq. 3.12 will have to push out
          + W_FAILED * the candidate's failures so far     its other ways failed the expensive stages
          + W_BLOCKED * approaches blocked nearby          (walk.py) refused for an obstacle in the
                                                           hand's way within 15 deg of this way's

All the terms but the first are >= 0, so a best-first walk can leave candidates it has not
reached unexpanded: none of their ways can score below their rank term.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from itertools import product

import numpy as np

from ..collision import CollisionChecker
from ..errors import NoIKSolutionError, ResultCode
from ..geometry import invert_transform, rotate_about
from ..robot import FINGERS, RobotModel
from ..stability.synthesizer import contacts_drawn_in, contacts_in_plane
from ..types import ContactCandidate, Rejection
from ..world import Scene
from .ideal import HandGeometry, finger_orders, hold_palm_pose, prune_reason, reordered, starting_palm_pose

# Chosen on bench/walk_scenes.py's scenes and checked on another seed's (README).
W_RANK, W_REGION = 0.1, 0.5
W_ORDER, W_SIDE, W_TILT, W_TURN = 0.15, 0.6, 0.4, 0.15
W_TRAVEL, W_LIMIT, W_REACH, W_TOUCH = 0.1, 0.5, 0.5, 0.1
W_DRAWN = 0.6  # as the other side of the palm (made only after a finger could not reach the same way)
DRAWN_MIN_REGION = 0.01  # m: a candidate whose regions are all shorter gains little from drawing in
W_FAILED = 0.3  # added to a candidate's other ways each time one of them fails an expensive stage
TURNS_RAD = tuple(math.radians(t) for t in (0.0, 25.0, -25.0, 50.0, -50.0))
TILT_FRACTIONS = (0.0, 0.6, -0.6)  # of the plane's leeway, when it has real leeway
MIN_TILT_LEEWAY = math.radians(10.0)  # the report turns only planes with real leeway
HEIGHT_FRACTIONS = (1.0, 0.8, 0.6)  # of step 4's height: lower, the fingers bend more
LIMIT_SCALE, REACH_SCALE = 0.2, 0.05  # rad, m: margins beyond these cost nothing
# Tests whose outcome no palm turn changes: the wrist centre does not move when the palm turns.
TURN_INDEPENDENT = frozenset({ResultCode.NO_CONTACTS, ResultCode.PRUNED, ResultCode.OUT_OF_REACH})


@dataclass(frozen=True)
class WristHold:
    """How the wrist stage places the hand for a candidate (the part that crosses the wire).

    ``palm_turn`` (rad) about the palm axis from the ideal turn; ``height_fraction`` of step
    4's height (0: try 1, 0.8, 0.6 in turn); ``arm_branch`` the index of the Puma IK solution,
    nearest the start first.  ``WristHold()`` is the report's single placement.
    """

    palm_turn: float = 0.0
    height_fraction: float = 0.0
    arm_branch: int = 0


@dataclass(frozen=True)
class HoldSpec:
    """One way to hold a candidate's contacts, before any test: finger ``order`` (rows of the
    candidate for left, right, thumb), palm ``side`` (+1 the candidate's) and plane ``tilt``
    (rad about the leeway axis).  The palm turns and IK branches are made by
    :meth:`Holder.realise`: turning the palm about its axis does not move the wrist centre,
    so one workspace test serves them all."""

    order: tuple[int, ...]
    side: int
    tilt: float
    order_rank: int = 0
    leeway: float = 1.0
    turns: tuple[float, ...] = (0.0,)  # palm turns (rad) made together
    drawn: bool = False  # the contacts drawn in along their regions (contacts_drawn_in)

    @property
    def key(self) -> tuple:
        """What decides the contacts held (the palm turns share them)."""
        return (self.order, self.side, round(self.tilt, 9), self.drawn)

    @property
    def prior(self) -> float:
        return (W_ORDER * self.order_rank + W_SIDE * (self.side < 0) + W_DRAWN * self.drawn
                + (W_TILT * abs(self.tilt) / self.leeway if self.tilt else 0.0)
                + W_TURN * min(abs(t) for t in self.turns) / math.radians(25))

    def label(self, turn: float = 0.0, branch: int = 0) -> str:
        parts = []
        if self.order != (0, 1, 2):
            parts.append("fingers " + "/".join(FINGERS[i] for i in self.order))
        if self.side < 0:
            parts.append("palm on the other side")
        if self.tilt:
            parts.append(f"plane turned {math.degrees(self.tilt):+.0f} deg")
        if self.drawn:
            parts.append("contacts drawn in")
        if turn:
            parts.append(f"palm turned {math.degrees(turn):+.0f} deg")
        if branch:
            parts.append(f"IK branch {branch}")
        return ", ".join(parts) or "the ideal grasp"


@dataclass
class Realisation:
    """A way to hold a candidate that passed the cheap tests: the contacts as held (rows in
    finger order, plane as turned), the wrist stage's ``hold``, the ideal configuration ``q0``
    (15,) the tests found, its ``score`` (lower first) and a ``label`` for people."""

    candidate: ContactCandidate
    hold: WristHold
    q0: np.ndarray
    score: float
    label: str


def reach_bounds(robot: RobotModel) -> tuple[np.ndarray, float, float]:
    """(shoulder (3,) in base_link, the farthest the wrist centre gets from it, the farthest a
    fingertip centre gets from the wrist centre), m: triangle-inequality bounds from the DH
    parameters and the finger links, true in every configuration."""
    d, a = robot.dh_d, robot.dh_a
    arm = math.hypot(d[1] + d[2], abs(a[0]) + a[1] + math.hypot(a[2], d[3]))
    hand = abs(d[5]) + max(float(np.linalg.norm(f.T_palm_base[:3, 3])) + f.l1 + f.l2 + f.l3
                           for f in robot.fingers.values())
    return np.array([0.0, 0.0, d[0]]), arm, hand


class Holder:
    """Makes the ways to hold candidates of one target, with the cheap tests (one per request).

    ``q_start`` (15,) is where the arm stands: IK branches are taken nearest it.
    """

    def __init__(self, robot: RobotModel, scene: Scene, checker: CollisionChecker, target: str,
                 q_start: np.ndarray | None = None):
        self.robot, self.scene, self.checker, self.target = robot, scene, checker, target
        self.hand = HandGeometry.of(robot)
        self.q_start = robot.full_q(scene.start_arm) if q_start is None else np.asarray(q_start, float)
        self.T_base_world = invert_transform(scene.T_world_base)
        self._held: dict = {}
        self._in_plane: dict = {}  # (patches, plane normal, side) -> the plane's contacts, in the patches' order
        self._dead: set = set()
        self._out_of_finger_reach: set = set()  # keys of ways whose last test was a finger's IK
        shoulder, self.arm_reach, self.hand_reach = reach_bounds(robot)
        self.shoulder = scene.T_world_base[:3, :3] @ shoulder + scene.T_world_base[:3, 3]
        self._patch_distance: dict[int, float] = {}
        self.best_region = 0.0

    def candidate_out_of_reach(self, cand: ContactCandidate) -> Rejection | None:
        """Whether no way to hold ``cand`` can reach, before making any: every way puts
        fingertip centre i on patch i grown by the fingertip radius, the wrist centre within
        the hand's reach of it and within the arm's reach of the shoulder.  A patch further
        from the shoulder than both reaches together is beyond every way."""
        limit = self.arm_reach + self.hand_reach + self.robot.fingertip_radius
        d = [self.patch_distance(f) for f in cand.faces]
        i = int(np.argmax(d))
        if d[i] > limit:
            return Rejection("wrist", ResultCode.OUT_OF_REACH, f"the {FINGERS[i]} finger's patch {cand.faces[i]} is "
                             f"{d[i]:.3f} m from the shoulder, beyond the arm's {self.arm_reach:.3f} m and the hand's "
                             f"{self.hand_reach:.3f} m", realisation="every way")
        return None

    def patch_distance(self, patch: int) -> float:
        """Distance (m) from the shoulder to the nearest point of one contact patch, exact
        (point-triangle distances over the patch's triangles)."""
        if patch not in self._patch_distance:
            from ..stability.synthesizer import face_patches, patch_grouping

            solid = self.scene.object(self.target).solid
            counts = np.array([len(t) for t in solid.face_triangles()])
            starts = np.concatenate([[0], np.cumsum(counts)])
            grouping = face_patches(self.scene, self.target)  # the same members, rims not needed for a face patch
            if patch >= grouping.n_faces:
                grouping = patch_grouping(self.scene, self.target)
            faces = grouping.members[patch]
            tris = np.concatenate([np.arange(starts[f], starts[f + 1]) for f in faces])
            _, dist = solid.closest_points(self.shoulder[None], triangles=tris)
            self._patch_distance[patch] = float(dist[0])
        return self._patch_distance[patch]

    # ------------------------------------------------------------- specs
    def specs(self, cand: ContactCandidate) -> list[HoldSpec]:
        """Every way to hold ``cand``, by prior (the part of the score known before any test)."""
        tilts = [0.0]
        if cand.leeway >= MIN_TILT_LEEWAY:
            tilts = [f * cand.leeway for f in TILT_FRACTIONS]
        # The palm turns of a way come as a second, later spec: made only if the walk needs them.
        draws = (False, True) if cand.region_sizes.max() >= DRAWN_MIN_REGION else (False,)
        out = [HoldSpec(order, side, tilt, k, max(cand.leeway, 1e-9), turns, drawn)
               for (k, order), side, tilt, turns, drawn in product(enumerate(finger_orders(cand, self.hand)), (1, -1),
                                                                    tilts, ((0.0,), TURNS_RAD[1:]), draws)]
        return sorted(out, key=lambda s: s.prior)

    def way_key(self, cand: ContactCandidate, spec: HoldSpec) -> tuple | None:
        """What tells one way to hold from another across candidates: what the wrist stage
        is given of the contacts as held (patches, points and regions in finger rows, rounded
        to micrometres, the leeway it may turn the plane within, the side the hand comes
        from) and the palm turns; None when :meth:`realise` makes nothing of the way or it
        holds no contacts (its refusal says so).  On curved patches the synthesizer makes one
        set of contacts into two candidates, one for each side of the plane, so one's "palm
        on the other side" may hold what the other holds itself.  The walk makes such a way
        once: if the candidate that made it is given up, so is the way (its failures were on
        the same contacts)."""
        if self._makes_nothing(cand, spec):
            return None  # not worth finding its contacts
        held = self.held(cand, spec)
        if held is None:
            return None
        return (tuple(int(f) for f in held.faces), tuple(np.round(held.points, 6).ravel().tolist()),
                tuple(np.round(held.regions, 6).ravel().tolist()), round(held.leeway, 9),
                tuple(np.round(held.approach_from, 6).tolist()), tuple(round(t, 9) for t in spec.turns))

    def held(self, cand: ContactCandidate, spec: HoldSpec) -> ContactCandidate | None:
        """The contacts of ``cand`` held as ``spec`` says (cached per candidate, order, side
        and tilt, shared by the palm turns); None when the turned plane has no certified contacts.

        A finger order only swaps fingers over shared faces, so every order asks for the same
        faces in the same turned plane: the plane's contacts are found once and each order
        takes them in its own order, as in the unturned plane."""
        key = (id(cand),) + spec.key
        if key not in self._held:
            if spec.drawn:
                undrawn = self.held(cand, dataclasses.replace(spec, drawn=False))
                self._held[key] = None if undrawn is None else contacts_drawn_in(
                    self.scene, self.target, self.robot.fingertip_radius, undrawn)
            elif spec.side > 0 and spec.tilt == 0.0:
                self._held[key] = reordered(cand, spec.order)
            else:
                # The candidates that put the fingers on the same patches in other orders
                # ask for the same plane: its contacts are found once, for the patches in
                # increasing order, and each candidate takes them in its own.
                a = cand.towards_palm
                if spec.tilt:
                    a = rotate_about(a, cand.leeway_axis / np.linalg.norm(cand.leeway_axis), spec.tilt)
                distinct = len(set(cand.faces)) == len(cand.faces)
                faces = tuple(sorted(cand.faces)) if distinct else tuple(cand.faces)
                plane_key = (faces, tuple(np.round(a, 9).tolist()), spec.side)
                if plane_key not in self._in_plane:
                    nxt = contacts_in_plane(self.scene, self.target, self.robot.fingertip_radius, faces, a,
                                            a * spec.side)
                    if nxt is not None:
                        nxt.leeway = max(0.0, cand.leeway - abs(spec.tilt))
                        nxt.priority = cand.priority
                    self._in_plane[plane_key] = nxt
                found = self._in_plane[plane_key]
                if found is not None and distinct:
                    found = reordered(found, [faces.index(f) for f in cand.faces])
                self._held[key] = None if found is None else reordered(found, spec.order)
        return self._held[key]

    # ------------------------------------------------------------- tests
    def realise(self, cand: ContactCandidate, spec: HoldSpec, base_score: float) -> list[Realisation] | Rejection | None:
        """The palm turns and IK branches of one way to hold ``cand`` that pass the cheap
        tests, scored, or the rejection of the test that stopped the last of them; None when
        another spec with the same contacts already failed a test no palm turn can change, and
        for contacts drawn in unless a finger could not reach the same way's undrawn contacts
        (the way the specs' priors order it, that way comes first): drawing in is for fingers
        spread too wide, and elsewhere it would only repeat the same way's tests."""
        if self._makes_nothing(cand, spec):
            return None
        out = self._realise(cand, spec, base_score)
        if isinstance(out, Rejection) and out.code in TURN_INDEPENDENT:
            self._dead.add((id(cand),) + spec.key)
        return out

    def _makes_nothing(self, cand: ContactCandidate, spec: HoldSpec) -> bool:
        """Whether :meth:`realise` makes nothing of ``spec`` before any test (see there)."""
        if (id(cand),) + spec.key in self._dead:
            return True
        return spec.drawn and (id(cand),) + dataclasses.replace(spec, drawn=False).key not in self._out_of_finger_reach

    def _realise(self, cand: ContactCandidate, spec: HoldSpec, base_score: float) -> list[Realisation] | Rejection:
        held = self.held(cand, spec)
        label = spec.label()
        if held is None:
            none = ("drawn in along their regions, the contacts move less than a millimetre or are not certified"
                    if spec.drawn else "the turned grasp plane has no certified contacts")
            return Rejection("wrist", ResultCode.NO_CONTACTS, none, realisation=label)
        why = prune_reason(self.scene.object(self.target), held, self.hand, self.robot.fingertip_radius)
        if why:
            return Rejection("wrist", ResultCode.PRUNED, why, realisation=label)
        robot, hand = self.robot, self.hand
        base = base_score + spec.prior + W_REGION * (1 - min(1.0, held.smallest_region / max(self.best_region, 1e-12)))
        _, height = starting_palm_pose(held, hand)
        last: Rejection | None = None
        out: list[Realisation] = []
        for frac in HEIGHT_FRACTIONS:
            T_palm = hold_palm_pose(held, hand, 0.0, frac, height)
            reach = robot.wrist_reach_margin(self.T_base_world @ T_palm)  # the same for every palm turn
            if reach < 0:
                last = Rejection("wrist", ResultCode.OUT_OF_REACH, f"the wrist centre lies {-reach * 1000:.0f} mm outside the "
                                 "arm's workspace", realisation=label)
                continue
            for turn in spec.turns:
                T_palm = hold_palm_pose(held, hand, turn, frac, height)
                made = self._branches(held, spec, frac, turn, T_palm, reach, base)
                if isinstance(made, Rejection):
                    last = made
                    if made.code == ResultCode.NO_HAND_IK:
                        self._out_of_finger_reach.add((id(cand),) + spec.key)
                else:
                    out.extend(made)
            if out:  # lower first-joint planes only when the fingers cannot reach from this one
                return out
        return last or Rejection("wrist", ResultCode.INTERNAL, "no palm height or turn to try", realisation=label)

    def _branches(self, held: ContactCandidate, spec: HoldSpec, frac: float, turn: float, T_palm: np.ndarray,
                  reach: float, base: float) -> list[Realisation] | Rejection:
        robot = self.robot
        label = spec.label(turn)
        arms = robot.arm_ik(self.T_base_world @ T_palm, self.q_start[:6])
        if not arms:
            return Rejection("wrist", ResultCode.NO_IK, "no IK: the arm cannot put the wrist there within its joint limits",
                             realisation=label)
        T_palm_world = invert_transform(T_palm)
        tips = (T_palm_world[:3, :3] @ held.centres.T).T + T_palm_world[:3, 3]
        try:
            q_hand = robot.hand_ik(tips, self.q_start[6:])
        except NoIKSolutionError as exc:  # it names the finger
            return Rejection("wrist", ResultCode.NO_HAND_IK, f"no IK: {exc}", realisation=label)
        centre = T_palm[:3, 3] + T_palm[:3, 2] * hand_centre_height(self.hand)
        for obj in self.scene.objects:
            # A hand whose middle is inside another object (a palm under the table) is beyond
            # eq. 3.12, which moves the wrist only as far as the held fingertips allow.
            if obj.id != self.target and obj.solid.contains(centre[None])[0]:
                return Rejection("wrist", ResultCode.HAND_HITS_OBSTACLE, f"the middle of the hand is inside '{obj.id}'",
                                 realisation=label)
        out = []
        for b, q_arm in enumerate(arms):
            q0 = np.concatenate([q_arm, q_hand])
            # What eq. 3.12 will have to push out: its failures start from many contacts.
            touching = len(self.checker.contacts(q0, target=self.target))
            limit = float(np.min(np.minimum(q0 - robot.lower, robot.upper - q0)))
            score = (base + W_TURN * abs(turn) / math.radians(25)
                     + W_TRAVEL * float(np.linalg.norm(q_arm - self.q_start[:6]))
                     + W_LIMIT * max(0.0, 1 - limit / LIMIT_SCALE) + W_REACH * max(0.0, 1 - reach / REACH_SCALE)
                     + W_TOUCH * touching)
            out.append(Realisation(held, WristHold(turn, frac, b), q0, score, spec.label(turn, b)))
        return out


def hand_centre_height(hand: HandGeometry) -> float:
    """Height (m) above the palm origin of the middle of the closed hand: halfway up the fingers."""
    return hand.knuckle_height + 0.5 * hand.l1
