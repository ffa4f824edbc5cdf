"""Export a bag to CSV: one file per topic, one row per message, flattened fields.

Columns are ``log_time_ns``, ``publish_time_ns`` and every field path of the message, nested
fields joined with ``.`` and array elements indexed (``position.0``, ``points.0.transforms.1.
translation.x``). The column set is the union over the topic's messages, in order of first
appearance; a cell a message does not have is empty.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from nbt_tools.reader import read_decoded

__all__ = ["flatten", "csv_name", "export_csv"]


def flatten(value: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """(field path, primitive value) pairs of a decoded message."""
    if hasattr(value, "__slots__") and not isinstance(value, (str, bytes)):
        for name in value.__slots__:
            yield from flatten(getattr(value, name), f"{prefix}{name}.")
    elif isinstance(value, (list, tuple)):
        for i, item in enumerate(value):
            yield from flatten(item, f"{prefix}{i}.")
    elif isinstance(value, (bytes, bytearray)):
        for i, item in enumerate(value):
            yield f"{prefix}{i}", item
    else:
        yield prefix.rstrip("."), value


def csv_name(topic: str) -> str:
    """File name of a topic's CSV: ``/nbt/foot_load/lf`` -> ``nbt.foot_load.lf.csv``."""
    return topic.strip("/").replace("/", ".") + ".csv"


def export_csv(bag: Path | str, out_dir: Path | str, topics: Iterable[str] | None = None) -> dict[str, Path]:
    """Write one CSV per topic into ``out_dir``; return topic -> file."""
    rows: dict[str, list[dict[str, Any]]] = {}
    columns: dict[str, dict[str, None]] = {}
    for raw, msg in read_decoded(bag, topics):
        row = {"log_time_ns": raw.log_time_ns, "publish_time_ns": raw.publish_time_ns}
        row.update(flatten(msg))
        rows.setdefault(raw.topic, []).append(row)
        columns.setdefault(raw.topic, {}).update(dict.fromkeys(row))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    for topic, topic_rows in rows.items():
        path = out / csv_name(topic)
        with path.open("w", newline="", encoding="utf-8") as stream:
            writer = csv.DictWriter(stream, fieldnames=list(columns[topic]), restval="")
            writer.writeheader()
            writer.writerows(topic_rows)
        written[topic] = path
    return written
