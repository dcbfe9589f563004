"""rclpy QoS profiles of rig_sim's topics: conversions of the one table ``rig_sim.topics.QOS`` (where the choice is
explained; ``rig_sim.bag.qos`` converts the same entries to what rosbag2 records)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rig_sim import topics as _t


def profile(spec: dict) -> QoSProfile:
    """``rig_sim.topics`` QoS dict -> rclpy QoSProfile."""
    return QoSProfile(history=HistoryPolicy[spec["history"].upper()], depth=spec["depth"],
                      reliability=ReliabilityPolicy[spec["reliability"].upper()],
                      durability=DurabilityPolicy[spec["durability"].upper()])


STREAM = profile(_t.QOS["stream"])
LATCHED = profile(_t.QOS["latched"])
CLOCK = profile(_t.QOS["clock"])
PROGRESS = profile(_t.QOS["progress"])

TOPIC_ACTUATOR = _t.ACTUATOR
TOPIC_TEST = _t.TEST
TOPIC_STATUS = _t.STATUS
TOPIC_CLOCK = _t.CLOCK
TOPIC_PROGRESS = _t.PROGRESS
TOPIC_SENSORS = _t.SENSORS
TOPIC_STATE = _t.STATE
SERVICE_START = _t.SERVICE_START
SERVICE_STOP = _t.SERVICE_STOP
SERVICE_ABORT = _t.SERVICE_ABORT
