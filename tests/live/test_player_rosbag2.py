"""The player on a bag laid out as Jazzy's rosbag2 MCAP plugin writes it (tests/fixtures_rosbag2.py): the known
types are played, the foreign ones skipped with one warning each."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from fixtures_rosbag2 import MOCAP, UNKNOWN, write_rosbag2_bag

FOREIGN = {"/mocap/rigid_bodies": MOCAP, "/vendor/status": UNKNOWN}
pytestmark = pytest.mark.dds


@pytest.fixture(scope="module")
def fixture(tmp_path_factory):
    """(bag directory, topics written)."""
    path = tmp_path_factory.mktemp("r2") / "jazzy_bag"
    return path, {t.name: t for t in write_rosbag2_bag(path)}


def test_player_plays_the_known_types_and_skips_the_foreign(fixture, ros_node, tmp_path) -> None:
    pytest.importorskip("rclpy")
    import time

    import rosproc
    from std_msgs.msg import Empty, String

    from rig_interfaces.msg import ActuatorState, TestDescription
    from rig_sim.nodes import qos

    path, _ = fixture
    node, executor = ros_node
    got: dict[str, list] = {"/chatter": [], "/heartbeat": [], "/rig/actuator_state": []}
    for topic, cls in (("/chatter", String), ("/heartbeat", Empty), ("/rig/actuator_state", ActuatorState)):
        node.create_subscription(cls, topic, lambda m, t=topic: got[t].append(m), qos.STREAM)
    tests: list = []  # the player waits for the first topic of the bag (/rig/test): subscribed last
    node.create_subscription(TestDescription, "/rig/test", tests.append, qos.LATCHED)
    log = tmp_path / "player.log"
    player = rosproc.start("player", {"bag": str(path), "rate": 0.0, "wait_for_subscribers": 1}, log=log)
    try:
        rosproc.spin_until(executor, lambda: len(got["/rig/actuator_state"]) >= 6 and len(got["/chatter"]) >= 5
                           and len(got["/heartbeat"]) >= 4, 40.0)
        code = rosproc.wait_exit(player, 20)
        end = time.monotonic() + 0.5  # after the exit: nothing more (no duplicate) may arrive
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    finally:
        rosproc.stop(player)
    text = log.read_text()
    assert code == 0, text
    assert [m.first_index for m in got["/rig/actuator_state"]] == [0, 100, 200, 300, 400, 500]
    assert [m.data for m in got["/chatter"]] == [f"hello {k} \u00e9" for k in range(5)]
    assert len(got["/heartbeat"]) == 4 and [m.test_id for m in tests] == ["step-20261212T200000"]
    for topic, msgtype in FOREIGN.items():
        assert text.count(f"topic {topic} skipped") == 1 and msgtype in text, text
    assert "Traceback" not in text
