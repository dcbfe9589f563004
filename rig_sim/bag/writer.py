"""Write rosbag2-compatible MCAP bags (ROS 2 Jazzy layout) without rosbag2.

A bag is a directory ``<name>/`` holding ``metadata.yaml`` (rosbag2 metadata version 9) and one MCAP
file ``<name>_0.mcap`` written with the ``mcap`` library the way rosbag2's MCAP storage plugin writes
it: profile ``ros2``; one schema per type (encoding ``ros2msg``, full definition text); one channel per
topic (message encoding ``cdr``, channel metadata ``offered_qos_profiles`` (YAML text) and
``topic_type_hash`` (RIHS01)); message ``log_time`` = receive time, ``publish_time`` = send time [ns];
at open and again at close a metadata record ``rosbag2`` with key ``serialized_metadata`` (the bag metadata
as YAML; rosbag2's ``update_metadata`` runs at open and close). Chunks are compressed and carry message
indexes; the summary section holds repeated schemas/channels, statistics, chunk and metadata indexes.

Compression (``compression=``): :mod:`rig_sim.bag.compression` (zstd level -1 by default). Crash safety: the MCAP
file takes whole records only (:mod:`rig_sim.bag.directfile`: every finished chunk survives a SIGKILL, a failed write
is cut off the file), and ``metadata.yaml`` follows it atomically (:mod:`rig_sim.bag.metafile`: at open, after every
finished chunk and at close; a SIGKILL or a full disk leaves a parseable file whose counts are those of the messages
in the MCAP file). A chunk is finished when it reaches ``chunk_size`` bytes (uncompressed) or, for slow topics, when
``flush_interval`` seconds have passed since the last one.

Speed (campaigns write thousands of bags): the metadata text is filled into a template per bag shape instead
of a YAML dump (:func:`rig_sim.bag.bagmeta.metadata_text`); QoS texts are cached; :meth:`BagWriter.reserve` lets
``rig_sim.recording.write_run_bag`` encode a run's block messages straight into one buffer kept from bag to bag
(:mod:`rig_sim.bag.buffers`), from which the mcap writer takes them. Measured in docs/logs.md ("Performance").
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

import numpy as np
from mcap.writer import LIBRARY_IDENTIFIER as MCAP_LIBRARY
from mcap.writer import IndexType
from mcap.writer import Writer as McapWriter

from rig_sim.bag import buffers, qos, serde, typesys
from rig_sim.bag.bagmeta import METADATA_VERSION, ROS_DISTRO, metadata_map, metadata_text
from rig_sim.bag.bagmeta import dump as _dump  # noqa: F401  (tests compare the filled text with a whole dump)
from rig_sim.bag.bagmeta import yaml_text as _yaml_text
from rig_sim.bag.compression import METHODS, ZSTD, ZSTD_LEVEL, parse_compression
from rig_sim.bag.directfile import DirectFile
from rig_sim.bag.metafile import MetadataFile

__all__ = ["METADATA_VERSION", "ROS_DISTRO", "ZSTD_LEVEL", "BagExistsError", "BagWriter", "metadata_map",
           "parse_compression"]

LIBRARY = f"rig_sim.bag; {MCAP_LIBRARY}"


class BagExistsError(FileExistsError):
    """The output bag exists and overwriting was not asked for."""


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
        self._file = DirectFile(self.mcap_path, fsync)
        self._writer = McapWriter(
            self._file, chunk_size=chunk_size, compression=METHODS[method],  # type: ignore[arg-type]
            index_types=IndexType.ALL, repeat_channels=True, repeat_schemas=True, use_chunking=True,
            use_statistics=True, use_summary_offsets=True,
            enable_data_crcs=True,  # the Data End CRC: the reader detects changed non-chunk records too
        )
        self._writer.start(profile="ros2", library=LIBRARY)
        text = self._metadata_text()
        self._writer.add_metadata("rosbag2", {"serialized_metadata": text})
        self._meta = MetadataFile(self.path, fsync)
        self._meta.write(text)
        self._meta.pos = self._file.pos
        self._file.before_write = self._prepare_metadata
        self._last_pos = self._file.pos
        self._last_chunk_time = time.monotonic()

    @contextmanager
    def _locked(self) -> Iterator[None]:
        """The writer's lock, with the zstd level of this bag set for the mcap writer's chunk compression."""
        with self._lock:
            ZSTD.local.level = self.zstd_level
            try:
                yield
            except OSError as exc:
                if self._io_error is None and not self._closed:
                    self._io_error = exc
                self._meta.discard()  # its write did not complete: the text on disk stays
                raise
            finally:
                ZSTD.local.level = None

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
            profiles, text = qos.profiles_and_text(name, qos_profiles)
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
            # counted first: a chunk the mcap writer finishes in add_message holds it (see MetadataFile.prepare)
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
        buf = buffers.take(sum(sizes))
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
            buffers.give_back(buf)

    def _maybe_flush_by_time(self) -> None:
        if self._file.pos != self._last_pos:  # the mcap writer just wrote a chunk
            self._after_write()
        elif self.flush_interval is not None and time.monotonic() - self._last_chunk_time > self.flush_interval:
            self._writer.flush()
            self._after_write()

    def _after_write(self) -> None:
        """After the mcap writer wrote to the file (a chunk, a metadata record): every message counted so far is in
        the file, so metadata.yaml gets these counts (:meth:`MetadataFile.commit`). When it cannot be written, the
        file is cut back to what the metadata.yaml on disk counts, and the bag takes nothing more."""
        self._last_chunk_time = time.monotonic()
        if self._file.pos == self._last_pos:
            return
        self._last_pos = self._file.pos
        try:
            self._meta.commit(self._file.pos)
        except OSError:
            self._file.cut(self._meta.pos)
            self._last_pos = self._file.pos
            raise

    def _prepare_metadata(self) -> None:
        """Before the mcap writer writes to the file: every message counted so far is in the chunk (or record) being
        written, so metadata.yaml's next text, with these counts, is prepared now (:meth:`MetadataFile.prepare`)."""
        self._meta.prepare((self._count, len(self.topics)), self._metadata_text)

    @property
    def metadata_writes(self) -> int:
        """metadata.yaml texts written while the bag grew (see :mod:`rig_sim.bag.metafile`), for benches."""
        return self._meta.writes

    @property
    def metadata_seconds(self) -> float:
        """CPU time [s] of the writing thread that those texts and their renames took."""
        return self._meta.seconds

    @property
    def durable_count(self) -> int:
        """Messages that the metadata.yaml on disk counts: all of them are in whole chunks of the MCAP file, so a
        SIGKILL of the process keeps them (the first ``durable_count`` messages written, in writing order)."""
        return self._meta.state[0]

    def flush_if_due(self) -> None:
        """Finish the chunk in progress when ``flush_interval`` has passed since the last one -- for a timer of a
        recording whose messages have paused (otherwise only the next message's write checks the interval)."""
        with self._locked():
            self._check_open()
            if self._count > self._meta.state[0]:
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

    def _span(self) -> tuple[int, int]:
        """(start [ns since the epoch], duration [ns]) of the messages written (0, 0 for none)."""
        return (self._start, self._end - self._start) if self._count else (0, 0)

    def bag_metadata(self) -> dict:
        """Return the rosbag2 ``BagMetadata`` map (version 9) for the current state of the bag."""
        start, duration = self._span()
        return metadata_map([(t.name, t.msgtype, t.qos_profiles, t.type_hash, t.count) for t in self.topics.values()],
                            [(self.mcap_name, start, duration, self._count)], self.custom_data, self.ros_distro)

    def _metadata_text(self) -> str:
        """``yaml.dump`` of :meth:`bag_metadata`, filled into its template (:func:`bagmeta.metadata_text`)."""
        start, duration = self._span()
        return metadata_text(list(self.topics.values()), self.mcap_name, start, duration, self._count,
                             self.custom_data, self.ros_distro)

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
            self._meta.write(text)

    def _metadata_after_failure(self) -> None:
        """metadata.yaml of a file that could not be finished: the counts of what it holds; if that cannot be
        written, the file is cut back to the size the metadata.yaml on disk describes (they agree either way)."""
        counted = self._count_from_file()
        try:
            if not counted:
                raise OSError("the file could not be read back")
            self._meta.write(self._metadata_text())
        except OSError:
            with contextlib.suppress(OSError):
                os.truncate(self.mcap_path, self._meta.pos)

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
        from rig_sim.bag.reindex import held

        try:
            infos, times, _ = held(self.mcap_path)
        except Exception:  # unreadable (not even the header): counts unknown, metadata.yaml left as at open
            return False
        counts = {name: info.count for name, info in infos.items()}
        for t in self.topics.values():
            t.count = counts.get(t.name, 0)
        self._count = sum(t.count for t in self.topics.values())
        self._start, self._end = (min(times), max(times)) if times else (2**63 - 1, 0)
        return True
