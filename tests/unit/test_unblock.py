"""Unblocking a bag keeps every sample, its stamp and value; the result reads the same with the reader."""

from __future__ import annotations

import numpy as np

from analysis.reader import open_bag
from analysis.unblock import unblock
from rig_sim.engine.run import run_test
from rig_sim.model.params import load_vehicle
from rig_sim.recording import write_run_bag
from rig_sim.rig.description import TestSpec


def test_unblock_keeps_every_sample(tmp_path) -> None:
    spec = TestSpec(test_id="u", profile="step", duration=0.3, start_delay=0.05, model="corner")
    src = write_run_bag(run_test(spec, load_vehicle()), tmp_path / "blocks", 7_000_000_000, 50)
    counts = unblock(src, tmp_path / "samples")
    assert counts["/suspension/sensors"] == 301 and counts["/rig/test"] == 1
    with open_bag(src) as a, open_bag(tmp_path / "samples") as b:
        for topic in ("/rig/actuator_state", "/suspension/sensors", "/suspension/state"):
            x, y = a.read(topic), b.read(topic)
            assert y.blocks == len(y) == len(x) == 301
            np.testing.assert_array_equal(x.t_ns, y.t_ns)
            np.testing.assert_array_equal(x.index, y.index)
            assert x.fields.keys() == y.fields.keys()
            for name in x.fields:
                np.testing.assert_array_equal(x.fields[name], y.fields[name], err_msg=f"{topic} {name}")
        assert a.test_description() == b.test_description()
        assert b.metadata["rig_sim.test"] == a.metadata["rig_sim.test"]


def _sample(tmp_path):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from bag_samples import write_sample_bag

    write_sample_bag(tmp_path / "src", blocks=6, n=10, chunk_size=2000)
    return tmp_path / "src"


def test_truncated_or_corrupt_source_leaves_no_output(tmp_path) -> None:
    import pytest

    from analysis.cli import main
    from rig_sim.bag.reader import BagError

    src = _sample(tmp_path)
    mcap_file = src / "src_0.mcap"
    data = mcap_file.read_bytes()
    mcap_file.write_bytes(data[: len(data) * 2 // 3])  # an unfinished recording
    with pytest.raises(BagError, match="truncated"):
        unblock(src, tmp_path / "out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["src"]  # no output, no temporary left
    assert main(["unblock", str(src), str(tmp_path / "out")]) == 2  # the CLI: one line, exit 2 (bad input)
    assert not (tmp_path / "out").exists()


def test_bag_without_messages_is_an_error(tmp_path) -> None:
    import pytest

    from rig_sim.bag.reader import BagError
    from rig_sim.bag.writer import BagWriter

    with BagWriter(tmp_path / "empty") as w:
        w.add_topic("/suspension/sensors", "rig_interfaces/msg/SensorFrame")
    with pytest.raises(BagError, match="no message to unblock"):
        unblock(tmp_path / "empty", tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_foreign_type_is_skipped_with_a_warning(tmp_path) -> None:
    import pytest

    from rig_sim.bag.reader import BagWarning
    from rig_sim.bag.writer import BagWriter

    src = tmp_path / "mixed"
    with BagWriter(src) as w:
        w.add_topic("/mocap", "mocap4r2_msgs/msg/RigidBodies", schema_text="uint32 frame_number\n")
        w.write("/mocap", b"\x00\x01\x00\x00\x07\x00\x00\x00", 10)
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        w.write_message("/clock", {"clock": {"sec": 1, "nanosec": 2}}, 20)
    with pytest.warns(BagWarning, match="/mocap: type mocap4r2_msgs/msg/RigidBodies is not known here"):
        counts = unblock(src, tmp_path / "out")
    assert counts == {"/mocap": -1, "/clock": 1}
    with open_bag(tmp_path / "out") as b:
        assert set(b.topics) == {"/clock"} and b.read("/clock")["clock.sec"].tolist() == [1]
