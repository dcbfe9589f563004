"""The rig node (``ros2 run rig_sim rig``): owns the four posts of the 4-poster.

It turns a test description into per-post commands (``rig_sim.rig.profiles``), runs them through the
actuator servos and limits (``rig_sim.rig.actuator``) and publishes blocks of consecutive samples on
``/rig/actuator_state``, the latched test description on ``/rig/test``, the latched status on
``/rig/status`` and ``/clock``. Services: ``/rig/start_test``, ``/rig/stop``, ``/rig/abort``.

Timing: samples are produced on the sample grid of the test (1 kHz default) and stamped
``start_stamp + k * sample_period`` where ``start_stamp`` is the wall clock at the start of the test,
rounded to the millisecond (recorded in the test description). With ``real_time_factor`` > 0 blocks
are released when their last sample is due at that rate; with 0 the rig runs as fast as its
consumers allow: it releases a block only when every consumer named in ``consumers`` has reported on
``/rig/progress`` that it has processed all but ``window_blocks`` blocks (back-pressure, no loss).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from rig_interfaces.msg import ActuatorState, Progress, RigStatus, TestDescription
from rig_interfaces.srv import StartTest, StopTest
from rig_sim import streams
from rig_sim.errors import ParameterError
from rig_sim.model.params import load_vehicle
from rig_sim.nodes import qos
from rig_sim.nodes.convert import to_ros
from rig_sim.paths import config_dir
from rig_sim.rig.actuator import ActuatorBank, ActuatorLimits, ServoParams
from rig_sim.rig.description import MODELS, MODES, PROFILES, ROAD_CLASSES, SWEEP_TYPES, RigParameters, TestSpec
from rig_sim.rig.profiles import command_track

STATE_NAMES = {RigStatus.IDLE: "idle", RigStatus.SETTLING: "settling", RigStatus.RUNNING: "running",
               RigStatus.FINISHED: "finished", RigStatus.FAULT: "fault"}
#: exit code of the rig when its (exit_on_finish) test ended in a fault
EXIT_FAULT = 3
_SPEC = TestSpec()
_RIG = RigParameters()

#: (name, default, description [unit], range (lo, hi) or allowed strings). Test defaults come from TestSpec,
#: rig defaults from RigParameters: one place for each default.
TEST_PARAMETERS: list[tuple[str, Any, str, Any]] = [
    ("profile", _SPEC.profile, "test profile", PROFILES),
    ("mode", _SPEC.mode, "post phasing", MODES),
    ("amplitude", _SPEC.amplitude, "displacement amplitude [m]", (-1.0, 1.0)),
    ("frequency", _SPEC.frequency, "sine / sweep start / bounce frequency [Hz]", (0.0, 500.0)),
    ("frequency_end", _SPEC.frequency_end, "sweep end frequency [Hz]", (0.0, 500.0)),
    ("sweep_type", _SPEC.sweep_type, "sweep law", SWEEP_TYPES),
    ("road_class", _SPEC.road_class, "ISO 8608 road class", ROAD_CLASSES),
    ("speed", _SPEC.speed, "vehicle speed over the road [m/s]", (0.0, 100.0)),
    ("coherence", _SPEC.coherence, "left/right road coherence [-]", (0.0, 1.0)),
    ("seed", _SPEC.seed, "random seed of the road [-]", (0, 2**32 - 1)),
    ("duration", _SPEC.duration, "test duration [s]", (0.001, 86400.0)),
    ("start_delay", _SPEC.start_delay, "time at rest before the profile starts [s]", (0.0, 3600.0)),
    ("sample_period", _SPEC.sample_period, "sample period [s] (0.001 = 1 kHz)", (1e-5, 0.1)),
    ("drive_file", _SPEC.drive_file, "CSV of t, fl, fr, rl, rr [s, m] for profile drive_file", None),
    ("model", _SPEC.model, "vehicle model the test is meant for", MODELS),
]
RIG_PARAMETERS: list[tuple[str, Any, str, Any]] = [
    ("servo_bandwidth", _RIG.servo_bandwidth, "post servo natural frequency [Hz]", (0.1, 1000.0)),
    ("servo_damping", _RIG.servo_damping, "post servo damping ratio [-]", (0.01, 10.0)),
    ("stroke_limit", _RIG.stroke_limit, "post stroke limit, |displacement| [m]", (1e-4, 2.0)),
    ("velocity_limit", _RIG.velocity_limit, "post velocity limit [m/s]", (1e-4, 20.0)),
    ("acceleration_limit", _RIG.acceleration_limit, "post acceleration limit [m/s^2]", (1e-3, 1e4)),
    ("ramp_fraction", _RIG.ramp_fraction, "step ramp peak rates as a fraction of the limits [-]", (0.01, 1.0)),
    ("taper", _RIG.taper, "fade-in of sine, sweep and roads [s]", (0.0, 100.0)),
    ("psd_n_min", _RIG.psd_n_min, "lowest spatial frequency of the iso_psd road [cycles/m]", (1e-4, 10.0)),
    ("psd_n_max", _RIG.psd_n_max, "highest spatial frequency of the iso_psd road [cycles/m]", (1e-3, 100.0)),
    ("sensor_noise_acc", _RIG.sensor_noise_acc, "accelerometer noise std [m/s^2]", (0.0, 100.0)),
    ("sensor_noise_disp", _RIG.sensor_noise_disp, "displacement sensor noise std [m]", (0.0, 1.0)),
    ("sensor_bias_acc", _RIG.sensor_bias_acc, "accelerometer bias [m/s^2]", (-100.0, 100.0)),
    ("sensor_bias_disp", _RIG.sensor_bias_disp, "displacement sensor bias [m]", (-1.0, 1.0)),
    ("sensor_lowpass", _RIG.sensor_lowpass, "DAQ anti-alias low-pass cut-off [Hz], 0 = off", (0.0, 1e4)),
    ("sensor_lowpass_order", _RIG.sensor_lowpass_order, "anti-alias filter order (1 or 2)", (1, 2)),
    ("sensor_seed", _RIG.sensor_seed, "sensor noise seed, -1 = from the test seed", (-1, 2**31 - 1)),
]
NODE_PARAMETERS: list[tuple[str, Any, str, Any]] = [
    ("block_size", 50, "samples per published message (1 = one message per sample)", (1, 10000)),
    ("real_time_factor", 1.0, "test time / wall time; 0 = as fast as the consumers allow", (0.0, 1000.0)),
    ("consumers", ["suspension"], "consumers whose /rig/progress gates the as-fast-as-possible mode", None),
    ("window_blocks", 20, "blocks a consumer may lag behind in as-fast-as-possible mode", (1, 100000)),
    ("autostart", False, "start the test described by the parameters when the node starts", None),
    ("autostart_wait", 10.0, "autostart waits up to this long [s] for one subscriber of the actuator state per "
     "consumer", (0.0, 3600.0)),
    ("exit_on_finish", False, "shut the node down when the test has finished or faulted", None),
    ("vehicle", "", "vehicle YAML (wheelbase for the road delay); empty = the Logan default", None),
    ("test_id", "", "id of the autostarted test; empty = profile + start time", None),
]


def _descriptor(name: str, default: Any, text: str, allowed: Any) -> ParameterDescriptor:
    d = ParameterDescriptor(name=name, description=text)
    if isinstance(allowed, tuple) and len(allowed) == 2 and not isinstance(allowed[0], str):
        lo, hi = allowed
        if isinstance(default, bool):
            pass
        elif isinstance(default, int):
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
            d.additional_constraints = f"integer in [{lo}, {hi}]"
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
            d.additional_constraints = f"number in [{lo}, {hi}]"
    elif isinstance(allowed, tuple):
        d.additional_constraints = "one of: " + ", ".join(allowed)
    return d


class RigNode(Node):
    """The 4-poster rig: test description in, post motion out."""

    def __init__(self) -> None:
        super().__init__("rig")
        self._choices: dict[str, tuple[str, ...]] = {}
        for name, default, text, allowed in TEST_PARAMETERS + RIG_PARAMETERS + NODE_PARAMETERS:
            self.declare_parameter(name, default, _descriptor(name, default, text, allowed))
            if isinstance(allowed, tuple) and allowed and isinstance(allowed[0], str):
                self._choices[name] = allowed
        self.add_on_set_parameters_callback(self._check_parameters)

        vehicle_file = self.get_parameter("vehicle").value or None
        self._vehicle = load_vehicle(vehicle_file)
        self._pub_state = self.create_publisher(ActuatorState, qos.TOPIC_ACTUATOR, qos.STREAM)
        self._pub_test = self.create_publisher(TestDescription, qos.TOPIC_TEST, qos.LATCHED)
        self._pub_status = self.create_publisher(RigStatus, qos.TOPIC_STATUS, qos.LATCHED)
        self._pub_clock = self.create_publisher(Clock, qos.TOPIC_CLOCK, qos.CLOCK)
        self.create_subscription(Progress, qos.TOPIC_PROGRESS, self._on_progress, qos.PROGRESS)
        self.create_service(StartTest, qos.SERVICE_START, self._on_start)
        self.create_service(StopTest, qos.SERVICE_STOP, self._on_stop)
        self.create_service(StopTest, qos.SERVICE_ABORT, self._on_abort)

        self._progress: dict[str, int] = {}
        self._test: dict[str, Any] | None = None
        self._state = RigStatus.IDLE
        self._reason = "waiting for a test"
        self._test_id = ""
        self._timer = None
        self.finished = False
        self._publish_status()
        if self.get_parameter("autostart").value:
            self._autostart_t0 = time.monotonic()
            self._autostart_timer = self.create_timer(0.05, self._autostart)

    def _autostart(self) -> None:
        """Start the parameter-described test once every consumer subscribes (or the wait is over)."""
        wanted = len(self.get_parameter("consumers").value)
        waited = time.monotonic() - self._autostart_t0
        # every consumer listens to the actuator stream and to the (latched) test description
        ready = min(self._pub_state.get_subscription_count(), self._pub_test.get_subscription_count())
        if ready < wanted and waited < self.get_parameter("autostart_wait").value:
            return
        self.destroy_timer(self._autostart_timer)
        if ready < wanted:
            self.get_logger().warning(f"autostart: only {ready} of {wanted} consumers subscribed after {waited:.1f} s;"
                                      " starting anyway")
        try:
            ok, message, _ = self.start(self._spec_from_parameters(self.get_parameter("test_id").value))
        except ParameterError as exc:
            ok, message = False, f"test refused: {exc}"
        if not ok:
            self.get_logger().error(message)
            self.finished = True

    # ------------------------------------------------------------------ parameters
    def _check_parameters(self, params: list[Parameter]) -> SetParametersResult:
        for p in params:
            allowed = self._choices.get(p.name)
            if allowed is not None and p.value not in allowed:
                return SetParametersResult(successful=False,
                                           reason=f"{p.name}={p.value!r} is invalid: allowed one of {list(allowed)}")
            if p.name in ("block_size", "real_time_factor", "consumers", "window_blocks") and self._running():
                return SetParametersResult(successful=False, reason=f"{p.name} cannot change while a test runs")
        return SetParametersResult(successful=True)

    def _spec_from_parameters(self, test_id: str = "") -> TestSpec:
        data = {name: self.get_parameter(name).value for name, *_ in TEST_PARAMETERS}
        rig = {name: self.get_parameter(name).value for name, *_ in RIG_PARAMETERS}
        data["test_id"] = test_id
        data["parameters_yaml"] = RigParameters(**rig).to_yaml()
        return TestSpec.from_dict(data)

    # ------------------------------------------------------------------ services
    def _on_start(self, request: StartTest.Request, response: StartTest.Response) -> StartTest.Response:
        try:
            spec = self._spec_from_request(request.test)
        except ParameterError as exc:
            response.accepted, response.message = False, f"test refused: {exc}"
            return response
        response.accepted, response.message, response.test_id = self.start(spec)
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
            response.success, response.message = False, f"no test is running (state {STATE_NAMES[self._state]})"
            return response
        self._ramp_down(request.reason or "stop requested")
        response.success, response.message = True, "ramping the posts back to 0, then finished"
        return response

    def _on_abort(self, request: StopTest.Request, response: StopTest.Response) -> StopTest.Response:
        if not self._running():
            response.success, response.message = False, f"no test is running (state {STATE_NAMES[self._state]})"
            return response
        self._end(RigStatus.FAULT, f"aborted: {request.reason or 'abort requested'}")
        response.success, response.message = True, "test aborted, posts frozen"
        return response

    def _on_progress(self, msg: Progress) -> None:
        if self._test is not None and msg.test_id == self._test["spec"].test_id:
            self._progress[msg.consumer] = max(self._progress.get(msg.consumer, 0), int(msg.next_index))

    # ------------------------------------------------------------------ the test
    def _running(self) -> bool:
        return self._state in (RigStatus.SETTLING, RigStatus.RUNNING)

    def start(self, spec: TestSpec) -> tuple[bool, str, str]:
        """Validate and start ``spec``; return (accepted, message, test id)."""
        if self._running():
            return False, f"test {self._test_id} is running: stop or abort it first", ""
        if spec.drive_file and not Path(spec.drive_file).is_absolute() and not Path(spec.drive_file).exists():
            # a relative drive file in a params file from config/tests/ is relative to that folder
            candidate = config_dir() / "tests" / spec.drive_file
            if candidate.exists():
                spec = dataclasses.replace(spec, drive_file=str(candidate))
        try:
            spec.validate()
            rig = spec.rig()
            track = command_track(spec, self._vehicle)
            bank = ActuatorBank(ActuatorLimits.from_rig(rig), ServoParams.from_rig(rig, spec.sample_period))
        except (ParameterError, FileNotFoundError, OSError) as exc:
            return False, f"test refused: {exc}", ""
        start_ns = (time.time_ns() // 1_000_000) * 1_000_000
        if not spec.test_id:
            spec = dataclasses.replace(spec, test_id=f"{spec.profile}-{start_ns // 1_000_000}")
        description = to_ros(TestDescription(), {**spec.to_dict(), "start_stamp": streams.time_dict(start_ns)})
        self._pub_test.publish(description)
        block = int(self.get_parameter("block_size").value)
        rtf = float(self.get_parameter("real_time_factor").value)
        self._test = {"spec": spec, "track": track, "bank": bank, "start_ns": start_ns, "next": 0, "block": block,
                      "rtf": rtf, "wall0": time.monotonic(), "consumers": list(self.get_parameter("consumers").value),
                      "window": int(self.get_parameter("window_blocks").value)}
        self._progress = {}
        self._test_id = spec.test_id
        self._set_state(RigStatus.SETTLING if spec.start_delay > 0 else RigStatus.RUNNING,
                        f"test {spec.test_id} started: {spec.profile}, {spec.duration} s")
        period = min(max(block * spec.sample_period / rtf / 5.0, 0.001), 0.01) if rtf > 0 else 0.0005
        self._timer = self.create_timer(period, self._tick)
        self.get_logger().info(f"test {spec.test_id}: {spec.profile} {spec.mode}, {track.n} samples, "
                               f"block {block}, real-time factor {rtf or 'as fast as possible'}")
        return True, f"test {spec.test_id} started", spec.test_id

    def _tick(self) -> None:
        test = self._test
        if test is None or not self._running():
            return
        spec = test["spec"]
        n_total = test["track"].n
        if test["rtf"] > 0:
            # a block is released once its last sample is due at the real-time factor
            due = min(int((time.monotonic() - test["wall0"]) * test["rtf"] / spec.sample_period) + 1, n_total)
            while self._running() and (test["next"] + test["block"] <= due or (due == n_total > test["next"])):
                self._publish_block()
        else:
            for _ in range(8):  # a few blocks per tick, each gated by the consumers' progress
                if not self._running() or not self._consumers_ready():
                    break
                self._publish_block()

    def _consumers_ready(self) -> bool:
        test = self._test
        lag = test["window"] * test["block"]
        return all(self._progress.get(c, 0) >= test["next"] - lag for c in test["consumers"])

    def _publish_block(self) -> int:
        """Run the posts through the next block of commands and publish it; return its sample count."""
        test = self._test
        spec, track, i0 = test["spec"], test["track"], test["next"]
        i1 = min(i0 + test["block"], track.n)
        blk = test["bank"].step_block(track.displacement[:, i0:i1], track.velocity[:, i0:i1],
                                      track.acceleration[:, i0:i1])
        self._pub_state.publish(to_ros(ActuatorState(), streams.actuator_state_dict(blk, test["start_ns"])))
        test["next"] = i0 + blk.count
        last_ns = streams.sample_stamp_ns(test["start_ns"], test["next"] - 1, spec.sample_period)
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(last_ns, 1_000_000_000)
        self._pub_clock.publish(clock)
        if blk.fault is not None:
            f = blk.fault
            self._end(RigStatus.FAULT, f"limit breach, test aborted: {f.reason}", post=f.post.lower(), limit=f.limit)
        elif test["next"] >= track.n:
            self._end(RigStatus.FINISHED, test.get("finish_reason", f"test {spec.test_id} completed"))
        elif self._state == RigStatus.SETTLING and test["next"] * spec.sample_period >= spec.start_delay:
            self._set_state(RigStatus.RUNNING, f"test {spec.test_id} running")
        return blk.count

    def _ramp_down(self, reason: str) -> None:
        """Replace the rest of the command track by a quintic ramp from the current command to 0."""
        test = self._test
        track, i = test["track"], test["next"]
        if i >= track.n:
            return
        x0 = track.displacement[:, max(i - 1, 0)].copy()
        rig = test["spec"].rig()
        amp = float(np.max(np.abs(x0)))
        # shortest quintic ramp within half the velocity and acceleration limits (peaks 1.875 A/T, 5.77 A/T^2)
        t_ramp = max(1.875 * amp / (0.5 * rig.velocity_limit), math.sqrt(5.7735 * amp / (0.5 * rig.acceleration_limit)),
                     10 * test["spec"].sample_period)
        # then hold 0 for 10 servo time constants (1 / (2 pi f_n)), so the measured posts settle too
        hold = 10.0 / (2.0 * math.pi * rig.servo_bandwidth)
        n = int(math.ceil((t_ramp + hold) / test["spec"].sample_period)) + 1
        s = np.minimum(np.arange(n) * test["spec"].sample_period / t_ramp, 1.0)
        shape = 1.0 - (10 * s**3 - 15 * s**4 + 6 * s**5)
        dshape = -(30 * s**2 - 60 * s**3 + 30 * s**4) / t_ramp
        ddshape = -(60 * s - 180 * s**2 + 120 * s**3) / t_ramp**2
        end = min(track.n, i + n)
        m = end - i
        track.displacement = track.displacement[:, :end].copy()
        track.velocity = track.velocity[:, :end].copy()
        track.acceleration = track.acceleration[:, :end].copy()
        track.t = track.t[:end]
        track.displacement[:, i:] = x0[:, None] * shape[None, :m]
        track.velocity[:, i:] = x0[:, None] * dshape[None, :m]
        track.acceleration[:, i:] = x0[:, None] * ddshape[None, :m]
        test["finish_reason"] = f"stopped: {reason}"

    def _end(self, state: int, reason: str, post: str = "", limit: str = "") -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        self._set_state(state, reason, post, limit)
        level = self.get_logger().error if state == RigStatus.FAULT else self.get_logger().info
        level(reason)
        if self.get_parameter("exit_on_finish").value:
            self.finished = True

    # ------------------------------------------------------------------ status
    def _set_state(self, state: int, reason: str, post: str = "", limit: str = "") -> None:
        self._state, self._reason = state, reason
        self._publish_status(post, limit)

    def _publish_status(self, post: str = "", limit: str = "") -> None:
        msg = RigStatus(state=self._state, state_name=STATE_NAMES[self._state], reason=self._reason,
                        test_id=self._test_id, fault_post=post, fault_limit=limit)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = "rig"
        if self._test is not None:
            msg.samples = int(self._test["next"])
            msg.elapsed = self._test["next"] * self._test["spec"].sample_period
        self._pub_status.publish(msg)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run rig_sim rig``."""
    rclpy.init(args=args)
    node = RigNode()
    try:
        while rclpy.ok() and not node.finished:
            rclpy.spin_once(node, timeout_sec=0.05)
        if node.finished:
            # let reliable subscribers fetch the last samples and the final status before leaving
            deadline = time.monotonic() + 1.0
            while rclpy.ok() and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        faulted = node.finished and node._state == RigStatus.FAULT
        node.destroy_node()
        rclpy.try_shutdown()
    if faulted:
        sys.exit(EXIT_FAULT)


if __name__ == "__main__":
    main()
