"""IMU noise model, push specification and the params-file duplicate-key check (issue 6)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nbt_common.params import ConfigError, load, read_params_file
from nbt_sim_bridge.disturbances import DisturbanceError, ImuNoise, ImuNoiseModel, Push, parse_push, pushes_due
from nbt_sim_bridge.node import SimBridgeParams

MPU6050 = ImuNoise(8.7e-5, 0.0087, 3.9e-3, 0.49, 0.00175, 0.0087)


def test_push_text_and_direction() -> None:
    assert parse_push("0.196@3.5") == Push(0.196, 3.5, 90.0)
    assert parse_push("0.4@2:-90") == Push(0.4, 2.0, -90.0)
    left = Push(0.196, 0.0, 90.0).world_impulse(0.0)
    assert np.allclose(left, [0.0, 0.196, 0.0])  # 90 deg: to the left, +y
    assert np.allclose(Push(1.0, 0.0, 0.0).world_impulse(math.pi / 2), [0.0, 1.0, 0.0])  # heading frame
    for bad in ("0.2", "x@1", "0.2@nan", "-1@2", "1@-2"):
        with pytest.raises(DisturbanceError):
            parse_push(bad)


def test_pushes_due_in_one_tick() -> None:
    pushes = (Push(1.0, 0.995), Push(1.0, 1.0), Push(1.0, 1.01))
    assert pushes_due(pushes, 1.0, 1.01) == [Push(1.0, 1.0)]


def test_imu_noise_has_the_density_and_bounded_biases() -> None:
    model = ImuNoiseModel(MPU6050, 0.01, np.random.default_rng(0))
    assert model.gyro_sigma == pytest.approx(8.7e-4) and model.accel_sigma == pytest.approx(0.039)
    assert np.all(np.abs(model.gyro_bias) <= 0.0087) and np.all(np.abs(model.accel_bias) <= 0.49)
    level = np.array([0.0, 0.0, 0.0, 1.0])
    samples = [model.apply(level, np.zeros(3), np.array([0.0, 0.0, 9.81])) for _ in range(4000)]
    omega = np.array([s[1] for s in samples])
    assert np.allclose(omega.mean(axis=0), model.gyro_bias, atol=1e-4)
    assert np.allclose(omega.std(axis=0), 8.7e-4, rtol=0.1)
    q = np.array([s[0] for s in samples])
    assert np.allclose(np.linalg.norm(q, axis=1), 1.0)
    tilt = 2 * q[:, :3]  # small rotation vector
    assert np.allclose(tilt.mean(axis=0), model.orientation_bias, atol=2e-4)
    with pytest.raises(DisturbanceError):
        ImuNoise(-1.0, 0, 0, 0, 0, 0)


def test_push_lists_of_unequal_length_are_a_config_error(tmp_path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text("sim_bridge:\n  ros__parameters:\n    push_impulses_ns: [0.2]\n    push_times_s: []\n"
                    "    push_directions_deg: []\n")
    with pytest.raises(ConfigError, match="push_times_s"):
        load(SimBridgeParams, "sim_bridge", path)


def test_a_duplicate_yaml_key_names_file_key_and_value(tmp_path) -> None:
    path = tmp_path / "dup.yaml"
    path.write_text("supervisor:\n  ros__parameters:\n    v_d: 0.2\n    v_d: 0.3\n")
    with pytest.raises(ConfigError) as err:
        read_params_file(path, "supervisor")
    assert str(path) in str(err.value) and "v_d" in str(err.value) and "0.3" in str(err.value)
    assert "duplicate key (line 4)" in str(err.value)
