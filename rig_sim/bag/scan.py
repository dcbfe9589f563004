"""One pass over the records of one MCAP file: what it holds (schemas, channels, message segments, metadata,
attachments) and where it breaks a MUST of the MCAP spec.

The ``mcap`` library's :class:`~mcap.stream_reader.StreamReader` walks every record once (truncation shows as
its ``EndOfFile``); chunks are decompressed and CRC-checked (:mod:`rig_sim.bag.chunks`) and their records taken
as the data section's own. Nothing is taken from the indexes (they are optional and, when wrong, would silently
hide data); a broken rule is a :class:`BagWarning` quoting it, and the data is still read.
"""

from __future__ import annotations

import hashlib
import mmap
import os
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import EndOfFile, InvalidMagic, McapError
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    Schema,
    Statistics,
)
from mcap.stream_reader import StreamReader

from rig_sim.bag.checksum import crc32
from rig_sim.bag.chunks import ExactReader, chunk_records, decompress, reread_messages
from rig_sim.bag.errors import BagError, warn

_MUST_CHANNEL = "the MCAP spec: a Channel record MUST occur in the file before any message on it"
_MUST_SCHEMA = "the MCAP spec: a Schema record MUST occur in the file before any Channel referring to it"
_MUST_SAME = "the MCAP spec: two {kind} records sharing an id MUST be identical"
_MUST_INDEXED = ("the MCAP spec: a Schema and Channel record MUST exist in the summary section for all messages "
                 "in chunks that are indexed by Chunk Index records")
_MUST_STATS = ("the MCAP spec: with a Statistics record with non-empty channel_message_counts the summary MUST "
               "contain a copy of all Channel records")
_MUST_DATA_END = "the MCAP spec: the last record in the data section MUST be the Data End record"
_MUST_ATTACH = "the MCAP spec: Attachment records MUST NOT appear within a chunk"


@dataclass
class Segment:
    """Messages in file order: one chunk (``record`` = its offset range) or one loose message."""

    start: int
    end: int
    chunk: bool
    messages: list[Message] | None = None  # parsed messages (cached) or None: parse again from the file
    counts: dict[int, int] = field(default_factory=dict)


@dataclass
class McapFile:
    """What the scan found in one file (``buf``: its bytes, a read-only map); ``unreadable`` bytes of the tail
    from offset ``unreadable_at`` did not parse."""

    path: Path
    buf: Any
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    segments: list[Segment] = field(default_factory=list)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    attachments: list[str] = field(default_factory=list)
    statistics: Statistics | None = None
    complete: bool = False
    unreadable: int = 0
    unreadable_at: int = 0


class Scanner:
    """One pass over the records of one file (see the module doc)."""

    def __init__(self, f: McapFile, cache_left: int) -> None:
        self.f = f
        self.cache_left = cache_left
        self.pending: BagError | None = None  # a bad chunk: an error if readable data follows it
        self.seen_chunks: dict[tuple, int] = {}
        self.in_summary = False
        self.summary_channels: set[int] = set()
        self.summary_schemas: set[int] = set()
        self.chunk_indexes = 0
        self.chunk_channels: set[int] = set()
        self.late_channels: dict[int, int] = defaultdict(int)  # channel id -> messages seen before its record
        self.late_schemas: set[int] = set()
        self.data_end = False
        self.after_data_end_data = False

    def _data_follows(self) -> None:
        if self.pending is not None:
            raise self.pending

    def schema(self, s: Schema) -> None:
        if self.in_summary:
            self.summary_schemas.add(s.id)
        if s.id == 0:
            return  # "a Schema record with an id of zero is invalid and should be ignored"
        old = self.f.schemas.get(s.id)
        if old is None:
            self.f.schemas[s.id] = s
        elif (old.name, old.encoding, bytes(old.data)) != (s.name, s.encoding, bytes(s.data)):
            warn(f"{self.f.path}: schema id {s.id} is {old.name!r} and {s.name!r}; "
                  f"{_MUST_SAME.format(kind='Schema')}: the first is used")

    def channel(self, c: Channel) -> None:
        if self.in_summary:
            self.summary_channels.add(c.id)
        if c.schema_id and c.schema_id not in self.f.schemas:
            self.late_schemas.add(c.schema_id)
        old = self.f.channels.get(c.id)
        if old is None:
            self.f.channels[c.id] = c
        elif (old.topic, old.schema_id, old.message_encoding) != (c.topic, c.schema_id, c.message_encoding):
            warn(f"{self.f.path}: channel id {c.id} is {old.topic!r} and {c.topic!r}; "
                  f"{_MUST_SAME.format(kind='Channel')}: the first is used")

    def message(self, m: Message, counts: dict[int, int]) -> None:
        if m.channel_id not in self.f.channels:
            self.late_channels[m.channel_id] += 1
        counts[m.channel_id] = counts.get(m.channel_id, 0) + 1

    def chunk(self, chunk: Chunk, start: int, end: int) -> None:
        path = self.f.path
        if chunk.uncompressed_crc:  # CRC, size and times identify a chunk; without a CRC its bytes do
            key: tuple = (chunk.uncompressed_crc, chunk.uncompressed_size, chunk.message_start_time,
                          chunk.message_end_time, chunk.compression, len(chunk.data))
        else:
            key = (hashlib.blake2b(chunk.data, digest_size=16).digest(), chunk.uncompressed_size)
        if key in self.seen_chunks:
            warn(f"{path}: the chunk at offset {start} is an exact copy of the chunk at offset "
                  f"{self.seen_chunks[key]}: skipped (its messages would be read twice)")
            return
        self.seen_chunks[key] = start
        try:
            data = decompress(path, chunk, start)
            records = chunk_records(path, data, start)
        except BagError as exc:
            self.pending = exc
            return
        seg = Segment(start, end, True)
        messages = []
        for rec in records:
            if isinstance(rec, Message):
                self.message(rec, seg.counts)
                messages.append(rec)
            elif isinstance(rec, Schema):
                self.schema(rec)
            elif isinstance(rec, Channel):
                self.channel(rec)
            elif isinstance(rec, Attachment):
                warn(f"{path}: an attachment inside the chunk at offset {start}: {_MUST_ATTACH}; ignored")
        self.chunk_channels.update(seg.counts)
        if len(data) <= self.cache_left:
            seg.messages = messages
            self.cache_left -= len(data)
        self.f.segments.append(seg)

    def run(self) -> None:
        f = self.f
        src = ExactReader(f.buf)
        last_end = 0
        try:
            reader = StreamReader(src, emit_chunks=True, record_size_limit=None)
            for rec in reader.records:
                start, last_end = last_end or 8, src.pos
                if isinstance(rec, (MessageIndex, ChunkIndex)):
                    self.chunk_indexes += isinstance(rec, ChunkIndex)
                    continue
                if isinstance(rec, Footer):
                    f.complete = True
                    last_end = src.pos  # the closing magic was read too
                    break
                self._data_follows()
                if isinstance(rec, Chunk):
                    self.chunk(rec, start, last_end)
                elif isinstance(rec, Message):
                    seg = Segment(start, last_end, False, [rec])
                    self.message(rec, seg.counts)
                    f.segments.append(seg)
                elif isinstance(rec, Schema):
                    self.schema(rec)
                elif isinstance(rec, Channel):
                    self.channel(rec)
                elif isinstance(rec, Header):
                    f.header = rec
                elif isinstance(rec, Metadata):
                    f.metadata.append((rec.name, dict(rec.metadata)))
                elif isinstance(rec, Attachment):
                    f.attachments.append(rec.name)
                elif isinstance(rec, DataEnd):
                    self.in_summary = True
                    self.data_end = True
                    if rec.data_section_crc and rec.data_section_crc != crc32(memoryview(f.buf)[:start]):
                        warn(f"{f.path}: the data section fails its CRC (Data End record): the file was changed "
                              "after it was written; what is read may differ from what was recorded")
                elif isinstance(rec, Statistics):
                    f.statistics = rec
                    self.in_summary = True
        except InvalidMagic as exc:
            if last_end == 0:
                raise BagError(f"{f.path}: not an MCAP file ({exc})") from None
            f.complete = True
            warn(f"{f.path}: the footer is not followed by the MCAP magic (the spec: a file MUST end with it)")
        except EndOfFile:
            f.unreadable = len(f.buf) - (last_end or 0)
            f.unreadable_at = last_end
        except BagError:
            raise
        except (McapError, ValueError, UnicodeDecodeError, KeyError, OverflowError, MemoryError) as exc:
            # a record that does not parse: the tail from here is unreadable (like a truncation, but said so)
            f.unreadable = len(f.buf) - last_end
            f.unreadable_at = last_end
            warn(f"{f.path}: malformed MCAP record at offset {last_end} ({type(exc).__name__}: {exc}); "
                  f"the {f.unreadable} bytes from there are not read")
        if len(f.buf) < 8:
            raise BagError(f"{f.path}: not an MCAP file ({len(f.buf)} bytes)")
        if f.header is None:
            raise BagError(f"{f.path}: no MCAP header record")
        if self.pending is not None:
            if f.complete:
                raise self.pending
            warn(f"{self.pending}; it is the last record of an unfinished file: skipped")
        self._check_rules()

    def _check_rules(self) -> None:
        f = self.f
        late = {c: n for c, n in self.late_channels.items() if c in f.channels}
        if late:
            warn(f"{f.path}: messages on channels {sorted(late)} come before their Channel record "
                  f"({_MUST_CHANNEL}); read with the record found later")
        unknown = {c: n for c, n in self.late_channels.items() if c not in f.channels}
        if unknown:
            warn(f"{f.path}: {sum(unknown.values())} messages on channel ids {sorted(unknown)} that have no Channel "
                  f"record anywhere ({_MUST_CHANNEL}): skipped")
        late_s = {s for s in self.late_schemas if s in f.schemas}
        if late_s:
            warn(f"{f.path}: channels refer to schemas {sorted(late_s)} before their Schema record ({_MUST_SCHEMA})")
        if not f.complete:
            return
        if self.chunk_indexes and self.chunk_channels:
            missing = sorted(c for c in self.chunk_channels - self.summary_channels if c in f.channels)
            used = {f.channels[c].schema_id for c in self.chunk_channels if c in f.channels}
            missing_s = sorted(s for s in used - self.summary_schemas if s)
            if missing or missing_s:
                warn(f"{f.path}: channels {missing} / schemas {missing_s} are not in the summary ({_MUST_INDEXED}); "
                      "read from the chunks")
        stats = f.statistics
        if stats is not None and stats.channel_message_counts:
            missing = sorted(set(stats.channel_message_counts) - self.summary_channels)
            if missing:
                warn(f"{f.path}: channels {missing} are counted in the statistics but not in the summary "
                      f"({_MUST_STATS}); read from the data")
            read = defaultdict(int)
            for seg in f.segments:
                for c, n in seg.counts.items():
                    read[c] += n
            wrong = {c: (n, read.get(c, 0)) for c, n in stats.channel_message_counts.items() if read.get(c, 0) != n}
            if wrong:
                warn(f"{f.path}: the Statistics record's message counts differ from the messages in the file "
                      f"(channel: (statistics, read)) {wrong}")
        if not self.data_end:
            warn(f"{f.path}: no Data End record ({_MUST_DATA_END})")


def segment_messages(f: McapFile, seg: Segment) -> list[Message]:
    """The messages of ``seg`` in file order: kept by the scan, or its chunk decompressed again."""
    if seg.messages is not None:
        return seg.messages
    return reread_messages(f.path, f.buf, seg.start, seg.end)


def open_mcap(path: Path, cache_left: int, strict: bool, handles: list[Any]) -> McapFile:
    """Map ``path`` (its file and map appended to ``handles``, for the caller to close) and scan it.

    A truncated file (an unfinished record at the tail) is a :class:`BagWarning` giving the unreadable bytes,
    or with ``strict`` a :class:`BagError`; a file without footer a warning.
    """
    fh = open(path, "rb")
    handles.append(fh)
    size = os.fstat(fh.fileno()).st_size
    buf: Any = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) if size else b""
    handles.append(buf)
    f = McapFile(path, buf)
    Scanner(f, max(cache_left, 0)).run()
    if f.unreadable:
        n_chunks = sum(s.chunk for s in f.segments)
        msg = (f"{path}: truncated MCAP file (recording not closed?): {f.unreadable} bytes from offset "
               f"{f.unreadable_at} are unreadable (an unfinished record); read {n_chunks} complete chunks")
        if strict:
            raise BagError(msg)
        warn(msg)
    elif not f.complete:
        warn(f"{path}: MCAP file has no footer (recording not closed?); all {len(f.segments)} records read")
    return f
