"""Pushing the robot out of collision with its fingertips held (report 3.3, eq. 3.12) (layer: core).

Joints are springs of stiffness K about the current configuration; each contact
point pushes its link with a force of constant magnitude along the contact normal
(the object's face normal for a contact on an object face, the negated robot face
normal for one on a robot face: FCL's normal from the other body to the link is
both); joints within ``cutoff`` of a limit feel c (d_o / d_j)^2 away from it.  One
step moves all 15 joints by

    dtheta = K^-1 tau_ext + K^-1 J^T (J K^-1 J^T)^-1 (dx_tips - J K^-1 tau_ext)

with J the (9, 15) Jacobian of the three fingertip centres and dx_tips the
correction of the fingertip drift left by earlier steps.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from ..collision import CollisionChecker
from ..geometry import invert_transform, rpy_from_matrix
from ..params import param
from ..robot import FINGERS, RobotModel

STALL_STIFFNESS = 2.5  # the stiffness factor at which the stall test's counts hold (see push_out)


@dataclass
class PushConfig:
    """Tunables of the push-out, SI units."""

    stiffness: float = param(2.5, "joint stiffness factor of eq. 3.12 (K = stiffness * base_stiffness * I)", 0.1, 1000.0)
    base_stiffness: float = 1.0  # N m / rad per unit stiffness factor
    force: float = 1.0  # N per contact point
    limit_weight: float = 0.5  # c_j, N m
    limit_cutoff: float = 0.1  # d_o, rad
    max_iterations: int = param(60, "push-out iterations before giving up", 1, 10000)
    damping: float = 1e-6  # added to J K^-1 J^T only when it is nearly singular (a stretched finger)
    max_step: float = 0.1  # rad: a step larger than this is scaled down (eq. 3.12 assumes small motions)
    stall_window: int = param(12, "push-out gives up once the deepest penetration has fallen by less than "
                                  "stall_fraction over this many iterations (0: only the iteration limit)", 0, 10000)
    stall_fraction: float = 0.1
    stall_after: int = 20  # iterations before the stall test applies: a stiff push can start slowly


@dataclass
class Iteration:
    """What one step saw before it moved: contacts on the arm and on each finger, the
    fingertip error (root sum of squares, m), the palm position (3,) and its yaw, pitch, roll
    (rad), the deepest penetration among the contacts (m) and the scene objects touched."""

    arm_contacts: int
    finger_contacts: dict[str, int]
    tip_error: float
    wrist_position: np.ndarray
    wrist_ypr: np.ndarray
    depth: float = 0.0
    objects: frozenset[str] = frozenset()


@dataclass
class PushResult:
    """Where the push-out ended: ``q`` (15,), whether it is ``free`` of collision, what each
    step saw, and whether it gave up early because it had stopped making progress."""

    q: np.ndarray
    free: bool
    history: list[Iteration] = field(default_factory=list)
    stalled: bool = False

    @property
    def iterations(self) -> int:
        return len(self.history)

    @property
    def touching(self) -> frozenset[str]:
        """The scene objects the robot touched where the push-out ended (its last step)."""
        return self.history[-1].objects if self.history else frozenset()

    def why_not_free(self) -> str:
        """Why it ended in collision, for a rejection's reason."""
        h = self.history[-1]
        moved = self.iterations - 1  # the last step saw the collision and did not move
        where = f"{h.arm_contacts} arm and {sum(h.finger_contacts.values())} finger contacts"
        if h.objects:
            where += " on " + ", ".join(f"'{o}'" for o in sorted(h.objects))
        if self.stalled:
            return f"still colliding after {moved} iterations, {h.depth * 1000:.1f} mm deep and no longer falling ({where})"
        return f"still colliding after {moved} iterations ({where})"


def fingertip_centres(robot: RobotModel, T_world_base: np.ndarray, T_links: np.ndarray) -> np.ndarray:
    """World positions (3, 3) of the fingertip centres from an FK result."""
    return (T_world_base @ T_links[robot.fingertip_link_indices])[:, :3, 3]


@functools.cache
def _finger_of(link: str) -> str | None:
    for f in FINGERS:
        if link.startswith(f + "_"):
            return f
    return None


def _rotated(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R (3, 3) applied to each row of v (n, 3): the same products and sums, rounding
    included, as ``R @ v[i]`` row by row (``v @ R.T`` would round otherwise)."""
    return (R[None] @ v[:, :, None])[:, :, 0]


def step(robot: RobotModel, checker: CollisionChecker, q: np.ndarray, target_centres: np.ndarray, target: str,
         cfg: PushConfig) -> tuple[np.ndarray, Iteration, bool]:
    """One iteration of eq. 3.12 from q (15,); returns (new q, what it saw, whether it was free)."""
    T_world_base = checker.T_world_base
    R_base_world = invert_transform(T_world_base)
    T = robot.fk(q)
    contacts = checker.contacts(q, target=target, T_links=T)
    tips = fingertip_centres(robot, T_world_base, T)
    dx = (target_centres - tips).ravel()
    T_palm = T_world_base @ T[robot.link_index["palm"]]
    counts = {f: 0 for f in FINGERS}
    arm = 0
    for c in contacts:
        f = _finger_of(c.link)
        if f is None:
            arm += 1
        else:
            counts[f] += 1
    record = Iteration(arm, counts, float(np.linalg.norm(dx)), T_palm[:3, 3].copy(), rpy_from_matrix(T_palm[:3, :3])[::-1],
                       max((c.depth for c in contacts), default=0.0),
                       frozenset(c.other for c in contacts if not c.self_collision))
    if not contacts:
        return q, record, True
    # External torques: contact forces through the link Jacobians (eq. 3.2) ...  A contact
    # between two robot links pushes both, the other one the opposite way.
    Rb = R_base_world[:3, :3]
    pushed: list[tuple[int, int, float]] = []  # per pushed link: its contact, its index, the force's sign
    for k, c in enumerate(contacts):
        pushed.append((k, robot.link_index[c.link], 1.0))
        if c.self_collision:
            pushed.append((k, robot.link_index[c.other], -1.0))
    rows = [k for k, _, _ in pushed]
    links = np.array([i for _, i, _ in pushed])
    signs = np.array([s for _, _, s in pushed])
    points = _rotated(Rb, np.array([c.point for c in contacts]))[rows] + R_base_world[:3, 3]
    forces = _rotated(Rb, cfg.force * np.array([c.normal for c in contacts]))[rows] * signs[:, None]
    # One Jacobian call for the contact points and the fingertip centres (n + 3, 3, 15).
    tip_idx = robot.fingertip_link_indices
    J_all = robot.point_jacobians(T, np.concatenate([links, tip_idx]), np.concatenate([points, T[tip_idx, :3, 3]]))
    tau = np.einsum("nkj,nk->j", J_all[:len(links)], forces)
    # ... and the joint-limit torques of eq. 3.3, inside the cutoff d_o.
    d_lo, d_hi = q - robot.lower, robot.upper - q
    near_lo = d_lo < cfg.limit_cutoff
    near_hi = d_hi < cfg.limit_cutoff
    tau[near_lo] += cfg.limit_weight * (cfg.limit_cutoff / np.maximum(d_lo[near_lo], 1e-3)) ** 2
    tau[near_hi] -= cfg.limit_weight * (cfg.limit_cutoff / np.maximum(d_hi[near_hi], 1e-3)) ** 2
    Kinv = np.full(15, 1.0 / (cfg.stiffness * cfg.base_stiffness))
    Jt = (Rb.T @ J_all[len(links):]).reshape(9, 15)  # fingertip velocities in the world frame
    JKJ = (Jt * Kinv) @ Jt.T
    # JKJ is symmetric positive semi-definite: its condition number is that of its eigenvalues.
    eig = np.linalg.eigvalsh(JKJ)
    if not eig[0] > eig[-1] * 1e-8:
        # Damping biases the fingertip motion, so it is used only where the exact
        # solve would blow up; elsewhere the drift falls as 1/K^2 as in fig. 3.7.
        JKJ = JKJ + cfg.damping * np.eye(9)
    free_motion = Kinv * tau
    dtheta = free_motion + (Kinv[:, None] * Jt.T) @ np.linalg.solve(JKJ, dx - Jt @ free_motion)
    biggest = float(np.abs(dtheta).max())
    if biggest > cfg.max_step:
        dtheta *= cfg.max_step / biggest
    q_new = np.clip(q + dtheta, robot.lower, robot.upper)
    return q_new, record, False


def push_out(robot: RobotModel, checker: CollisionChecker, q0: np.ndarray, target_centres: np.ndarray, target: str,
             cfg: PushConfig | None = None) -> PushResult:
    """Iterate eq. 3.12 from q0 until the robot is free of collision, the iteration limit,
    or a stall: after ``cfg.stall_after`` iterations, the least deepest-penetration seen has
    fallen by less than ``cfg.stall_fraction`` over the last ``cfg.stall_window`` iterations
    (both counts at stiffness 2.5, scaled up with a stiffer push).

    A push that will succeed drives the penetration down steadily (fig. 3.7); one that
    is caught between the object and the held fingertips keeps moving but no longer
    gets shallower.  On the walk scenes no push that ended free would have been stopped
    by the stall test, and two in three iterations of the failing ones were saved
    (docs/walk.md, "Failing ways end sooner").
    """
    cfg = cfg or PushConfig()
    q = q0.copy()
    history: list[Iteration] = []
    least: list[float] = []  # least deepest-penetration up to each iteration, m
    # A step moves the joints by about force / stiffness, so a stiffer push needs
    # proportionally more iterations for the same way: the window and the wait before the
    # test are counted at the stiffness they were measured at (the default, 2.5).
    scale = max(1.0, cfg.stiffness / STALL_STIFFNESS)
    W, after = int(math.ceil(cfg.stall_window * scale)), int(math.ceil(cfg.stall_after * scale))
    for _ in range(cfg.max_iterations + 1):
        q_next, rec, free = step(robot, checker, q, target_centres, target, cfg)
        history.append(rec)
        if free:
            return PushResult(q, True, history)
        least.append(min(rec.depth, least[-1]) if least else rec.depth)
        if W and len(least) > max(W, after) and least[-1] > (1.0 - cfg.stall_fraction) * least[-1 - W]:
            return PushResult(q, False, history, stalled=True)
        q = q_next
    return PushResult(q, False, history)
