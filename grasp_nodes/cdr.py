"""CDR serialisation of ROS 2 messages for the recorder (layer: ROS).

The bytes rclpy's ``serialize_message`` gives (classic CDR, little endian, as ROS 2's
middleware puts on the wire and rosbag2 stores), from the Python message classes' own
field list.  Loading rclpy's C extension and each package's type support costs a cold
`grasp plan` about 0.15 s; this walks the fields instead.  tests/test_cdr.py holds it to
rclpy's bytes and to rosbags, message by message, on every topic of a plan.

Layout: a 4-byte encapsulation header (0x00 0x01: CDR, little endian), then the fields in
order, each primitive aligned to its size (counted from after the header); a string is
its length with the terminating NUL (uint32), its UTF-8 bytes and the NUL; a sequence is
its length (uint32) and its elements; a fixed array only its elements; a nested message
its fields; a message without fields one zero byte (rosidl's placeholder member).  A
message whose size is fixed (no strings or sequences) is padded to a multiple of 4 bytes,
as Fast-CDR sizes it.
"""

from __future__ import annotations

import re
import struct

import numpy as np

HEADER = b"\x00\x01\x00\x00"

# rosidl type -> (struct code, size)
PRIMITIVES = {
    "boolean": ("?", 1), "octet": ("B", 1), "char": ("B", 1), "byte": ("B", 1), "uint8": ("B", 1), "int8": ("b", 1),
    "uint16": ("H", 2), "int16": ("h", 2), "uint32": ("I", 4), "int32": ("i", 4), "uint64": ("Q", 8), "int64": ("q", 8),
    "float": ("f", 4), "double": ("d", 8),
}
_SEQUENCE = re.compile(r"^sequence<(.+?)(?:, ?\d+)?>$")
_ARRAY = re.compile(r"^(.+)\[(\d+)\]$")
_PLANS: dict[type, list] = {}


class _Buffer:
    __slots__ = ("parts", "size")

    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.size = 0

    def align(self, n: int) -> None:
        pad = -self.size % n
        if pad:
            self.parts.append(b"\x00" * pad)
            self.size += pad

    def put(self, data: bytes) -> None:
        self.parts.append(data)
        self.size += len(data)

    def uint32(self, value: int) -> None:
        self.align(4)
        self.put(struct.pack("<I", value))

    def string(self, text: str) -> None:
        raw = text.encode()
        self.uint32(len(raw) + 1)
        self.put(raw + b"\x00")


def _element(type_name: str):
    """How to write one value of ``type_name``: ("prim", code, size), ("string",) or ("msg",)."""
    base = re.sub(r"<=\d+$", "", type_name)
    if base in PRIMITIVES:
        return ("prim",) + PRIMITIVES[base]
    if base == "string":
        return ("string",)
    if base == "wstring":
        raise TypeError("wstring fields are not supported by the CDR writer")
    if "/" in base:
        return ("msg",)
    raise TypeError(f"unknown field type '{type_name}'")


def _plan(cls: type) -> list:
    """Per field: (name, kind, element): kind "one", "seq" (counted) or "array" (fixed)."""
    plan = _PLANS.get(cls)
    if plan is None:
        plan = []
        for name, type_name in cls.get_fields_and_field_types().items():
            seq, arr = _SEQUENCE.match(type_name), _ARRAY.match(type_name)
            if seq:
                plan.append((name, "seq", _element(seq.group(1))))
            elif arr:
                plan.append((name, "array", _element(arr.group(1))))
            else:
                plan.append((name, "one", _element(type_name)))
        _PLANS[cls] = plan
    return plan


def _write_values(buf: _Buffer, element, values) -> None:
    if element[0] == "prim":
        code, size = element[1], element[2]
        if len(values) == 0:
            return
        buf.align(size)
        if code == "?":
            buf.put(bytes(bool(v) for v in values))
        elif isinstance(values, (bytes, bytearray)):
            buf.put(bytes(values))
        elif isinstance(values[0], bytes):  # byte[]: a list of one-byte bytes
            buf.put(b"".join(values))
        else:
            buf.put(np.asarray(values, dtype=np.dtype("<" + code)).tobytes())
    elif element[0] == "string":
        for v in values:
            buf.string(v)
    else:
        for v in values:
            _write_message(buf, v)


def _write_message(buf: _Buffer, msg) -> None:
    plan = _plan(type(msg))
    if not plan:
        buf.put(b"\x00")  # rosidl's structure_needs_at_least_one_member
        return
    for name, kind, element in plan:
        value = getattr(msg, name)
        if kind == "one":
            if element[0] == "prim":
                code, size = element[1], element[2]
                buf.align(size)
                if isinstance(value, (bytes, bytearray)):
                    buf.put(bytes(value))
                elif isinstance(value, str):  # a char
                    buf.put(value.encode("latin-1"))
                else:
                    buf.put(struct.pack("<" + code, value))
            elif element[0] == "string":
                buf.string(value)
            else:
                _write_message(buf, value)
        else:
            if kind == "seq":
                buf.uint32(len(value))
            _write_values(buf, element, value)


def _fixed_size(cls: type) -> bool:
    """Whether every message of ``cls`` has the same size: no strings or sequences, at any depth."""
    for name, kind, element in _plan(cls):
        if kind == "seq" or element[0] == "string":
            return False
        if element[0] == "msg":
            value = getattr(cls(), name)
            if not _fixed_size(type(value[0] if kind == "array" else value)):
                return False
    return True


_FIXED: dict[type, bool] = {}


def serialize(msg) -> bytes:
    """The CDR bytes of a rosidl-generated Python message, as rclpy.serialization.serialize_message
    gives them (with zero padding where Fast-CDR leaves whatever the buffer held)."""
    buf = _Buffer()
    _write_message(buf, msg)
    cls = type(msg)
    if cls not in _FIXED:
        _FIXED[cls] = _fixed_size(cls)
    if _FIXED[cls]:
        buf.align(4)  # Fast-CDR sizes a fixed-size message to its bound, a multiple of 4
    return HEADER + b"".join(buf.parts)
