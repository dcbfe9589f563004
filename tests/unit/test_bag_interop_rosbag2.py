"""A bag laid out as Jazzy's rosbag2 MCAP plugin writes it (tests/fixtures_rosbag2.py): our reader, rosbags,
mcap_ros2, ``analysis unblock`` and the player all handle it; foreign types are skipped with one warning."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Chunk, Header
from mcap.stream_reader import StreamReader

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from fixtures_rosbag2 import LATENCY_NS, LIBRARY, MOCAP, UNKNOWN, write_rosbag2_bag

from analysis.reader import BagError, open_bag

ROOT = Path(__file__).resolve().parents[2]
FOREIGN = {"/mocap/rigid_bodies": MOCAP, "/vendor/status": UNKNOWN}


@pytest.fixture(scope="module")
def fixture(tmp_path_factory):
    """(bag directory, topics written)."""
    path = tmp_path_factory.mktemp("r2") / "jazzy_bag"
    return path, {t.name: t for t in write_rosbag2_bag(path)}


def test_fixture_has_rosbag2s_layout(fixture) -> None:
    path, topics = fixture
    mcap_file = path / "jazzy_bag_0.mcap"
    with open(mcap_file, "rb") as f:
        records = list(StreamReader(f, skip_magic=False, emit_chunks=True).records)
    header = next(r for r in records if isinstance(r, Header))
    assert (header.profile, header.library) == ("ros2", LIBRARY)
    chunks = [r for r in records if isinstance(r, Chunk)]
    assert chunks and all(c.compression == "" and c.uncompressed_crc == 0 for c in chunks)
    with open(mcap_file, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()  # the summary CRC checks
        assert {s.name: s.encoding for s in summary.schemas.values()}[UNKNOWN] == "unknown"
        empty = next(s for s in summary.schemas.values() if s.name == "std_msgs/msg/Empty")
        assert empty.data == b"" and empty.encoding == "ros2msg"
        rosbag2 = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        assert len(rosbag2) == 2  # at open and at close
        for m in reader.iter_messages():
            assert m[2].sequence == 0 and m[2].publish_time == m[2].log_time - LATENCY_NS
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert list(meta)[:3] == ["version", "storage_identifier", "duration"] and meta["version"] == 9
    assert meta["message_count"] == sum(len(t.messages) for t in topics.values())


def _check_reader(path: Path, topics: dict) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a rosbag2 bag is valid MCAP: no warning
        with open_bag(path, strict=True) as bag:
            assert {n: (i.type, i.count) for n, i in bag.topics.items()} == {
                n: (t.type, len(t.messages)) for n, t in topics.items()}
            assert "durability: transient_local" in bag.topics["/rig/test"].qos
            assert bag.decodable("/mocap/rigid_bodies")  # from the definition stored in the bag
            assert not bag.decodable("/vendor/status")
            for name, t in topics.items():
                if name == "/vendor/status":
                    with pytest.raises(BagError, match="cannot be decoded"):
                        bag.read(name)
                    continue
                got = list(bag.read_messages(name))
                assert [r.log_time for r in got] == [m[0] for m in t.messages], name
                assert [r.publish_time for r in got] == [m[0] - LATENCY_NS for m in t.messages], name
                for r, (_, _, expected) in zip(got, t.messages, strict=True):
                    np.testing.assert_equal(r.msg, expected, err_msg=name)
            s = bag.read("/rig/actuator_state")  # blocks expanded per sample
            assert len(s) == 600 and np.array_equal(s.index, np.arange(600))
            assert bag.test_description()["test_id"] == "step-20261212T200000"
            assert set(bag.read_many()) == set(topics) - {"/vendor/status"}


def test_our_reader_reads_every_topic_type_count_and_value(fixture) -> None:
    _check_reader(*fixture)


@pytest.mark.parametrize(("compression", "files"), [("zstd", 1), ("none", 2), ("zstd", 3)])
def test_our_reader_reads_zstd_and_split_rosbag2_bags(tmp_path, compression: str, files: int) -> None:
    """rosbag2's zstd_fast preset (zstd chunks, no chunk CRC) and a recording split by --max-bag-size."""
    path = tmp_path / "split"
    topics = {t.name: t for t in write_rosbag2_bag(path, compression=compression, files=files)}
    assert len(list(path.glob("*.mcap"))) == files
    _check_reader(path, topics)
    with open(path / f"split_{files - 1}.mcap", "rb") as f:
        assert {c.compression for c in make_reader(f).get_summary().chunk_indexes} == {
            "zstd" if compression == "zstd" else ""}


def test_rosbags_and_mcap_ros2_read_the_fixture(fixture, tmp_path) -> None:
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    path, topics = fixture
    # rosbags 0.11 cannot open a bag with a schema of encoding 'unknown' (rosbag2 writes it for a type it has
    # no definition of): KeyError in rosbags/rosbag2/storage_mcap.py get_msgdef. When this stops raising,
    # drop the second fixture.
    with pytest.raises(KeyError, match="unknown"), AnyReader([path]):
        pass
    path2 = tmp_path / "no_unknown"
    write_rosbag2_bag(path2, unknown=False)
    with AnyReader([path2]) as reader:
        assert {c.topic: (c.msgtype, c.msgcount) for c in reader.connections} == {
            n: (t.type, len(t.messages)) for n, t in topics.items() if n != "/vendor/status"}
        decoded = {}
        for conn, _, raw in reader.messages():
            decoded.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    assert [m.frame_number for m in decoded["/mocap/rigid_bodies"]] == list(range(1000, 1006))
    assert decoded["/chatter"][2].data == "hello 2 \u00e9" and len(decoded["/heartbeat"]) == 4
    counts: dict[str, int] = {}
    with open(path / "jazzy_bag_0.mcap", "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _, msg in r.iter_decoded_messages(
                topics=[n for n in topics if n != "/vendor/status"]):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if schema.name == MOCAP:
                assert msg.rigidbodies[1].markers[2].marker_name == "m12"
    assert counts == {n: len(t.messages) for n, t in topics.items() if n != "/vendor/status" and t.messages}


def test_unblock_copies_the_known_types_and_skips_the_foreign(fixture, tmp_path) -> None:
    path, topics = fixture
    from analysis.cli import main as analysis_main

    out = tmp_path / "samples"
    # in this process, every warning recorded (as -W always would print it): the command says each foreign type
    # once; a warning's one-line form on stderr is test_trust2_cli's (its own process)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert analysis_main(["unblock", str(path), str(out)]) == 0
    said = [str(w.message) for w in caught]
    for topic, msgtype in FOREIGN.items():
        assert sum(f"topic {topic}: type {msgtype} is not known here" in m for m in said) == 1, said
    with open_bag(out) as b:
        assert {n: i.count for n, i in b.topics.items()} == {
            "/rig/actuator_state": 600, "/rig/test": 1, "/chatter": 5, "/heartbeat": 4, "/rig/status": 0}
        np.testing.assert_array_equal(b.read("/rig/actuator_state").index, np.arange(600))
        assert [r.msg for r in b.read_messages("/chatter")] == [m[2] for m in topics["/chatter"].messages]


def test_writer_metadata_yaml_readable_with_shared_qos_maps(tmp_path) -> None:
    from rig_sim.bag import BagWriter

    inf = {"sec": 9223372036, "nsec": 854775807}  # one dict used three times, as Python code naturally does
    q = [{"history": "unknown", "depth": 0, "reliability": "reliable", "durability": "volatile", "deadline": inf,
          "lifespan": inf, "liveliness": "automatic", "liveliness_lease_duration": inf,
          "avoid_ros_namespace_conventions": False}]
    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/a", "std_msgs/msg/String", q)
        w.add_topic("/b", "std_msgs/msg/String", q)
        w.write_message("/a", {"data": "x"}, 1)
    yaml.safe_load((tmp_path / "b" / "metadata.yaml").read_text())
