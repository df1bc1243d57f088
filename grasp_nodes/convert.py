"""Conversions between ROS messages and core types (layer: ROS).

The only module besides the nodes that touches message classes; the core never
sees a message.  Errors in incoming messages become InvalidRequestError.
"""

from __future__ import annotations

import math

import numpy as np
from geometry_msgs.msg import Point
from sensor_msgs.msg import JointState

from .core.errors import InvalidRequestError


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
