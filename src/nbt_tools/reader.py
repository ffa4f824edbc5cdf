"""Read rosbag2 MCAP bags written by :mod:`nbt_tools.writer` (or rosbag2): info and messages.

Every failure to open or parse a bag (missing, empty, not MCAP, truncated, corrupt) raises
:class:`nbt_tools.writer.BagError` with a one-line message.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Schema
from mcap.summary import Summary

from nbt_tools import cdr
from nbt_tools.metadata import METADATA_FILE, TopicInfo
from nbt_tools.qos import from_yaml
from nbt_tools.writer import BagError

__all__ = ["MAGIC", "BagInfo", "RawMessage", "mcap_file", "read_info", "read_messages", "read_decoded",
           "READ_ERRORS", "topic_info"]

MAGIC = b"\x89MCAP0\r\n"
READ_ERRORS: tuple[type[BaseException], ...] = (McapError, struct.error, EOFError, ValueError, KeyError,
                                                 OSError)
"""What the mcap library and decompressors raise on damaged data (zstd and lz4 raise ValueError
subclasses or OSError)."""


@dataclass(frozen=True)
class BagInfo:
    """What ``ros2 bag info`` shows."""

    file: Path
    size_bytes: int
    start_ns: int
    end_ns: int
    message_count: int
    chunk_count: int
    compression: str
    profile: str
    topics: tuple[TopicInfo, ...]

    @property
    def duration_ns(self) -> int:
        """End minus start of the log times [ns]."""
        return self.end_ns - self.start_ns


@dataclass(frozen=True)
class RawMessage:
    """One recorded message: topic, ``pkg/msg/Type``, times [ns] and exact CDR bytes."""

    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


def mcap_file(path: Path | str) -> Path:
    """The MCAP file of a bag directory or the file itself; raises BagError if it is not usable."""
    path = Path(path)
    if path.is_dir():
        candidates: list[Path] = []
        meta = path / METADATA_FILE
        if meta.is_file():
            try:
                doc = yaml.safe_load(meta.read_text(encoding="utf-8"))
                rel = doc["rosbag2_bagfile_information"]["relative_file_paths"]
                candidates = [path / str(p) for p in rel]
            except (yaml.YAMLError, TypeError, KeyError, OSError) as exc:
                raise BagError(f"{meta}: not a rosbag2 metadata file ({type(exc).__name__})") from None
        if not candidates:
            candidates = sorted(path.glob("*.mcap"))
        if not candidates:
            raise BagError(f"{path}: no .mcap file in this directory")
        path = candidates[0]
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    if not path.is_file():
        raise BagError(f"{path}: not a file")
    size = path.stat().st_size
    if size == 0:
        raise BagError(f"{path}: empty file")
    with path.open("rb") as stream:
        if stream.read(len(MAGIC)) != MAGIC:
            raise BagError(f"{path}: not an MCAP file")
    return path


def _summary(reader: SeekingReader, path: Path) -> Summary:
    try:
        summary = reader.get_summary()
    except READ_ERRORS as exc:
        raise BagError(f"{path}: corrupt or cut short ({_reason(exc)}); try 'nbt bag recover'") from None
    if summary is None or summary.statistics is None:
        raise BagError(f"{path}: no summary section (recording cut short?); try 'nbt bag recover'")
    return summary


def _reason(exc: BaseException) -> str:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def topic_info(channel: Channel, schema: Schema | None, count: int) -> TopicInfo:
    """A TopicInfo from an MCAP channel of a rosbag2 bag."""
    try:
        qos = from_yaml(channel.metadata.get("offered_qos_profiles", ""))
    except (ValueError, yaml.YAMLError):
        qos = ()
    type_name = schema.name if schema is not None else ""
    return TopicInfo(channel.topic, type_name, qos, channel.metadata.get("topic_type_hash", ""), count)


def read_info(path: Path | str) -> BagInfo:
    """Summary of a bag (directory or .mcap file) from its summary section."""
    file = mcap_file(path)
    with file.open("rb") as stream:
        reader = SeekingReader(stream)
        try:
            header = reader.get_header()
        except READ_ERRORS as exc:
            raise BagError(f"{file}: corrupt header ({_reason(exc)})") from None
        summary = _summary(reader, file)
    stats = summary.statistics
    assert stats is not None  # checked by _summary
    topics = tuple(
        topic_info(ch, summary.schemas.get(ch.schema_id), stats.channel_message_counts.get(cid, 0))
        for cid, ch in sorted(summary.channels.items())
    )
    compressions = sorted({c.compression or "none" for c in summary.chunk_indexes})
    return BagInfo(file, file.stat().st_size, stats.message_start_time, stats.message_end_time,
                   stats.message_count, stats.chunk_count, ",".join(compressions) or "none",
                   header.profile, topics)


def read_messages(path: Path | str, topics: Iterable[str] | None = None) -> Iterator[RawMessage]:
    """Every message of the bag in log-time order, optionally only those of ``topics``."""
    file = mcap_file(path)
    wanted = None if topics is None else list(topics)
    with file.open("rb") as stream:
        reader = SeekingReader(stream)
        _summary(reader, file)
        try:
            for schema, channel, message in reader.iter_messages(topics=wanted, log_time_order=True):
                yield RawMessage(channel.topic, schema.name if schema else "", message.log_time,
                                 message.publish_time, message.data)
        except READ_ERRORS as exc:
            raise BagError(f"{file}: corrupt data ({_reason(exc)}); try 'nbt bag recover'") from None


def read_decoded(path: Path | str, topics: Iterable[str] | None = None) -> Iterator[tuple[RawMessage, Any]]:
    """Every message with its payload decoded from the installed definition of its type."""
    for raw in read_messages(path, topics):
        try:
            decoded = cdr.decode(raw.type, raw.data)
        except READ_ERRORS as exc:
            raise BagError(f"{raw.topic} at {raw.log_time_ns} ns: cannot decode {raw.type} "
                           f"({_reason(exc)})") from None
        yield raw, decoded
