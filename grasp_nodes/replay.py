"""Reading bags back and publishing them; the executor (layer: ROS)."""

from __future__ import annotations

import importlib
import time
from datetime import UTC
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


_RELIABILITY = {1: "reliable", 2: "best_effort"}
_DURABILITY = {1: "transient_local", 2: "volatile"}
_HISTORY = {1: "keep_last", 2: "keep_all"}


def _qos_text(metadata: dict) -> str:
    """One line from a channel's offered_qos_profiles (rosbag2's YAML), e.g.
    "reliable, transient_local, keep_last 1"."""
    import yaml

    try:
        prof = (yaml.safe_load(metadata.get("offered_qos_profiles", "")) or [{}])[0]
    except yaml.YAMLError:
        return "unreadable"
    if not prof:
        return "not recorded"
    return (f"{_RELIABILITY.get(prof.get('reliability'), prof.get('reliability'))}, "
            f"{_DURABILITY.get(prof.get('durability'), prof.get('durability'))}, "
            f"{_HISTORY.get(prof.get('history'), prof.get('history'))} {prof.get('depth', '')}").rstrip()


def bag_info(path: str | Path) -> dict:
    """What `ros2 bag info` tells of a bag, and the plan's result: start and end (ns), duration
    (s), message count, and per topic its type, count and QoS; ``result`` (code, stage,
    message) from /grasp/result when the bag has it."""
    import struct

    from mcap.exceptions import McapError

    with open(path, "rb") as f:
        try:
            reader = make_reader(f)
            summary = reader.get_summary()
        except (McapError, EOFError, struct.error) as exc:
            raise ValueError(f"{path}: not a readable MCAP file ({type(exc).__name__}: {exc or 'cut short'})") from exc
        if summary is None or summary.statistics is None:
            raise ValueError(f"{path}: the MCAP file has no summary (truncated or still being written)")
        stats = summary.statistics
        topics = []
        for cid, ch in sorted(summary.channels.items(), key=lambda kv: kv[1].topic):
            topics.append({"topic": ch.topic, "type": summary.schemas[ch.schema_id].name,
                           "count": int(stats.channel_message_counts.get(cid, 0)), "qos": _qos_text(ch.metadata)})
        result = None
        for schema, _channel, message in reader.iter_messages(topics=[ifc.RESULT.name]):
            msg = deserialize_message(message.data, message_class(schema.name))
            result = {"code": int(msg.error_code), "stage": msg.stage, "message": msg.message}
    return {"path": str(path), "start_ns": int(stats.message_start_time), "end_ns": int(stats.message_end_time),
            "duration": (stats.message_end_time - stats.message_start_time) / 1e9,
            "messages": int(stats.message_count), "topics": topics, "result": result}


def format_bag_info(info: dict) -> str:
    from datetime import datetime

    def seconds(ns: int) -> str:  # exact: a float of seconds since 1970 keeps only about 0.1 us
        return f"{ns // 10**9}.{ns % 10**9:09d}"

    def when(ns: int) -> str:
        return f"{datetime.fromtimestamp(ns // 10**9, UTC).strftime('%Y-%m-%d %H:%M:%S')} UTC ({seconds(ns)})"

    lines = [f"Files:     {info['path']}", f"Duration:  {seconds(info['end_ns'] - info['start_ns'])} s",
             f"Start:     {when(info['start_ns'])}",
             f"End:       {when(info['end_ns'])}", f"Messages:  {info['messages']}", "Topics:"]
    w = max((len(t["topic"]) for t in info["topics"]), default=5)
    wt = max((len(t["type"]) for t in info["topics"]), default=4)
    for t in info["topics"]:
        lines.append(f"  {t['topic']:<{w}}  {t['type']:<{wt}}  count {t['count']:>4}  qos {t['qos']}")
    r = info["result"]
    if r is not None:
        lines.append(f"Result:    code {r['code']}" + (f" (stage {r['stage']})" if r["stage"] else "") + f": {r['message']}")
    else:
        lines.append("Result:    none (no /grasp/result in this bag)")
    return "\n".join(lines)
