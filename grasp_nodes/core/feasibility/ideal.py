"""The ideal grasp (report 3.1, 3.2): pruning and the starting wrist configuration (layer: core).

The palm frame is the flange frame: its z axis points from the palm towards the
fingertips, and the first joints of the fingers lie on a circle about that axis
in the palm's top plane.  A starting wrist configuration puts that plane parallel
to the grasp plane, its circle concentric with the circle through the fingertip
centres, turns it so the signed angles between the rays to the contacts and the
rays to the projected first joints sum to zero, and backs it off as far as the
fingers reach.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from itertools import permutations

import numpy as np

from ..errors import NoIKSolutionError, ResultCode
from ..geometry import cross3, invert_transform, transform
from ..robot import FINGERS, RobotModel
from ..types import ContactCandidate, Rejection
from ..world import SceneObject

_X, _Y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
REACH_FRACTION = 0.95  # of l2 + l3: a fully stretched finger is singular for the push-out


@dataclass
class HandGeometry:
    """What the wrist placement needs of the hand, read from the robot model.

    knuckles (3, 3): first joints of left, right, thumb in the palm frame;
    l1, reach (m): joint 1 to joint 2 along the palm axis, and the usable reach of links 2 and 3.
    """

    knuckles: np.ndarray
    l1: float
    reach: float

    @classmethod
    def of(cls, robot: RobotModel) -> HandGeometry:
        f = robot.fingers
        return cls(np.array([f[n].T_palm_base[:3, 3] for n in FINGERS]), f["left"].l1,
                   REACH_FRACTION * (f["left"].l2 + f["left"].l3))

    @property
    def knuckle_height(self) -> float:
        """Height of the first-joint plane above the palm origin, m."""
        return float(self.knuckles[:, 2].mean())

    @property
    def palm_to_tip(self) -> float:
        """How far beyond the first-joint plane the fingertip centres reach, m."""
        return self.l1 + self.reach


def circle_through(points: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, float]:
    """Centre (3,) and radius of the circle through three points (3, 3) in a plane with ``normal``."""
    a, b, c = points
    ab, ac = b - a, c - a
    n = cross3(ab, ac)
    if np.linalg.norm(n) < 1e-12:  # collinear: the centre of the longest chord
        pairs = [(a, b), (a, c), (b, c)]
        p, q = max(pairs, key=lambda pq: np.linalg.norm(pq[0] - pq[1]))
        return (p + q) / 2, float(np.linalg.norm(p - q) / 2)
    centre = a + (cross3(n, ab) * (ac @ ac) + cross3(ac, n) * (ab @ ab)) / (2 * (n @ n))
    return centre, float(np.linalg.norm(centre - a))


def object_extent_towards_palm(obj: SceneObject, cand: ContactCandidate) -> float:
    """How far the object reaches beyond the fingertip centres' plane towards the palm, m (3.1)."""
    h0 = float(np.mean(cand.points @ cand.approach_from))
    return float((obj.solid.vertices @ cand.approach_from).max() - h0)


def prune_reason(obj: SceneObject, cand: ContactCandidate, hand: HandGeometry, radius: float) -> str | None:
    """Why the candidate cannot be enclosed by the hand (fig. 3.1), or None."""
    extent = object_extent_towards_palm(obj, cand)
    room = hand.palm_to_tip - radius
    if extent > room:
        return (f"pruned: the object reaches {extent * 1000:.0f} mm beyond the contacts towards the palm, "
                f"more than the {room * 1000:.0f} mm from palm to fingertips")
    return None


def _turn(cand_centres: np.ndarray, approach_from: np.ndarray, hand: HandGeometry):
    """Palm axes (e1, e2, z), circle centre and the turn theta of step 3, with the residual angles."""
    a = approach_from / np.linalg.norm(approach_from)
    z = -a
    centre, _ = circle_through(cand_centres, a)
    e1 = cross3(z, _X if abs(z[0]) < 0.9 else _Y)
    e1 /= np.linalg.norm(e1)
    e2 = cross3(z, e1)
    d = cand_centres - centre
    phi = np.arctan2(d @ e2, d @ e1)
    psi0 = np.arctan2(hand.knuckles[:, 1], hand.knuckles[:, 0])
    diff = phi - psi0
    theta = float(np.angle(np.exp(1j * diff).sum()))
    theta += float(np.mean((diff - theta + math.pi) % (2 * math.pi) - math.pi))
    residual = (diff - theta + math.pi) % (2 * math.pi) - math.pi
    return e1, e2, z, centre, theta, residual


def reordered(cand: ContactCandidate, order) -> ContactCandidate:
    """The candidate with its rows taken in ``order``: finger i holds contact order[i]."""
    if tuple(order) == (0, 1, 2):
        return cand
    o = list(order)
    return dataclasses.replace(cand, faces=(cand.faces[o[0]], cand.faces[o[1]], cand.faces[o[2]]), points=cand.points[o],
                               centres=cand.centres[o], normals=cand.normals[o], regions=cand.regions[o],
                               region_sizes=cand.region_sizes[o], effective_friction=cand.effective_friction[o])


def finger_orders(cand: ContactCandidate, hand: HandGeometry) -> list[tuple[int, ...]]:
    """Orders that swap fingers over shared faces only (other orders are other candidates),
    the one whose contacts lie nearest their fingers' rays first."""
    orders = {p for p in permutations(range(3)) if all(cand.faces[p[i]] == cand.faces[i] for i in range(3))}

    def cost(p):
        return float(np.sum(_turn(cand.centres[list(p)], cand.approach_from, hand)[5] ** 2))

    return sorted(orders, key=lambda p: (round(cost(p), 12), p != (0, 1, 2), p))


def uncrossed(cand: ContactCandidate, hand: HandGeometry) -> ContactCandidate:
    """The candidate with fingers that share a face swapped when that brings each contact
    closer to its finger's ray (stability does not care which finger is which)."""
    return reordered(cand, finger_orders(cand, hand)[0])


def starting_palm_pose(cand: ContactCandidate, hand: HandGeometry, height: float | None = None,
                       turn: float = 0.0) -> tuple[np.ndarray, float]:
    """T_world_palm (4, 4) of the ideal grasp for the candidate's fingertip centres, and the
    height (m) of the first-joint plane above the grasp plane (step 4: as far as the fingers reach).

    ``turn`` (rad) turns the palm about its axis away from step 3's turn: another way for
    the same fingers to hold the same contacts, the knuckles elsewhere on their circle.
    """
    a = cand.approach_from / np.linalg.norm(cand.approach_from)
    # Steps 1-3: palm axis along the grasp plane normal through the contact circle's centre,
    # turned so the signed angles between the rays to contacts and to knuckles sum to zero.
    # The walk places one candidate's palm at several heights and turns: steps 1-3 once.
    key = (cand.centres.tobytes(), a.tobytes(), hand.knuckles.tobytes())
    cached = cand.__dict__.get("_palm_turn")
    if cached is None or cached[0] != key:
        cached = (key, _turn(cand.centres, a, hand))
        cand.__dict__["_palm_turn"] = cached
    e1, e2, z, centre, theta, _ = cached[1]
    theta += turn
    d = cand.centres - centre
    x = math.cos(theta) * e1 + math.sin(theta) * e2
    y = cross3(z, x)
    R = np.column_stack([x, y, z])
    if height is None:
        # Step 4: the largest height at which every finger reaches its contact.
        kn = (R @ hand.knuckles.T).T  # knuckle offsets in world, about the palm origin
        lateral = []
        for i in range(3):
            k_plane = kn[i] - (kn[i] @ z) * z
            c_plane = d[i] - (d[i] @ z) * z
            lateral.append(np.linalg.norm(c_plane - k_plane))
        lat = max(lateral)
        if lat >= hand.reach:
            height = hand.l1
        else:
            height = hand.l1 + math.sqrt(hand.reach ** 2 - lat ** 2)
    origin = centre + (height + hand.knuckle_height) * a
    return transform(R, origin), float(height)


def hold_palm_pose(cand: ContactCandidate, hand: HandGeometry, turn: float = 0.0, fraction: float = 1.0,
                   height: float | None = None) -> np.ndarray:
    """T_world_palm (4, 4) of one way to place the hand: the palm turned ``turn`` (rad) from
    step 3's turn, its first-joint plane ``fraction`` of the way from l1 to step 4's height of
    the unturned palm (``height``, m, when already known).  The height does not depend on the
    turn, so neither does the wrist centre: one workspace test serves every turn.  The
    cheap tests and the wrist stage both place the hand with this."""
    if height is None:
        _, height = starting_palm_pose(cand, hand)
    h = height if fraction == 1.0 else hand.l1 + fraction * (height - hand.l1)
    return starting_palm_pose(cand, hand, height=h, turn=turn)[0]


def ik_for_palm(robot: RobotModel, T_world_base: np.ndarray, T_world_palm: np.ndarray, centres: np.ndarray,
                q_ref: np.ndarray, branch: int = 0) -> tuple[np.ndarray | None, Rejection | None]:
    """All 15 joints putting the palm at T_world_palm and the fingertip centres (3, 3) on their
    contacts: the ``branch``-th Puma IK solution nearest ``q_ref`` (15,), finger IK nearest the
    open hand.  (q, None) or (None, the rejection)."""
    T_base_palm = invert_transform(T_world_base) @ T_world_palm
    arms = robot.arm_ik(T_base_palm, q_ref[:6])
    if not arms:
        return None, Rejection("wrist", ResultCode.NO_IK, "no IK: the arm cannot put the wrist there within its joint limits")
    if branch >= len(arms):
        return None, Rejection("wrist", ResultCode.NO_IK, f"no IK: the arm has {len(arms)} solutions within its joint "
                               f"limits here, not a branch {branch}")
    T_palm_world = invert_transform(T_world_palm)
    tips = (T_palm_world[:3, :3] @ centres.T).T + T_palm_world[:3, 3]
    try:
        hand = robot.hand_ik(tips, q_ref[6:])
    except NoIKSolutionError as exc:  # it names the finger
        return None, Rejection("wrist", ResultCode.NO_HAND_IK, f"no IK: {exc}")
    return np.concatenate([arms[branch], hand]), None
