"""The rig node (``ros2 run rig_sim rig``): owns the four posts of the 4-poster.

It turns a test description into per-post commands (``rig_sim.rig.profiles``), runs them through the
actuator servos and limits (``rig_sim.rig.actuator``) and publishes blocks of consecutive samples on
``/rig/actuator_state``, the latched test description on ``/rig/test``, the latched status on
``/rig/status`` (on every change and at 2 Hz while a test runs: elapsed, planned duration, %, margin to
each limit, consumer progress) and ``/clock``. Services: ``/rig/start_test``, ``/rig/stop``, ``/rig/abort``.

Timing: samples are produced on the sample grid of the test (1 kHz default) and stamped
``start_stamp + k * sample_period`` where ``start_stamp`` is the wall clock at the start of the test,
rounded to the millisecond (recorded in the test description). With ``real_time_factor`` > 0 blocks
are released when their last sample is due at that rate; with 0 the rig runs as fast as its
consumers allow: it releases a block only when every consumer named in ``consumers`` has reported on
``/rig/progress`` that it has processed all but ``window_blocks`` blocks (back-pressure, no loss).

Its rooms: :mod:`rig_sim.nodes.rig_params` (the parameter tables), :mod:`rig_sim.nodes.rig_test` (the running
test's state), :mod:`rig_sim.nodes.rig_pacing` (block release and publication), :mod:`rig_sim.nodes.rig_services`
(services and parameter changes); this module holds the node: start, end, status, consumers and peers.

Trust: every service and subscription callback refuses bad input with a reason (never raises); a consumer
that reported progress and then stops (or leaves the DDS graph) is "lost" -- the rig says so in its status
and log and aborts or continues by ``on_consumer_lost``; an ERROR on a consumer's diagnostics topic about
this test (the recorder's disk full, the suspension's model blow-up) ends the test in FAULT with its reason.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from rig_interfaces.msg import ActuatorState, Progress, RigStatus, TestDescription
from rig_interfaces.srv import StartTest, StopTest
from rig_sim import memory, streams, topics
from rig_sim.errors import ParameterError
from rig_sim.model.params import load_vehicle
from rig_sim.nodes import nodeutil, qos, teardown
from rig_sim.nodes.convert import to_ros
from rig_sim.nodes.peers import FRESH_S, RigPeers
from rig_sim.nodes.rig_pacing import RigPacing
from rig_sim.nodes.rig_params import ALL_PARAMETERS, NODE_PARAMETERS, RIG_PARAMETERS, TEST_PARAMETERS  # noqa: F401 (tables read here)
from rig_sim.nodes.rig_services import RigServices
from rig_sim.nodes.rig_test import STATE_NAMES, RunningTest
from rig_sim.nodes.timing import BlockTimes
from rig_sim.paths import config_dir
from rig_sim.rig import preflight
from rig_sim.rig.actuator import ActuatorBank, ActuatorLimits, ServoParams
from rig_sim.rig.description import RigParameters, TestSpec
from rig_sim.rig.profiles import command_track

#: exit code of the rig when its (exit_on_finish) test ended in a fault
EXIT_FAULT = nodeutil.EXIT_FAULT
#: period of the status while a test runs [s] (2 Hz)
STATUS_PERIOD = 0.5
#: autostart listens this long [s] for the status of another rig in the domain (4 DDS announcement periods)
PEER_DISCOVERY = 1.0
#: consumers' diagnostics topics the rig listens to (DiagnosticStatus; an ERROR about the running test ends it)
DIAGNOSTICS_TOPICS = topics.DIAGNOSTICS
_SPEC = TestSpec()

SUMMARY = __doc__.split("\n\n")[0]
_present = nodeutil.present


class RigNode(RigServices, RigPacing, Node):
    """The 4-poster rig: test description in, post motion out."""

    def __init__(self) -> None:
        super().__init__("rig")
        nodeutil.declare(self, ALL_PARAMETERS)
        self._params = {p.name: p for p in ALL_PARAMETERS}
        self._choices = {p.name: p.allowed for p in ALL_PARAMETERS
                         if isinstance(p.allowed, tuple) and p.allowed and isinstance(p.allowed[0], str)}
        nodeutil.check_choices(self, ALL_PARAMETERS)
        self.add_on_set_parameters_callback(self._check_parameters)

        self._vehicle = load_vehicle(self.get_parameter("vehicle").value or None)
        self._pub_state = self.create_publisher(ActuatorState, topics.ACTUATOR, qos.STREAM)
        self._pub_test = self.create_publisher(TestDescription, topics.TEST, qos.LATCHED)
        self._pub_status = self.create_publisher(RigStatus, topics.STATUS, qos.LATCHED)
        self._pub_clock = self.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        self.create_subscription(Progress, topics.PROGRESS,
                                 nodeutil.guarded(self, topics.PROGRESS, self._on_progress), qos.PROGRESS)
        # one rig per domain (rig_sim.nodes.peers): this rig's identity, and every other rig's status
        self.rig_id = nodeutil.new_rig_id(self.get_fully_qualified_name())
        self._peers = RigPeers(self.rig_id)
        self.create_subscription(RigStatus, topics.STATUS,
                                 nodeutil.guarded(self, topics.STATUS, self._on_rig_status), qos.LATCHED)
        for topic in DIAGNOSTICS_TOPICS:
            self.create_subscription(DiagnosticStatus, topic,
                                     nodeutil.guarded(self, topic, self._on_diagnostics), qos.PROGRESS)
        self.create_service(StartTest, topics.SERVICE_START,
                            nodeutil.guarded_service(self, "start_test", self._on_start, self._refuse_start))
        self.create_service(StopTest, topics.SERVICE_STOP,
                            nodeutil.guarded_service(self, "stop", self._on_stop, self._refuse_stop))
        self.create_service(StopTest, topics.SERVICE_ABORT,
                            nodeutil.guarded_service(self, "abort", self._on_abort, self._refuse_stop))

        self._test: RunningTest | None = None
        self._state = RigStatus.IDLE
        self._reason = "waiting for a test"
        self._test_id = ""
        self._fault = ("", "")  # (post, limit) of the last limit fault
        self._timer = None
        self.finished = False
        self.refused = False
        self._times = BlockTimes(("due", "begun", "stepped", "built", "published"))
        warm_s = self._warm()
        self._publish_status()
        self.create_timer(STATUS_PERIOD, self._status_tick)
        self.get_logger().info(f"ready: the per-block path and the logger run once in {warm_s:.2f} s")
        if self.get_parameter("autostart").value:
            self._autostart_t0 = time.monotonic()
            self._autostart_logged = -1.0
            self._autostart_timer = self.create_timer(0.05, self._autostart)

    def _warm(self) -> float:
        """Run the posts and the block message once, so a test's first block costs what every later one does; the
        ``ready`` log line after it makes rclpy's first log call (which scans every loaded module: a pause of a
        fraction of a second) before any test. Returns the time taken [s]."""
        t0 = time.perf_counter()
        rig = RigParameters()
        bank = ActuatorBank(ActuatorLimits.from_rig(rig), ServoParams.from_rig(rig, _SPEC.sample_period))
        z = np.zeros((4, 3))
        to_ros(ActuatorState(), streams.actuator_state_dict(bank.step_block(z, z, z), 0))
        return time.perf_counter() - t0

    # -------------------------------------------------------------- consumers in the graph
    def _subscriber_names(self, topic: str) -> set[str]:
        return {i.node_name for i in self.get_subscriptions_info_by_topic(topic)}

    def _autostart(self) -> None:
        """Start the parameter-described test once every consumer subscribes (or the wait is over)."""
        consumers = [c for c in self.get_parameter("consumers").value if c]  # [''] = none, not a node named ''
        wanted = len(consumers)
        waited = time.monotonic() - self._autostart_t0
        limit = self.get_parameter("autostart_wait").value
        # every consumer, by name, listens to the actuator stream and to the (latched) test description. Not a
        # count of subscribers: any other one (a foxglove node, a monitor) would stand in for a consumer whose
        # discovery is still under way, and the test would start without it
        names = self._subscriber_names(topics.ACTUATOR) & self._subscriber_names(topics.TEST)
        missing = [c for c in consumers if not _present(c, names)]
        # another rig may be running a test in this domain: hear its status first (one rig per domain). A running
        # rig publishes its status at 2 Hz, so a status publisher silent for FRESH_S after discovery is not one
        # (a player without publish_status, a monitor): it must not hold the start for the whole autostart_wait
        hearing = waited < PEER_DISCOVERY + FRESH_S and self._peers.unheard(self.count_publishers(topics.STATUS))
        if (waited < PEER_DISCOVERY or hearing) and waited < limit:
            return
        ready = wanted - len(missing)
        if missing and waited < limit:
            if waited - self._autostart_logged >= 2.0 or self._autostart_logged < 0:
                self._autostart_logged = waited
                self.get_logger().info(f"waiting for consumers: missing {', '.join(missing)} ({ready} of {wanted}"
                                       f" subscribed, {waited:.1f} s of {limit:.1f} s)")
            return
        self.destroy_timer(self._autostart_timer)
        if ready < wanted:
            self.get_logger().warning(f"autostart: only {ready} of {wanted} consumers subscribed after "
                                      f"{waited:.1f} s; starting anyway")
        try:
            ok, message, _ = self.start(self._spec_from_parameters(self.get_parameter("test_id").value))
        except ParameterError as exc:
            ok, message = False, f"test refused: {exc}"
        if not ok:
            self.get_logger().error(message)
            self.refused = True
            self.finished = True

    def _on_progress(self, msg: Progress) -> None:
        test = self._test
        if test is None or msg.test_id != test.spec.test_id:
            return  # progress of another test (a replay, an old consumer): not ours
        c = str(msg.consumer)
        test.progress[c] = max(test.progress.get(c, 0), int(msg.next_index))
        test.written[c] = max(test.written.get(c, 0), int(msg.written_index))
        test.progress_time[c] = time.monotonic()
        if c in test.lost and self._running():  # a restarted consumer reports again
            self.get_logger().info(f"test {test.spec.test_id}: consumer {c} is back (was lost: {test.lost.pop(c)})")

    def _on_diagnostics(self, msg: DiagnosticStatus) -> None:
        """An ERROR of a consumer about this test (e.g. the recorder's disk is full) -> FAULT with its reason."""
        if _level(msg.level) < _level(DiagnosticStatus.ERROR):
            return
        if not self._test_id or msg.hardware_id != self._test_id:
            return  # about another test (or no test): not ours
        reason = f"{msg.name}: {msg.message}"
        if self._running():
            self._end(RigStatus.FAULT, f"consumer error, test aborted: {reason}")
        elif self._state != RigStatus.FAULT:
            # the test had ended, but what it produced is not complete (e.g. the bag could not be written)
            self._set_state(RigStatus.FAULT, f"consumer error after the test: {reason}")
            self.get_logger().error(self._reason)

    def _on_rig_status(self, msg: RigStatus) -> None:
        """Another rig's status (rig_sim.nodes.peers): noted and logged once; a test of ours that started after
        another rig's running test (or with it, at a larger rig id) is aborted."""
        line = self._peers.heard(msg, time.time_ns(), time.monotonic())
        if line:
            self.get_logger().warning(line)
        if self._running():
            reason = self._peers.must_yield(self._test.elapsed, time.monotonic())
            if reason:
                self._end(RigStatus.FAULT, reason)

    # -------------------------------------------------------------- the test
    def _running(self) -> bool:
        return self._state in (RigStatus.SETTLING, RigStatus.RUNNING)

    def start(self, spec: TestSpec) -> tuple[bool, str, str]:
        """Validate and start ``spec``; return (accepted, message, test id)."""
        if self._running():
            return False, f"test {self._test_id} is running: stop or abort it first", ""
        other = self._peers.active(time.monotonic())
        if other:
            return False, f"test refused: {other} (one rig per domain: stop it, or use another ROS_DOMAIN_ID)", ""
        if spec.drive_file and not Path(spec.drive_file).is_absolute() and not Path(spec.drive_file).exists():
            # a relative drive file in a params file from config/tests/ is relative to that folder
            candidate = config_dir() / "tests" / spec.drive_file
            if candidate.exists():
                spec = dataclasses.replace(spec, drive_file=str(candidate))
        try:
            spec.validate()
            rig = spec.rig()
            # the command track and its pre-flight copy (3 arrays of 4 posts, float64): refused before they exist
            need = memory.track_bytes(spec.duration, spec.sample_period)
            memory.check("duration", spec.duration, need, "a duration", " for the command track")
            track = command_track(spec, self._vehicle)
            bank = ActuatorBank(ActuatorLimits.from_rig(rig), ServoParams.from_rig(rig, spec.sample_period))
            checked = preflight.check_track(track, rig, spec.sample_period)
        except (ParameterError, FileNotFoundError, OSError) as exc:
            return False, f"test refused: {exc}", ""
        if not checked.ok:
            if self.get_parameter("preflight").value != "allow":
                refusal = preflight.PreflightError(checked, "the rig parameter preflight:=allow")
                return False, f"test refused: {refusal}", ""
            self.get_logger().warning("pre-flight: running into the limit on purpose (preflight:=allow): "
                                      f"{checked.breach_text()}")
        now_ns = time.time_ns()
        start_ns = (now_ns // 1_000_000) * 1_000_000
        # the pacing clock starts at the stamp of sample 0, and the block timer at once (its ticks fall one block
        # period apart from here, each just after a block's last sample is due)
        wall0 = time.monotonic() - (now_ns - start_ns) / 1e9
        block = int(self.get_parameter("block_size").value)
        rtf = float(self.get_parameter("real_time_factor").value)
        self._timer = self.create_timer(max(block * spec.sample_period / rtf, 0.001) if rtf > 0 else 0.0005,
                                        self._tick)
        if not spec.test_id:
            spec = dataclasses.replace(spec, test_id=f"{spec.profile}-{start_ns // 1_000_000}")
        tagged = nodeutil.tag_rig(spec.parameters_yaml, self.rig_id)  # who runs it: one rig per domain
        description = to_ros(TestDescription(), {**spec.to_dict(), "start_stamp": streams.time_dict(start_ns),
                                                 "parameters_yaml": tagged})
        self._pub_test.publish(description)
        self._test = RunningTest(spec=spec, rig=rig, track=track, bank=bank, start_ns=start_ns, block=block,
                                 rtf=rtf, wall0=wall0,
                                 consumers=[c for c in self.get_parameter("consumers").value if c],
                                 window=int(self.get_parameter("window_blocks").value))
        self._test_id = spec.test_id
        self._fault = ("", "")
        self._times.reset()
        self._set_state(RigStatus.SETTLING if spec.start_delay > 0 else RigStatus.RUNNING,
                        f"test {spec.test_id} started: {spec.profile}, {spec.duration} s")
        self.get_logger().info(f"test {spec.test_id} started: {spec.profile} {spec.mode}, {spec.duration} s, "
                               f"{track.n} samples, block {block}, real-time factor "
                               f"{rtf or 'as fast as possible'}, consumers {self._test.consumers}")
        return True, f"test {spec.test_id} started", spec.test_id


    def _end(self, state: int, reason: str) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        self._set_state(state, reason)
        # one logging call site per severity (rclpy refuses a call site used at two severities)
        if state == RigStatus.FAULT:
            self.get_logger().error(f"test {self._test_id} ended in FAULT: {reason}")
        else:
            self.get_logger().info(f"test {self._test_id} ended: {reason}")
        self.get_logger().info(f"test {self._test_id}: " + self._times.summary())
        self._times.dump(self.get_name())
        if self.get_parameter("exit_on_finish").value:
            self.finished = True

    def flush(self, timeout_s: float) -> list[str]:
        """Wait up to ``timeout_s`` [s] until every reliable subscriber has acknowledged the samples, the description
        and the final status (``nodeutil.flush``); returns what is missing. (Every consumer subscribed before the
        test started, see ``_autostart``, so its readers are among those waited for.)"""
        return nodeutil.flush(self, (self._pub_state, self._pub_test, self._pub_status), timeout_s)

    def interrupt(self, signame: str) -> None:
        """A SIGINT / SIGTERM: a running test ends in FAULT (posts frozen) with that reason."""
        if self._running():
            self._end(RigStatus.FAULT, f"aborted: the rig was stopped by {signame}")

    # -------------------------------------------------------------- consumer watch + 2 Hz status
    def _status_tick(self) -> None:
        if not self._running():
            return
        self._watch_consumers()
        if self._running():
            self._publish_status()

    def _watch_consumers(self) -> None:
        test = self._test
        now = time.monotonic()
        timeout = float(self.get_parameter("consumer_timeout").value)
        names = self._subscriber_names(topics.ACTUATOR)
        for c in test.consumers:
            if c in test.lost:
                continue
            why = ""
            if _present(c, names):
                test.in_graph.add(c)
            elif c in test.in_graph:
                why = "left the DDS graph"
            if not why and c in test.progress_time and test.progress.get(c, 0) < test.next \
                    and now - test.progress_time[c] > timeout:
                why = f"no progress for {now - test.progress_time[c]:.1f} s"
            if why:
                self._consumer_lost(c, f"{c} at sample {test.held(c)}{test.unwritten(c)} ({why})")
                if not self._running():
                    return

    def _consumer_lost(self, consumer: str, text: str) -> None:
        test = self._test
        test.lost[consumer] = text
        action = self.get_parameter("on_consumer_lost").value
        if action == "abort":
            self._end(RigStatus.FAULT, f"consumer lost, test aborted (on_consumer_lost=abort): {text}")
        else:
            self.get_logger().warning(f"test {test.spec.test_id}: consumer lost, continuing "
                                      f"(on_consumer_lost=continue): {text}")
            self._set_state(self._state, f"test {test.spec.test_id} running; consumer lost: {text}")

    # -------------------------------------------------------------- status
    def _set_state(self, state: int, reason: str) -> None:
        self._state, self._reason = state, reason
        self._publish_status()

    def _publish_status(self) -> None:
        post, limit = self._fault if self._state == RigStatus.FAULT else ("", "")
        msg = RigStatus(state=self._state, state_name=STATE_NAMES[self._state], reason=self._reason,
                        test_id=self._test_id, fault_post=post, fault_limit=limit)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.rig_id
        test = self._test
        if test is not None:
            msg.samples = int(test.next)
            msg.elapsed = test.elapsed
            msg.duration = float(test.spec.duration)
            msg.percent = min(100.0, 100.0 * test.next / max(test.n, 1)) if not test.finish_reason else \
                min(100.0, 100.0 * test.elapsed / max(test.spec.duration, 1e-12))
            msg.stroke_margin, msg.velocity_margin, msg.acceleration_margin = test.margins()
            msg.consumers = list(test.consumers)
            msg.consumer_next_index = [int(test.progress.get(c, 0)) for c in test.consumers]
            msg.consumer_written_index = [int(test.held(c)) for c in test.consumers]
        self._pub_status.publish(msg)

    @property
    def state_name(self) -> str:
        """Name of the current state (idle, settling, running, finished, fault)."""
        return STATE_NAMES[self._state]



def _level(value: object) -> int:
    """DiagnosticStatus level (a bytes of length 1 in rclpy) -> int."""
    return value[0] if isinstance(value, (bytes, bytearray)) else int(value)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run rig_sim rig``; exit codes in ``rig_sim.nodes.nodeutil``."""
    nodeutil.exit_if_help("rig", SUMMARY, ALL_PARAMETERS, args)
    nodeutil.install_signal_handlers()
    if nodeutil.stop_requested():
        sys.exit(nodeutil.EXIT_OK)  # stopped while starting up: nothing was started

    nodeutil.init_ros(args)
    node = nodeutil.create_node("rig", RigNode)
    code = nodeutil.EXIT_OK
    try:
        nodeutil.spin_while(node, lambda: not node.finished)
        if nodeutil.stop_requested():
            node.interrupt("SIGINT" if nodeutil._Signals.received == 2 else "SIGTERM")
        # let reliable subscribers fetch the last samples and the final status before leaving: after a test, until
        # every one has acknowledged them (an event, not a time); stopped with no test to end, a moment's spin
        if node.finished and nodeutil._Signals.count < 2:
            # stopped by a signal, the consumers are being stopped too (a session, a teardown): be brief, as the
            # suspension is -- a reader that died is only dropped by DDS at its lease's end and never acknowledges
            missing = node.flush(1.0 if nodeutil.stop_requested() else 5.0)
            if missing:
                node.get_logger().warning("leaving before every consumer got everything: " + "; ".join(missing))
        else:
            deadline = time.monotonic() + 0.3
            while rclpy.ok() and time.monotonic() < deadline and nodeutil._Signals.count < 2:
                nodeutil.spin_once(node, 0.05)
        if nodeutil.stop_requested():
            code = nodeutil.EXIT_OK  # stopped cleanly by a signal (the test, if any, ended in FAULT)
        elif node.refused:
            code = nodeutil.EXIT_USAGE
        elif node.finished and node.state_name == "fault":
            code = nodeutil.EXIT_FAULT
    finally:
        teardown.leave(node, code)
    sys.exit(code)


if __name__ == "__main__":
    main()
