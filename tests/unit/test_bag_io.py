"""BagWriter output vs rosbags and mcap/mcap_ros2; our reader on our bags and on foreign / damaged ones."""

from __future__ import annotations

import shutil
import struct
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as Rosbag2Reader

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bag_samples import TOPICS, block, sample_test_description, value, write_sample_bag

from analysis.reader import BagError, BagWarning, open_bag
from rig_sim.bag import BagExistsError, BagWriter, serde, typesys

N, BLOCKS = 100, 20


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    path = tmp_path / "run"
    write_sample_bag(path, BLOCKS, N, chunk_size=64 * 1024)
    return path


def _mcap(path: Path) -> Path:
    return next(path.glob("*.mcap"))


# ------------------------------------------------------------------ layout, other readers
def test_layout_like_rosbag2(bag: Path) -> None:
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap" and meta["ros_distro"] == "jazzy"
    assert meta["relative_file_paths"] == ["run_0.mcap"] and meta["files"][0]["path"] == "run_0.mcap"
    assert meta["message_count"] == 1 + 3 * BLOCKS
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert topics["/rig/test"]["topic_metadata"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert topics["/suspension/sensors"]["message_count"] == BLOCKS
    assert topics["/suspension/sensors"]["topic_metadata"]["serialization_format"] == "cdr"
    assert topics["/suspension/sensors"]["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    with open(_mcap(bag), "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert yaml.safe_load(ch.metadata["offered_qos_profiles"])[0]["reliability"] == "reliable"
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"} and len(summary.chunk_indexes) > 3
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    assert records["rig_sim"]["test_id"] == "step-20261212T200000"
    assert yaml.safe_load(records["rig_sim"]["parameters"]) == {"k": 1.5, "n": [1, 2]}
    serialized = yaml.safe_load(records["rosbag2"]["serialized_metadata"])
    assert serialized["message_count"] == meta["message_count"] and serialized["version"] == 9


def test_schema_text_like_rosbag2() -> None:
    text = typesys.schema_text("rig_interfaces/msg/ActuatorState")
    raw = (typesys.interfaces_dir() / "msg" / "ActuatorState.msg").read_text()
    assert text.startswith(raw)  # rosbag2 stores the .msg file as is, comments included
    sections = [s.split("\n", 1)[0] for s in text.split("=" * 80 + "\nMSG: ")[1:]]
    # dependencies depth first, sorted per file, each once, named as written in the .msg
    assert sections == ["rig_interfaces/PostBlock", "std_msgs/Header", "builtin_interfaces/Time"]
    assert "\n\n" + "=" * 80 in text  # rosbag2 adds "\n" before each separator


def test_rosbags_reads_our_bag_with_the_bag_schemas(bag: Path) -> None:
    with AnyReader([bag]) as reader:  # types from the schemas stored in the bag, not from our typestore
        conns = {c.topic: c for c in reader.connections}
        assert {t: conns[t].msgtype for t in TOPICS} == TOPICS
        offered = conns["/rig/test"].ext.offered_qos_profiles[0]  # as rosbag2 records it from the Jazzy graph
        assert offered.depth == 0 and offered.durability.name == "TRANSIENT_LOCAL"
        seen = dict.fromkeys(TOPICS, 0)
        for conn, _, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/rig/test":
                assert msg.test_id == sample_test_description()["test_id"]
                continue
            k = seen[conn.topic]
            seen[conn.topic] += 1
            assert msg.first_index == k * N and msg.count == N
            if conn.topic == "/suspension/sensors":
                np.testing.assert_array_equal(msg.acc_seat, value("acc_seat", np.arange(k * N, (k + 1) * N)))
            if conn.topic == "/suspension/state":
                np.testing.assert_array_equal(msg.fl.theta, value("fl.theta", np.arange(k * N, (k + 1) * N)))
        assert seen == dict.fromkeys(TOPICS, BLOCKS)
    with Rosbag2Reader(bag) as reader:  # the plain rosbag2 reader: metadata.yaml + MCAP storage
        assert reader.message_count == 1 + 3 * BLOCKS


def test_mcap_ros2_decodes_every_type(bag: Path) -> None:
    with open(_mcap(bag), "rb") as f:
        counts: dict[str, int] = {}
        for schema, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            counts[schema.name] = counts.get(schema.name, 0) + 1
            if channel.topic == "/rig/actuator_state":
                assert len(msg.rr.flags) == N and msg.header.frame_id == "vehicle"
    assert counts == {"rig_interfaces/msg/TestDescription": 1, **{t: BLOCKS for t in TOPICS.values()}}


# ------------------------------------------------------------------ our reader
def _check_streams(path: Path, blocks: int = BLOCKS) -> None:
    with open_bag(path) as bag:
        assert bag.topics["/suspension/sensors"].count == blocks
        s = bag.read("/suspension/sensors")
        assert len(s) == blocks * N and s.blocks == blocks
        idx = np.arange(blocks * N)
        np.testing.assert_array_equal(s.index, idx)
        np.testing.assert_array_equal(s.fields["acc_seat"], value("acc_seat", idx))
        np.testing.assert_allclose(s.t - s.t[0], idx * 1e-3, atol=1e-6)
        assert s.t_ns[0] == 1_700_000_000_123_456_789 and s.t_ns[1] - s.t_ns[0] == 1_000_000
        assert np.all(s.log_time >= s.t_ns)
        st = bag.read("/suspension/state")
        np.testing.assert_array_equal(st["fl.theta"], value("fl.theta", idx))
        assert st["fl.geometry_model"].all() and not st["rl.geometry_model"].any()
        act = bag.read("/rig/actuator_state")
        assert act["rr.flags"].dtype == np.uint8 and act["fl.displacement"].shape == (blocks * N,)
        assert bag.test_description()["parameters_yaml"] == sample_test_description()["parameters_yaml"]
        assert bag.metadata["rig_sim"]["test_id"] == "step-20261212T200000"


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_reader_all_compressions(tmp_path: Path, compression: str) -> None:
    path = tmp_path / compression
    write_sample_bag(path, BLOCKS, N, chunk_size=32 * 1024, compression=compression)
    with open(_mcap(path), "rb") as f:
        assert {c.compression for c in make_reader(f).get_summary().chunk_indexes} == {
            "" if compression == "none" else compression
        }
    _check_streams(path)


def test_reader_selects_by_type_and_name(bag: Path) -> None:
    with open_bag(bag) as b:
        assert b.select(types="rig_interfaces/SensorFrame") == ["/suspension/sensors"]
        assert sorted(b.read_many(types=[typesys.BLOCK_TYPES[0], typesys.BLOCK_TYPES[2]])) == [
            "/rig/actuator_state",
            "/suspension/state",
        ]
        recs = list(b.read_messages("/rig/test"))
        assert len(recs) == 1 and recs[0].msg["seed"] == 3
        with pytest.raises(BagError, match="no topic"):
            b.read("/nope")


def test_truncated_mid_chunk(bag: Path) -> None:
    mcap_file = _mcap(bag)
    with open(mcap_file, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    cut_chunk = chunks[len(chunks) // 2]
    cut = cut_chunk.chunk_start_offset + cut_chunk.chunk_length // 2
    data = mcap_file.read_bytes()
    mcap_file.write_bytes(data[:cut])
    with pytest.warns(BagWarning, match=rf"{mcap_file.name}.*truncated.*bytes") as rec:
        b = open_bag(bag)
    assert str(cut - cut_chunk.chunk_start_offset) in str(rec[0].message)
    with b:
        s = b.read("/suspension/sensors")
    with open_bag_quiet(bag) as b:
        n_complete = sum(1 for _ in b.read_messages())
    assert n_complete > 0
    expected_blocks = s.blocks
    assert expected_blocks >= 1 and len(s) == expected_blocks * N
    np.testing.assert_array_equal(s.fields["acc_seat"], value("acc_seat", np.arange(len(s))))
    with pytest.raises(BagError, match="truncated"):
        open_bag(bag, strict=True)


def open_bag_quiet(path: Path):
    with pytest.warns(BagWarning):
        return open_bag(path)


def test_metadata_yaml_missing_or_corrupt(bag: Path) -> None:
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed")
    with pytest.warns(BagWarning, match="metadata.yaml: unreadable"):
        _check_streams(bag)
    (bag / "metadata.yaml").unlink()
    with pytest.warns(BagWarning, match="no metadata.yaml"):
        _check_streams(bag)
    _check_streams(_mcap(bag))  # a lone .mcap file


def test_corrupt_input_raises_naming_the_file(bag: Path, tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match=r"bad\.mcap.*not an MCAP"):
        open_bag(bad)
    mcap_file = _mcap(bag)
    with open(mcap_file, "rb") as f:
        first = max(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_length)
    data = bytearray(mcap_file.read_bytes())
    mid = first.chunk_start_offset + first.chunk_length // 2
    data[mid : mid + 64] = bytes(64)  # damage the compressed records of a complete chunk
    mcap_file.write_bytes(bytes(data))
    with pytest.raises(BagError, match=rf"{mcap_file.name}.*chunk"):
        open_bag(bag).read_many()
    empty = tmp_path / "emptydir"
    empty.mkdir()
    with pytest.raises(BagError, match="emptydir"), pytest.warns(BagWarning):
        open_bag(empty)


def test_refuses_to_overwrite(bag: Path, tmp_path: Path) -> None:
    with pytest.raises(BagExistsError):
        BagWriter(bag)
    BagWriter(bag, overwrite=True).close()
    assert open_bag(bag).topics == {}
    other = tmp_path / "not_a_bag"
    other.mkdir()
    (other / "precious.txt").write_text("keep me")
    with pytest.raises(BagExistsError, match="not a bag"):
        BagWriter(other, overwrite=True)
    assert (other / "precious.txt").exists()


# ------------------------------------------------------------------ foreign bags
def test_bag_written_by_rosbags_with_a_foreign_type(tmp_path: Path) -> None:
    """sensor_msgs/Imu + our SensorFrame written by rosbags' own Writer (another implementation)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typesys.typestore()
    Imu = store.types["sensor_msgs/msg/Imu"]
    Vec = store.types["geometry_msgs/msg/Vector3"]
    Quat = store.types["geometry_msgs/msg/Quaternion"]
    Hdr = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    path = tmp_path / "rosbags_bag"
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        imu = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=store)
        frames = w.add_connection("/suspension/sensors", "rig_interfaces/msg/SensorFrame", typestore=store)
        for i in range(50):
            m = Imu(
                Hdr(Time(10 + i, 0), "imu"),
                Quat(0.0, 0.0, 0.0, 1.0),
                np.eye(3).ravel() * i,
                Vec(0.0, 0.0, 0.1 * i),
                np.zeros(9),
                Vec(0.0, 0.0, 9.81 + i),
                np.zeros(9),
            )
            w.write(imu, (10 + i) * 10**9 + 5, bytes(store.serialize_cdr(m, "sensor_msgs/msg/Imu")))
        for b in range(5):
            w.write(
                frames,
                (b + 1) * 10**8,
                serde.encode("rig_interfaces/msg/SensorFrame", block("rig_interfaces/msg/SensorFrame", b * N, N)),
            )
    with open_bag(path) as bag:
        assert bag.topics["/imu"].type == "sensor_msgs/msg/Imu" and bag.topics["/imu"].count == 50
        s = bag.read("/imu")
        np.testing.assert_array_equal(s.fields["linear_acceleration.z"], 9.81 + np.arange(50))
        np.testing.assert_array_equal(s.t, 10.0 + np.arange(50))
        assert s.fields["orientation_covariance"].shape == (50, 9)
        assert list(s.fields["header.frame_id"][:2]) == ["imu", "imu"]
        f = bag.read("/suspension/sensors")
        np.testing.assert_array_equal(f.fields["acc_cg"], value("acc_cg", np.arange(5 * N)))


def _rosbag2_like_mcap(path: Path) -> None:
    """An MCAP file shaped like rosbag2_storage_mcap writes it (not byte-faithful: see docs/logs.md).

    libmcap-style library string, uncompressed chunks without CRC (rosbag2's defaults), channel metadata
    ``offered_qos_profiles`` + ``topic_type_hash``, a schema with encoding ``unknown`` and empty data for
    a type without definition, a ``rosbag2`` metadata record.
    """
    store = typesys.typestore()
    with open(path, "wb") as f:
        w = McapWriter(f, compression=CompressionType.NONE, enable_crcs=False, chunk_size=4096)
        w.start(profile="ros2", library="libmcap 1.4.0")
        unknown = w.register_schema("vendor_msgs/msg/Secret", "unknown", b"")
        clock_text = typesys.schema_text("rosgraph_msgs/msg/Clock").encode()
        clock = w.register_schema("rosgraph_msgs/msg/Clock", "ros2msg", clock_text)
        qos = "- history: keep_last\n  depth: 10\n  reliability: reliable\n"
        c1 = w.register_channel("/secret", "cdr", unknown, {"offered_qos_profiles": qos, "topic_type_hash": ""})
        clock_hash = typesys.type_hash("rosgraph_msgs/msg/Clock")
        c2 = w.register_channel("/clock", "cdr", clock, {"offered_qos_profiles": qos, "topic_type_hash": clock_hash})
        Clock = store.types["rosgraph_msgs/msg/Clock"]
        Time = store.types["builtin_interfaces/msg/Time"]
        for i in range(300):
            w.add_message(c1, i * 1000, b"\x00\x01\x00\x00" + struct.pack("<d", i), i * 1000)
            w.add_message(
                c2, i * 1000, bytes(store.serialize_cdr(Clock(Time(i, 500)), "rosgraph_msgs/msg/Clock")), i * 1000
            )
        w.add_metadata("rosbag2", {"serialized_metadata": "version: 9\nros_distro: jazzy\n"})
        w.finish()


def test_rosbag2_like_file_with_unknown_schema(tmp_path: Path) -> None:
    path = tmp_path / "recorded"
    path.mkdir()
    _rosbag2_like_mcap(path / "recorded_0.mcap")
    with pytest.warns(BagWarning, match="no metadata.yaml"):
        bag = open_bag(path)
    with bag:
        assert bag.topics["/secret"].schema_encoding == "unknown" and bag.topics["/secret"].count == 300
        clock = bag.read("/clock")  # the unknown schema is ignored unless asked for
        np.testing.assert_array_equal(clock.fields["clock.sec"], np.arange(300))
        assert set(bag.read_many()) == {"/clock"}
        with pytest.raises(BagError, match=r"/secret.*cannot be decoded.*unknown"):
            bag.read("/secret")
        assert bag.metadata["rosbag2"]["serialized_metadata"].startswith("version: 9")
    with pytest.raises(KeyError, match="unknown"):  # what rosbags does with the same file (ROS_ENV.md item 7)
        shutil.copy(path / "recorded_0.mcap", tmp_path / "x.mcap")
        with AnyReader([path / "recorded_0.mcap"]) as r:
            list(r.messages())


# ------------------------------------------------------------------ libraries, duplicates, corruption
def _streams(path: Path) -> dict:
    with open_bag(path) as bag:
        out = {}
        for topic, s in bag.read_many().items():
            out[topic] = (s.t_ns.tolist(), s.index.tolist(), {k: v.tolist() for k, v in s.fields.items()})
        return out


def test_bag_written_by_rosbags_reads_equal_to_ours(bag: Path, tmp_path: Path) -> None:
    """The same messages written by rosbags' rosbag2 MCAP writer (another implementation) read back equal."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typesys.typestore()
    path = tmp_path / "by_rosbags"
    with open_bag(bag) as ours, Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {t: w.add_connection(t, i.type, typestore=store) for t, i in ours.topics.items()}
        for topic, log_time, _, data in ours.raw_messages(list(ours.topics)):
            obj = store.deserialize_cdr(data, ours.topics[topic].type)  # re-encoded by rosbags' own serializer
            w.write(conns[topic], log_time, bytes(store.serialize_cdr(obj, ours.topics[topic].type)))
    theirs = _streams(path)  # rosbags writes metadata.yaml too (ros_distro "rosbags")
    assert theirs == _streams(bag) and len(theirs) == 4  # three block streams and /rig/test
    with open_bag(path) as b, open_bag(bag) as o:
        assert repr(b.test_description()) == repr(o.test_description())
        counts = {t: (i.type, i.count) for t, i in o.topics.items()}
        assert {t: (i.type, i.count) for t, i in b.topics.items()} == counts


def test_clean_bag_reads_without_warning(bag: Path) -> None:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", BagWarning)
        _check_streams(bag)


def test_empty_type_decodes(tmp_path: Path) -> None:
    """std_msgs/msg/Empty as rosbag2 writes it: schema encoding ros2msg with 0 bytes -> a type without fields."""
    path = tmp_path / "empty.mcap"
    with open(path, "wb") as f:
        w = McapWriter(f)
        w.start(profile="ros2", library="libmcap 1.4.0")
        sid = w.register_schema("std_msgs/msg/Empty", "ros2msg", b"")
        cid = w.register_channel("/heartbeat", "cdr", sid)
        for i in range(4):
            w.add_message(cid, i * 10**9, b"\x00\x01\x00\x00\x00", i * 10**9)
        w.finish()
    with open_bag(path) as bag:
        assert bag.topics["/heartbeat"].type == "std_msgs/msg/Empty"
        assert [r.msg for r in bag.read_messages("/heartbeat")] == [{}] * 4
        s = bag.read_many()["/heartbeat"]  # not skipped
        assert len(s) == 4 and s.fields == {} and list(s.t_ns) == [0, 10**9, 2 * 10**9, 3 * 10**9]


def test_duplicated_chunk_is_read_once(bag: Path) -> None:
    mcap_file = _mcap(bag)
    with open(mcap_file, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    c = chunks[1]
    data = mcap_file.read_bytes()
    copy = data[c.chunk_start_offset : c.chunk_start_offset + c.chunk_length + c.message_index_length]
    at = chunks[3].chunk_start_offset
    reference = _streams(bag)
    mcap_file.write_bytes(data[:at] + copy + data[at:])
    with pytest.warns(BagWarning, match=rf"chunk at offset {at} is an exact copy of the chunk at offset "
                                        rf"{c.chunk_start_offset}"):
        assert _streams(bag) == reference


def test_republished_blocks_are_removed_with_a_warning(tmp_path: Path) -> None:
    """A publisher that restarts and sends blocks again: each sample index once (the first), count and range warned."""
    path = tmp_path / "restart"
    typ = TOPICS["/suspension/sensors"]
    with BagWriter(path, chunk_size=4096) as w:
        w.add_topic("/suspension/sensors", typ)
        for b in [0, 1, 2, 3, 2, 3, 4]:  # blocks 2 and 3 sent twice, later (another log time)
            first = block(typ, b * N, N)
            w.write_message("/suspension/sensors", first, 10**9 + len(w.topics) * 0 + b * 10**8 + w.message_count)
    with pytest.warns(BagWarning, match=rf"/suspension/sensors: {2 * N} duplicate samples \(sample indices "
                                        rf"{2 * N}\.\.{4 * N - 1}\) removed"):
        with open_bag(path) as b:
            s = b.read("/suspension/sensors")
    np.testing.assert_array_equal(s.index, np.arange(5 * N))
    np.testing.assert_array_equal(s["acc_seat"], value("acc_seat", np.arange(5 * N)))
    assert s.blocks == 7


def test_mid_file_corruption_is_an_error_not_a_truncation(bag: Path) -> None:
    mcap_file = _mcap(bag)
    with open(mcap_file, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    data = bytearray(mcap_file.read_bytes())
    mid = chunks[2]
    pos = mid.chunk_start_offset + mid.chunk_length - 20  # inside the compressed records of a complete chunk
    data[pos] ^= 0x10
    mcap_file.write_bytes(bytes(data))
    for strict in (False, True):
        with pytest.raises(BagError, match=rf"chunk at offset {mid.chunk_start_offset}.*(CRC|decompress)"):
            open_bag(bag, strict=strict)
    # the same damage in the last chunk of an unfinished file (nothing after it): the tail is skipped, with a warning
    data[pos] ^= 0x10  # undo
    last = chunks[-1]
    cut = bytearray(data[: last.chunk_start_offset + last.chunk_length])
    cut[last.chunk_start_offset + last.chunk_length - 20] ^= 0x10
    mcap_file.write_bytes(bytes(cut))
    with pytest.warns(BagWarning, match="last record of an unfinished file"):
        with open_bag(bag) as b:
            assert 0 < b.read("/suspension/sensors").blocks < BLOCKS  # all but the damaged last chunk's blocks


def test_compression_levels_and_errors(tmp_path: Path) -> None:
    from rig_sim.bag.writer import ZSTD_LEVEL, parse_compression

    assert parse_compression("zstd") == ("zstd", ZSTD_LEVEL) and parse_compression("zstd:9") == ("zstd", 9)
    for bad in ("zstd:99", "lz4:1", "gzip", "zstd:x"):
        with pytest.raises(ValueError, match="allowed 'zstd'"):
            BagWriter(tmp_path / bad.replace(":", "_"), compression=bad)
    sizes = {}
    for spec in ("zstd:1", "zstd:19"):
        write_sample_bag(tmp_path / spec.replace(":", "_"), 5, N, compression=spec)
        sizes[spec] = _mcap(tmp_path / spec.replace(":", "_")).stat().st_size
        _check_streams(tmp_path / spec.replace(":", "_"), blocks=5)
    assert sizes["zstd:19"] < sizes["zstd:1"]  # the level reaches the compressor


def test_metadata_written_at_open_and_close(bag: Path) -> None:
    with open(_mcap(bag), "rb") as f:
        records = [m for m in make_reader(f).iter_metadata() if m.name == "rosbag2"]
    assert len(records) == 2  # as rosbag2: update_metadata at open and at close
    first, last = (yaml.safe_load(r.metadata["serialized_metadata"]) for r in records)
    assert first["message_count"] == 0 and last["message_count"] == 1 + 3 * BLOCKS
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta == last


def test_metadata_text_is_one_yaml_dump(tmp_path: Path) -> None:
    """The writer's metadata text (a template per bag shape, numbers and name filled in) is exactly PyYAML's dump
    of the whole map: no topics, each added topic with counts, odd custom data, names YAML must quote."""
    from rig_sim import topics
    from rig_sim.bag import writer as bag_writer

    for name, custom in [("b", {"note": "a: b, c #d", "n": "1"}), ("-x y", {}), ("2026-12-19", {"k": "é"}),
                         ("true", None), ("run_12.5", {"": "'"})]:
        with bag_writer.BagWriter(tmp_path / name, custom_data=custom) as bag:
            assert bag._metadata_text() == bag_writer._dump(bag.bag_metadata())  # no topics: []
            for i, topic in enumerate(topics.RECORDED):
                bag.add_topic(topic, topics.RECORDED[topic][0])
                bag.topics[topic].count = 7 * i
                bag._count, bag._start, bag._end = 7 * i + 1, 10**18 + i, 10**18 + 10**9 * i
                assert bag._metadata_text() == bag_writer._dump(bag.bag_metadata()), (name, topic)
            bag._count = 0
        text = (tmp_path / name / "metadata.yaml").read_text()
        assert yaml.safe_load(text)["rosbag2_bagfile_information"]["relative_file_paths"] == [f"{name}_0.mcap"]


@pytest.mark.parametrize("path", ["numpy codec", "rosbags object"])
def test_block_rule_wrong_length_skipped_empty_left_out(tmp_path: Path, path: str, monkeypatch) -> None:
    """One rule for both decode paths: an array of another length than ``count`` skips its block (one warning),
    an empty array is a field not recorded (left out)."""
    from rig_sim import streams
    from rig_sim.bag import decoders

    n = 10
    rng = np.random.default_rng(1)
    chans = {c: rng.normal(size=3 * n) for c in streams.SENSOR_CHANNELS}
    chans["disp_strut_fr"] = np.empty(0)  # not recorded
    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/suspension/sensors", "rig_interfaces/msg/SensorFrame")
        for k in range(3):
            blk = {c: (v[k * n : (k + 1) * n] if v.size else v) for c, v in chans.items()}
            if k == 1:
                blk["acc_seat"] = blk["acc_seat"][:5]  # wrong length: block 1 is skipped
            w.write_message("/suspension/sensors", streams.sensor_frame_dict(10**9, k * n, 1e-3, blk), 10**9 + k)
    if path == "rosbags object":
        monkeypatch.setattr(decoders.Codec, "block_codec", lambda self, msgtype: None)
        decoders.DECODER_CACHE.clear()
    try:
        with open_bag(tmp_path / "b") as bag, pytest.warns(BagWarning, match="field acc_seat has 5 samples, count "
                                                                               "is 10: block skipped"):
            s = bag.read("/suspension/sensors")
    finally:
        decoders.DECODER_CACHE.clear()
    assert list(s.index) == [*range(n), *range(2 * n, 3 * n)] and s.blocks == 2
    assert "disp_strut_fr" not in s.fields
    np.testing.assert_array_equal(s["acc_cg"], np.r_[chans["acc_cg"][:n], chans["acc_cg"][2 * n :]])


def test_a_failed_write_leaves_the_bag_truncated_and_counted_from_the_file(tmp_path: Path) -> None:
    """Disk full in the middle of a chunk, then room again: the bag takes no more messages and is not finished
    after the broken record (a summary behind half a chunk would be mid-file corruption: the whole bag a
    ``BagError``); close raises, metadata.yaml counts what the file holds, and the reader reads that prefix."""
    import errno
    import os

    from bag_samples import T0_NS

    topic, typ = next(iter(TOPICS.items()))
    w = BagWriter(tmp_path / "full", chunk_size=16 * 1024, flush_interval=None)
    w.add_topic(topic, typ)
    for b in range(5):
        w.write_message(topic, block(typ, b * N, N), T0_NS + b)
    w.flush()
    file = w._file
    real = file.write

    def disk_full(data: bytes | memoryview) -> int:  # half of the chunk reaches the disk, then ENOSPC
        view = memoryview(data)
        os.write(file.fd, view[: len(view) // 2])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    file.write = disk_full  # type: ignore[method-assign]
    with pytest.raises(OSError, match="No space left"):
        for b in range(5, 500):  # until the next chunk is written
            w.write_message(topic, block(typ, b * N, N), T0_NS + b)
    file.write = real  # type: ignore[method-assign]  # room again
    with pytest.raises(OSError, match="takes no more messages: an earlier write failed"):
        w.write_message(topic, block(typ, 0, N), T0_NS)
    with pytest.raises(OSError, match="not finished: an earlier write failed"):
        w.close()
    with pytest.warns(BagWarning, match="no footer"):
        with open_bag(tmp_path / "full") as bag:
            got = bag.read(topic)
            info = bag.info
    assert len(got) == 5 * N and np.all(np.diff(got.index) == 1)
    assert info["message_count"] == 5 and info["topics_with_message_count"][0]["message_count"] == 5
