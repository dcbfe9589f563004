"""The recorder node (``ros2 run rig_sim recorder``): rosbag2-compatible MCAP bags, live.

Subscribes to the rig's topics (or ``topics``) *serialized* -- the CDR bytes that crossed DDS are
written as they are, never re-encoded -- and writes a rosbag2 bag directory (``metadata.yaml`` +
``<name>_0.mcap``, storage mcap, serialization cdr) through ``rig_sim.bag.BagWriter``: full ros2msg
schemas of our types, the QoS the publishers offered (asked from the DDS graph), zstd chunks.
The test description is recorded on its latched topic and, with every parameter of the rig and
suspension nodes, as MCAP metadata records (``rig_sim.test``, ``rig_sim.parameters.<node>``).

The bag is ended cleanly when the rig reports the test finished or faulted and the streams have
delivered its last sample (``stop_on_finish``), on Ctrl-C and on SIGTERM. After a SIGKILL every chunk
finished before it is readable (the writer hands each chunk to the OS when it is complete, and at
least every ``flush_interval`` seconds).
"""

from __future__ import annotations

import time
from datetime import datetime
from pathlib import Path
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import DurabilityPolicy, QoSProfile

from rig_interfaces.msg import Progress
from rig_sim import streams, topics
from rig_sim.bag import qos as bag_qos
from rig_sim.bag import serde
from rig_sim.bag.writer import BagWriter
from rig_sim.nodes import qos
from rig_sim.nodes.typeutil import message_class

DEFAULT_TOPICS = list(topics.RECORDED)
STREAMS = topics.STREAMS


def _duration(d: Duration) -> tuple[int, int]:
    ns = d.nanoseconds
    if ns <= 0 or ns >= bag_qos.INFINITE[0] * 1_000_000_000:
        return bag_qos.INFINITE
    return divmod(ns, 1_000_000_000)


def offered_qos(profile: QoSProfile) -> bag_qos.Qos:
    """rclpy QoS of a publisher (from the graph) -> the profile rosbag2 stores in metadata."""
    return bag_qos.Qos(
        history=profile.history.name.lower(), depth=int(profile.depth),
        reliability=profile.reliability.name.lower(), durability=profile.durability.name.lower(),
        deadline=_duration(profile.deadline), lifespan=_duration(profile.lifespan),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration=_duration(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


class RecorderNode(Node):
    """Writes what it hears to one bag."""

    def __init__(self) -> None:
        super().__init__("recorder")
        stamp = datetime.now().strftime("%Y%m%d_%H%M%S")
        self.declare_parameter("output", f"bags/rig_{stamp}",
                               ParameterDescriptor(description="bag directory to create (must not exist)"))
        self.declare_parameter("topics", DEFAULT_TOPICS,
                               ParameterDescriptor(description="topics to record (types found in the DDS graph)"))
        self.declare_parameter("compression", "zstd", ParameterDescriptor(
            description="chunk compression", additional_constraints="one of: zstd, lz4, none"))
        self.declare_parameter("chunk_size", 1 << 20, ParameterDescriptor(
            description="uncompressed chunk size [bytes]"))
        self.declare_parameter("flush_interval", 1.0, ParameterDescriptor(
            description="finish a chunk at least this often [s], bounding what a SIGKILL can lose"))
        self.declare_parameter("stop_on_finish", False, ParameterDescriptor(
            description="end the bag once the rig's test has finished/faulted and its last sample is recorded"))
        self.declare_parameter("parameter_nodes", ["rig", "suspension"], ParameterDescriptor(
            description="nodes whose parameters are stored in the bag at each test start"))
        self.output = Path(self.get_parameter("output").value)
        self.writer = BagWriter(self.output, chunk_size=int(self.get_parameter("chunk_size").value),
                                compression=self.get_parameter("compression").value,
                                flush_interval=float(self.get_parameter("flush_interval").value))
        self._wanted = list(self.get_parameter("topics").value)
        self._subscribed: set[str] = set()
        self._progress_pub = self.create_publisher(Progress, qos.TOPIC_PROGRESS, qos.PROGRESS)
        self._test_id = ""
        self._last_index: dict[str, int] = {}
        self._final: tuple[str, int] | None = None
        self._final_since = 0.0
        self.done = False
        self._pending_params: list = []
        self.create_timer(0.2, self._discover)
        self._discover()
        self.get_logger().info(f"recording to {self.output}")

    # ------------------------------------------------------------------ topics
    def _discover(self) -> None:
        """Subscribe to each wanted topic: rig topics at once (known types), others once the graph shows them.

        The bag channel of a topic is registered at its first message, when the publishers' offered QoS
        is known from the graph (rosbag2 records the same).
        """
        graph = dict(self.get_topic_names_and_types())
        for topic in self._wanted:
            if topic in self._subscribed:
                continue
            if topic in topics.RECORDED:
                msgtype, q = topics.RECORDED[topic]
                sub_qos = qos.profile(q)
            elif graph.get(topic):
                msgtype = graph[topic][0]
                infos = self.get_publishers_info_by_topic(topic)
                latched = any(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
                sub_qos = qos.LATCHED if latched else qos.profile({**topics.STREAM_QOS, "durability": "volatile"})
            else:
                continue
            # two-argument callback: rclpy passes the message info too (source_timestamp = the send time)
            self.create_subscription(message_class(msgtype), topic,
                                     lambda data, info, t=topic, m=msgtype: self._on_message(t, m, data, info),
                                     sub_qos, raw=True)
            self._subscribed.add(topic)
        self._retry_parameters()
        self._check_finished()

    def _register(self, topic: str, msgtype: str) -> None:
        infos = self.get_publishers_info_by_topic(topic)
        offered = [offered_qos(i.qos_profile) for i in infos]
        if not offered and topic in topics.RECORDED:
            offered = [bag_qos.offered_for(topic)]
        self.writer.add_topic(topic, msgtype, offered)
        self.get_logger().info(f"recording {topic} [{msgtype}]")

    def _on_message(self, topic: str, msgtype: str, data: bytes, info: dict | None = None) -> None:
        """Write one message: log time = now (receive), publish time = the sender's source timestamp, as rosbag2."""
        now = time.time_ns()
        if topic not in self.writer.topics:
            self._register(topic, msgtype)
        sent = int((info or {}).get("source_timestamp", 0) or 0)
        self.writer.write(topic, data, now, sent if sent > 0 else now)
        if topic == qos.TOPIC_TEST:
            self._on_test(serde.decode(msgtype, data))
        elif topic == qos.TOPIC_STATUS:
            status = serde.decode(msgtype, data)
            if status["state_name"] in ("finished", "fault") and status["test_id"] == self._test_id:
                self._final = (status["test_id"], int(status["samples"]))
                self._final_since = time.monotonic()
        elif topic in STREAMS:
            head = serde.decode(msgtype, data)
            nxt = int(head["first_index"]) + int(head["count"])
            self._last_index[topic] = nxt
            if topic == qos.TOPIC_ACTUATOR:
                self._progress_pub.publish(Progress(consumer="recorder", test_id=self._test_id, next_index=nxt))

    def _on_test(self, desc: dict[str, Any]) -> None:
        self._test_id = str(desc["test_id"])
        self._last_index = {}
        self._final = None
        self.writer.write_metadata("rig_sim.test", streams.metadata_record(desc))
        own = {name: p.value for name, p in self.get_parameters_by_prefix("").items()}
        self.writer.write_metadata("rig_sim.parameters.recorder", streams.metadata_record(own))
        for node in self.get_parameter("parameter_nodes").value:
            self._request_parameters(node)

    def _request_parameters(self, node: str) -> None:
        """Ask ``node`` for all its parameters (retried by the discovery timer until its services appear)."""
        lister = self.create_client(ListParameters, f"/{node}/list_parameters")
        getter = self.create_client(GetParameters, f"/{node}/get_parameters")
        if not (lister.service_is_ready() and getter.service_is_ready()):
            self.destroy_client(lister)
            self.destroy_client(getter)
            self._pending_params.append((node, time.monotonic()))
            return

        def got_names(future) -> None:
            names = list(future.result().result.names)
            getter.call_async(GetParameters.Request(names=names)).add_done_callback(
                lambda f: self._store_parameters(node, names, f.result().values))

        lister.call_async(ListParameters.Request()).add_done_callback(got_names)

    def _retry_parameters(self) -> None:
        pending, self._pending_params = self._pending_params, []
        for node, since in pending:
            if time.monotonic() - since > 10.0:
                self.get_logger().warning(f"node {node} offers no parameter services: its parameters are not stored")
            else:
                self._request_parameters(node)
                if self._pending_params and self._pending_params[-1][0] == node:
                    self._pending_params[-1] = (node, since)

    def _store_parameters(self, node: str, names: list[str], values: list) -> None:
        params = {n: parameter_value_to_python(v) for n, v in zip(names, values)}
        self.writer.write_metadata(f"rig_sim.parameters.{node}", streams.metadata_record(params))

    # ------------------------------------------------------------------ end of test
    def _check_finished(self) -> None:
        if not self.get_parameter("stop_on_finish").value or self._final is None:
            return
        _, samples = self._final
        streams = [t for t in STREAMS if t in self._subscribed]
        complete = all(self._last_index.get(t, 0) >= samples for t in streams)
        if complete or time.monotonic() - self._final_since > 5.0:
            if not complete:
                self.get_logger().warning(f"test ended but streams stopped at {self._last_index} of {samples} samples")
            self.done = True

    def close(self) -> None:
        """End the bag cleanly (summary, final metadata.yaml)."""
        self.writer.close()
        self.get_logger().info(f"bag closed: {self.output} ({self.writer.message_count} messages)")


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run rig_sim recorder``."""
    rclpy.init(args=args)
    node = RecorderNode()
    try:
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.close()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
