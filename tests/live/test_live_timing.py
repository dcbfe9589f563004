"""The live chain on time: a suspension is ready before it subscribes, the rig releases sample 0 only
once the readers of /rig/test hold the description, and every block (a last, shorter one too) leaves the rig
when its last sample is due, never before. No speed figure is asserted here (bench/bench_live.py prints them)."""

from __future__ import annotations

import time

import pytest

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")

import rosproc  # noqa: E402

MS = 1_000_000  # ns


@pytest.mark.slow  # two node processes start (the suspension loads its compiled kernels): ~10 s
def test_ready_before_subscribed_description_before_sample_0_blocks_released_when_due(ros_node, tmp_path):
    from rig_interfaces.msg import ActuatorState, RigStatus, SensorFrame, TestDescription
    from rig_sim import topics
    from rig_sim.nodes import qos
    from rig_sim.nodes.convert import stamp_ns

    node, executor = ros_node
    blocks: list = []  # (first_index, count, DDS source timestamp [ns]) of each ActuatorState
    frames: list = []
    described: list = []  # DDS reception timestamp [ns] of each TestDescription, and the message
    status: list = []
    node.create_subscription(ActuatorState, topics.ACTUATOR,
                             lambda m, i: blocks.append((m.first_index, m.count, i["source_timestamp"])), qos.STREAM)
    node.create_subscription(SensorFrame, topics.SENSORS, frames.append, qos.STREAM)
    node.create_subscription(TestDescription, topics.TEST, lambda m, i: described.append((i["received_timestamp"], m)),
                             qos.LATCHED)
    node.create_subscription(RigStatus, topics.STATUS, status.append, qos.LATCHED)
    susp_log = tmp_path / "suspension.log"
    susp = rosproc.start("suspension", {}, log=susp_log)
    rig = None
    try:
        # the suspension subscribes only once its kernels are loaded: its "ready" line (stamped when logged; the
        # file may be written later) is older than the moment its subscription shows in the graph
        assert rosproc.spin_until(executor, lambda: "suspension" in {
            i.node_name for i in node.get_subscriptions_info_by_topic(topics.ACTUATOR)}, 60.0)
        seen = time.time()
        # 1.025 s at 1 kHz = 1026 samples: 20 blocks of 50 and a last one of 26
        rig = rosproc.start("rig", {"profile": "sine", "amplitude": 0.005, "duration": 1.025, "start_delay": 0.0,
                                    "autostart": True, "exit_on_finish": True, "test_id": "on-time",
                                    "consumers": ["suspension", "listener"], "autostart_wait": 60.0},
                            log=tmp_path / "rig.log")
        assert rosproc.spin_until(executor, lambda: any(s.state_name in ("finished", "fault") for s in status)
                                  and sum(f.count for f in frames) >= 1026, 60.0), (tmp_path / "rig.log").read_text()
        assert rosproc.wait_exit(rig, 15.0) == 0, (tmp_path / "rig.log").read_text()[-2000:]
        rosproc.spin_until(executor, lambda: "per block [us" in susp_log.read_text(), 10.0)
    finally:
        if rig is not None:
            rosproc.stop(rig)
        rosproc.stop(susp)

    received, description = described[-1]
    start_ns = stamp_ns(description.start_stamp)
    assert [(f, c) for f, c, _ in blocks] == [(50 * k, 50) for k in range(20)] + [(1000, 26)]
    assert sum(f.count for f in frames) == 1026 and frames[0].first_index == 0
    # the listener (a reader of /rig/test) held the description before sample 0 left the rig
    assert received <= blocks[0][2], (received - blocks[0][2]) / MS
    # a block leaves when its last sample is due (start stamp + index * 1 ms), not before; the short last block too
    early = [(f, (start_ns + (f + c - 1) * MS - src) / MS) for f, c, src in blocks if src < start_ns + (f + c - 1) * MS]
    assert not early, f"blocks released before their last sample was due (first index, ms early): {early}"
    ready = [line for line in susp_log.read_text().splitlines() if "ready: kernels loaded" in line]
    assert ready, susp_log.read_text()[-2000:]
    assert float(ready[0].split("[")[2].split("]")[0]) <= seen, ready[0]
    # both nodes report where a block's time went
    assert "per block [us" in (tmp_path / "rig.log").read_text()
    assert "per block [us" in susp_log.read_text() and "integrated" in susp_log.read_text()
