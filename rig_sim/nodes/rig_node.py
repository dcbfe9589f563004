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

Trust: every service and subscription callback refuses bad input with a reason (never raises); a consumer
that reported progress and then stops (or leaves the DDS graph) is "lost" -- the rig says so in its status
and log and aborts or continues by ``on_consumer_lost``; an ERROR on a consumer's diagnostics topic about
this test (the recorder's disk full, the suspension's model blow-up) ends the test in FAULT with its reason.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from rig_interfaces.msg import ActuatorState, Progress, RigStatus, TestDescription
from rig_interfaces.srv import StartTest, StopTest
from rig_sim import memory, streams, topics
from rig_sim.errors import ParameterError
from rig_sim.model.params import load_vehicle
from rig_sim.nodes import nodeutil, qos
from rig_sim.nodes.convert import to_ros
from rig_sim.nodes.nodeutil import Param
from rig_sim.nodes.peers import FRESH_S, RigPeers
from rig_sim.nodes.timing import BlockTimes
from rig_sim.paths import config_dir
from rig_sim.rig import preflight
from rig_sim.rig.actuator import ActuatorBank, ActuatorLimits, ServoParams
from rig_sim.rig.description import RigParameters, TestSpec
from rig_sim.rig.profiles import command_track, ramp_down

#: exit code of the rig when its (exit_on_finish) test ended in a fault
EXIT_FAULT = nodeutil.EXIT_FAULT
#: period of the status while a test runs [s] (2 Hz)
STATUS_PERIOD = 0.5
#: sample 0 waits at most this long [s] for every reader of /rig/test to acknowledge the description (a live reader
#: acknowledges it long before sample 0 is due: the bound only matters for a reader that died while still matched)
DESCRIPTION_ACK_WAIT = 2.0
#: autostart listens this long [s] for the status of another rig in the domain (4 DDS announcement periods)
PEER_DISCOVERY = 1.0
#: consumers' diagnostics topics the rig listens to (DiagnosticStatus; an ERROR about the running test ends it)
DIAGNOSTICS_TOPICS = topics.DIAGNOSTICS
ON_CONSUMER_LOST = ("abort", "continue")
_SPEC = TestSpec()

#: Generated from the core's dataclasses: each default, meaning, unit and range is the field's own (FieldSpec).
TEST_PARAMETERS: list[Param] = nodeutil.params_of(TestSpec, exclude=("test_id", "start_stamp", "parameters_yaml"))
RIG_PARAMETERS: list[Param] = nodeutil.params_of(RigParameters)
NODE_PARAMETERS: list[Param] = [
    Param("block_size", 50, "samples per published message (1 = one message per sample) [-]", (1, 10000)),
    Param("real_time_factor", 1.0, "test time / wall time [-]; 0 = as fast as the consumers allow", (0.0, 1000.0)),
    Param("consumers", ["suspension"], "consumers (node names) that gate the start, the as-fast-as-possible mode "
          "and are watched for loss", None),
    Param("window_blocks", 20, "blocks a consumer may lag behind in as-fast-as-possible mode [-]", (1, 100000)),
    Param("autostart", False, "start the test described by the parameters when the node starts", None),
    Param("autostart_wait", 10.0, "autostart waits up to this long [s] for one subscriber of the actuator state per "
          "consumer", (0.0, 3600.0)),
    Param("exit_on_finish", False, "shut the node down when the test has finished or faulted", None),
    Param("vehicle", "", "vehicle YAML (wheelbase for the road delay); empty = the Logan default", None),
    Param("test_id", "", "id of the autostarted test; empty = profile + start time", None),
    Param("on_consumer_lost", "abort", "what a lost consumer (no progress for consumer_timeout, or gone from the "
          "graph) does to the running test", ON_CONSUMER_LOST),
    Param("consumer_timeout", 5.0, "a consumer with work outstanding and no progress for this long is lost [s]",
          (0.1, 3600.0)),
    Param("preflight", preflight.CHOICES[0], "a test whose posts would pass a stroke, velocity or acceleration "
          "limit (pre-flight check of its command track before anything moves): refuse it, or allow it (run into the "
          "limit: the rig faults there; stated in the log)", preflight.CHOICES),
]
ALL_PARAMETERS = TEST_PARAMETERS + RIG_PARAMETERS + NODE_PARAMETERS
SUMMARY = __doc__.split("\n\n")[0]


@dataclass
class RunningTest:
    """The test the rig is running: its commands, posts, pacing and what the consumers reported."""

    spec: TestSpec
    rig: RigParameters
    track: object  # rig_sim.rig.profiles.CommandTrack
    bank: object  # rig_sim.rig.actuator.ActuatorBank
    start_ns: int  # stamp of sample 0 [ns]
    block: int  # samples per message [-]
    rtf: float  # real-time factor [-], 0 = as fast as the consumers allow
    wall0: float  # monotonic time of the start [s]
    consumers: list[str]
    window: int  # blocks a consumer may lag [-]
    next: int = 0  # index of the next sample to publish [-]
    finish_reason: str = ""
    progress: dict[str, int] = field(default_factory=dict)  # consumer -> next index it expects [-]
    written: dict[str, int] = field(default_factory=dict)  # consumer -> next index it holds durably [-]
    progress_time: dict[str, float] = field(default_factory=dict)  # consumer -> monotonic time of its last report
    in_graph: set[str] = field(default_factory=set)  # consumers seen subscribed during this test
    lost: dict[str, str] = field(default_factory=dict)  # consumer -> why it is considered lost
    peak_disp: float = 0.0  # largest |measured post displacement| so far [m]
    peak_vel: float = 0.0  # [m/s]
    peak_acc: float = 0.0  # [m/s^2]
    decile: int = 0  # last 10 % step logged
    delivered: bool = False  # every reader of /rig/test has the description (or the wait for it is over)

    @property
    def n(self) -> int:
        """Samples of the (possibly ramped-down) command track."""
        return self.track.n

    @property
    def elapsed(self) -> float:
        """Test time published so far [s]."""
        return self.next * self.spec.sample_period

    def margins(self) -> tuple[float, float, float]:
        """Stroke [m], velocity [m/s], acceleration [m/s^2] limit minus the peak so far."""
        return (self.rig.stroke_limit - self.peak_disp, self.rig.velocity_limit - self.peak_vel,
                self.rig.acceleration_limit - self.peak_acc)

    def held(self, consumer: str) -> int:
        """Next sample index ``consumer`` holds durably (the recorder: in its bag), as it reported it [-]."""
        return min(self.written.get(consumer, 0), self.progress.get(consumer, 0))

    def unwritten(self, consumer: str) -> str:
        """What ``consumer`` received but had not yet written (the recorder's chunk in progress), or ""."""
        more = self.progress.get(consumer, 0) - self.held(consumer)
        return f" ({more} more received, not written)" if more > 0 else ""

    def gating(self) -> list[str]:
        """Consumers whose progress gates the as-fast-as-possible mode (lost ones no longer do)."""
        return [c for c in self.consumers if c not in self.lost]


_present = nodeutil.present


STATE_NAMES = {RigStatus.IDLE: "idle", RigStatus.SETTLING: "settling", RigStatus.RUNNING: "running",
               RigStatus.FINISHED: "finished", RigStatus.FAULT: "fault"}


class RigNode(Node):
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

    # -------------------------------------------------------------- parameters
    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            allowed = self._choices.get(p.name)
            if allowed is not None and p.value not in allowed:
                return SetParametersResult(successful=False,
                                           reason=f"{p.name}={p.value!r} is invalid: allowed one of "
                                                  f"{list(allowed)}")
            refused = nodeutil.refusal(self._params[p.name], p.value) if p.name in self._params else ""
            if refused:
                return SetParametersResult(successful=False, reason=f"{p.name}={p.value!r} is invalid: allowed "
                                                                    f"{refused}")
            if p.name in ("block_size", "real_time_factor", "consumers", "window_blocks") and self._running():
                return SetParametersResult(successful=False, reason=f"{p.name} cannot change while a test runs")
        return SetParametersResult(successful=True)

    def _spec_from_parameters(self, test_id: str = "") -> TestSpec:
        data = {p.name: self.get_parameter(p.name).value for p in TEST_PARAMETERS}
        rig = {p.name: self.get_parameter(p.name).value for p in RIG_PARAMETERS}
        data["test_id"] = test_id
        data["rig"] = RigParameters(**rig)  # typed from the node's parameters: no YAML round trip
        return TestSpec.from_dict(data)

    # -------------------------------------------------------------- services
    @staticmethod
    def _refuse_start(response: StartTest.Response, reason: str) -> StartTest.Response:
        response.accepted, response.message, response.test_id = False, reason, ""
        return response

    @staticmethod
    def _refuse_stop(response: StopTest.Response, reason: str) -> StopTest.Response:
        response.success, response.message = False, reason
        return response

    def _on_start(self, request: StartTest.Request, response: StartTest.Response) -> StartTest.Response:
        try:
            spec = self._spec_from_request(request.test)
        except ParameterError as exc:
            self.get_logger().warning(f"start_test refused: {exc}")
            return self._refuse_start(response, f"test refused: {exc}")
        response.accepted, response.message, response.test_id = self.start(spec)
        if not response.accepted:
            self.get_logger().warning(f"start_test: {response.message}")
        return response

    def _spec_from_request(self, msg: TestDescription) -> TestSpec:
        """Fields of the request left at their message default (0, "") take the node's parameter value."""
        base = self._spec_from_parameters(msg.test_id).to_dict()
        empty = TestDescription()
        for f in dataclasses.fields(TestSpec):
            if f.name == "start_stamp":
                continue  # filled by the rig when the test starts
            value = getattr(msg, f.name)
            if value != getattr(empty, f.name):
                base[f.name] = value
        return TestSpec.from_dict(base)

    def _on_stop(self, request: StopTest.Request, response: StopTest.Response) -> StopTest.Response:
        if not self._running():
            return self._refuse_stop(response, f"no test is running (state {STATE_NAMES[self._state]})")
        self.ramp_down(request.reason or "stop requested")
        response.success, response.message = True, "ramping the posts back to 0, then finished"
        return response

    def _on_abort(self, request: StopTest.Request, response: StopTest.Response) -> StopTest.Response:
        if not self._running():
            return self._refuse_stop(response, f"no test is running (state {STATE_NAMES[self._state]})")
        self._end(RigStatus.FAULT, f"aborted: {request.reason or 'abort requested'}")
        response.success, response.message = True, "test aborted, posts frozen"
        return response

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

    def _tick(self) -> None:
        test = self._test
        if test is None or not self._running():
            return
        if not test.delivered:
            test.delivered = self._description_delivered(test)
            if not test.delivered:
                return
        if test.rtf > 0:
            # a block is released once its last sample is due at the real-time factor
            due = min(int((time.monotonic() - test.wall0) * test.rtf / test.spec.sample_period) + 1, test.n)
            while self._running() and (test.next + test.block <= due or (due == test.n > test.next)):
                self._publish_block()
            self._pace(test)
        else:
            for _ in range(8):  # a few blocks per tick, each gated by the consumers' progress
                if not self._running() or not self._consumers_ready():
                    break
                self._publish_block()

    def _description_delivered(self, test: RunningTest) -> bool:
        """Sample 0 leaves only once every matched reader of /rig/test has acknowledged the description (so a
        consumer knows the test before its first block) -- or ``DESCRIPTION_ACK_WAIT`` after the start, logged."""
        # a poll: 1 ns, as a zero timeout means 'unspecified' to rmw, i.e. wait forever
        if self._pub_test.wait_for_all_acked(Duration(nanoseconds=1)):
            return True
        waited = time.monotonic() - test.wall0
        if waited < DESCRIPTION_ACK_WAIT:
            return False
        self.get_logger().warning(f"test {test.spec.test_id}: the description was not acknowledged by every reader "
                                  f"of {topics.TEST} within {waited:.1f} s; releasing sample 0 anyway")
        return True

    def _pace(self, test: RunningTest) -> None:
        """Real time: a last block shorter than the others is due before the next block tick; tick then."""
        left = test.n - test.next
        if 0 < left < test.block and self._timer is not None:
            due = test.wall0 + (test.n - 1) * test.spec.sample_period / test.rtf
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(max(due - time.monotonic(), 0.001), self._tick)

    def _consumers_ready(self) -> bool:
        test = self._test
        lag = test.window * test.block
        return all(test.progress.get(c, 0) >= test.next - lag for c in test.gating())

    def _publish_block(self) -> int:
        """Run the posts through the next block of commands and publish it; return its sample count."""
        test = self._test
        t_begin = time.time_ns()
        spec, track, i0 = test.spec, test.track, test.next
        i1 = min(i0 + test.block, track.n)
        blk = test.bank.step_block(track.displacement[:, i0:i1], track.velocity[:, i0:i1],
                                   track.acceleration[:, i0:i1])
        t_stepped = time.time_ns()
        msg = to_ros(ActuatorState(), streams.actuator_state_dict(blk, test.start_ns))
        t_built = time.time_ns()
        self._pub_state.publish(msg)
        t_published = time.time_ns()
        due = test.start_ns + int((i1 - 1) * spec.sample_period / test.rtf * 1e9) if test.rtf > 0 else t_begin
        self._times.record(i0, (due, t_begin, t_stepped, t_built, t_published))
        test.next = i0 + blk.count
        if blk.count:
            test.peak_disp = max(test.peak_disp, float(np.max(np.abs(blk.displacement))))
            test.peak_vel = max(test.peak_vel, float(np.max(np.abs(blk.velocity))))
            test.peak_acc = max(test.peak_acc, float(np.max(np.abs(blk.acceleration))))
        last_ns = streams.sample_stamp_ns(test.start_ns, test.next - 1, spec.sample_period)
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(last_ns, 1_000_000_000)
        self._pub_clock.publish(clock)
        if blk.fault is not None:
            f = blk.fault
            self._fault = (f.post.lower(), f.limit)
            self._end(RigStatus.FAULT, f"limit breach, test aborted: {f.reason}")
        elif test.next >= track.n:
            reason = test.finish_reason or f"test {spec.test_id} completed"
            if test.lost:
                reason += "; consumers lost: " + "; ".join(test.lost.values())
            self._end(RigStatus.FINISHED, reason)
        else:
            if self._state == RigStatus.SETTLING and test.elapsed >= spec.start_delay:
                self._set_state(RigStatus.RUNNING, f"test {spec.test_id} running")
            self._log_decile()
        return blk.count

    def _log_decile(self) -> None:
        test = self._test
        decile = int(10 * test.next / max(test.n, 1))
        if decile > test.decile and not test.finish_reason:  # a stop's ramp is no share of the planned test
            test.decile = decile
            s, v, a = test.margins()
            self.get_logger().info(
                f"test {test.spec.test_id}: {10 * decile} % ({test.elapsed:.1f} of {test.spec.duration:g} s); "
                f"margins: stroke {s * 1e3:.1f} mm, velocity {v:.3f} m/s, acceleration {a:.1f} m/s^2")

    def ramp_down(self, reason: str) -> None:
        """Replace the rest of the command track by a ramp of every post to 0 (``profiles.ramp_down``)."""
        test = self._test
        test.track = ramp_down(test.track, test.next, test.rig, test.spec.sample_period)
        test.finish_reason = f"stopped: {reason}"
        self.get_logger().info(f"test {test.spec.test_id}: stop requested ({reason}): ramping the posts to 0 "
                               f"over {(test.n - test.next) * test.spec.sample_period:.2f} s")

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
        # let reliable subscribers fetch the last samples and the final status before leaving
        deadline = time.monotonic() + (1.0 if node.finished else 0.3)
        while rclpy.ok() and time.monotonic() < deadline and nodeutil._Signals.count < 2:
            nodeutil.spin_once(node, 0.05)
        if node.finished and nodeutil._Signals.count < 2:
            missing = node.flush(5.0)
            if missing:
                node.get_logger().warning("leaving before every consumer got everything: " + "; ".join(missing))
        if nodeutil.stop_requested():
            code = nodeutil.EXIT_OK  # stopped cleanly by a signal (the test, if any, ended in FAULT)
        elif node.refused:
            code = nodeutil.EXIT_USAGE
        elif node.finished and node.state_name == "fault":
            code = nodeutil.EXIT_FAULT
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    sys.exit(code)


if __name__ == "__main__":
    main()
