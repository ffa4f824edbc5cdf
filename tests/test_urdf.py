"""The generated URDF: up to date, Table 3.1 masses, Table A.1 geometry, loads alike everywhere."""

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio
import pytest

from nbt_common import LEGS
from nbt_common.params import ConfigError
from nbt_model import kinematics
from nbt_model.geometry import joint_names
from nbt_model.urdf_gen import (
    JOINT_NAMES,
    URDF_PATH,
    box_inertia,
    build_tree,
    generate,
    main,
    read_description,
    to_urdf,
    trapezoid_prism_inertia,
)

TOTAL_MASS_KG = 1.3376  # Table 3.1
MASSES_KG = {"base_link": 0.29, "head": 0.058, "hip": 0.116, "neck": 0.116}  # Table 3.1
UPPER_LEG_KG, LOWER_LEG_KG = 0.116, 0.0734


@pytest.fixture(scope="module")
def urdf_xml() -> ET.Element:
    return ET.parse(URDF_PATH).getroot()


def test_committed_urdf_is_a_fresh_generation():
    assert URDF_PATH.read_text(encoding="utf-8") == generate(), "urdf/nbt.urdf is stale: run `make urdf`"
    assert main(["--check", "--out", str(URDF_PATH)]) == 0


def test_check_fails_on_a_stale_file(tmp_path):
    stale = tmp_path / "nbt.urdf"
    stale.write_text(generate().replace('<mass value="0.29"/>', '<mass value="0.3"/>'), encoding="utf-8")
    assert main(["--check", "--out", str(stale)]) == 1
    assert main(["--check", "--out", str(tmp_path / "missing.urdf")]) == 1
    assert main(["--out", str(stale)]) == 0
    assert main(["--check", "--out", str(stale)]) == 0


def test_generation_is_deterministic():
    desc = read_description()
    assert to_urdf(build_tree(desc)) == to_urdf(build_tree(read_description())) == generate()


def test_masses_per_table_3_1(urdf_xml):
    masses = {link.get("name"): float(link.find("inertial/mass").get("value")) for link in urdf_xml.iter("link")}
    assert sum(masses.values()) == pytest.approx(TOTAL_MASS_KG, abs=1e-12)
    for name, mass in MASSES_KG.items():
        assert masses[name] == mass
    for leg in LEGS:
        assert masses[f"{leg}_upper_leg"] == UPPER_LEG_KG
        assert masses[f"{leg}_lower_leg"] == LOWER_LEG_KG
        for frame in (f"{leg}_shoulder", f"{leg}_shoulder_pitch_link", f"{leg}_foot"):
            assert masses[frame] == 0.0


def test_only_boxes_and_spheres(urdf_xml):
    kinds = {child.tag for geometry in urdf_xml.iter("geometry") for child in geometry}
    assert kinds == {"box", "sphere"}


def test_joint_names_limits_and_axes(urdf_xml):
    joints = {j.get("name"): j for j in urdf_xml.iter("joint")}
    revolute = [n for n, j in joints.items() if j.get("type") == "revolute"]
    assert sorted(revolute) == sorted(JOINT_NAMES) and len(JOINT_NAMES) == 16
    axes = {"shoulder_pitch_joint": "0 1 0", "shoulder_roll_joint": "1 0 0", "knee_joint": "0 1 0"}
    for leg in LEGS:
        for name in joint_names(leg):
            joint = joints[name]
            limit = joint.find("limit")
            assert (float(limit.get("effort")), float(limit.get("velocity"))) == (1.0, 6.98)  # DX-113 [Tri]
            assert joint.find("axis").get("xyz") == axes[name.removeprefix(f"{leg}_")]
        roll = joints[f"{leg}_shoulder_roll_joint"].find("limit")
        expected = (-np.pi / 4, np.pi / 2) if leg[0] == "l" else (-np.pi / 2, np.pi / 4)
        assert (float(roll.get("lower")), float(roll.get("upper"))) == pytest.approx(expected, abs=1e-11)
    assert joints["hip_joint"].find("axis").get("xyz") == "-1 0 0"  # Table A.1 rows Ha, Hb
    assert joints["lr_shoulder_fixed_joint"].find("parent").get("link") == "hip"
    assert joints["lf_shoulder_fixed_joint"].find("parent").get("link") == "base_link"


def test_box_inertia_formula():
    assert box_inertia(12.0, (1.0, 2.0, 3.0)) == (13.0, 10.0, 5.0)


def test_trapezoid_prism_reduces_to_a_box():
    com_x, diag = trapezoid_prism_inertia(0.29, 0.17, 0.1, 0.1, 0.0464)
    assert com_x == 0.0
    assert diag == pytest.approx(box_inertia(0.29, (0.17, 0.1, 0.0464)), rel=1e-13)


def test_trapezoid_prism_against_numerical_integration():
    mass, length, front, rear, height = 0.29, 0.17, 0.1088, 0.0368, 0.0464
    com_x, diag = trapezoid_prism_inertia(mass, length, front, rear, height)
    assert com_x == pytest.approx(length * (front - rear) / (6 * (front + rear)), rel=1e-14)  # 0.0140 m
    n = 4000  # midpoint rule in x; the y and z integrals of a slab are exact
    x = (np.arange(n) + 0.5) / n * length - length / 2
    w = rear + (front - rear) * (x + length / 2) / length
    dm = mass * w / w.sum()
    assert com_x == pytest.approx(float(dm @ x) / mass, rel=1e-6)
    sxx = float(dm @ (x - com_x) ** 2)
    syy = float(dm @ (w**2 / 12))
    szz = mass * height**2 / 12
    assert diag == pytest.approx((syy + szz, sxx + szz, sxx + syy), rel=1e-6)


def _pinocchio():
    model = pinocchio.buildModelFromUrdf(str(URDF_PATH), pinocchio.JointModelFreeFlyer())
    return model, model.createData()


def _configuration(model, angles: dict[str, float]) -> np.ndarray:
    q = pinocchio.neutral(model)
    for name, value in angles.items():
        q[model.joints[model.getJointId(name)].idx_q] = value
    return q


def _random_angles(rng: np.random.Generator, hip: bool = False) -> dict[str, float]:
    limits = {}
    for leg in LEGS:
        limits.update(zip(joint_names(leg), kinematics.DESCRIPTION.joint_limits[leg]))
    angles = {name: rng.uniform(lo, hi) for name, (lo, hi) in limits.items()}
    for name in ("neck_tilt_joint", "neck_pan_joint", "head_tilt_joint") + (("hip_joint",) if hip else ()):
        angles[name] = rng.uniform(-0.5, 0.5)
    return angles


def test_straight_lf_foot_in_pinocchio():
    model, data = _pinocchio()
    pinocchio.framesForwardKinematics(model, data, pinocchio.neutral(model))
    foot = data.oMf[model.getFrameId("lf_foot")].translation
    assert foot == pytest.approx([0.096, 0.0544, -0.1632], abs=1e-12)
    assert model.existFrame("lf_shoulder") and model.existFrame("base_link")


def test_pinocchio_feet_agree_with_forward_kinematics():
    """Pinocchio frames of {leg}_foot vs nbt_model.kinematics over random joint samples."""
    model, data = _pinocchio()
    rng = np.random.default_rng(2)
    worst = 0.0
    for _ in range(500):
        angles = _random_angles(rng)
        pinocchio.framesForwardKinematics(model, data, _configuration(model, angles))
        for leg in LEGS:
            q = [angles[n] for n in joint_names(leg)]
            expected = kinematics.forward_base(leg, q)
            worst = max(worst, float(np.max(np.abs(data.oMf[model.getFrameId(f"{leg}_foot")].translation - expected))))
            shoulder = data.oMf[model.getFrameId(f"{leg}_shoulder")].translation
            assert shoulder == pytest.approx(kinematics.DESCRIPTION.shoulder_positions[leg], abs=1e-15)
    assert worst < 1e-9


@pytest.mark.physics
def test_pybullet_and_pinocchio_agree_on_mass_cm_and_feet():
    import pybullet
    from pybullet_utils import bullet_client

    model, data = _pinocchio()
    client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
    try:
        robot = client.loadURDF(str(URDF_PATH), flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        links = range(-1, client.getNumJoints(robot))
        index = {client.getJointInfo(robot, j)[1].decode(): j for j in links if j >= 0}
        masses = np.array([client.getDynamicsInfo(robot, j)[0] for j in links])
        assert masses.sum() == pytest.approx(TOTAL_MASS_KG, abs=1e-12)
        assert pinocchio.computeTotalMass(model) == pytest.approx(TOTAL_MASS_KG, abs=1e-12)
        # PyBullet poses the base by its centre-of-mass frame: put base_link at the origin.
        base_com = client.getDynamicsInfo(robot, -1)[3]
        assert base_com == pytest.approx((0.0140110, 0.0, 0.0), abs=1e-7)
        client.resetBasePositionAndOrientation(robot, base_com, (0.0, 0.0, 0.0, 1.0))
        rng = np.random.default_rng(3)
        tol = 1e-7  # PyBullet keeps URDF numbers in single precision (errors ~2e-9 m seen)
        for _ in range(20):
            angles = _random_angles(rng, hip=True)
            for name, value in angles.items():
                client.resetJointState(robot, index[name], value)
            coms = [np.array(client.getBasePositionAndOrientation(robot)[0])]
            coms += [np.array(client.getLinkState(robot, j, computeForwardKinematics=1)[0]) for j in links if j >= 0]
            cm_bullet = masses @ np.array(coms) / masses.sum()
            q = _configuration(model, angles)
            assert cm_bullet == pytest.approx(pinocchio.centerOfMass(model, data, q), abs=tol)
            pinocchio.framesForwardKinematics(model, data, q)
            for leg in LEGS:
                foot = np.array(client.getLinkState(robot, index[f"{leg}_foot_fixed_joint"], computeForwardKinematics=1)[4])
                assert foot == pytest.approx(data.oMf[model.getFrameId(f"{leg}_foot")].translation, abs=tol)
    finally:
        client.disconnect()


def test_rear_shoulders_ride_on_the_hip():
    """theta_H turns the hip, and with it the rear legs, about -x through (-0.103, 0, 0)."""
    model, data = _pinocchio()
    rng = np.random.default_rng(4)
    hip = np.array([-0.103, 0.0, 0.0])
    for _ in range(50):
        angles = _random_angles(rng, hip=True)
        h = angles["hip_joint"]
        c, s = np.cos(h), np.sin(h)
        about_minus_x = np.array([[1, 0, 0], [0, c, s], [0, -s, c]])
        pinocchio.framesForwardKinematics(model, data, _configuration(model, angles))
        for leg in LEGS:
            expected = kinematics.forward_base(leg, [angles[n] for n in joint_names(leg)])
            if leg[1] == "r":
                expected = hip + about_minus_x @ (expected - hip)
            assert data.oMf[model.getFrameId(f"{leg}_foot")].translation == pytest.approx(expected, abs=1e-12)


def test_incomplete_description_is_a_config_error(tmp_path):
    broken = tmp_path / "nbt_description.yaml"
    broken.write_text(URDF_PATH.parent.parent.joinpath("config", "nbt_description.yaml").read_text()
                      .replace("  head_offset_x:", "  head_offset:"), encoding="utf-8")
    with pytest.raises(ConfigError, match="head_offset_x"):
        generate(broken)
    with pytest.raises(SystemExit) as exit_info:
        main(["--description", str(broken), "--out", str(tmp_path / "x.urdf")])
    assert exit_info.value.code == 2
