"""Headless 3D frames of the NBT at recorded poses (``nbt bag render``), like the thesis' GSim view.

No physics is stepped: each frame places the base at a recorded odom -> base_link pose and sets
the joints to recorded angles, then PyBullet's ER_TINY_RENDERER (CPU, no display) draws it with
a camera that follows the base.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet
import pybullet_data
from pybullet_utils import bullet_client

from nbt_model.urdf_gen import URDF_PATH

__all__ = ["CameraView", "RenderError", "PoseRenderer"]


class RenderError(ValueError):
    """The URDF cannot be loaded or a pose is not finite."""


@dataclass(frozen=True)
class CameraView:
    """A camera orbiting the base: distance [m], yaw and pitch [deg], image size [px]."""

    width_px: int = 480
    height_px: int = 360
    distance_m: float = 0.55
    yaw_deg: float = 50.0
    pitch_deg: float = -25.0
    fov_deg: float = 60.0
    near_m: float = 0.01
    far_m: float = 5.0

    def __post_init__(self) -> None:
        if not (16 <= self.width_px <= 4096 and 16 <= self.height_px <= 4096):
            raise RenderError(f"image size {self.width_px}x{self.height_px}: expected 16..4096 px")
        if not self.distance_m > 0:
            raise RenderError(f"camera distance {self.distance_m} m: expected > 0")


class PoseRenderer:
    """Draws the robot of ``urdf_path`` at given base poses and joint angles."""

    def __init__(self, urdf_path: Path | str = URDF_PATH, view: CameraView = CameraView()) -> None:
        self.view = view
        self._client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        self._client.setAdditionalSearchPath(pybullet_data.getDataPath())
        self._client.loadURDF("plane.urdf")
        try:
            self._robot = self._client.loadURDF(str(urdf_path), useFixedBase=False,
                                                flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        except pybullet.error as exc:
            self._client.disconnect()
            raise RenderError(f"{urdf_path}: PyBullet cannot load it ({exc})") from None
        self._joints = {
            self._client.getJointInfo(self._robot, i)[1].decode(): i
            for i in range(self._client.getNumJoints(self._robot))
        }
        info = self._client.getDynamicsInfo(self._robot, -1)
        self._inertial_pos, self._inertial_orn = info[3], info[4]

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names of the loaded URDF."""
        return tuple(self._joints)

    def frame(self, base_position_m: Sequence[float], base_orientation_xyzw: Sequence[float],
              joint_positions: Mapping[str, float]) -> np.ndarray:
        """An RGB image (height x width x 3, uint8) of the robot at this pose.

        The base pose is that of the ``base_link`` origin in the world (odom); joints not in
        the URDF are ignored.
        """
        values = [*base_position_m, *base_orientation_xyzw, *joint_positions.values()]
        if not np.all(np.isfinite(values)):
            raise RenderError("pose contains a non-finite value")
        c = self._client
        # PyBullet places the base by its inertial frame: link origin * inertial offset.
        com_pos, com_orn = c.multiplyTransforms(base_position_m, base_orientation_xyzw,
                                                self._inertial_pos, self._inertial_orn)
        c.resetBasePositionAndOrientation(self._robot, com_pos, com_orn)
        for name, value in joint_positions.items():
            index = self._joints.get(name)
            if index is not None:
                c.resetJointState(self._robot, index, float(value))
        v = self.view
        view = c.computeViewMatrixFromYawPitchRoll(cameraTargetPosition=list(base_position_m),
                                                   distance=v.distance_m, yaw=v.yaw_deg, pitch=v.pitch_deg,
                                                   roll=0.0, upAxisIndex=2)
        projection = c.computeProjectionMatrixFOV(fov=v.fov_deg, aspect=v.width_px / v.height_px,
                                                  nearVal=v.near_m, farVal=v.far_m)
        _, _, rgba, _, _ = c.getCameraImage(v.width_px, v.height_px, viewMatrix=view,
                                            projectionMatrix=projection, shadow=0,
                                            renderer=pybullet.ER_TINY_RENDERER)
        return np.asarray(rgba, dtype=np.uint8).reshape(v.height_px, v.width_px, 4)[:, :, :3].copy()

    def close(self) -> None:
        """Disconnect the PyBullet client."""
        self._client.disconnect()

    def __enter__(self) -> PoseRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
