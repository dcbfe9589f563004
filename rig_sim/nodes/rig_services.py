"""The rig node's services and parameter changes: StartTest, Stop, Abort and SetParameters, each refused with a reason.

:class:`RigServices` is mixed into :class:`rig_sim.nodes.rig_node.RigNode` (it uses the node's ``start``,
``ramp_down``, ``_end`` and ``_running``); every callback is wrapped by ``nodeutil.guarded_service`` there, so a
request it cannot handle is answered with the reason, never raised.
"""

from __future__ import annotations

import dataclasses

from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter

from rig_interfaces.msg import RigStatus, TestDescription
from rig_interfaces.srv import StartTest, StopTest
from rig_sim.errors import ParameterError
from rig_sim.nodes import nodeutil
from rig_sim.nodes.rig_params import RIG_PARAMETERS, TEST_PARAMETERS
from rig_sim.nodes.rig_test import STATE_NAMES
from rig_sim.rig.description import RigParameters, TestSpec


class RigServices:
    """Services and parameter checks of the rig node (a mixin of :class:`rig_sim.nodes.rig_node.RigNode`)."""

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
