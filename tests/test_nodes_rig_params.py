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
    from rig_sim.nodes import qos

    node, executor = ros_node
    status: list = []
    node.create_subscription(RigStatus, qos.TOPIC_STATUS, status.append, qos.LATCHED)
    rig = rosproc.start("rig", {"consumers": ["nobody"], "block_size": 50, "velocity_limit": 1.5},
                        log=tmp_path / "rig.log")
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
        for name in ("profile", "mode", "road_class", "sweep_type", "model"):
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
        assert not resp.accepted and "road_class" in resp.message and "'A'" in resp.message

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
