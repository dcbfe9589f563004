"""Read rosbag2 MCAP bags (ours, ``ros2 bag record -s mcap`` on Jazzy, any valid MCAP) into numpy arrays.

Usage::

    from rig_sim.bag.reader import open_bag        # (analysis.reader re-exports it)
    with open_bag("runs/step_01") as bag:          # bag directory or a single .mcap file
        print(bag.topics)                           # name -> TopicInfo(type, count, qos, ...)
        s = bag.read("/suspension/sensors")         # Stream: s.t [s], s.log_time [ns], s.fields
        seat = s.fields["acc_seat"]                 # per-sample array [m/s^2]
        st = bag.read("/suspension/state")["fl.theta"]
        spec = bag.test_description()               # latest /rig/test message as a dict (or None)
        params = bag.metadata["rig_sim.test"]       # MCAP metadata records

Block messages (a type with ``header``, ``sample_period`` (float64), ``count`` (uint32), e.g.
ActuatorState, SensorFrame, SuspensionState) are expanded to one row per sample: sample ``k`` of a
block has time ``header.stamp + k * sample_period`` and index ``first_index + k``; every per-sample
array becomes a field, nested names joined by dots (``fl.displacement``, ``fl.theta``); per-block
scalars of nested messages (``fl.geometry_model``) are repeated per sample. A sample index seen twice
in one stream (a duplicated chunk, a publisher that restarted and republished) is kept once -- the first
-- with a :class:`BagWarning` giving how many and their range. Other types give one row per message
(time: ``header.stamp`` if there is one, else the log time) with their fields flattened the same way.

How a file is read: the ``mcap`` library's :class:`~mcap.stream_reader.StreamReader` walks every record
once at open (truncation shows as its ``EndOfFile``); chunks are decompressed and CRC-checked there and
their records (schemas, channels, messages -- padding and unknown records skipped) are parsed with a
second ``StreamReader`` over the chunk bytes. So every valid layout reads the same: schemas and channels
inside chunks, in the data section or only in the summary, repeated or not; with or without message
indexes, chunk indexes, statistics, summary offsets, attachments, metadata, padded records. Nothing is
taken from the indexes (they are optional and, when wrong, would silently hide data); where the file
breaks a MUST of the MCAP spec (a message before its channel, summary without the channels its chunk
indexes or statistics need, conflicting records with one id, ...) a :class:`BagWarning` quotes the rule
and the data is still read. Decompressed chunks are kept (up to ``cache_bytes``) for the reads that follow.

Tolerated, each with a :class:`BagWarning` naming the file: a missing or corrupt ``metadata.yaml``; a file
never closed (no summary/footer) or truncated (the tail -- an unfinished chunk or record -- is skipped:
the warning gives the unreadable bytes; ``strict=True`` raises instead); a chunk that is an exact copy of
an earlier one (skipped); schemas without a usable definition (encoding ``unknown``/empty, as rosbag2
writes them for types it has no definition of: listed, skipped by the defaults of ``read_many`` /
``read_messages``, an error only when asked for). A 0-byte ``ros2msg`` schema is a type without fields
(rosbag2 writes ``std_msgs/msg/Empty`` so): it decodes to ``{}``. Real corruption raises
:class:`BagError` naming the file: bad magic, no header, and a complete chunk that fails its CRC or
does not decompress (or whose records are malformed) while readable data follows it.
"""

from __future__ import annotations

import hashlib
import mmap
import os
import re
import threading
import warnings
from collections import defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import reduce
from operator import attrgetter
from pathlib import Path
from typing import Any, NamedTuple

import lz4.frame
import numpy as np
import yaml
import zstandard
from mcap.data_stream import ReadDataStream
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
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

from rig_sim.bag.blockcodec import BlockCodecError
from rig_sim.bag.checksum import crc32
from rig_sim.bag.serde import Codec, SerdeError, fields_of
from rig_sim.bag.typesys import is_block_type

SEPARATOR = "=" * 80 + "\n"
#: decompressed chunks kept per bag for the reads after the open scan [bytes]
CACHE_BYTES = 256 << 20

_MUST_CHANNEL = "the MCAP spec: a Channel record MUST occur in the file before any message on it"
_MUST_SCHEMA = "the MCAP spec: a Schema record MUST occur in the file before any Channel referring to it"
_MUST_SAME = "the MCAP spec: two {kind} records sharing an id MUST be identical"
_MUST_INDEXED = ("the MCAP spec: a Schema and Channel record MUST exist in the summary section for all messages "
                 "in chunks that are indexed by Chunk Index records")
_MUST_STATS = ("the MCAP spec: with a Statistics record with non-empty channel_message_counts the summary MUST "
               "contain a copy of all Channel records")
_MUST_DATA_END = "the MCAP spec: the last record in the data section MUST be the Data End record"
_MUST_ATTACH = "the MCAP spec: Attachment records MUST NOT appear within a chunk"


class BagError(RuntimeError):
    """A bag cannot be read (corrupt, not MCAP, no such topic, undecodable type); names the file/topic."""


class BagWarning(UserWarning):
    """Something in a bag was skipped or repaired while reading (truncated tail, bad metadata.yaml...)."""


def _warn(msg: str) -> None:
    warnings.warn(BagWarning(msg), stacklevel=4)


# --------------------------------------------------------------------------- public data
@dataclass
class TopicInfo:
    """A topic in a bag."""

    name: str
    type: str
    count: int
    schema_encoding: str
    qos: str = ""  # offered_qos_profiles as stored in the channel metadata (YAML text)
    type_hash: str = ""
    channel_ids: list[int] = field(default_factory=list)


@dataclass
class Stream:
    """A topic as arrays, one row per sample (block types) or per message (other types).

    Attributes:
        topic: topic name.
        type: message type.
        t: sample time [s] (header stamp based; log time for types without a header), float64.
        t_ns: the same [ns], int64.
        log_time: receive time of the message holding the sample [ns], int64.
        index: sample index (``first_index + k``) for block types; message number otherwise.
        fields: per-sample arrays by dotted field name.
        blocks: number of messages read.
    """

    topic: str
    type: str
    t: np.ndarray
    t_ns: np.ndarray
    log_time: np.ndarray
    index: np.ndarray
    fields: dict[str, np.ndarray]
    blocks: int

    def __getitem__(self, name: str) -> np.ndarray:
        return self.fields[name]

    def __len__(self) -> int:
        return len(self.t)


class Record(NamedTuple):
    """One decoded message: times [ns] and the message as a dict (nested dicts, numpy arrays)."""

    topic: str
    log_time: int
    publish_time: int
    msg: dict


# --------------------------------------------------------------------------- MCAP walk
class _Exact:
    """A read-only file over a buffer whose ``read(n)`` returns exactly n bytes or raises ``EndOfFile``.

    (A plain file returns a short read at the end, which the mcap records would take as data.)
    """

    def __init__(self, buf: Any, pos: int = 0, end: int | None = None, views: bool = False) -> None:
        self.buf = buf
        self.pos = pos
        self.end = len(buf) if end is None else end
        #: reads of >= 256 bytes are read-only memoryviews on ``buf`` (no copy; for the decompressed chunks, whose
        #: message data is then a view on the chunk; mcap's record parsing takes them as it takes bytes)
        self.view = memoryview(buf).toreadonly() if views else None

    def read(self, n: int = -1) -> bytes:
        if n < 0:
            n = self.end - self.pos
        stop = self.pos + n
        if stop > self.end:
            self.pos = self.end
            raise EndOfFile()
        out = self.view[self.pos : stop] if self.view is not None and n >= 256 else bytes(self.buf[self.pos : stop])
        self.pos = stop
        return out  # type: ignore[return-value]


@dataclass
class _Segment:
    """Messages in file order: one chunk (``record`` = its offset range) or one loose message."""

    start: int
    end: int
    chunk: bool
    messages: list[Message] | None = None  # parsed messages (cached) or None: parse again from the file
    counts: dict[int, int] = field(default_factory=dict)


@dataclass
class _File:
    path: Path
    buf: Any
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    segments: list[_Segment] = field(default_factory=list)
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    attachments: list[str] = field(default_factory=list)
    statistics: Statistics | None = None
    complete: bool = False
    unreadable: int = 0
    unreadable_at: int = 0


_LOCAL = threading.local()


def _decompress(path: Path, chunk: Chunk, offset: int) -> bytes:
    """Uncompressed records of ``chunk`` (CRC checked); BagError if they are not what the chunk says.

    (``mcap.stream_reader.get_chunk_data_stream`` does the same through a BytesIO copy of every chunk.)
    """
    try:
        if chunk.compression == "zstd":
            dec = getattr(_LOCAL, "zstd", None)
            if dec is None:  # one decompression context per thread (a new one per chunk costs ~10 %)
                dec = _LOCAL.zstd = zstandard.ZstdDecompressor()
            data = dec.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == "lz4":
            data = lz4.frame.decompress(chunk.data)
        elif chunk.compression == "":
            data = chunk.data
        else:
            raise BagError(f"{path}: the chunk at offset {offset} has an unsupported compression "
                           f"{chunk.compression!r} (allowed: zstd, lz4, none)")
    except BagError:
        raise
    except Exception as exc:  # zstd / lz4 errors
        raise BagError(f"{path}: the chunk at offset {offset} does not decompress ({chunk.compression}): "
                       f"{exc}") from exc
    if len(data) != chunk.uncompressed_size:
        raise BagError(f"{path}: the chunk at offset {offset} holds {len(data)} bytes, its record says "
                       f"{chunk.uncompressed_size}")
    if chunk.uncompressed_crc and crc32(data) != chunk.uncompressed_crc:
        raise BagError(f"{path}: the chunk at offset {offset} fails its CRC")
    return data


def _chunk_records(path: Path, data: bytes, offset: int) -> list:
    """Records inside a decompressed chunk (schemas, channels, messages; padding and unknown records skipped)."""
    src = _Exact(data, views=True)
    out = []
    end = 0
    try:
        for rec in StreamReader(src, skip_magic=True, emit_chunks=True, record_size_limit=None).records:
            out.append(rec)
            end = src.pos
    except EndOfFile:
        if end != len(data):
            raise BagError(f"{path}: the chunk at offset {offset} has a malformed record at byte {end} of "
                           f"{len(data)}") from None
    except Exception as exc:
        raise BagError(f"{path}: the chunk at offset {offset} has a malformed record: {exc}") from exc
    return out


class _Scanner:
    """One pass over the records of one file (see the module doc)."""

    def __init__(self, f: _File, cache_left: int) -> None:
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
            _warn(f"{self.f.path}: schema id {s.id} is {old.name!r} and {s.name!r}; "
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
            _warn(f"{self.f.path}: channel id {c.id} is {old.topic!r} and {c.topic!r}; "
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
            _warn(f"{path}: the chunk at offset {start} is an exact copy of the chunk at offset "
                  f"{self.seen_chunks[key]}: skipped (its messages would be read twice)")
            return
        self.seen_chunks[key] = start
        try:
            data = _decompress(path, chunk, start)
            records = _chunk_records(path, data, start)
        except BagError as exc:
            self.pending = exc
            return
        seg = _Segment(start, end, True)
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
                _warn(f"{path}: an attachment inside the chunk at offset {start}: {_MUST_ATTACH}; ignored")
        self.chunk_channels.update(seg.counts)
        if len(data) <= self.cache_left:
            seg.messages = messages
            self.cache_left -= len(data)
        self.f.segments.append(seg)

    def run(self) -> None:
        f = self.f
        src = _Exact(f.buf)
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
                    seg = _Segment(start, last_end, False, [rec])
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
                        _warn(f"{f.path}: the data section fails its CRC (Data End record): the file was changed "
                              "after it was written; what is read may differ from what was recorded")
                elif isinstance(rec, Statistics):
                    f.statistics = rec
                    self.in_summary = True
        except InvalidMagic as exc:
            if last_end == 0:
                raise BagError(f"{f.path}: not an MCAP file ({exc})") from None
            f.complete = True
            _warn(f"{f.path}: the footer is not followed by the MCAP magic (the spec: a file MUST end with it)")
        except EndOfFile:
            f.unreadable = len(f.buf) - (last_end or 0)
            f.unreadable_at = last_end
        except BagError:
            raise
        except (McapError, ValueError, UnicodeDecodeError, KeyError, OverflowError, MemoryError) as exc:
            # a record that does not parse: the tail from here is unreadable (like a truncation, but said so)
            f.unreadable = len(f.buf) - last_end
            f.unreadable_at = last_end
            _warn(f"{f.path}: malformed MCAP record at offset {last_end} ({type(exc).__name__}: {exc}); "
                  f"the {f.unreadable} bytes from there are not read")
        if len(f.buf) < 8:
            raise BagError(f"{f.path}: not an MCAP file ({len(f.buf)} bytes)")
        if f.header is None:
            raise BagError(f"{f.path}: no MCAP header record")
        if self.pending is not None:
            if f.complete:
                raise self.pending
            _warn(f"{self.pending}; it is the last record of an unfinished file: skipped")
        self._check_rules()

    def _check_rules(self) -> None:
        f = self.f
        late = {c: n for c, n in self.late_channels.items() if c in f.channels}
        if late:
            _warn(f"{f.path}: messages on channels {sorted(late)} come before their Channel record "
                  f"({_MUST_CHANNEL}); read with the record found later")
        unknown = {c: n for c, n in self.late_channels.items() if c not in f.channels}
        if unknown:
            _warn(f"{f.path}: {sum(unknown.values())} messages on channel ids {sorted(unknown)} that have no Channel "
                  f"record anywhere ({_MUST_CHANNEL}): skipped")
        late_s = {s for s in self.late_schemas if s in f.schemas}
        if late_s:
            _warn(f"{f.path}: channels refer to schemas {sorted(late_s)} before their Schema record ({_MUST_SCHEMA})")
        if not f.complete:
            return
        if self.chunk_indexes and self.chunk_channels:
            missing = sorted(c for c in self.chunk_channels - self.summary_channels if c in f.channels)
            used = {f.channels[c].schema_id for c in self.chunk_channels if c in f.channels}
            missing_s = sorted(s for s in used - self.summary_schemas if s)
            if missing or missing_s:
                _warn(f"{f.path}: channels {missing} / schemas {missing_s} are not in the summary ({_MUST_INDEXED}); "
                      "read from the chunks")
        stats = f.statistics
        if stats is not None and stats.channel_message_counts:
            missing = sorted(set(stats.channel_message_counts) - self.summary_channels)
            if missing:
                _warn(f"{f.path}: channels {missing} are counted in the statistics but not in the summary "
                      f"({_MUST_STATS}); read from the data")
            read = defaultdict(int)
            for seg in f.segments:
                for c, n in seg.counts.items():
                    read[c] += n
            wrong = {c: (n, read.get(c, 0)) for c, n in stats.channel_message_counts.items() if read.get(c, 0) != n}
            if wrong:
                _warn(f"{f.path}: the Statistics record's message counts differ from the messages in the file "
                      f"(channel: (statistics, read)) {wrong}")
        if not self.data_end:
            _warn(f"{f.path}: no Data End record ({_MUST_DATA_END})")


# --------------------------------------------------------------------------- types
#: (type name, encoding, definition) -> decoder without error, shared by every bag read in this process
_DECODER_CACHE: dict[tuple[str, str, bytes], _Decoder] = {}


class _Decoder:
    """Decoding of one schema with rosbags' serde (a private typestore per schema definition)."""

    def __init__(self, schema: Schema | None, path: Path) -> None:
        self.name = schema.name if schema is not None else ""
        self.error = ""
        self.block = False
        self.codec: Codec | None = None
        if schema is None:
            self.error = "the channel has no schema"
            return
        text = bytes(schema.data).decode(errors="replace")
        if schema.encoding not in ("ros2msg", "ros2idl") or (schema.encoding == "ros2idl" and not text.strip()):
            self.error = f"schema encoding {schema.encoding!r} with {len(schema.data)} bytes: no usable definition"
            return
        try:
            store = get_typestore(Stores.EMPTY)
            if schema.encoding == "ros2msg":  # a 0-byte definition is a type without fields (std_msgs/Empty)
                types = get_types_from_msg(text, schema.name)
            else:
                types = {}
                parts = text.split(SEPARATOR)[1:] if text.startswith(SEPARATOR + "IDL: ") else [text]
                for part in parts:
                    types.update(get_types_from_idl(part.split("\n", 1)[1] if part.startswith("IDL: ") else part))
            store.register(types)
            if schema.name not in store.fielddefs:
                raise KeyError(f"{schema.name} is not defined by its schema")
        except Exception as exc:
            self.error = f"definition of {schema.name} in {path} does not parse: {type(exc).__name__}: {exc}"
            return
        self.codec = Codec(store)
        self.block = is_block_type(store.fielddefs, schema.name)
        self.fast = self.codec.block_codec(schema.name) if self.block else None
        if self.fast is not None:
            leaves = self.fast.leaves
            where = {name: i for i, name in enumerate(leaves)}
            head = ("header.stamp.sec", "header.stamp.nanosec", "first_index", "sample_period", "count")
            if all(h in where for h in head):
                self.head_index = tuple(where[h] for h in head)
                #: per-sample leaves (index in decode_flat's list, dotted name, is an array), as block_plan()
                self.flat_plan = [(where[name], name, name in self.fast.array_leaves)
                                  for name, _, _ in self.block_plan()]
            else:
                self.fast = None

    def block_plan(self) -> list[tuple[str, Any, bool]]:
        """Per-sample leaves of a block type: (dotted name, attribute getter, is an array), from its layout.

        Strings and sequences of messages inside a block are not per-sample data and are left out (as the dict
        path of :class:`_StreamBuilder` does); per-block scalars (``fl.geometry_model``) are repeated per sample.
        """
        plan = getattr(self, "_plan", None)
        if plan is None:
            assert self.codec is not None
            store = self.codec.store

            def leaves(msgtype: str, prefix: str) -> list[tuple[str, Any, bool]]:
                out: list[tuple[str, Any, bool]] = []
                for name, kind, detail in fields_of(store, msgtype):
                    if not prefix and name in _StreamBuilder._SKIP:
                        continue
                    if kind == "message":
                        out += leaves(detail, prefix + name + ".")
                    elif kind in ("array", "scalar"):
                        out.append((prefix + name, attrgetter(prefix + name), kind == "array"))
                return out

            plan = self._plan = leaves(self.name, "")
        return plan

    def decode_object(self, data: bytes) -> Any:
        """rosbags' message object of ``data`` (no dict: the fast path of block streams)."""
        if self.codec is None:
            raise BagError(f"cannot decode {self.name}: {self.error}")
        try:
            return self.codec.store.deserialize_cdr(data, self.name)
        except Exception as exc:
            raise SerdeError(f"{self.name}: {len(data)} bytes do not decode: {type(exc).__name__}: {exc}") from exc

    def __call__(self, data: bytes | memoryview) -> dict:
        if self.codec is None:
            raise BagError(f"cannot decode {self.name}: {self.error}")
        return self.codec.decode(self.name, data)


def _decoder_for(schema: Schema | None, path: Path) -> _Decoder:
    if schema is None:
        return _Decoder(None, path)
    key = (schema.name, schema.encoding, bytes(schema.data))
    dec = _DECODER_CACHE.get(key)
    if dec is None:
        dec = _Decoder(schema, path)
        if not dec.error:  # parsing a definition is slow: reuse it for every bag with the same schema
            _DECODER_CACHE[key] = dec
    return dec


# --------------------------------------------------------------------------- the bag
_SPLIT_RE = re.compile(r"_(\d+)\.mcap$")


class Bag:
    """An opened bag (see the module doc). Use :func:`open_bag`."""

    def __init__(self, path: str | os.PathLike, strict: bool = False, cache_bytes: int = CACHE_BYTES) -> None:
        self.path = Path(path)
        self.strict = strict
        self._info_node: yaml.Node | None = None  # metadata.yaml's rosbag2_bagfile_information, composed
        self._info: dict | None = None
        self._handles: list[Any] = []
        self._files: list[_File] = []
        try:
            cache_left = cache_bytes
            for p in self._locate():
                f = self._open_file(p, cache_left)
                cache_left -= sum(len(m.data) for s in f.segments if s.chunk and s.messages for m in s.messages)
        except BaseException:
            self.close()
            raise
        self._decoders: dict[int, _Decoder] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        for f in self._files:
            for name, data in f.metadata:
                self.metadata.setdefault(name, {}).update(data)
        self.topics: dict[str, TopicInfo] = self._topics()

    @property
    def info(self) -> dict | None:
        """metadata.yaml's ``rosbag2_bagfile_information`` map (None: no usable metadata.yaml)."""
        if self._info is None and self._info_node is not None:
            self._info = yaml.constructor.SafeConstructor().construct_document(self._info_node)
        return self._info

    # ---------------------------------------------------------------- opening
    def _locate(self) -> list[Path]:
        if not self.path.exists():
            raise BagError(f"{self.path}: no such bag")
        if self.path.is_file():
            return [self.path]
        meta = self.path / "metadata.yaml"
        found = sorted(self.path.glob("*.mcap"), key=_split_index)
        if meta.exists():
            try:
                # composed only (libyaml, C); the two keys needed here are read from the nodes and the whole map
                # is constructed when ``info`` is asked for (construction is half of a full load's ~1 ms)
                doc = yaml.compose(meta.read_text(encoding="utf-8"), Loader=_YAML_LOADER)
                node = _yaml_key(doc, "rosbag2_bagfile_information")
                storage = _yaml_key(node, "storage_identifier", "mcap")
                if storage != "mcap":
                    raise BagError(f"{meta}: storage_identifier {storage!r}: only MCAP bags are supported")
                files = _yaml_key(node, "relative_file_paths")
                if not isinstance(files, yaml.SequenceNode):
                    raise TypeError("relative_file_paths is not a list")
                listed = [self.path / Path(_yaml_scalar(p)).name for p in files.value]
                self._info_node = node
                missing = [p for p in listed if not p.exists()]
                if missing:
                    _warn(f"{meta}: listed files missing: {[m.name for m in missing]}")
                listed = [p for p in listed if p.exists()]
                extra = [p for p in found if p not in listed]
                if extra:
                    _warn(f"{meta}: files not listed, read too: {[e.name for e in extra]}")
                found = sorted(set(listed) | set(found), key=_split_index)
            except BagError:
                raise
            except Exception as exc:
                self._info_node = None
                _warn(f"{meta}: unreadable ({type(exc).__name__}: {exc}); using the .mcap files found")
        else:
            _warn(f"{self.path}: no metadata.yaml; using the .mcap files found")
        if not found:
            raise BagError(f"{self.path}: no .mcap file in the bag directory")
        return found

    def _open_file(self, path: Path, cache_left: int) -> _File:
        fh = open(path, "rb")
        self._handles.append(fh)
        size = os.fstat(fh.fileno()).st_size
        buf: Any = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) if size else b""
        self._handles.append(buf)
        f = _File(path, buf)
        _Scanner(f, max(cache_left, 0)).run()
        if f.unreadable:
            n_chunks = sum(s.chunk for s in f.segments)
            msg = (f"{path}: truncated MCAP file (recording not closed?): {f.unreadable} bytes from offset "
                   f"{f.unreadable_at} are unreadable (an unfinished record); read {n_chunks} complete chunks")
            if self.strict:
                raise BagError(msg)
            _warn(msg)
        elif not f.complete:
            _warn(f"{path}: MCAP file has no footer (recording not closed?); all {len(f.segments)} records read")
        self._files.append(f)
        return f

    def _topics(self) -> dict[str, TopicInfo]:
        topics: dict[str, TopicInfo] = {}
        for fi, f in enumerate(self._files):
            counts: dict[int, int] = defaultdict(int)
            for seg in f.segments:
                for cid, n in seg.counts.items():
                    counts[cid] += n
            for cid, ch in sorted(f.channels.items()):
                schema = f.schemas.get(ch.schema_id)
                typ = schema.name if schema else ""
                info = topics.get(ch.topic)
                if info is None:
                    info = topics[ch.topic] = TopicInfo(
                        ch.topic, typ, 0, schema.encoding if schema else "",
                        ch.metadata.get("offered_qos_profiles", ""), ch.metadata.get("topic_type_hash", ""),
                    )
                elif info.type != typ:
                    _warn(f"{f.path}: topic {ch.topic} has types {info.type} and {typ}; using {info.type}")
                    continue
                info.count += counts.get(cid, 0)
                info.channel_ids.append(fi * 65536 + cid)
        return topics

    # ---------------------------------------------------------------- selection
    def select(self, names: Iterable[str] | str | None = None, types: Iterable[str] | str | None = None) -> list[str]:
        """Topic names matching any of ``names`` (exact) and any of ``types`` (``pkg/msg/T`` or ``pkg/T``)."""
        names = [names] if isinstance(names, str) else names
        types = [types] if isinstance(types, str) else types
        wanted_types = None if types is None else {_full(t) for t in types}
        out = []
        for name, info in self.topics.items():
            if names is not None and name not in names:
                continue
            if wanted_types is not None and info.type not in wanted_types:
                continue
            out.append(name)
        return out

    def _decoder(self, key: int) -> _Decoder:
        dec = self._decoders.get(key)
        if dec is None:
            fi, cid = divmod(key, 65536)
            f = self._files[fi]
            dec = self._decoders[key] = _decoder_for(f.schemas.get(f.channels[cid].schema_id), f.path)
        return dec

    # ---------------------------------------------------------------- raw iteration
    def _segment_messages(self, f: _File, seg: _Segment) -> list[Message]:
        if seg.messages is not None:
            return seg.messages
        src = _Exact(f.buf, seg.start + 9, seg.end)  # opcode (1) + length (8)
        chunk = Chunk.read(ReadDataStream(src))
        return [r for r in _chunk_records(f.path, _decompress(f.path, chunk, seg.start), seg.start)
                if isinstance(r, Message)]

    def _raw(self, topics: Iterable[str]) -> Iterator[tuple[str, int, int, bytes, int]]:
        """Yield (topic, log_time, publish_time, data, channel key) in file order for ``topics``."""
        by_key: dict[int, str] = {}
        for t in topics:
            if t not in self.topics:
                raise BagError(f"{self.path}: no topic {t!r} (topics: {sorted(self.topics)})")
            for key in self.topics[t].channel_ids:
                by_key[key] = t
        for fi, f in enumerate(self._files):
            base = fi * 65536
            wanted = {k - base for k in by_key if k // 65536 == fi}
            if not wanted:
                continue
            for seg in f.segments:
                if wanted.isdisjoint(seg.counts):
                    continue
                for m in self._segment_messages(f, seg):
                    if m.channel_id in wanted:
                        key = base + m.channel_id
                        yield by_key[key], m.log_time, m.publish_time, m.data, key

    # ---------------------------------------------------------------- public reading
    def is_block_topic(self, topic: str) -> bool:
        """True if ``topic`` carries block messages (header, sample_period, count + per-sample arrays)."""
        return any(self._decoder(k).block for k in self.topics[topic].channel_ids)

    def decodable(self, topic: str) -> bool:
        """True if ``topic``'s type can be decoded from its schema (False: no or unusable definition)."""
        return not self._undecodable(topic)

    def raw_messages(self, topics: Iterable[str]) -> Iterator[tuple[str, int, int, bytes]]:
        """Yield (topic, log_time [ns], publish_time [ns], CDR bytes) in file order, undecoded (for replay)."""
        for topic, log_time, pub_time, data, _ in self._raw(list(topics)):
            yield topic, log_time, pub_time, bytes(data)

    def read_messages(self, topics: Iterable[str] | str | None = None) -> Iterator[Record]:
        """Yield every message of ``topics`` (default: all decodable topics) decoded, in file order."""
        if topics is None:
            topics = [t for t in self.topics if not self._undecodable(t)]
        elif isinstance(topics, str):
            topics = [topics]
        topics = list(topics)
        for t in topics:
            self._check_decodable(t)
        for topic, log_time, pub_time, data, key in self._raw(topics):
            yield Record(topic, log_time, pub_time, self._decode(key, data, topic))

    def decode(self, topic: str, data: bytes) -> dict:
        """Decode one message of ``topic`` (CDR bytes from :meth:`raw_messages`) with the bag's schema."""
        self._check_decodable(topic)
        return self._decode(self.topics[topic].channel_ids[0], data, topic)

    def _decode(self, key: int, data: bytes, topic: str) -> dict:
        try:
            return self._decoder(key)(data)
        except SerdeError as exc:
            raise BagError(f"{self._files[key // 65536].path}: topic {topic}: {exc}") from exc

    def _undecodable(self, topic: str) -> str:
        errors = [self._decoder(k).error for k in self.topics[topic].channel_ids]
        return next((e for e in errors if e), "")

    def _check_decodable(self, topic: str) -> None:
        if topic not in self.topics:
            raise BagError(f"{self.path}: no topic {topic!r} (topics: {sorted(self.topics)})")
        err = self._undecodable(topic)
        if err:
            raise BagError(f"{self.path}: topic {topic} ({self.topics[topic].type}) cannot be decoded: {err}")

    def read(self, topic: str) -> Stream:
        """Read one topic as a :class:`Stream` (block types expanded per sample)."""
        return self.read_many([topic])[topic]

    def read_many(
        self, topics: Iterable[str] | None = None, types: Iterable[str] | str | None = None
    ) -> dict[str, Stream]:
        """Read several topics in one pass over the file(s); default: every decodable topic."""
        if topics is None:
            names = [t for t in self.select(None, types) if not self._undecodable(t)]
        else:
            topics = list(topics)
            names = self.select(topics, types)
            missing = set(topics) - set(self.topics)
            if missing:
                raise BagError(f"{self.path}: no topic(s) {sorted(missing)} (topics: {sorted(self.topics)})")
        for t in names:
            self._check_decodable(t)
        builders = {t: _StreamBuilder(t, self.topics[t].type, self.path) for t in names}
        for topic, log_time, _, data, key in self._raw(names):
            dec = self._decoder(key)
            if dec.fast is not None:
                try:
                    builders[topic].add_block_flat(dec.fast.decode_flat(data), log_time, dec.head_index,
                                                   dec.flat_plan)
                except BlockCodecError as exc:
                    raise BagError(f"{self._files[key // 65536].path}: topic {topic}: {exc}") from exc
            elif dec.block:
                try:
                    builders[topic].add_block_object(dec.decode_object(data), log_time, dec.block_plan())
                except SerdeError as exc:
                    raise BagError(f"{self._files[key // 65536].path}: topic {topic}: {exc}") from exc
            else:
                builders[topic].add(self._decode(key, data, topic), log_time)
        return {t: b.build() for t, b in builders.items()}

    def test_description(self, topic: str = "/rig/test") -> dict | None:
        """The latest message on the latched ``/rig/test`` topic as a dict, or None if there is none."""
        if topic not in self.topics or self.topics[topic].count == 0:
            return None
        last = None
        for rec in self.read_messages([topic]):
            last = rec.msg
        return last

    # ---------------------------------------------------------------- life
    @property
    def files(self) -> list[Path]:
        """The MCAP files of the bag."""
        return [f.path for f in self._files]

    @property
    def attachments(self) -> list[str]:
        """Names of the MCAP attachments of the bag's files (not read further)."""
        return [a for f in self._files for a in f.attachments]

    def close(self) -> None:
        """Release the files."""
        for h in reversed(self._handles):
            try:
                h.close()
            except (BufferError, AttributeError):  # arrays still view the map; the OS releases it with them
                pass
        self._handles = []

    def __enter__(self) -> Bag:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"Bag({str(self.path)!r}, topics={ {k: (v.type, v.count) for k, v in self.topics.items()} })"


def open_bag(path: str | os.PathLike, strict: bool = False) -> Bag:
    """Open a rosbag2 MCAP bag directory or a single ``.mcap`` file.

    Args:
        path: the bag directory (with or without a usable metadata.yaml) or an ``.mcap`` file.
        strict: raise :class:`BagError` instead of warning when a file is truncated.
    """
    return Bag(path, strict=strict)


_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
_MISSING = object()


def _yaml_key(node: yaml.Node, key: str, default: Any = _MISSING) -> Any:
    """The value node of ``key`` in a composed YAML mapping (a plain string for scalars); KeyError if absent."""
    if not isinstance(node, yaml.MappingNode):
        raise TypeError(f"not a mapping where {key!r} is looked for")
    for k, v in node.value:
        if isinstance(k, yaml.ScalarNode) and k.value == key:
            return _yaml_scalar(v) if isinstance(v, yaml.ScalarNode) else v
    if default is _MISSING:
        raise KeyError(key)
    return default


def _yaml_scalar(node: yaml.Node) -> str:
    if not isinstance(node, yaml.ScalarNode):
        raise TypeError("a list or map where a value is expected")
    return node.value


def _split_index(p: Path) -> tuple[int, str]:
    m = _SPLIT_RE.search(p.name)
    return (int(m.group(1)) if m else 0, p.name)


def _full(t: str) -> str:
    parts = t.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else t


# --------------------------------------------------------------------------- stream building
def _flatten(msg: dict, prefix: str, out: dict[str, Any]) -> None:
    for k, v in msg.items():
        name = prefix + k
        if isinstance(v, dict):
            _flatten(v, name + ".", out)
        else:
            out[name] = v


class _StreamBuilder:
    _SKIP = ("header", "first_index", "sample_period", "count")

    def __init__(self, topic: str, msgtype: str, path: Path) -> None:
        self.topic = topic
        self.type = msgtype
        self.path = path
        self.parts: dict[str, list] = defaultdict(list)
        self.t_ns: list = []
        self.log: list = []
        self.index: list = []
        self.n = 0
        self.blocks = 0
        self.block = False
        self.warned = False

    def add(self, msg: dict, log_time: int) -> None:
        """One message of a type that is not a block type: one row."""
        self._add_message(msg, log_time)

    def add_block_object(self, obj: Any, log_time: int, plan: list[tuple[str, Any, bool]]) -> None:
        """One block message as rosbags' object (:meth:`_Decoder.block_plan`'s leaves)."""
        stamp = obj.header.stamp
        self._append_block(int(obj.count), stamp.sec * 1_000_000_000 + stamp.nanosec, obj.sample_period,
                           int(obj.first_index), log_time, ((name, get(obj), is_array) for name, get, is_array in plan))

    def add_block_flat(self, values: list, log_time: int, head: tuple[int, ...],
                       plan: list[tuple[int, str, bool]]) -> None:
        """One block message as the numpy codec's flat leaves (same result as :meth:`add_block_object`)."""
        sec, nanosec, first_index, sample_period, n = (values[i] for i in head)
        self._append_block(n, sec * 1_000_000_000 + nanosec, sample_period, first_index, log_time,
                           ((name, values[i], is_array) for i, name, is_array in plan))

    def _append_block(self, n: int, t0_ns: int, sample_period: float, first_index: int, log_time: int,
                      leaves: Iterable[tuple[str, Any, bool]]) -> None:
        """The one rule for a block's leaves ``(dotted name, value, is an array)``: an empty array is a field not
        recorded (lean campaign bags, ``record: metrics``) and is left out; an array of another length than
        ``count`` skips the block (warned once per stream); a scalar is repeated per sample."""
        self.block = True
        arrays = {}
        for name, v, is_array in leaves:
            if is_array:
                if v.shape != (n,):
                    if v.size == 0 and n > 0:
                        continue
                    if not self.warned:
                        _warn(f"{self.path}: {self.topic}: block {self.blocks} (first_index {first_index}) "
                              f"field {name} has {v.shape[0]} samples, count is {n}: block skipped")
                        self.warned = True
                    return
                arrays[name] = v
            else:
                arrays[name] = np.full(n, v)
        k = np.arange(n, dtype=np.int64)
        self.t_ns.append(t0_ns + np.round(k * (sample_period * 1e9)).astype(np.int64))
        self.index.append(first_index + k)
        self.log.append(np.full(n, log_time, dtype=np.int64))
        for name, a in arrays.items():
            self.parts[name].append(a)
        self.n += n
        self.blocks += 1

    def _add_message(self, msg: dict, log_time: int) -> None:
        flat: dict[str, Any] = {}
        _flatten(msg, "", flat)
        hdr = msg.get("header")
        if isinstance(hdr, dict) and isinstance(hdr.get("stamp"), dict):
            t = hdr["stamp"]["sec"] * 1_000_000_000 + hdr["stamp"]["nanosec"]
        else:
            t = log_time
        self.t_ns.append(t)
        self.log.append(log_time)
        self.index.append(self.blocks)
        for name, v in flat.items():
            self.parts[name].append(v)
        self.blocks += 1
        self.n += 1

    def build(self) -> Stream:
        if self.block:
            cat = np.concatenate if self.t_ns else (lambda _: np.zeros(0, np.int64))
            t_ns = cat(self.t_ns)
            log = cat(self.log)
            index = cat(self.index)
            fields = _concatenate(self.parts)
            keep = _first_of_each(index)
            if keep is not None:
                dup = len(index) - len(keep)
                dropped = np.setdiff1d(np.arange(len(index)), keep)
                _warn(f"{self.path}: {self.topic}: {dup} duplicate samples (sample indices "
                      f"{index[dropped].min()}..{index[dropped].max()}) removed; the first of each is kept")
                t_ns, log, index = t_ns[keep], log[keep], index[keep]
                fields = {k: v[keep] for k, v in fields.items()}
        else:
            t_ns = np.asarray(self.t_ns, dtype=np.int64)
            log = np.asarray(self.log, dtype=np.int64)
            index = np.asarray(self.index, dtype=np.int64)
            fields = {k: _column(v) for k, v in self.parts.items()}
        if len(log) > 1 and np.any(np.diff(t_ns) < 0):
            order = np.argsort(t_ns, kind="stable")
            t_ns, log, index = t_ns[order], log[order], index[order]
            fields = {k: v[order] for k, v in fields.items()}
        return Stream(self.topic, self.type, t_ns / 1e9, t_ns, log, index, fields, self.blocks)


def _concatenate(parts: dict[str, list[np.ndarray]]) -> dict[str, np.ndarray]:
    """``{name: np.concatenate(arrays)}``, each field a row of one preallocated 2-D array per (dtype, length).

    One allocation instead of one per field: on a campaign bag (~60 fields of 10 000 samples) ~3x faster than
    a ``np.concatenate`` per field, whose cost is mostly fresh memory (measured, bench/bench_bag.py's read).
    """
    groups: dict[tuple[np.dtype, int], list[str]] = defaultdict(list)
    for name, arrays in parts.items():
        dtype = reduce(np.promote_types, (a.dtype for a in arrays))
        groups[(dtype, sum(len(a) for a in arrays))].append(name)
    out: dict[str, np.ndarray] = {}
    for (dtype, n), names in groups.items():
        block = np.empty((len(names), n), dtype=dtype)
        for row, name in zip(block, names, strict=True):
            np.concatenate(parts[name], out=row)
            out[name] = row
    return {name: out[name] for name in parts}


def _first_of_each(index: np.ndarray) -> np.ndarray | None:
    """Positions of the first occurrence of every sample index, in order; None if there is no duplicate."""
    if len(index) < 2 or bool(np.all(np.diff(index) > 0)):
        return None
    _, first = np.unique(index, return_index=True)
    if len(first) == len(index):
        return None
    return np.sort(first)


def _column(values: list) -> np.ndarray:
    """One column of a per-message stream: numbers -> numeric array, equal-length arrays -> 2-D."""
    if not values:
        return np.zeros(0)
    first = values[0]
    if isinstance(first, np.ndarray):
        if all(isinstance(v, np.ndarray) and v.shape == first.shape for v in values):
            return np.stack(values)
        out = np.empty(len(values), dtype=object)
        out[:] = values
        return out
    if isinstance(first, (bool, int, float, np.generic)):
        return np.asarray(values)
    out = np.empty(len(values), dtype=object)
    out[:] = values
    return out
