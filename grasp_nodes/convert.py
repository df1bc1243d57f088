"""Conversions between ROS messages and core types (layer: ROS).

The only module besides the nodes that touches message classes; the core never
sees a message.  Errors in incoming messages become InvalidRequestError.
"""

from __future__ import annotations

import math
from array import array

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
    # Never an empty float64 sequence: rclpy's CDR pads it where the CDR standard (and the
    # rosbags reader) does not, so bags would not read back.  A planned state stands still.
    msg.velocity = [0.0] * len(msg.position)
    msg.effort = [0.0] * len(msg.position)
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


def candidate_msg(c, quality: bool = True):
    """grasp_msgs/ContactCandidate from a core ContactCandidate.  ``quality`` False leaves
    its epsilon NaN (not worked out): a stage given the candidate does not read it, and
    working it out costs a 6-D hull."""
    from grasp_msgs.msg import ContactCandidate

    m = ContactCandidate()
    m.faces = [int(f) for f in c.faces]
    m.grasp_class, m.method = c.grasp_class, c.method
    m.points = [point_msg(p) for p in c.points]
    m.centres = [point_msg(p) for p in c.centres]
    m.normals = [vector_msg(n) for n in c.normals]
    m.region_starts = [point_msg(r[0]) for r in c.regions]
    m.region_ends = [point_msg(r[1]) for r in c.regions]
    m.region_sizes = [float(v) for v in c.region_sizes]
    m.effective_friction = [float(v) for v in c.effective_friction]
    m.plane_normal, m.plane_offset = vector_msg(c.plane_normal), float(c.plane_offset)
    m.approach_from = vector_msg(c.approach_from)
    m.focus_at_infinity = c.focus is None
    if c.focus is not None:
        m.focus = point_msg(c.focus)
    if c.force_direction is not None:
        m.force_direction = vector_msg(c.force_direction)
    m.leeway, m.leeway_axis = float(c.leeway), vector_msg(c.leeway_axis)
    m.epsilon = float(c.epsilon) if quality else math.nan
    return m


def _xyz(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def _unit(v: np.ndarray) -> np.ndarray:
    """v (3,) scaled to unit length; a vector that is one already is kept as it is, bit for
    bit, so that a candidate crosses the graph unchanged (dividing by a norm of 1 +- 1e-16
    moves the last bits, and eq. 3.12's contacts can tell)."""
    n = float(np.linalg.norm(v))
    return v if abs(n - 1.0) < 1e-12 else v / n


def candidate_from_msg(m, object_id: str):
    """A core ContactCandidate from grasp_msgs/ContactCandidate; InvalidRequestError if malformed."""
    from .core.types import ContactCandidate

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
        _unit(_xyz(m.plane_normal)), float(m.plane_offset), _unit(_xyz(m.approach_from)),
        None if m.focus_at_infinity else _xyz(m.focus), _xyz(m.force_direction) if m.focus_at_infinity else None,
        points, centres, normals, np.stack([starts, ends], axis=1), np.array(m.region_sizes, float),
        np.array(m.effective_friction, float), float(m.leeway), _xyz(m.leeway_axis), known_epsilon=float(m.epsilon))


def trajectory_msg(Q: np.ndarray, joint_names: list[str], stamp=None, max_velocity: float = 0.5):
    """trajectory_msgs/JointTrajectory through the rows of Q (N, 15); times from a joint-speed limit (rad/s)."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    msg = JointTrajectory()
    msg.header.frame_id = "world"
    if stamp is not None:
        msg.header.stamp = stamp
    msg.joint_names = list(joint_names)
    Q = np.asarray(Q, dtype=float)
    steps = np.r_[0.0, np.abs(np.diff(Q, axis=0)).max(axis=1) / max_velocity] if len(Q) > 1 else np.zeros(1)
    t = np.cumsum(steps)
    # Velocities and accelerations by central differences (zero at the ends), so that no
    # float64 sequence is empty (see joint_state_from_q); effort is not planned: zero.
    V = np.zeros_like(Q)
    A = np.zeros_like(Q)
    if len(Q) > 2:
        dt = np.maximum(t[2:] - t[:-2], 1e-9)[:, None]
        V[1:-1] = (Q[2:] - Q[:-2]) / dt
        A[1:-1] = (V[2:] - V[:-2]) / dt
    zeros = array("d", bytes(8 * Q.shape[1]))
    points = []
    for k in range(len(Q)):
        sec = int(t[k])
        # array('d') fields skip rclpy's per-element checks: a 500-point path converts in milliseconds.
        points.append(JointTrajectoryPoint(positions=array("d", Q[k].tobytes()), velocities=array("d", V[k].tobytes()),
                                           accelerations=array("d", A[k].tobytes()), effort=zeros,
                                           time_from_start=Duration(sec=sec, nanosec=int((t[k] - sec) * 1e9))))
    msg.points = points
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


def _marker(ns: str, mid: int, mtype: int, rgba, scale=(0.01, 0.01, 0.01)):
    from visualization_msgs.msg import Marker

    m = Marker()
    m.header.frame_id = "world"
    m.ns, m.id, m.type, m.action = ns, mid, mtype, Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale = Vector3(x=scale[0], y=scale[1], z=scale[2])
    m.color.r, m.color.g, m.color.b, m.color.a = rgba
    return m


def plan_markers(robot, scene, result, palm_path=None):
    """A MarkerArray drawing the plan from the bag alone: objects, the robot at the start and at the
    grasp (its collision primitives), contacts, regions and the palm's path."""
    from visualization_msgs.msg import Marker, MarkerArray

    arr = MarkerArray()
    for k, o in enumerate(scene.objects):
        m = _marker("objects", k, Marker.TRIANGLE_LIST,
                    (0.88, 0.69, 0.25, 1.0) if o.id == result.object_id else (0.72, 0.64, 0.55, 0.8), (1, 1, 1))
        for a, b, c in o.solid.triangles():
            m.points.extend(point_msg(o.solid.vertices[i]) for i in (a, b, c))
        arr.markers.append(m)
    if result.candidate is not None:
        c = result.candidate
        pts = _marker("contacts", 0, Marker.SPHERE_LIST, (0.85, 0.2, 0.2, 1.0), (0.012, 0.012, 0.012))
        pts.points = [point_msg(p) for p in c.points]
        arr.markers.append(pts)
        reg = _marker("regions", 0, Marker.LINE_LIST, (0.1, 0.5, 0.9, 1.0), (0.004, 0, 0))
        reg.points = [point_msg(p) for seg in c.regions for p in seg]
        arr.markers.append(reg)
    shapes = {"box": Marker.CUBE, "cylinder": Marker.CYLINDER, "sphere": Marker.SPHERE}
    poses = [("robot_start", robot.full_q(scene.start_arm), (0.6, 0.62, 0.66, 0.35))]
    if result.final_state is not None:
        poses.append(("robot_grasp", result.final_state, (0.29, 0.44, 0.71, 0.9)))
    for ns, q, rgba in poses:
        T = robot.fk(q)
        k = 0
        for link in robot.link_names:
            for prim in robot.collision[link]:
                M = scene.T_world_base @ T[robot.link_index[link]] @ prim.T_link_shape
                dims = prim.dims
                scale = dims if prim.kind == "box" else ((2 * dims[0], 2 * dims[0], dims[1]) if prim.kind == "cylinder"
                                                        else (2 * dims[0],) * 3)
                m = _marker(ns, k, shapes[prim.kind], rgba, scale)
                q_xyzw = quat_xyzw_from_matrix(M[:3, :3])
                m.pose = Pose(position=point_msg(M[:3, 3]),
                              orientation=Quaternion(x=q_xyzw[0], y=q_xyzw[1], z=q_xyzw[2], w=q_xyzw[3]))
                arr.markers.append(m)
                k += 1
    if palm_path is not None and len(palm_path):
        line = _marker("palm_path", 0, Marker.LINE_STRIP, (0.2, 0.7, 0.3, 1.0), (0.005, 0, 0))
        line.points = [point_msg(p) for p in palm_path]
        arr.markers.append(line)
    return arr


def plan_messages(robot, scene, result, stamp=None) -> dict:
    """Every message of a plan, by topic (the same for the graph's topics and for bags)."""
    from grasp_msgs.msg import GraspResult
    from std_msgs.msg import String

    from . import interfaces as ifc

    msgs = {ifc.ROBOT_DESCRIPTION: String(data=robot.urdf_text)}
    res = GraspResult(error_code=int(result.code), message=result.message, stage=result.stage, scene=result.scene,
                      object_id=result.object_id, stage_names=list(result.timings),
                      stage_times=[float(v) for v in result.timings.values()],
                      rejections=[rejection_msg(r) for r in result.rejections], friction=float(scene.friction))
    palm_path = None
    res.contacts.region_sizes = [0.0] * 3  # no empty float64 sequences (see joint_state_from_q)
    res.contacts.effective_friction = [0.0] * 3
    if result.candidate is not None:
        res.contacts = candidate_msg(result.candidate)
        msgs[ifc.CONTACTS] = contacts_pose_array(result.candidate, stamp)
    if result.final_state is not None:
        msgs[ifc.FINAL_STATE] = joint_state_from_q(result.final_state, robot.joint_names, stamp)
    if result.approach is not None:
        msgs[ifc.APPROACH] = trajectory_msg(result.approach, robot.joint_names, stamp)
    if result.arm_path is not None:
        msgs[ifc.ARM_PATH] = trajectory_msg(result.arm_path, robot.joint_names, stamp)
        full = np.vstack([result.arm_path, result.approach])
        T = robot.fk_batch(full)[:, robot.link_index["palm"]]
        palm_path = (scene.T_world_base @ T)[:, :3, 3]
    msgs[ifc.RESULT] = res
    msgs[ifc.MARKERS] = plan_markers(robot, scene, result, palm_path)
    return msgs


def plan_from_messages(result_msg, final_state=None, approach=None, arm_path=None):
    """A core PlanResult rebuilt from a plan's messages: its grasp_msgs/GraspResult and, for
    a plan that succeeded, the final JointState and the approach and arm-path
    JointTrajectories (from a bag, the latched topics or a /plan_grasp answer).  The one
    way back from messages to a plan: ``grasp render`` and the JSON of ``grasp call`` use it."""
    from .core.errors import ResultCode
    from .core.types import PlanResult

    def rows(traj):
        return np.array([p.positions for p in traj.points]) if traj is not None and traj.points else None

    r = result_msg
    ok = r.error_code == ResultCode.SUCCESS and final_state is not None and len(final_state.position) > 0
    return PlanResult(
        r.scene, r.object_id, int(r.error_code), r.message, r.stage, dict(zip(r.stage_names, r.stage_times)),
        candidate_from_msg(r.contacts, r.object_id) if ok else None,
        np.array(final_state.position) if ok else None, rows(approach) if ok else None, rows(arm_path) if ok else None,
        [rejection_from_msg(m) for m in r.rejections])


def plan_from_bag(messages: dict):
    """A core PlanResult from a bag's messages ({topic name: message}); None without a /grasp/result."""
    from . import interfaces as ifc

    res = messages.get(ifc.RESULT.name)
    if res is None:
        return None
    return plan_from_messages(res, messages.get(ifc.FINAL_STATE.name), messages.get(ifc.APPROACH.name),
                              messages.get(ifc.ARM_PATH.name))


def result_from_answer(answer, result_msg):
    """A core PlanResult from a /plan_grasp answer (action result or service response) and
    the latched /grasp/result of the same plan."""
    return plan_from_messages(result_msg, answer.final_state, answer.approach, answer.arm_path)


def rejection_msg(r):
    """grasp_msgs/StageRejection from a core Rejection."""
    from grasp_msgs.msg import StageRejection

    return StageRejection(stage=r.stage, candidate=int(r.candidate), reason=r.reason, code=int(r.code),
                          realisation=r.realisation)


def rejection_from_msg(m):
    """A core Rejection from grasp_msgs/StageRejection."""
    from .core.types import Rejection

    return Rejection(m.stage, int(m.code), m.reason, int(m.candidate), m.realisation)
