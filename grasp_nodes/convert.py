"""Conversions between ROS messages and core types (layer: ROS).

The only module besides the nodes that touches message classes; the core never
sees a message.  Errors in incoming messages become InvalidRequestError.
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseArray, Quaternion, Vector3
from sensor_msgs.msg import JointState

from .core.errors import InvalidRequestError
from .core.geometry import quat_xyzw_from_matrix


def q_from_joint_state(msg: JointState, joint_names: list[str]) -> np.ndarray:
    """Joint vector (len(joint_names),) rad from a JointState naming each joint once."""
    if len(msg.name) != len(msg.position):
        raise InvalidRequestError(f"JointState has {len(msg.name)} names but {len(msg.position)} positions")
    by_name: dict[str, float] = {}
    for n, p in zip(msg.name, msg.position):
        if n in by_name:
            raise InvalidRequestError(f"JointState names joint '{n}' twice")
        by_name[n] = float(p)
    unknown = sorted(set(by_name) - set(joint_names))
    if unknown:
        raise InvalidRequestError(f"JointState names unknown joints {unknown}")
    missing = [n for n in joint_names if n not in by_name]
    if missing:
        raise InvalidRequestError(f"JointState lacks joints {missing}")
    q = np.array([by_name[n] for n in joint_names])
    bad = [n for n, v in zip(joint_names, q) if not math.isfinite(v)]
    if bad:
        raise InvalidRequestError(f"JointState has non-finite positions for {bad}")
    return q


def joint_state_from_q(q: np.ndarray, joint_names: list[str], stamp=None, frame_id: str = "world") -> JointState:
    msg = JointState()
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    msg.name = list(joint_names)
    msg.position = [float(v) for v in q]
    return msg


def point_msg(p) -> Point:
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def vector_msg(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def contact_pose(point, normal_in, along) -> Pose:
    """A contact as a pose: position the surface point, z axis the inward normal,
    x axis ``along`` (the contact region's direction) made perpendicular to it."""
    z = np.asarray(normal_in, float) / np.linalg.norm(normal_in)
    x = np.asarray(along, float) - (np.asarray(along, float) @ z) * z
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    q = quat_xyzw_from_matrix(R)
    return Pose(position=point_msg(point), orientation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))


def contacts_pose_array(candidate, stamp=None) -> PoseArray:
    """The three contacts of a candidate (left, right, thumb) as a PoseArray in 'world'."""
    msg = PoseArray()
    msg.header.frame_id = "world"
    if stamp is not None:
        msg.header.stamp = stamp
    msg.poses = [contact_pose(candidate.points[i], candidate.normals[i], candidate.regions[i][1] - candidate.regions[i][0])
                 for i in range(3)]
    return msg


def candidate_msg(c):
    """grasp_msgs/ContactCandidate from a core ContactCandidate."""
    from grasp_msgs.msg import ContactCandidate

    m = ContactCandidate()
    m.faces = [int(f) for f in c.faces]
    m.grasp_class, m.method = c.cls, c.method
    m.points = [point_msg(p) for p in c.points]
    m.centres = [point_msg(p) for p in c.centres]
    m.normals = [vector_msg(n) for n in c.normals]
    m.region_starts = [point_msg(r[0]) for r in c.regions]
    m.region_ends = [point_msg(r[1]) for r in c.regions]
    m.region_sizes = [float(v) for v in c.region_sizes]
    m.effective_friction = [float(v) for v in c.eff_friction]
    m.plane_normal, m.plane_offset = vector_msg(c.plane_normal), float(c.plane_offset)
    m.approach_from = vector_msg(c.approach_from)
    m.focus_at_infinity = c.focus is None
    if c.focus is not None:
        m.focus = point_msg(c.focus)
    if c.force_direction is not None:
        m.force_direction = vector_msg(c.force_direction)
    m.leeway, m.leeway_axis, m.epsilon = float(c.leeway), vector_msg(c.leeway_axis), float(c.epsilon)
    return m


def _xyz(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def candidate_from_msg(m, object_id: str):
    """A core ContactCandidate from grasp_msgs/ContactCandidate; InvalidRequestError if malformed."""
    from .core.stability.synthesizer import ContactCandidate

    lists = (m.faces, m.points, m.centres, m.normals, m.region_starts, m.region_ends, m.region_sizes, m.effective_friction)
    if any(len(x) != 3 for x in lists):
        raise InvalidRequestError("a contact candidate needs three entries (left, right, thumb) in every list")
    arrays = [np.array([_xyz(p) for p in pts]) for pts in (m.points, m.centres, m.normals, m.region_starts, m.region_ends)]
    numbers = np.concatenate([a.ravel() for a in arrays] + [np.array(m.region_sizes), np.array(m.effective_friction),
                                                             _xyz(m.plane_normal), _xyz(m.approach_from)])
    if not np.all(np.isfinite(numbers)) or not math.isfinite(m.plane_offset) or not math.isfinite(m.leeway):
        raise InvalidRequestError("the contact candidate has non-finite numbers")
    if np.linalg.norm(_xyz(m.plane_normal)) < 1e-9 or np.linalg.norm(_xyz(m.approach_from)) < 1e-9:
        raise InvalidRequestError("the contact candidate's plane normal and approach direction must be non-zero")
    points, centres, normals, starts, ends = arrays
    return ContactCandidate(
        object_id, tuple(int(f) for f in m.faces), m.grasp_class, m.method, "from message",
        _xyz(m.plane_normal) / np.linalg.norm(_xyz(m.plane_normal)), float(m.plane_offset),
        _xyz(m.approach_from) / np.linalg.norm(_xyz(m.approach_from)),
        None if m.focus_at_infinity else _xyz(m.focus), _xyz(m.force_direction) if m.focus_at_infinity else None,
        points, centres, normals, np.stack([starts, ends], axis=1), np.array(m.region_sizes, float),
        np.array(m.effective_friction, float), float(m.leeway), _xyz(m.leeway_axis), epsilon=float(m.epsilon))


def trajectory_msg(Q: np.ndarray, joint_names: list[str], stamp=None, max_velocity: float = 0.5):
    """trajectory_msgs/JointTrajectory through the rows of Q (N, 15); times from a joint-speed limit (rad/s)."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory()
    msg.header.frame_id = "world"
    if stamp is not None:
        msg.header.stamp = stamp
    msg.joint_names = list(joint_names)
    t = 0.0
    for k, q in enumerate(Q):
        if k:
            t += float(np.abs(Q[k] - Q[k - 1]).max()) / max_velocity
        sec = int(t)
        msg.points.append(JointTrajectoryPoint(positions=[float(v) for v in q],
                                               time_from_start=Duration(sec=sec, nanosec=int((t - sec) * 1e9))))
    return msg


def pose_array_from_transforms(T: np.ndarray, stamp=None) -> PoseArray:
    """PoseArray (frame world) of 4x4 transforms (N, 4, 4)."""
    msg = PoseArray()
    msg.header.frame_id = "world"
    if stamp is not None:
        msg.header.stamp = stamp
    for M in T:
        q = quat_xyzw_from_matrix(M[:3, :3])
        msg.poses.append(Pose(position=point_msg(M[:3, 3]), orientation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])))
    return msg
