"""write_run_bag (block streams encoded in place) writes the messages of encoding every block's dict, bit for bit."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from rig_sim import streams, topics
from rig_sim.bag import qos as bag_qos
from rig_sim.bag.writer import BagWriter
from rig_sim.engine.run import run_test
from rig_sim.model.params import load_vehicle
from rig_sim.recording import _ActuatorView, _block, status_dict, write_run_bag
from rig_sim.rig.description import TestSpec


def _reference(result, path: Path, start_ns: int, block_size: int, include, metadata=None) -> None:
    """The message-per-dict writer write_run_bag replaced (every block: dict -> write_message)."""
    spec = result.spec
    wanted = set(include) if include is not None else set(topics.RECORDED)
    period_ns = streams.period_ns(spec.sample_period)
    sp = spec.sample_period
    with BagWriter(path) as bag:
        for name, (msgtype, q) in topics.RECORDED.items():
            if name in wanted:
                bag.add_topic(name, msgtype, [bag_qos.offered(q)])
        desc = {**spec.to_dict(), "start_stamp": streams.time_dict(start_ns)}
        bag.write_metadata("rig_sim.test", streams.metadata_record(desc))
        for name, record in (metadata or {}).items():
            bag.write_metadata(name, streams.metadata_record(record))
        if topics.TEST in wanted:
            bag.write_message(topics.TEST, desc, start_ns)
        if topics.STATUS in wanted:
            first = "settling" if spec.start_delay > 0 else "running"
            bag.write_message(topics.STATUS, status_dict(first, f"test {spec.test_id} started: {spec.profile}, "
                                                         f"{spec.duration} s", spec.test_id, start_ns, 0, sp), start_ns)
        running_sent = spec.start_delay <= 0
        n = result.n
        for i0 in range(0, n, block_size):
            i1 = min(i0 + block_size, n)
            sl = slice(i0, i1)
            log_ns = start_ns + (i1 - 1) * period_ns
            if topics.ACTUATOR in wanted:
                bag.write_message(topics.ACTUATOR, streams.actuator_state_dict(
                    _ActuatorView(result, sl, i0, sp), start_ns), log_ns)
            if topics.CLOCK in wanted:
                bag.write_message(topics.CLOCK, {"clock": streams.time_dict(log_ns)}, log_ns)
            if topics.SENSORS in wanted:
                bag.write_message(topics.SENSORS, streams.sensor_frame_dict(start_ns, i0, sp,
                                                                            _block(result.sensors, sl)), log_ns)
            if topics.STATE in wanted:
                bag.write_message(topics.STATE, streams.suspension_state_dict(start_ns, i0, sp,
                                                                              _block(result.suspension, sl)), log_ns)
            if topics.STATUS in wanted and not running_sent and i1 * sp >= spec.start_delay:
                bag.write_message(topics.STATUS, status_dict("running", f"test {spec.test_id} running", spec.test_id,
                                                             log_ns, i1, sp), log_ns)
                running_sent = True
        if topics.STATUS in wanted:
            end_ns = start_ns + max(n - 1, 0) * period_ns
            bag.write_message(topics.STATUS, status_dict("finished", f"test {spec.test_id} completed", spec.test_id,
                                                         end_ns, n, sp), end_ns)


def _content(path: Path) -> tuple[list, dict, dict]:
    mcap = next(path.glob("*.mcap"))
    with open(mcap, "rb") as f:
        reader = make_reader(f)
        msgs = [(c.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data))
                for _, c, m in reader.iter_messages(log_time_order=False)]
        records = {m.name: m.metadata for m in reader.iter_metadata() if m.name != "rosbag2"}
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    meta.pop("relative_file_paths")
    meta["files"][0].pop("path")
    return msgs, records, meta


@pytest.fixture(scope="module")
def result():
    spec = TestSpec(test_id="b", profile="iso_shaping", road_class="C", speed=20.0, duration=1.2, start_delay=0.25,
                    model="corner", seed=3)
    return run_test(spec, load_vehicle())


@pytest.mark.parametrize(("block_size", "include"), [
    (50, None), (1, [topics.SENSORS, topics.CLOCK]), (37, None), (1000, None), (1201, None), (5000, None),
    (100, [topics.STATE, topics.STATUS]),
])
def test_same_messages_as_one_dict_per_block(result, tmp_path: Path, block_size: int, include) -> None:
    start = 1_765_000_000_123_000_000
    write_run_bag(result, tmp_path / "new", start, block_size, include=include, metadata={"s": {"a": 1}})
    _reference(result, tmp_path / "ref", start, block_size, include, metadata={"s": {"a": 1}})
    new, ref = _content(tmp_path / "new"), _content(tmp_path / "ref")
    assert len(new[0]) == len(ref[0]) and new[0] == ref[0]
    assert new[1] == ref[1] and new[2] == ref[2]


def test_lean_fields_and_many_groups(result, tmp_path: Path, monkeypatch) -> None:
    """Empty (not recorded) fields, and runs split into several reserve groups."""
    import rig_sim.recording as batch

    monkeypatch.setattr(batch, "_GROUP_BYTES", 20_000)
    empty = np.empty(0)
    susp = {k: (v if k == "heave" else empty) for k, v in result.suspension.items() if k in ("heave", "pitch", "roll")}
    for c in ("fl", "fr", "rl", "rr"):
        susp[c] = {k: (v if k in ("geometry_model", "zs") else empty) for k, v in result.suspension[c].items()}
    sensors = {k: (v if k in ("acc_strut_fl", "acc_seat") else empty) for k, v in result.sensors.items()}
    lean = dataclasses.replace(result, suspension=susp, sensors=sensors)
    include = [topics.TEST, topics.STATUS, topics.SENSORS, topics.STATE]
    write_run_bag(lean, tmp_path / "new", 10**18, 40, include=include)
    _reference(lean, tmp_path / "ref", 10**18, 40, include)
    new, ref = _content(tmp_path / "new"), _content(tmp_path / "ref")
    assert new == ref
    with open(next((tmp_path / "new").glob("*.mcap")), "rb") as f:
        assert len(make_reader(f).get_summary().chunk_indexes) >= 1


def test_full_vehicle(tmp_path: Path) -> None:
    """Full vehicle (rear corners without geometry: other per-corner scalars) in place == one dict per block."""
    spec = TestSpec(test_id="fv", profile="iso_shaping", road_class="C", speed=20.0, duration=0.5, start_delay=0.0,
                    model="full_vehicle", seed=5)
    res = run_test(spec, load_vehicle())
    write_run_bag(res, tmp_path / "new", 10**18, 64)
    _reference(res, tmp_path / "ref", 10**18, 64, None)
    assert _content(tmp_path / "new") == _content(tmp_path / "ref")
