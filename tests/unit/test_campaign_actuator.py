"""Ideal posts (the road at the tyre, as in the paper) against the rig's servo posts: an explicit, recorded choice
of the test; no special case in run_test / run_batch."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rig_sim.engine.run import run_batch, run_test
from rig_sim.errors import ParameterError
from rig_sim.model.params import load_vehicle
from rig_sim.rig.actuator import ActuatorBank, ActuatorLimits, ServoParams
from rig_sim.rig.description import RigParameters, TestSpec
from rig_sim.rig.profiles import command_track


def road(actuator: str, duration: float = 3.0) -> TestSpec:
    """Class C shaping-filter road on the corner; ideal posts need the limit lifted (white road velocity)."""
    return TestSpec(profile="iso_shaping", road_class="C", speed=20.0, duration=duration, start_delay=0.0,
                    model="corner", seed=3, parameters_yaml=f"actuator: {actuator}\nacceleration_limit: 10000.0\n"
                    ).validate()


def test_ideal_bank_measures_the_command_servo_does_not() -> None:
    spec = road("ideal")
    track = command_track(spec, 2.63)
    ideal = ActuatorBank(ActuatorLimits.from_rig(spec.rig()), ServoParams.from_rig(spec.rig(), spec.sample_period))
    blk = ideal.step_block(track.displacement, track.velocity, track.acceleration)
    assert blk.fault is None
    assert np.array_equal(blk.displacement, track.displacement)
    assert np.array_equal(blk.velocity, track.velocity) and np.array_equal(blk.acceleration, track.acceleration)
    s = road("servo")
    servo = ActuatorBank(ActuatorLimits.from_rig(s.rig()), ServoParams.from_rig(s.rig(), s.sample_period))
    bs = servo.step_block(track.displacement, track.velocity, track.acceleration)
    # the 30 Hz servo low-passes the road: the measured post velocity loses most of the white road's power
    assert np.std(bs.velocity[0]) < 0.6 * np.std(track.velocity[0])
    # the limits still apply to ideal posts: the road's finite-difference acceleration breaches 200 m/s^2
    strict = ActuatorBank(ActuatorLimits(acceleration=200.0), ServoParams(actuator="ideal"))
    b2 = strict.step_block(track.displacement, track.velocity, track.acceleration)
    assert b2.fault is not None and b2.fault.limit == "acceleration"


def test_choice_is_validated_and_recorded() -> None:
    assert RigParameters().actuator == "servo" and TestSpec().actuator == "servo"
    with pytest.raises(ParameterError, match="actuator"):
        TestSpec(parameters_yaml="actuator: hydraulic\n").validate()
    spec = road("ideal")
    assert "actuator: ideal" in spec.parameters_yaml and spec.actuator == "ideal"


def test_ideal_posts_put_the_road_at_the_tyre_in_run_test_and_run_batch() -> None:
    vehicle = load_vehicle()
    ideal, servo = road("ideal"), road("servo")
    ri, rs = run_test(ideal, vehicle), run_test(servo, vehicle)
    track = command_track(ideal, vehicle)
    assert np.array_equal(ri.actuator["displacement"], track.displacement)
    assert not np.array_equal(rs.actuator["displacement"], track.displacement)
    bi = run_batch(ideal, [vehicle.front], vehicle)
    bs = run_batch(servo, [vehicle.front], vehicle)
    assert np.array_equal(bi.post[0], track.displacement[0])
    m = bi.t >= 1.0
    # the control arm's angular acceleration has a high-frequency feed-through of the road: larger at the
    # tyre than behind a 30 Hz servo (measured 67 vs 60 rad/s^2 here; the mu and kt sensitivity lives in it)
    tdd_i = np.sqrt(np.mean(bi.outputs["theta_ddot"][0][m] ** 2))
    tdd_s = np.sqrt(np.mean(bs.outputs["theta_ddot"][0][m] ** 2))
    assert tdd_i > 1.08 * tdd_s
    # the sprung mass barely sees the difference (filtered by the suspension)
    zi = np.sqrt(np.mean(bi.outputs["zs"][0][m] ** 2))
    zs = np.sqrt(np.mean(bs.outputs["zs"][0][m] ** 2))
    assert zi == pytest.approx(zs, rel=0.05)
    # batch and single run agree for ideal posts too (same chain)
    assert np.allclose(bi.outputs["theta"][0], ri.suspension["fl"]["theta"], rtol=0, atol=1e-12)
    assert dataclasses.replace(ideal, test_id="x").actuator == "ideal"
