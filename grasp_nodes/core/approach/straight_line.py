"""The straight-line approach into the grasp (report 4.2) (layer: core).

The approach starts at the final configuration moved back by the approach distance
along the chosen direction.  Each of t steps moves the fingertip centres a constant
step along their straight lines to the contacts (eq. 4.1); a fingertip that would
enter the target instead follows the target's envelope (the target grown by a
nominal distance that shrinks to nothing at the contact), opening only along the
outward normal of its contact edge in the grasp plane.  The wrist point sits on the
line from the goal wrist point to the start's, as far out as the fingers reach, and
its orientation turns about a fixed axis k by an angle linear in that distance.
Any other collision is pushed out with eq. 3.12, the fingertips held.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..collision import CollisionChecker
from ..errors import NoIKSolutionError, ResultCode
from ..feasibility.ideal import HandGeometry
from ..feasibility.pushout import PushConfig, fingertip_centres, push_out
from ..geometry import invert_transform, transform
from ..params import param
from ..robot import FINGERS, RobotModel
from ..types import ContactCandidate, Rejection
from ..world import Scene
from .direction import APPROACH_DISTANCE, DirectionSearch, wrist_frame


def _rejected(code: int, reason: str) -> Rejection:
    return Rejection("approach", code, reason)


@dataclass
class ApproachConfig:
    distance: float = param(APPROACH_DISTANCE, "approach distance, m (the report: 5.5 in)", 0.02, 0.5)
    step: float = param(0.005, "fingertip motion per approach step, m (the 5 mm checking resolution)", 0.001, 0.02)
    envelope: float = 0.02  # m, nominal growth of the target's envelope
    direction_step_deg: float = 5.0
    push: PushConfig = field(default_factory=lambda: PushConfig(max_iterations=30))


@dataclass
class Approach:
    """``q`` (N, 15) from the approach start to the final grasp, checked at 5 mm of fingertip and
    wrist motion; the direction (theta, phi, unit vector); and per approach step: palm poses
    (S, 4, 4), distance remaining (m), fingertip centres (S, 3, 3), how far each finger opened
    (S, 3) and push-out iterations (S,)."""

    q: np.ndarray
    T_world_palm: np.ndarray
    theta: float
    phi: float
    direction: np.ndarray
    remaining: np.ndarray
    tips: np.ndarray
    opening: np.ndarray
    pushes: np.ndarray
    moved_origin: bool


def _axis_angle(R: np.ndarray) -> tuple[np.ndarray, float]:
    """Fixed axis k (3,) and angle (rad) of a rotation matrix (Craig's equivalent angle-axis)."""
    c = (np.trace(R) - 1) / 2
    angle = math.acos(max(-1.0, min(1.0, c)))
    k = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-6 or np.linalg.norm(k) < 1e-12:
        return np.array([0.0, 0.0, 1.0]), 0.0  # no rotation (an angle of pi never arises here)
    return k / np.linalg.norm(k), angle


def _rotation(k: np.ndarray, angle: float) -> np.ndarray:
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _outside_envelope(solid, p: np.ndarray, clearance: float, hull=None) -> float:
    """How far (m) p lies inside the target grown by ``clearance`` (<= 0: outside).

    ``hull`` (normals (F, 3), offsets (F,)): the convex hull of a non-convex target.  A point
    at least ``clearance`` outside one of its planes is that far from the target too, so it
    is outside without the distance to every triangle and the winding number (a third of
    the approach's tests on the evaluation meshes); the value returned is then an upper
    bound (<= 0), which is all the callers read: its sign."""
    if solid.is_convex():
        return float(np.min(solid.offsets + clearance - solid.normals @ p))
    if hull is not None:
        gap = float(np.max(hull[0] @ p - hull[1]))
        if gap >= clearance:
            return clearance - gap
    _, dist = solid.closest_points(p[None])
    if dist[0] < clearance:
        # Within the clearance of the surface, inside the solid or out: inside the envelope
        # either way, without the winding number (the value is then clearance - dist > 0).
        return float(clearance - dist[0])
    inside = solid.contains(p[None])[0]
    return float(clearance + dist[0]) if inside else float(clearance - dist[0])


def open_around(solid, tip: np.ndarray, outward: np.ndarray, clearance: float, limit: float = 0.2,
                hull=None) -> float | None:
    """Smallest opening (m) along ``outward`` that puts the tip outside the envelope, or None
    when even ``limit`` does not (the finger cannot open wide enough).  ``hull``: see
    _outside_envelope."""
    if _outside_envelope(solid, tip, clearance, hull) <= 0:
        return 0.0
    if _outside_envelope(solid, tip + limit * outward, clearance, hull) > 0:
        return None
    lo, hi = 0.0, limit
    for _ in range(30):
        mid = (lo + hi) / 2
        if _outside_envelope(solid, tip + mid * outward, clearance, hull) > 0:
            lo = mid
        else:
            hi = mid
    return hi


def plan_approach(robot: RobotModel, scene: Scene, checker: CollisionChecker, object_id: str, final_state: np.ndarray,
                  cand: ContactCandidate, config: ApproachConfig | None = None,
                  direction: tuple[float, float] | None = None) -> Approach | Rejection:
    """The approach into the final grasp final_state (15,) holding ``cand``, or why there is none.

    ``direction`` (theta, phi) in rad overrides the search for a clear direction.
    """
    cfg = config or ApproachConfig()
    hand = HandGeometry.of(robot)
    frame = wrist_frame(robot, scene.T_world_base, final_state)
    search = DirectionSearch(scene, frame, cfg.distance)
    if direction is None:
        found = search.search(cfg.direction_step_deg)
        if found is None:
            return _rejected(ResultCode.NO_DIRECTION, "no clear approach direction: the hand cylinder meets an object in "
                             "every direction up to 90 degrees")
        theta, phi, d, _clear = found
    else:
        theta, phi = direction
        d = frame.direction(theta, phi)
    T_wb = scene.T_world_base
    T = robot.fk(final_state)
    T_palm_goal = T_wb @ T[robot.link_index["palm"]]
    goal_tips = fingertip_centres(robot, T_wb, T)
    # Outward directions in which each finger may open: its contact edge's normal in the grasp plane.
    a = cand.plane_normal / np.linalg.norm(cand.plane_normal)
    outward_rows = []
    for n_in in cand.normals:
        m = -n_in - (-n_in @ a) * a
        outward_rows.append(m / np.linalg.norm(m) if np.linalg.norm(m) > 1e-9 else -n_in)
    outward = np.array(outward_rows)
    solid = scene.object(object_id).solid
    hull = None if solid.is_convex() else checker.hull_planes(object_id)
    offset_palm = cfg.distance * d
    T_palm_start = T_palm_goal.copy()
    T_palm_start[:3, 3] += offset_palm
    k_axis, total_angle = _axis_angle(T_palm_start[:3, :3] @ T_palm_goal[:3, :3].T)
    w_dir = offset_palm / np.linalg.norm(offset_palm)
    w_len = float(np.linalg.norm(offset_palm))
    steps = max(1, int(math.ceil(cfg.distance / cfg.step)))
    # Second joints of the fingers in the palm frame, and how far the final grasp stretches them.
    knuckles2 = np.array([robot.fingers[f].T_palm_base[:3, 3] + robot.fingers[f].l1 * robot.fingers[f].T_palm_base[:3, 2]
                          for f in FINGERS])
    T_pw = invert_transform(T_palm_goal)
    final_local = (T_pw[:3, :3] @ goal_tips.T).T + T_pw[:3, 3]
    extension = float(np.max(np.linalg.norm(final_local - knuckles2, axis=1)))
    tracked = [*robot.fingertip_link_indices.tolist(), robot.link_index["palm"]]

    def place(k: int, steps: int, q_ref: np.ndarray):
        """Approach step k of ``steps``: (q (15,), fingertip and palm transforms (4, 4, 4) in
        the world, how far each finger opened (3,), push-out iterations), or the Rejection."""
        s = k / steps  # fraction of the way to the contacts
        mm = f"{(1 - s) * cfg.distance * 1000:.0f} mm"  # how far before the contact
        tips = goal_tips + (1 - s) * offset_palm  # eq. 4.1: constant velocity towards the contacts
        opened = np.zeros(3)
        if k < steps:
            clearance = robot.fingertip_radius + cfg.envelope * (1 - s)
            for i in range(3):
                o = open_around(solid, tips[i], outward[i], clearance, limit=hand.reach, hull=hull)
                if o is None:
                    return _rejected(ResultCode.FINGER_CANNOT_OPEN, f"the {FINGERS[i]} finger cannot open wide "
                                     f"enough to pass the target ({mm} before the contact)")
                opened[i] = o
                tips[i] = tips[i] + o * outward[i]
        # Wrist point: on the line from the goal wrist point towards the start's, fully extended.
        q_step, _lam = _place_hand(robot, T_wb, T_palm_goal, w_dir, w_len, k_axis, total_angle, tips, hand,
                                   q_ref, (1 - s) * w_len, knuckles2, extension)
        if q_step is None:
            return _rejected(ResultCode.APPROACH_NO_IK, f"no IK for the hand {mm} before the contact")
        n_push = 0
        if checker.contacts(q_step, target=object_id):
            res = push_out(robot, checker, q_step, tips, object_id, cfg.push)
            n_push = res.iterations
            if not res.free:
                return _rejected(ResultCode.APPROACH_COLLIDES, f"{mm} before the contact: {res.why_not_free()}")
            q_step = res.q
        if k < steps and checker.fingertip_contacts(q_step, object_id):
            return _rejected(ResultCode.APPROACH_TOUCHES, f"a fingertip touches the target {mm} before its contact")
        return q_step, T_wb @ robot.fk(q_step)[tracked], opened, n_push

    def build(steps: int, final: bool):
        """The approach at ``steps`` steps, each segment checked as soon as it is made; None
        when a coarse build (not ``final``) should give way to a finer one: a fingertip or
        the wrist moved more than two steps' length between constructed points, or a
        segment failed its check (the finer steps bend round the envelope more closely).

        The steps are made from the contacts outwards, each IK seeded by the step nearer the
        grasp: where the fingers close round the target is where approaches fail, and there
        a failure costs a few steps instead of the whole approach."""
        placed: list = [None] * (steps + 1)
        segments: list = [None] * steps
        q_ref = final_state
        for k in range(steps, -1, -1):
            step = place(k, steps, q_ref)
            if isinstance(step, Rejection):
                return step
            placed[k] = step
            if k < steps:
                q_next, T_next = placed[k + 1][0], placed[k + 1][1]
                if not final and np.linalg.norm(step[1][:, :3, 3] - T_next[:, :3, 3], axis=1).max() > 2 * cfg.step:
                    return None
                # The last step is the grasp itself.
                seg = densify_segment(robot, checker, object_id, step[0], final_state if k + 1 == steps else q_next,
                                      cfg.step)
                if isinstance(seg, Rejection):
                    return None if not final else seg
                segments[k] = seg
            q_ref = step[0]
        dense = [placed[0][0]] + [q for seg in segments for q in seg]
        remaining = [(1 - k / steps) * cfg.distance for k in range(steps + 1)]
        return (np.array(dense), [p[1][3] for p in placed], [p[1][:3, :3, 3] for p in placed], [p[2] for p in placed],
                [p[3] for p in placed], remaining)

    # The far end first, seeded by the grasp as the steps nearer it will be: an arm that
    # cannot reach the start fails at once.  (The builds place it again, seeded by the step
    # next to it.)
    far_end = place(0, steps, final_state)
    if isinstance(far_end, Rejection):
        return far_end
    if _branch_left_behind(robot, T_wb, final_state, far_end[0], T_palm_goal, w_dir, w_len, k_axis, total_angle,
                           cfg.step):
        return _rejected(ResultCode.APPROACH_NO_IK, "the arm's shoulder and elbow branch of the grasp cannot reach "
                         "the approach's start within the joint limits: no continuous IK along the way in")
    # Finer steps where the fingertips bend round the envelope, until no fingertip or the wrist
    # moves more than two steps' length between constructed points (the checked
    # interpolation covers the rest).
    built = build(steps, final=False)
    if built is None:
        built = build(2 * steps, final=True)
    if isinstance(built, Rejection):
        return built
    dense, palms, tips_log, openings, pushes, remaining = built
    return Approach(dense, np.array(palms), theta, phi, d, np.array(remaining), np.array(tips_log),
                    np.array(openings), np.array(pushes), search.moved_origin)


# How far (m) the wrist centre must keep from where the arm's IK branches meet, at points of
# its way in half a step apart, for the branches to be told apart all along it.
SHEET_CLEARANCE = 0.01


def _branch_left_behind(robot: RobotModel, T_wb: np.ndarray, final_state: np.ndarray, q_far: np.ndarray,
                        T_palm_goal: np.ndarray, w_dir: np.ndarray, w_len: float, k_axis: np.ndarray,
                        total_angle: float, step: float) -> bool:
    """Whether no continuous arm motion joins the grasp final_state (15,) to the approach's
    far end: the far end q_far (15,), placed by the IK solution nearest the grasp, is on
    another shoulder or elbow branch, none of the far end's solutions within the limits is on
    the grasp's, and the wrist centre passes no point where two branches meet on the palm's
    way in (the palm, which is the flange, anywhere on its line from T_palm_goal (4, 4) in
    the world, :func:`_palm_on_line`).

    The arm's solutions along that way then lie on separate continuous sheets, one per
    branch, and the grasp's sheet leaves the joint limits before the far end: every approach
    would jump between sheets somewhere on the way in (each step's IK nearest the one before),
    which the checked interpolation refuses after building most of the approach twice.  Over
    the everyday items all 29 approaches whose far end was so ended that way (0 of 110 on the
    evaluation meshes had such a far end)."""
    sheet = robot.arm_sheet(final_state[:6])
    if robot.arm_sheet(q_far[:6]) == sheet:
        return False
    if any(robot.arm_sheet(q) == sheet for q in robot.arm_ik(robot.arm_fk(q_far[:6]))):
        return False
    T_base_world = invert_transform(T_wb)
    d6 = float(robot.dh_d[5])  # the wrist centre lies d6 behind the flange along its z axis
    # Points half a step apart along the palm's line, and as close along the wrist's turn.
    n = max(2, int(math.ceil(2 * (w_len + abs(d6) * abs(total_angle)) / step)) + 1)
    for lam in np.linspace(0.0, w_len, n):
        R, origin = _palm_on_line(T_palm_goal, w_dir, w_len, k_axis, total_angle, lam)
        centre = origin - d6 * R[:, 2]
        p = T_base_world[:3, :3] @ centre + T_base_world[:3, 3]
        if robot.sheet_margin(p, sheet[0]) < SHEET_CLEARANCE:
            return False  # near a singularity the sheets may join: leave it to the build
    return True


def _palm_on_line(T_palm_goal: np.ndarray, w_dir: np.ndarray, w_len: float, k_axis: np.ndarray, total_angle: float,
                  lam: float) -> tuple[np.ndarray, np.ndarray]:
    """The palm's rotation (3, 3) and origin (3,) in the world lam (m, 0 to w_len) out along its
    line of the way in: from the grasp's T_palm_goal (4, 4) moved lam along w_dir (3,) and
    turned lam / w_len of total_angle (rad) about k_axis (3,)."""
    m = lam / w_len if w_len > 0 else 0.0
    return _rotation(k_axis, m * total_angle) @ T_palm_goal[:3, :3], T_palm_goal[:3, 3] + lam * w_dir


def _place_hand(robot, T_wb, T_palm_goal, w_dir, w_len, k_axis, total_angle, tips, hand, q_ref, lam0,
                knuckles2, extension):
    """All 15 joints with the fingertips at ``tips`` and the palm on its line, as far out as the
    fingers reach (bisection on the distance along the line)."""
    T_base_world = invert_transform(T_wb)

    def solve(lam):
        T_palm = transform(*_palm_on_line(T_palm_goal, w_dir, w_len, k_axis, total_angle, lam))
        T_palm_world = invert_transform(T_palm)
        local = (T_palm_world[:3, :3] @ tips.T).T + T_palm_world[:3, 3]
        # "Fully extended" as in the final grasp: no finger further from its second joint than
        # there, so the last step does not snap the fingers from stretched to bent.
        if np.max(np.linalg.norm(local - knuckles2, axis=1)) > extension + 1e-9:
            return None
        try:
            q_hand = robot.hand_ik(local, q_ref[6:])
        except NoIKSolutionError:  # this far out a finger cannot reach
            return None
        arms = robot.arm_ik(T_base_world @ T_palm, q_ref[:6])
        return np.concatenate([arms[0], q_hand]) if arms else None

    q = solve(w_len)
    if q is not None:
        return q, w_len
    # Where the palm keeps the final hand shape the fingers certainly reach; from there outwards.
    lo, best = None, None
    for delta in (0.0, -0.005, 0.005, -0.01, 0.01, -0.02, 0.02, -0.04):
        lam = min(max(lam0 + delta, 0.0), w_len)
        best = solve(lam)
        if best is not None:
            lo = lam
            break
    if best is None:
        return None, 0.0
    hi = w_len
    while hi - lo > PLACE_TOLERANCE:
        mid = (lo + hi) / 2
        q = solve(mid)
        if q is not None:
            lo, best = mid, q
        else:
            hi = mid
    return best, lo


def densify_segment(robot: RobotModel, checker: CollisionChecker, object_id: str, a: np.ndarray, b: np.ndarray,
                    resolution: float) -> list[np.ndarray] | Rejection:
    """Joint-space interpolation from approach step a to b (15,) so no link origin (every
    finger joint, the fingertip centres, the palm and the arm's joints) moves more than
    ``resolution`` between checked points: the configurations after a, up to and including
    b.  Every inserted point is checked (a fingertip grazing its target by under 1 mm between
    two envelope points is not a collision).

    The fingertips and the palm alone are not enough: a finger that flips its elbow between
    two steps keeps its tip in place while its links sweep through whatever is beside it (a
    post of a cage, 12 mm thick, went unseen that way).
    """
    T_wb = checker.T_world_base

    def points(q):
        return (T_wb @ robot.fk(q))[:, :3, 3]  # (L, 3) every link's origin

    n = 1
    while True:
        qs = [a + (b - a) * t for t in np.linspace(0, 1, n + 1)]
        P = np.array([points(q) for q in qs])
        # Where the links are at the checked points does not bound where they go between
        # them when a joint turns far: a wrist turned over (joint 4 and 6 by pi, joint 5 to
        # minus itself) puts the hand back where it was, so the ends alone look still.
        if (np.linalg.norm(np.diff(P, axis=0), axis=2).max() <= resolution
                and np.abs(b - a).max() / n <= MAX_JOINT_STEP):
            break
        if n >= MAX_SEGMENT_SPLITS:
            # The arm went to another IK branch between two steps (a wrist turned over near
            # its singularity): the hand is in nearly the same place at both, but in between
            # it swings round, through whatever is near.  No such segment is taken unchecked.
            j = int(np.argmax(np.abs(b - a)))
            return _rejected(ResultCode.APPROACH_NO_IK,
                             f"the arm changes IK branch between approach steps ({robot.joint_names[j]} moves "
                             f"{abs(b[j] - a[j]):.2f} rad): no continuous IK along the way in")
        n *= 2
    tip_gaps = [checker.fingertip_gaps(q, object_id)[0] for q in qs]  # each configuration once
    for q, g in zip(qs[1:-1], tip_gaps[1:-1]):
        # Sliding in along the envelope a fingertip may graze its target; closing on the
        # contacts, touching is the point.  Pressing into it (over 1 mm) is a collision.
        hit = [(c.depth, c.link, c.other) for c in checker.contacts(q, target=object_id)]
        hit += [(-gap, link, object_id) for gap, link in zip(g, checker.tip_links) if -gap > GRAZE]
        if hit:
            depth, link, other = max(hit)
            return _rejected(ResultCode.APPROACH_COLLIDES,
                             f"a point between approach steps collides ({link} with {other}, {depth * 1000:.1f} mm)")
    gaps = [g.min() for g in tip_gaps]
    out: list[np.ndarray] = []
    tips = robot.fingertip_link_indices
    for k, (q0, q1) in enumerate(zip(qs[:-1], qs[1:])):
        fine = _grazing_refined(checker, object_id, q0, q1, min(gaps[k], gaps[k + 1]),
                                float(np.linalg.norm(P[k + 1, tips] - P[k, tips], axis=1).max()))
        if isinstance(fine, Rejection):
            return fine
        out.extend(fine)
        out.append(q1)
    return out


# m along the palm's line: how close the bisection for the farthest palm the fingers reach
# gets (25 halvings of a 14 cm line went to 4 nm; a hundredth of a millimetre is far below
# the 5 mm between approach points and the 1 mm a fingertip may graze).
PLACE_TOLERANCE = 1e-5
# A segment between approach steps is split at most this many times; one whose links still
# move more than the resolution between checked points is refused (no link can go unchecked).
MAX_SEGMENT_SPLITS = 64
MAX_JOINT_STEP = 0.1  # rad between checked points (an approach step turns a joint by about 0.01)
GRAZE = 1e-3  # m: how far a fingertip sliding along its target may press into it
GRAZE_STEP = 5e-4  # m of fingertip motion between the points checked where a fingertip grazes


def _grazing_refined(checker, object_id: str, q0: np.ndarray, q1: np.ndarray, gap: float, move: float) -> list | Rejection:
    """Configurations strictly between q0 and q1 (15,) that bound how far a fingertip can sink
    into the target between them; empty where no fingertip comes near it.  ``gap`` (m) is
    the smaller of the two ends' least fingertip gaps, ``move`` (m) the largest fingertip
    motion between them.

    The signed distance to a surface changes no faster than the point moves, so between two
    points d apart whose gaps are g0 and g1 a sphere sinks at most min(g0, g1) - d / 2 past
    its surface.  Where that could pass GRAZE the segment is checked at GRAZE_STEP of
    fingertip motion, each point to within GRAZE - GRAZE_STEP / 2 so that the whole segment
    stays within GRAZE.
    """
    if gap - move / 2 >= -GRAZE:
        return []
    n = max(2, int(math.ceil(move / GRAZE_STEP)))
    inner = [q0 + (q1 - q0) * t for t in np.linspace(0, 1, n + 1)[1:-1]]
    for q in inner:
        g = checker.fingertip_gaps(q, object_id)[0]
        if g.min() < -(GRAZE - GRAZE_STEP / 2):
            return _rejected(ResultCode.APPROACH_COLLIDES,
                             f"a fingertip presses {-g.min() * 1000:.1f} mm into the target between approach steps")
        if checker.contacts(q, target=object_id):
            return _rejected(ResultCode.APPROACH_COLLIDES, "a point between approach steps collides")
    return inner
