"""The player: original timing scaled by rate, start offset, topic remapping, /clock and loop."""

from __future__ import annotations

import time

import numpy as np
import pytest

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")

import rosproc  # noqa: E402


@pytest.fixture(scope="module")
def batch_bag(tmp_path_factory):
    from rig_sim.batch import write_run_bag
    from rig_sim.engine.run import run_test
    from rig_sim.model.params import load_vehicle
    from rig_sim.rig.description import TestSpec

    spec = TestSpec(test_id="play", profile="sine", amplitude=0.005, frequency=2.0, duration=2.0, start_delay=0.0,
                    model="corner")
    return write_run_bag(run_test(spec, load_vehicle()), tmp_path_factory.mktemp("bags") / "play", 10**18, 50)


def _listen(node, topics: dict) -> dict[str, list]:
    """Subscribe ``node`` to ``topics`` (name -> (type, QoS)); returns name -> [(receive time, message)]."""
    got: dict[str, list] = {t: [] for t in topics}
    for topic, (cls, qos) in topics.items():
        node.create_subscription(cls, topic, lambda m, t=topic: got[t].append((time.monotonic(), m)), qos)
    return got


def test_rate_offset_remap_and_clock(ros_node, tmp_path, batch_bag) -> None:
    from rosgraph_msgs.msg import Clock

    from rig_interfaces.msg import ActuatorState
    from rig_sim.nodes import qos

    node, executor = ros_node
    got = _listen(node, {"/replay/posts": (ActuatorState, qos.STREAM), "/clock": (Clock, qos.CLOCK)})
    player = rosproc.start("player", {"bag": str(batch_bag), "topics": ["/rig/actuator_state"],
                                      "remap": ["/rig/actuator_state:=/replay/posts"], "rate": 2.0,
                                      "start_offset": 1.0, "wait_for_subscribers": 1}, log=tmp_path / "player.log")
    try:
        deadline = time.monotonic() + 40
        while rosproc.wait_exit(player, 0) is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.02)
        for _ in range(40):
            executor.spin_once(timeout_sec=0.02)
    finally:
        rosproc.stop(player)
    posts = got["/replay/posts"]
    firsts = [m.first_index for _, m in posts]
    # offset 1.0 s: blocks whose (last-sample) log time is >= 1 s after the first block's
    assert firsts[0] == 1000 and firsts[-1] == 2000 and np.all(np.diff(firsts) == 50)
    span = posts[-1][0] - posts[0][0]  # 1.0 s of bag time at rate 2 -> ~0.5 s
    assert 0.35 < span < 0.9, span
    clocks = [m.clock.sec * 10**9 + m.clock.nanosec for _, m in got["/clock"]]
    assert clocks and clocks[0] == 10**18 + 1049 * 10**6 and clocks == sorted(clocks)


def test_loop_plays_again(ros_node, tmp_path, batch_bag) -> None:
    from rig_interfaces.msg import ActuatorState
    from rig_sim.nodes import qos

    node, executor = ros_node
    got = _listen(node, {"/rig/actuator_state": (ActuatorState, qos.STREAM)})
    player = rosproc.start("player", {"bag": str(batch_bag), "topics": ["/rig/actuator_state"], "rate": 0.0,
                                      "loop": True, "wait_for_subscribers": 1}, log=tmp_path / "player.log")
    try:
        rosproc.spin_until(executor, lambda: sum(m.first_index == 0 for _, m in got["/rig/actuator_state"]) >= 2, 40.0)
    finally:
        code = rosproc.stop(player)
    assert sum(m.first_index == 0 for _, m in got["/rig/actuator_state"]) >= 2, "the bag was not played twice"
    assert code in (0, -2)
