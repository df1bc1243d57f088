"""Every topic and service of the grasp graph, declared once (layer: ROS).

Nodes, the recorder, the replayer and the tests look names, types and QoS up
here; no other module spells a topic or service name.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

LATCHED = "latched"  # reliable, transient local, depth 1: late joiners get the last plan
STREAM = "stream"  # reliable, volatile, depth 10


@dataclass(frozen=True)
class Topic:
    name: str
    type: str  # "pkg/msg/Name"
    qos: str = LATCHED


@dataclass(frozen=True)
class Service:
    name: str
    type: str  # "pkg/srv/Name"


@dataclass(frozen=True)
class Action:
    name: str
    type: str  # "pkg/action/Name"


ROBOT_DESCRIPTION = Topic("/robot_description", "std_msgs/msg/String")
JOINT_STATES = Topic("/joint_states", "sensor_msgs/msg/JointState", STREAM)
CONTACTS = Topic("/grasp/contacts", "geometry_msgs/msg/PoseArray")
FINAL_STATE = Topic("/grasp/final_state", "sensor_msgs/msg/JointState")
APPROACH = Topic("/grasp/approach", "trajectory_msgs/msg/JointTrajectory")
ARM_PATH = Topic("/grasp/arm_path", "trajectory_msgs/msg/JointTrajectory")
MARKERS = Topic("/grasp/markers", "visualization_msgs/msg/MarkerArray")
RESULT = Topic("/grasp/result", "grasp_msgs/msg/GraspResult")
WRIST_GRASP = Topic("/wrist_feasibility/grasp", "sensor_msgs/msg/JointState")  # the last feasible grasp
CSPACE_PATH = Topic("/cspace_planner/path", "trajectory_msgs/msg/JointTrajectory")  # the last arm path
LAST_APPROACH = Topic("/approach_planner/approach", "trajectory_msgs/msg/JointTrajectory")  # the last approach

TOPICS = (ROBOT_DESCRIPTION, JOINT_STATES, CONTACTS, FINAL_STATE, APPROACH, ARM_PATH, MARKERS, RESULT, WRIST_GRASP,
          CSPACE_PATH, LAST_APPROACH)

CHECK_STATE = Service("/check_state", "grasp_msgs/srv/CheckState")
SYNTHESIZE_CONTACTS = Service("/contact_synthesizer/synthesize", "grasp_msgs/srv/SynthesizeContacts")
WRIST_FEASIBILITY = Service("/wrist_feasibility/solve", "grasp_msgs/srv/WristFeasibility")
PLAN_ARM_PATH = Service("/cspace_planner/plan", "grasp_msgs/srv/PlanArmPath")
PLAN_APPROACH = Service("/approach_planner/plan", "grasp_msgs/srv/PlanApproach")
PLAN_GRASP = Service("/plan_grasp", "grasp_msgs/srv/PlanGrasp")

SERVICES = (CHECK_STATE, SYNTHESIZE_CONTACTS, WRIST_FEASIBILITY, PLAN_APPROACH, PLAN_ARM_PATH, PLAN_GRASP)

# The same name as the service: ROS 2 keeps actions (/plan_grasp/_action/...) apart from services.
PLAN_GRASP_ACTION = Action("/plan_grasp", "grasp_msgs/action/PlanGrasp")
ACTIONS = (PLAN_GRASP_ACTION,)


def interface_class(type_name: str):
    """The Python class of "pkg/msg/Name", "pkg/srv/Name" or "pkg/action/Name"."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def qos_profile(kind: str):
    """The rclpy QoSProfile for LATCHED or STREAM."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    if kind == LATCHED:
        return QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    return QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def publisher(node, topic: Topic):
    """A publisher on ``topic`` with its declared type and QoS."""
    return node.create_publisher(interface_class(topic.type), topic.name, qos_profile(topic.qos))


def subscription(node, topic: Topic, callback, **kwargs):
    """A subscription to ``topic`` with its declared type and QoS."""
    return node.create_subscription(interface_class(topic.type), topic.name, callback, qos_profile(topic.qos), **kwargs)


def service_qos():
    """Requests and responses are kept until taken (KEEP_ALL, reliable).  ROS's default keeps
    the last 10: under 50 concurrent /plan_grasp calls the server dropped all but a dozen."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def service(node, srv: Service, callback, **kwargs):
    """A service server for ``srv`` with :func:`service_qos`."""
    return node.create_service(interface_class(srv.type), srv.name, callback, qos_profile=service_qos(), **kwargs)


# Fast DDS answers a client only once it has matched that client's response reader (it
# waits 100 ms for it); wait_for_service can return before that match, and a first call
# made at once then loses its answer (seen in about 1 test run in 15).  The match takes
# longer the more participants the domain holds: with the planner's three walkers, 0.5 s
# lost a first goal of `grasp call` once in a CI run, and 1.0 s once in a test run on a slow
# day (2026-12-25).  An action goal whose answer is lost anyway is found in the action's
# status (client.GraspClient._held_goal).
SERVER_SETTLE_S = 1.0


def wait_for_server(cli, timeout: float) -> bool:
    """Whether ``cli``'s service is up within ``timeout`` s; a service that has only just
    appeared is given SERVER_SETTLE_S more, so that the first call is answered."""
    import time

    if cli.service_is_ready():
        return True
    if not cli.wait_for_service(timeout_sec=timeout):
        return False
    time.sleep(SERVER_SETTLE_S)
    return True


def action_status_subscription(node, action: Action, callback):
    """A subscription to ``action``'s goal statuses (action_msgs/msg/GoalStatusArray on
    <name>/_action/status, with the QoS its server publishes them at: the last one latched)."""
    from action_msgs.msg import GoalStatusArray
    from rclpy.qos import qos_profile_action_status_default

    return node.create_subscription(GoalStatusArray, f"{action.name}/_action/status", callback,
                                    qos_profile_action_status_default)


def client(node, srv: Service, **kwargs):
    """A client of ``srv`` with :func:`service_qos`."""
    return node.create_client(interface_class(srv.type), srv.name, qos_profile=service_qos(), **kwargs)


PLAN_TOPICS = (CONTACTS, FINAL_STATE, APPROACH, ARM_PATH, RESULT, MARKERS, ROBOT_DESCRIPTION)  # recorded in every bag
