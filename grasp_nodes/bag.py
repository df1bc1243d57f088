"""Recording plans to rosbag2-compatible MCAP files (layer: ROS).

Profile ros2, ros2msg schemas with their dependencies, CDR messages (``cdr.serialize``:
rclpy's bytes without loading rclpy), statistics, and each channel's ``offered_qos_profiles`` so a replay keeps
the recorded QoS.  A bag is written under a temporary name and renamed when complete:
a crash never leaves a truncated file under the final name.
"""

from __future__ import annotations

import os
import re
import time
from pathlib import Path

from mcap.writer import CompressionType, Writer

from . import interfaces as ifc
from .cdr import serialize

BUILTIN = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
           "int64", "uint64", "string", "wstring"}


def _share_dirs() -> list[Path]:
    import sys

    roots = [Path(sys.prefix) / "share"]
    for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if p:
            roots.append(Path(p) / "share")
    return roots


def _msg_text(pkg: str, name: str) -> str:
    for root in _share_dirs():
        f = root / pkg / "msg" / f"{name}.msg"
        if f.is_file():
            return f.read_text()
    raise FileNotFoundError(f"no message definition for {pkg}/msg/{name}")


def message_definition(type_name: str) -> str:
    """ros2msg schema text of "pkg/msg/Name": its .msg followed by every dependency."""
    pkg, _, name = type_name.split("/")
    seen: list[tuple[str, str]] = []
    texts: dict[tuple[str, str], str] = {}

    def visit(p: str, n: str) -> None:
        if (p, n) in texts:
            return
        text = _msg_text(p, n)
        texts[(p, n)] = text
        seen.append((p, n))
        for line in text.splitlines():
            line = line.split("#", 1)[0].strip()
            if not line or "=" in line.split()[0]:
                continue
            ftype = re.sub(r"\[.*\]$", "", line.split()[0])
            ftype = re.sub(r"<=\d+$", "", ftype)
            if ftype in BUILTIN or ftype.startswith("string<=") or ftype.startswith("wstring<="):
                continue
            if "/" in ftype:
                dp, dn = ftype.split("/")[0], ftype.split("/")[-1]
            else:
                dp, dn = p, ftype
            if len(line.split()) >= 2 and "=" in line.split()[1]:
                continue  # a constant
            visit(dp, dn)

    visit(pkg, name)
    out = texts[(pkg, name)].rstrip("\n")
    for p, n in seen[1:]:
        out += "\n" + "=" * 80 + f"\nMSG: {p}/{n}\n" + texts[(p, n)].rstrip("\n")
    return out + "\n"


def qos_yaml(kind: str) -> str:
    """offered_qos_profiles metadata in rosbag2's YAML layout."""
    durability = 1 if kind == ifc.LATCHED else 2  # transient local / volatile
    depth = 1 if kind == ifc.LATCHED else 10
    return ("- history: 1\n"
            f"  depth: {depth}\n"
            "  reliability: 1\n"
            f"  durability: {durability}\n"
            "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
            "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n"
            "  liveliness: 1\n"
            "  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
            "  avoid_ros_namespace_conventions: false")


class BagRecorder:
    """Write messages of declared topics to ``path`` (atomically, on close)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.partial")
        self._file = open(self._tmp, "wb")
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="grasp_nodes")
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}

    def _channel(self, topic: ifc.Topic) -> int:
        if topic.name not in self._channels:
            if topic.type not in self._schemas:
                self._schemas[topic.type] = self._writer.register_schema(
                    name=topic.type, encoding="ros2msg", data=message_definition(topic.type).encode())
            self._channels[topic.name] = self._writer.register_channel(
                topic=topic.name, message_encoding="cdr", schema_id=self._schemas[topic.type],
                metadata={"offered_qos_profiles": qos_yaml(topic.qos)})
        return self._channels[topic.name]

    def write(self, topic: ifc.Topic, msg, stamp_ns: int | None = None) -> None:
        t = time.time_ns() if stamp_ns is None else stamp_ns
        self._writer.add_message(self._channel(topic), log_time=t, data=serialize(msg), publish_time=t)

    def close(self) -> Path:
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())  # on disk before it takes its final name
        self._file.close()
        os.replace(self._tmp, self.path)  # complete or absent
        return self.path

    def abort(self) -> None:
        try:
            self._file.close()
        finally:
            self._tmp.unlink(missing_ok=True)


def plan_bag_path(folder: str | Path, scene_name: str, object_id: str) -> Path:
    """Where a plan is recorded when no name is asked for: ``<scene>_<object>_<time>.mcap``
    in ``folder``, the time to the microsecond so that plans in flight together never share one."""
    now = time.time()
    stamp = time.strftime("%Y%m%d-%H%M%S", time.localtime(now)) + f"_{int(now * 1e6) % 10**6:06d}"
    return Path(folder) / f"{scene_name}_{object_id}_{stamp}.mcap"


def record_plan(path: str | Path, messages: dict) -> Path:
    """Record a plan's messages (``convert.plan_messages``: {Topic: message}) to the bag
    ``path``, complete or not at all; the path written."""
    rec = BagRecorder(path)
    try:
        for topic, msg in messages.items():
            rec.write(topic, msg)
    except BaseException:
        rec.abort()
        raise
    return rec.close()


def sweep_partial_bags(folder: str | Path) -> list[Path]:
    """Delete the partial bags in ``folder`` left by recorders whose process is gone (killed
    while recording); returns what was deleted."""
    gone = []
    for p in Path(folder).glob(".*.partial"):
        try:
            pid = int(p.name.rsplit(".", 2)[-2])
        except ValueError:
            continue
        if not Path(f"/proc/{pid}").exists():
            p.unlink(missing_ok=True)
            gone.append(p)
    return gone
