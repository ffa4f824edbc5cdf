"""The recorder node on a private Context: exact bytes, sim-time log times, /tf, /tf_static; and replay."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from test_bag_compat import assert_bag_compatible

from nbt_common import topics as graph
from nbt_model.urdf_gen import URDF_PATH
from nbt_tools.reader import read_decoded, read_messages
from nbt_tools.recorder import TF_STATIC_TOPIC, TF_TOPIC, Recorder, RecorderParams
from nbt_tools.replay import Replayer
from nbt_tools.synthetic import synthetic_messages, write_synthetic_bag

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
TICKS = 50
DEADLINE_S = 20.0
RECORDED = (graph.CLOCK, graph.ROBOT_DESCRIPTION, graph.JOINT_STATES, graph.ODOM, graph.F_D, graph.P_B)


@pytest.fixture
def context() -> Context:
    ctx = Context()
    rclpy.init(context=ctx, domain_id=60 + os.getpid() % 40)
    yield ctx
    ctx.try_shutdown()


def _spin_until(executor: SingleThreadedExecutor, done: Callable[[], bool]) -> None:
    deadline = time.monotonic() + DEADLINE_S
    while not done():
        assert time.monotonic() < deadline, "timed out waiting for messages"
        executor.spin_once(timeout_sec=0.05)


def test_recorder_writes_what_was_published_and_the_tf_tree(tmp_path: Path, context: Context) -> None:
    bag = tmp_path / "recorded"
    recorder = Recorder(bag, RecorderParams(), RECORDED, context=context)
    source = Node("source", context=context)
    pubs = {t.name: source.create_publisher(t.type, t.name, t.qos) for t in RECORDED}
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(recorder)
    executor.add_node(source)
    published: dict[str, list[object]] = {t.name: [] for t in RECORDED}
    try:
        _spin_until(executor, lambda: all(p.get_subscription_count() for p in pubs.values()))
        messages = list(synthetic_messages(TICKS / 100.0, urdf_xml=URDF_PATH.read_text()))
        for topic, _, msg in messages:
            if topic.name in pubs:
                pubs[topic.name].publish(msg)
                published[topic.name].append(msg)
                count = len(published[topic.name])
                _spin_until(executor, lambda: {t.name: t.message_count for t in recorder.writer.topics}[topic.name]
                            >= count)
    finally:
        recorder.close()
        executor.shutdown()
        recorder.destroy_node()
        source.destroy_node()

    counts = assert_bag_compatible(bag)
    assert {t: counts.get(t, 0) for t in published} == {t: len(m) for t, m in published.items()}
    assert counts[TF_TOPIC] == len(published["/joint_states"]) + len(published["/odom"])
    assert counts[TF_STATIC_TOPIC] == 1

    raws = list(read_messages(bag))
    for topic in RECORDED:
        received = [deserialize_message(r.data, topic.type) for r in raws if r.topic == topic.name]
        assert received == published[topic.name]
    # Log times are sim time: each message of a tick is logged at or after that tick's /clock.
    odom_log = [r.log_time_ns for r in raws if r.topic == "/odom"]
    assert odom_log == sorted(odom_log) and odom_log[-1] == (TICKS - 1) * 10_000_000

    static = [m for r, m in read_decoded(bag, [TF_STATIC_TOPIC])][0].transforms
    assert {(t.header.frame_id, t.child_frame_id) for t in static} >= {("base_link", "lf_shoulder")}
    last_js = published["/joint_states"][-1]
    knee = dict(zip(last_js.name, last_js.position))["lf_knee_joint"]
    tf_msgs = [m for r, m in read_decoded(bag, [TF_TOPIC])]
    knee_tf = [t for m in tf_msgs for t in m.transforms if t.child_frame_id == "lf_lower_leg"][-1]
    assert knee_tf.header.frame_id == "lf_upper_leg"
    assert (knee_tf.transform.rotation.y, knee_tf.transform.rotation.w) == pytest.approx(
        (math.sin(knee / 2), math.cos(knee / 2)), abs=1e-12)
    odom_tf = [t for m in tf_msgs for t in m.transforms if t.child_frame_id == "base_link"][-1]
    assert odom_tf.header.frame_id == "odom"
    assert odom_tf.transform.translation.x == pytest.approx(published["/odom"][-1].pose.pose.position.x)


def test_replay_republishes_exact_bytes_with_clock(tmp_path: Path, context: Context) -> None:
    bag = tmp_path / "source"
    written = write_synthetic_bag(bag, duration_s=0.3)
    replayer = Replayer(bag, rate=20.0, topics=["/joint_states", "/nbt/f_d", "/clock"], context=context)
    sink = Node("sink", context=context)
    received: dict[str, list[bytes]] = {"/joint_states": [], "/nbt/f_d": [], "/clock": []}
    for topic in (graph.JOINT_STATES, graph.F_D, graph.CLOCK):
        # play() runs in this thread, so the sink queues everything until it spins.
        qos = QoSProfile(depth=100, reliability=topic.qos.reliability, durability=topic.qos.durability)
        sink.create_subscription(topic.type, topic.name, received[topic.name].append, qos, raw=True)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(sink)
    try:
        _spin_until(executor, lambda: replayer.wait_for_subscribers(0.0, every=True))
        stats = replayer.play()
        _spin_until(executor, lambda: len(received["/joint_states"]) == written["/joint_states"]
                    and len(received["/nbt/f_d"]) == written["/nbt/f_d"] and len(received["/clock"]) >= stats.clock_ticks)
    finally:
        executor.shutdown()
        replayer.destroy()
        sink.destroy_node()
    assert stats.messages == written["/joint_states"] + written["/nbt/f_d"]
    recorded = [r.data for r in read_messages(bag, ["/joint_states"])]
    assert received["/joint_states"] == recorded
    clocks = [deserialize_message(b, graph.CLOCK.type).clock for b in received["/clock"]]
    assert [c.sec * 10**9 + c.nanosec for c in clocks] == [k * 10_000_000 for k in range(30)]
    assert stats.wall_seconds >= stats.bag_seconds / 20.0
