#!/usr/bin/env python3
"""Speed of the node graph: lockstep real-time factor and tick latency, multi-process vs composed.

    .venv/bin/python bench/graph.py [--duration 20]

Runs launch/walk.py (PyBullet, lockstep) as separate processes and with --composed, and steps
the same physics alone for the same simulated time. Tick latency: wall time in the sim bridge
from publishing a tick's sensors to receiving that tick's joint command (every control node in
between). Prints a table and, last, one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LATENCY = re.compile(r"tick latency p50 ([0-9.]+) ms p99 ([0-9.]+) ms")


def walk(duration: float, *extra: str) -> tuple[dict, float | None, float | None]:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=os.environ.get("ROS_DOMAIN_ID", str(100 + os.getpid() % 100)))
    proc = subprocess.run([sys.executable, str(ROOT / "launch/walk.py"), "--duration", str(duration), *extra],
                          capture_output=True, text=True, env=env, check=True)
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    found = LATENCY.search(proc.stderr)
    p50, p99 = (float(v) for v in found.groups()) if found else (None, None)
    return summary, p50, p99


def physics_only(duration: float) -> float:
    """The sim bridge's plant stepped and read alone (config/sim_bridge.yaml), real-time factor."""
    from nbt_common.params import CONFIG_DIR, load
    from nbt_sim_bridge.node import PhysicsPlant, SimBridgeParams

    plant = PhysicsPlant(load(SimBridgeParams, "sim_bridge", CONFIG_DIR / "sim_bridge.yaml"))
    ticks = round(duration / plant.params.control_period_s)
    start = time.perf_counter()
    for _ in range(ticks):
        plant.advance(plant.params.control_period_s)
        plant.read()
    wall = time.perf_counter() - start
    plant.close()
    return duration / wall


def physics_only_subprocess(duration: float) -> float:
    """:func:`physics_only` in a child process (pybullet prints its banner on stdout)."""
    code = f"import sys; sys.path.insert(0, {str(ROOT / 'bench')!r}); import graph; print(graph.physics_only({duration}))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(proc.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run")
    args = p.parse_args(argv)
    multi, p50, p99 = walk(args.duration)
    composed, c50, c99 = walk(args.duration, "--composed")
    out = {
        "tick_latency_p50_ms": p50, "tick_latency_p99_ms": p99,
        "tick_latency_composed_p50_ms": c50, "tick_latency_composed_p99_ms": c99,
        "rtf_multiprocess": multi["rtf"], "rtf_composed": composed["rtf"],
        "rtf_physics_only": physics_only_subprocess(args.duration), "duration_s": args.duration,
        "load_average_1min": os.getloadavg()[0],
    }
    for key, value in out.items():
        print(f"{key:32s} {value:.3f}" if isinstance(value, float) else f"{key:32s} {value}")
    print(f"reproduce: .venv/bin/python bench/graph.py --duration {args.duration:g}")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
