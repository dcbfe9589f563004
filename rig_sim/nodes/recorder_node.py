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

Trust: the recorder follows one test (``test_id``, or the first it hears and then each next one once that has
ended) of one rig (the rig named in its description, ``rig_sim.nodes.peers``); the description or status of another
test or another rig (e.g. a player replaying an old bag, a second rig in the domain) is ignored with a warning and not
written. A block whose samples were already recorded (a restarted publisher, a replay) is not written again.
An I/O error (disk full, file too large) ends the recording: what was written is closed as well as the
error allows, an ERROR goes to ``/recorder/diagnostics`` (the rig then reports a fault) and the exit code is 4.
"""

from __future__ import annotations

import sys
import time
from collections import deque
from datetime import datetime
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import DurabilityPolicy, QoSProfile

from rig_interfaces.msg import Progress
from rig_sim import streams, topics
from rig_sim.bag import qos as bag_qos
from rig_sim.bag import serde
from rig_sim.bag.writer import BagWriter
from rig_sim.nodes import nodeutil, qos, teardown
from rig_sim.nodes.nodeutil import Param
from rig_sim.nodes.typeutil import message_class

DEFAULT_TOPICS = list(topics.RECORDED)
STREAMS = topics.STREAMS
#: I/O errors are reported here (DiagnosticStatus ERROR, hardware_id = the test id); the rig listens
TOPIC_DIAGNOSTICS = topics.DIAGNOSTICS_RECORDER
PARAMETERS: list[Param] = [
    Param("output", "bags/rig_<YYYYmmdd_HHMMSS>", "bag directory to create (must not exist)", None),
    Param("topics", DEFAULT_TOPICS, "topics to record (types found in the DDS graph)", None),
    Param("compression", "zstd", "chunk compression", ("zstd", "lz4", "none")),
    Param("chunk_size", 1 << 20, "uncompressed chunk size [bytes]", (1024, 1 << 30)),
    Param("flush_interval", 1.0, "finish a chunk at least this often [s], bounding what a SIGKILL can lose",
          (0.01, 3600.0)),
    Param("stop_on_finish", False, "end the bag once the rig's test has finished/faulted and its last sample is "
          "recorded", None),
    Param("parameter_nodes", ["rig", "suspension"], "nodes whose parameters are stored in the bag at each test "
          "start", None),
    Param("test_id", "", "the test to record; empty = the first one heard, then each next one after it ended",
          None),
]
SUMMARY = __doc__.split("\n\n")[0]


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
        nodeutil.declare(self, [p._replace(default=f"bags/rig_{stamp}") if p.name == "output" else p
                                for p in PARAMETERS])
        nodeutil.check_choices(self, PARAMETERS)
        self.output = Path(self.get_parameter("output").value)
        self.writer = BagWriter(self.output, chunk_size=int(self.get_parameter("chunk_size").value),
                                compression=self.get_parameter("compression").value,
                                flush_interval=float(self.get_parameter("flush_interval").value))
        self._wanted = list(self.get_parameter("topics").value)
        self._subscribed: set[str] = set()
        self._progress_pub = self.create_publisher(Progress, topics.PROGRESS, qos.PROGRESS)
        self._diag_pub = self.create_publisher(DiagnosticStatus, TOPIC_DIAGNOSTICS, qos.PROGRESS)
        self._follow = str(self.get_parameter("test_id").value)
        self._test_id = ""
        self._test_ended = True  # no test followed yet: the first one heard (or ``test_id``) is taken
        self._test_start: int | None = None  # start stamp of the followed test [ns]
        self._rig = ""  # identity of the rig that runs the followed test ("" = untagged / none yet)
        self._warned: set[str] = set()
        self._written: dict[tuple[str, int], int] = {}  # (stream, start stamp [ns]) -> next sample index written
        self.duplicates = 0
        self.io_error = ""
        self._last_index: dict[str, int] = {}
        #: (writer's message count once the block was written, next sample index after it) of the actuator blocks
        #: not yet durable, and the next index of the last durable one: what /rig/progress says is in the bag
        self._unsaved: deque[tuple[int, int]] = deque()
        self._saved_index = 0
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
                sub_qos = qos.LATCHED if latched else qos.OTHER
            else:
                continue
            # two-argument callback: rclpy passes the message info too (source_timestamp = the send time)
            self.create_subscription(message_class(msgtype), topic,
                                     lambda data, info, t=topic, m=msgtype: self._on_message(t, m, data, info),
                                     sub_qos, raw=True)
            self._subscribed.add(topic)
        self._retry_parameters()
        self._flush_due()
        self._check_finished()

    def _register(self, topic: str, msgtype: str) -> None:
        infos = self.get_publishers_info_by_topic(topic)
        offered = [offered_qos(i.qos_profile) for i in infos]
        if not offered and topic in topics.RECORDED:
            offered = [bag_qos.offered_for(topic)]
        self.writer.add_topic(topic, msgtype, offered)
        self.get_logger().info(f"recording {topic} [{msgtype}]")

    def _warn_once(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text)

    def _on_message(self, topic: str, msgtype: str, data: bytes, info: dict | None = None) -> None:
        """Write one message (guarded: an I/O error ends the bag cleanly, a bad message is only logged)."""
        if self.done:
            return  # ended (finished, or an I/O error): nothing more is written
        try:
            self._handle(topic, msgtype, data, info)
        except OSError as exc:  # disk full, file too large, ...: end the bag, tell the rig
            self._io_failure(exc)
        except Exception as exc:  # a message that cannot be decoded must not kill the recording
            self._warn_once(f"bad:{topic}", f"{topic}: a message could not be handled ({type(exc).__name__}: {exc})")

    def _handle(self, topic: str, msgtype: str, data: bytes, info: dict | None) -> None:
        """Log time = now (receive), publish time = the sender's source timestamp, as rosbag2."""
        now = time.time_ns()
        head = None
        if topic in STREAMS:
            head = serde.decode(msgtype, data)
            stamp = head["header"]["stamp"]
            key = (topic, int(stamp["sec"]) * 1_000_000_000 + int(stamp["nanosec"])
                   - int(head["first_index"]) * streams.period_ns(float(head["sample_period"])))
            if self._test_start is not None and key[1] != self._test_start and not self._test_ended:
                self._warn_once(f"foreign:{key[1]}", f"{topic}: blocks of another test (start stamp {key[1]} ns) "
                                                     f"ignored: recording test {self._test_id!r}")
                return
            if int(head["first_index"]) < self._written.get(key, 0):
                self.duplicates += 1  # these sample indices are in the bag already: never write them twice
                self._warn_once(f"dup:{topic}", f"{topic}: block from sample {head['first_index']} is already "
                                                f"recorded (next {self._written[key]}): not written again")
                return
        if topic == topics.TEST and not self._accept_test(serde.decode(msgtype, data)):
            return
        status = serde.decode(msgtype, data) if topic == topics.STATUS else None
        if status is not None and not self._accept_status(status):
            return
        if topic not in self.writer.topics:
            self._register(topic, msgtype)
        sent = int((info or {}).get("source_timestamp", 0) or 0)
        self.writer.write(topic, data, now, sent if sent > 0 else now)
        if topic == topics.TEST:
            self._on_test(serde.decode(msgtype, data))
        elif status is not None:
            if status["state_name"] in ("finished", "fault") and status["test_id"] == self._test_id:
                self._final = (status["test_id"], int(status["samples"]))
                self._final_since = time.monotonic()
                self._test_ended = True
        elif head is not None:
            nxt = int(head["first_index"]) + int(head["count"])
            self._written[key] = nxt
            self._last_index[topic] = max(self._last_index.get(topic, 0), nxt)
            if topic == topics.ACTUATOR:
                self._unsaved.append((self.writer.message_count, nxt))
                self._report_progress(nxt)

    def _report_progress(self, received: int) -> None:
        """/rig/progress: ``next_index`` = what was received (the rig's back-pressure must not wait for a chunk),
        ``written_index`` = what the bag holds durably (whole chunks that metadata.yaml counts)."""
        durable = self.writer.durable_count
        while self._unsaved and self._unsaved[0][0] <= durable:
            self._saved_index = self._unsaved.popleft()[1]
        self._progress_pub.publish(Progress(consumer=self.get_name(), test_id=self._test_id, next_index=received,
                                            written_index=self._saved_index))

    def _flush_due(self) -> None:
        """Timer: a chunk whose flush_interval has passed reaches the file (and the rig hears it is written) also
        while no message comes -- after the test's last block, or while the streams pause."""
        if self.done or not self._unsaved:
            return
        try:
            self.writer.flush_if_due()
        except OSError as exc:
            self._io_failure(exc)
            return
        if self.writer.durable_count >= self._unsaved[0][0]:
            self._report_progress(self._last_index.get(topics.ACTUATOR, 0))

    def _accept_status(self, status: dict[str, Any]) -> bool:
        """Write this status? While a test is followed: only its own, from its rig (others: warned once, dropped)."""
        tid, rig = str(status["test_id"]), nodeutil.rig_of_status(str(status["header"]["frame_id"]))
        if self._test_ended or (tid == self._test_id and (not self._rig or rig == self._rig)):
            return True
        who = f"rig {rig}" if rig else "a publisher without a rig id (a replay?)"
        self._warn_once(f"status:{tid}:{rig}", f"status '{status['state_name']}' of test {tid!r} from {who} ignored "
                        f"(not written): recording test {self._test_id!r} of rig {self._rig or '?'}")
        return False

    def _accept_test(self, desc: dict[str, Any]) -> bool:
        """Follow this test description? (``test_id`` if set; else a new test only after the followed one ended;
        while one is followed, never a description of another rig.)"""
        tid = str(desc["test_id"])
        rig = nodeutil.rig_of_description(str(desc["parameters_yaml"]))
        if not self._test_ended and self._rig and rig != self._rig:
            self._warn_once(f"rig:{rig}", f"test description of {tid!r} from a second rig in this domain "
                            f"({rig or 'no rig id'}) ignored: recording test {self._test_id!r} of rig {self._rig}")
            return False
        if tid == self._test_id:
            return True
        if (self._follow and tid != self._follow) or (not self._follow and not self._test_ended):
            self._warn_once(f"test:{tid}", f"test description of {tid!r} ignored: recording test "
                            f"{self._follow or self._test_id!r}")
            return False
        return True

    def _io_failure(self, exc: OSError) -> None:
        """End the recording after an I/O error: close what was written, ERROR on diagnostics (the rig listens)."""
        self.io_error = f"bag {self.output}: {exc.strerror or exc} (errno {exc.errno})"
        self.done = True
        self.get_logger().error(f"I/O error, recording ended: {self.io_error}")
        self._diag_pub.publish(DiagnosticStatus(
            level=DiagnosticStatus.ERROR, name="recorder: bag", message=f"I/O error, recording ended: {self.io_error}",
            hardware_id=self._test_id, values=[KeyValue(key="errno", value=str(exc.errno)),
                                               KeyValue(key="path", value=str(self.output))]))

    def _on_test(self, desc: dict[str, Any]) -> None:
        if str(desc["test_id"]) != self._test_id:
            self.get_logger().info(f"recording test {desc['test_id']}")
        self._test_id = str(desc["test_id"])
        self._rig = nodeutil.rig_of_description(str(desc["parameters_yaml"]))
        stamp = desc["start_stamp"]
        self._test_start = int(stamp["sec"]) * 1_000_000_000 + int(stamp["nanosec"])
        self._test_ended = False
        self._last_index = {}
        self._unsaved.clear()
        self._saved_index = 0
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
        if self.done:
            return
        params = {n: parameter_value_to_python(v) for n, v in zip(names, values)}
        try:
            self.writer.write_metadata(f"rig_sim.parameters.{node}", streams.metadata_record(params))
        except OSError as exc:
            self._io_failure(exc)

    # ------------------------------------------------------------------ end of test
    def _check_finished(self) -> None:
        if not self.get_parameter("stop_on_finish").value or self._final is None:
            return
        _, samples = self._final
        streams = [t for t in STREAMS if t in self._subscribed]
        complete = all(self._last_index.get(t, 0) >= samples for t in streams)
        if complete or time.monotonic() - self._final_since > 5.0:
            if not complete:
                short = {t: self._last_index.get(t, 0) for t in streams if self._last_index.get(t, 0) < samples}
                self.get_logger().warning(f"test ended but streams stopped short of its {samples} samples (samples "
                                          f"recorded per stream; 0 = nothing received): {short}")
            self.done = True

    def close(self) -> None:
        """End the bag cleanly (summary, final metadata.yaml); after an I/O error as well as that error allows."""
        try:
            self.writer.close()
        except Exception as exc:  # after an I/O error the summary may not fit any more
            # the writer recounted the file: metadata.yaml (if it could be written) has these messages
            self.get_logger().error(f"bag {self.output} could not be closed cleanly ({exc}): the "
                                    f"{self.writer.message_count} messages in the chunks written before the error "
                                    "are readable (analysis.reader tolerates the missing summary)")
            return
        dup = f"; {self.duplicates} duplicate blocks not written" if self.duplicates else ""
        w, cpu = self.writer, time.process_time()
        self.get_logger().info(f"bag closed: {self.output} ({w.message_count} messages{dup}); metadata.yaml rewritten "
                               f"{w.metadata_writes} times in {w.metadata_seconds * 1e3:.1f} ms = "
                               f"{100 * w.metadata_seconds / max(cpu, 1e-9):.2f} % of the recorder's CPU time "
                               f"({cpu:.2f} s)")


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run rig_sim recorder``; exit codes in ``rig_sim.nodes.nodeutil``."""
    nodeutil.exit_if_help("recorder", SUMMARY, PARAMETERS, args)
    nodeutil.install_signal_handlers()
    if nodeutil.stop_requested():
        sys.exit(nodeutil.EXIT_OK)  # stopped while starting up: no bag was created
    nodeutil.init_ros(args)
    node = nodeutil.create_node("recorder", RecorderNode)  # e.g. the output exists or cannot be created -> exit 2
    try:
        nodeutil.spin_while(node, lambda: not node.done, timeout=0.1)
        if node.io_error:  # let the ERROR reach the rig before leaving
            deadline = time.monotonic() + 1.0
            while rclpy.ok() and time.monotonic() < deadline and not nodeutil.stop_requested():
                rclpy.spin_once(node, timeout_sec=0.05)
            # and every reliable reader of the diagnostics (the rig, a monitor) has acknowledged it (<= 5 s)
            nodeutil.flush(node, [node._diag_pub], 5.0)
    finally:
        node.close()
        code = nodeutil.EXIT_IO if node.io_error else nodeutil.EXIT_OK
        teardown.leave(node, code)
    sys.exit(code)


if __name__ == "__main__":
    main()
