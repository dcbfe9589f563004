"""The reader on the MCAP layouts the spec allows, written with the ``mcap`` library's own writer.

Feature matrix as in the spec's conformance suite (foxglove/mcap tests/conformance: ch, mx, chx, st, rsh, rch,
sum, ax, mdx, pad): chunked or not; message indexes; chunk indexes; statistics; repeated schemas / channels;
summary offsets; attachments and metadata (with and without their indexes). Every variant must read back with
every topic, its type and message count, and the decoded values. Files that break a MUST of the spec (chunk
indexes or statistics without the channels repeated in the summary) must say so in a warning and still read.
Padded records (extra bytes at the end of each record, ``01 ff ff`` as the spec's generator appends them; the
python writer cannot pad) are built here from the library's record classes, inside and outside chunks.
"""

from __future__ import annotations

import itertools
import struct
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest
from mcap.data_stream import RecordBuilder
from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema, Statistics
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter

from rig_sim.bag import serde, typesys
from rig_sim.bag.reader import BagWarning, open_bag

FRAME = "rig_interfaces/msg/SensorFrame"
EMPTY = "std_msgs/msg/Empty"
N_FRAMES, N_EMPTY, N_RAW = 7, 3, 5
MAGIC = b"\x89MCAP0\r\n"


def _frame(i: int) -> bytes:
    msg = serde.zero_message(FRAME)
    msg.update(header=serde.header(10**9 + i * 10**7, "vehicle"), first_index=10 * i, sample_period=1e-3, count=10)
    for name in serde.array_fields(FRAME):
        msg[name] = np.arange(10 * i, 10 * i + 10, dtype=np.float64) + len(name)
    return serde.encode(FRAME, msg)


def _records() -> list[tuple[str, object]]:
    """The content of every variant, in order: our ros2 types, an Empty (0-byte schema), a schemaless raw channel."""
    return (
        [("frame", (i, _frame(i))) for i in range(N_FRAMES)]
        + [("empty", (i, serde.encode(EMPTY, {}))) for i in range(N_EMPTY)]
        + [("raw", (i, bytes([i, 2, 3]))) for i in range(N_RAW)]
    )


def _write_with_library(path: Path, chunked: bool, index: IndexType, stats: bool, rsh: bool, rch: bool, offsets: bool,
                        extras: bool) -> None:
    with open(path, "wb") as fh:
        w = McapWriter(fh, chunk_size=600, compression=CompressionType.ZSTD, index_types=index,
                       repeat_channels=rch, repeat_schemas=rsh, use_chunking=chunked, use_statistics=stats,
                       use_summary_offsets=offsets)
        w.start(profile="ros2", library="conformance")
        s_frame = w.register_schema(FRAME, "ros2msg", typesys.schema_text(FRAME).encode())
        s_empty = w.register_schema(EMPTY, "ros2msg", b"")  # rosbag2 writes Empty's (empty) .msg file as is
        ch = {
            "frame": w.register_channel("/frames", "cdr", s_frame, {"offered_qos_profiles": ""}),
            "empty": w.register_channel("/tick", "cdr", s_empty),
            "raw": w.register_channel("/raw", "application/octet-stream", 0),  # schemaless
        }
        for kind, (i, data) in _records():
            w.add_message(ch[kind], log_time=10**9 + i * 10**7 + len(kind), data=data, publish_time=10**9, sequence=i)
        if extras:
            w.add_attachment(create_time=1, log_time=2, name="calibration.yaml", media_type="text/yaml", data=b"k: 1\n")
            w.add_metadata("rig_sim.test", {"test_id": "conformance"})
        w.finish()


def _check(path: Path, must: bool) -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with open_bag(path) as bag:
            got = {t: (i.type, i.count) for t, i in bag.topics.items()}
            assert got == {"/frames": (FRAME, N_FRAMES), "/tick": (EMPTY, N_EMPTY), "/raw": ("", N_RAW)}, path.name
            frames = bag.read("/frames")
            np.testing.assert_array_equal(frames.index, np.arange(10 * N_FRAMES))
            np.testing.assert_array_equal(frames["acc_seat"], np.arange(10 * N_FRAMES) + len("acc_seat"))
            ticks = list(bag.read_messages("/tick"))
            assert [r.msg for r in ticks] == [{}] * N_EMPTY
            raw = [d for _, _, _, d in bag.raw_messages(["/raw"])]
            assert raw == [bytes([i, 2, 3]) for i in range(N_RAW)]
            assert set(bag.read_many()) == {"/frames", "/tick"}  # the schemaless channel cannot be decoded
    texts = [str(w.message) for w in caught if issubclass(w.category, BagWarning) and ".mcap:" in str(w.message)]
    if must:
        assert any("MUST" in t for t in texts), (path.name, texts)
    else:
        assert texts == [], (path.name, texts)


MATRIX = list(itertools.product([True, False], [IndexType.NONE, IndexType.MESSAGE, IndexType.CHUNK, IndexType.ALL],
                                [True, False], [True, False], [True, False], [True, False]))


@pytest.mark.parametrize(("chunked", "index", "stats", "rsh", "rch", "offsets"), MATRIX)
def test_library_writer_variants(tmp_path: Path, chunked: bool, index: IndexType, stats: bool, rsh: bool, rch: bool,
                                 offsets: bool) -> None:
    path = tmp_path / "v.mcap"
    _write_with_library(path, chunked, index, stats, rsh, rch, offsets, extras=bool(index & IndexType.ATTACHMENT))
    # the MUSTs: chunk indexes need the schemas + channels in the summary, statistics with counts the channels
    must = (chunked and bool(index & IndexType.CHUNK) and not (rsh and rch)) or (stats and not rch)
    _check(path, must)


# ------------------------------------------------------------------ padded records (built from the record classes)
def _rec(record: object, pad: bool) -> bytes:
    b = RecordBuilder()
    record.write(b)  # type: ignore[attr-defined]
    raw = b.end()
    if not pad or isinstance(record, Message):  # a message's data runs to the end of its record: no room for padding
        return raw
    op, length = raw[0], struct.unpack_from("<Q", raw, 1)[0]
    return bytes([op]) + struct.pack("<Q", length + 3) + raw[9:] + b"\x01\xff\xff"


@pytest.mark.parametrize("chunked", [True, False])
@pytest.mark.parametrize("summary", [True, False])
def test_padded_records(tmp_path: Path, chunked: bool, summary: bool) -> None:
    pad = True
    schemas = [Schema(id=1, name=FRAME, encoding="ros2msg", data=typesys.schema_text(FRAME).encode()),
               Schema(id=2, name=EMPTY, encoding="ros2msg", data=b"")]
    channels = [Channel(id=c, topic=t, message_encoding=e, metadata={}, schema_id=s)
                for c, t, e, s in [(1, "/frames", "cdr", 1), (2, "/tick", "cdr", 2),
                                   (3, "/raw", "application/octet-stream", 0)]]
    ids = {"frame": 1, "empty": 2, "raw": 3}
    msgs = [Message(channel_id=ids[k], sequence=i, log_time=10**9 + i * 10**7 + len(k), publish_time=10**9, data=d)
            for k, (i, d) in _records()]
    body = b"".join(_rec(r, pad) for r in [*schemas, *channels, *msgs])
    data = MAGIC + _rec(Header(profile="ros2", library="padded"), pad)
    if chunked:
        data += _rec(Chunk(compression="", data=body, message_start_time=0, message_end_time=2 * 10**9,
                           uncompressed_crc=zlib.crc32(body), uncompressed_size=len(body)), pad)
    else:
        data += body
    data += _rec(Metadata(name="rig_sim.test", metadata={"test_id": "padded"}), pad)
    data += _rec(DataEnd(data_section_crc=0), pad)
    summary_start = 0
    if summary:
        summary_start = len(data)
        counts = {1: N_FRAMES, 2: N_EMPTY, 3: N_RAW}
        data += b"".join(_rec(r, pad) for r in [*schemas, *channels])
        data += _rec(Statistics(message_count=len(msgs), schema_count=2, channel_count=3, attachment_count=0,
                                metadata_count=1, chunk_count=int(chunked), message_start_time=0,
                                message_end_time=2 * 10**9, channel_message_counts=counts), pad)
    data += _rec(Footer(summary_start=summary_start, summary_offset_start=0, summary_crc=0), pad) + MAGIC
    path = tmp_path / "padded.mcap"
    path.write_bytes(data)
    _check(path, must=False)
    with open_bag(path) as bag:
        assert bag.metadata["rig_sim.test"] == {"test_id": "padded"}
