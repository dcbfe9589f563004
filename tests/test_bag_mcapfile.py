"""The hand-written MCAP records (rig_sim.bag.mcapfile) are the bytes mcap's own Writer writes for the same calls."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter

from rig_sim.bag.mcapfile import McapFile, writev_all

_METHOD = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}


def _messages(seed: int, n: int) -> list[tuple[int, int, bytes]]:
    rng = np.random.default_rng(seed)
    out, t = [], 1_000
    for _ in range(n):
        t += int(rng.integers(0, 5_000))
        out.append((int(rng.integers(1, 4)), t, rng.integers(0, 8, int(rng.integers(0, 3000)), np.uint8).tobytes()))
    return out


def _library(msgs: list, compression: str, chunk_size: int, split: int) -> bytes:
    buf = io.BytesIO()
    w = McapWriter(buf, chunk_size=chunk_size, compression=_METHOD[compression], index_types=IndexType.ALL,
                   repeat_channels=True, repeat_schemas=True, use_chunking=True, use_statistics=True,
                   use_summary_offsets=True, enable_data_crcs=True)
    w.start(profile="ros2", library="lib")
    w.add_metadata("open", {"k": "v"})
    for i in (1, 2):
        w.register_schema(name=f"pkg/msg/T{i}", encoding="ros2msg", data=f"float64 x{i}".encode())
    for i in (1, 2, 3):
        w.register_channel(topic=f"/t{i}", message_encoding="cdr", schema_id=1 + i % 2, metadata={"q": str(i)})
    if split < 0:
        w.add_metadata("middle", {"a": "b"})
    for k, (ch, t, data) in enumerate(msgs):
        w.add_message(channel_id=ch, log_time=t, data=data, publish_time=t, sequence=0)
        if k == split:
            w.flush()  # McapFile.add_metadata = the chunk in progress, then the record (BagWriter.write_metadata)
            w.add_metadata("middle", {"a": "b"})
    w.flush()
    w.add_metadata("close", {"x": "y"})
    w.finish()
    return buf.getvalue()


def _ours(path: Path, msgs: list, compression: str, chunk_size: int, split: int, reserve: bool) -> bytes:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    try:
        f = McapFile(writev_all(fd), chunk_size=chunk_size, compression=compression, zstd_level=3)
        f.start("ros2", "lib", f.metadata_record("open", {"k": "v"}, 8 + 9 + 8 + 4 + 3))
        for i in (1, 2):
            f.add_schema(i, f"pkg/msg/T{i}", "ros2msg", f"float64 x{i}".encode())
        for i in (1, 2, 3):
            f.add_channel(i, 1 + i % 2, f"/t{i}", "cdr", {"q": str(i)})
        head, tail = msgs[: split + 1], msgs[split + 1 :]
        for part in (head, tail):
            if reserve:  # half given as bytes, half filled in place
                buf, offsets, chunks = f.reserve([(ch, t, data if k % 2 else len(data))
                                                  for k, (ch, t, data) in enumerate(part)])
                for k, ((_, _, data), off) in enumerate(zip(part, offsets, strict=True)):
                    if not k % 2:
                        buf[off : off + len(data)] = data
                f.commit(chunks)
            else:
                for ch, t, data in part:
                    f.add_message(ch, t, t, 0, data)
            if part is head:
                f.add_metadata("middle", {"a": "b"})
        f.flush()
        f.add_metadata("close", {"x": "y"})
        f.finish()
    finally:
        os.close(fd)
    return path.read_bytes()


@pytest.mark.parametrize("compression", ["zstd", "lz4", ""])
@pytest.mark.parametrize("reserve", [False, True])
def test_same_bytes_as_the_mcap_library(tmp_path: Path, compression: str, reserve: bool) -> None:
    for seed, (n, chunk_size, split) in enumerate([(60, 4096, 30), (5, 1 << 20, 2), (200, 100, 199)]):
        msgs = _messages(seed, n)
        ours = _ours(tmp_path / f"{seed}.mcap", msgs, compression, chunk_size, split, reserve)
        theirs = _library(msgs, compression, chunk_size, split)
        assert ours == theirs, (seed, compression, reserve, len(ours), len(theirs))


def test_no_messages_no_chunk(tmp_path: Path) -> None:
    """Schemas and channels of a file without messages are only in the summary (no chunk), as the library does."""
    assert _ours(tmp_path / "e.mcap", [], "zstd", 1024, -1, False) == _library([], "zstd", 1024, -1)
