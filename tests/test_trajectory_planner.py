"""Trajectory planner core (ch. 14): Fig. 14.7, 14.8 with eq. 14.7, the swing curve, re-planning."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nbt_common.params import CONFIG_DIR, load
from nbt_planning import swing
from nbt_planning.errors import PlanningInputError

from nbt_planning.trajectory_planner import TrajectoryPlanner, TrajectoryPlannerParams

THESIS = CONFIG_DIR / "thesis" / "trajectory_planner.yaml"
NBT = CONFIG_DIR / "trajectory_planner.yaml"

# eq. 14.7 (LF leg; the other legs get the same inputs in this test). Test: 2 s at t_s = 0.1 s.
P_S = np.array([0.1226, 0.1071, -0.0152])
P_B = np.array([0.1071, -0.1226, -0.0152])
T_D = 2.0
LF, RF = 0, 1  # F_D = 2: LF swings, RF stands


def thesis_params() -> TrajectoryPlannerParams:
    return load(TrajectoryPlannerParams, "trajectory_planner", THESIS)


def run_period(params, f_d, p_s, p_b, t_d, *, first_f_d=None, noise=None, rng=None):
    """Set-points of one period with ideal tracking (P_m = P_T(i-1), plus optional noise).

    Returns the positions (n + 1, 4, 3) starting with P_S, and v, a (n, 4, 3) of each set-point.
    """
    planner = TrajectoryPlanner(params)
    p_s4, p_b4 = np.broadcast_to(p_s, (4, 3)).copy(), np.broadcast_to(p_b, (4, 3)).copy()
    if first_f_d is not None:  # the preceding phase, which left the feet at P_S
        planner.step(0.0, f_d=first_f_d, p_b=p_s4, t_db=t_d, t_b=t_d, p_m=p_s4)
    n = round(t_d / params.t_s)
    positions, velocities, accelerations = [p_s4], [], []
    p_m = p_s4
    for k in range(n):
        out = planner.step(t_d + k * params.t_s, f_d=f_d, p_b=p_b4, t_db=t_d, t_b=k * params.t_s, p_m=p_m)
        positions.append(out.p_t)
        velocities.append(out.v_t)
        accelerations.append(out.a_t)
        p_m = out.p_t if noise is None else out.p_t + rng.uniform(-noise, noise, (4, 3))
    return np.array(positions), np.array(velocities), np.array(accelerations)


def test_fig_14_7a_swing_from_p_s_to_p_b_with_apex_at_lift_height() -> None:
    params = thesis_params()
    p, v, _ = run_period(params, 2, P_S, P_B, T_D)
    lf = p[:, LF]
    np.testing.assert_allclose(lf[0], P_S, atol=0)
    np.testing.assert_array_equal(lf[-1], P_B)  # exactly P_B at t_dB
    np.testing.assert_array_equal(v[-1, LF], 0.0)  # at rest when set down
    # Apex at the middle of the period: the chord midpoint raised by h (eq. 4.1 corrected).
    np.testing.assert_allclose(lf[10], (P_S + P_B) / 2 + params.lift_m * swing.UP, atol=1e-15)
    lift = (P_S[0] + (P_B[0] - P_S[0]) * (P_S[1] - lf[:, 1]) / (P_S[1] - P_B[1])) - lf[:, 0]
    assert lift.max() == pytest.approx(params.lift_m, abs=1e-15) and np.argmax(lift) == 10
    # P_T,x falls in the first half (foot lifted); P_T,y decreases monotonically, accelerating in
    # the first half and decelerating in the second; P_T,z constant (sec. 14.3).
    assert np.all(np.diff(lf[:11, 0]) < 0) and np.all(np.diff(lf[13:, 0]) > 0)
    steps_y = np.diff(lf[:, 1])
    assert np.all(steps_y < 0)
    assert np.all(np.diff(np.abs(steps_y[:10])) > 0) and np.all(np.diff(np.abs(steps_y[10:])) < 0)
    np.testing.assert_array_equal(lf[:, 2], P_S[2])


def test_fig_14_7b_stance_is_a_straight_line_with_the_same_profile() -> None:
    p, v, _ = run_period(thesis_params(), 2, P_S, P_B, T_D)
    rf = p[:, RF]
    np.testing.assert_array_equal(rf[-1], P_B)
    np.testing.assert_array_equal(v[-1, RF], 0.0)
    fraction = (rf - P_S) / (P_B - P_S + (P_B == P_S))  # progress along each changing axis
    np.testing.assert_allclose(fraction[:, 0], fraction[:, 1], atol=1e-12)  # on the line P_S-P_B
    u = np.arange(21) / 20
    sigma = np.where(u < 0.5, 2 * u**2, 1 - 2 * (1 - u) ** 2)  # eq. 14.4 with a_i = 4 L_SW / t_dB^2
    np.testing.assert_allclose(fraction[:, 1], sigma, atol=1e-12)
    assert np.all(np.diff(rf[:, 0]) < 0) and np.all(np.diff(rf[:, 1]) < 0)  # monotonic x and y
    np.testing.assert_array_equal(rf[:, 2], P_S[2])


def test_fig_14_8_start_walk_is_a_straight_line_in_equal_steps() -> None:
    p, v, a = run_period(thesis_params(), 1, P_S, P_B, T_D)
    np.testing.assert_array_equal(p[-1], np.broadcast_to(P_B, (4, 3)))
    steps = np.diff(p[:, LF], axis=0)
    np.testing.assert_allclose(steps, np.broadcast_to((P_B - P_S) / 20, steps.shape), atol=1e-15)
    np.testing.assert_allclose(v[:, LF], np.broadcast_to((P_B - P_S) / T_D, (20, 3)), atol=1e-14)
    np.testing.assert_array_equal(a, 0.0)


def test_analytic_velocity_and_acceleration_match_finite_differences() -> None:
    params = dataclasses.replace(thesis_params(), t_s=0.001)
    t_d = 0.6
    p, v, a = run_period(params, 3, P_S, P_B, t_d)  # F_D = 3: RF swings, LF stands
    # Central differences at set-points 1..n-1, except where the acceleration steps (t_dB / 2).
    fd_v = (p[2:] - p[:-2]) / (2 * params.t_s)
    fd_a = (p[2:] - 2 * p[1:-1] + p[:-2]) / params.t_s**2
    n_half = round(t_d / 2 / params.t_s)
    away_from_kink = np.r_[0 : n_half - 2, n_half + 1 : len(fd_a)]
    np.testing.assert_allclose(v[:-1][away_from_kink], fd_v[away_from_kink], rtol=0, atol=1e-5)
    np.testing.assert_allclose(a[:-1][away_from_kink], fd_a[away_from_kink], rtol=0, atol=1e-3)
    assert np.abs(a).max() > 1.0  # the profile does accelerate: the comparison is not vacuous


coordinate = st.floats(-0.15, 0.15, allow_nan=False)
point = st.tuples(coordinate, coordinate, coordinate).map(np.array)


@settings(max_examples=300)
@given(p_s=point, p_b=point, h=st.floats(0.0, 0.05), t_d=st.floats(0.05, 5.0), s0=st.sampled_from([0.0, 0.5]))
def test_swing_curve_properties(p_s: np.ndarray, p_b: np.ndarray, h: float, t_d: float, s0: float) -> None:
    """Endpoints exact, apex h above the chord at t_d / 2 (s0 = 0), zero velocity at both ends."""
    start, end = p_s[None, :], p_b[None, :]
    hs, s0s = np.array([h]), np.array([s0])
    y0 = 4 * h * s0 * (1 - s0)
    p0, v0, _ = swing.plan_point(start, end, 0.0, 0.0, t_d, hs, s0s)
    p1, v1, _ = swing.plan_point(start, end, 0.0, t_d, t_d, hs, s0s)
    np.testing.assert_allclose(p0[0], p_s, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(p1[0], p_b)
    np.testing.assert_array_equal(v1[0], 0.0)
    np.testing.assert_allclose(v0[0], 0.0, atol=1e-15)
    mid, _, _ = swing.plan_point(start, end, 0.0, t_d / 2, t_d, hs, s0s)
    chord_mid = (p_s - y0 * swing.UP + p_b) / 2
    lift_mid = 4 * h * (s0 + (1 - s0) / 2) * (1 - s0 - (1 - s0) / 2)
    np.testing.assert_allclose(mid[0], chord_mid + lift_mid * swing.UP, rtol=0, atol=1e-15)


@settings(max_examples=200)
@given(p_s=point, p_b=point, h=st.floats(0.0, 0.05), t_d=st.floats(0.05, 5.0), u=st.floats(0.01, 0.99))
def test_swing_derivatives_match_finite_differences(p_s, p_b, h, t_d, u) -> None:
    start, end, hs, s0 = p_s[None, :], p_b[None, :], np.array([h]), np.zeros(1)
    t, dt = u * t_d, 1e-6 * t_d
    if abs(u - 0.5) < 2e-6:  # the acceleration steps at t_d / 2 (Fig. 14.2a)
        return
    (pm, vm, _), (p, v, a), (pp, vp, _) = (swing.plan_point(start, end, 0.0, t + d, t_d, hs, s0) for d in (-dt, 0, dt))
    scale = max(1e-3, float(np.abs(p_b - p_s).max()), h)
    np.testing.assert_allclose(v, (pp - pm) / (2 * dt), rtol=0, atol=1e-6 * scale / t_d)
    np.testing.assert_allclose(a, (vp - vm) / (2 * dt), rtol=0, atol=1e-5 * scale / t_d**2)


@settings(max_examples=100)
@given(p_s=point, p_b=point, t_start_ticks=st.integers(0, 18), weight=st.floats(0.0, 1.0))
def test_replanning_with_ideal_tracking_stays_on_the_curve(p_s, p_b, t_start_ticks, weight) -> None:
    """Re-planning each tick from P_m = P_T(i-1) reproduces the curve planned at the period start."""
    params = dataclasses.replace(thesis_params(), measured_weight=weight)
    p, _, _ = run_period(params, 2, p_s, p_b, T_D)
    k = t_start_ticks + 1
    expected, _, _ = swing.plan_point(np.array([p_s]), np.array([p_b]), 0.0, k * params.t_s, T_D,
                                      np.array([params.lift_m]), np.zeros(1))
    np.testing.assert_allclose(p[k, LF], expected[0], rtol=0, atol=1e-12)


def test_moved_target_is_still_reached_at_t_db() -> None:
    """The steering controller moves P_B during the period (Fig. 14.4): P_T ends at the new P_B."""
    params = thesis_params()
    planner = TrajectoryPlanner(params)
    p_m = np.tile(P_S, (4, 1))
    for k in range(20):
        p_b = np.tile(P_B + (k >= 8) * np.array([0.005, 0.01, 0.02]), (4, 1))
        out = planner.step(k / 10, f_d=2, p_b=p_b, t_db=T_D, t_b=k / 10, p_m=p_m)
        p_m = out.p_t
    np.testing.assert_array_equal(out.p_t, p_b)
    np.testing.assert_array_equal(out.v_t, 0.0)


def test_held_after_the_period_at_p_b() -> None:
    planner = TrajectoryPlanner(thesis_params())
    p_b = np.tile(P_B, (4, 1))
    out = planner.step(0.0, f_d=2, p_b=p_b, t_db=0.6, t_b=0.6, p_m=np.tile(P_S, (4, 1)))
    np.testing.assert_array_equal(out.p_t, p_b)
    np.testing.assert_array_equal(out.a_t, 0.0)


def test_first_swing_after_start_walk_continues_from_the_apex() -> None:
    """After start walk LP2 is at the apex (Fig. 5.4b): the swing descends, it does not lift again."""
    params = thesis_params()
    floor_start, p_b = np.array([0.1180, -0.0146, 0.0152]), np.array([0.1180, -0.0717, 0.0152])  # eq. 15.6, 16.8
    apex = floor_start + params.lift_m * swing.UP
    p, v, _ = run_period(params, 2, apex, p_b, 0.6, first_f_d=1)
    lf = p[:, LF]
    assert np.all(np.diff(lf[:, 0]) > 0)  # descending all the way from the apex
    np.testing.assert_array_equal(lf[-1], p_b)
    np.testing.assert_array_equal(v[-1, LF], 0.0)
    # Without the start-walk history the same inputs lift the foot a full h above the chord.
    p_again, _, _ = run_period(params, 2, apex, p_b, 0.6)
    assert p_again[3, LF, 0] == pytest.approx((apex[0] + p_b[0]) / 2 - params.lift_m, abs=1e-15)


def test_measured_weight_sets_how_much_p_m_noise_reaches_p_t() -> None:
    """Issue 3 sec. 3 noise: re-planning from noisy P_m copies the noise into P_T with gain w."""
    params = dataclasses.replace(thesis_params(), t_s=0.01)
    clean, _, _ = run_period(params, 2, P_S, P_B, 0.6)
    rms = {}
    for weight in (1.0, 0.2, 0.0):
        noisy, _, _ = run_period(dataclasses.replace(params, measured_weight=weight), 2, P_S, P_B, 0.6,
                                 noise=0.005, rng=np.random.default_rng(3))
        np.testing.assert_array_equal(noisy[-1], clean[-1])  # the period still ends exactly at P_B
        rms[weight] = float(np.sqrt(np.mean((noisy - clean) ** 2)))
    assert rms[0.0] == 0.0
    assert rms[0.2] < 0.6 * rms[1.0]
    assert rms[1.0] > 1e-3  # the thesis' w = 1 passes most of the 5 mm noise through


def test_measured_feedback_corrects_a_tracking_error() -> None:
    """With w > 0 a foot that lags its set-point is re-planned from where it is (sec. 14.1)."""
    params = dataclasses.replace(thesis_params(), t_s=0.01, measured_weight=0.5)
    planner = TrajectoryPlanner(params)
    p_b = np.tile(P_B, (4, 1))
    lag = np.array([0.0, 0.004, 0.0])
    first = planner.step(0.0, f_d=2, p_b=p_b, t_db=0.6, t_b=0.0, p_m=np.tile(P_S, (4, 1)))
    second = planner.step(0.01, f_d=2, p_b=p_b, t_db=0.6, t_b=0.01, p_m=first.p_t + lag)
    reference = TrajectoryPlanner(params)
    reference.step(0.0, f_d=2, p_b=p_b, t_db=0.6, t_b=0.0, p_m=np.tile(P_S, (4, 1)))
    unlagged = reference.step(0.01, f_d=2, p_b=p_b, t_db=0.6, t_b=0.01, p_m=first.p_t)
    shift = second.p_t - unlagged.p_t
    # Half the lag moves the reference; the plan keeps the part of it not yet covered.
    remaining = swing.progress(0.02, 0.6)[0] / swing.progress(0.01, 0.6)[0]
    np.testing.assert_allclose(shift, np.tile(0.5 * lag * remaining, (4, 1)), rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(f_d=5), "F_D"),
        (dict(p_b=np.full((4, 3), np.nan)), "P_B"),
        (dict(p_m=np.zeros((3, 3))), "P_m"),
        (dict(t_db=0.0), "t_dB"),
        (dict(t_b=-0.1), "t_B"),
        (dict(t_b=float("inf")), "t_B"),
    ],
)
def test_bad_input_is_rejected(kwargs: dict, match: str) -> None:
    args = dict(f_d=2, p_b=np.tile(P_B, (4, 1)), t_db=0.6, t_b=0.0, p_m=np.tile(P_S, (4, 1))) | kwargs
    with pytest.raises(PlanningInputError, match=match):
        TrajectoryPlanner(thesis_params()).step(0.0, **args)


def test_outputs_are_read_only() -> None:
    out = TrajectoryPlanner(thesis_params()).step(
        0.0, f_d=2, p_b=np.tile(P_B, (4, 1)), t_db=0.6, t_b=0.0, p_m=np.tile(P_S, (4, 1)))
    with pytest.raises(ValueError):
        out.p_t[0, 0] = 1.0


def test_nbt_defaults_are_the_dataclass_defaults() -> None:
    assert load(TrajectoryPlannerParams, "trajectory_planner", NBT) == TrajectoryPlannerParams()


def walk_setpoints(path_config, trajectory_config, phases=(0, 1, 2, 3, 2, 3)):
    """Every set-point P_T of a walk from the stand pose, targets straight from the path planner."""
    from nbt_planning.path_planner import PathPlanner, PathPlannerParams, targets

    path_params = load(PathPlannerParams, "path_planner", path_config)
    path = PathPlanner(path_params)
    trajectory = TrajectoryPlanner(load(TrajectoryPlannerParams, "trajectory_planner", trajectory_config))
    p_m = targets(path_params)[0]
    tick, points = 0, []
    for f_d in phases:
        while True:
            plan = path.step(tick * path_params.t_s, a_d=int(f_d == 1), v_d=0.0, f_d=f_d)
            if plan.t_p == plan.t_dp:
                break
            out = trajectory.step(tick * path_params.t_s, f_d=f_d, p_b=plan.p_p, t_db=plan.t_dp, t_b=plan.t_p, p_m=p_m)
            p_m = out.p_t
            points.append(out.p_t)
            tick += 1
    return np.array(points)


def test_every_nbt_setpoint_of_a_walk_is_reachable() -> None:
    """NBT's targets and every point of its swing curves at the configured lift are reachable."""
    from nbt_model.reachability import reach

    from nbt_common import LEGS

    points = walk_setpoints(CONFIG_DIR / "path_planner.yaml", NBT)
    assert len(points) == 6 * 60
    from nbt_planning.path_planner import PathPlannerParams

    nbt_path = load(PathPlannerParams, "path_planner", CONFIG_DIR / "path_planner.yaml")
    # The top of every leg's swing curve was visited: h above the chord from lift-off to the
    # touchdown point, which lies up to touchdown_depth_m below the stance height.
    apex = points[:, :, 0].min(axis=0)
    top = nbt_path.foot_height_m - nbt_path.lift_m
    assert np.all(apex >= top - 1e-12) and np.all(apex <= top + nbt_path.touchdown_depth_m / 2 + 1e-12)
    missed = [(leg, p) for i, leg in enumerate(LEGS) for p in points[:, i] if not reach(leg, p).reachable]
    assert missed == []


def test_the_thesis_walk_leaves_the_working_range() -> None:
    """DIGEST erratum 7: the thesis' lowered gait (x = 0.1180 m) is not reachable everywhere."""
    from nbt_model.reachability import reach

    points = walk_setpoints(CONFIG_DIR / "thesis" / "path_planner.yaml", THESIS, phases=(2, 3, 2))
    apex = points[2 * 6 + 2]  # third phase, set-point for t_dP / 2: the top of the LF swing curve
    np.testing.assert_allclose(apex[0], [0.1180 - 0.01, (-0.0717 + 0.0200) / 2, 0.0152], atol=1e-15)
    miss = reach("lf", apex[0])
    assert not miss.reachable and miss.distance > 0.005
