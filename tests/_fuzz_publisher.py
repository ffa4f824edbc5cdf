"""Publish malformed messages into a running graph from another process (issue 6 sec. 4 b).

    python tests/_fuzz_publisher.py SECONDS RATE_HZ

The stamped control inputs (IMU, foot loads, P_T, P_m, body angle) get messages drawn from the
fuzzing strategies of tests/test_ros_fuzz.py (NaN, inf, huge values, wrong lengths, strange
names, random stamps), round-robin at RATE_HZ wall rate for SECONDS wall seconds. Left out:
unstamped signals (paired by arrival order, docs/interfaces.md: an extra message there is a
protocol violation the lockstep cannot tell from a real one), /clock, and the launcher monitor's
evidence (/joint_states sets its tick clock, /odom is ground truth, /nbt/joint_commands is what
it checks); the in-process fuzz (tests/test_ros_fuzz.py) covers their decoders.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import rclpy
from hypothesis import Phase, given, settings
from rclpy.context import Context

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_ros_fuzz import message  # noqa: E402

from nbt_common import topics  # noqa: E402

POOL_SIZE = 200
"""Malformed messages prepared per topic (then sent over and over)."""


def pool(msg_type: type, size: int = POOL_SIZE) -> list:
    """``size`` messages drawn by hypothesis (strategy.example() takes seconds per message)."""
    out: list = []

    @settings(max_examples=size, database=None, deadline=None, phases=[Phase.generate])
    @given(message(msg_type))
    def collect(msg) -> None:
        out.append(msg)

    collect()
    return out


def main() -> int:
    seconds, rate = float(sys.argv[1]), float(sys.argv[2])
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("fuzz_publisher", context=context)
    evidence = {t.name for t in (topics.CLOCK, topics.JOINT_STATES, topics.ODOM, topics.JOINT_COMMANDS)}
    targets = [t for t in topics.ALL_TOPICS if t.stamped and t.name not in evidence]
    pubs = [(node.create_publisher(t.type, t.name, t.qos), pool(t.type)) for t in targets]
    print("publishing", flush=True)
    sent, end = 0, time.monotonic() + seconds
    while time.monotonic() < end:
        pub, msgs = pubs[sent % len(pubs)]
        pub.publish(msgs[(sent // len(pubs)) % len(msgs)])
        sent += 1
        time.sleep(1.0 / rate)  # pacing a load generator, not synchronising
    print(f"sent {sent} malformed messages on {len(pubs)} topics", flush=True)
    node.destroy_node()
    context.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
