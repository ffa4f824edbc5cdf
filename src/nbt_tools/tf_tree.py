"""The tf tree of a URDF from joint positions, as robot_state_publisher computes it.

Each URDF joint gives one transform parent link -> child link: its ``<origin>`` followed by
the joint's motion (robot_state_publisher, KDL ``Joint::pose``): a rotation by the position
about ``<axis>`` for revolute and continuous joints, a translation along it for prismatic
ones. The fixed joints give their origin once, for ``/tf_static``; the movable joints one
transform each per joint-state message, for ``/tf``. Transforms are poses (translation x, y, z
[m], rotation quaternion x, y, z, w) computed for all movable joints at once in numpy, in the
layout :class:`nbt_tools.cdr.TfMessageLayout` encodes; :meth:`TfTree.joint_transforms` gives
them as mappings in the layout of geometry_msgs/msg/TransformStamped.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["TfTreeError", "UrdfJoint", "TfTree", "stamp", "transform_stamped", "rpy_to_quaternion"]

_MOVABLE = ("revolute", "prismatic", "continuous")
_ROTATING = ("revolute", "continuous")
_DEFAULT_AXIS = "1 0 0"
"""URDF's default joint axis."""


class TfTreeError(ValueError):
    """The URDF cannot be parsed or a joint state does not fit it."""


@dataclass(frozen=True)
class UrdfJoint:
    """A URDF joint: name, type, the links it connects, its origin [m, rad] and unit axis."""

    name: str
    type: str
    parent: str
    child: str
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)


def stamp(time_ns: int) -> dict[str, int]:
    """builtin_interfaces/msg/Time of a time in ns."""
    return {"sec": time_ns // 10**9, "nanosec": time_ns % 10**9}


def transform_stamped(parent: str, child: str, time_ns: int, translation: Sequence[float],
                      rotation_xyzw: Sequence[float]) -> dict[str, Any]:
    """A geometry_msgs/msg/TransformStamped as a plain mapping."""
    x, y, z = (float(v) for v in translation)
    qx, qy, qz, qw = (float(v) for v in rotation_xyzw)
    return {
        "header": {"stamp": stamp(time_ns), "frame_id": parent},
        "child_frame_id": child,
        "transform": {"translation": {"x": x, "y": y, "z": z},
                      "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}},
    }


def rpy_to_quaternion(rpy: np.ndarray) -> np.ndarray:
    """Quaternions x, y, z, w (n, 4) of URDF roll, pitch, yaw angles (n, 3) [rad]:
    R = Rz(yaw) Ry(pitch) Rx(roll)."""
    c, s = np.cos(rpy / 2.0).T, np.sin(rpy / 2.0).T
    return np.stack([s[0] * c[1] * c[2] - c[0] * s[1] * s[2],
                     c[0] * s[1] * c[2] + s[0] * c[1] * s[2],
                     c[0] * c[1] * s[2] - s[0] * s[1] * c[2],
                     c[0] * c[1] * c[2] + s[0] * s[1] * s[2]], axis=-1)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross products of (n, 3) arrays (np.cross costs several times more for n ~ 16)."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
                     a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=-1)


def _multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Row-wise Hamilton products p q of quaternions (n, 4) x, y, z, w."""
    pv, pw, qv, qw = p[:, :3], p[:, 3:], q[:, :3], q[:, 3:]
    return np.hstack([pw * qv + qw * pv + _cross(pv, qv), pw * qw - np.sum(pv * qv, axis=1, keepdims=True)])


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors v (n, 3) rotated by unit quaternions q (n, 4) x, y, z, w."""
    u, w = q[:, :3], q[:, 3:]
    t = 2.0 * _cross(u, v)
    return v + w * t + _cross(u, t)


def _floats(text: str | None, default: str, what: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in (text or default).split())
    except ValueError:
        values = ()
    if len(values) != 3 or not all(np.isfinite(values)):
        raise TfTreeError(f"{what}: expected three finite numbers, got {text!r}")
    return values  # type: ignore[return-value]


def _parse_joint(element: ET.Element) -> UrdfJoint | None:
    parent, child = element.find("parent"), element.find("child")
    if parent is None or child is None:
        return None
    name = element.get("name", "")
    origin, axis_element = element.find("origin"), element.find("axis")
    origin_get = origin.get if origin is not None else (lambda _key: None)
    axis = np.array(_floats(axis_element.get("xyz") if axis_element is not None else None, _DEFAULT_AXIS,
                            f"joint {name} axis"))
    norm = float(np.linalg.norm(axis))
    if element.get("type", "") in _MOVABLE and norm == 0.0:
        raise TfTreeError(f"joint {name}: zero axis")
    return UrdfJoint(name, element.get("type", ""), parent.get("link", ""), child.get("link", ""),
                     _floats(origin_get("xyz"), "0 0 0", f"joint {name} origin xyz"),
                     _floats(origin_get("rpy"), "0 0 0", f"joint {name} origin rpy"),
                     tuple(float(v) for v in axis / (norm or 1.0)))  # type: ignore[arg-type]


class TfTree:
    """Transforms of every URDF joint; build once per URDF, then call per joint state.

    Holds the movable joints' positions: joints not given keep their last value (zero at
    start), as robot_state_publisher does.
    """

    def __init__(self, urdf_xml: str) -> None:
        try:
            root = ET.fromstring(urdf_xml)
        except ET.ParseError as exc:
            raise TfTreeError(f"URDF is not valid XML: {exc}") from None
        links = {link.get("name") for link in root.iter("link")}
        self.joints = tuple(j for j in map(_parse_joint, root.iter("joint")) if j is not None)
        if not self.joints:
            raise TfTreeError("URDF has no joints")
        for j in self.joints:
            for link in (j.parent, j.child):
                if link not in links:
                    raise TfTreeError(f"joint {j.name}: link {link!r} is not in the URDF")
        self._static = tuple(j for j in self.joints if j.type not in _MOVABLE)
        self._movable = tuple(j for j in self.joints if j.type in _MOVABLE)
        self.movable_frames = tuple((j.parent, j.child) for j in self._movable)
        """(parent, child) of each movable joint, in the order of :meth:`joint_poses`."""
        self.static_frames = tuple((j.parent, j.child) for j in self._static)
        """(parent, child) of each fixed joint, in the order of :meth:`static_poses`."""
        self._index = {j.name: i for i, j in enumerate(self._movable)}
        self._origin_xyz = np.array([j.xyz for j in self._movable], dtype=np.float64).reshape(-1, 3)
        self._origin_q = rpy_to_quaternion(np.array([j.rpy for j in self._movable],
                                                    dtype=np.float64).reshape(-1, 3))
        axis = np.array([j.axis for j in self._movable], dtype=np.float64).reshape(-1, 3)
        self._rotating = np.array([[j.type in _ROTATING] for j in self._movable], dtype=bool).reshape(-1, 1)
        self._rotation_axis = axis * self._rotating
        """Axis in the joint frame for revolute/continuous joints, zero for prismatic."""
        self._slide_direction = _rotate(self._origin_q, axis) * ~self._rotating
        """Axis in the parent frame for prismatic joints, zero for revolute/continuous."""
        self._q = np.zeros(len(self._movable))
        self._selection: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray]] = {}

    @property
    def movable_joints(self) -> tuple[str, ...]:
        """Names of the joints whose transforms go to ``/tf``."""
        return tuple(j.name for j in self._movable)

    def static_poses(self) -> np.ndarray:
        """Poses (n, 7) of the fixed joints, parent -> child (for ``/tf_static``)."""
        xyz = np.array([j.xyz for j in self._static], dtype=np.float64).reshape(-1, 3)
        rpy = np.array([j.rpy for j in self._static], dtype=np.float64).reshape(-1, 3)
        return np.hstack([xyz, rpy_to_quaternion(rpy)])

    def set_positions(self, names: Sequence[str], positions: Sequence[float] | np.ndarray) -> None:
        """Set joint positions [rad or m] by name; names not in the URDF are ignored, as
        robot_state_publisher does. Non-finite values raise :class:`TfTreeError`."""
        key = tuple(names)
        selection = self._selection.get(key)
        if selection is None:
            pairs = [(k, self._index[name]) for k, name in enumerate(key) if name in self._index]
            selection = (np.array([k for k, _ in pairs], dtype=np.intp), np.array([i for _, i in pairs], dtype=np.intp))
            self._selection[key] = selection
        source, target = selection
        values = np.asarray(positions, dtype=np.float64)[source]
        if not np.isfinite(values).all():
            bad = int(np.flatnonzero(~np.isfinite(values))[0])
            raise TfTreeError(f"joint {key[source[bad]]}: position {values[bad]} is not finite")
        self._q[target] = values

    def joint_poses(self) -> np.ndarray:
        """Poses (n, 7) of the movable joints at the positions set, parent -> child: origin
        then rotation about (or translation along) the joint axis."""
        half = self._q[:, None] / 2.0
        motion = np.hstack([self._rotation_axis * np.sin(half), np.where(self._rotating, np.cos(half), 1.0)])
        return np.hstack([self._origin_xyz + self._slide_direction * self._q[:, None],
                          _multiply(self._origin_q, motion)])

    def static_transforms(self, time_ns: int = 0) -> list[dict[str, Any]]:
        """Transforms of the fixed joints (for ``/tf_static``)."""
        return _mappings(self.static_frames, self.static_poses(), time_ns)

    def joint_transforms(self, positions: Mapping[str, float], time_ns: int) -> list[dict[str, Any]]:
        """Transforms of the movable joints at ``positions`` [rad or m] by joint name
        (see :meth:`set_positions`)."""
        self.set_positions(list(positions), list(positions.values()))
        return _mappings(self.movable_frames, self.joint_poses(), time_ns)


def _mappings(frames: Sequence[tuple[str, str]], poses: np.ndarray, time_ns: int) -> list[dict[str, Any]]:
    return [transform_stamped(parent, child, time_ns, pose[:3], pose[3:])
            for (parent, child), pose in zip(frames, poses)]
