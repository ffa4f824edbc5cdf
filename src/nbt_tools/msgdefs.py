"""Message definitions in rosbag2's schema format and RIHS01 type hashes.

Both come from the installed message packages (``share/<pkg>/msg/<Type>.msg`` and ``.json``),
the files rosbag2 itself reads. ``tf2_msgs`` has no Python package here: its one message,
TFMessage, is vendored under ``nbt_tools/share`` with its type description and hash.

The schema text follows rosbag2_cpp's ``LocalMessageDefinitionSource``: the root type's ``.msg``
text verbatim, then every nested type once, depth first, each type's dependencies in sorted
order, each introduced by a newline, a line of 80 ``=`` and ``MSG: pkg/Type``.
"""

from __future__ import annotations

import json
import os
import re
import sys
from functools import cache
from pathlib import Path

__all__ = [
    "MessageTypeError",
    "SEPARATOR",
    "share_dirs",
    "type_name_of",
    "message_definition",
    "dependencies",
    "type_hash",
]

SEPARATOR = "=" * 80
"""Line between the types of a ros2msg schema."""

_PRIMITIVES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 "
    "string wstring time duration".split()
)
# rosbag2_cpp's MSG_FIELD_TYPE_REGEX: the type word at the start of a field line.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*((?:[a-zA-Z0-9_]+/)*[a-zA-Z0-9_]+)(?:\[[^\]]*\])?\s+")
_VENDORED = Path(__file__).resolve().parent / "share"


class MessageTypeError(ValueError):
    """A message type name is malformed or its definition is not installed."""


def share_dirs() -> tuple[Path, ...]:
    """Where ``<pkg>/msg/<Type>.msg`` files are looked up, first match wins."""
    roots = [Path(sys.prefix) / "share"]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            roots.append(Path(prefix) / "share")
    roots.append(_VENDORED)
    return tuple(dict.fromkeys(roots))


def type_name_of(msg_class: type) -> str:
    """The ROS 2 type name ``pkg/msg/Type`` of an rclpy message class."""
    package = msg_class.__module__.split(".")[0]
    return f"{package}/msg/{msg_class.__name__}"


def _split(type_name: str) -> tuple[str, str]:
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise MessageTypeError(f"malformed message type name {type_name!r} (expected pkg/msg/Type)")


def _find(package: str, name: str, suffix: str) -> Path | None:
    for root in share_dirs():
        path = root / package / "msg" / f"{name}{suffix}"
        if path.is_file():
            return path
    return None


@cache
def _msg_text(package: str, name: str) -> str:
    path = _find(package, name, ".msg")
    if path is None:
        raise MessageTypeError(f"no definition of {package}/msg/{name} in {[str(d) for d in share_dirs()]}")
    return path.read_text(encoding="utf-8")


def dependencies(type_name: str) -> tuple[str, ...]:
    """Direct nested types of a message as ``pkg/Type``, sorted (rosbag2's std::set order)."""
    package, name = _split(type_name)
    deps = set()
    for match in _FIELD_TYPE.finditer(_msg_text(package, name)):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return tuple(sorted(deps))


@cache
def message_definition(type_name: str) -> str:
    """The full ros2msg schema text of ``pkg/msg/Type``, exactly as rosbag2 writes it."""
    seen: set[str] = set()

    def append(current: str) -> str:
        package, name = _split(current)
        text = _msg_text(package, name)
        for dep in dependencies(current):
            if dep not in seen:
                seen.add(dep)
                text += f"\n{SEPARATOR}\nMSG: {dep}\n" + append(dep)
        return text

    return append(type_name)


@cache
def type_hash(type_name: str) -> str:
    """The RIHS01 type hash of ``pkg/msg/Type`` from its ``.json`` description, or ``""``."""
    package, name = _split(type_name)
    path = _find(package, name, ".json")
    if path is None:
        return ""
    full_name = f"{package}/msg/{name}"
    for entry in json.loads(path.read_text(encoding="utf-8")).get("type_hashes", []):
        if entry.get("type_name") == full_name:
            return str(entry["hash_string"])
    return ""
