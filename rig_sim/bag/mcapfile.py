"""The MCAP records of a bag, written by hand: chunks built in place in one reused buffer, one write per chunk.

What it writes is what ``mcap.writer.Writer(chunk_size, compression, index_types=ALL, repeat_channels=True,
repeat_schemas=True, use_chunking=True, use_statistics=True, use_summary_offsets=True, enable_data_crcs=True)``
writes, record for record: the header; schemas and channels inside the chunk in progress (a chunk is written
only once it holds a message); per chunk its message indexes; metadata records outside chunks; the Data End
record with the data section's CRC; a summary of repeated schemas and channels, statistics, chunk indexes,
(empty) attachment indexes, metadata indexes and summary offsets; the footer with the summary CRC.
``tests/test_bag_mcapfile.py`` checks it against the library's writer byte for byte, and the readers of the
interop tests (mcap, mcap_ros2, rosbags, Foxglove's @mcap/core) read its files.

Why by hand, not on ``mcap.writer.Writer``: the library builds each chunk in a ``BytesIO`` (the message bytes
copied in, copied out by ``getvalue``, the compressed data copied into a second ``BytesIO``), so the message
bytes exist three times in fresh memory before zstd sees them; on this 2-core VM a page fault of fresh memory
costs ~2.5 us, i.e. ~3 ms per 5 MB campaign bag -- twice zstd's own time. Here the records of a chunk are
written into one buffer that is kept and reused from bag to bag (:func:`_acquire`), zstd compresses a view of
it and the chunk goes out with one ``os.writev``; :meth:`McapFile.reserve` even lets the caller encode the
messages straight into that buffer. Measured by ``python bench/bench_bag.py`` (line "hand-written MCAP vs
mcap.writer.Writer", campaign bag, interleaved, CPU medians): see docs/logs.md for the figures.
"""

from __future__ import annotations

import os
import struct
import threading
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import zstandard

from rig_sim.bag.checksum import crc32

MAGIC = b"\x89MCAP0\r\n"
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX = range(1, 9)
OP_ATTACHMENT_INDEX, OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = range(10, 16)
#: opcode, record length, channel id, sequence, log time, publish time: the 31 bytes before a message's data
MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_REC = struct.Struct("<BQ")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
#: first size of a chunk buffer [bytes]; buffers are kept up to _POOL_MAX_BYTES and reused (see _acquire)
_INITIAL_BYTES = 1 << 20
_POOL_MAX_BYTES = 256 << 20
_POOL: list[bytearray] = []
_POOL_LOCK = threading.Lock()
_LOCAL = threading.local()


def _acquire(size: int) -> bytearray:
    """A buffer of >= ``size`` bytes, from the pool when one is free (its pages are mapped already)."""
    with _POOL_LOCK:
        if _POOL:
            buf = max(_POOL, key=len)
            _POOL.remove(buf)
            if len(buf) >= size:
                return buf
    return bytearray(max(size, _INITIAL_BYTES))


def _release(buf: bytearray) -> None:
    with _POOL_LOCK:
        if len(buf) <= _POOL_MAX_BYTES and len(_POOL) < 2:
            _POOL.append(buf)


def _zstd(level: int) -> zstandard.ZstdCompressor:
    """This thread's compressor at ``level`` (a compressor object is not thread-safe)."""
    cache = _LOCAL.__dict__.setdefault("zstd", {})
    comp = cache.get(level)
    if comp is None:
        comp = cache[level] = zstandard.ZstdCompressor(level=level)
    return comp


def _string(s: str) -> bytes:
    b = s.encode()
    return _U32.pack(len(b)) + b


def _record(opcode: int, body: bytes) -> bytes:
    return _REC.pack(opcode, len(body)) + body


def _string_map(data: Mapping[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in data.items())
    return _U32.pack(len(body)) + body


class _Chunk:
    """The chunk in progress: where its records start in the buffer, its message time range and index."""

    __slots__ = ("index", "messages", "start", "t0", "t1")

    def __init__(self, start: int) -> None:
        self.start = start
        self.messages = 0
        self.t0 = 0
        self.t1 = 0
        #: channel id -> [log time, offset in the chunk, log time, offset, ...] (message index entries)
        self.index: dict[int, list[int]] = {}


class McapFile:
    """Writer of one MCAP file's records to a file descriptor (see the module doc).

    Args:
        write: writes a list of buffers to the file, whole (``os.writev`` semantics, no short writes).
        chunk_size: a chunk is finished once its records exceed this many bytes (uncompressed) [bytes].
        compression: ``"zstd"``, ``"lz4"`` or ``""`` (none).
        zstd_level: zstd level of ``"zstd"``.
    """

    def __init__(self, write: Callable[[list], None], *, chunk_size: int, compression: str, zstd_level: int) -> None:
        self._write = write
        self.chunk_size = chunk_size
        self.compression = compression
        self.zstd_level = zstd_level
        self.pos = 0  # bytes handed to ``write`` so far
        self._data_crc = 0
        self._buf = _acquire(0)
        self._chunk = _Chunk(0)
        self._end = 0  # end of the records in the buffer
        self._schemas: list[bytes] = []
        self._channels: list[bytes] = []
        self._metadata_index: list[bytes] = []
        self._chunk_index: list[bytes] = []
        self._counts: dict[int, int] = {}
        self.message_count = 0
        self._t0 = 0
        self._t1 = 0
        self._chunks = 0
        self._metadata = 0

    # ------------------------------------------------------------------ output
    def _out(self, parts: list) -> None:
        self._write(parts)
        for p in parts:
            self._data_crc = crc32(p, self._data_crc)
            self.pos += len(p)

    def start(self, profile: str, library: str, *records: bytes) -> None:
        """Magic and header (and ``records``, e.g. from :meth:`metadata_record`, in the same write)."""
        self._out([MAGIC, _record(OP_HEADER, _string(profile) + _string(library)), *records])

    # ------------------------------------------------------------------ chunk buffer
    def _room(self, size: int) -> None:
        """Make the buffer hold ``size`` more bytes after the records (a new buffer: views on the old stay valid)."""
        need = self._end + size
        if need > len(self._buf):
            new = _acquire(max(need, 2 * len(self._buf)))
            new[: self._end] = memoryview(self._buf)[: self._end]
            _release(self._buf)
            self._buf = new

    def _append(self, record: bytes) -> None:
        self._room(len(record))
        self._buf[self._end : self._end + len(record)] = record
        self._end += len(record)

    def add_schema(self, schema_id: int, name: str, encoding: str, data: bytes) -> None:
        """A Schema record, into the chunk in progress and the summary (as the library writer)."""
        rec = _record(OP_SCHEMA, struct.pack("<H", schema_id) + _string(name) + _string(encoding)
                      + _U32.pack(len(data)) + data)
        self._schemas.append(rec)
        self._append(rec)

    def add_channel(self, channel_id: int, schema_id: int, topic: str, message_encoding: str,
                    metadata: Mapping[str, str]) -> None:
        """A Channel record, into the chunk in progress and the summary."""
        rec = _record(OP_CHANNEL, struct.pack("<HH", channel_id, schema_id) + _string(topic)
                      + _string(message_encoding) + _string_map(metadata))
        self._channels.append(rec)
        self._append(rec)

    def _count(self, channel_id: int, log_time: int, offset: int) -> None:
        ch = self._chunk
        if ch.messages == 0:
            ch.t0 = ch.t1 = log_time
        elif log_time < ch.t0:
            ch.t0 = log_time
        elif log_time > ch.t1:
            ch.t1 = log_time
        ch.messages += 1
        entries = ch.index.get(channel_id)
        if entries is None:
            entries = ch.index[channel_id] = []
        entries += (log_time, offset - ch.start)
        if self.message_count == 0:
            self._t0 = self._t1 = log_time
        elif log_time < self._t0:
            self._t0 = log_time
        elif log_time > self._t1:
            self._t1 = log_time
        self.message_count += 1
        self._counts[channel_id] = self._counts.get(channel_id, 0) + 1

    def add_message(self, channel_id: int, log_time: int, publish_time: int, sequence: int,
                    data: bytes | bytearray | memoryview) -> None:
        """A Message record into the chunk in progress; the chunk is written once it exceeds ``chunk_size``."""
        n = len(data)
        self._room(31 + n)
        at = self._end
        MESSAGE_HEAD.pack_into(self._buf, at, OP_MESSAGE, 22 + n, channel_id, sequence, log_time, publish_time)
        self._buf[at + 31 : at + 31 + n] = data
        self._end = at + 31 + n
        self._count(channel_id, log_time, at)
        if self._end - self._chunk.start > self.chunk_size:
            self._out(self._finish_chunk(self._end))

    def reserve(self, entries: Sequence[tuple[int, int, Any]]) -> tuple[bytearray, list[int], list]:
        """Room for messages ``(channel id, log time [ns], data bytes or a size [bytes])``, in this order.

        Returns ``(buffer, data offsets, chunks)``: the caller writes the data of each entry given by its size at
        its offset in ``buffer`` (entries given as bytes are copied in here), then passes ``chunks`` to
        :meth:`commit` -- nothing else may be written in between. Chunk boundaries fall as in
        :meth:`add_message`; the records of consecutive messages are consecutive in ``buffer``.
        """
        sizes = [d if isinstance(d, int) else len(d) for _, _, d in entries]
        self._room(sum(sizes) + 31 * len(sizes))
        buf = self._buf
        offsets = []
        done: list[tuple[_Chunk, int]] = []
        at = self._end
        pack = MESSAGE_HEAD.pack_into
        for (channel_id, log_time, data), n in zip(entries, sizes, strict=True):
            pack(buf, at, OP_MESSAGE, 22 + n, channel_id, 0, log_time, log_time)
            if not isinstance(data, int):
                buf[at + 31 : at + 31 + n] = data
            offsets.append(at + 31)
            self._count(channel_id, log_time, at)
            at += 31 + n
            if at - self._chunk.start > self.chunk_size:
                done.append((self._chunk, at))
                self._chunk = _Chunk(at)
        self._end = at
        return buf, offsets, done

    def commit(self, chunks: list) -> None:
        """Compress and write the chunks :meth:`reserve` finished (one write); move the open chunk to the front."""
        parts: list = []
        for chunk, end in chunks:
            parts += self._chunk_parts(chunk, end, self.pos + sum(len(p) for p in parts))
        self._chunks += len(chunks)
        if parts:
            self._out(parts)
        start = self._chunk.start
        if start:
            n = self._end - start
            self._buf[:n] = self._buf[start : self._end]
            self._chunk.start, self._end = 0, n

    def _finish_chunk(self, end: int) -> list:
        """The parts of the chunk in progress (ending at ``end``), and a new empty chunk."""
        parts = self._chunk_parts(self._chunk, end, self.pos)
        self._chunks += 1
        self._chunk = _Chunk(0)
        self._end = 0
        return parts

    def _chunk_parts(self, chunk: _Chunk, end: int, file_pos: int) -> list:
        """Chunk record and message indexes of ``chunk`` (records ``[chunk.start, end)``) written at ``file_pos``."""
        view = memoryview(self._buf)[chunk.start : end]
        size = end - chunk.start
        crc = crc32(view)
        if self.compression == "zstd":
            data: Any = _zstd(self.zstd_level).compress(view)
        elif self.compression == "lz4":
            import lz4.frame

            data = lz4.frame.compress(view)
        else:
            data = view  # written before the buffer is reused
        comp = _string(self.compression)
        body_len = 28 + len(comp) + 8 + len(data)
        head = (_REC.pack(OP_CHUNK, body_len) + struct.pack("<QQQI", chunk.t0, chunk.t1, size, crc) + comp
                + _U64.pack(len(data)))
        chunk_len = 9 + body_len
        index_pos = file_pos + chunk_len
        offsets = []
        indexes = []
        for channel_id, entries in chunk.index.items():
            offsets.append(struct.pack("<HQ", channel_id, index_pos))
            rec = struct.pack(f"<BQHI{len(entries)}Q", OP_MESSAGE_INDEX, 6 + 8 * len(entries), channel_id,
                              8 * len(entries), *entries)
            indexes.append(rec)
            index_pos += len(rec)
        index_bytes = b"".join(indexes)
        offs = b"".join(offsets)
        self._chunk_index.append(_record(
            OP_CHUNK_INDEX, struct.pack("<QQQQ", chunk.t0, chunk.t1, file_pos, chunk_len) + _U32.pack(len(offs))
            + offs + _U64.pack(len(index_bytes)) + comp + struct.pack("<QQ", len(data), size)))
        return [head, data, index_bytes]

    def flush(self) -> None:
        """Write the chunk in progress if it holds a message (as the library writer's ``flush``)."""
        if self._chunk.messages:
            self._out(self._finish_chunk(self._end))

    # ------------------------------------------------------------------ metadata, end
    def metadata_record(self, name: str, data: Mapping[str, str], at: int | None = None) -> bytes:
        """A Metadata record, indexed as written at file offset ``at`` (default: the current end; write it next)."""
        rec = _record(OP_METADATA, _string(name) + _string_map(data))
        pos = self.pos if at is None else at
        self._metadata_index.append(_record(OP_METADATA_INDEX, struct.pack("<QQ", pos, len(rec)) + _string(name)))
        self._metadata += 1
        return rec

    def add_metadata(self, name: str, data: Mapping[str, str], extra: Sequence[bytes] = ()) -> None:
        """Finish the chunk in progress (if it holds messages), then write a Metadata record (then ``extra``)."""
        parts = self._finish_chunk(self._end) if self._chunk.messages else []
        rec = self.metadata_record(name, data, self.pos + sum(len(p) for p in parts))
        self._out([*parts, rec, *extra])

    def finish(self, *records: bytes) -> None:
        """Finish the chunk in progress, write ``records`` (e.g. metadata), Data End, the summary and the footer."""
        parts = self._finish_chunk(self._end) if self._chunk.messages else []
        self._out([*parts, *records])
        data_end = _record(OP_DATA_END, _U32.pack(self._data_crc))
        summary_start = self.pos + len(data_end)
        stats = _record(OP_STATISTICS, struct.pack(
            "<QHIIIIQQ", self.message_count, len(self._schemas), len(self._channels), 0, self._metadata,
            self._chunks, self._t0, self._t1) + _U32.pack(10 * len(self._counts))
            + b"".join(struct.pack("<HQ", k, v) for k, v in self._counts.items()))
        groups = [(OP_SCHEMA, self._schemas), (OP_CHANNEL, self._channels), (OP_STATISTICS, [stats]),
                  (OP_CHUNK_INDEX, self._chunk_index), (OP_ATTACHMENT_INDEX, []),
                  (OP_METADATA_INDEX, self._metadata_index)]
        summary: list[bytes] = []
        offsets: list[bytes] = []
        at = summary_start
        for opcode, recs in groups:
            length = sum(len(r) for r in recs)
            offsets.append(_record(OP_SUMMARY_OFFSET, struct.pack("<BQQ", opcode, at, length)))
            summary += recs
            at += length
        summary += offsets
        footer_head = _REC.pack(OP_FOOTER, 20) + struct.pack("<QQ", summary_start, at)
        crc = 0
        for p in summary:
            crc = crc32(p, crc)
        crc = crc32(footer_head, crc)
        self._write([data_end, *summary, footer_head, _U32.pack(crc), MAGIC])
        self.pos = at + len(footer_head) + 4 + len(MAGIC)
        self.release()

    def release(self) -> None:
        """Give the chunk buffer back to the pool (after :meth:`finish`, or when the file is abandoned)."""
        if self._buf is not None:
            _release(self._buf)
            self._buf = None  # type: ignore[assignment]


def writev_all(fd: int) -> Callable[[list], None]:
    """``write(parts)`` for :class:`McapFile`: ``os.writev`` until every byte of ``parts`` is written."""

    def write(parts: list) -> None:
        views = [memoryview(p) for p in parts if len(p)]
        while views:
            n = os.writev(fd, views[:1024])
            while views and n >= len(views[0]):
                n -= len(views[0])
                views.pop(0)
            if n:
                views[0] = views[0][n:]

    return write
