"""Live recording (rig + suspension + recorder as processes) vs the batch bag, replay, and signals."""

from __future__ import annotations

import signal
import warnings
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")

import rosproc  # noqa: E402

STREAM_TOPICS = ("/rig/actuator_state", "/suspension/sensors", "/suspension/state")
BLOCK = 50


def _decoded(bag: Path, topic: str) -> list[dict]:
    from analysis.reader import open_bag

    with open_bag(bag) as b:
        return [r.msg for r in b.read_messages([topic])]


def _assert_same_messages(a: list[dict], b: list[dict], where: str) -> None:
    assert len(a) == len(b), f"{where}: {len(a)} vs {len(b)} messages"
    for i, (x, y) in enumerate(zip(a, b)):
        _assert_same(x, y, f"{where}[{i}]")


def _assert_same(x, y, where: str) -> None:
    if isinstance(x, dict):
        assert x.keys() == y.keys(), where
        for k in x:
            _assert_same(x[k], y[k], f"{where}.{k}")
    elif isinstance(x, np.ndarray):
        np.testing.assert_array_equal(x, y, err_msg=where)
    else:
        assert x == y, f"{where}: {x!r} != {y!r}"


def test_live_recording_equals_batch_and_replays(live_recording, ros_domain: int, tmp_path: Path) -> None:
    """The session's shared live recording (tests/live/conftest.py) equals the batch bag of the test it describes,
    message for message; both open with rosbags and mcap_ros2; replayed into a new suspension, its sensor frames
    come back."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    from analysis.reader import open_bag
    from rig_sim.engine.run import run_test
    from rig_sim.model.params import load_vehicle
    from rig_sim.recording import write_run_bag
    from rig_sim.rig.description import TestSpec

    live = live_recording.bag
    with open_bag(live) as bag:
        desc = bag.test_description()
        assert "rig_sim.test" in bag.metadata and "rig_sim.parameters.rig" in bag.metadata
        assert bag.metadata["rig_sim.parameters.rig"]["block_size"] == str(live_recording.block)
        assert bag.metadata["rig_sim.parameters.recorder"]["output"] == str(live)
    start_ns = desc["start_stamp"]["sec"] * 1_000_000_000 + desc["start_stamp"]["nanosec"]
    spec = TestSpec.from_dict({k: v for k, v in desc.items() if k != "start_stamp"})
    # the full vehicle (test_nodes_live runs the corner's live chain against offline)
    assert spec.test_id == live_recording.test_id and spec.n_samples == 2001 and spec.model == "full_vehicle"

    result = run_test(spec, load_vehicle())
    assert np.max(np.abs(result.sensors["acc_cg"])) > 0.5, "a 12.5 mm heave step must shake the body"
    batch = write_run_bag(result, tmp_path / "batch", start_ns, live_recording.block)
    for topic in (*STREAM_TOPICS, "/rig/test"):
        _assert_same_messages(_decoded(live, topic), _decoded(batch, topic), topic)
    assert sum(m["count"] for m in _decoded(live, "/suspension/sensors")) == 2001

    # both bags open with rosbags (types from the bags' own schemas) and with mcap + mcap-ros2-support
    for path in (live, batch):
        with AnyReader([path]) as reader:
            n = {c.topic: 0 for c in reader.connections}
            for conn, _, raw in reader.messages():
                reader.deserialize(raw, conn.msgtype)
                n[conn.topic] += 1
            assert n["/suspension/sensors"] == 41 and n["/rig/test"] == 1
        with open(next(path.glob("*.mcap")), "rb") as f:
            schemas = {s.name for s, *_ in make_reader(f, decoder_factories=[DecoderFactory()])
                       .iter_decoded_messages()}
            assert "rig_interfaces/msg/SuspensionState" in schemas

    # replay the live actuator stream into a fresh suspension node: the recorded sensor frames come back
    from rig_interfaces.msg import SensorFrame
    from rig_sim import topics
    from rig_sim.nodes import qos
    from rig_sim.nodes.convert import from_ros

    frames: list = []
    with rosproc.listener("replay_listener") as (node, executor):
        node.create_subscription(SensorFrame, topics.SENSORS, frames.append, qos.STREAM)
        susp = rosproc.start("suspension", {}, log=tmp_path / "replay-suspension.log")
        player = None
        try:
            rosproc.spin_until(executor, lambda: node.count_publishers(topics.SENSORS) >= 1, 30.0)
            player = rosproc.start("player", {"bag": str(live), "topics": ["/rig/test", "/rig/actuator_state"],
                                              "rate": 2.0, "wait_for_subscribers": 1}, log=tmp_path / "player.log")
            rosproc.spin_until(executor, lambda: sum(f.count for f in frames) >= 2001, 60.0)
        finally:
            rosproc.stop_all((susp, *([player] if player is not None else [])))
    replayed = [from_ros(f) for f in frames]
    _assert_same_messages(replayed, _decoded(live, "/suspension/sensors"), "replayed /suspension/sensors")


SIGNALS = {"ctrl-c": signal.SIGINT, "sigterm": signal.SIGTERM, "sigkill": signal.SIGKILL}


def test_recorder_signals_leave_a_readable_bag(ros_domain: int, tmp_path: Path) -> None:
    """SIGINT, SIGTERM and SIGKILL to a recorder ~3 s into a test: each leaves a readable bag, a gap-free prefix of
    the test from sample 0; SIGINT / SIGTERM close it cleanly (exit 0) with everything the recorder had taken in,
    a SIGKILL loses nothing it had reported written. One recorder per signal, all three in one chain and signalled
    at the same moment: each bag shows its own signal's behaviour, the chain starts once."""
    from analysis.reader import open_bag
    from rig_interfaces.msg import Progress
    from rig_sim import topics
    from rig_sim.nodes import qos

    test_id = "sig"
    names = {case: f"rec_{case.replace('-', '_')}" for case in SIGNALS}  # each its own node name: a consumer
    logs = {case: tmp_path / f"{name}.log" for case, name in names.items()}
    progress: dict[str, tuple[int, int]] = {}  # recorder -> (samples taken in, samples written) it last reported
    codes = {}
    with rosproc.listener("sig_probe") as (node, executor):
        node.create_subscription(Progress, topics.PROGRESS, lambda m: progress.__setitem__(
            m.consumer, (m.next_index, m.written_index)) if m.test_id == test_id else None, qos.PROGRESS)
        susp = rosproc.start("suspension", {"exit_on_finish": True}, log=tmp_path / "suspension.log")
        recs = {case: rosproc.start("recorder", {"output": str(tmp_path / case), "stop_on_finish": True,
                                                 "flush_interval": 0.5},
                                    extra=["--ros-args", "-r", f"__node:={name}"], log=logs[case])
                for case, name in names.items()}
        rig = rosproc.start("rig", {"profile": "step", "duration": 30.0, "autostart": True, "exit_on_finish": True,
                                    "test_id": test_id, "block_size": BLOCK,
                                    "consumers": ["suspension", *names.values()], "autostart_wait": 30.0},
                            log=tmp_path / "rig.log")
        try:
            # ~3 s of the test taken in by each recorder and 2 s of it written (a loaded machine's recorder lags
            # the rig: what it had is the measure, not what the rig sent)
            assert rosproc.spin_until(executor, lambda: all(progress.get(n, (0, 0))[0] >= 3000
                                                            and progress[n][1] >= 2000 for n in names.values()),
                                      90.0), progress
            at_signal = dict(progress)
            for case, rec in recs.items():
                rec.send_signal(SIGNALS[case])
            # what each bag holds was settled by its signal; the rig's and the suspension's way out (they would
            # wait for the killed recorder's acknowledgements) is not tested here
            rosproc.stop_hurried((rig, susp))
            codes = {case: rosproc.wait_exit(rec, 20.0) for case, rec in recs.items()}
        finally:
            rosproc.stop_all(recs.values())
            rosproc.stop_hurried((rig, susp))
    for case, sig in SIGNALS.items():
        assert codes[case] is not None, f"{case}: recorder did not exit"
        if sig != signal.SIGKILL:
            assert codes[case] == 0, f"{case}: exit {codes[case]}\n{logs[case].read_text()}"
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            bag = open_bag(tmp_path / case)
        if sig != signal.SIGKILL:
            assert not caught, (case, [str(w.message) for w in caught])  # a clean close: summary, final metadata
        with bag:
            sensors = bag.read("/suspension/sensors")
            act = bag.read("/rig/actuator_state")
        # a consecutive prefix of the test from sample 0, no gap
        for stream in (sensors, act):
            assert stream.index[0] == 0 and np.all(np.diff(stream.index) == 1), case
        taken, written = at_signal[names[case]]
        kept = written if sig == signal.SIGKILL else taken  # a SIGKILL loses at most the chunk in progress
        assert len(act) >= kept, f"{case}: {len(act)} samples in the bag, {kept} reported before the signal"
        recorded = len(act) * 1e-3
        assert recorded > 1.5, f"{case}: only {recorded:.2f} s recorded"
