"""rosbag2's BagMetadata (version 9) for a one-file MCAP bag, as ``metadata.yaml`` and record."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from nbt_tools.qos import QosProfile

__all__ = [
    "METADATA_FILE",
    "METADATA_VERSION",
    "ROS_DISTRO",
    "SERIALIZATION_FORMAT",
    "TopicInfo",
    "bag_file_name",
    "bag_metadata",
    "write_metadata_yaml",
    "serialized_metadata",
]

METADATA_FILE = "metadata.yaml"
METADATA_VERSION = 9
"""rosbag2 Jazzy's metadata version."""
ROS_DISTRO = "jazzy"
SERIALIZATION_FORMAT = "cdr"


@dataclass(frozen=True)
class TopicInfo:
    """A recorded topic: name, ``pkg/msg/Type``, offered QoS, RIHS01 hash and message count."""

    name: str
    type: str
    qos: tuple[QosProfile, ...]
    type_hash: str
    message_count: int = 0


def bag_file_name(bag_dir: Path) -> str:
    """``<name>_0.mcap``, the file rosbag2 writes in the bag directory ``<name>/``."""
    return f"{bag_dir.name}_0.mcap"


def bag_metadata(
    file_name: str, topics: Sequence[TopicInfo], start_ns: int, end_ns: int, message_count: int
) -> dict[str, Any]:
    """The BagMetadata mapping (without the ``rosbag2_bagfile_information`` wrapper).

    Every key rosbag2 Jazzy's decoder requires is present.
    """
    duration = max(0, end_ns - start_ns)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start_ns},
        "message_count": message_count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": SERIALIZATION_FORMAT,
                    "offered_qos_profiles": [q.as_dict() for q in t.qos],
                    "type_description_hash": t.type_hash,
                },
                "message_count": t.message_count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": start_ns},
                "duration": {"nanoseconds": duration},
                "message_count": message_count,
            }
        ],
        "custom_data": {},
        "ros_distro": ROS_DISTRO,
    }


def write_metadata_yaml(bag_dir: Path, metadata: dict[str, Any]) -> Path:
    """Write ``metadata.yaml`` (with the wrapper) atomically; return its path."""
    path = bag_dir / METADATA_FILE
    tmp = path.with_suffix(".yaml.tmp")
    text = yaml.safe_dump({"rosbag2_bagfile_information": metadata}, sort_keys=False)
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)
    return path


def serialized_metadata(metadata: dict[str, Any]) -> str:
    """The ``serialized_metadata`` value of the MCAP ``rosbag2`` metadata record."""
    return yaml.safe_dump(metadata, sort_keys=False)
