"""Tests of analysis.stats: correlation / regression sensitivity measures."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats as st

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from analysis import stats as S

B = np.array([3.0, -2.0, 0.5, 0.0])
LO = np.array([0.0, 1.0, -2.0, 5.0])
HI = np.array([1.0, 3.0, 2.0, 6.0])
SIG_EPS = 0.8


def linear_sample(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.uniform(LO, HI, size=(n, 4))
    return X, X @ B + SIG_EPS * rng.normal(size=n)


def analytic_pcc() -> np.ndarray:
    """PCC_i = b_i sigma_i / sqrt(sum b_j^2 sigma_j^2 + sigma_eps^2) for independent inputs (= SRC_i)."""
    sd = (HI - LO) / np.sqrt(12.0)
    return B * sd / np.sqrt(np.sum((B * sd) ** 2) + SIG_EPS**2)


def test_pcc_equals_scipy_pearsonr() -> None:
    rng = np.random.default_rng(7)
    X = rng.normal(size=(257, 5))
    Y = np.column_stack([X @ rng.normal(size=5) + rng.normal(size=257), np.exp(X[:, 0]) + 0.1 * X[:, 3]])
    t = S.pcc(X, Y)
    for i in range(Y.shape[1]):
        for j in range(X.shape[1]):
            ref = st.pearsonr(X[:, j], Y[:, i])
            ci = ref.confidence_interval(0.95)
            assert t.r[i, j] == pytest.approx(ref.statistic, abs=1e-12)
            assert t.lo[i, j] == pytest.approx(ci.low, abs=1e-12)
            assert t.hi[i, j] == pytest.approx(ci.high, abs=1e-12)
            assert t.p[i, j] == pytest.approx(ref.pvalue, rel=1e-8, abs=1e-300)


def test_spearman_equals_scipy() -> None:
    rng = np.random.default_rng(3)
    X = rng.normal(size=(100, 3))
    X[:10, 0] = 0.0  # ties
    Y = X[:, :1] ** 3 + rng.normal(size=(100, 1))
    t = S.spearman(X, Y)
    for j in range(3):
        ref = st.spearmanr(X[:, j], Y[:, 0])
        assert t.r[0, j] == pytest.approx(ref.statistic, abs=1e-12)
        assert t.p[0, j] == pytest.approx(ref.pvalue, rel=1e-8)


def test_linear_model_pcc_and_src_match_analytic_within_ci() -> None:
    X, y = linear_sample(2000, seed=11)
    ref = analytic_pcc()
    conf = 1 - 0.01 / 8  # Bonferroni: all 8 intervals (4 PCC + 4 SRC) cover jointly with probability >= 99 %
    t = S.pcc(X, y, ["x1", "x2", "x3", "x4"], ["y"], conf=conf)
    assert np.all((t.lo[0] <= ref) & (ref <= t.hi[0])), (t.r, ref)
    r = S.src(X, y, conf=conf, n_boot=2000, seed=1)
    assert np.all((r.lo[0] <= ref) & (ref <= r.hi[0])), (r.coef, ref)
    r2_true = np.sum(ref**2)
    assert r.r2_lo[0] <= r2_true <= r.r2_hi[0]
    # R^2 = SRC' C SRC with C the sample input correlation (= sum SRC^2 for exactly uncorrelated inputs)
    C = np.corrcoef(X, rowvar=False)
    assert r.coef[0] @ C @ r.coef[0] == pytest.approx(r.r2[0], abs=1e-10)


def test_pcc_ci_coverage_is_nominal() -> None:
    """Over 300 replications the 95 % Fisher-z interval covers the analytic PCC ~95 % of the time."""
    ref = analytic_pcc()
    hits = np.zeros(4)
    reps = 300
    for s in range(reps):
        X, y = linear_sample(200, seed=1000 + s)
        t = S.pcc(X, y)
        hits += (t.lo[0] <= ref) & (ref <= t.hi[0])
    cover = hits / reps
    assert np.all((cover > 0.91) & (cover < 0.985)), cover


def test_src_bootstrap_is_seeded_and_vectorised_consistent() -> None:
    X, y = linear_sample(300, seed=5)
    a = S.src(X, y, n_boot=200, seed=42)
    b = S.src(X, y, n_boot=200, seed=42)
    np.testing.assert_array_equal(a.lo, b.lo)
    # point estimate equals ordinary least squares on standardised data
    Xs = (X - X.mean(0)) / X.std(0)
    ys = (y - y.mean()) / y.std()
    beta, *_ = np.linalg.lstsq(Xs, ys, rcond=None)
    np.testing.assert_allclose(a.coef[0], beta, atol=1e-10)


def test_srrc_and_prcc_on_monotone_model() -> None:
    rng = np.random.default_rng(2)
    X = rng.uniform(size=(1000, 3))
    y = np.exp(4 * X[:, 0]) - 3 * X[:, 1] ** 3 + 0.01 * rng.normal(size=1000)
    srrc = S.srrc(X, y, n_boot=200)
    srcr = S.src(X, y, n_boot=200)
    assert srrc.r2[0] > srcr.r2[0]  # the rank model captures the monotone non-linearity better
    p = S.prcc(X, y)
    assert p.r[0, 0] > 0.9 and p.r[0, 1] < -0.5 and abs(p.r[0, 2]) < 0.1
    assert p.lo[0, 2] < 0 < p.hi[0, 2]


def test_prcc_equals_partial_correlation_of_ranks() -> None:
    rng = np.random.default_rng(9)
    X = rng.normal(size=(150, 4))
    y = X @ [1.0, 0.5, -0.2, 0.0] + rng.normal(size=150)
    R = st.rankdata(np.column_stack([X, y]), axis=0)
    P = np.linalg.inv(np.corrcoef(R, rowvar=False))
    ref = -P[:4, 4] / np.sqrt(np.diag(P)[:4] * P[4, 4])
    np.testing.assert_allclose(S.prcc(X, y).r[0], ref, atol=1e-12)


def test_input_correlation_and_importance() -> None:
    rng = np.random.default_rng(4)
    X = rng.uniform(size=(500, 3))
    m = S.input_correlation(X, ["a", "b", "c"])
    np.testing.assert_allclose(m.r, np.corrcoef(X, rowvar=False), atol=1e-12)
    assert m.max_offdiag < m.null_bound * 1.5
    assert S.null_correlation_bound(1000) == pytest.approx(0.062, abs=0.001)
    Y = np.column_stack([X @ [1.0, -3.0, 0.1], X @ [2.0, 0.0, -0.1]])
    t = S.pcc(X, Y, ["a", "b", "c"], ["y1", "y2"])
    imp = S.importance(t)
    np.testing.assert_allclose(imp.overall, np.abs(t.r).sum(axis=0))
    assert imp.overall_rank[-1] == "c"
    assert imp.per_output_rank["y1"][0] == "b"
    md = imp.to_table().to_markdown()
    assert "Overall" in md and md.count("\n") > 6


def test_table_exports() -> None:
    X, y = linear_sample(50, seed=1)
    t = S.pcc(X, y, list("abcd"), ["y"])
    csv = t.to_table(long=True).to_csv()
    assert csv.splitlines()[0] == "output,input,pearson,ci95_lo,ci95_hi,p_value"
    assert len(csv.splitlines()) == 5
    assert "<table>" in t.to_table().to_html()


def test_rejects_bad_input() -> None:
    with pytest.raises(ValueError):
        S.pcc(np.ones((10, 2)), np.ones((9, 1)))
    with pytest.raises(ValueError):
        S.pcc(np.full((10, 2), np.nan), np.ones((10, 1)))


def test_drop_nonfinite() -> None:
    X = np.arange(12.0).reshape(6, 2)
    Y = np.ones((6, 1))
    Y[2, 0] = np.nan
    X[4, 1] = np.inf
    Xk, Yk, keep = S.drop_nonfinite(X, Y)
    assert Xk.shape == (4, 2) and Yk.shape == (4, 1) and list(np.flatnonzero(~keep)) == [2, 4]


def test_road_pcc_spread_and_ranking_stability() -> None:
    """Per-road PCC equals the single-road PCC; the spread across roads is the SD / min-max of those; identical
    roads have zero spread and a ranking that every road shares; a weak input's rank is unstable."""
    from analysis import paper as P

    rng = np.random.default_rng(3)
    n = 400
    X = rng.random((n, 3))
    base = 2.0 * X[:, 0] + 0.3 * X[:, 1]
    roads = [np.column_stack([base + rng.normal(0, 0.5, n), X[:, 2] + rng.normal(0, 1.0, n)]) for _ in range(4)]
    t = S.road_pcc(X, roads, ["a", "b", "c"], ["y1", "y2"], B=300, seed=1)
    for r in range(4):
        assert np.allclose(t.r[r], S.pcc(X, roads[r]).r, atol=1e-12)
    assert np.allclose(t.sd, t.r.std(axis=0, ddof=1)) and np.all(t.sd > 0)
    tab = t.to_table()
    assert len(tab.rows) == 6 and tab.rows[0][2] == pytest.approx(t.r[:, 0, 0].mean())
    rank = t.ranking_table()
    assert rank.rows[0][0] == "a" and rank.rows[0][4] == 1.0 and rank.rows[0][5] > 0.95
    same = S.road_pcc(X, [roads[0]] * 3, B=50)
    assert np.all(same.sd < 1e-15) and np.all(same.r[0] == same.r[2])
    with pytest.raises(ValueError):
        S.road_pcc(X[:10], roads)
    cmp = P.compare_roads(t)  # names do not match the paper's: every row n/a, no crash
    assert len(cmp.rows) == 40


def test_src_bootstrap_survives_resamples_with_collinear_rows():
    """n = 10 runs, k = 8 inputs: many bootstrap resamples repeat rows and are singular; they are left out of
    the CI (NaN), the fit itself stands (was: LinAlgError 'Singular matrix' from the whole report)."""
    from analysis.stats import src

    rng = np.random.default_rng(0)
    X = rng.random((10, 8))
    Y = X @ rng.random((8, 2)) + 0.1 * rng.random((10, 2))
    t = src(X, Y, n_boot=200)
    assert np.all(np.isfinite(t.coef)) and np.all(np.isfinite(t.lo)) and np.all(t.lo <= t.hi)


def test_resample_ranks_equal_scipy_rankdata_with_ties():
    """The SRRC bootstrap's ranks (counts per distinct value) are rankdata's average ranks bit for bit, also with
    the ties every resample with replacement has and with tied original values; NaN falls back to rankdata."""
    from analysis.stats import _resample_ranks

    rng = np.random.default_rng(5)
    for A in (rng.random((400, 6)), np.round(rng.random((200, 3)) * 4), rng.random((30, 2))):
        idx = rng.integers(0, A.shape[0], (40, A.shape[0]))
        np.testing.assert_array_equal(_resample_ranks(A, idx), st.rankdata(A[idx], axis=1).astype(float))
    A = rng.random((20, 2))
    A[3, 1] = np.nan
    idx = rng.integers(0, 20, (5, 20))
    np.testing.assert_array_equal(_resample_ranks(A, idx), st.rankdata(A[idx], axis=1).astype(float))
