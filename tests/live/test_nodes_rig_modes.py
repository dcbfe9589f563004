"""Rig behaviour over DDS: as-fast-as-possible mode loses nothing (back-pressure), stop ramps the posts to 0."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")

import rosproc  # noqa: E402


def test_as_fast_as_possible_loses_nothing(ros_node, tmp_path) -> None:
    from rig_interfaces.msg import RigStatus, SensorFrame
    from rig_sim import topics
    from rig_sim.nodes import qos

    node, executor = ros_node
    frames: list = []
    status: list = []
    node.create_subscription(SensorFrame, topics.SENSORS, frames.append, qos.STREAM)
    node.create_subscription(RigStatus, topics.STATUS, status.append, qos.LATCHED)
    susp = rosproc.start("suspension", {}, log=tmp_path / "suspension.log")
    # the suspension is the one consumer: it gates the rig through /rig/progress (back-pressure)
    # 61 blocks through a window of 4: back-pressure holds the rig back all the way (a longer test only repeats it)
    rig = rosproc.start("rig", {"profile": "iso_shaping", "duration": 3.0, "real_time_factor": 0.0, "autostart": True,
                                "exit_on_finish": True, "consumers": ["suspension"], "window_blocks": 4,
                                "autostart_wait": 60.0}, log=tmp_path / "rig.log")
    try:
        assert rosproc.spin_until(executor, lambda: sum(f.count for f in frames) >= 3001
                           and any(s.state_name == "finished" for s in status), 120.0), (
            f"{sum(f.count for f in frames)} samples received")
    finally:
        rosproc.stop_all((rig, susp))
    firsts = [f.first_index for f in frames]
    assert firsts == list(range(0, 3001, 50)), "as-fast-as-possible mode lost or reordered blocks"
    assert any(s.state_name == "finished" for s in status)


def test_stop_ramps_posts_to_zero(ros_node, tmp_path) -> None:
    from rig_interfaces.msg import ActuatorState, RigStatus, TestDescription
    from rig_interfaces.srv import StopTest
    from rig_sim import topics
    from rig_sim.nodes import qos

    node, executor = ros_node
    blocks: list = []
    status: list = []
    node.create_subscription(ActuatorState, topics.ACTUATOR, blocks.append, qos.STREAM)
    node.create_subscription(RigStatus, topics.STATUS, status.append, qos.LATCHED)
    node.create_subscription(TestDescription, topics.TEST, lambda _m: None, qos.LATCHED)  # a full consumer
    rig = rosproc.start("rig", {"profile": "sine", "mode": "pitch", "amplitude": 0.01, "frequency": 1.0,
                                "duration": 60.0, "start_delay": 0.0, "taper": 0.0, "autostart": True,
                                "consumers": ["listener"], "autostart_wait": 60.0}, log=tmp_path / "rig.log")
    try:
        assert rosproc.spin_until(executor, lambda: sum(b.count for b in blocks) >= 1300, 60.0)
        stopped = rosproc.call(node, executor, StopTest, topics.SERVICE_STOP,
                               StopTest.Request(reason="operator request"), 20.0)
        assert stopped.success, stopped.message
        assert rosproc.spin_until(executor, lambda: any(s.state_name in ("finished", "fault") for s in status), 30.0)
        rosproc.spin_until(executor, lambda: False, 0.5)  # blocks still on their way after the final status
    finally:
        rosproc.stop(rig)
    final = next(s for s in status if s.state_name in ("finished", "fault"))
    assert final.state_name == "finished" and final.reason == "stopped: operator request", final.reason
    cmd = np.concatenate([np.frombuffer(b.fl.command_displacement, dtype=np.float64) for b in blocks])
    meas = np.concatenate([np.frombuffer(b.rl.displacement, dtype=np.float64) for b in blocks])
    flags = np.concatenate([np.frombuffer(b.fl.flags, dtype=np.uint8) for b in blocks])
    assert cmd.size < 60001, "the test ran to its end instead of stopping"
    assert abs(cmd[-1]) < 1e-12 and abs(meas[-1]) < 1e-4, "posts not ramped back to 0"
    assert not flags.any(), "the stop ramp breached a limit"
