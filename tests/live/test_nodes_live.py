"""rig + suspension as two processes from the colcon install; a third process (this test) listens.

The sensor frames that cross DDS must equal the physics core's offline result for the same test,
with no gap in the sample sequence.
"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")

import rosproc  # noqa: E402


# the full vehicle's live heave step is the shared live recording (tests/live/conftest.py), equal to the batch bag
# message for message in test_recording_live; the corner is run here
@pytest.mark.parametrize("model", ["corner"])
def test_live_heave_step_equals_offline(ros_node, tmp_path, model: str) -> None:
    from rig_interfaces.msg import ActuatorState, RigStatus, SensorFrame, SuspensionState, TestDescription
    from rig_sim import topics
    from rig_sim.engine.run import run_test
    from rig_sim.model.params import load_vehicle
    from rig_sim.nodes import qos
    from rig_sim.nodes.convert import from_ros, stamp_ns
    from rig_sim.rig.description import TestSpec

    node, executor = ros_node
    frames: list = []
    states: list = []
    status: list = []
    tests: list = []
    node.create_subscription(SensorFrame, topics.SENSORS, frames.append, qos.STREAM)
    node.create_subscription(SuspensionState, topics.STATE, states.append, qos.STREAM)
    node.create_subscription(RigStatus, topics.STATUS, status.append, qos.LATCHED)
    node.create_subscription(TestDescription, topics.TEST, tests.append, qos.LATCHED)
    # this listener is a consumer too: the rig starts once it (and the suspension) subscribe to the
    # actuator stream and the latched test topic, so nothing latched can be missed by a late discovery
    node.create_subscription(ActuatorState, topics.ACTUATOR, lambda _m: None, qos.STREAM)
    susp = rosproc.start("suspension", {}, log=tmp_path / "suspension.log")
    rig = None
    try:
        rig = rosproc.start("rig", {"profile": "step", "mode": "heave", "duration": 2.0, "start_delay": 0.2,
                                    "autostart": True, "exit_on_finish": True, "test_id": "live-step",
                                    "model": model, "consumers": ["suspension", "listener"],
                                    "autostart_wait": 60.0}, log=tmp_path / "rig.log")
        rosproc.spin_until(executor, lambda: any(s.state_name in ("finished", "fault") for s in status)
                           and sum(f.count for f in frames) >= 2001 and sum(s.count for s in states) >= 2001,
                           timeout=60.0)
        assert rosproc.wait_exit(rig, 15.0) == 0, (tmp_path / "rig.log").read_text()
    finally:
        rosproc.stop_all((susp, *([rig] if rig is not None else [])))

    assert status[-1].state_name == "finished", status[-1].reason
    assert tests and tests[-1].test_id == "live-step"
    # no gap: blocks are consecutive from sample 0 to the last
    firsts = [f.first_index for f in frames]
    counts = [f.count for f in frames]
    assert firsts[0] == 0 and all(a + n == b for a, n, b in zip(firsts, counts, firsts[1:])), "sequence gap"
    n = sum(counts)
    desc = from_ros(tests[-1])
    start_ns = stamp_ns(tests[-1].start_stamp)
    desc.pop("start_stamp")
    spec = TestSpec.from_dict(desc)
    assert n == spec.n_samples == 2001 and spec.model == model
    # stamps: sample k at start + k * 1 ms
    assert [stamp_ns(f.header.stamp) for f in frames] == [start_ns + i * 1_000_000 for i in firsts]
    offline = run_test(spec, load_vehicle())
    for channel, want in offline.sensors.items():
        got = np.concatenate([np.frombuffer(getattr(f, channel), dtype=np.float64) for f in frames])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9, err_msg=channel)
    peak = np.max(np.abs(offline.sensors["acc_cg"]))
    assert peak > 0.5, "a 12.5 mm heave step must shake the body"
    theta = np.concatenate([np.frombuffer(s.fl.theta, dtype=np.float64) for s in states])
    np.testing.assert_allclose(theta, offline.suspension["fl"]["theta"], rtol=0, atol=1e-12)
