"""rclpy QoS profiles of rig_sim's topics, built from ``rig_sim.topics`` (where the choice is explained)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rig_sim import topics as _t


def profile(spec: dict) -> QoSProfile:
    """``rig_sim.topics`` QoS dict -> rclpy QoSProfile."""
    return QoSProfile(history=HistoryPolicy[spec["history"].upper()], depth=spec["depth"],
                      reliability=ReliabilityPolicy[spec["reliability"].upper()],
                      durability=DurabilityPolicy[spec["durability"].upper()])


STREAM = profile(_t.STREAM_QOS)
LATCHED = profile(_t.LATCHED_QOS)
CLOCK = profile(_t.CLOCK_QOS)
PROGRESS = profile(_t.PROGRESS_QOS)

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
