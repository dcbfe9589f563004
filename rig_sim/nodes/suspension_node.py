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
"""

from __future__ import annotations

import collections
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from rig_interfaces.msg import ActuatorState, Progress, RigStatus, SensorFrame, SuspensionState, TestDescription
from rig_sim import streams
from rig_sim.engine.run import make_chain
from rig_sim.errors import ParameterError, SimulationError
from rig_sim.model.params import load_vehicle
from rig_sim.nodes import qos
from rig_sim.nodes.convert import from_ros, stamp_ns, to_ros
from rig_sim.rig.description import TestSpec

#: gaps in the input sequence are reported here (and in the log)
TOPIC_DIAGNOSTICS = "/suspension/diagnostics"
#: wait at most this long [s] for the test description of a new test before using the parameters
DESCRIPTION_WAIT = 2.0


class SuspensionNode(Node):
    """Vehicle model driven by the post displacements it receives."""

    def __init__(self) -> None:
        super().__init__("suspension")
        self.declare_parameter("vehicle", "", ParameterDescriptor(
            description="vehicle YAML file; empty = the Logan default (config/vehicles/logan.yaml)"))
        self.declare_parameter("model", "full_vehicle", ParameterDescriptor(
            description="model when no test description is received: full_vehicle or corner",
            additional_constraints="one of: full_vehicle, corner"))
        self.declare_parameter("use_test_description", True, ParameterDescriptor(
            description="take model and sensor model from /rig/test (false: from the parameters)"))
        self.declare_parameter("exit_on_finish", False, ParameterDescriptor(
            description="shut down once the rig reports the test finished or faulted and all input is processed"))
        self._vehicle = load_vehicle(self.get_parameter("vehicle").value or None)
        self._pub_sensors = self.create_publisher(SensorFrame, qos.TOPIC_SENSORS, qos.STREAM)
        self._pub_state = self.create_publisher(SuspensionState, qos.TOPIC_STATE, qos.STREAM)
        self._pub_progress = self.create_publisher(Progress, qos.TOPIC_PROGRESS, qos.PROGRESS)
        self._pub_diag = self.create_publisher(DiagnosticStatus, TOPIC_DIAGNOSTICS, qos.PROGRESS)
        self.create_subscription(TestDescription, qos.TOPIC_TEST, self._on_test, qos.LATCHED)
        self.create_subscription(ActuatorState, qos.TOPIC_ACTUATOR, self._on_actuator, qos.STREAM)
        self.create_subscription(RigStatus, qos.TOPIC_STATUS, self._on_status, qos.LATCHED)
        self._descriptions: dict[int, TestSpec] = {}  # start stamp [ns] -> spec
        self._pending: collections.deque = collections.deque()
        self._run: dict | None = None
        self.gaps = 0
        self.finished = False
        self._rig_done_test = ""
        self.create_timer(0.1, self._drain)

    def _on_test(self, msg: TestDescription) -> None:
        data = from_ros(msg)
        start = stamp_ns(msg.start_stamp)
        data.pop("start_stamp")
        try:
            self._descriptions[start] = TestSpec.from_dict(data)
        except ParameterError as exc:
            self.get_logger().error(f"ignoring invalid test description {msg.test_id}: {exc}")
        self._drain()

    def _on_status(self, msg: RigStatus) -> None:
        if msg.state in (RigStatus.FINISHED, RigStatus.FAULT):
            self._rig_done_test = msg.test_id

    def _on_actuator(self, msg: ActuatorState) -> None:
        self._pending.append((time.monotonic(), msg))
        self._drain()

    def _drain(self) -> None:
        while self._pending:
            arrived, msg = self._pending[0]
            if msg.first_index == 0 or self._run is None:
                if not self._begin(msg, waited=time.monotonic() - arrived):
                    return  # waiting for the test description
            self._pending.popleft()
            self._process(msg)

    def _begin(self, msg: ActuatorState, waited: float) -> bool:
        """Set up a new run for the test whose sample ``msg.first_index`` this is; False = wait."""
        start = stamp_ns(msg.header.stamp) - msg.first_index * streams.period_ns(msg.sample_period)
        spec = self._descriptions.get(start)
        if spec is None and self.get_parameter("use_test_description").value and waited < DESCRIPTION_WAIT:
            return False  # the 0.1 s timer retries
        if spec is None:
            spec = TestSpec(model=self.get_parameter("model").value, sample_period=msg.sample_period)
            self.get_logger().warning("no test description for this stream: using the node's parameters")
        _, sim, sensors = make_chain(spec, self._vehicle)
        self._run = {"spec": spec, "sim": sim, "sensors": sensors, "start_ns": start, "next": msg.first_index,
                     "last_zr": None}
        self.get_logger().info(f"test {spec.test_id or '?'}: {spec.model} model, sample period {msg.sample_period} s")
        return True

    def _process(self, msg: ActuatorState) -> None:
        run = self._run
        data = from_ros(msg)
        _, first, period, disp, _ = streams.actuator_arrays(data)
        if first != run["next"]:
            self.gaps += 1
            text = (f"gap in /rig/actuator_state: expected sample {run['next']}, got {first} "
                    f"({first - run['next']} samples missing; gaps so far: {self.gaps})")
            self.get_logger().error(text)
            self._pub_diag.publish(DiagnosticStatus(
                level=DiagnosticStatus.WARN, name="suspension: input sequence", message=text,
                hardware_id=run["spec"].test_id,
                values=[KeyValue(key="expected_index", value=str(run["next"])),
                        KeyValue(key="received_index", value=str(first)),
                        KeyValue(key="missing_samples", value=str(first - run["next"])),
                        KeyValue(key="gaps", value=str(self.gaps))]))
            if first > run["next"] and run["last_zr"] is not None:
                self._bridge(run, first, disp[:, 0])
            elif first < run["next"]:
                return  # a duplicate / old block: ignore
        t = (first + np.arange(disp.shape[1])) * period
        try:
            block = run["sim"].step_block(t, disp)
        except SimulationError as exc:
            # never publish non-finite output: report, and stop this run (nothing already published is touched)
            self.get_logger().fatal(str(exc))
            self._pub_diag.publish(DiagnosticStatus(level=DiagnosticStatus.ERROR, name="suspension: model",
                                                    message=str(exc), hardware_id=run["spec"].test_id))
            self.finished = True
            return
        channels = run["sensors"].process(block["channels"])
        start = run["start_ns"]
        self._pub_sensors.publish(to_ros(SensorFrame(), streams.sensor_frame_dict(start, first, period, channels)))
        self._pub_state.publish(to_ros(SuspensionState(), streams.suspension_state_dict(start, first, period, block)))
        run["next"] = first + disp.shape[1]
        run["last_zr"] = disp[:, -1].copy()
        self._pub_progress.publish(Progress(consumer="suspension", test_id=run["spec"].test_id,
                                            next_index=run["next"]))

    def _bridge(self, run: dict, first: int, zr_next: np.ndarray) -> None:
        """Step the model through missing samples with post displacements interpolated linearly."""
        n_missing = first - run["next"]
        w = (np.arange(1, n_missing + 1) / (n_missing + 1))[None, :]
        zr = run["last_zr"][:, None] * (1 - w) + zr_next[:, None] * w
        t = (run["next"] + np.arange(n_missing)) * run["spec"].sample_period
        bridged = run["sim"].step_block(t, zr)
        run["sensors"].process(bridged["channels"])  # keep the sensor model's noise and filter on the grid

    def done(self) -> bool:
        """True once the rig has finished the current test and every received block is processed."""
        return bool(self._run and self._rig_done_test == self._run["spec"].test_id and not self._pending)


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run rig_sim suspension``."""
    rclpy.init(args=args)
    node = SuspensionNode()
    exit_on_finish = node.get_parameter("exit_on_finish").value
    quiet_since = None
    try:
        while rclpy.ok() and not node.finished:
            rclpy.spin_once(node, timeout_sec=0.05)
            if exit_on_finish and node.done():
                quiet_since = quiet_since or time.monotonic()
                if time.monotonic() - quiet_since > 1.0:
                    break
            else:
                quiet_since = None
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
