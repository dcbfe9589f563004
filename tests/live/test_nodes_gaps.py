"""The suspension node driven by a foreign source: any publisher of ActuatorState. A gap in the sample
sequence is reported (diagnostics topic) and bridged, and the outputs stay on the sample grid."""

from __future__ import annotations

import time

import numpy as np
import pytest

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")

import rosproc  # noqa: E402


def test_gap_is_reported_and_bridged(ros_node, tmp_path) -> None:
    from diagnostic_msgs.msg import DiagnosticStatus

    from rig_interfaces.msg import ActuatorState, SensorFrame
    from rig_sim import topics
    from rig_sim.nodes import qos
    from rig_sim.nodes.suspension_node import TOPIC_DIAGNOSTICS

    node, executor = ros_node
    pub = node.create_publisher(ActuatorState, topics.ACTUATOR, qos.STREAM)
    frames: list = []
    diags: list = []
    node.create_subscription(SensorFrame, topics.SENSORS, frames.append, qos.STREAM)
    node.create_subscription(DiagnosticStatus, TOPIC_DIAGNOSTICS, diags.append, qos.PROGRESS)
    # no test description: the node must fall back to its parameters (corner model here)
    susp = rosproc.start("suspension", {"model": "corner", "use_test_description": False},
                         log=tmp_path / "suspension.log")
    try:
        rosproc.spin_until(executor, lambda: pub.get_subscription_count() >= 1, 30.0)
        n, start_ns = 20, 5_000_000_000
        for first in (0, 20, 40, 100, 120):  # samples 60..99 never sent
            k = first + np.arange(n)
            disp = np.tile(0.01 * np.sin(2 * np.pi * 1.0 * k * 1e-3), (4, 1))
            pub.publish(rosproc.actuator_state_msg(first, n, start_ns,
                                                   arrays={"displacement": disp, "command_displacement": disp}))
            executor.spin_once(timeout_sec=0.01)
        deadline = time.monotonic() + 20
        while (len(frames) < 5 or not diags) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    finally:
        rosproc.stop(susp)
    assert [f.first_index for f in frames] == [0, 20, 40, 100, 120]
    assert len(diags) == 1 and diags[0].level == DiagnosticStatus.WARN
    values = {kv.key: kv.value for kv in diags[0].values}
    assert values == {"expected_index": "60", "received_index": "100", "missing_samples": "40", "gaps": "1"}
    # the stamps are the input's; the model stayed on the grid across the gap (a smooth 1 Hz sine input)
    assert frames[3].header.stamp.sec == 5 and frames[3].header.stamp.nanosec == 100_000_000
    acc = np.concatenate([np.frombuffer(f.acc_cg, dtype=np.float64) for f in frames])
    assert np.all(np.isfinite(acc)) and np.max(np.abs(acc)) < 5.0
