"""The recorder stores what rosbag2 stores: publish_time = the sender's timestamp, QoS as the Jazzy graph reports it."""

from __future__ import annotations

import time

import pytest
import yaml

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")

import rosproc  # noqa: E402


def test_publish_time_is_the_send_time_and_qos_as_rosbag2(ros_node, tmp_path) -> None:
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import String

    from rig_sim.bag.reader import open_bag

    node, executor = ros_node
    pub = node.create_publisher(String, "/chatter", QoSProfile(depth=7, durability=DurabilityPolicy.VOLATILE))
    bag = tmp_path / "rec"
    rec = rosproc.start("recorder", {"output": str(bag), "topics": ["/chatter"], "flush_interval": 0.2},
                        log=tmp_path / "recorder.log")
    sent: list[int] = []
    try:
        assert rosproc.spin_until(executor, lambda: pub.get_subscription_count() >= 1, 30.0), "recorder not subscribed"
        for i in range(20):
            sent.append(time.time_ns())
            pub.publish(String(data=f"m{i}"))
            executor.spin_once(timeout_sec=0.02)
        # a DDS acknowledgement is not a written message: the recorder takes them in its executor, unobservable here
        rosproc.spin_until(executor, lambda: False, 1.0)
    finally:
        code = rosproc.stop(rec)
    assert code == 0, (tmp_path / "recorder.log").read_text()
    with open_bag(bag) as b:
        recs = list(b.read_messages("/chatter"))
        info = b.topics["/chatter"]
    assert [r.msg["data"] for r in recs] == [f"m{i}" for i in range(len(recs))] and len(recs) >= 15
    for r in recs:
        i = int(r.msg["data"][1:])
        # the DDS source timestamp: taken in publish(), after sent[i], before the recorder received it
        assert sent[i] <= r.publish_time <= r.log_time, (i, sent[i], r.publish_time, r.log_time)
    assert sum(r.publish_time != r.log_time for r in recs) == len(recs)  # main wrote publish == log for 100 %
    offered = yaml.safe_load(info.qos)[0]
    assert (offered["history"], offered["depth"], offered["durability"]) == ("unknown", 0, "volatile")
