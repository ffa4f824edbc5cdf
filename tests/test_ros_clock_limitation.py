"""Known limitation (docs/robustness.md): rclpy's own /clock subscription raises on a negative stamp.

Every NBT control node runs with use_sim_time, so rclpy's TimeSource subscribes /clock and its
callback builds rclpy.time.Time from the stamp, which refuses negative seconds. The exception
leaves the executor's spin_once and ends the node. NBT cannot guard it without replacing
rclpy internals (Node._time_source); only the driver publishes /clock, with t_k >= 0. When this
test fails, rclpy guards the stamp itself and the limitation can be removed from the docs.
"""

from __future__ import annotations

import pytest
from builtin_interfaces.msg import Time as TimeMsg
from rclpy.clock import ROSClock
from rclpy.time_source import TimeSource
from rosgraph_msgs.msg import Clock


def test_rclpy_time_source_raises_on_a_negative_clock_stamp() -> None:
    with pytest.raises(ValueError, match="Seconds value must not be negative"):
        TimeSource().clock_callback(Clock(clock=TimeMsg(sec=-1, nanosec=0)))


def test_rclpy_time_source_takes_a_non_negative_clock_stamp() -> None:
    source, clock = TimeSource(), ROSClock()
    source.attach_clock(clock)
    source.ros_time_is_active = True  # what use_sim_time true does (no node: no subscription)
    source.clock_callback(Clock(clock=TimeMsg(sec=1, nanosec=10_000_000)))
    assert clock.now().nanoseconds == 1_010_000_000
