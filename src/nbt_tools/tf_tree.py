"""The tf tree of a URDF from joint positions, as robot_state_publisher computes it.

Each URDF joint gives one transform parent link -> child link: the fixed joints once, for
``/tf_static``; the movable joints (revolute, prismatic, continuous) for every joint-state
message, for ``/tf``. Forward kinematics by Pinocchio on the URDF (fixed base); transforms are
returned as plain mappings in the layout of geometry_msgs/msg/TransformStamped, ready for
:func:`nbt_tools.cdr.encode` of a tf2_msgs/msg/TFMessage.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio

__all__ = ["TfTreeError", "UrdfJoint", "TfTree", "stamp", "transform_stamped"]

_MOVABLE = ("revolute", "prismatic", "continuous")


class TfTreeError(ValueError):
    """The URDF cannot be parsed or a joint state does not fit it."""


@dataclass(frozen=True)
class UrdfJoint:
    """A URDF joint: name, type and the links it connects."""

    name: str
    type: str
    parent: str
    child: str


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


class TfTree:
    """Transforms of every URDF joint; build once per URDF, then call per joint state."""

    def __init__(self, urdf_xml: str) -> None:
        try:
            root = ET.fromstring(urdf_xml)
        except ET.ParseError as exc:
            raise TfTreeError(f"URDF is not valid XML: {exc}") from None
        joints = []
        for element in root.iter("joint"):
            parent, child = element.find("parent"), element.find("child")
            if parent is not None and child is not None:
                joints.append(UrdfJoint(element.get("name", ""), element.get("type", ""),
                                        parent.get("link", ""), child.get("link", "")))
        self.joints = tuple(joints)
        if not self.joints:
            raise TfTreeError("URDF has no joints")
        try:
            self._model = pinocchio.buildModelFromXML(urdf_xml)
        except (RuntimeError, ValueError) as exc:
            raise TfTreeError(f"Pinocchio cannot load the URDF: {exc}") from None
        self._data = self._model.createData()
        self._frame = {}
        for link in {j.parent for j in self.joints} | {j.child for j in self.joints}:
            fid = self._model.getFrameId(link, pinocchio.FrameType.BODY)
            if fid >= self._model.nframes:
                raise TfTreeError(f"link {link!r} not found in the Pinocchio model")
            self._frame[link] = fid
        self._q_index = {}
        for j in self.joints:
            if j.type in _MOVABLE:
                jid = self._model.getJointId(j.name)
                self._q_index[j.name] = (self._model.idx_qs[jid], self._model.nqs[jid])
        self._q = pinocchio.neutral(self._model)

    @property
    def movable_joints(self) -> tuple[str, ...]:
        """Names of the joints whose transforms go to ``/tf``."""
        return tuple(j.name for j in self.joints if j.type in _MOVABLE)

    def _relative(self, joints: Sequence[UrdfJoint], time_ns: int) -> list[dict[str, Any]]:
        pinocchio.framesForwardKinematics(self._model, self._data, self._q)
        out = []
        for j in joints:
            rel = self._data.oMf[self._frame[j.parent]].actInv(self._data.oMf[self._frame[j.child]])
            quat = pinocchio.Quaternion(rel.rotation).coeffs()  # x, y, z, w
            out.append(transform_stamped(j.parent, j.child, time_ns, rel.translation, quat))
        return out

    def static_transforms(self, time_ns: int = 0) -> list[dict[str, Any]]:
        """Transforms of the fixed joints (for ``/tf_static``)."""
        return self._relative([j for j in self.joints if j.type not in _MOVABLE], time_ns)

    def joint_transforms(self, positions: Mapping[str, float], time_ns: int) -> list[dict[str, Any]]:
        """Transforms of the movable joints at ``positions`` [rad or m] by joint name.

        Joints of the URDF not in ``positions`` keep their last value (zero at start); names
        not in the URDF are ignored, as robot_state_publisher does. Non-finite values raise.
        """
        for name, value in positions.items():
            index = self._q_index.get(name)
            if index is None:
                continue
            if not np.isfinite(value):
                raise TfTreeError(f"joint {name}: position {value} is not finite")
            start, nq = index
            if nq == 2:  # continuous joint: cos, sin
                self._q[start:start + 2] = (np.cos(value), np.sin(value))
            else:
                self._q[start] = value
        return self._relative([j for j in self.joints if j.type in _MOVABLE], time_ns)
