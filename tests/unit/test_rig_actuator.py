"""Post servo and limits: tracking, exact discretisation, faults naming post and limit, block invariance."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from rig_sim.errors import ParameterError
from rig_sim.rig.actuator import (
    FLAG_ACCELERATION_LIMIT,
    FLAG_FAULT,
    FLAG_STROKE_LIMIT,
    FLAG_VELOCITY_LIMIT,
    ActuatorBank,
    ActuatorLimits,
    ServoParams,
)
from rig_sim.rig.description import TestSpec
from rig_sim.rig.profiles import command_track


def test_servo_step_response_matches_continuous_second_order():
    servo = ServoParams(bandwidth=20.0, damping=0.5, sample_period=0.001)
    bank = ActuatorBank(ActuatorLimits(stroke=1.0, velocity=10.0, acceleration=1e4), servo)
    n = 400
    u = np.full((4, n), 0.01)
    u[:, 0] = 0.0
    blk = bank.step_block(u)
    wn = 2 * np.pi * 20.0
    # FOH input: ramp 0 -> 0.01 over the first sample, then constant
    t = np.arange(n) * 0.001
    sys = signal.lti([wn**2], [1, 2 * 0.5 * wn, wn**2])
    _, y, _ = signal.lsim(sys, u[0], t, interp=True)
    np.testing.assert_allclose(blk.displacement[0], y, atol=1e-9)
    # overshoot of a zeta = 0.5 2nd-order system: exp(-pi zeta / sqrt(1 - zeta^2)) = 16.3 %
    assert blk.displacement[0].max() / 0.01 - 1 == pytest.approx(np.exp(-np.pi * 0.5 / np.sqrt(0.75)), abs=0.01)
    np.testing.assert_allclose(np.gradient(blk.displacement[0], 0.001)[20:-5], blk.velocity[0, 20:-5], atol=2e-3)


def test_sine_tracking_gain_at_bandwidth_fraction():
    s = TestSpec(profile="sine", frequency=5.0, amplitude=0.005, duration=6.0)
    tr = command_track(s, 2.63)
    rig = s.rig()
    bank = ActuatorBank(ActuatorLimits.from_rig(rig), ServoParams.from_rig(rig, s.sample_period))
    blk = bank.step_block(tr.displacement)
    r = 5.0 / rig.servo_bandwidth
    gain = 1 / np.sqrt((1 - r**2) ** 2 + (2 * rig.servo_damping * r) ** 2)
    assert np.abs(blk.displacement[0, -1000:]).max() == pytest.approx(0.005 * gain, rel=2e-3)


def _fault_run(limit: str, post: int = 1):
    lim = {"stroke": 0.02, "velocity": 0.2, "acceleration": 3.0}
    limits = ActuatorLimits(stroke=1.0, velocity=10.0, acceleration=1e4)
    limits = ActuatorLimits(**{**limits.__dict__, limit: lim[limit]})
    bank = ActuatorBank(limits, ServoParams())
    t = np.arange(3000) * 0.001
    cmd = np.zeros((4, t.size))
    cmd[post] = 0.03 * np.sin(2 * np.pi * 2.0 * t) * np.minimum(t / 0.5, 1.0)
    return bank, bank.step_block(cmd)


@pytest.mark.parametrize(("limit", "bit"), [("stroke", FLAG_STROKE_LIMIT), ("velocity", FLAG_VELOCITY_LIMIT),
                                            ("acceleration", FLAG_ACCELERATION_LIMIT)])
def test_limit_breach_is_a_fault_naming_post_and_limit(limit, bit):
    bank, blk = _fault_run(limit)
    f = blk.fault
    assert f is not None and f.post == "FR" and f.limit == limit
    assert abs(f.value) > f.limit_value
    assert f.reason.startswith(f"post FR: {limit} ") and "exceeds limit" in f.reason and f"t={f.t:.3f} s" in f.reason
    # the block ends at the fault sample, flagged; nothing clipped before
    assert blk.count == f.index + 1
    assert blk.flags[1, -1] & bit and blk.flags[1, -1] & FLAG_FAULT
    assert np.all(blk.flags[:, :-1] == 0) and blk.flags[0, -1] == 0
    quantity = {"stroke": blk.displacement, "velocity": blk.velocity, "acceleration": blk.acceleration}[limit]
    assert abs(quantity[1, -1]) == pytest.approx(abs(f.value))
    with pytest.raises(RuntimeError, match="fault"):
        bank.step_block(np.zeros((4, 3)))
    bank.reset()
    assert bank.step_block(np.zeros((4, 3))).fault is None


def test_velocity_fault_message_format():
    _, blk = _fault_run("velocity", post=0)
    assert blk.fault.reason.startswith("post FL: velocity ") and " m/s exceeds limit 0.2 m/s at t=" in blk.fault.reason


@pytest.mark.parametrize("sizes", [[1] * 50 + [950], [7, 13, 980], [333, 667]])
def test_block_size_does_not_change_the_result(sizes):
    tr = command_track(TestSpec(profile="iso_psd", duration=0.999, start_delay=0.0, seed=3,
                                parameters_yaml="taper: 0.05"), 2.63)
    one = ActuatorBank().step_block(tr.displacement, tr.velocity, tr.acceleration)
    bank = ActuatorBank()
    parts, i = [], 0
    for n in sizes:
        parts.append(bank.step_block(tr.displacement[:, i:i + n], tr.velocity[:, i:i + n], tr.acceleration[:, i:i + n]))
        assert parts[-1].first_index == i
        i += n
    for name in ("displacement", "velocity", "acceleration", "flags", "command_velocity"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, name) for p in parts], axis=1), getattr(one, name))


def test_bad_actuator_parameters():
    with pytest.raises(ParameterError, match=r"limits\.velocity"):
        ActuatorLimits(velocity=-1.0)
    with pytest.raises(ParameterError, match=r"servo\.bandwidth"):
        ServoParams(bandwidth=600.0, sample_period=0.001)
    with pytest.raises(ParameterError, match="cmd_disp"):
        ActuatorBank().step_block(np.zeros((3, 5)))


@pytest.mark.parametrize(("cls", "group", "name"), [(ActuatorLimits, "limits", n) for n in ("stroke", "velocity",
                                                                                             "acceleration")]
                         + [(ServoParams, "servo", n) for n in ("bandwidth", "damping", "sample_period")])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf"), "1.0", None])
def test_every_limit_and_servo_field_must_be_a_finite_positive_number(cls, group, name, value):
    with pytest.raises(ParameterError, match=rf"{group}\.{name}"):
        cls(**{name: value})
