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
    from rig_sim.engine.run import run_test
    from rig_sim.model.params import load_vehicle
    from rig_sim.recording import write_run_bag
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


def test_wait_for_subscribers_waits_for_the_first_played_topic_only(ros_node, tmp_path, batch_bag) -> None:
    """wait_for_subscribers: the player waits for subscribers of the first played topic (as its --help says), not
    of the others; it plays once that topic has them."""
    import subprocess

    from rig_interfaces.msg import ActuatorState, SensorFrame
    from rig_sim import topics
    from rig_sim.nodes import qos

    helptext = subprocess.run([str(rosproc.LIB / "player"), "--help"], capture_output=True, text=True).stdout
    line = next(x for x in helptext.splitlines() if x.strip().startswith("wait_for_subscribers"))
    assert "first played topic" in line and "not waited for" in line, line

    node, executor = ros_node
    got = _listen(node, {"/rig/actuator_state": (ActuatorState, qos.STREAM)})
    log = tmp_path / "player.log"
    player = rosproc.start("player", {"bag": str(batch_bag), "topics": ["/suspension/sensors", "/rig/actuator_state"],
                                      "rate": 0.0, "wait_for_subscribers": 1}, log=log)
    try:
        waiting = rosproc.spin_until(executor, lambda: "waiting for 1 subscriber(s) of /suspension/sensors" in
                                     log.read_text(), 30.0)
        assert waiting, log.read_text()
        rosproc.spin_until(executor, lambda: False, 2.0)  # a subscriber of the 2nd topic only: nothing is played
        assert player.poll() is None and not got["/rig/actuator_state"], log.read_text()
        sensors: list = []
        node.create_subscription(SensorFrame, topics.SENSORS, sensors.append, qos.STREAM)
        rosproc.spin_until(executor, lambda: len(got["/rig/actuator_state"]) >= 41 and len(sensors) >= 41, 30.0)
        code = rosproc.wait_exit(player, 20)
    finally:
        rosproc.stop(player)
    assert len(got["/rig/actuator_state"]) == 41 and len(sensors) == 41, (len(got["/rig/actuator_state"]), len(sensors))
    assert code == 0, log.read_text()


def _foreign_bag(path):
    """Our ActuatorState blocks plus a topic of a type not installed here (as in real Jazzy recordings)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from bag_samples import ACTUATOR, block

    from rig_sim.bag.writer import BagWriter

    with BagWriter(path) as w:
        w.add_topic("/mocap", "mocap4r2_msgs/msg/RigidBodies", schema_text="uint32 frame_number\n")
        w.add_topic("/rig/actuator_state", ACTUATOR)
        for b in range(5):
            w.write("/mocap", b"\x00\x01\x00\x00" + bytes([b, 0, 0, 0]), 10**9 + b * 10**7)
            w.write_message("/rig/actuator_state", block(ACTUATOR, b * 20, 20), 10**9 + b * 10**7 + 1)
    return path


def test_foreign_type_is_skipped_and_the_rest_plays(ros_node, tmp_path) -> None:
    from rig_interfaces.msg import ActuatorState
    from rig_sim.nodes import qos

    node, executor = ros_node
    bag = _foreign_bag(tmp_path / "foreign")
    got = _listen(node, {"/rig/actuator_state": (ActuatorState, qos.STREAM)})
    log = tmp_path / "player.log"
    player = rosproc.start("player", {"bag": str(bag), "rate": 0.0, "wait_for_subscribers": 1}, log=log)
    try:
        rosproc.spin_until(executor, lambda: len(got["/rig/actuator_state"]) >= 5, 40.0)
        code = rosproc.wait_exit(player, 20)
    finally:
        rosproc.stop(player)
    assert [m.first_index for _, m in got["/rig/actuator_state"]] == [0, 20, 40, 60, 80]
    text = log.read_text()
    assert code == 0, text
    assert text.count("topic /mocap skipped") == 1 and "mocap4r2_msgs/msg/RigidBodies" in text


@pytest.mark.parametrize("damage", ["truncated", "no messages"])
def test_unplayable_bag_exits_nonzero_with_a_message(tmp_path, damage) -> None:
    from rig_sim.bag.writer import BagWriter

    bag = tmp_path / "bad"
    if damage == "truncated":
        _foreign_bag(bag)
        mcap_file = bag / "bad_0.mcap"
        data = mcap_file.read_bytes()
        mcap_file.write_bytes(data[: len(data) // 2])
        expected = "truncated"
    else:
        with BagWriter(bag) as w:
            w.add_topic("/rig/actuator_state", "rig_interfaces/msg/ActuatorState")
        expected = "no message to play"
    log = tmp_path / "player.log"
    player = rosproc.start("player", {"bag": str(bag), "rate": 0.0}, log=log)
    try:
        code = rosproc.wait_exit(player, 30)
    finally:
        rosproc.stop(player)
    text = log.read_text()
    assert code not in (0, None), text
    assert expected in text and "Traceback" not in text, text
