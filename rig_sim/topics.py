"""The rig's topics: names, types and QoS, in one place and without ROS.

``rig_sim.nodes.qos`` turns the QoS below into rclpy profiles for the live nodes; the batch engine
writes the same profiles into its bags' metadata, as rosbag2 would record them from the live nodes.

QoS choice (README "Topics and QoS"): data that will be recorded is RELIABLE, TRANSIENT_LOCAL with a
deep KEEP_LAST history: at 1 kHz sampling and 50-sample blocks a stream is 20 messages/s, so depth 1000
buffers 50 s for a slow reader before anything could be overwritten, and a recorder whose discovery
of a publisher completes after the first blocks were sent still receives them (no start-up race).
Descriptions and status are latched (TRANSIENT_LOCAL, depth 1) so a late joiner gets the last value.
"""

from __future__ import annotations

ACTUATOR = "/rig/actuator_state"
TEST = "/rig/test"
STATUS = "/rig/status"
CLOCK = "/clock"
PROGRESS = "/rig/progress"
SENSORS = "/suspension/sensors"
STATE = "/suspension/state"
SERVICE_START = "/rig/start_test"
SERVICE_STOP = "/rig/stop"
SERVICE_ABORT = "/rig/abort"
#: DiagnosticStatus of the rig's consumers (an ERROR whose hardware_id is the running test ends it in FAULT)
DIAGNOSTICS_SUSPENSION = "/suspension/diagnostics"
DIAGNOSTICS_RECORDER = "/recorder/diagnostics"
#: the consumers' diagnostics topics the rig listens to
DIAGNOSTICS = (DIAGNOSTICS_SUSPENSION, DIAGNOSTICS_RECORDER)

#: THE QoS table, rmw names (history, depth, reliability, durability). ``rig_sim.nodes.qos`` converts an entry to
#: an rclpy profile, ``rig_sim.bag.qos.offered`` to what rosbag2 records of a publisher offering it. "default" is
#: rclpy's default publisher profile (topics not in RECORDED).
QOS = {
    "stream": {"history": "keep_last", "depth": 1000, "reliability": "reliable", "durability": "transient_local"},
    "latched": {"history": "keep_last", "depth": 1, "reliability": "reliable", "durability": "transient_local"},
    "clock": {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile"},
    "progress": {"history": "keep_last", "depth": 100, "reliability": "reliable", "durability": "volatile"},
    "default": {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile"},
    # a reader of another package's topic that is not offered transient local: a stream's depth, as it comes
    "other": {"history": "keep_last", "depth": 1000, "reliability": "reliable", "durability": "volatile"},
}

#: recorded topics: name -> (type, QoS)
RECORDED = {
    TEST: ("rig_interfaces/msg/TestDescription", QOS["latched"]),
    STATUS: ("rig_interfaces/msg/RigStatus", QOS["latched"]),
    ACTUATOR: ("rig_interfaces/msg/ActuatorState", QOS["stream"]),
    SENSORS: ("rig_interfaces/msg/SensorFrame", QOS["stream"]),
    STATE: ("rig_interfaces/msg/SuspensionState", QOS["stream"]),
    CLOCK: ("rosgraph_msgs/msg/Clock", QOS["clock"]),
}
#: the block streams (first_index, sample_period, count)
STREAMS = (ACTUATOR, SENSORS, STATE)
