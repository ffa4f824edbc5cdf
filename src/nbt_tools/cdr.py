"""Exact CDR encoding and decoding from the schema text, for any message type.

``rclpy.serialization.serialize_message`` can return a buffer longer than the message (see
platform.md), and tf2_msgs has no Python class here, so bags are written from bytes received
with ``raw=True`` or from bytes encoded here with mcap-ros2-support's dynamic serializer, which
takes the schema text of :func:`nbt_tools.msgdefs.message_definition`.
"""

from __future__ import annotations

import struct
from array import array
from collections.abc import Callable, Mapping, Sequence
from functools import cache
from typing import Any

from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from nbt_tools.msgdefs import message_definition

__all__ = ["to_plain", "encode", "decode", "encode_tf_message", "TF_MESSAGE", "CdrError", "joint_positions",
           "odometry_pose", "clock_ns"]

TF_MESSAGE = "tf2_msgs/msg/TFMessage"
_ENCAPSULATION_LE = b"\x00\x01\x00\x00"
"""CDR little-endian encapsulation header."""


def to_plain(value: Any) -> Any:
    """An rclpy message as nested dicts and lists (arrays and numpy arrays become lists)."""
    if hasattr(value, "get_fields_and_field_types"):
        return {name: to_plain(getattr(value, name)) for name in value.get_fields_and_field_types()}
    if isinstance(value, (list, tuple, array)) or hasattr(value, "tolist"):
        items = value.tolist() if hasattr(value, "tolist") else list(value)
        return [to_plain(v) for v in items] if isinstance(items, list) else items
    return value


@cache
def _encoder(type_name: str) -> Callable[[Any], bytes]:
    return serialize_dynamic(type_name, message_definition(type_name))[type_name]


@cache
def _decoder(type_name: str) -> Callable[[bytes], Any]:
    return generate_dynamic(type_name, message_definition(type_name))[type_name]


def encode(type_name: str, message: Any) -> bytes:
    """CDR bytes (with the 4-byte encapsulation header) of an rclpy message or plain mapping."""
    return _encoder(type_name)(to_plain(message))


def decode(type_name: str, data: bytes) -> Any:
    """Decode CDR bytes into a dynamic message object (attributes named as the fields)."""
    return _decoder(type_name)(data)


def _align(buf: bytearray, size: int) -> None:
    # CDR aligns relative to the end of the 4-byte encapsulation header.
    buf.extend(b"\x00" * (-(len(buf) - 4) % size))


def _put_string(buf: bytearray, text: str) -> None:
    data = text.encode("utf-8") + b"\x00"
    _align(buf, 4)
    buf.extend(struct.pack("<I", len(data)))
    buf.extend(data)


def encode_tf_message(transforms: Sequence[Mapping[str, Any]]) -> bytes:
    """CDR of a tf2_msgs/msg/TFMessage from TransformStamped mappings (as :func:`encode` takes
    them), written directly: the recorder encodes one per joint-state message, and the generic
    dynamic encoder costs about ten times more."""
    buf = bytearray(_ENCAPSULATION_LE)
    buf.extend(struct.pack("<I", len(transforms)))
    for tf in transforms:
        header, transform = tf["header"], tf["transform"]
        _align(buf, 4)
        buf.extend(struct.pack("<iI", header["stamp"]["sec"], header["stamp"]["nanosec"]))
        _put_string(buf, header["frame_id"])
        _put_string(buf, tf["child_frame_id"])
        _align(buf, 8)
        t, r = transform["translation"], transform["rotation"]
        buf.extend(struct.pack("<7d", t["x"], t["y"], t["z"], r["x"], r["y"], r["z"], r["w"]))
    return bytes(buf)


class CdrError(ValueError):
    """CDR bytes too short or malformed for the expected message."""


class _Cursor:
    """Reads little-endian CDR primitives, aligned relative to the encapsulation header."""

    def __init__(self, data: bytes) -> None:
        if len(data) < 4 or data[:2] != _ENCAPSULATION_LE[:2]:
            raise CdrError("not little-endian CDR")
        self.data, self.pos = data, 4

    def _take(self, fmt: str, size: int, align: int) -> tuple:
        self.pos += -(self.pos - 4) % align
        end = self.pos + size
        if end > len(self.data):
            raise CdrError(f"message ends at byte {len(self.data)}, field needs {end}")
        value = struct.unpack_from(fmt, self.data, self.pos)
        self.pos = end
        return value

    def uint32(self) -> int:
        return self._take("<I", 4, 4)[0]

    def string(self) -> str:
        n = self.uint32()
        if n == 0 or self.pos + n > len(self.data):
            raise CdrError("bad string length")
        text = self.data[self.pos:self.pos + n - 1].decode("utf-8")
        self.pos += n
        return text

    def float64s(self, n: int) -> tuple[float, ...]:
        return self._take(f"<{n}d", 8 * n, 8) if n else ()

    def stamp_ns(self) -> int:
        sec, nanosec = self._take("<iI", 8, 4)
        return sec * 10**9 + nanosec


def joint_positions(data: bytes) -> tuple[int, dict[str, float]]:
    """(header stamp [ns], name -> position) of sensor_msgs/msg/JointState CDR bytes, without
    building the message (the recorder turns every joint state into /tf)."""
    c = _Cursor(data)
    stamp = c.stamp_ns()
    c.string()  # frame_id
    names = [c.string() for _ in range(c.uint32())]
    positions = c.float64s(c.uint32())
    if len(positions) != len(names):
        raise CdrError(f"{len(names)} joint names but {len(positions)} positions")
    return stamp, dict(zip(names, positions))


def odometry_pose(data: bytes) -> tuple[int, str, str, tuple[float, ...], tuple[float, ...]]:
    """(stamp [ns], frame_id, child_frame_id, position xyz [m], orientation xyzw) of
    nav_msgs/msg/Odometry CDR bytes."""
    c = _Cursor(data)
    stamp = c.stamp_ns()
    frame, child = c.string(), c.string()
    pose = c.float64s(7)
    return stamp, frame, child, pose[:3], pose[3:]


def clock_ns(data: bytes) -> int:
    """The time [ns] of rosgraph_msgs/msg/Clock CDR bytes."""
    return _Cursor(data).stamp_ns()
