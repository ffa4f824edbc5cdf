"""Run launch/walk.py as a child process on an isolated ROS domain and read its JSON summary."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def isolated_env(offset: int = 0) -> dict[str, str]:
    """The environment with a ROS domain of this process's own and localhost discovery."""
    domain = os.environ.get("ROS_DOMAIN_ID", str(100 + (os.getpid() + offset) % 100))
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=domain)


def walk(duration: float, *extra: str, check: bool = True) -> tuple[dict, str, int]:
    """Walk ``duration`` simulated seconds; (JSON summary, node log, exit code)."""
    proc = subprocess.run([sys.executable, str(ROOT / "launch/walk.py"), "--duration", str(duration), *extra],
                          capture_output=True, text=True, env=isolated_env(), check=False)
    if check and proc.returncode != 0:
        raise RuntimeError(f"walk.py exited {proc.returncode}:\n{proc.stderr[-4000:]}")
    lines = proc.stdout.strip().splitlines()
    return (json.loads(lines[-1]) if lines else {}), proc.stderr, proc.returncode
