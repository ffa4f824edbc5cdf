"""The robot description loader: values from config/nbt_description.yaml, faults named."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from nbt_common import LEGS
from nbt_common.params import ConfigError
from nbt_model.geometry import DESCRIPTION, DESCRIPTION_PATH, load_description


def test_description_values() -> None:
    d = DESCRIPTION
    assert (d.l1, d.l2, d.l3, d.l4) == (0.0110, 0.0656, 0.0866, 0.0110)
    np.testing.assert_array_equal(d.shoulder_positions["rf"], [0.085, -0.0544, 0.0])
    np.testing.assert_array_equal(d.shoulder_positions["lr"], [-0.103, 0.037, 0.0])
    np.testing.assert_allclose(d.joint_limits["lf"][1], [-np.pi / 4, np.pi / 2])
    np.testing.assert_allclose(d.joint_limits["rr"][1], [-np.pi / 2, np.pi / 4])
    np.testing.assert_allclose(d.joint_limits["rf"][2], [0.0, np.pi / 2])
    assert [d.knee_offset_sign(leg) for leg in LEGS] == [-1.0, -1.0, 1.0, 1.0]
    assert d.limits_array().shape == (4, 3, 2) and d.shoulders_array().shape == (4, 3)
    assert d.effort_limit == 1.0 and d.resolution == 0.0061
    with pytest.raises(ValueError):
        d.joint_limits["lf"][0, 0] = 0.0  # read-only


def edited(tmp_path: Path, section: str, key: str, value: object) -> Path:
    doc = yaml.safe_load(DESCRIPTION_PATH.read_text())
    if value is None:
        del doc[section][key]
    else:
        doc[section][key] = value
    path = tmp_path / "description.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


@pytest.mark.parametrize(
    ("section", "key", "value"),
    [
        ("kinematics", "l1", None),
        ("kinematics", "l2", 0.005),  # not longer than l1: no closed-form IK
        ("kinematics", "l3", -0.0866),
        ("kinematics", "l4", "long"),
        ("joint_limits", "knee", [1.0, 0.0]),
        ("joint_limits", "shoulder_pitch", [0.0]),
        ("actuator", "effort_limit", 0.0),
    ],
)
def test_bad_description_names_file_and_key(tmp_path: Path, section: str, key: str, value: object) -> None:
    path = edited(tmp_path, section, key, value)
    with pytest.raises(ConfigError) as err:
        load_description(path)
    assert err.value.source == str(path) and err.value.key == f"{section}.{key}"


def test_unreadable_description(tmp_path: Path) -> None:
    with pytest.raises(ConfigError):
        load_description(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("kinematics: [unclosed\n")
    with pytest.raises(ConfigError):
        load_description(bad)
