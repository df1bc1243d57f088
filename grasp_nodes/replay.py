"""Reading bags back and publishing them; the executor (layer: ROS)."""

from __future__ import annotations

import importlib
import time
from pathlib import Path

from mcap.reader import make_reader
from rclpy.serialization import deserialize_message

from . import interfaces as ifc


def message_class(type_name: str):
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def read_bag(path: str | Path) -> list[tuple[ifc.Topic, int, object]]:
    """(topic with its recorded QoS, log time ns, message) for every message, in log-time order."""
    out = []
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            qos = ifc.LATCHED if "durability: 1" in channel.metadata.get("offered_qos_profiles", "") else ifc.STREAM
            topic = ifc.Topic(channel.topic, schema.name, qos)
            out.append((topic, message.log_time, deserialize_message(message.data, message_class(schema.name))))
    return out


def replay(node, path: str | Path, rate: float = 1.0, hold: float = 2.0, spin=None) -> int:
    """Publish a bag's messages with their recorded QoS and timing (scaled by ``rate``); keep the
    publishers alive ``hold`` s so late subscribers of latched topics still get them."""
    messages = read_bag(path)
    pubs = {}
    t0_bag = messages[0][1] if messages else 0
    t0 = time.monotonic()
    for topic, stamp, msg in messages:
        if topic.name not in pubs:
            pubs[topic.name] = node.create_publisher(type(msg), topic.name, ifc.qos_profile(topic.qos))
        due = t0 + (stamp - t0_bag) / 1e9 / max(rate, 1e-6)
        while time.monotonic() < due:
            if spin:
                spin(min(0.05, due - time.monotonic()))
            else:
                time.sleep(min(0.05, max(0.0, due - time.monotonic())))
        pubs[topic.name].publish(msg)
    end = time.monotonic() + hold
    while time.monotonic() < end:
        if spin:
            spin(0.05)
        else:
            time.sleep(0.05)
    return len(messages)
