"""A bag laid out as ``ros2 bag record -s mcap`` on Jazzy writes it, for the interoperability tests.

No real Jazzy recording is kept in the repository, so :func:`write_rosbag2_bag` reproduces one with the
``mcap`` library's :class:`~mcap.writer.Writer`, following what rosbag2 0.26 (Jazzy) does -- read from
ros2/rosbag2's ``rosbag2_storage_mcap/src/mcap_storage.cpp``, ``rosbag2_cpp`` (sequential writer, local
message definition source) and ``rosbag2_storage`` (metadata YAML), branch ``jazzy``, and the C++ mcap
library 1.3.0 it vendors (``mcap_vendor``):

* header profile ``ros2``, library ``libmcap 1.3.0``; chunked, **uncompressed** (rosbag2's default
  ``compression: None``), chunk size 768 KiB (the library's default), **chunk CRC 0** (rosbag2 sets
  ``noChunkCRC``), no data-section CRC; summary with schemas, channels, statistics, chunk / metadata indexes,
  summary offsets and its CRC; message indexes after every chunk;
* a Schema and its Channel are written (inside the chunk) just before the first message of the topic;
  schema ids 1.. in that order;
* schema encoding ``ros2msg`` with the complete definition: the type's .msg text as is, then each
  dependency after ``"\\n" + "=" * 80 + "\\nMSG: <pkg>/<Type>\\n"``; ``std_msgs/msg/Empty`` has a 0-byte
  schema; a type whose definition rosbag2 cannot find gets encoding ``unknown`` and empty data;
* channel message encoding ``cdr``, channel metadata ``offered_qos_profiles`` (YAML text of the QoS list as
  the Jazzy graph reports a publisher: ``history: unknown``, ``depth: 0``) and ``topic_type_hash``;
* messages with ``sequence`` 0, ``log_time`` = receive time, ``publish_time`` = send time (earlier);
* a ``rosbag2`` Metadata record (``serialized_metadata``: the bag metadata YAML) at open and again at close;
  ``metadata.yaml`` (version 9, rosbag2's key order) written after the file is closed.

The topics: our types (ActuatorState blocks, TestDescription), standard ones (``std_msgs/msg/String``,
``std_msgs/msg/Empty``), a type that is not installed here but has its full definition in the bag
(``mocap4r2_msgs/msg/RigidBodies``, made-up values) and one with schema encoding ``unknown``
(``vendor_msgs/msg/Status``). A topic that was recorded but never published
(``/rig/status``) has its schema and channel in the summary only, as libmcap writes it.
"""

from __future__ import annotations

import struct
import sys
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.records import Channel, Schema
from mcap.writer import CompressionType, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

sys.path.insert(0, str(Path(__file__).parent))
from bag_samples import ACTUATOR, block, sample_test_description

from rig_sim.bag import serde, typesys

SEP = "=" * 80 + "\n"
CHUNK_SIZE = 768 * 1024  # mcap C++ 1.3.0 DefaultChunkSize [bytes]
LIBRARY = "libmcap 1.3.0"
T0_NS = 1_765_400_000_000_000_000  # receive time of the first message [ns]
LATENCY_NS = 150_000  # publish -> receive [ns]

MARKER_MSG = "int8 USE_INDEX = 0\nint8 USE_NAME = 1\n\nint8 id_type\nint32 marker_index\nstring marker_name\n" \
             "geometry_msgs/Point translation\n"
RIGID_BODY_MSG = "string rigid_body_name\nmocap4r2_msgs/Marker[] markers\ngeometry_msgs/Pose pose\n"
RIGID_BODIES_MSG = "std_msgs/Header header\nuint32 frame_number\nmocap4r2_msgs/RigidBody[] rigidbodies\n"
HEADER_MSG = "# Standard metadata for higher-level stamped data types.\n\nbuiltin_interfaces/Time stamp\n" \
             "string frame_id\n"
TIME_MSG = "int32 sec\nuint32 nanosec\n"
POSE_MSG = "Point position\nQuaternion orientation\n"
POINT_MSG = "float64 x\nfloat64 y\nfloat64 z\n"
QUATERNION_MSG = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
#: the complete ros2msg definition rosbag2 stores for the mocap type (dependencies depth first, each once)
MOCAP_TEXT = RIGID_BODIES_MSG + "".join(
    f"\n{SEP}MSG: {name}\n{text}" for name, text in [
        ("std_msgs/Header", HEADER_MSG), ("builtin_interfaces/Time", TIME_MSG),
        ("mocap4r2_msgs/RigidBody", RIGID_BODY_MSG), ("mocap4r2_msgs/Marker", MARKER_MSG),
        ("geometry_msgs/Point", POINT_MSG), ("geometry_msgs/Pose", POSE_MSG),
        ("geometry_msgs/Quaternion", QUATERNION_MSG)])
MOCAP = "mocap4r2_msgs/msg/RigidBodies"
UNKNOWN = "vendor_msgs/msg/Status"


def _qos_list(durability: str) -> list[dict]:
    inf = {"sec": 9223372036, "nsec": 854775807}
    return [{"history": "unknown", "depth": 0, "reliability": "reliable", "durability": durability,
             "deadline": inf, "lifespan": inf, "liveliness": "automatic", "liveliness_lease_duration": inf,
             "avoid_ros_namespace_conventions": False}]


@dataclass
class Topic:
    """One recorded topic: type, definition (encoding, text), QoS durability, messages (log time, value)."""

    name: str
    type: str
    encoding: str
    text: str
    durability: str = "volatile"
    hash: str = ""
    messages: list[tuple[int, bytes, Any]] = field(default_factory=list)  # (log_time ns, CDR, decoded dict)


def _mocap_store():
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(RIGID_BODIES_MSG, MOCAP))
    store.register(get_types_from_msg(RIGID_BODY_MSG, "mocap4r2_msgs/msg/RigidBody"))
    store.register(get_types_from_msg(MARKER_MSG, "mocap4r2_msgs/msg/Marker"))
    return store


def _mocap(store, k: int, stamp_ns: int) -> tuple[bytes, dict]:
    """A RigidBodies message (made-up values) as CDR and as the dict our reader should give."""
    t = store.types
    bodies, expect = [], []
    for b in range(2):
        markers = [t["mocap4r2_msgs/msg/Marker"](id_type=0, marker_index=10 * b + m, marker_name=f"m{b}{m}",
                                                 translation=t["geometry_msgs/msg/Point"](x=0.1 * m, y=-0.2 * k,
                                                                                          z=1.5 + b))
                   for m in range(3)]
        pose = t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](x=k * 1e-3, y=b * 0.5, z=1.0),
                                           orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
        bodies.append(t["mocap4r2_msgs/msg/RigidBody"](rigid_body_name=f"wheel_{b}", markers=markers, pose=pose))
        expect.append({"rigid_body_name": f"wheel_{b}", "markers": [
            {"id_type": 0, "marker_index": 10 * b + m, "marker_name": f"m{b}{m}",
             "translation": {"x": 0.1 * m, "y": -0.2 * k, "z": 1.5 + b}} for m in range(3)],
            "pose": {"position": {"x": k * 1e-3, "y": b * 0.5, "z": 1.0},
                     "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}})
    sec, nsec = divmod(stamp_ns, 10**9)
    header = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id="map")
    msg = t[MOCAP](header=header, frame_number=1000 + k, rigidbodies=bodies)
    return bytes(store.serialize_cdr(msg, MOCAP)), {
        "header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": "map"}, "frame_number": 1000 + k,
        "rigidbodies": expect}


def rosbag2_topics(blocks: int = 6, n: int = 100, unknown: bool = True) -> list[Topic]:
    """The topics and messages of the fixture, in the order rosbag2 would create them (``unknown``: with the
    topic whose schema encoding is ``unknown``)."""
    ours = [Topic("/rig/test", "rig_interfaces/msg/TestDescription", "ros2msg",
                  typesys.schema_text("rig_interfaces/msg/TestDescription"), "transient_local"),
            Topic("/rig/actuator_state", ACTUATOR, "ros2msg", typesys.schema_text(ACTUATOR))]
    std = [Topic("/chatter", "std_msgs/msg/String", "ros2msg", typesys.schema_text("std_msgs/msg/String")),
           Topic("/heartbeat", "std_msgs/msg/Empty", "ros2msg", "")]
    mstore = _mocap_store()
    foreign = [Topic("/mocap/rigid_bodies", MOCAP, "ros2msg", MOCAP_TEXT, hash=mstore.hash_rihs01(MOCAP)),
               Topic("/vendor/status", UNKNOWN, "unknown", "")]
    for t in ours + std:
        t.hash = typesys.type_hash(t.type)
    test = sample_test_description()
    ours[0].messages.append((T0_NS, serde.encode(ours[0].type, test), test))
    dt = 1e-3
    for b in range(blocks):
        msg = block(ACTUATOR, b * n, n)
        ours[1].messages.append((T0_NS + round(((b + 1) * n - 1) * dt * 1e9) + 250_000, serde.encode(ACTUATOR, msg),
                                 msg))
    span = round(blocks * n * dt * 1e9)
    store = get_typestore(Stores.ROS2_JAZZY)
    for k in range(5):
        s = {"data": f"hello {k} \u00e9"}
        std[0].messages.append((T0_NS + (k + 1) * span // 6 + 11, bytes(store.serialize_cdr(
            store.types["std_msgs/msg/String"](**s), "std_msgs/msg/String")), s))
    for k in range(4):
        std[1].messages.append((T0_NS + (k + 1) * span // 5 + 13, bytes(store.serialize_cdr(
            store.types["std_msgs/msg/Empty"](), "std_msgs/msg/Empty")), {}))
    for k in range(6):
        log = T0_NS + k * span // 6 + 17
        foreign[0].messages.append((log, *_mocap(mstore, k, log - LATENCY_NS)))
    for k in range(3):
        foreign[1].messages.append((T0_NS + (k + 1) * span // 4 + 19, b"\x00\x01\x00\x00" + struct.pack("<I", k),
                                    None))
    return ours + std + (foreign if unknown else foreign[:1])


def _metadata(name: str, topics: list[Topic], parts: list[list[tuple[int, str]]]) -> dict:
    """rosbag2's BagMetadata (version 9) in its YAML key order after ``parts`` were written: the (log time,
    topic) of the messages of each file so far (the last part: the file being written)."""
    msgs = [m for p in parts for m in p]
    start = min((m[0] for m in msgs), default=0)
    duration = max((m[0] for m in msgs), default=0) - start

    def file_info(k: int, part: list[tuple[int, str]]) -> dict:
        t0 = min((m[0] for m in part), default=0)
        return {"path": f"{name}_{k}.mcap", "starting_time": {"nanoseconds_since_epoch": t0},
                "duration": {"nanoseconds": max((m[0] for m in part), default=0) - t0}, "message_count": len(part)}

    counts = {t.name: 0 for t in topics}
    for _, topic in msgs:
        counts[topic] += 1
    return {"version": 9, "storage_identifier": "mcap", "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start}, "message_count": len(msgs),
            "topics_with_message_count": [
                {"topic_metadata": {"name": t.name, "type": t.type, "serialization_format": "cdr",
                                    "offered_qos_profiles": _qos_list(t.durability),
                                    "type_description_hash": t.hash},
                 "message_count": counts[t.name]} for t in topics] if msgs else [],
            "compression_format": "", "compression_mode": "",
            "relative_file_paths": [f"{name}_{k}.mcap" for k in range(len(parts))],
            "files": [file_info(k, p) for k, p in enumerate(parts) if p],
            "custom_data": None, "ros_distro": "jazzy"}


class _NoAliases(yaml.SafeDumper):
    """yaml-cpp (rosbag2) never writes anchors/aliases, even for repeated values."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def _dump(doc: dict) -> str:
    return yaml.dump(doc, Dumper=_NoAliases, sort_keys=False, default_flow_style=False, allow_unicode=True)


def _patch_summary_crc(path: Path) -> None:
    """Write the footer's summary CRC (the writer computes it only together with the chunk CRCs, which
    rosbag2 leaves 0): CRC32 from the summary start through the footer's summary_offset_start field."""
    data = bytearray(path.read_bytes())
    footer = len(data) - 8 - (1 + 8 + 8 + 8 + 4)
    summary_start, = struct.unpack_from("<Q", data, footer + 9)
    crc = zlib.crc32(bytes(data[summary_start:footer + 1 + 8 + 8 + 8]))
    struct.pack_into("<I", data, footer + 25, crc)
    path.write_bytes(bytes(data))


def _summary_only(w: Writer, t: Topic) -> None:
    """Give ``w`` the schema and channel of a topic without messages for its summary only, as libmcap does
    (it writes a channel in the data section just before its first message; statistics count only written
    channels). The Python writer has no public call for this: its private maps are used (mcap 1.6.0)."""
    schemas, channels = w._Writer__schemas, w._Writer__channels  # private: see the docstring
    sid = len(schemas) + 1
    schemas[sid] = Schema(id=sid, name=t.type, encoding=t.encoding, data=t.text.encode())
    cid = len(channels) + 1
    channels[cid] = Channel(id=cid, topic=t.name, message_encoding="cdr", schema_id=sid, metadata=_channel_meta(t))


def _channel_meta(t: Topic) -> dict[str, str]:
    return {"offered_qos_profiles": _dump(_qos_list(t.durability)), "topic_type_hash": t.hash}


def write_rosbag2_bag(path: Path, blocks: int = 6, n: int = 100, unknown: bool = True, compression: str = "none",
                      files: int = 1) -> list[Topic]:
    """Write the fixture bag directory ``path`` (``<name>_<k>.mcap`` + ``metadata.yaml``); return its topics.

    ``compression``: ``"none"`` (rosbag2's default) or ``"zstd"`` (its ``zstd_fast`` preset: zstd chunks, still
    no chunk CRC); ``files``: split into that many files by message count, as ``--max-bag-size`` does (each
    file re-creates every topic; the ``rosbag2`` record is written when a file opens and when it closes)."""
    path.mkdir(parents=True)
    topics = rosbag2_topics(blocks, n, unknown)
    topics.insert(2, Topic("/rig/status", "rig_interfaces/msg/RigStatus", "ros2msg",
                           typesys.schema_text("rig_interfaces/msg/RigStatus"), "transient_local",
                           typesys.type_hash("rig_interfaces/msg/RigStatus")))  # recorded, never published
    by_time = sorted((log, i, t.name) for t in topics for i, (log, _, _) in enumerate(t.messages))
    named = {t.name: t for t in topics}
    per_file = -(-len(by_time) // files)
    parts: list[list[tuple[int, str]]] = []
    mode = {"none": CompressionType.NONE, "zstd": CompressionType.ZSTD}[compression]
    for k in range(files):
        batch = by_time[k * per_file:(k + 1) * per_file]
        mcap_file = path / f"{path.name}_{k}.mcap"
        with open(mcap_file, "wb") as f:
            w = Writer(f, chunk_size=CHUNK_SIZE, compression=mode, enable_crcs=False)
            w.start(profile="ros2", library=LIBRARY)
            parts.append([])
            w.add_metadata("rosbag2", {"serialized_metadata": _dump(_metadata(path.name, topics, parts))})
            channels: dict[str, int] = {}
            for log, i, name in batch:
                t = named[name]
                if name not in channels:  # schema and channel just before the topic's first message in the file
                    sid = w.register_schema(t.type, t.encoding, t.text.encode())
                    channels[name] = w.register_channel(name, "cdr", sid, _channel_meta(t))
                w.add_message(channels[name], log_time=log, data=t.messages[i][1], publish_time=log - LATENCY_NS,
                              sequence=0)
                parts[-1].append((log, name))
            for t in topics:
                if t.name not in channels:
                    _summary_only(w, t)
            w.add_metadata("rosbag2", {"serialized_metadata": _dump(_metadata(path.name, topics, parts))})
            w.finish()
        _patch_summary_crc(mcap_file)
    (path / "metadata.yaml").write_text(_dump({"rosbag2_bagfile_information": _metadata(path.name, topics, parts)}))
    return topics
