"""Write a rosbag2 (Jazzy) bag directory: ``PATH/<name>_0.mcap`` plus ``PATH/metadata.yaml``.

What makes the MCAP file a rosbag2 bag (shared/notes/rosbag2_mcap.md): profile ``ros2``, one
``ros2msg`` schema per type with the full nested definition, one ``cdr`` channel per topic with
``offered_qos_profiles`` and ``topic_type_hash`` metadata, exact CDR payloads, compressed chunks,
the summary section and the ``rosbag2`` metadata record written by :meth:`BagWriter.close`.

Crash safety: the open chunk is closed and written to the OS whenever the log time has advanced
by ``flush_interval_ns`` since the last flush, so a killed recorder loses at most that span
(``nbt bag recover`` restores the rest).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from nbt_tools import cdr
from nbt_tools.mcap_stream import COMPRESSORS, McapStream
from nbt_tools.metadata import (
    METADATA_FILE,
    SERIALIZATION_FORMAT,
    TopicInfo,
    bag_file_name,
    bag_metadata,
    serialized_metadata,
    write_metadata_yaml,
)
from nbt_tools.msgdefs import message_definition, type_hash
from nbt_tools.qos import QosProfile, to_yaml

__all__ = ["BagError", "BagWriter", "PROFILE", "LIBRARY", "SCHEMA_ENCODING", "DEFAULT_FLUSH_NS"]

PROFILE = "ros2"
LIBRARY = "nbt_tools"
SCHEMA_ENCODING = "ros2msg"
DEFAULT_FLUSH_NS = 1_000_000_000
"""Longest span of log time kept in an open chunk [ns]: one simulated second."""
_CHUNK_BYTES = 4 * 1024 * 1024
"""Upper bound of a chunk's uncompressed size; time-based flushes usually close chunks first."""


class BagError(ValueError):
    """A bag cannot be written or read (exists already, missing, empty, corrupt, unknown topic)."""


class BagWriter:
    """Writer of one bag directory; use as a context manager or call :meth:`close`.

    ``file_name`` defaults to rosbag2's ``<name>_0.mcap``. Topics are added with :meth:`add_topic` before their first message. Payloads are exact CDR
    bytes (from a ``raw=True`` subscription or :func:`nbt_tools.cdr.encode`); times are in ns.
    """

    def __init__(self, path: Path | str, *, compression: str = "zstd",
                 flush_interval_ns: int = DEFAULT_FLUSH_NS, file_name: str | None = None) -> None:
        if compression not in COMPRESSORS:
            raise BagError(f"compression {compression!r}: expected one of {sorted(COMPRESSORS)}")
        if flush_interval_ns <= 0:
            raise BagError(f"flush interval {flush_interval_ns} ns: expected > 0")
        self.path = Path(path)
        self.file_path = self.path / (file_name or bag_file_name(self.path))
        if self.path.is_file() or self.file_path.exists() or (self.path / METADATA_FILE).exists():
            raise BagError(f"{self.path}: a bag exists there already")
        self.path.mkdir(parents=True, exist_ok=True)
        self._stream = self.file_path.open("wb")
        self._mcap = McapStream(self._stream, profile=PROFILE, library=LIBRARY, compression=compression,
                                chunk_bytes=_CHUNK_BYTES)
        self._flush_interval_ns = flush_interval_ns
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._topics: dict[str, TopicInfo] = {}
        self._counts: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._last_flush_ns: int | None = None
        self._closed = False

    @property
    def topics(self) -> tuple[TopicInfo, ...]:
        """The topics added so far, with their message counts."""
        return tuple(TopicInfo(t.name, t.type, t.qos, t.type_hash, self._counts[t.name])
                     for t in self._topics.values())

    def add_topic(self, name: str, type_name: str, qos: Sequence[QosProfile], *,
                  definition: str | None = None, hash_string: str | None = None) -> None:
        """Declare a topic: its ``pkg/msg/Type`` and the QoS profiles its publishers offer.

        The schema text and type hash come from the installed definition unless given (as
        when a bag is rewritten from its own records).
        """
        if name in self._topics:
            if self._topics[name].type != type_name:
                raise BagError(f"topic {name}: added as {self._topics[name].type}, now {type_name}")
            return
        if type_name not in self._schemas:
            if definition is None:
                definition = message_definition(type_name)
            self._schemas[type_name] = self._mcap.register_schema(
                name=type_name, encoding=SCHEMA_ENCODING, data=definition.encode("utf-8"))
        info = TopicInfo(name, type_name, tuple(qos),
                         type_hash(type_name) if hash_string is None else hash_string)
        self._channels[name] = self._mcap.register_channel(
            topic=name, message_encoding=SERIALIZATION_FORMAT, schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": to_yaml(info.qos), "topic_type_hash": info.type_hash})
        self._topics[name] = info
        self._counts[name] = 0

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one message: exact CDR ``data`` received at ``log_time_ns``."""
        if self._closed:
            raise BagError(f"{self.path}: writer is closed")
        channel = self._channels.get(topic)
        if channel is None:
            raise BagError(f"topic {topic}: not added to the bag")
        if log_time_ns < 0:
            raise BagError(f"topic {topic}: negative log time {log_time_ns} ns")
        self._mcap.add_message(channel, log_time_ns, log_time_ns if publish_time_ns is None else publish_time_ns,
                               data)
        self._counts[topic] += 1
        self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
        self._end_ns = max(self._end_ns, log_time_ns)
        if self._last_flush_ns is None:
            self._last_flush_ns = log_time_ns
        elif log_time_ns - self._last_flush_ns >= self._flush_interval_ns:
            self.flush()
            self._last_flush_ns = log_time_ns

    def write_message(self, topic: str, message: Any, log_time_ns: int) -> None:
        """Encode an rclpy message or plain mapping with the topic's schema and append it."""
        info = self._topics.get(topic)
        if info is None:
            raise BagError(f"topic {topic}: not added to the bag")
        self.write(topic, cdr.encode(info.type, message), log_time_ns)

    def flush(self) -> None:
        """Close the open chunk and hand everything written so far to the OS."""
        self._mcap.close_chunk()
        self._stream.flush()

    def close(self) -> dict[str, Any]:
        """Write the ``rosbag2`` metadata record, the summary and ``metadata.yaml``; return it."""
        if self._closed:
            return self.metadata()
        metadata = self.metadata()
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": serialized_metadata(metadata)})
        self._mcap.finish()
        self._stream.close()
        write_metadata_yaml(self.path, metadata)
        self._closed = True
        return metadata

    def metadata(self) -> dict[str, Any]:
        """The BagMetadata of what has been written so far."""
        start = self._start_ns or 0
        return bag_metadata(self.file_path.name, self.topics, start, max(start, self._end_ns),
                            sum(self._counts.values()))

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
