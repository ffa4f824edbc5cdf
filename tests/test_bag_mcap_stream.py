"""nbt_tools.mcap_stream: the mcap package's readers, with CRC checks, read back what was written."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.reader import NonSeekingReader, SeekingReader

from nbt_tools.writer import BagWriter


def _write(bag: Path, compression: str) -> list[tuple[str, int, bytes]]:
    """Three channels, messages out of log-time order across chunk boundaries; return them."""
    written = []
    with BagWriter(bag, compression=compression, flush_interval_ns=25) as writer:
        for topic in ("/a", "/b", "/c"):
            writer.add_topic(topic, "std_msgs/msg/String", [])
        for k in range(120):
            topic, log_ns = ("/a", "/b", "/c")[k % 3], (k * 7) % 100
            data = bytes([0, 1, 0, 0]) + k.to_bytes(4, "little") * (1 + k % 5)
            writer.write(topic, data, log_ns)
            written.append((topic, log_ns, data))
    return written


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_seeking_and_streaming_readers_read_every_message_with_valid_crcs(tmp_path: Path, compression: str) -> None:
    written = _write(tmp_path / "bag", compression)
    file = tmp_path / "bag" / "bag_0.mcap"
    with file.open("rb") as stream:
        streamed = [(c.topic, m.log_time, m.data) for _, c, m in NonSeekingReader(stream, validate_crcs=True)
                    .iter_messages(log_time_order=False)]
    assert streamed == written
    with file.open("rb") as stream:
        reader = SeekingReader(stream, validate_crcs=True)
        summary = reader.get_summary()
        assert summary.statistics.message_count == 120
        assert dict(summary.statistics.channel_message_counts) == {1: 40, 2: 40, 3: 40}
        assert (summary.statistics.message_start_time, summary.statistics.message_end_time) == (0, 99)
        assert len(summary.chunk_indexes) > 1
        assert {c.compression for c in summary.chunk_indexes} == {"" if compression == "none" else compression}
        by_time = [(c.topic, m.log_time, m.data) for _, c, m in reader.iter_messages(topics=["/b"], log_time_order=True)]
        assert [m.name for m in reader.iter_metadata()] == ["rosbag2"]
    assert by_time == sorted((w for w in written if w[0] == "/b"), key=lambda w: w[1])
