"""Write rosbag2-compatible MCAP bags (ROS 2 Jazzy layout) without rosbag2.

A bag is a directory ``<name>/`` holding ``metadata.yaml`` (rosbag2 metadata version 9) and one MCAP
file ``<name>_0.mcap`` written with the ``mcap`` library the way rosbag2's MCAP storage plugin writes
it: profile ``ros2``; one schema per type (encoding ``ros2msg``, full definition text); one channel per
topic (message encoding ``cdr``, channel metadata ``offered_qos_profiles`` (YAML text) and
``topic_type_hash`` (RIHS01)); message ``log_time`` = receive time, ``publish_time`` = send time [ns];
at open and again at close a metadata record ``rosbag2`` with key ``serialized_metadata`` (the bag metadata
as YAML; rosbag2's ``update_metadata`` runs at open and close). Chunks are compressed and carry message
indexes; the summary section holds repeated schemas/channels, statistics, chunk and metadata indexes.

Compression (``compression=``): ``"zstd"`` (level :data:`ZSTD_LEVEL`), ``"zstd:<level>"`` (-7..22), ``"lz4"``
or ``"none"``. The default is zstd's first "fast" level, -1: on campaign-like bags it compresses about twice as
fast as level 1 and three times as fast as level 3 for a ratio a few per cent lower, and lower levels gain little
more speed (``bench/bench_bag.py``'s table of levels; figures in docs/performance.md, "Bag write and read").
The mcap writer has no level option, so its ``zstandard``
module reference is replaced by :class:`_ZstdAtLevel`, which compresses at the level of the writer in
progress (a thread-local value; level 3, zstandard's own default, when no BagWriter is calling).

Crash safety: the MCAP file is written through an unbuffered file object, and the mcap writer only
writes whole records (the header at start, then each chunk with its message indexes when the chunk is
full, metadata records, the summary at close). So every finished chunk is in the operating system's
hands as soon as it is finished and survives a SIGKILL of the process (``fsync=True`` also makes it
survive a power cut). A chunk is finished when it reaches ``chunk_size`` bytes (uncompressed) or, for
slow topics, when ``flush_interval`` seconds have passed since the last one. A write that fails (disk full,
file too large) is cut off the file again (``ftruncate`` to the end of the last whole record), so the file
never ends in part of a record. ``metadata.yaml`` is written atomically (a temporary file renamed over it) at
open, after every finished chunk and at close, so a SIGKILL or a full disk leaves a parseable file whose counts
are those of the messages in the MCAP file; when even that small file cannot be written any more, the MCAP file
is cut back to the chunks the existing metadata.yaml counts. Between a chunk's write and its metadata.yaml
rename (tens of microseconds) a SIGKILL leaves metadata.yaml one chunk behind: ``python -m analysis reindex``
(:func:`rig_sim.bag.reindex.reindex`) rebuilds it from the file, as ``ros2 bag reindex`` does.

Speed (campaigns write thousands of bags): the metadata text is filled into a template per bag shape instead
of a YAML dump; QoS texts are cached; :meth:`BagWriter.reserve` lets ``rig_sim.recording.write_run_bag`` encode a
run's block messages straight into one buffer kept from bag to bag (fresh memory costs a page fault per 4 KiB),
from which the mcap writer takes them. Measured in docs/logs.md ("Performance").
"""

from __future__ import annotations

import contextlib
import os
import shutil
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

import mcap.writer
import numpy as np
import zstandard
from mcap.writer import LIBRARY_IDENTIFIER as MCAP_LIBRARY
from mcap.writer import CompressionType, IndexType
from mcap.writer import Writer as McapWriter

from rig_sim.bag import qos, serde, typesys
from rig_sim.bag.bagmeta import MARK as _MARK
from rig_sim.bag.bagmeta import METADATA_VERSION, ROS_DISTRO, metadata_map, write_atomic, write_file
from rig_sim.bag.bagmeta import NAME_MARK as _NAME_MARK
from rig_sim.bag.bagmeta import PLAIN_NAME as _PLAIN_NAME
from rig_sim.bag.bagmeta import SLOT_RE as _SLOT_RE
from rig_sim.bag.bagmeta import TEMPLATES as _TEMPLATES
from rig_sim.bag.bagmeta import dump as _dump
from rig_sim.bag.bagmeta import nested as _nested
from rig_sim.bag.bagmeta import yaml_text as _yaml_text
from rig_sim.bag.checksum import ZLIB_FOR_MCAP

__all__ = ["METADATA_VERSION", "ROS_DISTRO", "BagExistsError", "BagWriter", "metadata_map", "parse_compression",
           "write_atomic", "write_file"]

LIBRARY = f"rig_sim.bag; {MCAP_LIBRARY}"

_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
#: zstd level of ``compression="zstd"`` (measured: bench/bench_bag.py, see the module doc)
ZSTD_LEVEL = -1


class _ZstdAtLevel:
    """Stands in for the ``zstandard`` module inside ``mcap.writer``: ``compress`` at the calling writer's level."""

    def __init__(self) -> None:
        self.local = threading.local()

    def __getattr__(self, name: str) -> Any:
        return getattr(zstandard, name)

    def compress(self, data: bytes, level: int | None = None) -> bytes:
        lvl = level if level is not None else getattr(self.local, "level", None)
        lvl = 3 if lvl is None else lvl
        cache = self.local.__dict__.setdefault("compressors", {})
        comp = cache.get(lvl)
        if comp is None:
            comp = cache[lvl] = zstandard.ZstdCompressor(level=lvl)
        return comp.compress(data)


_ZSTD = _ZstdAtLevel()
mcap.writer.zstandard = _ZSTD  # type: ignore[assignment]
mcap.writer.zlib = ZLIB_FOR_MCAP  # type: ignore[assignment]  # zlib-ng's crc32 (rig_sim.bag.checksum)


def parse_compression(spec: str) -> tuple[str, int]:
    """``"zstd"``, ``"zstd:<level>"``, ``"lz4"``, ``"none"`` -> (method, zstd level).

    Raises:
        ValueError: naming the allowed values.
    """
    method, _, level = str(spec).partition(":")
    allowed = "allowed 'zstd', 'zstd:<level>' (-7..22), 'lz4', 'none'"
    if method not in _COMPRESSION or (level and method != "zstd"):
        raise ValueError(f"compression={spec!r} is invalid: {allowed}")
    if not level:
        return method, ZSTD_LEVEL
    try:
        lvl = int(level)
    except ValueError:
        raise ValueError(f"compression={spec!r} is invalid: {allowed}") from None
    if not -7 <= lvl <= 22:
        raise ValueError(f"compression={spec!r} is invalid: {allowed}")
    return method, lvl


class BagExistsError(FileExistsError):
    """The output bag exists and overwriting was not asked for."""


class _DirectFile:
    """Unbuffered binary file for the mcap writer: every ``write`` goes to the OS immediately.

    Deliberately not an ``io.RawIOBase`` (the mcap writer would wrap that in a buffer).
    """

    def __init__(self, path: Path, fsync: bool) -> None:
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self.pos = 0
        self.fsync = fsync
        #: called before every write (BagWriter: metadata.yaml's next text is prepared before the data reaches the file)
        self.before_write: Any = None

    def write(self, data: bytes | memoryview) -> int:
        view = memoryview(data)
        total = len(view)
        if self.before_write is not None and total:
            self.before_write()
        try:
            while view:
                n = os.write(self.fd, view)
                view = view[n:]
        except OSError:
            self.cut(self.pos)  # the part that was written is not a whole record: the file ends before it
            raise
        self.pos += total
        if self.fsync and total:
            os.fsync(self.fd)
        return total

    def tell(self) -> int:
        return self.pos

    def cut(self, pos: int) -> None:
        """Shorten the file to ``pos`` bytes (the end of a whole record); frees what a failed write took."""
        with contextlib.suppress(OSError):
            os.ftruncate(self.fd, pos)
            os.lseek(self.fd, pos, os.SEEK_SET)
            self.pos = pos

    def flush(self) -> None:
        if self.fsync:
            os.fsync(self.fd)

    def close(self) -> None:
        if self.fd >= 0:
            if self.fsync:  # otherwise the OS has every byte (SIGKILL-safe); a campaign writes 1000s of bags
                os.fsync(self.fd)
            os.close(self.fd)
            self.fd = -1


#: buffers of :meth:`BagWriter.reserve`, kept for the next bag (fresh memory costs a page fault per 4 KiB)
_BUFFERS: list[bytearray] = []
_BUFFERS_LOCK = threading.Lock()
_BUFFER_MAX = 256 << 20


def _buffer(size: int) -> bytearray:
    """A buffer of >= ``size`` bytes: a kept one if it is large enough (its pages are mapped already)."""
    with _BUFFERS_LOCK:
        for i, buf in enumerate(_BUFFERS):
            if len(buf) >= size:
                return _BUFFERS.pop(i)
    return bytearray(max(size, 1 << 20))


def _give_back(buf: bytearray) -> None:
    with _BUFFERS_LOCK:
        if len(buf) <= _BUFFER_MAX:
            _BUFFERS.append(buf)
            _BUFFERS.sort(key=len)
            del _BUFFERS[:-2]


@dataclass
class WrittenTopic:
    """A topic of a bag being written (the reader's is :class:`rig_sim.bag.reader.TopicInfo`)."""

    name: str
    msgtype: str
    channel_id: int
    qos_profiles: list[dict]
    type_hash: str
    count: int = 0
    #: the channel's ``offered_qos_profiles`` text (YAML of ``qos_profiles``): with name, type, hash the topic's key
    qos_text: str = ""


class BagWriter:
    """Writer of one rosbag2 MCAP bag directory (use as a context manager).

    Args:
        path: bag directory to create; the MCAP file is ``<path>/<path.name>_0.mcap``.
        chunk_size: uncompressed chunk size [bytes] at which a chunk is compressed and written.
        compression: chunk compression: ``"zstd"`` (default, level :data:`ZSTD_LEVEL`), ``"zstd:<level>"``,
            ``"lz4"`` or ``"none"``.
        flush_interval: finish the current chunk when this many seconds [s] (monotonic clock) have passed
            since the last chunk was written, so a slow recording loses at most that much on a crash;
            ``None`` disables.
        fsync: fsync the file after every chunk (survive power loss; slower).
        overwrite: replace an existing bag directory (only one holding ``metadata.yaml`` or ``*.mcap``).
        custom_data: ``custom_data`` map of ``metadata.yaml`` (str -> str).
        ros_distro: ``ros_distro`` of ``metadata.yaml``.

    Raises:
        BagExistsError: ``path`` exists and ``overwrite`` is false (or it is not a bag).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        chunk_size: int = 1 << 20,
        compression: str = "zstd",
        flush_interval: float | None = 2.0,
        fsync: bool = False,
        overwrite: bool = False,
        custom_data: Mapping[str, str] | None = None,
        ros_distro: str = ROS_DISTRO,
    ) -> None:
        self.path = Path(path)
        method, self.zstd_level = parse_compression(compression)
        if chunk_size <= 0:
            raise ValueError(f"chunk_size={chunk_size!r} is invalid: allowed > 0 bytes")
        try:
            os.mkdir(self.path)
        except FileExistsError:
            if not overwrite:
                raise BagExistsError(f"{self.path} exists already: not overwritten (remove it or choose another "
                                     "output)") from None
            is_bag = self.path.is_dir() and ((self.path / "metadata.yaml").exists() or any(self.path.glob("*.mcap")))
            if not is_bag:
                raise BagExistsError(f"{self.path} exists and is not a bag directory: refusing to replace it") from None
            shutil.rmtree(self.path)
            os.mkdir(self.path)
        except FileNotFoundError:
            self.path.mkdir(parents=True)
        self.mcap_name = f"{self.path.name}_0.mcap"
        self.mcap_path = self.path / self.mcap_name
        self.chunk_size = chunk_size
        self.compression = compression
        self.flush_interval = flush_interval
        self.fsync = fsync
        self.custom_data = dict(custom_data) if custom_data else {}
        self.ros_distro = ros_distro
        self.topics: dict[str, WrittenTopic] = {}
        self._schemas: dict[str, int] = {}
        self._lock = threading.Lock()
        self._start = 2**63 - 1
        self._end = 0
        self._count = 0
        self._closed = False
        #: the first ``OSError`` of a write (disk full, file too large): the file may end in part of a record, so
        #: the bag takes nothing more and :meth:`close` counts what the file holds instead of finishing it
        self._io_error: OSError | None = None
        self._file = _DirectFile(self.mcap_path, fsync)
        self._writer = McapWriter(
            self._file,  # type: ignore[arg-type]
            chunk_size=chunk_size,
            compression=_COMPRESSION[method],
            index_types=IndexType.ALL,
            repeat_channels=True,
            repeat_schemas=True,
            use_chunking=True,
            use_statistics=True,
            use_summary_offsets=True,
            enable_data_crcs=True,  # the Data End CRC: the reader detects changed non-chunk records too
        )
        self._writer.start(profile="ros2", library=LIBRARY)
        text = self._metadata_text()
        self._writer.add_metadata("rosbag2", {"serialized_metadata": text})
        self._write_metadata_yaml(_nested(text).encode())
        #: MCAP file size [bytes] that the metadata.yaml on disk describes (every message before it is counted)
        self._meta_pos = self._file.pos
        #: (messages, topics) that the metadata.yaml on disk counts, and those of the text prepared in _meta_tmp
        self._meta_state = (0, 0)
        self._prepared: tuple[int, int] | None = None
        self._meta_tmp = self.path / "metadata.yaml.tmp"
        self._file.before_write = self._prepare_metadata
        self._last_pos = self._file.pos
        self._last_chunk_time = time.monotonic()
        #: metadata.yaml texts written (see the module doc) and the CPU time [s] of this thread they took, for benches
        self.metadata_writes = 0
        self.metadata_seconds = 0.0

    @contextmanager
    def _locked(self) -> Iterator[None]:
        """The writer's lock, with the zstd level of this bag set for the mcap writer's chunk compression."""
        with self._lock:
            _ZSTD.local.level = self.zstd_level
            try:
                yield
            except OSError as exc:
                if self._io_error is None and not self._closed:
                    self._io_error = exc
                self._discard_prepared()  # its write did not complete: the text on disk stays
                raise
            finally:
                _ZSTD.local.level = None

    # ------------------------------------------------------------------ context manager
    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ topics
    def add_topic(
        self,
        name: str,
        msgtype: str,
        qos_profiles: Sequence[qos.QosLike] | qos.QosLike | None = None,
        *,
        schema_text: str | None = None,
        schema_encoding: str = "ros2msg",
        type_hash: str | None = None,
    ) -> int:
        """Register a topic; returns its channel id.

        Args:
            name: topic name, e.g. ``/suspension/sensors``.
            msgtype: ``pkg/msg/Type`` (``pkg/Type`` accepted).
            qos_profiles: offered QoS profile(s) (:class:`rig_sim.bag.qos.Qos` or maps); default: as rosbag2
                records an offer of the topic's profile in :data:`rig_sim.topics.QOS` (:func:`qos.offered_for`).
            schema_text: full definition text for a type that is not ours nor a Jazzy standard type.
            schema_encoding: encoding of ``schema_text`` (``ros2msg`` or ``ros2idl``).
            type_hash: RIHS01 hash (computed for known types; ``""`` if unknown).

        Raises:
            ValueError: the topic exists with another type, or the type is unknown and no schema given.
        """
        msgtype = typesys.full_name(msgtype)
        with self._locked():
            self._check_open()
            if name in self.topics:
                if self.topics[name].msgtype != msgtype:
                    raise ValueError(f"topic {name} exists with type {self.topics[name].msgtype}, not {msgtype}")
                return self.topics[name].channel_id
            known = msgtype in typesys.typestore().fielddefs
            if schema_text is None:
                if not known:
                    raise ValueError(f"unknown message type {msgtype!r}: pass schema_text")
                schema_text = typesys.schema_text(msgtype)
                schema_encoding = "ros2msg"
            if type_hash is None:
                type_hash = typesys.type_hash(msgtype) if known else ""
            if msgtype not in self._schemas:
                self._schemas[msgtype] = self._writer.register_schema(
                    name=msgtype, encoding=schema_encoding, data=schema_text.encode()
                )
            profiles, text = _profiles(name, qos_profiles)
            channel_id = self._writer.register_channel(
                topic=name,
                message_encoding="cdr",
                schema_id=self._schemas[msgtype],
                metadata={"offered_qos_profiles": text, "topic_type_hash": type_hash},
            )
            self.topics[name] = WrittenTopic(name, msgtype, channel_id, profiles, type_hash, qos_text=text)
            self._after_write()
            return channel_id

    # ------------------------------------------------------------------ messages
    def write(
        self,
        topic: str,
        data: bytes | bytearray | memoryview,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        sequence: int = 0,
    ) -> None:
        """Write one serialized (CDR, with encapsulation header) message.

        Args:
            topic: a topic registered with :meth:`add_topic`.
            data: the CDR bytes, as received from DDS or from :mod:`rig_sim.bag.serde`.
            log_time_ns: receive time [ns] (rosbag2's ``recv_timestamp``; MCAP ``log_time``).
            publish_time_ns: send time [ns] (default: ``log_time_ns``).
            sequence: publisher sequence number (0 if unknown).
        """
        info = self.topics.get(topic)
        if info is None:
            raise KeyError(f"topic {topic!r} was not added to bag {self.path} (add_topic first)")
        log_time_ns = int(log_time_ns)
        if log_time_ns < 0:
            raise ValueError(f"log_time_ns={log_time_ns} is invalid: allowed >= 0 ns")
        pub = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        with self._locked():
            self._check_open()
            # counted first: a chunk the mcap writer finishes in add_message holds it (see _prepare_metadata)
            self._counted(info, 1, log_time_ns, log_time_ns)
            self._writer.add_message(
                channel_id=info.channel_id, log_time=log_time_ns, data=data, publish_time=pub, sequence=sequence
            )
            self._maybe_flush_by_time()

    def _counted(self, info: WrittenTopic, n: int, first_ns: int, last_ns: int) -> None:
        info.count += n
        self._count += n
        if first_ns < self._start:
            self._start = first_ns
        if last_ns > self._end:
            self._end = last_ns

    def write_message(
        self, topic: str, msg: Mapping[str, Any], log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        """Encode ``msg`` (dict, see :mod:`rig_sim.bag.serde`) with the topic's type and write it."""
        info = self.topics.get(topic)
        if info is None:
            raise KeyError(f"topic {topic!r} was not added to bag {self.path} (add_topic first)")
        self.write(topic, serde.encode(info.msgtype, msg), log_time_ns, publish_time_ns)

    @contextmanager
    def reserve(self, entries: Sequence[tuple[str, int, Any]]) -> Iterator[tuple[np.ndarray, list[int]]]:
        """Write many messages whose bytes the caller puts in place, in a buffer kept from bag to bag.

        ``entries``: ``(topic, log time [ns], data)`` in writing order, ``data`` the CDR bytes or their size
        [bytes]; publish time = log time, sequence 0. Yields ``(buffer, offsets)``: a uint8 array and the offset
        of each entry's data in it; the caller fills every entry given by its size there (e.g.
        :meth:`rig_sim.bag.blockcodec.BlockCodec.fill_series`) -- the entries given as bytes are in place already.
        When the ``with`` block ends the messages are written, in order.
        """
        infos = []
        for topic, log_ns, _ in entries:
            info = self.topics.get(topic)
            if info is None:
                raise KeyError(f"topic {topic!r} was not added to bag {self.path} (add_topic first)")
            if log_ns < 0:
                raise ValueError(f"log_time_ns={log_ns} is invalid: allowed >= 0 ns")
            infos.append(info)
        sizes = [d if isinstance(d, int) else len(d) for _, _, d in entries]
        buf = _buffer(sum(sizes))
        try:
            offsets, at = [], 0
            for (_, _, d), n in zip(entries, sizes, strict=True):
                if not isinstance(d, int):
                    buf[at : at + n] = d
                offsets.append(at)
                at += n
            yield np.frombuffer(buf, np.uint8), offsets
            view = memoryview(buf)
            with self._locked():
                self._check_open()
                add = self._writer.add_message
                file = self._file
                for info, (_, t, _), n, off in zip(infos, entries, sizes, offsets, strict=True):
                    self._counted(info, 1, int(t), int(t))  # first, as in write()
                    add(channel_id=info.channel_id, log_time=int(t), data=view[off : off + n], publish_time=int(t))
                    if file.pos != self._last_pos:  # a chunk was written: metadata.yaml counts up to this message
                        self._after_write()
                self._maybe_flush_by_time()
            view.release()
        finally:
            _give_back(buf)

    def _maybe_flush_by_time(self) -> None:
        if self._file.pos != self._last_pos:  # the mcap writer just wrote a chunk
            self._after_write()
        elif self.flush_interval is not None and time.monotonic() - self._last_chunk_time > self.flush_interval:
            self._writer.flush()
            self._after_write()

    def _after_write(self) -> None:
        """After the mcap writer wrote to the file (a chunk, a metadata record): every message counted so far is in
        the file, so metadata.yaml is rewritten with these counts (atomically). When it cannot be written, the file
        is cut back to what the metadata.yaml on disk counts, and the bag takes nothing more."""
        self._last_chunk_time = time.monotonic()
        if self._file.pos == self._last_pos:
            return
        self._last_pos = self._file.pos
        if self._prepared is None:  # e.g. a metadata record: the counts on disk are still right
            self._meta_pos = self._file.pos
            return
        t0 = time.thread_time()
        try:
            os.replace(self._meta_tmp, self.path / "metadata.yaml")
        except OSError:
            self._file.cut(self._meta_pos)
            self._last_pos = self._file.pos
            self._discard_prepared()
            raise
        finally:
            self.metadata_seconds += time.thread_time() - t0
        self._meta_pos = self._file.pos
        self._meta_state, self._prepared = self._prepared, None

    def _prepare_metadata(self) -> None:
        """Before the mcap writer writes to the file: every message counted so far is in the chunk (or record) being
        written, so metadata.yaml's next text, with these counts, goes to its temporary file now -- after the write
        only its rename is left (:meth:`_after_write`): the moment in which a SIGKILL leaves metadata.yaml one chunk
        behind its file is one ``rename`` long."""
        state = (self._count, len(self.topics))
        if state in (self._meta_state, self._prepared):
            return
        t0 = time.thread_time()
        try:
            write_file(self._meta_tmp, _nested(self._metadata_text()).encode(), self.fsync)
        finally:
            self.metadata_seconds += time.thread_time() - t0
            self.metadata_writes += 1
        self._prepared = state

    def _discard_prepared(self) -> None:
        if self._prepared is not None:
            self._prepared = None
            with contextlib.suppress(OSError):
                os.unlink(self._meta_tmp)

    @property
    def durable_count(self) -> int:
        """Messages that the metadata.yaml on disk counts: all of them are in whole chunks of the MCAP file, so a
        SIGKILL of the process keeps them (the first ``durable_count`` messages written, in writing order)."""
        return self._meta_state[0]

    def flush_if_due(self) -> None:
        """Finish the chunk in progress when ``flush_interval`` has passed since the last one -- for a timer of a
        recording whose messages have paused (otherwise only the next message's write checks the interval)."""
        with self._locked():
            self._check_open()
            if self._count > self._meta_state[0]:
                self._maybe_flush_by_time()

    def flush(self) -> None:
        """Finish the chunk in progress and hand it to the OS (fsync too if ``fsync``)."""
        with self._locked():
            self._check_open()
            self._writer.flush()
            self._after_write()

    # ------------------------------------------------------------------ metadata
    def write_metadata(self, name: str, data: Mapping[str, Any]) -> None:
        """Write an MCAP metadata record ``name`` (e.g. ``rig_sim``) now (after the chunk in progress).

        Values that are not strings are stored as YAML text (flow style), so any parameter dict fits.
        """
        if name == "rosbag2":
            raise ValueError("metadata name 'rosbag2' is reserved: the writer writes it at close")
        record = {str(k): v if isinstance(v, str) else _yaml_text(v) for k, v in data.items()}
        with self._locked():
            self._check_open()
            self._writer.flush()  # keep the record after the data written so far
            self._writer.add_metadata(name, record)
            self._after_write()

    def bag_metadata(self) -> dict:
        """Return the rosbag2 ``BagMetadata`` map (version 9) for the current state of the bag."""
        start = self._start if self._count else 0
        duration = self._end - self._start if self._count else 0
        return metadata_map([(t.name, t.msgtype, t.qos_profiles, t.type_hash, t.count) for t in self.topics.values()],
                            [(self.mcap_name, start, duration, self._count)], self.custom_data, self.ros_distro)

    def _metadata_text(self) -> str:
        """``yaml.dump`` of :meth:`bag_metadata` (block style, keys in order) -- from a template.

        Between bags only the numbers and the file name change, so the text of a bag's shape (its topics with their
        QoS text and hash, custom data, distro) is dumped once per process with marker values in the number and
        name slots and then filled in (tests/test_bag_io.py checks it equal to a dump of the whole map, also for
        names that YAML must quote: those take the dump).
        """
        start = self._start if self._count else 0
        duration = self._end - self._start if self._count else 0
        numbers = [duration, start, self._count, *(t.count for t in self.topics.values()), start, duration,
                   self._count]
        if not _PLAIN_NAME.fullmatch(self.mcap_name):
            return _dump(self.bag_metadata())
        key = (tuple((t.name, t.msgtype, t.qos_text, t.type_hash) for t in self.topics.values()),
               tuple(self.custom_data.items()), self.ros_distro)
        parts = _TEMPLATES.get(key)
        if parts is None:
            parts = _TEMPLATES[key] = self._template()
        out = []
        for p in parts:
            out.append(p if isinstance(p, str) else self.mcap_name if p < 0 else str(int(numbers[p])))
        return "".join(out)

    def _template(self) -> list[str | int]:
        """The metadata text split at its slots: str pieces, number slot k (>= 0) or the file name (-1)."""
        if len(_TEMPLATES) > 1024:
            _TEMPLATES.clear()
        meta = self.bag_metadata()
        n_topics = len(self.topics)
        mark = [_MARK + k for k in range(6 + n_topics)]
        meta["duration"]["nanoseconds"], meta["starting_time"]["nanoseconds_since_epoch"] = mark[0], mark[1]
        meta["message_count"] = mark[2]
        for k, entry in enumerate(meta["topics_with_message_count"]):
            entry["message_count"] = mark[3 + k]
        f = meta["files"][0]
        f["starting_time"]["nanoseconds_since_epoch"], f["duration"]["nanoseconds"] = mark[3 + n_topics], mark[
            4 + n_topics]
        f["message_count"] = mark[5 + n_topics]
        meta["relative_file_paths"] = [_NAME_MARK]
        f["path"] = _NAME_MARK
        pieces = _SLOT_RE.split(_dump(meta))
        out: list[str | int] = []
        for i, piece in enumerate(pieces):
            if i % 2 == 0:
                out.append(piece)
            else:
                out.append(-1 if piece == _NAME_MARK else int(piece) - _MARK)
        return out

    # ------------------------------------------------------------------ close
    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._count

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f"bag {self.path} is closed")
        if self._io_error is not None:
            raise self._after_io_error("takes no more messages")

    def _after_io_error(self, what: str, more: str = "") -> OSError:
        """The error for anything asked of the bag after a write failed (``what`` it does not do, ``more`` to say)."""
        exc = self._io_error
        assert exc is not None
        return OSError(exc.errno, f"bag {self.path} {what}: an earlier write failed ({exc.strerror or exc}){more}")

    def close(self) -> None:
        """Finish the MCAP file (last chunk, ``rosbag2`` metadata record, summary) and metadata.yaml.

        When the MCAP file cannot be finished (an ``OSError``: disk full, file too large), or an earlier write
        failed (its chunk is lost and the file may end in part of a record: it is left as it is, a truncated file,
        not finished after the broken record even if there is room again), metadata.yaml gets the messages that
        are in the file, as :mod:`rig_sim.bag.reader` reads them (:meth:`_count_from_file`), if it can be written
        at all; then the error is raised."""
        with self._locked():
            if self._closed:
                return
            self._closed = True
            try:
                text = self._finish_file()
            except OSError:
                self._metadata_after_failure()
                raise
            self._write_metadata_yaml(_nested(text).encode())

    def _metadata_after_failure(self) -> None:
        """metadata.yaml of a file that could not be finished: the counts of what it holds; if that cannot be
        written, the file is cut back to the size the metadata.yaml on disk describes (they agree either way)."""
        counted = self._count_from_file()
        try:
            if not counted:
                raise OSError("the file could not be read back")
            self._write_metadata_yaml(_nested(self._metadata_text()).encode())
        except OSError:
            with contextlib.suppress(OSError):
                os.truncate(self.mcap_path, self._meta_pos)

    def _finish_file(self) -> str:
        """Finish and close the MCAP file; return the metadata text it ends with. After a failed write the file is
        only closed (it ends with the last complete record) and the OSError says so."""
        try:
            if self._io_error is not None:
                raise self._after_io_error("not finished", "; it ends with the last complete record")
            text = self._metadata_text()
            self._writer.flush()
            self._writer.add_metadata("rosbag2", {"serialized_metadata": text})
            self._writer.finish()
            return text
        finally:
            self._file.close()

    def _count_from_file(self) -> bool:
        """Set the message counts and the time span to those of the messages the unfinished MCAP file holds (what
        the reader reads: complete records up to the first unreadable one). False when it cannot be read."""
        import warnings

        from rig_sim.bag.reader import Bag

        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # "truncated MCAP file": it is, that is why we are here
                bag = Bag(self.mcap_path)
                try:
                    counts = {name: info.count for name, info in bag.topics.items()}
                    times = [t for _, t, _, _ in bag.raw_messages(list(bag.topics))]
                finally:
                    bag.close()
        except Exception:  # unreadable (not even the header): counts unknown, metadata.yaml left as at open
            return False
        for t in self.topics.values():
            t.count = counts.get(t.name, 0)
        self._count = sum(t.count for t in self.topics.values())
        self._start, self._end = (min(times), max(times)) if times else (2**63 - 1, 0)
        return True

    def _write_metadata_yaml(self, data: bytes) -> None:
        """metadata.yaml replaced atomically by :func:`write_atomic` (a SIGKILL or a full disk leaves the old
        text or the new one, never part of one; rosbag2 itself rewrites the file in place)."""
        write_atomic(self.path / "metadata.yaml", data, fsync=self.fsync)


#: (profiles, their YAML text) by (topic, Qos objects): campaigns add the same topics to thousands of bags
_QOS_CACHE: dict[tuple, tuple[list[dict], str]] = {}


def _profiles(topic: str, given: Any) -> tuple[list[dict], str]:
    """:func:`qos.normalise` of ``given`` (None: the topic's offered profile) and its channel-metadata YAML text."""
    if given is None:
        key: tuple | None = (topic,)
    elif isinstance(given, qos.Qos):
        key = ("", given)
    elif isinstance(given, (list, tuple)) and all(isinstance(q, qos.Qos) for q in given):
        key = ("", *given)
    else:
        key = None  # maps: not hashable, taken as they are
    hit = _QOS_CACHE.get(key) if key is not None else None
    if hit is None:
        profiles = qos.normalise(qos.offered_for(topic) if given is None else given)
        hit = (profiles, qos.to_yaml_text(profiles))
        if key is not None:
            if len(_QOS_CACHE) > 1024:
                _QOS_CACHE.clear()
            _QOS_CACHE[key] = hit
    return hit
