#!/usr/bin/env python3
"""Closed-loop thesis simulation (ch. 18) without ROS: CSV, the plots of Fig. 18.2-18.12, JSON summary.

Example (the thesis' system test at 10 Hz, NBT's parameters, with the noise of sec. 18.3)::

    .venv/bin/python launch/thesis_sim.py --config nbt --t-s 0.1 --duration 600 --noise 0.08 --out runs/sim

The last line printed is the JSON summary of the run (docs/thesis_sim.md explains every key).
With ``--noise`` > 0 a noise-free reference run with the same settings gives Fig. 18.2-18.8.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shlex
import sys
from pathlib import Path

import numpy as np

from nbt_common.params import exit_on_config_error
from nbt_model.sensor_model import EQ_13_7_FORMS
from nbt_sim_thesis.engine import CONFIGS, load_config, simulate, write_csv
from nbt_sim_thesis.plots import write_figures
from nbt_supervisor.touchdown import RULES


def parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time [s] (default 10)")
    ap.add_argument("--t-s", type=float, default=0.1, help="control period t_s [s] (default 0.1, ch. 18)")
    ap.add_argument("--noise", type=float, default=0.0, help="white-noise amplitude on the joint-angle feedback [rad]")
    ap.add_argument("--seed", type=int, default=0, help="seed of the noise generator")
    ap.add_argument("--out", type=Path, default=None, help="directory for CSV and PNG files (none: summary only)")
    ap.add_argument("--config", choices=CONFIGS, default="nbt", help="parameter set: config/thesis/* or config/*")
    ap.add_argument("--v-d", type=float, default=None,
                    help="override V_D [m/s] (0.15283: the thesis' t_dP = 0.6 s, eq. 18.1 corrected)")
    ap.add_argument("--swing-foot-contact", choices=("true", "false"), default=None,
                    help="override the plant's swing-foot floor contact (false: the free ch. 13 pendulum)")
    ap.add_argument("--touchdown", choices=RULES, default=None, help="override the supervisor's touchdown rule")
    ap.add_argument("--body", choices=("pendulum", "fixed"), default=None, help="override the plant's body model")
    ap.add_argument("--eq-13-7", choices=EQ_13_7_FORMS, default=None, help="override the sensor model's eq. 13.7 form")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse(argv)
    with exit_on_config_error("thesis_sim"):
        cfg = load_config(args.config, t_s=args.t_s)
    if args.v_d is not None:
        cfg = dataclasses.replace(cfg, supervisor=dataclasses.replace(cfg.supervisor, v_d=args.v_d))
    if args.swing_foot_contact is not None:
        cfg = dataclasses.replace(cfg, plant=dataclasses.replace(
            cfg.plant, swing_foot_contact=args.swing_foot_contact == "true", support_from="f_d"))
    if args.touchdown:
        cfg = dataclasses.replace(cfg, supervisor=dataclasses.replace(cfg.supervisor, touchdown_rule=args.touchdown))
    if args.body:
        cfg = dataclasses.replace(cfg, plant=dataclasses.replace(cfg.plant, body=args.body))
    if args.eq_13_7:
        cfg = dataclasses.replace(cfg, sensor_model=dataclasses.replace(cfg.sensor_model, eq_13_7=args.eq_13_7))
    try:
        result = simulate(cfg, duration=args.duration, noise=args.noise, seed=args.seed)
    except ValueError as exc:
        print(f"thesis_sim: {exc}", file=sys.stderr)
        return 2
    summary = dict(result.summary, touchdown_rule=cfg.supervisor.touchdown_rule, body=cfg.plant.body,
                   eq_13_7=cfg.sensor_model.eq_13_7, swing_foot_contact=cfg.plant.swing_foot_contact,
                   v_d=cfg.supervisor.v_d)
    if args.out is not None:
        reference = result if args.noise == 0.0 else simulate(cfg, duration=args.duration, noise=0.0, seed=args.seed)
        args.out.mkdir(parents=True, exist_ok=True)
        write_csv(result, args.out / "run.csv")
        if reference is not result:
            write_csv(reference, args.out / "reference.csv")
        theta_d = [float(v) for v in summary["theta_d"]]
        for path in write_figures(reference, result, theta_d=np.array(theta_d), out=args.out):
            print(f"wrote {path}")
        summary["reference"] = {k: reference.summary[k] for k in ("theta_x_at_0_6_s", "max_abs_body_angle", "fell")}
    print("reproduce: .venv/bin/python launch/thesis_sim.py " + shlex.join(argv if argv is not None else sys.argv[1:]))
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
