"""The suspension node (``ros2 run rig_sim suspension``): the vehicle standing on the rig.

Subscribes to ``/rig/actuator_state`` -- from our rig, a replayed bag, or any source publishing that
type (e.g. a real rig's measured post displacements) -- and integrates the vehicle model on the
messages' sample grid: sample k of a test is computed from the measured post displacements of samples
k-1 and k (``rig_sim.engine.Simulator``), so the output depends only on the input stream, never on
wall-clock jitter. Publishes per input block the DAQ channels (``/suspension/sensors``) and the
suspension state (``/suspension/state``) with the input block's stamp, first index and count, and its
progress on ``/rig/progress`` (back-pressure for the rig's as-fast-as-possible mode).

The test description (``/rig/test``, latched) selects the model ("full_vehicle" or "corner") and the
sensor model; without one (a foreign source) the node's parameters do. A gap in the sample sequence is
reported (log and counter) and bridged by linear interpolation of the post displacements, so the model
stays on the time grid.

Test identity: the node follows one test at a time (identified by its start stamp); blocks of another
test (e.g. a player replaying an old bag into the same domain) are ignored with a warning until the
followed test has ended (the rig says finished/fault) or its stream has been silent for ``switch_after``.
Restart: a suspension started while a test runs recomputes the test from the start out of the stream's
transient-local history but publishes only the samples from the index its predecessor had reached (the
rig's status reports each consumer's progress), so no sample index is ever published twice.
"""

from __future__ import annotations

import collections
import sys
import time
from dataclasses import dataclass

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.node import Node

from rig_interfaces.msg import ActuatorState, Progress, RigStatus, SensorFrame, SuspensionState, TestDescription
from rig_sim import streams, topics
from rig_sim.engine.run import model_chain
from rig_sim.errors import ParameterError, SimulationError
from rig_sim.layout import CORNERS
from rig_sim.model.params import load_vehicle
from rig_sim.nodes import nodeutil, qos, teardown
from rig_sim.nodes.convert import from_ros, stamp_ns, to_ros
from rig_sim.nodes.nodeutil import Param
from rig_sim.nodes.timing import BlockTimes
from rig_sim.rig.description import MODELS, TestSpec

#: gaps, model blow-ups and foreign input are reported here (and in the log)
TOPIC_DIAGNOSTICS = topics.DIAGNOSTICS_SUSPENSION
#: wait at most this long [s] for the test description (and the rig's status) of a new test. The latched /rig/test
#: arrives within a fraction of a second of the first block, even for a restarted suspension, as long as the DDS
#: profile (config/dds/fastdds.xml) gives the stream history's burst room in shared memory and repairs a lost sample
#: at a short heartbeat (with the default 3 s heartbeat a late joiner's description could come seconds late).
#: Blocks wait queued meanwhile, so a longer wait costs latency, never samples.
DESCRIPTION_WAIT = 2.0

PARAMETERS: list[Param] = [
    Param("vehicle", "", "vehicle YAML file; empty = the Logan default (config/vehicles/logan.yaml)", None),
    Param("model", TestSpec().model, "model when no test description is received", MODELS),
    Param("use_test_description", True, "take model and sensor model from /rig/test (false: from the parameters)",
          None),
    Param("exit_on_finish", False, "shut down once the rig reports the test finished or faulted and all input is "
          "processed", None),
    Param("switch_after", 1.0, "blocks of another test are taken only after the followed test ended or its stream "
          "was silent this long [s]", (0.0, 3600.0)),
    Param("consumers", [""], "nodes that must have every published sample before the node leaves (exit_on_finish, "
          "a signal): e.g. ['recorder']; [''] = none named (every matched reader is still waited for)", None),
    Param("flush_timeout", 10.0, "on the way out, wait at most this long [s] for the consumers to subscribe and for "
          "every reliable reader to acknowledge the last samples", (0.0, 3600.0)),
]
SUMMARY = __doc__.split("\n\n")[0]


@dataclass
class Run:
    """The test the node follows: its model chain and where it is in the stream."""

    spec: TestSpec
    sim: object  # rig_sim.engine.Simulator
    sensors: object  # rig_sim.engine.sensors.SensorModel
    start_ns: int  # stamp of sample 0 [ns]
    next: int  # index of the next sample expected [-]
    publish_from: int = 0  # samples below this index were published by a predecessor: computed, not published
    last_zr: np.ndarray | None = None  # post displacements of the last sample [m]
    last_input: float = 0.0  # monotonic time of the last block [s]
    processed: int = 0  # samples computed [-]
    ended_logged: bool = False
    liftoff: LiftoffWatch | None = None  # the test's tyres that may still leave their pads


class LiftoffWatch:
    """A tyre leaves its pad when its force change kt (zr - zu) <= -load (``VehicleParams.liftoff_loads``: what
    the model's tyre can lose); checked over a whole block at once, each tyre reported once per test."""

    def __init__(self, vehicle, model: str) -> None:
        loads = vehicle.liftoff_loads(model)
        self.rows = [i for i, c in enumerate(CORNERS) if c.upper() in loads]
        parts = [vehicle.front if CORNERS[i].startswith("f") else vehicle.rear for i in self.rows]
        self.kt = np.array([[float(p.kt)] for p in parts])  # [N/m]
        self.load = np.array([[loads[CORNERS[i].upper()]] for i in self.rows])  # [N]
        self.tyre = [str(p.tyre) for p in parts]

    def check(self, t: np.ndarray, zr: np.ndarray, block: dict) -> list[tuple[str, float, float, float, str]]:
        """(corner, time [s], force change [N], load [N], tyre model) of each tyre first off its pad in this block
        (samples ``t`` [s], posts ``zr`` (4, n) [m], the block's ``zu``); those are not watched any more."""
        if not self.rows:
            return []
        force = self.kt * (zr[self.rows] - np.array([block[CORNERS[i]]["zu"] for i in self.rows]))
        off = force <= -self.load
        hits = [j for j in range(len(self.rows)) if off[j].any()]
        out = []
        for j in hits:
            k = int(np.argmax(off[j]))
            out.append((CORNERS[self.rows[j]].upper(), float(t[k]), float(force[j, k]), float(self.load[j, 0]),
                        self.tyre[j]))
        keep = [j for j in range(len(self.rows)) if j not in hits]
        self.rows, self.tyre = [self.rows[j] for j in keep], [self.tyre[j] for j in keep]
        self.kt, self.load = self.kt[keep], self.load[keep]
        return out


class SuspensionNode(Node):
    """Vehicle model driven by the post displacements it receives."""

    def __init__(self) -> None:
        super().__init__("suspension")
        nodeutil.declare(self, PARAMETERS)
        nodeutil.check_choices(self, PARAMETERS)
        self._vehicle = load_vehicle(self.get_parameter("vehicle").value or None)
        self._pub_sensors = self.create_publisher(SensorFrame, topics.SENSORS, qos.STREAM)
        self._pub_state = self.create_publisher(SuspensionState, topics.STATE, qos.STREAM)
        self._pub_progress = self.create_publisher(Progress, topics.PROGRESS, qos.PROGRESS)
        self._pub_diag = self.create_publisher(DiagnosticStatus, TOPIC_DIAGNOSTICS, qos.PROGRESS)
        # ready before subscribing: for the rig, which starts a test once its consumers subscribe, subscribed = ready
        warm_s = self._warm()
        self.get_logger().info(f"ready: kernels loaded and every per-block path run once in {warm_s:.2f} s")
        self._chains: dict[int, tuple] = {}  # start stamp [ns] -> (Simulator, SensorModel) built for that test
        self.create_subscription(TestDescription, topics.TEST,
                                 nodeutil.guarded(self, topics.TEST, self._on_test), qos.LATCHED)
        self.create_subscription(ActuatorState, topics.ACTUATOR,
                                 nodeutil.guarded(self, topics.ACTUATOR, self._on_actuator), qos.STREAM)
        self.create_subscription(RigStatus, topics.STATUS,
                                 nodeutil.guarded(self, topics.STATUS, self._on_status), qos.LATCHED)
        self._descriptions: dict[int, TestSpec] = {}  # start stamp [ns] -> spec
        self._status: dict[str, RigStatus] = {}  # test id -> the rig's last status about it
        self._pending: collections.deque = collections.deque()
        self._run: Run | None = None
        self._foreign_warned: set[int] = set()
        self._times = BlockTimes(("received", "taken", "started", "converted", "integrated", "built", "published"))
        self.gaps = 0
        self.duplicates = 0
        self.finished = False
        self._rig_done_test: str | None = None  # test id of the rig's last finished/fault status
        self._started_ns = time.time_ns()
        self._consumers_seen: set[str] = set()  # named consumers seen subscribed to both outputs
        self.create_timer(0.1, nodeutil.guarded(self, "timer", self._tick))

    def _warm(self) -> float:
        """Load every model's compiled kernels and run each per-block path once (integrate, sensor model, both
        output messages, the input conversion), so that a test's first block costs what every later one does
        (loading numba's cached kernels is most of it); returns the time taken [s]."""
        t0 = time.perf_counter()
        n = 3
        for model in MODELS:
            spec = TestSpec(model=model)
            sim, sensors = model_chain(spec, self._vehicle)
            block = sim.step_block(np.arange(n) * spec.sample_period, np.zeros((4, n)))
            channels = sensors.process(block["channels"])
            to_ros(SensorFrame(), streams.sensor_frame_dict(0, 0, spec.sample_period, channels))
            to_ros(SuspensionState(), streams.suspension_state_dict(0, 0, spec.sample_period, block))
        streams.actuator_arrays(from_ros(ActuatorState()))
        return time.perf_counter() - t0

    def _tick(self) -> None:
        self._watch_consumers()
        self._drain()

    def _watch_consumers(self) -> None:
        """Note the named ``consumers`` that subscribe to both outputs (one that has, and left, is not waited for)."""
        wanted = [c for c in self.get_parameter("consumers").value if c and c not in self._consumers_seen]
        if not wanted:
            return
        names = ({i.node_name for i in self.get_subscriptions_info_by_topic(topics.SENSORS)}
                 & {i.node_name for i in self.get_subscriptions_info_by_topic(topics.STATE)})
        self._consumers_seen.update(c for c in wanted if nodeutil.present(c, names))

    # ------------------------------------------------------------------ inputs
    def _on_test(self, msg: TestDescription) -> None:
        data = from_ros(msg)
        start = stamp_ns(msg.start_stamp)
        data.pop("start_stamp")
        try:
            self._descriptions[start] = spec = TestSpec.from_dict(data)
        except ParameterError as exc:
            self.get_logger().error(f"ignoring invalid test description {msg.test_id}: {exc}")
            return
        # the model chain is built now, before the test's first block arrives (>= one block period later)
        self._chains = {start: model_chain(spec, self._vehicle)}
        run = self._run
        if run is not None and start != run.start_ns and not self._ended(run):
            self.get_logger().warning(f"test description of {msg.test_id} received while following test "
                                      f"{run.spec.test_id}: kept for later, the followed test goes on")
        self._drain()

    def _on_status(self, msg: RigStatus) -> None:
        run = self._run
        followed = nodeutil.rig_of_description(run.spec.parameters_yaml) if run is not None else ""
        rig = nodeutil.rig_of_status(msg.header.frame_id)
        if followed and rig != followed and not self._ended(run):  # one rig per domain: a second one is not ours
            who = rig or "a publisher without a rig id"
            self.get_logger().warning(f"status '{msg.state_name}' of test {msg.test_id} from {who} ignored: following "
                                      f"rig {followed}", once=True)
            return
        self._status[msg.test_id] = msg
        if msg.state in (RigStatus.FINISHED, RigStatus.FAULT):
            if run is not None and msg.test_id != run.spec.test_id and not self._ended(run) and run.spec.test_id:
                self.get_logger().warning(f"status '{msg.state_name}' of test {msg.test_id} ignored: following "
                                          f"test {run.spec.test_id}")
                return
            self._rig_done_test = msg.test_id
            self._log_end()
        self._drain()  # blocks held for this status go on at once, not at the next timer tick

    def _on_actuator(self, msg: ActuatorState, info: dict) -> None:
        # the DDS reception time and the time the executor handed the block over start its timeline
        self._pending.append((time.monotonic(), msg, (info["received_timestamp"], time.time_ns())))
        self._drain()

    # ------------------------------------------------------------------ test identity
    @staticmethod
    def _start_of(msg: ActuatorState) -> int:
        return stamp_ns(msg.header.stamp) - int(msg.first_index) * streams.period_ns(msg.sample_period)

    def _ended(self, run: Run) -> bool:
        """True when the followed test is over: the rig said so, or its stream was silent ``switch_after``."""
        if run.spec.test_id and self._rig_done_test == run.spec.test_id:
            return True
        return time.monotonic() - run.last_input > float(self.get_parameter("switch_after").value)

    def _drain(self) -> None:
        while self._pending:
            arrived, msg, marks = self._pending[0]
            start = self._start_of(msg)
            run = self._run
            if run is None or start != run.start_ns:
                if run is not None and not self._ended(run):
                    self._pending.popleft()
                    if start not in self._foreign_warned:
                        self._foreign_warned.add(start)
                        self._report(DiagnosticStatus.WARN, "suspension: foreign input",
                                     f"blocks of another test (start stamp {start} ns) ignored: following test "
                                     f"{run.spec.test_id or '?'} (start stamp {run.start_ns} ns)", run.spec.test_id)
                    continue
                if not self._begin(msg, start, waited=time.monotonic() - arrived):
                    return  # waiting for the test description / the rig's status
            self._pending.popleft()
            self._process(msg, marks)

    def _begin(self, msg: ActuatorState, start: int, waited: float) -> bool:
        """Set up a new run for the test whose sample ``msg.first_index`` this is; False = wait."""
        spec = self._descriptions.get(start)
        if spec is None and self.get_parameter("use_test_description").value and waited < DESCRIPTION_WAIT:
            return False  # the 0.1 s timer retries
        if spec is None:
            spec = TestSpec(model=self.get_parameter("model").value, sample_period=msg.sample_period)
            self.get_logger().warning("no test description for this stream: using the node's parameters")
        status = self._status.get(spec.test_id) if spec.test_id else None
        fresh = status is not None and stamp_ns(status.header.stamp) >= self._started_ns
        if spec.test_id and not fresh and waited < DESCRIPTION_WAIT:
            # the rig's status (2 Hz while running) tells where a predecessor of this node had got to; one sent
            # after this node started includes every progress report the predecessor made
            return False
        publish_from = 0
        if status is not None and self.get_name() in status.consumers:
            publish_from = int(status.consumer_next_index[list(status.consumers).index(self.get_name())])
        sim, sensors = self._chains.pop(start, None) or model_chain(spec, self._vehicle)
        self._run = Run(spec=spec, sim=sim, sensors=sensors, start_ns=start, next=int(msg.first_index),
                        publish_from=publish_from, last_input=time.monotonic(),
                        liftoff=LiftoffWatch(self._vehicle, spec.model))
        self._foreign_warned.discard(start)
        self.gaps = self.duplicates = 0
        self._times.reset()
        text = f"test {spec.test_id or '?'}: {spec.model} model, sample period {msg.sample_period} s"
        if msg.first_index > 0:
            text += (f"; joined at sample {msg.first_index} (the stream's history starts there): the model starts "
                     "from rest at that sample")
        if publish_from > 0:
            text += (f"; samples before {publish_from} were published by a previous suspension: recomputed, "
                     "not published again")
        self.get_logger().info(text)
        return True

    # ------------------------------------------------------------------ the model
    def _process(self, msg: ActuatorState, marks: tuple[int, int]) -> None:
        run = self._run
        t_start = time.time_ns()
        data = from_ros(msg)
        _, first, period, disp, _ = streams.actuator_arrays(data)
        t_converted = time.time_ns()
        run.last_input = time.monotonic()
        if first < run.next:
            self.duplicates += 1
            if self.duplicates == 1:
                self.get_logger().warning(f"duplicate block ignored: samples {first}..{first + disp.shape[1] - 1} "
                                          f"were already processed (next expected {run.next})")
            return
        if first > run.next:
            self.gaps += 1
            text = (f"gap in /rig/actuator_state: expected sample {run.next}, got {first} "
                    f"({first - run.next} samples missing; gaps so far: {self.gaps})")
            self._report(DiagnosticStatus.WARN, "suspension: input sequence", text, run.spec.test_id,
                         {"expected_index": run.next, "received_index": first, "missing_samples": first - run.next,
                          "gaps": self.gaps})
            if run.last_zr is not None:
                self._bridge(run, first, disp[:, 0])
            run.next = first
        t = (first + np.arange(disp.shape[1])) * period
        try:
            block = run.sim.step_block(t, disp)
        except SimulationError as exc:
            # never publish non-finite output: report, and stop this run (nothing already published is touched)
            self._report(DiagnosticStatus.ERROR, "suspension: model", str(exc), run.spec.test_id)
            self.finished = True
            return
        if run.liftoff is not None and run.liftoff.rows:
            self._warn_liftoff(run, run.liftoff.check(t, disp, block))
        channels = run.sensors.process(block["channels"])
        t_integrated = time.time_ns()
        run.next = first + disp.shape[1]
        run.last_zr = disp[:, -1].copy()
        run.processed += disp.shape[1]
        t_built = t_integrated
        if first >= run.publish_from:
            start = run.start_ns
            frame = to_ros(SensorFrame(), streams.sensor_frame_dict(start, first, period, channels))
            state = to_ros(SuspensionState(), streams.suspension_state_dict(start, first, period, block))
            t_built = time.time_ns()
            self._pub_sensors.publish(frame)
            self._pub_state.publish(state)
        self._pub_progress.publish(Progress(consumer=self.get_name(), test_id=run.spec.test_id, next_index=run.next,
                                             written_index=run.next))  # it keeps nothing: done = processed
        self._times.record(first, (*marks, t_start, t_converted, t_integrated, t_built, time.time_ns()))
        self._log_end()

    def _bridge(self, run: Run, first: int, zr_next: np.ndarray) -> None:
        """Step the model through missing samples with post displacements interpolated linearly."""
        n_missing = first - run.next
        w = (np.arange(1, n_missing + 1) / (n_missing + 1))[None, :]
        zr = run.last_zr[:, None] * (1 - w) + zr_next[:, None] * w
        t = (run.next + np.arange(n_missing)) * run.spec.sample_period
        bridged = run.sim.step_block(t, zr)
        run.sensors.process(bridged["channels"])  # keep the sensor model's noise and filter on the grid

    def _warn_liftoff(self, run: Run, hits: list[tuple[str, float, float, float, str]]) -> None:
        for corner, t, force, load, tyre in hits:
            what = ("the wheel lifts off" if tyre == "unilateral" else "the linear tyre holds the wheel down; a real "
                    "one would lift off (tyre: unilateral in the vehicle file models it)")
            self._report(DiagnosticStatus.WARN, "suspension: tyre lift-off",
                         f"test {run.spec.test_id}: tyre {corner} leaves its pad at t = {t:.3f} s (tyre force change "
                         f"{force:.0f} N <= -{load:.0f} N, its static load): {what}; later lift-offs: the test summary",
                         run.spec.test_id,
                         {"corner": corner, "t_s": t, "force_change_n": force, "static_load_n": load, "tyre": tyre})

    def _report(self, level: bytes, name: str, text: str, test_id: str, values: dict | None = None) -> None:
        """Log and publish a DiagnosticStatus (``hardware_id`` = the test id)."""
        if level == DiagnosticStatus.ERROR:
            self.get_logger().error(text)
        else:
            self.get_logger().warning(text)
        self._pub_diag.publish(DiagnosticStatus(level=level, name=name, message=text, hardware_id=test_id,
                                                values=[KeyValue(key=k, value=str(v))
                                                        for k, v in (values or {}).items()]))

    def _log_end(self) -> None:
        run = self._run
        if run is None or run.ended_logged or not self.done():
            return
        run.ended_logged = True
        status = self._status.get(run.spec.test_id)
        self.get_logger().info(f"test {run.spec.test_id} ended ({status.state_name if status else 'rig done'}): "
                               f"{run.processed} samples computed, published from sample {run.publish_from} to "
                               f"{run.next - 1}, gaps {self.gaps}, duplicates ignored {self.duplicates}; "
                               + self._times.summary())
        self._times.dump(self.get_name())

    def flush(self) -> list[str]:
        """Before leaving: the named ``consumers`` subscribe to the outputs and every reliable reader has acknowledged
        every sample and diagnostic (``nodeutil.flush``, <= ``flush_timeout``); what is missing is logged."""
        if self._run is None and not self._pending:
            return []  # nothing was ever published
        timeout = float(self.get_parameter("flush_timeout").value)
        self._watch_consumers()
        consumers = [c for c in self.get_parameter("consumers").value if c and c not in self._consumers_seen]
        if nodeutil.stop_requested():  # stopped by a signal: the consumers are being stopped too; be brief
            timeout, consumers = min(timeout, 1.0), []
        missing = nodeutil.flush(self, (self._pub_sensors, self._pub_state, self._pub_diag), timeout, consumers,
                                 topics=(topics.SENSORS, topics.STATE))
        if missing:
            self.get_logger().warning("leaving before every consumer got every sample: " + "; ".join(missing))
        return missing

    def done(self) -> bool:
        """True once the rig has finished the current test and every received block is processed."""
        run = self._run
        if run is None or self._rig_done_test is None or self._pending:
            return False
        silent = time.monotonic() - run.last_input > 2.0  # what is missing will not come
        if not run.spec.test_id:  # a stream without its description: which test ended cannot be told
            return silent
        if self._rig_done_test != run.spec.test_id:
            return False
        status = self._status.get(run.spec.test_id)
        return status is None or run.next >= int(status.samples) or silent


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run rig_sim suspension``; exit codes in ``rig_sim.nodes.nodeutil``."""
    nodeutil.exit_if_help("suspension", SUMMARY, PARAMETERS, args)
    nodeutil.install_signal_handlers()
    if nodeutil.stop_requested():
        sys.exit(nodeutil.EXIT_OK)
    nodeutil.init_ros(args)
    node = nodeutil.create_node("suspension", SuspensionNode)
    exit_on_finish = node.get_parameter("exit_on_finish").value
    code = nodeutil.EXIT_OK
    try:
        while rclpy.ok() and not node.finished and not nodeutil.stop_requested():
            nodeutil.spin_once(node, 0.05)
            if exit_on_finish and node.done():  # every sample of the finished test is computed and published
                break
        if node.finished:  # the model blew up: let the diagnostics reach their subscribers
            code = nodeutil.EXIT_FAULT
            deadline = time.monotonic() + 0.5
            while rclpy.ok() and time.monotonic() < deadline and not nodeutil.stop_requested():
                nodeutil.spin_once(node, 0.05)
        node.flush()
    finally:
        teardown.leave(node, code)
    sys.exit(code)


if __name__ == "__main__":
    main()
