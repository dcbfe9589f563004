"""The geometry corner and the classic quarter car agree on modes and transmissibility (paper Fig. 9)."""

from __future__ import annotations

import numpy as np
import pytest

from rig_sim.model.corner import MacphersonCorner
from rig_sim.model.linear import frequency_response, modes
from rig_sim.model.params import load_vehicle
from rig_sim.model.quarter_car import QuarterCar
from tests.unit.test_model_corner import random_params


def test_quarter_car_equivalent_rates():
    c = MacphersonCorner(load_vehicle().front)
    q = QuarterCar.from_corner(c)
    assert q.k == pytest.approx(30000 * c.motion_ratio**2) and q.c == pytest.approx(1350 * c.motion_ratio**2)
    assert 20000 < q.k < 22000  # MR = 0.833 for Table 1 geometry


@pytest.mark.parametrize("seed", range(5))
def test_geometry_modes_agree_with_quarter_car(seed):
    p = load_vehicle().front if seed == 0 else random_params(np.random.default_rng(seed), 1)[0]
    c = MacphersonCorner(p)
    mg = modes(c.linearise()[0])
    mq = modes(QuarterCar.from_corner(c).linearise()[0])
    assert len(mg) == len(mq) == 2
    for a, b in zip(mg, mq):
        # the only difference: the wheel's lateral motion adds mu tan^2(theta0) to the wheel-hop mass
        assert a.fn == pytest.approx(b.fn, rel=0.01)
        assert a.zeta == pytest.approx(b.zeta, rel=0.02)
    assert 1.0 < mg[0].fn < 1.6 and 10 < mg[1].fn < 20


def test_transmissibility_agrees_with_quarter_car():
    c = MacphersonCorner(load_vehicle().front)
    q = QuarterCar.from_corner(c)
    f = np.linspace(0.1, 25, 500)
    Hg = frequency_response(*c.linearise(), *c.output_matrix(("zs", "zs_ddot")), f)
    Hq = frequency_response(*q.linearise(), *q.output_matrix(("zs", "zs_ddot")), f)
    assert np.allclose(np.abs(Hg), np.abs(Hq), rtol=0.03, atol=0.003 * np.abs(Hq).max(axis=1, keepdims=True))
    assert abs(Hg[0, 0]) == pytest.approx(1.0, rel=0.02)  # body follows a slow road


def test_quarter_car_derivatives_linear():
    q = QuarterCar.from_linear(load_vehicle().rear)
    A, B = q.linearise()
    x = np.array([0.01, 0.1, -0.004, 0.3])
    assert np.allclose(q.derivatives(x, 0.002), A @ x + B * 0.002)
    X = np.stack([x, 2 * x], axis=1)
    assert np.allclose(q.derivatives(X, np.array([0.002, 0.004])), 2 * 0 + np.stack([A @ x + B * 0.002,
                                                                                        2 * (A @ x + B * 0.002)], 1))
