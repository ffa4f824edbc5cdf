"""The recorder node: every graph topic, exact bytes, into a rosbag2 bag; plus /tf and /tf_static.

It only listens (``raw=True`` subscriptions with each topic's own QoS from
:mod:`nbt_common.topics`), so a recorded run equals an unrecorded one. Like
robot_state_publisher it turns /joint_states into ``/tf`` (parent -> child of every movable URDF
joint) and the fixed joints into ``/tf_static``; /odom gives odom -> base_link on ``/tf``. These
transforms are written to the bag only, not published. Log times are the node's clock (sim time
from /clock), i.e. receive times.

Run: ``python -m nbt_tools.recorder --output PATH [--params-file config/recorder.yaml]``.
SIGINT or SIGTERM closes the bag (summary, metadata.yaml); after a SIGKILL use
``nbt bag recover PATH``.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import rclpy
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from nbt_common import topics as graph
from nbt_common.params import CONFIG_DIR, exit_on_config_error, load, param
from nbt_tools.msgdefs import type_name_of
from nbt_tools.qos import from_rclpy
from nbt_tools.tf_tree import TfTree, TfTreeError, transform_stamped
from nbt_tools.writer import BagWriter

__all__ = ["RecorderParams", "Recorder", "TF_TOPIC", "TF_STATIC_TOPIC", "TF_TYPE", "TF_QOS",
           "TF_STATIC_QOS", "main"]

TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"
TF_TYPE = "tf2_msgs/msg/TFMessage"
TF_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
"""tf2's QoS for /tf."""
TF_STATIC_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""tf2's QoS for /tf_static (latched)."""
NODE_NAME = "recorder"


@dataclass(frozen=True)
class RecorderParams:
    """Parameters of the recorder node (config/recorder.yaml)."""

    compression: str = param("zstd", "chunk compression of the MCAP file", choices=("zstd", "lz4"))
    flush_interval_s: float = param(1.0, "longest span of log time held in an open chunk (crash loss bound)",
                                    unit="s", min=0.01, max=60.0)
    urdf_path: str = param("", "URDF for /tf and /tf_static; empty: the URDF received on /robot_description")


class Recorder(Node):
    """Records ``topics`` (default: the whole graph) to the bag directory ``output``."""

    def __init__(self, output: Path | str, params: RecorderParams = RecorderParams(),
                 topics: Sequence[graph.Topic] = graph.ALL_TOPICS, *, context: Context | None = None) -> None:
        super().__init__(NODE_NAME, context=context,
                         parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.writer = BagWriter(output, compression=params.compression,
                                flush_interval_ns=int(round(params.flush_interval_s * 1e9)))
        self._tf_tree: TfTree | None = None
        for topic in topics:
            self.writer.add_topic(topic.name, type_name_of(topic.type), [from_rclpy(topic.qos)])
            self.create_subscription(topic.type, topic.name, partial(self._on_message, topic.name),
                                     topic.qos, raw=True)
        self.writer.add_topic(TF_TOPIC, TF_TYPE, [from_rclpy(TF_QOS)])
        self.writer.add_topic(TF_STATIC_TOPIC, TF_TYPE, [from_rclpy(TF_STATIC_QOS)])
        if params.urdf_path:
            self._set_urdf(Path(params.urdf_path).read_text(encoding="utf-8"))

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _set_urdf(self, urdf_xml: str) -> None:
        try:
            tree = TfTree(urdf_xml)
        except TfTreeError as exc:
            self.get_logger().error(f"no /tf from this URDF: {exc}")
            return
        self._tf_tree = tree
        self.writer.write_message(TF_STATIC_TOPIC, {"transforms": tree.static_transforms(self._now_ns())},
                                  self._now_ns())

    def _on_message(self, topic: str, data: bytes) -> None:
        now = self._now_ns()
        self.writer.write(topic, data, now)
        if topic == graph.JOINT_STATES.name and self._tf_tree is not None:
            self._joint_states_to_tf(deserialize_message(data, JointState), now)
        elif topic == graph.ODOM.name:
            self._odom_to_tf(deserialize_message(data, Odometry), now)
        elif topic == graph.ROBOT_DESCRIPTION.name and self._tf_tree is None:
            self._set_urdf(deserialize_message(data, String).data)

    def _joint_states_to_tf(self, msg: JointState, now: int) -> None:
        stamp_ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        try:
            transforms = self._tf_tree.joint_transforms(dict(zip(msg.name, msg.position)), stamp_ns)  # type: ignore[union-attr]
        except TfTreeError as exc:
            self.get_logger().warning(f"joint state not turned into /tf: {exc}", throttle_duration_sec=5.0)
            return
        self.writer.write_message(TF_TOPIC, {"transforms": transforms}, now)

    def _odom_to_tf(self, msg: Odometry, now: int) -> None:
        stamp_ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        p, q = msg.pose.pose.position, msg.pose.pose.orientation
        tf = transform_stamped(msg.header.frame_id or graph.ODOM_FRAME, msg.child_frame_id or graph.BASE_FRAME,
                               stamp_ns, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w))
        self.writer.write_message(TF_TOPIC, {"transforms": [tf]}, now)

    def close(self) -> None:
        """Close the bag (summary and metadata.yaml)."""
        self.writer.close()


def _parse(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m nbt_tools.recorder", description=__doc__.splitlines()[0])
    parser.add_argument("--output", "-o", required=True, type=Path, help="bag directory to create")
    parser.add_argument("--params-file", action="append", type=Path, default=[],
                        help="ROS 2 params file(s) for node 'recorder' (default: config/recorder.yaml)")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC",
                        help="record only these graph topics (default: all)")
    return parser.parse_args(list(argv))


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    args_all = list(sys.argv[1:] if argv is None else argv)
    args = _parse(rclpy.utilities.remove_ros_args(args=["prog", *args_all])[1:])
    with exit_on_config_error("recorder"):
        params = load(RecorderParams, NODE_NAME, *(args.params_file or [CONFIG_DIR / "recorder.yaml"]))
    selected = graph.ALL_TOPICS
    if args.topics:
        known = {t.name: t for t in graph.ALL_TOPICS}
        unknown = [t for t in args.topics if t not in known]
        if unknown:
            print(f"recorder: unknown topic(s) {unknown}; known: {sorted(known)}", file=sys.stderr)
            return 2
        selected = tuple(known[t] for t in args.topics)
    rclpy.init(args=["prog", *args_all])
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    node = None
    try:
        node = Recorder(args.output, params, selected)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
