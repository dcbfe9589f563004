"""Fixed-step RK4 against scipy's solve_ivp and its 4th-order convergence."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rig_sim.engine.integrator import advance, integrate, rk4_step
from rig_sim.model.corner import MacphersonCorner
from rig_sim.model.params import load_vehicle


def _input(t):
    return 0.01 * np.sin(2 * np.pi * 1.3 * t) + 0.004 * np.sin(2 * np.pi * 9.0 * t)


def test_rk4_matches_solve_ivp_on_the_paper_corner():
    corner = MacphersonCorner(load_vehicle().front)
    dt = 0.001
    t = np.arange(401) * dt
    u = _input(t)
    x = integrate(corner.derivatives, np.zeros(4), u, dt)

    def rhs(tt, xx):  # the same input law the integrator sees: linear between samples
        k = min(int(tt / dt), t.size - 2)
        w = tt / dt - k
        return corner.derivatives(xx, (1 - w) * u[k] + w * u[k + 1])

    # DOP853 with steps no longer than one sample, so it never straddles an input kink blindly
    ref = solve_ivp(rhs, (0, t[-1]), np.zeros(4), t_eval=t, rtol=1e-11, atol=1e-13, method="DOP853", max_step=dt)
    scale = np.abs(ref.y).max(axis=1, keepdims=True)
    assert np.max(np.abs(x - ref.y) / scale) < 2e-6


def test_rk4_fourth_order_convergence():
    lam = np.array([[0.0, 1.0], [-400.0, -4.0]])

    def f(x, u):
        return lam @ x + np.array([0.0, u])

    exact = None
    errs = []
    for dt in (0.002, 0.001, 0.0005):
        n = int(round(1.0 / dt)) + 1
        x = integrate(f, np.array([1.0, 0.0]), np.zeros(n), dt)[:, -1]
        if exact is None:
            from scipy.linalg import expm

            exact = expm(lam * 1.0) @ np.array([1.0, 0.0])
        errs.append(np.abs(x - exact).max())
    assert errs[0] / errs[1] == pytest.approx(16.0, rel=0.15)
    assert errs[1] / errs[2] == pytest.approx(16.0, rel=0.1)


def test_substeps_and_batch_shapes():
    def f(x, u):
        return np.stack([x[1], -100.0 * x[0] - x[1] + u])

    x1 = advance(f, np.zeros((2, 3)), 0.0, 1.0, 0.01, substeps=4)
    x2 = np.zeros((2, 3))
    for j in range(4):
        x2 = rk4_step(f, x2, j / 4, (j + 1) / 4, 0.0025)
    np.testing.assert_allclose(x1, x2, rtol=1e-15, atol=1e-18)
    assert x1.shape == (2, 3)
