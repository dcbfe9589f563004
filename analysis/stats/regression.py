"""Standardised (rank) regression coefficients (paper Eqs 41-42) with the model R^2 and seeded, vectorised
bootstrap percentile CIs."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as _st

from .arrays import _check, _names, rank_columns
from .table import Table


@dataclass
class RegressionTable:
    """Standardised regression coefficients (SRC, or SRRC on ranks) with bootstrap CIs and R^2.

    ``coef``, ``lo``, ``hi``: (n_outputs, n_inputs); ``r2``, ``r2_lo``, ``r2_hi``: (n_outputs,).
    """

    method: str
    names_in: list[str]
    names_out: list[str]
    coef: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    r2: np.ndarray
    r2_lo: np.ndarray
    r2_hi: np.ndarray
    n: int
    conf: float
    n_boot: int
    seed: int | None

    def ranking(self) -> dict[str, list[str]]:
        """Per output, inputs sorted by decreasing |coefficient|."""
        return {o: [self.names_in[j] for j in np.argsort(-np.abs(self.coef[i]), kind="stable")]
                for i, o in enumerate(self.names_out)}

    def to_table(self, long: bool = False) -> Table:
        """Wide ("coef [lo, hi]" cells plus R^2) or long numeric table."""
        lvl = round(self.conf * 100)
        title = (f"{self.method} (n = {self.n}, {lvl} % bootstrap percentile CI, B = {self.n_boot}, "
                 f"seed = {self.seed})")
        if long:
            rows = [[o, i, float(self.coef[a, b]), float(self.lo[a, b]), float(self.hi[a, b]), float(self.r2[a])]
                    for a, o in enumerate(self.names_out) for b, i in enumerate(self.names_in)]
            return Table(["output", "input", self.method, f"ci{lvl}_lo", f"ci{lvl}_hi", "R2"], rows, title)
        rows = []
        for a, o in enumerate(self.names_out):
            rows.append([o] + [f"{self.coef[a, b]:+.3f} [{self.lo[a, b]:+.3f}, {self.hi[a, b]:+.3f}]"
                               for b in range(len(self.names_in))]
                        + [f"{self.r2[a]:.3f} [{self.r2_lo[a]:.3f}, {self.r2_hi[a]:.3f}]"])
        return Table([f"{self.method} \\ input", *self.names_in, "R2"], rows, title)


def _src_batch(Xb: np.ndarray, Yb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batched SRC: Xb (B, n, k), Yb (B, n, m) -> coef (B, m, k), r2 (B, m)."""
    Xs = Xb - Xb.mean(axis=1, keepdims=True)
    Ys = Yb - Yb.mean(axis=1, keepdims=True)
    sx = np.sqrt(np.einsum("bnk,bnk->bk", Xs, Xs))
    sy = np.sqrt(np.einsum("bnm,bnm->bm", Ys, Ys))
    Xs = Xs / sx[:, None, :]
    Ys = Ys / sy[:, None, :]
    XtX = np.einsum("bnk,bnl->bkl", Xs, Xs)  # correlation matrices of inputs
    XtY = np.einsum("bnk,bnm->bkm", Xs, Ys)  # input-output correlations
    try:
        beta = np.linalg.solve(XtX, XtY)  # (B, k, m)
    except np.linalg.LinAlgError:  # a resample with collinear (e.g. repeated) rows: that one is NaN, not an error
        beta = np.full(XtY.shape, np.nan)
        for b in range(XtX.shape[0]):
            try:
                beta[b] = np.linalg.solve(XtX[b], XtY[b])
            except np.linalg.LinAlgError:
                pass
    r2 = np.einsum("bkm,bkm->bm", beta, XtY)  # R^2 = r_xy' C^-1 r_xy for standardised variables
    return np.swapaxes(beta, 1, 2), r2


def _resample_ranks(A: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Ranks along axis 1 of the resamples ``A[idx]`` (``idx`` (b, n) row indices; ties: average rank), the values
    of ``scipy.stats.rankdata(A[idx], axis=1)`` bit for bit (half-integers, exact in float64), from counts of the
    resampled rows per distinct value instead of a sort per resample (5x faster for B = 1000, n = 1000)."""
    if not np.all(np.isfinite(A)):
        return _st.rankdata(A[idx], axis=1).astype(float)
    b, n = idx.shape
    out = np.empty((b, n, A.shape[1]))
    for c in range(A.shape[1]):
        _u, inv = np.unique(A[:, c], return_inverse=True)  # dense id of each original row's value, in value order
        nu = _u.size
        flat = (inv[idx] + np.arange(b)[:, None] * nu).ravel()  # (resample, dense id) -> one index
        counts = np.bincount(flat, minlength=b * nu).reshape(b, nu)
        cum = np.cumsum(counts, axis=1)  # resampled values <= each distinct value
        less = cum - counts  # resampled values < it
        # rankdata's average: 0.5 * (count[dense] + count[dense - 1] + 1) with count the cumulative count
        out[:, :, c] = (0.5 * (cum.ravel()[flat] + less.ravel()[flat] + 1)).reshape(b, n)
    return out


def _regression(X: np.ndarray, Y: np.ndarray, names_in, names_out, conf: float, n_boot: int, seed: int | None,
                ranks: bool, chunk: int = 64) -> RegressionTable:
    X, Y = _check(X, Y)
    n, k = X.shape
    if n <= k + 1:
        raise ValueError(f"regression needs n > k + 1 runs (n = {n}, k = {k})")
    if ranks:
        coef, r2 = _src_batch(rank_columns(X)[None], rank_columns(Y)[None])
    else:
        coef, r2 = _src_batch(X[None], Y[None])
    coef, r2 = coef[0], r2[0]
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(n_boot, n))
    bc, br = [], []
    for s in range(0, n_boot, chunk):
        ii = idx[s:s + chunk]
        Xb, Yb = X[ii], Y[ii]
        if ranks:  # re-rank inside each resample (ranks are a property of the resample)
            Xb = _resample_ranks(X, ii)
            Yb = _resample_ranks(Y, ii)
        c, r = _src_batch(Xb, Yb)
        bc.append(c)
        br.append(r)
    bcoef = np.concatenate(bc)
    br2 = np.concatenate(br)
    a = (1.0 - conf) / 2.0
    lo, hi = np.nanquantile(bcoef, [a, 1 - a], axis=0)
    r2lo, r2hi = np.nanquantile(br2, [a, 1 - a], axis=0)
    return RegressionTable("srrc" if ranks else "src", _names(names_in, k, "x"), _names(names_out, Y.shape[1], "y"),
                           coef, lo, hi, r2, r2lo, r2hi, n, conf, n_boot, seed)


def src(X: np.ndarray, Y: np.ndarray, names_in: Sequence[str] | None = None, names_out: Sequence[str] | None = None,
        conf: float = 0.95, n_boot: int = 1000, seed: int | None = 0) -> RegressionTable:
    """Standardised regression coefficients SRC_j = beta_j sigma_Xj / sigma_Y of the least-squares linear model
    (paper Eq 42) and its coefficient of determination R^2 (Eq 41), with bootstrap percentile CIs.

    For independent inputs SRC_j^2 is the share of Var(Y) explained linearly by X_j and sum SRC^2 = R^2.
    """
    return _regression(X, Y, names_in, names_out, conf, n_boot, seed, ranks=False)


def srrc(X: np.ndarray, Y: np.ndarray, names_in: Sequence[str] | None = None, names_out: Sequence[str] | None = None,
         conf: float = 0.95, n_boot: int = 1000, seed: int | None = 0) -> RegressionTable:
    """Standardised rank regression coefficients: :func:`src` on column ranks (monotonic, outlier-robust).
    R^2 is then that of the rank model (how monotonic-additive the model is)."""
    return _regression(X, Y, names_in, names_out, conf, n_boot, seed, ranks=True)

