#!/usr/bin/env python3
"""Sec. 18.3 noise test, 600 s x 10 seeds at t_s = 0.1 s: the thesis' touchdown rule vs NBT's.

Each case runs the closed loop (config/*, NBT's parameters) with 0.08 rad uniform white noise on
the joint-angle feedback. ``stand``: the body held level (the phase logic and feedback alone);
``pendulum``: the ch. 13 body (it falls in the first period with any rule: docs/thesis_sim.md).
Prints one line per case and, last, a JSON object with every result.

    .venv/bin/python bench/thesis_noise.py [--duration 600] [--seeds 10]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

from nbt_sim_thesis.engine import load_config, simulate

CASES = {
    "thesis_rule_stand": dict(touchdown_rule="position", body="fixed"),
    "nbt_rule_stand": dict(touchdown_rule="position_or_load", body="fixed"),
    "nbt_rule_pendulum": dict(touchdown_rule="position_or_load", body="pendulum"),
}
KEYS = ("phases", "period_median_s", "period_max_rel_dev", "max_abs_body_angle", "fell", "first_outside_theta_d_s")


def run_case(name: str, duration: float, seeds: int, noise: float) -> dict:
    spec = CASES[name]
    cfg = load_config("nbt", t_s=0.1)
    cfg = dataclasses.replace(
        cfg,
        supervisor=dataclasses.replace(cfg.supervisor, touchdown_rule=spec["touchdown_rule"]),
        plant=dataclasses.replace(cfg.plant, body=spec["body"]),
    )
    runs = []
    start = time.perf_counter()
    for seed in range(seeds):
        s = simulate(cfg, duration=duration, noise=noise, seed=seed).summary
        runs.append({k: s[k] for k in KEYS} | {"seed": seed, "simulated_s": s["duration_s"]})
    devs = [r["period_max_rel_dev"] for r in runs if r["period_max_rel_dev"] is not None]
    periodic = [r["phases"] > 0 and r["period_max_rel_dev"] <= 0.1 and not r["fell"] for r in runs]
    return {
        "case": name,
        **spec,
        "seeds_passing": int(sum(periodic)),
        "worst_period_rel_dev": max(devs) if devs else None,
        "min_phases": min(r["phases"] for r in runs),
        "any_fell": any(r["fell"] for r in runs),
        "wall_s": round(time.perf_counter() - start, 2),
        "runs": runs,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=600.0)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--noise", type=float, default=0.08)
    args = ap.parse_args()
    results = []
    for name in CASES:
        res = run_case(name, args.duration, args.seeds, args.noise)
        results.append(res)
        print(f"{name}: {res['seeds_passing']}/{args.seeds} periodic within 10 % and upright; "
              f"min phases {res['min_phases']}, worst period deviation {res['worst_period_rel_dev']}, "
              f"fell {res['any_fell']} ({res['wall_s']} s)")
    print(f"reproduce: .venv/bin/python bench/thesis_noise.py --duration {args.duration:g} --seeds {args.seeds} "
          f"--noise {args.noise:g}")
    print(json.dumps({"duration_s": args.duration, "noise_rad": args.noise, "seeds": args.seeds, "cases": results}))


if __name__ == "__main__":
    main()
