"""Tests of analysis.sobol: Sobol indices through SALib and convergence helpers."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from analysis import sobol as so

PROBLEM = so.make_problem(["x1", "x2", "x3"], [[-np.pi, np.pi]] * 3)


def test_ishigami_analytic_values() -> None:
    s1, stt = so.ishigami_analytic()
    np.testing.assert_allclose(s1, [0.3139, 0.4424, 0.0], atol=1e-4)
    np.testing.assert_allclose(stt, [0.5576, 0.4424, 0.2437], atol=1e-4)


def test_ishigami_indices_within_bootstrap_interval() -> None:
    N = 2**11  # 16384 model runs: 95 % half-widths ~0.02-0.06, narrower than the gaps between the three ST
    X = so.sample(PROBLEM, N, seed=1)
    assert X.shape == (so.design_size(PROBLEM, N), 3)
    res = so.analyze(PROBLEM, so.ishigami(X), seed=1, names_out=["ishigami"])
    s1, stt = so.ishigami_analytic()
    assert np.all(np.abs(res.S1[0] - s1) <= res.S1_conf[0]), (res.S1, res.S1_conf)
    assert np.all(np.abs(res.ST[0] - stt) <= res.ST_conf[0]), (res.ST, res.ST_conf)
    assert res.S1_conf[0].max() < 0.07 and res.ST_conf[0].max() < 0.07  # an interval that can tell them apart
    assert res.ranking("ST")["ishigami"] == ["x1", "x2", "x3"]
    assert len(res.to_table().rows) == 3


def test_analyze_is_deterministic_with_seed_zero() -> None:
    X = so.sample(PROBLEM, 256, seed=0)
    y = so.ishigami(X)
    a = so.analyze(PROBLEM, y, seed=0, num_resamples=100)
    b = so.analyze(PROBLEM, y, seed=0, num_resamples=100)
    np.testing.assert_array_equal(a.S1_conf, b.S1_conf)


def test_convergence_shrinks_ci_and_matches_precomputed() -> None:
    Ns = [64, 256, 1024, 4096]
    c = so.convergence(PROBLEM, so.ishigami, Ns, seed=2, num_resamples=200)
    w = c.ST_conf[:, 0, :].max(axis=1)
    assert w[-1] < w[0] / 3
    Y = so.ishigami(so.sample(PROBLEM, 4096, seed=2))
    c2 = so.convergence(PROBLEM, Y, Ns, seed=2, num_resamples=200)
    np.testing.assert_allclose(c.S1, c2.S1)
    assert c.converged_N(tol=0.05)["y0"] in (1024, 4096)


def test_pcc_convergence() -> None:
    rng = np.random.default_rng(0)
    X = rng.uniform(size=(2000, 2))
    Y = X @ [1.0, 0.2] + 0.1 * rng.normal(size=2000)
    c = so.pcc_convergence(X, Y, [20, 200, 2000])
    w = c.width[:, 0, :]
    assert np.all(np.diff(w, axis=0) < 0)
    # Fisher-z width scales ~ 1/sqrt(N): 100x the runs, about 1/10 the width
    assert w[-1, 1] / w[0, 1] == pytest.approx(np.sqrt(17 / 1997), rel=0.4)
    assert 1500 < c.required_N(0.05) < 1600


def test_bad_inputs() -> None:
    with pytest.raises(ValueError):
        so.sample(PROBLEM, 100)
    with pytest.raises(ValueError):
        so.analyze(PROBLEM, np.ones(7))
    with pytest.raises(ValueError):
        so.make_problem(["a"], [[1.0, 0.0]])
