"""Planner benchmark: cost per step, and what P_m feedback noise does to the set-points.

Cost: median microseconds per ``PathPlanner.step`` and ``TrajectoryPlanner.step`` (4 legs).

Noise (issue 3 sec. 3): one walk period (LP2 swings, LP1 stands, NBT targets), ideal joint
tracking, white noise of +-0.08 rad on the measured joint angles, P_m = FK(noisy angles) fed to
the trajectory planner. For each control period t_s and P_m weight w: the largest deviation of
P_T from the noise-free set-points over 10 seeds, and how many set-points left the working ranges.
Sag: a stance foot that sits 2 mm below its set-point (a loaded position servo) for the whole
period; the deviation of P_T from the sag-free set-points half way through the period.

Run: .venv/bin/python bench/planners.py   (last line: JSON)
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time

import numpy as np

from nbt_common.params import CONFIG_DIR, load
from nbt_model import kinematics
from nbt_model.reachability import reach
from nbt_planning.path_planner import PathPlanner, PathPlannerParams, targets
from nbt_planning.trajectory_planner import TrajectoryPlanner, TrajectoryPlannerParams

NOISE_RAD = 0.08
SAG_M = 0.002
SEEDS = 10
WEIGHTS = (1.0, 0.5, 0.2, 0.1, 0.05, 0.0)
RATES_S = (0.1, 0.01)


def _median_us(call, n: int = 20_000) -> float:
    samples = np.empty(n)
    for i in range(n):
        start = time.perf_counter()
        call(i)
        samples[i] = time.perf_counter() - start
    return float(np.median(samples) * 1e6)


def step_costs(path_params: PathPlannerParams, traj_params: TrajectoryPlannerParams) -> dict[str, float]:
    path, traj = PathPlanner(path_params), TrajectoryPlanner(traj_params)
    p_p, p_m = targets(path_params)[2], targets(path_params)[3]
    t_s = path_params.t_s
    return {
        "path_planner_step_us": _median_us(lambda i: path.step(i * t_s, a_d=0, v_d=0.0, f_d=2 + (i // 60) % 2)),
        "trajectory_planner_step_us": _median_us(
            lambda i: traj.step(i * t_s, f_d=2, p_b=p_p, t_db=0.6, t_b=(i % 60) * t_s, p_m=p_m)),
    }


def _period(params: TrajectoryPlannerParams, p_s, p_b, measure) -> np.ndarray:
    """Set-points of one period; ``measure(k, p_t)`` gives P_m after set-point p_t was tracked."""
    planner = TrajectoryPlanner(params)
    n = round(0.6 / params.t_s)
    p_m, out = p_s, []
    for k in range(n):
        p_t = planner.step(k * params.t_s, f_d=2, p_b=p_b, t_db=0.6, t_b=k * params.t_s, p_m=p_m).p_t
        out.append(p_t)
        p_m = measure(k, p_t)
    return np.array(out)


def noise_table(base: TrajectoryPlannerParams, p_s: np.ndarray, p_b: np.ndarray) -> list[dict]:
    rows = []
    for t_s in RATES_S:
        for weight in WEIGHTS:
            params = dataclasses.replace(base, t_s=t_s, measured_weight=weight)
            clean = _period(params, p_s, p_b, lambda k, p_t: p_t)
            worst, unreachable = 0.0, 0
            for seed in range(SEEDS):
                rng = np.random.default_rng(seed)

                def noisy(k, p_t, rng=rng):
                    q = np.array([reach(leg, p).joint_angles for leg, p in zip(("lf", "rf", "lr", "rr"), p_t)])
                    return kinematics.forward_all(q + rng.uniform(-NOISE_RAD, NOISE_RAD, q.shape))

                got = _period(params, p_s, p_b, noisy)
                worst = max(worst, float(np.abs(got - clean).max()))
                unreachable += sum(not reach(leg, p).reachable for row in got for leg, p in zip(("lf", "rf", "lr", "rr"), row))
            sag = np.array([0.0, 0.0, 0.0])
            sag[0] = SAG_M
            sagged = _period(params, p_s, p_b, lambda k, p_t: p_t + sag)
            half = len(clean) // 2 - 1
            rows.append({
                "t_s": t_s, "w": weight, "noise_max_dev_m": round(worst, 5), "noise_unreachable": unreachable,
                "sag_dev_at_half_period_m": round(float(np.abs(sagged[half] - clean[half])[1, 0]), 5),
            })
    return rows


def main() -> None:
    path_params = load(PathPlannerParams, "path_planner", CONFIG_DIR / "path_planner.yaml")
    traj_params = load(TrajectoryPlannerParams, "trajectory_planner", CONFIG_DIR / "trajectory_planner.yaml")
    table = targets(path_params)
    p_s, p_b = table[3], table[2]  # from the end of an LP1 swing to the end of an LP2 swing
    result = step_costs(path_params, traj_params)
    rows = noise_table(traj_params, p_s, p_b)
    print(f"{'t_s':>5} {'w':>5} {'max |dP_T| noise [m]':>21} {'unreachable':>11} {'sag drift [m]':>13}")
    for row in rows:
        print(f"{row['t_s']:>5} {row['w']:>5} {row['noise_max_dev_m']:>21} {row['noise_unreachable']:>11} "
              f"{row['sag_dev_at_half_period_m']:>13}")
    print(f"path planner step {result['path_planner_step_us']:.1f} us, "
          f"trajectory planner step {result['trajectory_planner_step_us']:.1f} us")
    print("reproduce: .venv/bin/python bench/planners.py", file=sys.stderr)
    print(json.dumps(result | {"noise": rows}))


if __name__ == "__main__":
    main()
