"""QoS profiles as rosbag2 Jazzy records them (metadata version 9: string enums).

An offered QoS profile is stored per topic, as a YAML list in the MCAP channel metadata
(``offered_qos_profiles``, a string) and as a list in ``metadata.yaml``. Unset durations (0 in
rclpy) are written as infinite, as the middleware reports them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import yaml

__all__ = ["INFINITE", "QosProfile", "from_rclpy", "to_yaml", "from_yaml", "describe"]

INFINITE = {"sec": 9223372036, "nsec": 854775807}
"""rmw's infinite duration as rosbag2 writes it."""

_HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
_RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
_DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
_LIVELINESS = ("system_default", "automatic", "manual_by_topic", "unknown", "best_available")


@dataclass(frozen=True)
class QosProfile:
    """The QoS a publisher offers, in rosbag2's vocabulary (durations in ns, None = infinite)."""

    reliability: str = "reliable"
    durability: str = "volatile"
    history: str = "keep_last"
    depth: int = 10
    deadline_ns: int | None = None
    lifespan_ns: int | None = None
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int | None = None
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        for field, allowed in (("history", _HISTORY), ("reliability", _RELIABILITY),
                               ("durability", _DURABILITY), ("liveliness", _LIVELINESS)):
            if getattr(self, field) not in allowed:
                raise ValueError(f"QoS {field}={getattr(self, field)!r}: expected one of {allowed}")
        if self.depth < 0:
            raise ValueError(f"QoS depth={self.depth}: expected >= 0")

    def as_dict(self) -> dict[str, Any]:
        """The version-9 mapping rosbag2 writes."""

        def duration(ns: int | None) -> dict[str, int]:
            return dict(INFINITE) if ns is None else {"sec": ns // 10**9, "nsec": ns % 10**9}

        return {
            "history": self.history,
            "depth": self.depth,
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": duration(self.deadline_ns),
            "lifespan": duration(self.lifespan_ns),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": duration(self.liveliness_lease_duration_ns),
            "avoid_ros_namespace_conventions": self.avoid_ros_namespace_conventions,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> QosProfile:
        """Parse a version-9 mapping (as written by :meth:`as_dict` or rosbag2)."""

        def duration(key: str) -> int | None:
            value = data.get(key) or INFINITE
            if dict(value) == INFINITE:
                return None
            return int(value["sec"]) * 10**9 + int(value["nsec"])

        return cls(
            reliability=str(data.get("reliability", "reliable")),
            durability=str(data.get("durability", "volatile")),
            history=str(data.get("history", "keep_last")),
            depth=int(data.get("depth", 0)),
            deadline_ns=duration("deadline"),
            lifespan_ns=duration("lifespan"),
            liveliness=str(data.get("liveliness", "automatic")),
            liveliness_lease_duration_ns=duration("liveliness_lease_duration"),
            avoid_ros_namespace_conventions=bool(data.get("avoid_ros_namespace_conventions", False)),
        )


def from_rclpy(profile: Any) -> QosProfile:
    """Convert an ``rclpy.qos.QoSProfile`` (duck-typed: enum members with ``.name``)."""

    def duration(value: Any) -> int | None:
        ns = int(value.nanoseconds)
        return None if ns == 0 or ns >= INFINITE["sec"] * 10**9 else ns

    return QosProfile(
        reliability=profile.reliability.name.lower(),
        durability=profile.durability.name.lower(),
        history=profile.history.name.lower(),
        depth=int(profile.depth),
        deadline_ns=duration(profile.deadline),
        lifespan_ns=duration(profile.lifespan),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration_ns=duration(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def to_yaml(profiles: Sequence[QosProfile]) -> str:
    """The ``offered_qos_profiles`` string of an MCAP channel."""
    return yaml.safe_dump([p.as_dict() for p in profiles], sort_keys=False, default_flow_style=False)


def from_yaml(text: str) -> tuple[QosProfile, ...]:
    """Parse an ``offered_qos_profiles`` string; empty text gives no profiles."""
    data = yaml.safe_load(text) if text.strip() else []
    if not isinstance(data, list):
        raise ValueError("offered_qos_profiles: expected a YAML list")
    return tuple(QosProfile.from_dict(item) for item in data)


def describe(profile: QosProfile) -> str:
    """One line for ``nbt bag info``."""
    return f"{profile.reliability}, {profile.durability}, {profile.history} {profile.depth}"
