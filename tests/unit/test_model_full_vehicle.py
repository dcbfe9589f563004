"""Full vehicle: reduces to the corner, analytic linearisation, symmetry, sensors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rig_sim.model.corner import MacphersonCorner
from rig_sim.model.full_vehicle import FullVehicle
from rig_sim.model.linear import modes
from rig_sim.model.params import load_vehicle
from tests.unit.test_model_kinematics import pulse


def fd(f, x0, h=1e-7):
    return np.array([(f(x0 + h * e) - f(x0 - h * e)) / (2 * h) for e in np.eye(len(x0))]).T


@pytest.mark.parametrize("constraint", [None, "heave", "quarter"])
def test_equilibrium_and_linearisation(constraint):
    fv = FullVehicle(load_vehicle(), constraint)
    assert np.all(fv.derivatives(np.zeros(14), np.zeros(4)) == 0.0)
    A, B = fv.linearise()
    Afd = fd(lambda x: fv.derivatives(x, np.zeros(4)), np.zeros(14))
    Bfd = fd(lambda u: fv.derivatives(np.zeros(14), u), np.zeros(4))
    assert np.allclose(A, Afd, rtol=1e-6, atol=1e-6 * np.abs(A).max())
    assert np.allclose(B, Bfd, rtol=1e-6, atol=1e-6 * np.abs(B).max())


def test_quarter_configuration_reduces_to_corner():
    v = load_vehicle()
    fv = FullVehicle(v, "quarter")
    c = MacphersonCorner(v.front, v.kinematics)
    # pointwise, at random large states
    rng = np.random.default_rng(7)
    for _ in range(20):
        xc = rng.normal(size=4) * np.array([0.03, 0.5, 0.1, 3.0])
        zr = float(rng.normal() * 0.02)
        x = np.zeros(14)
        x[0], x[7], x[3:7], x[10:14] = xc[0], xc[1], xc[2], xc[3]
        xd = fv.derivatives(x, np.full(4, zr))
        dc = c.derivatives(xc, zr)
        assert np.allclose(xd[[0, 7, 3, 10]], dc, rtol=1e-12, atol=1e-12)
        assert np.allclose(xd[10:14], dc[3], rtol=1e-12, atol=1e-12)
    # along the paper's pulse
    ts = np.linspace(0, 3, 301)
    sf = solve_ivp(lambda t, x: fv.derivatives(x, np.full(4, pulse(t))), (0, 3), np.zeros(14), t_eval=ts,
                   rtol=1e-10, atol=1e-13, method="DOP853", max_step=2e-3)
    sc = solve_ivp(lambda t, x: c.derivatives(x, pulse(t)), (0, 3), np.zeros(4), t_eval=ts, rtol=1e-10,
                   atol=1e-13, method="DOP853", max_step=2e-3)
    assert np.allclose(sf.y[0], sc.y[0], atol=1e-8) and np.allclose(sf.y[3], sc.y[2], atol=1e-8)
    of = fv.outputs(sf.y[:, 150], np.full(4, pulse(ts[150])))
    oc = c.outputs(sc.y[:, 150], pulse(ts[150]))
    for key, val in oc.items():
        assert of["corners"]["RR"][key] == pytest.approx(val, rel=1e-6, abs=1e-9), key


def test_symmetric_input_gives_no_roll_and_antisymmetric_no_heave():
    v = load_vehicle().replace(cg_y=0.0)
    fv = FullVehicle(v)
    x = np.zeros(14)
    xd = fv.derivatives(x, np.array([0.01, 0.01, 0.0, 0.0]))
    assert xd[9] == pytest.approx(0.0, abs=1e-12)  # roll acceleration
    assert xd[8] < 0  # front posts up -> nose up (pitch + nose down)
    xd = fv.derivatives(x, np.array([0.01, -0.01, 0.01, -0.01]))
    assert xd[7] == pytest.approx(0.0, abs=1e-9) and xd[9] > 0  # left up -> roll + (right side down)


def test_full_vehicle_modes_near_corner_modes():
    v = load_vehicle()
    fv = FullVehicle(v)
    fm = [m.fn for m in modes(fv.linearise()[0])]
    cm = [m.fn for m in modes(MacphersonCorner(v.front).linearise()[0])]
    assert len(fm) == 7
    # the front wheel-hop modes are the corner's (the heavy body barely moves at 16 Hz)
    assert min(abs(f - cm[1]) for f in fm) / cm[1] < 0.01
    assert 0.9 < fm[0] < 1.6 and fm[2] < 2.0


def test_sensors_and_outputs():
    v = load_vehicle()
    fv = FullVehicle(v)
    rng = np.random.default_rng(3)
    x = rng.normal(size=14) * 0.01
    zr = rng.normal(size=4) * 0.01
    o = fv.outputs(x, zr)
    assert o["sensors"]["acc_cg"] == pytest.approx(o["heave_ddot"])
    assert o["sensors"]["acc_hub_fl"] == pytest.approx(o["corners"]["FL"]["zu_ddot"])
    assert o["sensors"]["disp_strut_fr"] == pytest.approx(o["corners"]["FR"]["d"])
    assert o["sensors"]["acc_strut_fl"] == pytest.approx(o["corners"]["FL"]["zs_ddot"])
    assert o["corners"]["RL"]["geometry_model"] is False and o["corners"]["RL"]["theta"] == 0.0
    # linear sensor rows agree with the nonlinear outputs for a small state
    Cy, Dy, names = fv.sensor_matrix()
    xs, us = x * 1e-4, zr * 1e-4
    os_ = fv.outputs(xs, us)["sensors"]
    lin = Cy @ xs + Dy @ us
    for k, n in enumerate(names):
        assert lin[k] == pytest.approx(os_[n], rel=1e-3, abs=1e-9), n
    xd = fv.derivatives(x, zr)
    assert xd[7] == pytest.approx(o["heave_sprung_cg_ddot"])
