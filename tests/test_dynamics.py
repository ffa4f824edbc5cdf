"""Dynamics (ch. 11, app. D): CM, eq. 11.5 torques, the weight split of eq. 11.3/11.4."""

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nbt_common import LEGS
from nbt_model import kinematics
from nbt_model.dynamics import (
    DegenerateSupport,
    DynamicsError,
    InvalidSupportSet,
    RobotDynamics,
    weight_split,
)
from nbt_model.geometry import joint_names
from nbt_model.urdf_gen import JOINT_NAMES, build_tree, read_description

G = 9.81
TOTAL_MASS_KG = 1.3376  # Table 3.1
UPPER_BODY_CM_X = 0.0056  # ch. 11: CM of body + hip + neck + head in {1}
SUPPORT_SETS = [s for n in (2, 3, 4) for s in itertools.combinations(LEGS, n)]
RECTANGLE = {"lf": (0.1, 0.05), "rf": (0.1, -0.05), "lr": (-0.1, 0.05), "rr": (-0.1, -0.05)}


@pytest.fixture(scope="module")
def dyn() -> RobotDynamics:
    return RobotDynamics()


def _random_angles(rng: np.random.Generator) -> dict[str, float]:
    angles = {}
    for leg in LEGS:
        angles.update(zip(joint_names(leg), rng.uniform(*kinematics.DESCRIPTION.joint_limits[leg].T)))
    for name in ("hip_joint", "neck_tilt_joint", "neck_pan_joint", "head_tilt_joint"):
        angles[name] = rng.uniform(-0.5, 0.5)
    return angles


def _rotation(axis, angle: float) -> np.ndarray:
    x, y, z = axis
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]], dtype=float)
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _link_poses(tree, angles: dict[str, float]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(rotation, origin) of every link in base_link by a plain walk down the generated tree."""
    pose = {"base_link": (np.eye(3), np.zeros(3))}
    for joint in tree.joints:
        rot, pos = pose[joint.parent]
        child_pos = pos + rot @ np.array(joint.origin)
        child_rot = rot @ _rotation(joint.axis, angles.get(joint.name, 0.0)) if joint.type == "revolute" else rot
        pose[joint.child] = (child_rot, child_pos)
    return pose


def _hand_centre_of_mass(tree, angles: dict[str, float]) -> np.ndarray:
    """CM from link masses and :func:`_link_poses` (no Pinocchio)."""
    pose = _link_poses(tree, angles)
    moment = sum(link.inertial.mass * (pose[link.name][0] @ link.inertial.com + pose[link.name][1]) for link in tree.links)
    return moment / tree.total_mass


def test_total_mass_and_gravity(dyn):
    assert dyn.total_mass == pytest.approx(TOTAL_MASS_KG, abs=1e-12)
    assert dyn.gravity == G


def test_centre_of_mass_matches_a_hand_computation(dyn):
    tree = build_tree(read_description())
    rng = np.random.default_rng(5)
    for _ in range(200):
        angles = _random_angles(rng)
        assert np.max(np.abs(dyn.centre_of_mass(angles) - _hand_centre_of_mass(tree, angles))) < 1e-12
    as_array = np.array([angles[n] for n in JOINT_NAMES])
    assert np.array_equal(dyn.centre_of_mass(as_array), dyn.centre_of_mass(angles))


def test_upper_body_centre_of_mass_near_thesis(dyn):
    cm = dyn.upper_body_centre_of_mass({})
    assert cm[0] == pytest.approx(UPPER_BODY_CM_X, abs=1e-5)  # 0.005595 m
    assert cm[1] == 0.0


def test_bad_joint_input_raises(dyn):
    with pytest.raises(DynamicsError, match="unknown joint"):
        dyn.centre_of_mass({"lf_elbow_joint": 0.0})
    with pytest.raises(DynamicsError, match="non-finite"):
        dyn.centre_of_mass({"lf_knee_joint": float("nan")})
    with pytest.raises(DynamicsError, match="shape"):
        dyn.centre_of_mass(np.zeros(12))
    with pytest.raises(DynamicsError, match="unknown leg"):
        dyn.leg_torques("xx", {})


def _leg_q(leg: str, q3) -> dict[str, float]:
    return dict(zip(joint_names(leg), q3))


def test_gravity_torque_of_a_horizontal_leg(dyn):
    """theta1 = pi/2 puts the straight LF leg horizontal, backward: tau1 = g sum(m d)."""
    d = kinematics.DESCRIPTION
    upper_arm = (d.l1 + d.l2) / 2  # UL centre behind the pitch axis
    lower_arm = d.l1 + d.l2 + d.l3 / 2
    expected = G * (0.116 * upper_arm + 0.0734 * lower_arm)
    tau = dyn.leg_torques("lf", _leg_q("lf", (math.pi / 2, 0.0, 0.0)))
    assert tau[0] == pytest.approx(expected, abs=1e-12)
    assert tau[2] == pytest.approx(G * 0.0734 * d.l3 / 2, abs=1e-12)


def test_inertia_about_the_pitch_axis(dyn):
    """Table D.1 test 1 with Table D.2 test C (qdd1 = 1): tau1 = I_yy about the axis + G."""
    d = kinematics.DESCRIPTION
    ul, ll = (0.0368, 0.0368, 0.0755), (0.01, 0.01, 0.0866)
    i_ul = 0.116 / 12 * (ul[0] ** 2 + ul[2] ** 2) + 0.116 * ((d.l1 + d.l2) / 2) ** 2
    i_ll = 0.0734 / 12 * (ll[0] ** 2 + ll[2] ** 2) + 0.0734 * (d.l4**2 + (d.l1 + d.l2 + d.l3 / 2) ** 2)
    gravity = -0.0734 * G * d.l4  # the LL hangs l4 ahead of the axis
    tau = dyn.leg_torques("lf", {}, qdd=_leg_q("lf", (1.0, 0.0, 0.0)))
    assert tau[0] == pytest.approx(i_ul + i_ll + gravity, abs=1e-12)


def test_eq_11_5_terms(dyn):
    """tau = M qdd + V + G: linear in qdd, V quadratic in qd, M symmetric positive definite."""
    rng = np.random.default_rng(7)
    for leg in LEGS:
        q = _random_angles(rng)
        qd = _leg_q(leg, rng.normal(size=3))
        g = dyn.leg_torques(leg, q)
        columns = [dyn.leg_torques(leg, q, qdd=_leg_q(leg, e)) - g for e in np.eye(3)]
        mass = np.array(columns).T
        assert np.allclose(mass, mass.T, atol=1e-15) and np.all(np.linalg.eigvalsh(mass) > 0)
        v1 = dyn.leg_torques(leg, q, qd) - g
        v2 = dyn.leg_torques(leg, q, {k: 2 * v for k, v in qd.items()}) - g
        assert np.allclose(v2, 4 * v1, atol=1e-14)
        qdd = rng.normal(size=3)
        total = dyn.leg_torques(leg, q, qd, _leg_q(leg, qdd))
        assert np.allclose(total, mass @ qdd + v1 + g, atol=1e-14)


def test_foot_jacobian_matches_kinematics_and_finite_differences(dyn):
    rng = np.random.default_rng(11)
    for leg in LEGS:
        q = _random_angles(rng)
        q["hip_joint"] = 0.0
        q3 = np.array([q[n] for n in joint_names(leg)])
        jac = dyn.foot_jacobian(leg, q)
        # kinematics.jacobian is in {xx0}; base_link axes: p_rep = (-P_y, P_z, -P_x)
        thesis = kinematics.jacobian(leg, q3)
        assert np.allclose(jac, np.array([-thesis[1], thesis[2], -thesis[0]]), atol=1e-12)
        # a point fixed to the lower leg, near the bottom of the foot sphere
        tree = build_tree(read_description())
        rot, origin = _link_poses(tree, q)[f"{leg}_lower_leg"]
        local = rot.T @ (dyn.foot_positions(q)[leg] + np.array([0.003, -0.002, -0.005]) - origin)
        point = rot @ local + origin
        jac_point = dyn.foot_jacobian(leg, q, point)
        eps = 1e-7
        for k, name in enumerate(joint_names(leg)):
            rot_k, origin_k = _link_poses(tree, dict(q, **{name: q[name] + eps}))[f"{leg}_lower_leg"]
            assert np.allclose((rot_k @ local + origin_k - point) / eps, jac_point[:, k], atol=1e-6)
        assert not np.allclose(jac_point, jac, atol=1e-4)


def test_foot_force_enters_as_minus_j_transpose(dyn):
    q = _random_angles(np.random.default_rng(13))
    force = np.array([0.3, -0.2, 3.0])
    for leg in LEGS:
        expected = dyn.leg_torques(leg, q) - dyn.foot_jacobian(leg, q).T @ force
        assert np.allclose(dyn.leg_torques(leg, q, foot_force=force), expected, atol=1e-15)


# -- weight split -------------------------------------------------------------------------

coordinate = st.floats(-0.2, 0.2, allow_nan=False)


@settings(max_examples=300)
@given(cx=coordinate, cy=st.floats(-0.08, 0.08), jitter=st.lists(st.floats(-0.02, 0.02), min_size=8, max_size=8))
def test_split_sums_to_weight_for_every_support_set(cx, cy, jitter):
    feet = {leg: np.add(RECTANGLE[leg], jitter[2 * i: 2 * i + 2]) for i, leg in enumerate(LEGS)}
    weight = TOTAL_MASS_KG * G
    for legs in SUPPORT_SETS:
        split = weight_split(legs, (cx, cy), feet, weight)
        assert set(split.loads) == set(legs)
        assert sum(split.loads.values()) == pytest.approx(weight, rel=1e-12)


@settings(max_examples=200)
@given(cx=st.floats(-0.1, 0.1), cy=st.floats(-0.05, 0.05))
def test_split_balances_moments_where_statically_determinate(cx, cy):
    """Two legs: moment about the support line's normal; three legs and a rectangle: full."""
    cm = np.array([cx, cy])
    for legs in SUPPORT_SETS:
        split = weight_split(legs, cm, RECTANGLE, 1.0)
        feet = np.array([RECTANGLE[leg] for leg in split.loads])
        loads = np.array(list(split.loads.values()))
        centre = loads @ feet
        if len(legs) == 2:
            direction = feet[1] - feet[0]
            assert centre @ direction == pytest.approx(cm @ direction, abs=1e-12)
        else:
            assert centre == pytest.approx(cm, abs=1e-12)
        assert split.supported == bool(np.all(loads >= 0.0))


def test_split_thesis_examples():
    weight = TOTAL_MASS_KG * G
    quarters = weight_split(LEGS, (0.0, 0.0), RECTANGLE, weight)
    assert all(v == pytest.approx(weight / 4, rel=1e-12) for v in quarters.loads.values())
    diagonal = weight_split(("rf", "lr"), (0.05, -0.025), RECTANGLE, weight)  # eq. 11.3, on the diagonal
    assert diagonal.loads == pytest.approx({"rf": 0.75 * weight, "lr": 0.25 * weight}, rel=1e-12)
    front_heavy = weight_split(LEGS, (0.05, 0.0), RECTANGLE, weight)
    assert front_heavy.loads["lf"] == pytest.approx(0.5 * 0.75 * weight, rel=1e-12)


def test_eq_11_4_as_printed_does_not_sum_to_weight():
    """The printed 11.4a/b use L_CM->R in the front-back factor: the sum misses m g."""
    left, right, front, back = 0.05, 0.05, 0.05, 0.15  # CM at (0.05, 0) in RECTANGLE
    lr = left + right
    printed = [right / lr * right / (front + back), left / lr * right / (front + back),
               right / lr * front / (front + back), left / lr * front / (front + back)]
    assert sum(printed) == pytest.approx(0.5)  # instead of 1
    corrected = weight_split(LEGS, (0.05, 0.0), RECTANGLE, 1.0)
    assert sum(corrected.loads.values()) == pytest.approx(1.0, rel=1e-12)


def test_split_outside_support_is_flagged_not_clipped():
    split = weight_split(("rf", "lr"), (0.2, -0.1), RECTANGLE, 10.0)
    assert not split.supported and split.loads["lr"] < 0.0
    assert sum(split.loads.values()) == pytest.approx(10.0)


def test_split_rejects_bad_support_sets():
    for legs in [("lf",), ("lf", "lf"), ("lf", "xx"), ()]:
        with pytest.raises(InvalidSupportSet):
            weight_split(legs, (0, 0), RECTANGLE, 1.0)
    with pytest.raises(DegenerateSupport):
        weight_split(("lf", "rf"), (0, 0), {"lf": (0, 0), "rf": (0, 0)}, 1.0)
    with pytest.raises(DegenerateSupport):
        weight_split(("lf", "rf", "lr"), (0, 0), {"lf": (0, 0), "rf": (1, 0), "lr": (2, 0)}, 1.0)
    with pytest.raises(DynamicsError):
        weight_split(("lf", "rf"), (float("nan"), 0), RECTANGLE, 1.0)
    with pytest.raises(DynamicsError):
        weight_split(("lf", "rf"), (0, 0), RECTANGLE, 0.0)


def test_stance_torques_carry_the_split(dyn):
    q = {}
    for leg in LEGS:
        q.update(_leg_q(leg, kinematics.inverse(leg, [0.135, 0.0, 0.0])))
    torques, split = dyn.stance_torques(("rf", "lr"), q)
    assert sum(split.loads.values()) == pytest.approx(TOTAL_MASS_KG * G, rel=1e-12)
    for leg in LEGS:
        force = np.array([0.0, 0.0, split.loads.get(leg, 0.0)])
        assert np.allclose(torques[leg], dyn.leg_torques(leg, q) - dyn.foot_jacobian(leg, q).T @ force, atol=1e-15)
    assert np.allclose(torques["lf"], dyn.leg_torques("lf", q), atol=1e-15)  # swing leg: no load


@pytest.mark.physics
def test_static_stance_torques_match_pybullet_motors(dyn):
    """Four feet down in PyBullet: G - J^T F from PyBullet's contact forces = its motor torques."""
    from nbt_sim_bridge.physics import PhysicsWorld

    pose = {}
    for leg in LEGS:
        pose.update(_leg_q(leg, kinematics.inverse(leg, [0.135, 0.0, 0.0])))
    with PhysicsWorld(time_step=1.0 / 240.0) as world:
        world.reset(pose)
        world.step(480)
        names, q, qd, efforts = world.joint_states()
        base = world.base_state()
        rot = np.array(world.client.getMatrixFromQuaternion(base.orientation_xyzw.tolist())).reshape(3, 3)
        contacts = world.foot_contact_forces()
    angles, rates = dict(zip(names, q)), dict(zip(names, qd))
    worst = 0.0
    for i, leg in enumerate(LEGS):
        contact = contacts[leg]
        point = rot.T @ (contact.point - base.position)
        tau = dyn.leg_torques(leg, angles, rates, None, contact.total, contact_point=point, base_orientation=rot)
        worst = max(worst, float(np.max(np.abs(tau - efforts[3 * i: 3 * i + 3]))))
    assert worst < 0.02  # measured about 1e-5 N m
    split = dyn.weight_split(LEGS, angles, rot)
    normal = {leg: contacts[leg].normal[2] for leg in LEGS}
    assert sum(normal.values()) == pytest.approx(sum(split.loads.values()), rel=2e-3)
    # The front/rear sums are statically determinate and agree; the diagonal share is not
    # (PyBullet's depends on settling): eq. 11.4 is within 0.5 N per foot (docs/model_dynamics.md).
    front = ("lf", "rf")
    assert sum(split.loads[leg] for leg in front) == pytest.approx(sum(normal[leg] for leg in front), rel=5e-3)
    assert max(abs(split.loads[leg] - normal[leg]) for leg in LEGS) < 0.5


def test_split_follows_the_body_tilt(dyn):
    """Pitching the body nose-down moves the CM forward over the feet: front legs load up."""
    q = {}
    for leg in LEGS:
        q.update(_leg_q(leg, kinematics.inverse(leg, [0.135, 0.0, 0.0])))
    level = dyn.weight_split(LEGS, q)
    pitch = 0.2
    nose_down = np.array([[math.cos(pitch), 0, math.sin(pitch)], [0, 1, 0], [-math.sin(pitch), 0, math.cos(pitch)]])
    tilted = dyn.weight_split(LEGS, q, nose_down)
    assert tilted.loads["lf"] > level.loads["lf"] and tilted.loads["lr"] < level.loads["lr"]
    assert sum(tilted.loads.values()) == pytest.approx(TOTAL_MASS_KG * G, rel=1e-12)
    torques, split = dyn.stance_torques(LEGS, q, base_orientation=nose_down)
    assert split == tilted


@pytest.mark.physics
def test_leg_torques_match_pybullet_inverse_dynamics(dyn):
    """Eq. 11.5 with velocities and accelerations vs PyBullet's own inverse dynamics (base fixed)."""
    import pybullet
    from pybullet_utils import bullet_client

    from nbt_model.urdf_gen import URDF_PATH

    client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
    try:
        client.setGravity(0.0, 0.0, -G)
        robot = client.loadURDF(str(URDF_PATH), useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE)
        revolute = [client.getJointInfo(robot, j)[1].decode() for j in range(client.getNumJoints(robot))
                    if client.getJointInfo(robot, j)[2] == pybullet.JOINT_REVOLUTE]
        rng = np.random.default_rng(17)
        worst = 0.0
        for _ in range(20):
            q, qd, qdd = _random_angles(rng), {}, {}
            for name in JOINT_NAMES:
                qd[name], qdd[name] = rng.normal(scale=3.0), rng.normal(scale=30.0)
            tau_bullet = dict(zip(revolute, client.calculateInverseDynamics(
                robot, [q[n] for n in revolute], [qd[n] for n in revolute], [qdd[n] for n in revolute])))
            for leg in LEGS:
                expected = [tau_bullet[n] for n in joint_names(leg)]
                worst = max(worst, float(np.max(np.abs(dyn.leg_torques(leg, q, qd, qdd) - expected))))
        assert worst < 1e-12  # measured 3e-17 N m
    finally:
        client.disconnect()


@pytest.mark.physics
def test_stance_torque_feedforward_unloads_the_position_controllers(dyn):
    from nbt_sim_bridge.physics import PhysicsWorld

    pose = {}
    for leg in LEGS:
        pose.update(_leg_q(leg, kinematics.inverse(leg, [0.135, 0.0, 0.0])))
    torques, _ = dyn.stance_torques(LEGS, pose)
    feedforward = {n: float(v) for leg in LEGS for n, v in zip(joint_names(leg), torques[leg])}
    share = {}
    with PhysicsWorld() as world:
        for label, ff in (("without", None), ("with", feedforward)):
            world.reset(pose)
            world.set_joint_targets(pose, ff)
            world.step(480)
            names, _, _, efforts = world.joint_states()
            motor = efforts[:12] - np.array([(ff or {}).get(n, 0.0) for n in names[:12]])
            share[label] = float(np.max(np.abs(motor)))
    assert share["with"] < 0.8 * share["without"]  # measured 0.099 vs 0.152 N m
