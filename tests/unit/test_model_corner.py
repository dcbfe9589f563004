"""The paper's Macpherson corner: equilibrium, energy, Lagrange re-derivation, linearisation, batches."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rig_sim.model.corner import MacphersonCorner
from rig_sim.model.params import CornerParams, load_vehicle

# Table 3 ranges of the paper (Monte Carlo bounds); alpha, theta0 as Table 1 plus a margin
RANGES = {"ks": (25000, 35000), "cs": (1350, 5500), "ms": (300, 350), "mu": (20, 25), "A": (0.6, 0.7),
          "B": (0.27, 0.37), "C": (0.3, 0.4), "kt": (1.9e5, 2.3e5), "alpha": (np.radians(70), np.radians(78)),
          "theta0": (np.radians(-5), np.radians(8))}


def random_params(rng: np.random.Generator, n: int) -> list[CornerParams]:
    return [CornerParams(**{k: float(rng.uniform(*r)) for k, r in RANGES.items()}) for _ in range(n)]


def fd_jacobian(f, x0: np.ndarray, h: float = 1e-6) -> np.ndarray:
    cols = []
    for k in range(len(x0)):
        e = np.zeros_like(x0)
        e[k] = h
        cols.append((f(x0 + e) - f(x0 - e)) / (2 * h))
    return np.array(cols).T


def test_equilibrium_residual_zero_random_sets():
    rng = np.random.default_rng(1)
    for p in random_params(rng, 200):
        c = MacphersonCorner(p)
        assert np.all(c.derivatives(np.zeros(4), 0.0) == 0.0)
        out = c.outputs(np.zeros(4), 0.0)
        for key in ("zu", "strut_length_change", "d", "zs_ddot", "zu_ddot", "theta_ddot", "tyre_force"):
            assert out[key] == pytest.approx(0.0, abs=1e-15), key


def test_static_post_offset_is_an_equilibrium():
    """Raising the post and the whole corner by the same height leaves everything at rest."""
    c = MacphersonCorner(load_vehicle().front)
    assert np.allclose(c.derivatives(np.array([0.0125, 0, 0, 0]), 0.0125), 0.0, atol=1e-12)


def test_matches_symbolic_lagrange_derivation():
    from rig_sim.model.derive import SYMBOLS, derive  # sympy: imported by the tests that use it, not at collection

    rng = np.random.default_rng(2)
    acc = derive()["acc"]
    energy = derive()["energy"]
    for p in random_params(rng, 30):
        c = MacphersonCorner(p)
        pv = [float(getattr(p, s)) for s in SYMBOLS]
        for _ in range(5):
            x = rng.normal(size=4) * np.array([0.03, 0.5, 0.1, 3.0])
            zr = float(rng.normal() * 0.02)
            xd = c.derivatives(x, zr)
            a1, a2 = acc(*x, zr, *pv)
            assert xd[1] == pytest.approx(a1, rel=1e-10, abs=1e-9)
            assert xd[3] == pytest.approx(a2, rel=1e-10, abs=1e-9)
            assert c.energy(x, zr) == pytest.approx(energy(*x, zr, *pv), rel=1e-10)


def test_analytic_linearisation_equals_fd_and_symbolic():
    from rig_sim.model.derive import SYMBOLS, derive  # sympy: imported by the tests that use it, not at collection

    rng = np.random.default_rng(3)
    jac = derive()["jac"]
    for p in [load_vehicle().front, *random_params(rng, 20)]:
        c = MacphersonCorner(p)
        A, B = c.linearise()
        Afd = fd_jacobian(lambda x, c=c: c.derivatives(x, 0.0), np.zeros(4))
        Bfd = (c.derivatives(np.zeros(4), 1e-6) - c.derivatives(np.zeros(4), -1e-6)) / 2e-6
        assert np.allclose(A, Afd, rtol=1e-6, atol=1e-6 * np.abs(A).max())
        assert np.allclose(B, Bfd, rtol=1e-6, atol=1e-6 * np.abs(B).max())
        As, Bs = jac(*(float(getattr(p, s)) for s in SYMBOLS))
        assert np.allclose(A, np.array(As, dtype=float), rtol=1e-10, atol=1e-12)
        assert np.allclose(B, np.array(Bs, dtype=float).ravel(), rtol=1e-10, atol=1e-12)


def test_paper_eq28_B_vector():
    """Eq. 28 (signs restored): B2 = kt sin^2(theta0) / (ms + mu sin^2 theta0), B4 = ms kt cos(theta0)/(mu C D)."""
    p = load_vehicle().front
    _, B = MacphersonCorner(p).linearise()
    s0, c0 = np.sin(p.theta0), np.cos(p.theta0)
    assert B[1] == pytest.approx(p.kt * p.C * s0**2 / (p.ms * p.C + p.mu * p.C * s0**2))
    assert B[3] == pytest.approx(p.ms * p.kt * p.C * c0 / (p.ms * p.mu * p.C**2 + p.mu**2 * p.C**2 * s0**2))


def test_undamped_energy_conserved():
    p = load_vehicle().front.replace(cs=0.0)
    c = MacphersonCorner(p)
    x0 = np.array([0.02, 0.0, -0.06, 0.0])  # large: 20 mm body, -3.4 deg arm
    sol = solve_ivp(lambda t, x: c.derivatives(x, 0.0), (0.0, 5.0), x0, method="DOP853", rtol=1e-12,
                    atol=1e-14, dense_output=True)
    t = np.linspace(0, 5, 2001)
    E = c.energy(sol.sol(t), 0.0)
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-9
    # and it really moves through the nonlinearity (not a trivial check)
    assert np.ptp(sol.sol(t)[2]) > 0.1


def test_damped_energy_decreases():
    c = MacphersonCorner(load_vehicle().front)
    sol = solve_ivp(lambda t, x: c.derivatives(x, 0.0), (0.0, 3.0), np.array([0.02, 0, -0.05, 0]),
                    method="DOP853", rtol=1e-10, atol=1e-13, dense_output=True)
    E = c.energy(sol.sol(np.linspace(0, 3, 3001)), 0.0)
    assert np.all(np.diff(E) <= 1e-12 * E[0]) and E[-1] < 0.05 * E[0]


def test_vectorised_equals_scalar():
    rng = np.random.default_rng(4)
    plist = random_params(rng, 64)
    batch = MacphersonCorner(CornerParams.stack(plist))
    X = rng.normal(size=(4, 64)) * np.array([[0.03], [0.5], [0.1], [3.0]])
    zr = rng.normal(size=64) * 0.01
    Xd = batch.derivatives(X, zr)
    outs = batch.outputs(X, zr)
    Ab, Bb = batch.linearise()
    for i, p in enumerate(plist):
        c = MacphersonCorner(p)
        assert np.allclose(Xd[:, i], c.derivatives(X[:, i], float(zr[i])), rtol=1e-12, atol=1e-12)
        oi = c.outputs(X[:, i], float(zr[i]))
        for k, val in oi.items():
            assert outs[k][i] == pytest.approx(val, rel=1e-12, abs=1e-12), k
        A, B = c.linearise()
        assert np.allclose(Ab[i], A, rtol=1e-12) and np.allclose(Bb[i], B, rtol=1e-12)
    # a batch of states for one parameter set
    c = MacphersonCorner(plist[0])
    assert np.allclose(c.derivatives(X, zr)[:, 5], c.derivatives(X[:, 5], float(zr[5])), rtol=1e-12, atol=1e-12)


def test_outputs_kinematically_consistent():
    """zu_ddot and strut rate agree with numerical differentiation along a trajectory."""
    c = MacphersonCorner(load_vehicle().front)
    sol = solve_ivp(lambda t, x: c.derivatives(x, 0.01), (0.0, 0.5), np.zeros(4), method="DOP853", rtol=1e-11,
                    atol=1e-14, dense_output=True)
    t = np.linspace(0.1, 0.4, 3001)
    o = c.outputs(sol.sol(t), np.full(t.shape, 0.01))
    dt = t[1] - t[0]
    zu_dd = np.gradient(np.gradient(o["zu"], dt), dt)
    assert np.allclose(zu_dd[5:-5], o["zu_ddot"][5:-5], atol=2e-3 * np.abs(o["zu_ddot"]).max())
    assert np.allclose(np.gradient(o["strut_length_change"], dt)[5:-5], o["strut_length_rate"][5:-5],
                       atol=1e-3 * np.abs(o["strut_length_rate"]).max())
    assert np.allclose(np.gradient(o["d"], dt)[5:-5], o["v"][5:-5], atol=1e-3 * np.abs(o["v"]).max())
    assert np.allclose(o["d"], o["zs"] - o["zu"])


def test_bump_shortens_strut_and_raises_wheel():
    c = MacphersonCorner(load_vehicle().front)
    o = c.outputs(np.array([0.0, 0.0, 0.02, 0.0]), 0.0)
    assert o["strut_length_change"] < 0 and o["zu"] > 0 and o["d"] < 0
    kp = c.key_points(np.array([0.0, 0, 0.02, 0]))
    assert kp["zq"] == pytest.approx(o["zu"]) and kp["zp"] > 0
    assert c.motion_ratio == pytest.approx(0.8333, abs=1e-3)
