"""The rig node as a ROS 2 driver: declared parameters with ranges, refused bad values, limit faults."""

from __future__ import annotations

import time

import pytest

pytestmark = pytest.mark.dds
rclpy = pytest.importorskip("rclpy")

import rosproc  # noqa: E402


def test_parameters_ranges_refusals_and_limit_fault(ros_node, tmp_path) -> None:
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import DescribeParameters, ListParameters, SetParameters

    from rig_interfaces.msg import RigStatus
    from rig_interfaces.srv import StartTest, StopTest
    from rig_sim import topics
    from rig_sim.nodes import qos

    node, executor = ros_node
    status: list = []
    node.create_subscription(RigStatus, topics.STATUS, status.append, qos.LATCHED)
    # preflight allow: the limit fault below is the rig's own, in the run (the refusal is test_preflight's)
    rig = rosproc.start("rig", {"consumers": ["nobody"], "block_size": 50, "velocity_limit": 1.5,
                                "preflight": "allow"}, log=tmp_path / "rig.log")
    try:
        names = rosproc.call(node, executor, ListParameters, "/rig/list_parameters",
                             ListParameters.Request()).result.names
        described = rosproc.call(node, executor, DescribeParameters, "/rig/describe_parameters",
                                 DescribeParameters.Request(names=list(names))).descriptors
        number_types = (ParameterType.PARAMETER_DOUBLE, ParameterType.PARAMETER_INTEGER)
        numeric = [d for d in described if d.type in number_types and d.name != "use_sim_time"]
        assert len(numeric) >= 25
        for d in numeric:
            assert d.floating_point_range or d.integer_range, f"{d.name} declared without a range"
            assert d.description, f"{d.name} has no description"
        for name in ("profile", "mode", "road_class", "sweep_type", "model", "actuator"):
            d = next(x for x in described if x.name == name)
            assert d.additional_constraints.startswith("one of"), name

        def set_param(name: str, value: ParameterValue):
            req = SetParameters.Request(parameters=[Parameter(name=name, value=value)])
            return rosproc.call(node, executor, SetParameters, "/rig/set_parameters", req).results[0]

        r = set_param("amplitude", ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=5.0))
        assert not r.successful and r.reason, "out-of-range amplitude accepted"
        r = set_param("profile", ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="zigzag"))
        assert not r.successful and "profile" in r.reason and "step" in r.reason
        r = set_param("amplitude", ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=0.02))
        assert r.successful

        # unknown profile / road class in a start request: refused with a message naming the field
        req = StartTest.Request()
        req.test.profile = "zigzag"
        resp = rosproc.call(node, executor, StartTest, "/rig/start_test", req)
        assert not resp.accepted and "profile" in resp.message and "zigzag" in resp.message
        req = StartTest.Request()
        req.test.profile, req.test.road_class = "iso_shaping", "Z"
        resp = rosproc.call(node, executor, StartTest, "/rig/start_test", req)
        assert not resp.accepted and "road_class" in resp.message and "A, B, C" in resp.message

        # a limit breach aborts the test with a fault naming the post and the limit
        req = StartTest.Request()
        req.test.profile, req.test.mode, req.test.amplitude, req.test.frequency = "sine", "roll", 0.05, 8.0
        req.test.duration, req.test.test_id = 3.0, "too-fast"
        resp = rosproc.call(node, executor, StartTest, "/rig/start_test", req)
        assert resp.accepted, resp.message
        deadline = time.monotonic() + 30
        while not any(s.state == RigStatus.FAULT for s in status) and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        fault = next(s for s in status if s.state == RigStatus.FAULT)
        assert fault.test_id == "too-fast"
        assert fault.fault_post in ("fl", "fr", "rl", "rr") and fault.fault_limit == "velocity", fault.reason
        assert f"post {fault.fault_post.upper()}: velocity" in fault.reason and "exceeds limit 1.5 m/s" in fault.reason
        # stop with nothing running is refused, and the rig accepts a new valid test after a fault
        assert not rosproc.call(node, executor, StopTest, "/rig/stop", StopTest.Request()).success
        req = StartTest.Request()
        req.test.profile, req.test.duration, req.test.test_id = "step", 1.0, "after-fault"
        assert rosproc.call(node, executor, StartTest, "/rig/start_test", req).accepted
        resp = rosproc.call(node, executor, StopTest, "/rig/abort", StopTest.Request(reason="operator"))
        assert resp.success
        deadline = time.monotonic() + 10
        while status[-1].test_id != "after-fault" or status[-1].state != RigStatus.FAULT:
            executor.spin_once(timeout_sec=0.05)
            assert time.monotonic() < deadline, "abort did not end in a fault status"
        assert "aborted: operator" in status[-1].reason
    finally:
        rosproc.stop(rig)


def _run_test(node, executor, status: list, blocks: list, test_id: str) -> list:
    """Start a 0.6 s step test ``test_id`` on the running rig, wait until it ends; return its ActuatorState blocks."""
    from rig_interfaces.msg import RigStatus
    from rig_interfaces.srv import StartTest

    req = StartTest.Request()
    req.test.profile, req.test.duration, req.test.start_delay, req.test.test_id = "step", 0.6, 0.1, test_id
    resp = rosproc.call(node, executor, StartTest, "/rig/start_test", req)
    assert resp.accepted, resp.message
    ended = rosproc.spin_until(executor, lambda: any(
        s.test_id == test_id and s.state in (RigStatus.FINISHED, RigStatus.FAULT) for s in status), 30.0)
    assert ended, f"test {test_id} did not end"
    assert next(s for s in status if s.test_id == test_id and s.state in (RigStatus.FINISHED, RigStatus.FAULT)
                ).state == RigStatus.FINISHED
    n = round(0.6 / 1e-3) + 1
    rosproc.spin_until(executor, lambda: sum(b.count for b in blocks) >= n, 10.0)
    got = list(blocks)
    blocks.clear()
    assert sum(b.count for b in got) == n, f"{test_id}: {sum(b.count for b in got)} of {n} samples"
    return got


def test_actuator_parameter_ideal_servo_and_refusal(ros_node, tmp_path) -> None:
    """``actuator``: ideal posts move exactly as commanded, the servo lags; a bad value is refused naming it."""
    import numpy as np
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    from rig_interfaces.msg import ActuatorState, RigStatus, TestDescription
    from rig_sim import topics
    from rig_sim.nodes import qos

    node, executor = ros_node
    status: list = []
    blocks: list = []
    tests: list = []
    node.create_subscription(RigStatus, topics.STATUS, status.append, qos.LATCHED)
    node.create_subscription(ActuatorState, topics.ACTUATOR, blocks.append, qos.STREAM)
    node.create_subscription(TestDescription, topics.TEST, tests.append, qos.LATCHED)

    # a bad value at start-up: exit 2 with one line naming the parameter and the allowed values
    bad = rosproc.start("rig", {"actuator": "magic"}, log=tmp_path / "bad.log")
    try:
        assert rosproc.wait_exit(bad, 30.0) == 2
    finally:
        rosproc.stop(bad)
    text = (tmp_path / "bad.log").read_text()
    assert "actuator='magic' is invalid: allowed one of servo, ideal" in text and "Traceback" not in text

    rig = rosproc.start("rig", {"consumers": ["nobody"], "actuator": "ideal", "real_time_factor": 4.0},
                        log=tmp_path / "rig.log")
    try:
        def cmd_and_measured(got: list) -> tuple[np.ndarray, np.ndarray]:
            cmd = np.concatenate([np.array(getattr(b, p).command_displacement) for b in got
                                  for p in ("fl", "fr", "rl", "rr")])
            meas = np.concatenate([np.array(getattr(b, p).displacement) for b in got for p in ("fl", "fr", "rl", "rr")])
            return cmd, meas

        cmd, meas = cmd_and_measured(_run_test(node, executor, status, blocks, "ideal-posts"))
        assert np.max(np.abs(cmd)) > 0.01  # the 12.5 mm step was commanded
        np.testing.assert_array_equal(meas, cmd)  # ideal: measured = commanded, bit for bit
        assert "actuator: ideal" in next(t for t in tests if t.test_id == "ideal-posts").parameters_yaml

        def set_actuator(value: str):
            v = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
            req = SetParameters.Request(parameters=[Parameter(name="actuator", value=v)])
            return rosproc.call(node, executor, SetParameters, "/rig/set_parameters", req).results[0]

        r = set_actuator("magic")
        assert not r.successful and "actuator" in r.reason and "'servo'" in r.reason and "'ideal'" in r.reason
        assert set_actuator("servo").successful
        cmd, meas = cmd_and_measured(_run_test(node, executor, status, blocks, "servo-posts"))
        assert np.max(np.abs(meas - cmd)) > 1e-3  # the 30 Hz servo lags the step's ramp by millimetres
        assert "actuator" not in next(t for t in tests if t.test_id == "servo-posts").parameters_yaml  # the default
    finally:
        rosproc.stop(rig)
