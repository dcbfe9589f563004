"""rclpy QoS profiles of rig_sim's topics, one per entry of the plain table ``rig_sim.topics.QOS`` (where each choice
is explained; ``rig_sim.bag.qos`` turns the same entries into what rosbag2 records). Topic names: ``rig_sim.topics``."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rig_sim.topics import QOS


def profile(spec: dict) -> QoSProfile:
    """A ``rig_sim.topics.QOS`` entry (rmw names) -> rclpy QoSProfile."""
    return QoSProfile(history=HistoryPolicy[spec["history"].upper()], depth=spec["depth"],
                      reliability=ReliabilityPolicy[spec["reliability"].upper()],
                      durability=DurabilityPolicy[spec["durability"].upper()])


STREAM = profile(QOS["stream"])
LATCHED = profile(QOS["latched"])
CLOCK = profile(QOS["clock"])
PROGRESS = profile(QOS["progress"])
OTHER = profile(QOS["other"])
