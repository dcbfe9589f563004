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

The rooms: :mod:`~rig_sim.bag.location` (which files, metadata.yaml via :mod:`~rig_sim.bag.metadata`),
:mod:`~rig_sim.bag.scan` (the walk of one file and its rule checks), :mod:`~rig_sim.bag.chunks` (decompression,
CRC, the chunks' records), :mod:`~rig_sim.bag.decoders` (schemas -> decoders), :mod:`~rig_sim.bag.columns`
(messages -> per-sample arrays); this module is the :class:`Bag` over them.
"""

from __future__ import annotations

import os
from collections import defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import yaml

from rig_sim.bag.blockcodec import BlockCodecError
from rig_sim.bag.chunks import CACHE_BYTES
from rig_sim.bag.columns import Stream, StreamBuilder
from rig_sim.bag.decoders import Decoder, decoder_for
from rig_sim.bag.errors import BagError, BagWarning, warn
from rig_sim.bag.location import locate
from rig_sim.bag.metadata import construct
from rig_sim.bag.scan import McapFile, open_mcap, segment_messages
from rig_sim.bag.serde import SerdeError
from rig_sim.topics import TEST

__all__ = ["CACHE_BYTES", "Bag", "BagError", "BagWarning", "Record", "Stream", "TopicInfo", "open_bag"]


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


class Record(NamedTuple):
    """One decoded message: times [ns] and the message as a dict (nested dicts, numpy arrays)."""

    topic: str
    log_time: int
    publish_time: int
    msg: dict


class Bag:
    """An opened bag (see the module doc). Use :func:`open_bag`."""

    def __init__(self, path: str | os.PathLike, strict: bool = False, cache_bytes: int = CACHE_BYTES) -> None:
        self.path = Path(path)
        self.strict = strict
        self._info_node: yaml.Node | None = None  # metadata.yaml's rosbag2_bagfile_information, composed
        self._info: dict | None = None
        self._handles: list[Any] = []
        self._files: list[McapFile] = []
        try:
            cache_left = cache_bytes
            files, self._info_node = locate(self.path)
            for p in files:
                f = open_mcap(p, cache_left, strict, self._handles)
                self._files.append(f)
                cache_left -= sum(len(m.data) for s in f.segments if s.chunk and s.messages for m in s.messages)
        except BaseException:
            self.close()
            raise
        self._decoders: dict[int, Decoder] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        for f in self._files:
            for name, data in f.metadata:
                self.metadata.setdefault(name, {}).update(data)
        self.topics: dict[str, TopicInfo] = self._topics()

    @property
    def info(self) -> dict | None:
        """metadata.yaml's ``rosbag2_bagfile_information`` map (None: no usable metadata.yaml)."""
        if self._info is None and self._info_node is not None:
            self._info = construct(self._info_node)
        return self._info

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
                    warn(f"{f.path}: topic {ch.topic} has types {info.type} and {typ}; using {info.type}")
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

    def _decoder(self, key: int) -> Decoder:
        dec = self._decoders.get(key)
        if dec is None:
            fi, cid = divmod(key, 65536)
            f = self._files[fi]
            dec = self._decoders[key] = decoder_for(f.schemas.get(f.channels[cid].schema_id), f.path)
        return dec

    # ---------------------------------------------------------------- raw iteration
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
                for m in segment_messages(f, seg):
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
        builders = {t: StreamBuilder(t, self.topics[t].type, self.path) for t in names}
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

    def test_description(self, topic: str = TEST) -> dict | None:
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


def _full(t: str) -> str:
    parts = t.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else t

