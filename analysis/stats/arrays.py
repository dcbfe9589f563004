"""Checks and shared pieces of the statistics over sample matrices ``X`` (n runs x k inputs) and ``Y`` (n runs x m
outputs): shape and finiteness checks, column names, ranks, Pearson r of every pair, its t-test p-value and
Fisher-z interval."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import stats as _st


def _as_2d(a: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ValueError(f"{name} must be 1-D or 2-D (runs x variables), got shape {a.shape}")
    return a


def _names(names: Sequence[str] | None, n: int, prefix: str) -> list[str]:
    if names is None:
        return [f"{prefix}{i}" for i in range(n)]
    names = list(names)
    if len(names) != n:
        raise ValueError(f"{len(names)} names given for {n} columns")
    return names


def _check(X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    X = _as_2d(X, "X")
    Y = _as_2d(Y, "Y")
    if X.shape[0] != Y.shape[0]:
        raise ValueError(f"X has {X.shape[0]} rows but Y has {Y.shape[0]}")
    if X.shape[0] < 4:
        raise ValueError("need at least 4 runs")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(Y))):
        raise ValueError("X and Y must be finite (drop failed runs before calling)")
    return X, Y


def drop_nonfinite(X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Remove runs (rows) with any non-finite input or output (e.g. failed simulations).

    Returns ``(X_kept, Y_kept, kept_mask)``; report ``(~kept_mask).sum()`` alongside the results, since dropping
    runs that failed for particular input values biases the sample.
    """
    X = _as_2d(X, "X")
    Y = _as_2d(Y, "Y")
    keep = np.all(np.isfinite(X), axis=1) & np.all(np.isfinite(Y), axis=1)
    return X[keep], Y[keep], keep


def rank_columns(A: np.ndarray) -> np.ndarray:
    """Column-wise ranks (1..n, ties get their average rank), as float."""
    return _st.rankdata(_as_2d(A, "A"), axis=0).astype(float)


def _corr_xy(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Pearson correlation of every column of Y with every column of X: shape (m, k)."""
    Xc = X - X.mean(axis=0)
    Yc = Y - Y.mean(axis=0)
    sx = np.sqrt(np.einsum("ij,ij->j", Xc, Xc))
    sy = np.sqrt(np.einsum("ij,ij->j", Yc, Yc))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = (Yc.T @ Xc) / np.outer(sy, sx)
    return np.clip(r, -1.0, 1.0)


def _t_pvalue(r: np.ndarray, dof: int) -> np.ndarray:
    """Two-sided p-value of H0: rho = 0 from t = r sqrt(dof / (1 - r^2)) with ``dof`` degrees of freedom."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = r * np.sqrt(dof / ((1.0 - r) * (1.0 + r)))
    p = 2.0 * _st.t.sf(np.abs(t), dof)
    return np.where(np.abs(r) >= 1.0, 0.0, p)


def _fisher_ci(r: np.ndarray, se: float, conf: float) -> tuple[np.ndarray, np.ndarray]:
    z = np.arctanh(np.clip(r, -1 + 1e-16, 1 - 1e-16))
    q = _st.norm.ppf(0.5 + conf / 2.0)
    return np.tanh(z - q * se), np.tanh(z + q * se)


def null_correlation_bound(n: int, conf: float = 0.95) -> float:
    """|r| below which a sample correlation of n independent pairs is not significant at ``conf`` (t-test).

    Useful for input-input matrices: with independent sampling, off-diagonal |r| up to about 2/sqrt(n) is noise.
    """
    tq = _st.t.ppf(0.5 + conf / 2.0, n - 2)
    return float(tq / np.sqrt(n - 2 + tq**2))

