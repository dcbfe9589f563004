"""Fast paths proven equal to plain ones: block-vectorised outputs, plain-float RK4, the ActuatorBank recursion.

Each fast path is checked two ways: bit for bit against the one-sample path it replaces (what block-split
invariance rests on), and to 1e-12 against a plain reference transcription kept here, written from the
model equations with a generic 3x3 solve, so that a shared mistake in both package paths would still show.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rig_sim.engine import CHANNELS, Simulator
from rig_sim.engine.simulator import SERIES_MIN_SAMPLES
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
    """xdot (14,) and the outputs dict of one sample, from the equations in full_vehicle.py's doc."""
    x = [float(v) for v in x]
    zr = [float(v) for v in zr]
    c = fv.front_corner
    rear = fv.vehicle.rear
    if fv.locked:
        x[1] = x[2] = x[8] = x[9] = 0.0
    z, p, r, zd, pd, rd = x[0], x[1], x[2], x[7], x[8], x[9]
    M = np.diag(np.array(fv.inertia, dtype=float))
    rhs = np.zeros(3)
    per = []
    for i in range(4):
        lx, ly = fv.lever[i]
        J = np.array([1.0, lx, ly])
        zc, zcd = z + lx * p + ly * r, zd + lx * pd + ly * rd
        q, qd = x[3 + i], x[10 + i]
        if fv.kinds[i] == "geometry":
            beta = q - c.theta0
            lth = math.sqrt(c.A**2 + c.B**2 - 2 * c.A * c.B * math.cos(c.alpha + c.theta0 - q))
            dl = -2 * c.A * c.B * math.sin(c.alpha + c.theta0 - q) / (2 * lth)
            Z = zc + c.C * (math.sin(beta) + math.sin(c.theta0)) - zr[i]
            Q1 = c.mu * c.C * math.sin(beta) * qd**2 - c.kt * Z
            Q2 = -c.ks * (lth - c.l0) * dl - c.cs * dl**2 * qd - c.kt * c.C * math.cos(beta) * Z
            M += c.mu * math.sin(beta) ** 2 * np.outer(J, J)
            rhs += (Q1 - math.cos(beta) * Q2 / c.C) * J
            per.append(("g", zc, q, qd, beta, Q2, lth, dl, Z))
        else:
            G = rear.ks * (q - zc) + rear.cs * (qd - zcd)
            rhs += G * J
            per.append(("l", zc, q, qd, (-G - rear.kt * (q - zr[i])) / rear.mu))
    qb = np.linalg.solve(M, rhs) if not fv.locked else np.array([rhs[0] / M[0, 0], 0.0, 0.0])
    qdd = list(qb)
    corners = {}
    for i, name in enumerate(NAMES):
        lx, ly = fv.lever[i]
        acc = qb[0] + lx * qb[1] + ly * qb[2]
        kind, zc, q, qd = per[i][:4]
        if kind == "g":
            beta, Q2, lth, dl, Z = per[i][4:]
            thdd = (Q2 - c.mu * c.C * math.cos(beta) * acc) / (c.mu * c.C**2)
            qdd.append(thdd)
            rel = c.C * (math.sin(beta) + math.sin(c.theta0))
            camber, caster, kingpin = c.kinematics.angles(q)
            corners[name] = {"zs": zc, "theta": q, "theta_dot": qd, "theta_ddot": thdd, "zu": zc + rel,
                             "strut_length_change": lth - c.l0, "strut_length_rate": dl * qd, "d": -rel,
                             "v": -c.C * math.cos(beta) * qd, "camber": camber, "caster": caster,
                             "kingpin": kingpin, "zs_ddot": acc,
                             "zu_ddot": acc + c.C * (math.cos(beta) * thdd - math.sin(beta) * qd**2),
                             "tyre_force": -c.kt * Z}
        else:
            zudd = per[i][4]
            qdd.append(zudd)
            zcd = zcd_of(fv, x, i)
            corners[name] = {"zs": zc, "zu": q, "strut_length_change": zc - q, "d": zc - q, "v": zcd - qd,
                             "strut_length_rate": zcd - qd, "zs_ddot": acc, "zu_ddot": zudd,
                             "tyre_force": rear.kt * (zr[i] - q), "theta": 0.0, "camber": 0.0}
    sensors = {}
    for sname, s in fv.vehicle.sensors.items():
        if s.quantity == "displacement":
            sensors[sname] = corners[s.corner]["d"]
        elif s.body == "unsprung":
            sensors[sname] = corners[s.corner]["zu_ddot"]
        else:
            sensors[sname] = qb[0] + (s.x - fv.x_s) * qb[1] + (s.y - fv.y_s) * qb[2]
    lxg, lyg = fv.vehicle.cg_x - fv.x_s, fv.vehicle.cg_y - fv.y_s
    out = {"heave": z + lxg * p + lyg * r, "pitch": p, "roll": r, "heave_ddot": qb[0] + lxg * qb[1] + lyg * qb[2],
           "corners": corners, "sensors": sensors}
    return np.array(x[7:] + qdd), out


def zcd_of(fv, x, i):
    lx, ly = fv.lever[i]
    return x[7] + lx * x[8] + ly * x[9]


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
def test_xdot_list_is_derivatives_bit_for_bit(constraint):
    fv = FullVehicle(VEHICLE, constraint)
    X, U = _states(50, seed=3)
    for k in range(50):
        xs, us = X[:, k].tolist(), U[:, k].tolist()
        fast = fv.xdot_list(xs, us)
        assert fast == FullVehicle.xdot_list(fv, xs, us)  # the unrolled free-vehicle path == the generic loop
        _, qdd, _, _ = fv._evaluate(X[:, k], U[:, k])  # the one-sample evaluation the outputs use
        assert fast[7:] == qdd
        np.testing.assert_array_equal(fv.derivatives(X[:, k], U[:, k]), np.array(fast))
        kk, h = X[:, (k + 1) % 50].tolist(), 0.0005
        stage = (X[:, k] + h * X[:, (k + 1) % 50]).tolist()  # numpy's x + h * k
        assert fv.xdot_stage(xs, kk, h, us) == FullVehicle.xdot_list(fv, stage, us)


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
        assert c.xdot_list(X[:, k].tolist(), float(zr[k])) == c.derivatives(X[:, k], float(zr[k])).tolist()
        kk = X[:, (k + 1) % 60]
        assert c.xdot_stage(X[:, k].tolist(), kk.tolist(), 5e-4, float(zr[k])) == \
            c.derivatives(X[:, k] + 5e-4 * kk, float(zr[k])).tolist()
    # the parameter-batch path (numpy ufuncs) agrees to rounding
    from rig_sim.model.params import CornerParams

    batch = MacphersonCorner(CornerParams.stack([VEHICLE.front] * 60), VEHICLE.kinematics)
    ob = batch.outputs(X, zr)
    for f in block:
        np.testing.assert_allclose(ob[f], block[f], rtol=1e-12, atol=1e-12)


# ----------------------------------------------------------------------------- simulator
class _Generic:
    """The same model behind an object the Simulator does not know: forces its generic per-sample path."""

    def __init__(self, plant):
        self._p = plant
        self.n_states = plant.n_states

    def derivatives(self, x, u):
        return self._p.derivatives(x, u)

    def outputs(self, x, u):
        return self._p.outputs(x, u)


def _road(n, seed=0):
    tr = command_track(TestSpec(profile="iso_psd", duration=(n - 1) * 0.001, start_delay=0.0, seed=seed,
                                parameters_yaml="taper: 0.2"), VEHICLE)
    return tr.t, tr.displacement * 2.0


@pytest.mark.parametrize("model,substeps", [("full_vehicle", 1), ("full_vehicle", 3), ("corner", 1), ("corner", 2)])
def test_simulator_fast_path_equals_generic_path_bit_for_bit(model, substeps):
    t, zr = _road(400, seed=5)
    fast = Simulator(VEHICLE, model=model, substeps=substeps)
    assert fast._fast
    slow = Simulator(VEHICLE, model=model, substeps=substeps)
    slow.plant = _Generic(slow.plant)
    slow._fast = False
    sizes = [1, SERIES_MIN_SAMPLES - 1, SERIES_MIN_SAMPLES, 50, 140, 200]
    i = 0
    for m in sizes:
        a = fast.step_block(t[i:i + m], zr[:, i:i + m])
        b = slow.step_block(t[i:i + m], zr[:, i:i + m])
        np.testing.assert_array_equal(a["state"], b["state"])
        for c in CHANNELS:
            np.testing.assert_array_equal(a["channels"][c], b["channels"][c])
        for f in ("heave", "pitch", "roll"):
            np.testing.assert_array_equal(a[f], b[f])
        for name in ("fl", "fr", "rl", "rr"):
            assert set(a[name]) == set(b[name])
            for f, v in b[name].items():
                np.testing.assert_array_equal(a[name][f], v)
        i += m
    np.testing.assert_array_equal(fast.x, slow.x)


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
