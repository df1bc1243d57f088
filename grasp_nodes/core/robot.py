"""Robot model: the Puma 560 with the Salisbury hand, loaded from URDF (layer: core).

Kinematics are computed from arrays extracted once from the URDF, so forward
kinematics of every link is a handful of vectorised numpy operations, for one
configuration or for a batch.  Joint vectors ``q`` always hold the 15 actuated
joints in :attr:`RobotModel.joint_names` order (arm joint_1..6, then the fingers
left, right, thumb, joints 1..3 each), in radians.  Poses are in the frame of
``base_link`` unless a name says otherwise.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .errors import NoIKSolutionError, URDFError
from .files import DEFAULT_ROBOT_CONFIG, DEFAULT_URDF, REPO_ROOT
from .geometry import rot_x, rot_z, transform

ARM_JOINTS = tuple(f"joint_{k}" for k in range(1, 7))
FINGERS = ("left", "right", "thumb")
FINGER_JOINTS = tuple(f"{f}_joint_{k}" for f in FINGERS for k in (1, 2, 3))
JOINT_NAMES = ARM_JOINTS + FINGER_JOINTS
HAND_ROOT_LINK = "palm"
PAYLOAD_LINKS_FROM = "link_4"  # this link and everything after it is the arm's payload (chapter 5)


@dataclass(frozen=True)
class Primitive:
    """One collision or visual primitive of a link.

    kind: 'box' (dims = full sizes x, y, z), 'cylinder' (dims = radius, length, axis z)
    or 'sphere' (dims = radius,); ``T_link_shape`` (4, 4) places it in the link frame.
    """

    link: str
    kind: str
    dims: tuple[float, ...]
    T_link_shape: np.ndarray

    def bounding_radius(self) -> float:
        """Radius (m) of the sphere about the shape's centre that encloses it."""
        if self.kind == "box":
            return 0.5 * float(np.linalg.norm(self.dims))
        if self.kind == "cylinder":
            return float(math.hypot(self.dims[0], 0.5 * self.dims[1]))
        return float(self.dims[0])


@dataclass(frozen=True)
class FingerKinematics:
    """The structure finger IK relies on, read from the URDF.

    Joint 1 turns about the palm z axis at ``T_palm_base``; joint 2 sits ``l1`` up that
    axis; joints 2 and 3 turn about the finger frame's y axis, links of length ``l2``
    and ``l3`` (m) to the fingertip centre.
    """

    name: str
    T_palm_base: np.ndarray  # (4, 4) joint 1 frame at zero angle, in the palm frame
    l1: float
    l2: float
    l3: float
    lower: np.ndarray  # (3,) rad
    upper: np.ndarray  # (3,) rad


def _within(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, tol: float = 1e-9) -> bool:
    return bool(np.all(q >= lower - tol) and np.all(q <= upper + tol))


def _fit_into_limits(angle: float, lo: float, hi: float, ref: float) -> float | None:
    """The representative angle + 2 pi k within [lo, hi] nearest ``ref``, or None."""
    k_lo = math.ceil((lo - 1e-9 - angle) / TWO_PI)
    k_hi = math.floor((hi + 1e-9 - angle) / TWO_PI)
    if k_lo > k_hi:
        return None
    if k_lo == k_hi:  # the usual case: limits narrower than a turn
        return angle + TWO_PI * k_lo
    cands = [angle + TWO_PI * k for k in range(k_lo, k_hi + 1)]
    return min(cands, key=lambda a: abs(a - ref))


def _new_solution(qs: np.ndarray, sols: list[np.ndarray]) -> bool:
    """Whether ``qs`` differs from every solution in ``sols`` (np.allclose(atol=1e-9)'s test)."""
    return all(np.any(np.abs(qs - s) > 1e-9 + 1e-5 * np.abs(s)) for s in sols)


TWO_PI = 2 * math.pi


class RobotModel:
    """Kinematics of the arm and hand from a URDF.

    Attributes:
        joint_names: the 15 actuated joints, in q order.
        link_names: every link, parents before children; index ``i`` of FK output.
        lower, upper: joint limits (15,), rad.
        collision: primitives of each link, by link name.
        named_poses: name -> q (15,) (arm poses with the hand open).
    """

    def __init__(self, urdf_path: str | Path = DEFAULT_URDF, config_path: str | Path = DEFAULT_ROBOT_CONFIG):
        self.urdf_path = Path(urdf_path)
        self._load_urdf(self.urdf_path)
        self._load_config(Path(config_path))
        self.payload_radius()  # computed here so that the cached model carries it

    @classmethod
    def cached(cls, cache_dir: Path | None = None, urdf_path: str | Path = DEFAULT_URDF,
               config_path: str | Path = DEFAULT_ROBOT_CONFIG) -> RobotModel:
        """The model, from a pickle beside the C-space map when one was made from the same
        URDF, robot configuration and model code (keyed by their SHA-256), else parsed and
        cached.  Parsing the URDF with yourdfpy is most of a cold command's start-up."""
        import hashlib
        import os
        import pickle

        cache_dir = Path(cache_dir) if cache_dir is not None else REPO_ROOT / "build" / "cache"
        urdf_path, config_path = Path(urdf_path), Path(config_path)
        try:
            h = hashlib.sha256()
            for source in (urdf_path, config_path, Path(__file__)):
                h.update(source.read_bytes())
        except OSError:
            return cls(urdf_path, config_path)  # the constructor names the missing file
        path = cache_dir / f"robot_{h.hexdigest()[:16]}.pickle"
        if path.is_file():
            try:
                with path.open("rb") as f:
                    model = pickle.load(f)
                if isinstance(model, cls) and model.urdf_path == urdf_path:
                    return model
            except (OSError, EOFError, pickle.UnpicklingError, AttributeError, ImportError):
                pass  # a damaged pickle, or one of classes since renamed: parse again and replace it
        model = cls(urdf_path, config_path)
        try:
            cache_dir.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(f".{os.getpid()}.tmp")
            with tmp.open("wb") as f:
                pickle.dump(model, f, protocol=pickle.HIGHEST_PROTOCOL)
            os.replace(tmp, path)  # whole or absent, never half-written
        except OSError:
            pass  # a read-only checkout still plans, only slower to start
        return model

    def payload_radius(self, first_link: str = PAYLOAD_LINKS_FROM, samples: int = 4000, seed: int = 0) -> float:
        """Radius (m) of the sphere about the wrist centre (link_5's origin) enclosing
        ``first_link`` and every link after it in every configuration of joints 4-15:
        sampled, plus each primitive's bounding radius, +2 %.  Computed once per
        arguments (0.1 s) and kept with the model, so the pickled model carries it."""
        memo = self.__dict__.setdefault("_payload_radius", {})
        key = (first_link, samples, seed)
        if key not in memo:
            rng = np.random.default_rng(seed)
            Q = rng.uniform(self.lower, self.upper, (samples, 15))
            Q[:, :3] = 0.0
            T = self.fk_batch(Q)
            wrist = T[:, self.link_index["link_5"], :3, 3]  # (S, 3)
            best = 0.0
            for link in self.link_names[self.link_names.index(first_link):]:
                for p in self.collision[link]:
                    centre = (T[:, self.link_index[link]] @ p.T_link_shape)[:, :3, 3]
                    best = max(best, float(np.linalg.norm(centre - wrist, axis=1).max()) + p.bounding_radius())
            memo[key] = best * 1.02
        return memo[key]

    # ---------------------------------------------------------------- loading
    def _load_urdf(self, path: Path) -> None:
        import yourdfpy  # import here: loading is the only place that needs it

        if not path.is_file():
            raise URDFError(f"URDF {path}: file not found")
        try:
            urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, load_meshes=False)
        except Exception as exc:  # yourdfpy raises many kinds; report them as one
            raise URDFError(f"URDF {path}: cannot be parsed: {exc}") from exc
        self.urdf_text = path.read_text()
        self._check_files(urdf, path)
        robot = urdf.robot
        joints = {j.name: j for j in robot.joints}
        child_joint = {j.child: j for j in robot.joints}
        roots = [link.name for link in robot.links if link.name not in child_joint]
        if roots != ["base_link"]:
            raise URDFError(f"URDF {path}: the root link must be 'base_link', found {roots}")
        actuated = [j.name for j in robot.joints if j.type in ("revolute", "continuous", "prismatic")]
        if sorted(actuated) != sorted(JOINT_NAMES):
            raise URDFError(f"URDF {path}: actuated joints must be {list(JOINT_NAMES)}, found {actuated}")
        self.joint_names: list[str] = list(JOINT_NAMES)
        jindex = {n: i for i, n in enumerate(self.joint_names)}

        # Links in breadth-first order from the root, so parents come first.
        children: dict[str, list] = {}
        for j in robot.joints:
            children.setdefault(j.parent, []).append(j)
        order, parent_idx, joint_idx, origins, axes = ["base_link"], [-1], [-1], [np.eye(4)], [np.zeros(3)]
        kinds = [None]
        k = 0
        while k < len(order):
            for j in children.get(order[k], []):
                order.append(j.child)
                parent_idx.append(k)
                origins.append(np.array(j.origin if j.origin is not None else np.eye(4), dtype=float))
                if j.type == "fixed":
                    joint_idx.append(-1)
                    axes.append(np.zeros(3))
                    kinds.append(None)
                else:
                    if j.type == "prismatic":
                        raise URDFError(f"URDF {path}: joint '{j.name}' is prismatic; only revolute joints are modelled")
                    joint_idx.append(jindex[j.name])
                    ax = np.array(j.axis if j.axis is not None else [1, 0, 0], dtype=float)
                    axes.append(ax / np.linalg.norm(ax))
                    kinds.append(j.type)
            k += 1
        self.link_names: list[str] = order
        self.link_index = {n: i for i, n in enumerate(order)}
        self._parent = np.array(parent_idx)
        self._joint_of_link = np.array(joint_idx)
        self._origin = np.array(origins)  # (L, 4, 4)
        self._axis = np.array(axes)  # (L, 3)
        ax = self._axis
        K = np.zeros((len(order), 3, 3))
        K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -ax[:, 2], ax[:, 1], -ax[:, 0]
        K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = ax[:, 2], -ax[:, 1], ax[:, 0]
        self._K, self._K2 = K, K @ K
        self._I3 = np.eye(3)
        self._moving = self._joint_of_link >= 0
        self._moving_links = np.nonzero(self._moving)[0]
        self._qsel = np.where(self._moving, self._joint_of_link, 0)
        self._levels = self._tree_levels()

        lower, upper, effort, velocity = (np.zeros(15) for _ in range(4))
        for name, i in jindex.items():
            lim = joints[name].limit
            if joints[name].type == "continuous" or lim is None or lim.lower is None or lim.upper is None:
                raise URDFError(f"URDF {path}: joint '{name}' needs lower and upper limits")
            lower[i], upper[i] = lim.lower, lim.upper
            effort[i], velocity[i] = lim.effort or 0.0, lim.velocity or 0.0
        self.lower, self.upper, self.effort, self.velocity = lower, upper, effort, velocity

        # ancestors[l, j]: joint j moves link l.
        anc = np.zeros((len(order), 15), dtype=bool)
        for i in range(1, len(order)):
            anc[i] = anc[self._parent[i]]
            if self._joint_of_link[i] >= 0:
                anc[i, self._joint_of_link[i]] = True
        self._ancestors = anc

        self.collision: dict[str, list[Primitive]] = {n: [] for n in order}
        self.visual: dict[str, list[Primitive]] = {n: [] for n in order}
        for link in robot.links:
            for attr, target in (("collisions", self.collision), ("visuals", self.visual)):
                for elem in getattr(link, attr):
                    target[link.name].append(self._primitive(link.name, elem, path))
        self._extract_puma(joints, path)
        self._extract_fingers(joints, path)
        self.adjacent_pairs = self._adjacency()
        self.joint_reach = self._joint_reach()

    def joints_between(self, links_a: list[str], links_b: list[str]) -> np.ndarray:
        """(K, 15) bool: for each pair of links (links_a[k], links_b[k]), the joints on the
        tree path between them, the only ones that change their relative pose."""
        a = self._ancestors[[self.link_index[n] for n in links_a]]
        b = self._ancestors[[self.link_index[n] for n in links_b]]
        return a ^ b  # the joints above both move them together

    def _joint_reach(self) -> np.ndarray:
        """(15,) m: for each joint, a bound on how far any point of a collision primitive it
        moves can be from its axis in any configuration, so that a joint change dq moves no
        robot point more than ``abs(dq) @ joint_reach``.

        Walking up from a primitive: the offset that is fixed in the joint's own link frame
        counts by its part across the axis, every offset further down by its length (the
        joints between turn them any way), and the primitive by its bounding radius."""
        reach = np.zeros(self._ancestors.shape[1])
        for link, prims in self.collision.items():
            for prim in prims:
                l = self.link_index[link]
                first, rest = prim.T_link_shape[:3, 3].copy(), prim.bounding_radius()
                while l > 0:
                    j = self._joint_of_link[l]
                    if j >= 0:
                        a = self._axis[l]
                        reach[j] = max(reach[j], float(np.linalg.norm(first - (first @ a) * a)) + rest)
                    rest += float(np.linalg.norm(first))
                    first = self._origin[l, :3, 3].copy()
                    l = self._parent[l]
        return reach

    def _tree_levels(self) -> list[tuple[slice, Any]]:
        """Breadth-first levels of the tree: (children slice, parent index or slice).

        Links of one depth are contiguous in BFS order, so FK composes each level
        with one matmul; a level whose children share one parent broadcasts it.
        """
        depth = np.zeros(len(self._parent), dtype=int)
        for i in range(1, len(depth)):
            depth[i] = depth[self._parent[i]] + 1
        levels = []
        for d in range(1, depth.max() + 1):
            idx = np.nonzero(depth == d)[0]
            children = slice(int(idx[0]), int(idx[-1]) + 1)
            par = self._parent[idx]
            if np.all(par == par[0]):
                parents: Any = slice(int(par[0]), int(par[0]) + 1)
            elif np.all(np.diff(par) == 1):
                parents = slice(int(par[0]), int(par[-1]) + 1)
            else:
                parents = par
            levels.append((children, parents))
        return levels

    @staticmethod
    def _check_files(urdf, path: Path) -> None:
        """Every mesh a URDF names must exist: an unresolved file is an error, not a warning."""
        for link in urdf.robot.links:
            for elem in list(link.visuals) + list(link.collisions):
                mesh = elem.geometry.mesh if elem.geometry is not None else None
                if mesh is None:
                    continue
                fname = mesh.filename
                if fname.startswith("package://") or fname.startswith("file://"):
                    raise URDFError(f"URDF {path}: link '{link.name}': mesh '{fname}' cannot be resolved (no ROS package paths here)")
                if not (path.parent / fname).is_file():
                    raise URDFError(f"URDF {path}: link '{link.name}': mesh file '{fname}' not found")

    @staticmethod
    def _primitive(link: str, elem, path: Path) -> Primitive:
        g = elem.geometry
        T = np.array(elem.origin if elem.origin is not None else np.eye(4), dtype=float)
        if g.box is not None:
            return Primitive(link, "box", tuple(float(v) for v in g.box.size), T)
        if g.cylinder is not None:
            return Primitive(link, "cylinder", (float(g.cylinder.radius), float(g.cylinder.length)), T)
        if g.sphere is not None:
            return Primitive(link, "sphere", (float(g.sphere.radius),), T)
        raise URDFError(f"URDF {path}: link '{link}': only box, cylinder and sphere geometry is supported")

    def _adjacency(self) -> set[frozenset[str]]:
        """Pairs of links joined by one joint, treating fixed joints as welds."""
        weld = list(range(len(self.link_names)))
        for i in range(1, len(self.link_names)):
            if self._joint_of_link[i] < 0:
                weld[i] = weld[self._parent[i]]
        pairs = set()
        for i in range(1, len(self.link_names)):
            for j in range(1, len(self.link_names)):
                gi, gj = weld[i], weld[j]
                if i != j and (gi == gj or weld[self._parent[gi]] == gj or weld[self._parent[gj]] == gi):
                    pairs.add(frozenset((self.link_names[i], self.link_names[j])))
        return pairs

    def _extract_puma(self, joints, path: Path) -> None:
        """Standard-DH parameters (d, a, alpha) of the arm from the joint origins."""
        d, a, alpha = np.zeros(6), np.zeros(6), np.zeros(6)
        names = [f"joint_{k}" for k in range(2, 7)] + ["flange_fixed"]
        if "flange_fixed" not in joints:
            raise URDFError(f"URDF {path}: missing fixed joint 'flange_fixed' to link 'flange'")
        for k, name in enumerate(names):
            T = np.array(joints[name].origin)
            a[k], d[k] = T[0, 3], T[2, 3]
            alpha[k] = math.atan2(T[2, 1], T[1, 1])
            expected = transform(rot_x(alpha[k]), [a[k], 0.0, d[k]])
            if not np.allclose(T, expected, atol=1e-9):
                raise URDFError(f"URDF {path}: joint '{name}' origin is not of the form Tz(d) Tx(a) Rx(alpha)")
        if not np.allclose(np.array(joints["joint_1"].origin), np.eye(4)):
            raise URDFError(f"URDF {path}: joint_1 must sit at the base_link origin")
        if abs(a[3]) + abs(a[4]) + abs(a[5]) + abs(d[4]) > 1e-12:
            raise URDFError(f"URDF {path}: the analytic IK needs a spherical wrist (a4 = a5 = a6 = d5 = 0)")
        self.dh_d, self.dh_a, self.dh_alpha = d, a, alpha

    def _extract_fingers(self, joints, path: Path) -> None:
        self.fingers: dict[str, FingerKinematics] = {}
        for f in FINGERS:
            try:
                j1, j2, j3 = (joints[f"{f}_joint_{k}"] for k in (1, 2, 3))
                jt = joints[f"{f}_fingertip_fixed"]
            except KeyError as exc:
                raise URDFError(f"URDF {path}: finger '{f}' lacks joint {exc}") from exc
            ok = (
                j1.parent == HAND_ROOT_LINK
                and np.allclose(j1.axis, [0, 0, 1]) and np.allclose(j2.axis, [0, 1, 0]) and np.allclose(j3.axis, [0, 1, 0])
                and np.allclose(np.array(j2.origin)[:3, :3], np.eye(3)) and np.allclose(np.array(j2.origin)[:2, 3], 0)
                and np.allclose(np.array(j3.origin)[:3, :3], np.eye(3)) and np.allclose(np.array(j3.origin)[:2, 3], 0)
                and np.allclose(np.array(jt.origin)[:3, :3], np.eye(3)) and np.allclose(np.array(jt.origin)[:2, 3], 0)
            )
            if not ok:
                raise URDFError(f"URDF {path}: finger '{f}' does not have the Salisbury structure finger IK needs")
            i = self.joint_names.index(f"{f}_joint_1")
            self.fingers[f] = FingerKinematics(
                f, np.array(j1.origin, dtype=float), float(np.array(j2.origin)[2, 3]),
                float(np.array(j3.origin)[2, 3]), float(np.array(jt.origin)[2, 3]),
                self.lower[i:i + 3].copy(), self.upper[i:i + 3].copy())
        tips = {f: self.collision.get(f"{f}_fingertip", []) for f in FINGERS}
        radii = {f: [p.dims[0] for p in prims if p.kind == "sphere"] for f, prims in tips.items()}
        if any(len(r) != 1 for r in radii.values()) or len({r[0] for r in radii.values()}) != 1:
            raise URDFError(f"URDF {path}: each <finger>_fingertip needs one sphere collision, of one radius")
        self.fingertip_radius = radii["left"][0]
        palm = joints.get("palm_fixed")
        if palm is None or not np.allclose(np.array(palm.origin), np.eye(4)):
            raise URDFError(f"URDF {path}: the palm frame must coincide with the flange frame")

    def _load_config(self, path: Path) -> None:
        try:
            cfg = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as exc:
            raise URDFError(f"robot config {path}: {exc}") from exc
        try:
            hand_open = np.array([cfg["hand_poses"]["open"][f] for f in FINGERS], dtype=float).reshape(9)
            self.hand_poses = {name: np.array([v[f] for f in FINGERS], dtype=float).reshape(9)
                               for name, v in cfg["hand_poses"].items()}
            self.arm_poses = {name: np.array(v, dtype=float).reshape(6) for name, v in cfg["arm_poses"].items()}
        except (KeyError, TypeError, ValueError) as exc:
            raise URDFError(f"robot config {path}: needs arm_poses and hand_poses.open per finger: {exc}") from exc
        self.hand_open = hand_open
        self.named_poses = {n: np.concatenate([q, hand_open]) for n, q in self.arm_poses.items()}
        for n, q in self.named_poses.items():
            if not self.within_limits(q):
                raise URDFError(f"robot config {path}: pose '{n}' is outside the joint limits")

    # ------------------------------------------------------------ kinematics
    def full_q(self, q_arm, q_hand=None) -> np.ndarray:
        """All 15 joints (15,) from arm joints (6,) and hand joints (9,) (default: open)."""
        return np.concatenate([np.asarray(q_arm, dtype=float), self.hand_open if q_hand is None else np.asarray(q_hand, dtype=float)])

    def within_limits(self, q, tol: float = 1e-9) -> bool:
        """Whether every joint of q (15,) is within its limits."""
        return _within(np.asarray(q, dtype=float), self.lower, self.upper, tol)

    def fk_batch(self, Q: np.ndarray) -> np.ndarray:
        """Poses of every link in base_link for a batch of configurations.

        Q: (B, 15) rad.  Returns T_base_link (B, L, 4, 4), L = len(link_names).
        """
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        angles = Q[:, self._qsel] * self._moving  # (B, L); fixed links turn by 0
        s = np.sin(angles)[..., None, None]
        c = np.cos(angles)[..., None, None]
        R = self._I3 + s * self._K + (1.0 - c) * self._K2  # (B, L, 3, 3), Rodrigues
        T = np.broadcast_to(self._origin, (Q.shape[0],) + self._origin.shape).copy()
        np.matmul(self._origin[:, :3, :3], R, out=T[..., :3, :3])
        for children, parents in self._levels:
            T[:, children] = T[:, parents] @ T[:, children]
        return T

    def fk(self, q: np.ndarray) -> np.ndarray:
        """Poses of every link in base_link, T_base_link (L, 4, 4), for q (15,) rad.

        The same computation as :meth:`fk_batch` without the batch axis, which
        halves numpy's per-call overhead for the single configuration.
        """
        angles = np.asarray(q, dtype=float)[self._qsel] * self._moving
        s = np.sin(angles)[:, None, None]
        c = np.cos(angles)[:, None, None]
        R = self._I3 + s * self._K + (1.0 - c) * self._K2
        T = self._origin.copy()
        np.matmul(self._origin[:, :3, :3], R, out=T[:, :3, :3])
        for children, parents in self._levels:
            T[children] = T[parents] @ T[children]
        return T

    def link_pose(self, q: np.ndarray, link: str) -> np.ndarray:
        """T_base_link (4, 4) of one link."""
        return self.fk(q)[self.link_index[link]]

    def jacobian(self, q: np.ndarray, link: str, point_in_link=(0.0, 0.0, 0.0), T_all: np.ndarray | None = None) -> np.ndarray:
        """Geometric Jacobian (6, 15) of a point fixed on ``link``, in base_link.

        Rows 0-2: linear velocity of the point (m/s per rad/s); rows 3-5: angular
        velocity of the link.  ``point_in_link`` (3,) in the link frame, m.
        ``T_all`` may pass an FK result already computed for q.
        """
        T = self.fk(q) if T_all is None else T_all
        li = self.link_index[link]
        p = T[li, :3, :3] @ np.asarray(point_in_link, dtype=float) + T[li, :3, 3]
        J = np.zeros((6, 15))
        # All joints at once (the push-out asks for thousands of these): the joint axes z
        # in base_link and z x (p - o), written out for (n, 3) arrays.
        lj = self._moving_links
        j = self._joint_of_link[lj]
        keep = self._ancestors[li, j]
        lj, j = lj[keep], j[keep]
        z = np.einsum("nij,nj->ni", T[lj, :3, :3], self._axis[lj])
        r = p - T[lj, :3, 3]
        J[0, j] = z[:, 1] * r[:, 2] - z[:, 2] * r[:, 1]
        J[1, j] = z[:, 2] * r[:, 0] - z[:, 0] * r[:, 2]
        J[2, j] = z[:, 0] * r[:, 1] - z[:, 1] * r[:, 0]
        J[3:, j] = z.T
        return J

    def point_jacobians(self, T_all: np.ndarray, links: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Linear rows of the geometric Jacobians (n, 3, 15) of n points, each fixed on a link,
        all at once: ``links`` (n,) link indices, ``points`` (n, 3) in base_link, m, for the FK
        result ``T_all`` (L, 4, 4).  Row k of point i is d p_i / d q (m/rad), as in
        :meth:`jacobian` (the push-out asks for several every iteration)."""
        lj = self._moving_links
        j = self._joint_of_link[lj]
        z = np.einsum("nij,nj->ni", T_all[lj, :3, :3], self._axis[lj])  # (m, 3) joint axes
        r = points[:, None, :] - T_all[lj, :3, 3][None]  # (n, m, 3)
        moves = self._ancestors[np.asarray(links)][:, j]  # (n, m): joint of link m moves point n
        J = np.zeros((len(points), 3, 15))
        # z x r written out (np.cross costs more than the arithmetic at these sizes)
        J[:, 0, j] = (z[:, 1] * r[..., 2] - z[:, 2] * r[..., 1]) * moves
        J[:, 1, j] = (z[:, 2] * r[..., 0] - z[:, 0] * r[..., 2]) * moves
        J[:, 2, j] = (z[:, 0] * r[..., 1] - z[:, 1] * r[..., 0]) * moves
        return J

    @functools.cached_property
    def fingertip_link_indices(self) -> np.ndarray:
        """Indices (3,) of the fingertip links (left, right, thumb) in :meth:`fk`'s result."""
        return np.array([self.link_index[f"{f}_fingertip"] for f in FINGERS])

    # -------------------------------------------------------------------- IK
    @functools.cached_property
    def _dh_links(self) -> tuple[np.ndarray, np.ndarray]:
        """The DH chain's constant parts: Rx(alpha_k) (6, 3, 3) and Tx(a_k) Tz(d_k) Rx(alpha_k) (6, 4, 4)."""
        Rx = np.array([rot_x(al) for al in self.dh_alpha])
        C = np.array([transform(rot_x(self.dh_alpha[k]), [self.dh_a[k], 0, self.dh_d[k]]) for k in range(6)])
        return Rx, C

    def _R03(self, q1: float, q2: float, q3: float) -> np.ndarray:
        Rx = self._dh_links[0]
        return rot_z(q1) @ Rx[0] @ rot_z(q2) @ Rx[1] @ rot_z(q3) @ Rx[2]

    def arm_fk(self, q_arm) -> np.ndarray:
        """T_base_flange (4, 4) from the six arm joints by the DH chain (used to verify IK)."""
        C = self._dh_links[1]
        T = np.eye(4)
        for k in range(6):
            c, s = math.cos(q_arm[k]), math.sin(q_arm[k])
            Rz = np.array(((c, -s, 0.0, 0.0), (s, c, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0)))
            T = T @ (Rz @ C[k])
        return T

    def arm_ik(self, T_base_flange: np.ndarray, q_ref=None, tol: float = 1e-6) -> list[np.ndarray]:
        """Every arm configuration (6,) within limits that puts the flange at a pose.

        Closed form for the Puma's spherical wrist: two shoulder, two elbow and two
        wrist branches (up to 8).  Each angle is taken modulo 2 pi into its limits,
        nearest ``q_ref`` (6,) (default zero); solutions are sorted by distance to
        ``q_ref`` and verified by forward kinematics to ``tol`` (m and rad).
        """
        T = np.asarray(T_base_flange, dtype=float)
        ref = np.zeros(6) if q_ref is None else np.asarray(q_ref, dtype=float)[:6]
        d, a = self.dh_d, self.dh_a
        R06 = T[:3, :3]
        pw = T[:3, 3] - d[5] * R06[:, 2]
        px, py, pz = pw
        r = math.hypot(px, py)
        off = d[1] + d[2]  # lateral offset of the wrist from the joint 1 axis
        if r < abs(off) - 1e-12:
            return []
        L = math.hypot(a[2], d[3])
        beta = math.atan2(d[3], a[2])
        sols: list[np.ndarray] = []
        lower, upper = self.lower.tolist(), self.upper.tolist()  # floats: faster in the scalar arithmetic
        base = math.asin(max(-1.0, min(1.0, off / r))) if r > 0 else 0.0
        phi0 = math.atan2(py, px)
        for q1 in (phi0 + base, phi0 + math.pi - base):
            c1, s1 = math.cos(q1), math.sin(q1)
            X = c1 * px + s1 * py - a[0]
            Y = pz - d[0]
            D = (X * X + Y * Y - a[1] ** 2 - L * L) / (2 * a[1] * L)
            if abs(D) > 1.0 + 1e-12:
                continue
            D = max(-1.0, min(1.0, D))
            f1 = _fit_into_limits(q1, lower[0], upper[0], ref[0])
            if f1 is None:
                continue
            for sgn in (1.0, -1.0):
                phi = sgn * math.acos(D)
                q3 = phi - beta
                q2 = math.atan2(Y, X) - math.atan2(L * math.sin(phi), a[1] + L * math.cos(phi))
                f2 = _fit_into_limits(q2, lower[1], upper[1], ref[1])
                f3 = _fit_into_limits(q3, lower[2], upper[2], ref[2])
                if f2 is None or f3 is None:  # the wrist's branches cannot help
                    continue
                M = self._R03(q1, q2, q3).T @ R06  # = Rz(q4) Ry(-q5) Rz(q6)
                s5 = math.hypot(M[0, 2], M[1, 2])
                if s5 < 1e-10:  # wrist singular: only q4 + q6 matters; keep q4 at its reference
                    q4 = ref[3]
                    q6 = math.atan2(M[1, 0], M[0, 0]) - q4
                    wrists = [(q4, 0.0 if M[2, 2] > 0 else math.pi, q6)]
                else:
                    q5 = math.atan2(s5, M[2, 2])
                    q4 = math.atan2(M[1, 2], M[0, 2])  # for q5 < 0 branch below
                    q6 = math.atan2(-M[2, 1], M[2, 0])
                    # M02 = -c4 s5, M12 = -s4 s5, M20 = s5 c6, M21 = -s5 s6 with s5 = sin(q5)
                    wrists = [(q4 + math.pi, q5, math.atan2(-M[2, 1], M[2, 0])),
                              (q4, -q5, q6 + math.pi)]
                for q4, q5, q6 in wrists:
                    f4 = _fit_into_limits(q4, lower[3], upper[3], ref[3])
                    f5 = _fit_into_limits(q5, lower[4], upper[4], ref[4])
                    f6 = _fit_into_limits(q6, lower[5], upper[5], ref[5])
                    if f4 is None or f5 is None or f6 is None:
                        continue
                    qs = np.array((f1, f2, f3, f4, f5, f6))
                    Tq = self.arm_fk(qs)
                    if np.abs(Tq[:3, 3] - T[:3, 3]).max() > tol or np.abs(Tq[:3, :3] - R06).max() > tol:
                        continue
                    if _new_solution(qs, sols):
                        sols.append(qs)
        sols.sort(key=lambda s: float(np.linalg.norm(s - ref)))
        return sols

    def arm_sheet(self, q_arm) -> tuple[int, int]:
        """(shoulder, elbow) branch of an arm configuration (6,), each +1 or -1, as
        :meth:`arm_ik` makes them: shoulder +1 where the wrist centre lies ahead of the joint 2
        axis (its first q1), elbow +1 for its first elbow angle (the angle's sign, so
        roboticstoolbox's up and down swap with the shoulder).  Along a continuous run of
        flange poses each branch's solutions form one continuous sheet, and two sheets meet
        only where the wrist centre is singular (:meth:`sheet_margin`)."""
        q = np.asarray(q_arm, dtype=float)
        T = self.arm_fk(q[:6])
        pw = T[:3, 3] - self.dh_d[5] * T[:3, 2]
        forward = math.cos(q[0]) * pw[0] + math.sin(q[0]) * pw[1]
        beta = math.atan2(self.dh_d[3], self.dh_a[2])
        return (1 if forward >= 0 else -1, 1 if math.sin(q[2] + beta) >= 0 else -1)

    def sheet_margin(self, p_base_wrist: np.ndarray, shoulder: int) -> float:
        """How far (m) a wrist centre (3,) in the base frame lies from where the arm's IK
        branches meet, for the given shoulder branch: the cylinder about the joint 1 axis at
        the wrist's lateral offset (the shoulder branches meet there) and the arm stretched
        out or folded (the elbow branches).  Negative or zero: singular or out of reach."""
        d = self.dh_d
        px, py, pz = (float(v) for v in p_base_wrist)
        r = math.hypot(px, py)
        off = abs(d[1] + d[2])
        if r <= off:
            return r - off
        return min(r - off, self._elbow_margin(math.sqrt(r * r - off * off), pz, shoulder))

    def _elbow_margin(self, lateral: float, pz: float, shoulder: int) -> float:
        """How far (m) the shoulder-to-wrist-centre distance lies within [|a2 - L|, a2 + L] (L
        the forearm to the wrist centre) on one shoulder branch, for a wrist centre ``lateral``
        (m) from the joint 1 axis past the wrist's lateral offset and ``pz`` (m) up in the base
        frame: where the elbow branches meet (stretched out or folded) at zero."""
        d, a = self.dh_d, self.dh_a
        L = math.hypot(a[2], d[3])
        rho = math.hypot(shoulder * lateral - a[0], pz - d[0])
        return min(rho - abs(a[1] - L), a[1] + L - rho)

    def wrist_reach_margin(self, T_base_flange: np.ndarray) -> float:
        """How far (m) the wrist centre of a flange pose lies inside the arm's workspace
        (negative: outside it), whatever the joint limits: the distance from shoulder to wrist
        centre must lie between |a2 - L| and a2 + L, L the forearm to the wrist centre, for
        one of the two shoulder branches.  The first and cheapest test of a wrist pose."""
        T = np.asarray(T_base_flange, dtype=float)
        d = self.dh_d
        px, py, pz = T[:3, 3] - d[5] * T[:3, 2]
        r = math.hypot(px, py)
        off = d[1] + d[2]
        if r < abs(off):
            return float(r - abs(off))
        lateral = math.sqrt(r * r - off * off)
        return float(max(self._elbow_margin(lateral, pz, 1), self._elbow_margin(lateral, pz, -1)))

    def finger_tip_in_palm(self, finger: str, q_finger) -> np.ndarray:
        """Fingertip centre (3,) in the palm frame for the finger's joints (3,)."""
        fk = self.fingers[finger]
        q1, q2, q3 = q_finger
        rho = fk.l2 * math.sin(q2) + fk.l3 * math.sin(q2 + q3)
        h = fk.l1 + fk.l2 * math.cos(q2) + fk.l3 * math.cos(q2 + q3)
        local = np.array([rho * math.cos(q1), rho * math.sin(q1), h])
        return fk.T_palm_base[:3, :3] @ local + fk.T_palm_base[:3, 3]

    def finger_ik(self, finger: str, p_palm, q_ref=None, tol: float = 1e-9) -> list[np.ndarray]:
        """Every joint vector (3,) within limits putting ``finger``'s tip centre at p_palm (3,), m.

        Joint 1 sets the plane of the finger (two choices, pi apart), joints 2 and 3
        solve a planar two-link arm (elbow either way): up to four solutions, sorted
        by distance to ``q_ref`` (3,) (default zero).
        """
        fk = self.fingers[finger]
        ref = np.zeros(3) if q_ref is None else np.asarray(q_ref, dtype=float)
        local = fk.T_palm_base[:3, :3].T @ (np.asarray(p_palm, dtype=float) - fk.T_palm_base[:3, 3])
        x, y, h = local[0], local[1], local[2] - fk.l1
        rxy = math.hypot(x, y)
        q1_options = [(math.atan2(y, x), rxy), (math.atan2(y, x) + math.pi, -rxy)] if rxy > 1e-12 else [(ref[0], 0.0)]
        D = (rxy * rxy + h * h - fk.l2 ** 2 - fk.l3 ** 2) / (2 * fk.l2 * fk.l3)
        if abs(D) > 1.0 + 1e-12:
            return []
        D = max(-1.0, min(1.0, D))
        sols: list[np.ndarray] = []
        for q1, rho in q1_options:
            for sgn in (1.0, -1.0):
                q3 = sgn * math.acos(D)
                q2 = math.atan2(rho, h) - math.atan2(fk.l3 * math.sin(q3), fk.l2 + fk.l3 * math.cos(q3))
                f1 = _fit_into_limits(q1, fk.lower[0], fk.upper[0], ref[0])
                f2 = _fit_into_limits(q2, fk.lower[1], fk.upper[1], ref[1])
                f3 = _fit_into_limits(q3, fk.lower[2], fk.upper[2], ref[2])
                if f1 is None or f2 is None or f3 is None:
                    continue
                qs = np.array((f1, f2, f3))
                if np.linalg.norm(self.finger_tip_in_palm(finger, qs) - p_palm) > max(tol, 1e-9):
                    continue
                if _new_solution(qs, sols):
                    sols.append(qs)
        sols.sort(key=lambda s: float(np.linalg.norm(s - ref)))
        return sols

    def hand_ik(self, tips_palm: np.ndarray, q_ref=None) -> np.ndarray:
        """Hand joints (9,) putting the three fingertip centres (3, 3) (palm frame) in place.

        Each finger takes its solution nearest ``q_ref`` (9,) (default: open hand).
        Raises NoIKSolutionError naming the finger that cannot reach.
        """
        ref = self.hand_open if q_ref is None else np.asarray(q_ref, dtype=float)
        out = np.empty(9)
        for i, f in enumerate(FINGERS):
            sols = self.finger_ik(f, tips_palm[i], ref[3 * i:3 * i + 3])
            if not sols:
                raise NoIKSolutionError(f"finger '{f}' cannot reach {np.round(tips_palm[i], 4).tolist()} (palm frame) within its limits")
            out[3 * i:3 * i + 3] = sols[0]
        return out
