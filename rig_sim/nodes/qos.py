"""QoS of every rig_sim topic, in one place (README "Topics and QoS" explains the choice).

Data that will be recorded is RELIABLE with a deep KEEP_LAST history: at the default 1 kHz sampling
and 50-sample blocks a stream is 20 messages/s, so depth 1000 buffers 50 s of data for a slow reader
before anything could be overwritten. Descriptions and status are latched (TRANSIENT_LOCAL), so a
recorder or dashboard that starts late still receives them.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: block streams: /rig/actuator_state, /suspension/sensors, /suspension/state
STREAM = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
#: latched: /rig/test, /rig/status (last value to late joiners)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: /clock: reliable publisher, compatible with best-effort clock subscribers
CLOCK = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.VOLATILE)
#: /rig/progress: back-pressure acknowledgements of consumers
PROGRESS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)

TOPIC_ACTUATOR = "/rig/actuator_state"
TOPIC_TEST = "/rig/test"
TOPIC_STATUS = "/rig/status"
TOPIC_CLOCK = "/clock"
TOPIC_PROGRESS = "/rig/progress"
TOPIC_SENSORS = "/suspension/sensors"
TOPIC_STATE = "/suspension/state"
SERVICE_START = "/rig/start_test"
SERVICE_STOP = "/rig/stop"
SERVICE_ABORT = "/rig/abort"

#: the QoS each recorded topic is offered with (written into bag metadata by the recorder)
RECORDED_QOS = {
    TOPIC_ACTUATOR: STREAM, TOPIC_SENSORS: STREAM, TOPIC_STATE: STREAM,
    TOPIC_TEST: LATCHED, TOPIC_STATUS: LATCHED, TOPIC_CLOCK: CLOCK,
}
