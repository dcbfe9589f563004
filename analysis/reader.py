"""Read rosbag2 MCAP bags (ours, or ``ros2 bag record -s mcap`` on Jazzy) into numpy arrays.

Usage::

    from analysis.reader import open_bag
    with open_bag("runs/step_01") as bag:          # bag directory or a single .mcap file
        print(bag.topics)                           # name -> TopicInfo(type, count, qos, ...)
        s = bag.read("/suspension/sensors")         # Stream: s.t [s], s.log_time [ns], s.fields
        seat = s.fields["acc_seat"]                 # per-sample array [m/s^2]
        st = bag.read("/suspension/state")["fl.theta"]
        spec = bag.test_description()               # latest /rig/test message as a dict (or None)
        params = bag.metadata["rig_sim"]            # MCAP metadata record written by the recorder

Block messages (a type with ``header``, ``sample_period`` (float64), ``count`` (uint32), e.g.
ActuatorState, SensorFrame, SuspensionState) are expanded to one row per sample: sample ``k`` of a
block has time ``header.stamp + k * sample_period`` and index ``first_index + k``; every per-sample
array becomes a field, nested names joined by dots (``fl.displacement``, ``fl.theta``); per-block
scalars of nested messages (``fl.geometry_model``) are repeated per sample. Other types give one row
per message (time: ``header.stamp`` if there is one, else the log time) with their numeric and string
fields flattened the same way.

What the reader tolerates (each with a :class:`BagWarning`): a missing or corrupt ``metadata.yaml``
(the MCAP files are found by name), a file that was never closed (no summary/footer: records are read
sequentially; a truncated tail -- an unfinished chunk -- is skipped, the warning names the file and the
number of unreadable bytes), schemas it cannot use (encoding ``unknown`` or empty, as rosbag2 writes
for types it has no definition of: such topics are listed but only fail when read), zstd, lz4 or
uncompressed chunks, messages outside chunks, several files per bag. Real corruption (bad magic, a
complete chunk that does not decompress or fails its CRC, malformed records) raises :class:`BagError`
naming the file.

MCAP is parsed with the ``mcap`` library's record definitions (header, footer, schema, channel,
metadata, statistics) and opcodes; the message records inside chunks are sliced with ``struct``
directly because that is the hot loop.
"""

from __future__ import annotations

import io
import mmap
import os
import re
import struct
import warnings
import zlib
from collections import defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import yaml
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Footer, Header, Metadata, Schema

try:  # optional codecs, both in requirements.txt
    import zstandard
except ImportError:  # pragma: no cover
    zstandard = None
try:
    import lz4.frame as lz4_frame
except ImportError:  # pragma: no cover
    lz4_frame = None

from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

from rig_sim.bag.cdr import CdrCodec, CdrError
from rig_sim.bag.typesys import is_block_type

MAGIC = b"\x89MCAP0\r\n"
SEPARATOR = "=" * 80 + "\n"
_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")  # channel_id, sequence, log_time, publish_time
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQI")  # start, end, uncompressed_size, uncompressed_crc


class BagError(RuntimeError):
    """A bag cannot be read (corrupt, not MCAP, no such topic, undecodable type); names the file/topic."""


class BagWarning(UserWarning):
    """Something in a bag was skipped or repaired while reading (truncated tail, bad metadata.yaml...)."""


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


# --------------------------------------------------------------------------- MCAP scan
@dataclass
class _Chunk:
    start: int  # offset of the compressed records in the file
    length: int
    compression: str
    uncompressed_size: int
    crc: int
    counts: dict[int, int] | None = None  # channel id -> messages (from message indexes or a scan)


@dataclass
class _File:
    path: Path
    size: int = 0
    header: Header | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    chunks: list[_Chunk] = field(default_factory=list)
    loose: list[tuple[int, int]] = field(default_factory=list)  # (offset, length) of messages outside chunks
    loose_counts: dict[int, int] = field(default_factory=lambda: defaultdict(int))
    metadata: list[tuple[str, dict[str, str]]] = field(default_factory=list)
    has_summary: bool = False
    complete: bool = False
    unreadable: int = 0


def _stream(body: bytes | memoryview) -> ReadDataStream:
    return ReadDataStream(io.BytesIO(bytes(body)))


def _scan(path: Path, buf: mmap.mmap | bytes) -> _File:
    """Walk the top-level records of one MCAP file (no decompression)."""
    f = _File(path, size=len(buf))
    if len(buf) < len(MAGIC) or buf[: len(MAGIC)] != MAGIC:
        raise BagError(f"{path}: not an MCAP file (bad magic {bytes(buf[:8])!r})")
    pos = len(MAGIC)
    size = len(buf)
    last_chunk: _Chunk | None = None
    while pos < size:
        if size - pos < _REC.size:
            f.unreadable = size - pos
            break
        op, length = _REC.unpack_from(buf, pos)
        body_start = pos + _REC.size
        end = body_start + length
        if end > size or op == 0:
            if op == 0 and any(buf[pos : min(size, pos + 4096)]):
                raise BagError(f"{path}: corrupt MCAP record at offset {pos} (opcode 0)")
            f.unreadable = size - pos
            break
        body = memoryview(buf)[body_start:end]
        try:
            if op == Opcode.CHUNK:
                _, _, usize, crc = _CHUNK_HEAD.unpack_from(body, 0)
                clen = _U32.unpack_from(body, _CHUNK_HEAD.size)[0]
                off = _CHUNK_HEAD.size + 4
                compression = bytes(body[off : off + clen]).decode()
                off += clen
                rlen = _U64.unpack_from(body, off)[0]
                off += 8
                if off + rlen > length:
                    raise BagError(f"{path}: malformed chunk at offset {pos}")
                last_chunk = _Chunk(body_start + off, rlen, compression, usize, crc)
                f.chunks.append(last_chunk)
            elif op == Opcode.MESSAGE_INDEX:
                channel_id = _U16.unpack_from(body, 0)[0]
                n = _U32.unpack_from(body, 2)[0] // 16
                if last_chunk is not None:
                    if last_chunk.counts is None:
                        last_chunk.counts = {}
                    last_chunk.counts[channel_id] = n
            elif op == Opcode.MESSAGE:
                channel_id = _U16.unpack_from(body, 0)[0]
                f.loose.append((body_start, length))
                f.loose_counts[channel_id] += 1
            elif op == Opcode.SCHEMA:
                s = Schema.read(_stream(body))
                f.schemas[s.id] = s
            elif op == Opcode.CHANNEL:
                c = Channel.read(_stream(body))
                f.channels[c.id] = c
            elif op == Opcode.METADATA:
                m = Metadata.read(_stream(body))
                f.metadata.append((m.name, dict(m.metadata)))
            elif op == Opcode.HEADER:
                f.header = Header.read(_stream(body))
            elif op == Opcode.DATA_END:
                last_chunk = None
            elif op == Opcode.FOOTER:
                footer = Footer.read(_stream(body))
                f.has_summary = footer.summary_start != 0
                if bytes(buf[end : end + len(MAGIC)]) != MAGIC:
                    raise BagError(f"{path}: MCAP footer not followed by the closing magic")
                f.complete = True
                break
            # other records (indexes, statistics, attachments, summary offsets, unknown) are not needed
        except BagError:
            raise
        except Exception as exc:  # malformed record contents
            raise BagError(f"{path}: malformed MCAP record (opcode {op:#x}) at offset {pos}: {exc}") from exc
        pos = end
    if f.header is None:
        raise BagError(f"{path}: no MCAP header record")
    return f


def _decompress(path: Path, buf: mmap.mmap | bytes, chunk: _Chunk) -> bytes | memoryview:
    data = memoryview(buf)[chunk.start : chunk.start + chunk.length]
    try:
        if chunk.compression == "zstd":
            if zstandard is None:  # pragma: no cover
                raise BagError(f"{path}: zstd chunk but the zstandard package is missing")
            out = zstandard.ZstdDecompressor().decompress(data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == "lz4":
            if lz4_frame is None:  # pragma: no cover
                raise BagError(f"{path}: lz4 chunk but the lz4 package is missing")
            out = lz4_frame.decompress(bytes(data))
        elif chunk.compression == "":
            out = bytes(data)
        else:
            raise BagError(f"{path}: unsupported chunk compression {chunk.compression!r}")
    except BagError:
        raise
    except Exception as exc:
        raise BagError(
            f"{path}: chunk at offset {chunk.start} does not decompress ({chunk.compression}): {exc}"
        ) from exc
    if len(out) != chunk.uncompressed_size:
        raise BagError(f"{path}: chunk at offset {chunk.start}: {len(out)} bytes, expected {chunk.uncompressed_size}")
    if chunk.crc and zlib.crc32(out) != chunk.crc:
        raise BagError(f"{path}: chunk at offset {chunk.start} fails its CRC")
    return out


def _chunk_records(path: Path, data: bytes | memoryview) -> Iterator[tuple[int, int, memoryview]]:
    """Yield (opcode, body offset, body) of the records inside a decompressed chunk."""
    view = memoryview(data)
    pos, size = 0, len(view)
    while pos < size:
        if size - pos < _REC.size:
            raise BagError(f"{path}: malformed record inside a chunk")
        op, length = _REC.unpack_from(view, pos)
        start = pos + _REC.size
        if start + length > size:
            raise BagError(f"{path}: malformed record inside a chunk")
        yield op, start, view[start : start + length]
        pos = start + length


# --------------------------------------------------------------------------- types
#: (type name, encoding, definition) -> decoder without error, shared by every bag read in this process
_DECODER_CACHE: dict[tuple[str, str, bytes], _Decoder] = {}


class _Decoder:
    """Decoding of one schema: our generated codec, or rosbags' as a fallback."""

    def __init__(self, schema: Schema, path: Path) -> None:
        self.name = schema.name
        self.error = ""
        self.block = False
        self._fn = None
        text = bytes(schema.data).decode(errors="replace")
        if schema.encoding not in ("ros2msg", "ros2idl") or not text.strip():
            self.error = f"schema encoding {schema.encoding!r} with {len(schema.data)} bytes: no usable definition"
            return
        try:
            store = get_typestore(Stores.EMPTY)
            if schema.encoding == "ros2msg":
                types = get_types_from_msg(text, schema.name)
            else:
                types = {}
                parts = text.split(SEPARATOR)[1:] if text.startswith(SEPARATOR + "IDL: ") else [text]
                for part in parts:
                    types.update(get_types_from_idl(part.split("\n", 1)[1] if part.startswith("IDL: ") else part))
            store.register(types)
        except Exception as exc:
            self.error = f"definition of {schema.name} in {path} does not parse: {exc}"
            return
        self.store = store
        self.block = is_block_type(store.fielddefs, schema.name)
        try:
            self._fn = CdrCodec(store).decoder(schema.name)
        except CdrError:
            self._fn = self._rosbags_decode

    def _rosbags_decode(self, data: bytes | memoryview) -> dict:
        return _obj_to_dict(self.store.deserialize_cdr(bytes(data), self.name))

    def __call__(self, data: bytes | memoryview) -> dict:
        if self._fn is None:
            raise BagError(f"cannot decode {self.name}: {self.error}")
        return self._fn(data)


def _obj_to_dict(obj: Any) -> Any:
    if hasattr(obj, "__dataclass_fields__"):
        return {k: _obj_to_dict(getattr(obj, k)) for k in obj.__dataclass_fields__ if k != "__msgtype__"}
    if isinstance(obj, list):
        return [_obj_to_dict(v) for v in obj]
    return obj


# --------------------------------------------------------------------------- the bag
_SPLIT_RE = re.compile(r"_(\d+)\.mcap$")


class Bag:
    """An opened bag (see the module doc). Use :func:`open_bag`."""

    def __init__(self, path: str | os.PathLike, strict: bool = False) -> None:
        self.path = Path(path)
        self.strict = strict
        self.info: dict | None = None  # metadata.yaml's rosbag2_bagfile_information
        self._maps: list[tuple[Any, mmap.mmap | bytes]] = []
        self._files: list[_File] = []
        paths = self._locate()
        for p in paths:
            self._open_file(p)
        self._decoders: dict[tuple[int, int], _Decoder] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        for f in self._files:
            for name, data in f.metadata:
                self.metadata.setdefault(name, {}).update(data)
        self.topics: dict[str, TopicInfo] = self._topics()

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
                doc = yaml.load(meta.read_text(encoding="utf-8"), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
                self.info = doc["rosbag2_bagfile_information"]
                storage = self.info.get("storage_identifier", "mcap")
                if storage != "mcap":
                    raise BagError(f"{meta}: storage_identifier {storage!r}: only MCAP bags are supported")
                listed = [self.path / Path(p).name for p in self.info["relative_file_paths"]]
                missing = [p for p in listed if not p.exists()]
                if missing:
                    names = [m.name for m in missing]
                    warnings.warn(BagWarning(f"{meta}: listed files missing: {names}"), stacklevel=3)
                listed = [p for p in listed if p.exists()]
                extra = [p for p in found if p not in listed]
                if extra:
                    names = [e.name for e in extra]
                    warnings.warn(BagWarning(f"{meta}: files not listed, read too: {names}"), stacklevel=3)
                found = sorted(set(listed) | set(found), key=_split_index)
            except BagError:
                raise
            except Exception as exc:
                self.info = None
                warnings.warn(
                    BagWarning(f"{meta}: unreadable ({type(exc).__name__}: {exc}); using the .mcap files found"),
                    stacklevel=3,
                )
        else:
            warnings.warn(BagWarning(f"{self.path}: no metadata.yaml; using the .mcap files found"), stacklevel=3)
        if not found:
            raise BagError(f"{self.path}: no .mcap file in the bag directory")
        return found

    def _open_file(self, path: Path) -> None:
        fh = open(path, "rb")
        try:
            size = os.fstat(fh.fileno()).st_size
            buf: mmap.mmap | bytes = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) if size else b""
        except Exception:
            fh.close()
            raise
        self._maps.append((fh, buf))
        f = _scan(path, buf)
        # chunks without message indexes, or a file without summary: look inside for schemas/channels/counts
        for chunk in f.chunks:
            if chunk.counts is None or not f.has_summary:
                counts: dict[int, int] = defaultdict(int)
                for op, _, body in _chunk_records(path, _decompress(path, buf, chunk)):
                    if op == Opcode.MESSAGE:
                        counts[_U16.unpack_from(body, 0)[0]] += 1
                    elif op == Opcode.SCHEMA:
                        s = Schema.read(_stream(body))
                        f.schemas.setdefault(s.id, s)
                    elif op == Opcode.CHANNEL:
                        c = Channel.read(_stream(body))
                        f.channels.setdefault(c.id, c)
                chunk.counts = dict(counts)
        if f.unreadable:
            msg = (
                f"{path}: truncated MCAP file (recording not closed?): {f.unreadable} bytes at the end are "
                f"unreadable (an unfinished chunk); read {len(f.chunks)} complete chunks"
            )
            if self.strict:
                raise BagError(msg)
            warnings.warn(BagWarning(msg), stacklevel=3)
        elif not f.complete:
            warnings.warn(
                BagWarning(f"{path}: MCAP file has no footer (recording not closed?); all {len(f.chunks)} chunks read"),
                stacklevel=3,
            )
        self._files.append(f)

    def _topics(self) -> dict[str, TopicInfo]:
        topics: dict[str, TopicInfo] = {}
        for fi, f in enumerate(self._files):
            counts: dict[int, int] = defaultdict(int)
            for chunk in f.chunks:
                for cid, n in (chunk.counts or {}).items():
                    counts[cid] += n
            for cid, n in f.loose_counts.items():
                counts[cid] += n
            for cid, ch in sorted(f.channels.items()):
                schema = f.schemas.get(ch.schema_id)
                typ = schema.name if schema else ""
                info = topics.get(ch.topic)
                if info is None:
                    info = topics[ch.topic] = TopicInfo(
                        ch.topic,
                        typ,
                        0,
                        schema.encoding if schema else "",
                        ch.metadata.get("offered_qos_profiles", ""),
                        ch.metadata.get("topic_type_hash", ""),
                    )
                elif info.type != typ:
                    warnings.warn(
                        BagWarning(f"{f.path}: topic {ch.topic} has types {info.type} and {typ}; using {info.type}"),
                        stacklevel=3,
                    )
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
        fi, cid = divmod(key, 65536)
        if (fi, cid) not in self._decoders:
            f = self._files[fi]
            schema = f.schemas.get(f.channels[cid].schema_id)
            if schema is None:
                schema = Schema(id=0, name="", encoding="", data=b"")
            key_s = (schema.name, schema.encoding, bytes(schema.data))
            dec = _DECODER_CACHE.get(key_s)
            if dec is None:
                dec = _Decoder(schema, f.path)
                if not dec.error:  # parsing a definition is slow: reuse it for every bag with the same schema
                    _DECODER_CACHE[key_s] = dec
            self._decoders[(fi, cid)] = dec
        return self._decoders[(fi, cid)]

    # ---------------------------------------------------------------- raw iteration
    def _raw(self, topics: Iterable[str]) -> Iterator[tuple[str, int, int, memoryview, int]]:
        """Yield (topic, log_time, publish_time, data, channel key) in file order for ``topics``."""
        by_key: dict[int, str] = {}
        for t in topics:
            if t not in self.topics:
                raise BagError(f"{self.path}: no topic {t!r} (topics: {sorted(self.topics)})")
            for key in self.topics[t].channel_ids:
                by_key[key] = t
        for fi, f in enumerate(self._files):
            wanted = {k % 65536 for k in by_key if k // 65536 == fi}
            if not wanted:
                continue
            buf = self._maps[fi][1]
            for chunk in f.chunks:
                if chunk.counts is not None and not wanted.intersection(chunk.counts):
                    continue
                data = _decompress(f.path, buf, chunk)
                for op, _, body in _chunk_records(f.path, data):
                    if op == Opcode.MESSAGE:
                        cid, _, log_time, pub_time = _MSG.unpack_from(body, 0)
                        if cid in wanted:
                            yield by_key[fi * 65536 + cid], log_time, pub_time, body[_MSG.size :], fi * 65536 + cid
            for off, length in f.loose:
                body = memoryview(bytes(buf[off : off + length]))
                cid, _, log_time, pub_time = _MSG.unpack_from(body, 0)
                if cid in wanted:
                    yield by_key[fi * 65536 + cid], log_time, pub_time, body[_MSG.size :], fi * 65536 + cid

    # ---------------------------------------------------------------- public reading
    def is_block_topic(self, topic: str) -> bool:
        """True if ``topic`` carries block messages (header, sample_period, count + per-sample arrays)."""
        return any(self._decoder(k).block for k in self.topics[topic].channel_ids)

    def raw_messages(self, topics: Iterable[str]) -> Iterator[tuple[str, int, int, memoryview]]:
        """Yield (topic, log_time [ns], publish_time [ns], CDR bytes) in file order, undecoded (for replay)."""
        for topic, log_time, pub_time, data, _ in self._raw(list(topics)):
            yield topic, log_time, pub_time, data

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

    def _decode(self, key: int, data: memoryview, topic: str) -> dict:
        try:
            return self._decoder(key)(data)
        except CdrError as exc:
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
            names = self.select(list(topics), types)
            missing = set(topics) - set(self.topics)
            if missing:
                raise BagError(f"{self.path}: no topic(s) {sorted(missing)} (topics: {sorted(self.topics)})")
        for t in names:
            self._check_decodable(t)
        builders = {t: _StreamBuilder(t, self.topics[t].type) for t in names}
        for topic, log_time, _, data, key in self._raw(names):
            dec = self._decoder(key)
            builders[topic].add(self._decode(key, data, topic), log_time, dec.block, self._files[key // 65536].path)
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

    def close(self) -> None:
        """Release the files."""
        for fh, buf in self._maps:
            if isinstance(buf, mmap.mmap):
                try:
                    buf.close()
                except BufferError:  # arrays still view it; the OS releases it with them
                    pass
            fh.close()
        self._maps = []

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

    def __init__(self, topic: str, msgtype: str) -> None:
        self.topic = topic
        self.type = msgtype
        self.parts: dict[str, list] = defaultdict(list)
        self.t_ns: list = []
        self.log: list = []
        self.index: list = []
        self.n = 0
        self.blocks = 0
        self.block = False
        self.warned = False

    def add(self, msg: dict, log_time: int, block: bool, path: Path) -> None:
        self.block = block
        if block:
            self._add_block(msg, log_time, path)
        else:
            self._add_message(msg, log_time)

    def _add_block(self, msg: dict, log_time: int, path: Path) -> None:
        n = int(msg["count"])
        flat: dict[str, Any] = {}
        for k, v in msg.items():
            if k in self._SKIP:
                continue
            if isinstance(v, dict):
                _flatten(v, k + ".", flat)
            else:
                flat[k] = v
        arrays = {}
        for k, v in flat.items():
            if isinstance(v, np.ndarray):
                if v.shape != (n,):
                    if not self.warned:
                        warnings.warn(
                            BagWarning(
                                f"{path}: {self.topic}: block {self.blocks} (first_index {msg['first_index']}) field "
                                f"{k} has {v.shape[0]} samples, count is {n}: block skipped"
                            ),
                            stacklevel=4,
                        )
                        self.warned = True
                    return
                arrays[k] = v
            elif isinstance(v, (bool, int, float, np.generic)):
                arrays[k] = np.full(n, v)
            # strings / lists of messages inside blocks: not per-sample data, left out
        stamp = msg["header"]["stamp"]
        t0 = stamp["sec"] * 1_000_000_000 + stamp["nanosec"]
        k = np.arange(n, dtype=np.int64)
        self.t_ns.append(t0 + np.round(k * (msg["sample_period"] * 1e9)).astype(np.int64))
        self.index.append(int(msg["first_index"]) + k)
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
            fields = {k: np.concatenate(v) for k, v in self.parts.items()}
        else:
            t_ns = np.asarray(self.t_ns, dtype=np.int64)
            log = np.asarray(self.log, dtype=np.int64)
            index = np.asarray(self.index, dtype=np.int64)
            fields = {k: _column(v) for k, v in self.parts.items()}
        order = None
        if len(log) > 1 and np.any(np.diff(t_ns) < 0):
            order = np.argsort(t_ns, kind="stable")
        if order is not None:
            t_ns, log, index = t_ns[order], log[order], index[order]
            fields = {k: v[order] for k, v in fields.items()}
        return Stream(self.topic, self.type, t_ns / 1e9, t_ns, log, index, fields, self.blocks)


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
