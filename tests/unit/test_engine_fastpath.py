"""Fast paths proven equal to plain ones: block-vectorised outputs, the compiled RK4 loop, the ActuatorBank recursion.

Each fast path is checked two ways: bit for bit against the one-sample path (what block-split invariance rests
on), and to 1e-12 against the plain reference transcription (tests/oracle_models.py, written from the model
equations with a generic solve), so that a shared mistake in both package paths would still show.
"""

from __future__ import annotations

import math

import numpy as np
import oracle_models as oracle
import pytest

from rig_sim.engine import Simulator
from rig_sim.model.corner import MacphersonCorner
from rig_sim.model.full_vehicle import FullVehicle
from rig_sim.model.params import load_vehicle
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

VEHICLE = load_vehicle()
NAMES = ("FL", "FR", "RL", "RR")


# ----------------------------------------------------------------------------- plain reference transcriptions
def ref_full_vehicle(fv: FullVehicle, x, zr):
    """xdot (14,) and the outputs dict of one sample, from the oracle (tests/oracle_models.py)."""
    return oracle.vehicle(fv.vehicle, x, zr, fv.constraint)


def ref_actuator(bank: ActuatorBank, u: np.ndarray):
    """The servo recursion x_k = Phi x_{k-1} + G0 u_{k-1} + G1 (u_k - u_{k-1}) as matrix products, from rest."""
    phi, g0, g1 = bank.servo.discrete()
    wn = 2 * math.pi * bank.servo.bandwidth
    n = u.shape[1]
    y, v = np.zeros((4, n)), np.zeros((4, n))
    for k in range(1, n):
        s = (phi @ np.vstack([y[:, k - 1], v[:, k - 1]]) + np.outer(g0, u[:, k - 1])
             + np.outer(g1, u[:, k] - u[:, k - 1]))
        y[:, k], v[:, k] = s
    a = wn**2 * (u - y) - 2 * bank.servo.damping * wn * v
    return y, v, a


def _states(n, seed=0, scale=0.02):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(14, n)) * scale, rng.normal(size=(4, n)) * scale


# ----------------------------------------------------------------------------- full vehicle
@pytest.mark.parametrize("constraint", [None, "heave", "quarter"])
def test_full_vehicle_vectorised_outputs_equal_one_sample_bit_for_bit_and_reference(constraint):
    fv = FullVehicle(VEHICLE, constraint)
    X, U = _states(37, seed=1)
    block = fv.outputs(X, U)
    assert block["tyre_forces"].shape == (4, 37)
    for k in range(X.shape[1]):
        one = fv.outputs(X[:, k], U[:, k])
        for f in ("heave", "pitch", "roll", "heave_ddot", "pitch_ddot", "roll_ddot", "heave_sprung_cg_ddot"):
            assert block[f][k] == one[f], f
        for name in NAMES:
            for f, v in one["corners"][name].items():
                assert block["corners"][name][f] is v if f == "geometry_model" else block["corners"][name][f][k] == v, \
                    (name, f)
        for s, v in one["sensors"].items():
            assert block["sensors"][s][k] == v, s
        np.testing.assert_array_equal(block["tyre_forces"][:, k], one["tyre_forces"])
        # the plain transcription, to 1e-12
        xdot, ref = ref_full_vehicle(fv, X[:, k], U[:, k])
        np.testing.assert_allclose(fv.derivatives(X[:, k], U[:, k]), xdot, rtol=1e-12, atol=1e-12)
        for f in ("heave", "pitch", "roll", "heave_ddot"):
            assert block[f][k] == pytest.approx(ref[f], rel=1e-12, abs=1e-12), f
        for name in NAMES:
            for f, v in ref["corners"][name].items():
                assert block["corners"][name][f][k] == pytest.approx(v, rel=1e-12, abs=1e-12), (name, f)
        for s, v in ref["sensors"].items():
            assert block["sensors"][s][k] == pytest.approx(v, rel=1e-12, abs=1e-12), s


def test_full_vehicle_vectorised_outputs_do_not_depend_on_the_block_length():
    fv = FullVehicle(VEHICLE)
    X, U = _states(1000, seed=2)
    whole = fv.outputs(X, U)
    for a, b in ((0, 1), (1, 8), (8, 41), (41, 300), (300, 1000)):
        part = fv.outputs(X[:, a:b], U[:, a:b])
        for s in whole["sensors"]:
            np.testing.assert_array_equal(part["sensors"][s], whole["sensors"][s][a:b])
        for f in ("camber", "kingpin", "zu_ddot", "theta_ddot"):
            np.testing.assert_array_equal(part["corners"]["FR"][f], whole["corners"]["FR"][f][a:b])


@pytest.mark.parametrize("constraint", [None, "heave", "quarter"])
def test_series_derivatives_equal_one_sample_derivatives_bit_for_bit(constraint):
    fv = FullVehicle(VEHICLE, constraint)
    X, U = _states(50, seed=3)
    whole = fv.derivatives(X, U)
    for k in range(50):
        one = fv.derivatives(X[:, k], U[:, k])
        np.testing.assert_array_equal(whole[:, k], one)
        xdot, _ = ref_full_vehicle(fv, X[:, k], U[:, k])
        np.testing.assert_allclose(one, xdot, rtol=1e-12, atol=1e-12)


# ----------------------------------------------------------------------------- corner
def test_corner_time_series_outputs_equal_one_sample_bit_for_bit():
    c = MacphersonCorner(VEHICLE.front, VEHICLE.kinematics)
    rng = np.random.default_rng(4)
    X = rng.normal(size=(4, 60)) * np.array([[0.02], [0.2], [0.05], [1.0]])
    zr = rng.normal(size=60) * 0.02
    block = c.outputs(X, zr)
    for k in range(60):
        one = c.outputs(X[:, k], float(zr[k]))
        for f, v in one.items():
            assert block[f][k] == v, f
        np.testing.assert_array_equal(c.derivatives(X, zr)[:, k], c.derivatives(X[:, k], float(zr[k])))
    # the parameter-batch path (numpy ufuncs) agrees to rounding
    from rig_sim.model.params import CornerParams

    batch = MacphersonCorner(CornerParams.stack([VEHICLE.front] * 60), VEHICLE.kinematics)
    ob = batch.outputs(X, zr)
    for f in block:
        np.testing.assert_allclose(ob[f], block[f], rtol=1e-12, atol=1e-12)


# ----------------------------------------------------------------------------- simulator
def _road(n, seed=0):
    tr = command_track(TestSpec(profile="iso_psd", duration=(n - 1) * 0.001, start_delay=0.0, seed=seed,
                                parameters_yaml="taper: 0.2"), VEHICLE)
    return tr.t, tr.displacement * 2.0


@pytest.mark.parametrize("model,substeps", [("full_vehicle", 1), ("full_vehicle", 3), ("corner", 1), ("corner", 2)])
def test_simulator_equals_the_plain_loop_bit_for_bit(model, substeps):
    """The compiled loop of the Simulator against tests/oracle_models.PlainSimulator (the same model object's
    numpy ``derivatives`` / ``outputs``, integrator.advance) over uneven blocks: states and outputs equal bit for
    bit, so the block split changes nothing."""
    t, zr = _road(400, seed=5)
    sim = Simulator(VEHICLE, model=model, substeps=substeps)
    plain = oracle.PlainSimulator(sim.plant, model, substeps=substeps)
    fields = ("zs", "theta", "theta_dot", "zu", "d", "v", "zs_ddot", "zu_ddot")
    i = 0
    for m in [1, 9, 10, 50, 140, 200]:
        a = sim.step_block(t[i:i + m], zr[:, i:i + m])
        states, samples = plain.step_block(zr[:, i:i + m])
        np.testing.assert_array_equal(a["state"], states)
        for name in ("fl", "fr", "rl", "rr"):
            src = samples if model == "corner" else [s["corners"][name.upper()] for s in samples]
            for f in fields:
                np.testing.assert_array_equal(a[name][f], [s[f] for s in src], err_msg=f"{name}.{f}")
        if model == "full_vehicle":
            for f in ("heave", "pitch", "roll"):
                np.testing.assert_array_equal(a[f], [s[f] for s in samples])
            for c, v in a["sensor_acc"].items():
                np.testing.assert_array_equal(v, [s["sensors"][c] for s in samples])
        else:
            np.testing.assert_array_equal(a["heave"], a["fl"]["zs"])
        i += m
    np.testing.assert_array_equal(sim.x, plain.x)


def test_simulator_fast_path_blow_up_names_time_and_state():
    from rig_sim.errors import SimulationError

    sim = Simulator(VEHICLE, model="corner", max_abs_state=1e-4)
    t, zr = _road(300)
    with pytest.raises(SimulationError, match=r"blew up at t=.* s \(sample \d+\): state"):
        sim.step_block(t, zr * 50)


# ----------------------------------------------------------------------------- actuator
def test_actuator_block_equals_reference_and_is_split_free():
    _, zr = _road(3000, seed=6)
    bank = ActuatorBank(ActuatorLimits(stroke=1.0, velocity=10.0, acceleration=1e4), ServoParams())
    whole = bank.step_block(zr)
    y, v, a = ref_actuator(bank, zr)
    np.testing.assert_allclose(whole.displacement, y, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(whole.velocity, v, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(whole.acceleration, a, rtol=1e-9, atol=1e-9)
    bank.reset()
    parts = [bank.step_block(zr[:, i:j]) for i, j in ((0, 1), (1, 2), (2, 53), (53, 53), (53, 3000))]
    for f in ("displacement", "velocity", "acceleration", "flags"):
        np.testing.assert_array_equal(np.concatenate([getattr(p, f) for p in parts], axis=1), getattr(whole, f))


@pytest.mark.parametrize("limit,bit", [("stroke", FLAG_STROKE_LIMIT), ("velocity", FLAG_VELOCITY_LIMIT),
                                       ("acceleration", FLAG_ACCELERATION_LIMIT)])
def test_actuator_fault_is_the_first_breach_of_the_reference(limit, bit):
    lim = {"stroke": 0.02, "velocity": 0.2, "acceleration": 3.0}
    base = dict(stroke=1.0, velocity=10.0, acceleration=1e4)
    limits = ActuatorLimits(**{**base, limit: lim[limit]})
    t = np.arange(3000) * 0.001
    cmd = np.zeros((4, t.size))
    cmd[2] = 0.03 * np.sin(2 * np.pi * 2.0 * t) * np.minimum(t / 0.5, 1.0)
    bank = ActuatorBank(limits, ServoParams())
    y, v, a = ref_actuator(bank, cmd)
    value = {"stroke": y, "velocity": v, "acceleration": a}[limit]
    first = int(np.argmax(np.abs(value[2]) > lim[limit]))
    for sizes in ([3000], [50] * 60, [first, 1, 3000]):
        bank.reset()
        i = 0
        for m in sizes:
            blk = bank.step_block(cmd[:, i:i + m])
            i += m
            if blk.fault is not None:
                break
        assert blk.fault.post == "RL" and blk.fault.limit == limit and blk.fault.index == first
        assert blk.first_index + blk.count == first + 1
        assert blk.flags[2, -1] == bit | FLAG_FAULT and not blk.flags[:, :-1].any()
        with pytest.raises(RuntimeError, match="reset"):
            bank.step_block(cmd[:, :5])
