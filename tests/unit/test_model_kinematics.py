"""Kinematics: the 3-D hard points reproduce the paper's static geometry and Fig. 7 angle ranges."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rig_sim.model.corner import MacphersonCorner
from rig_sim.model.kinematics import MacphersonKinematics
from rig_sim.model.params import load_vehicle

H, RISE = 0.0125, 0.02


def _ramp(t: float) -> float:
    return 0.0 if t <= 0 else 1.0 if t >= RISE else 0.5 * (1 - math.cos(math.pi * t / RISE))


def pulse(t: float) -> float:
    """The paper's 4-poster input: 12.5 mm up, down again after half a 0.2 Hz period, 20 ms cosine ramps."""
    return H * (_ramp(t) - _ramp(t - 2.5))


def test_static_angles_from_table1_geometry():
    v = load_vehicle()
    k = MacphersonKinematics(v.front, v.kinematics)
    camber, caster, kingpin = k.angles(0.0)
    assert math.degrees(kingpin) == pytest.approx(11.18, abs=0.01)  # from A, alpha, C, theta0 alone
    assert math.degrees(caster) == pytest.approx(4.0, abs=0.01)
    assert camber == pytest.approx(v.kinematics.static_camber)
    hp = k.hard_points(0.0)
    assert np.linalg.norm(hp["w"][1:] - hp["o"][1:]) == pytest.approx(v.front.A)
    assert np.linalg.norm(hp["q"] - hp["o"]) == pytest.approx(v.front.C)
    # the corner's strut length is |w p| in the front view
    c = MacphersonCorner(v.front, v.kinematics)
    hp = k.hard_points(0.03)
    assert np.linalg.norm(hp["w"][1:] - hp["p"][1:]) == pytest.approx(c.strut_length(0.03)[0])


def test_bump_gains_negative_camber_and_more_kingpin():
    v = load_vehicle()
    k = MacphersonKinematics(v.front, v.kinematics)
    c0, s0, k0 = k.angles(0.0)
    c1, s1, k1 = k.angles(0.05)
    assert c1 < c0 and k1 > k0 and s1 > s0
    # angles do not depend on body heave (the body only translates)
    assert k.angles(0.05, zs=0.1) == k.angles(0.05)


def test_fig7_ranges_in_12p5mm_pulse():
    """Paper Fig. 7: caster 3.9-4.1 deg, kingpin 10.9-11.4 deg (read off a plot: +-0.1 deg tolerance)."""
    v = load_vehicle()
    c = MacphersonCorner(v.front, v.kinematics)
    sol = solve_ivp(lambda t, x: c.derivatives(x, pulse(t)), (0, 5), np.zeros(4), method="DOP853", rtol=1e-9,
                    atol=1e-12, max_step=2e-3, dense_output=True)
    t = np.linspace(0, 5, 10001)
    out = c.outputs(sol.sol(t), np.array([pulse(s) for s in t]))
    caster, kingpin = np.degrees(out["caster"]), np.degrees(out["kingpin"])
    assert 3.9 - 0.1 <= caster.min() and caster.max() <= 4.1 + 0.1
    assert 10.9 - 0.1 <= kingpin.min() and kingpin.max() <= 11.4 + 0.1
    # and they do vary by about the paper's spans (0.2 and 0.5 deg)
    assert 0.1 < np.ptp(caster) < 0.3 and 0.35 < np.ptp(kingpin) < 0.8
