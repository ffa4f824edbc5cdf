"""Repair a bag cut short by a crash: keep every complete chunk, rewrite summary and metadata.

A recorder killed before :meth:`BagWriter.close` leaves an MCAP file without summary section
(and no ``metadata.yaml``); seeking readers reject it. mcap's non-seeking stream reader still
yields the schemas, channels and messages of every complete chunk. They are written to a new
file of the same name; the damaged original is kept beside it as ``<file>.damaged``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader

from nbt_tools.metadata import METADATA_FILE
from nbt_tools.qos import from_yaml
from nbt_tools.reader import READ_ERRORS, mcap_file, read_info
from nbt_tools.writer import BagError, BagWriter

__all__ = ["DAMAGED_SUFFIX", "Recovery", "recover"]

DAMAGED_SUFFIX = ".damaged"


@dataclass(frozen=True)
class Recovery:
    """Outcome of :func:`recover`; ``damaged`` is None when the bag was intact."""

    file: Path
    damaged: Path | None
    message_count: int
    end_ns: int
    stopped_at: str
    """Why reading the damaged file stopped (its first unreadable record), or ``""``."""


def recover(path: Path | str) -> Recovery:
    """Repair the bag at ``path`` (directory or .mcap file) in place; an intact bag is left alone."""
    file = mcap_file(path)
    try:
        info = read_info(file)
    except BagError:
        pass
    else:
        return Recovery(file, None, info.message_count, info.end_ns, "")
    damaged = file.with_name(file.name + DAMAGED_SUFFIX)
    if damaged.exists():
        raise BagError(f"{damaged}: exists already (an earlier recovery?); move it away first")
    file.rename(damaged)
    metadata = file.parent / METADATA_FILE
    if metadata.exists():
        metadata.rename(metadata.with_name(METADATA_FILE + DAMAGED_SUFFIX))

    schemas: dict[int, Schema] = {}
    topics: dict[int, str] = {}
    stopped_at = ""
    writer = BagWriter(file.parent, file_name=file.name)
    with damaged.open("rb") as stream:
        try:
            for record in StreamReader(stream).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    schema = schemas.get(record.schema_id)
                    if schema is None:
                        continue
                    writer.add_topic(record.topic, schema.name,
                                     from_yaml(record.metadata.get("offered_qos_profiles", "")),
                                     definition=schema.data.decode("utf-8"),
                                     hash_string=record.metadata.get("topic_type_hash", ""))
                    topics[record.id] = record.topic
                elif isinstance(record, Message) and record.channel_id in topics:
                    writer.write(topics[record.channel_id], record.data, record.log_time,
                                 record.publish_time)
        except READ_ERRORS as exc:
            stopped_at = f"{type(exc).__name__}: {exc}".splitlines()[0]
    meta = writer.close()
    end_ns = meta["starting_time"]["nanoseconds_since_epoch"] + meta["duration"]["nanoseconds"]
    return Recovery(file, damaged, meta["message_count"], end_ns, stopped_at)
