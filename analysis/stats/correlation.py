"""Correlation tables of every output with every input: Pearson (paper Eqs 44-45), Spearman and partial rank
correlation, each with a Fisher-z CI and a t-test p-value."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .arrays import _check, _corr_xy, _fisher_ci, _names, _t_pvalue, rank_columns
from .importance import Importance, importance
from .table import Table


@dataclass
class CorrTable:
    """A signed coefficient per (output, input) with CI and p-value.

    Arrays have shape (n_outputs, n_inputs). ``method`` is ``"pearson"``, ``"spearman"`` or ``"prcc"``.
    """

    method: str
    names_in: list[str]
    names_out: list[str]
    r: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    p: np.ndarray
    n: int
    conf: float = 0.95
    ci_method: str = "fisher-z"

    @property
    def coef(self) -> np.ndarray:
        """``r`` under the name a regression table gives its coefficients (:func:`importance` reads either)."""
        return self.r

    def get(self, out: str, inp: str) -> float:
        """Coefficient for one output / input pair."""
        return float(self.r[self.names_out.index(out), self.names_in.index(inp)])

    def ci_width(self) -> np.ndarray:
        """hi - lo, shape (n_outputs, n_inputs)."""
        return self.hi - self.lo

    def ranking(self) -> dict[str, list[str]]:
        """Per output, inputs sorted by decreasing |coefficient|."""
        return {o: [self.names_in[j] for j in np.argsort(-np.abs(self.r[i]), kind="stable")]
                for i, o in enumerate(self.names_out)}

    def importance(self) -> Importance:
        """Paper Table 4 layout: Overall = sum |r| over outputs and rankings."""
        return importance(self)

    def to_table(self, long: bool = False) -> Table:
        """Wide table (outputs x inputs, "r [lo, hi]" cells) or long table (one row per pair, numeric)."""
        lvl = round(self.conf * 100)
        if long:
            rows = [[o, i, float(self.r[a, b]), float(self.lo[a, b]), float(self.hi[a, b]), float(self.p[a, b])]
                    for a, o in enumerate(self.names_out) for b, i in enumerate(self.names_in)]
            return Table(["output", "input", self.method, f"ci{lvl}_lo", f"ci{lvl}_hi", "p_value"], rows,
                         f"{self.method} (n = {self.n}, {lvl} % CI: {self.ci_method})")
        rows = []
        for a, o in enumerate(self.names_out):
            rows.append([o] + [f"{self.r[a, b]:+.3f} [{self.lo[a, b]:+.3f}, {self.hi[a, b]:+.3f}]"
                               for b in range(len(self.names_in))])
        return Table([f"{self.method} \\ input", *self.names_in], rows,
                     f"{self.method} (n = {self.n}, {lvl} % CI: {self.ci_method})")


def pcc(X: np.ndarray, Y: np.ndarray, names_in: Sequence[str] | None = None,
        names_out: Sequence[str] | None = None, conf: float = 0.95) -> CorrTable:
    """Signed Pearson correlation coefficient of every output with every input (paper Eqs 44-45).

    CI: Fisher z, ``tanh(atanh(r) -+ z_q / sqrt(n - 3))`` (same as ``scipy.stats.pearsonr(...).confidence_interval()``).
    p-value: two-sided t-test with n - 2 degrees of freedom (exact under bivariate normality; equal to scipy's).
    """
    X, Y = _check(X, Y)
    n = X.shape[0]
    r = _corr_xy(X, Y)
    lo, hi = _fisher_ci(r, 1.0 / np.sqrt(n - 3), conf)
    return CorrTable("pearson", _names(names_in, X.shape[1], "x"), _names(names_out, Y.shape[1], "y"),
                     r, lo, hi, _t_pvalue(r, n - 2), n, conf)


def spearman(X: np.ndarray, Y: np.ndarray, names_in: Sequence[str] | None = None,
             names_out: Sequence[str] | None = None, conf: float = 0.95) -> CorrTable:
    """Spearman rank correlation (Pearson on average ranks), same structure as :func:`pcc`.

    CI: Fisher z with the Fieller-Hartley-Pearson variance ``1.06 / (n - 3)``. p-value: t approximation with
    n - 2 dof (as ``scipy.stats.spearmanr``).
    """
    X, Y = _check(X, Y)
    n = X.shape[0]
    r = _corr_xy(rank_columns(X), rank_columns(Y))
    lo, hi = _fisher_ci(r, np.sqrt(1.06 / (n - 3)), conf)
    return CorrTable("spearman", _names(names_in, X.shape[1], "x"), _names(names_out, Y.shape[1], "y"),
                     r, lo, hi, _t_pvalue(r, n - 2), n, conf, "fisher-z (1.06/(n-3))")


def _partial_rank_corr(RX: np.ndarray, RY: np.ndarray) -> np.ndarray:
    """PRCC by residuals: for each input j, regress rank(X_j) and every rank(Y) on [1, ranks of the other inputs]
    and correlate the residuals. Returns (m, k). Robust to exact monotone dependence (gives +-1)."""
    n, k = RX.shape
    out = np.empty((RY.shape[1], k))
    for j in range(k):
        Z = np.column_stack([np.ones(n), np.delete(RX, j, axis=1)])
        T = np.column_stack([RX[:, j], RY])
        coef, *_ = np.linalg.lstsq(Z, T, rcond=None)
        E = T - Z @ coef
        out[:, j] = _corr_xy(E[:, :1], E[:, 1:])[:, 0]
    return out


def prcc(X: np.ndarray, Y: np.ndarray, names_in: Sequence[str] | None = None,
         names_out: Sequence[str] | None = None, conf: float = 0.95) -> CorrTable:
    """Partial rank correlation coefficient: correlation of rank(X_j) and rank(Y) after removing, by linear
    regression, the part explained by the ranks of all other inputs.

    Computed by residuals of least-squares fits on the other inputs' ranks (with an intercept).
    CI: Fisher z with se = 1/sqrt(n - 3 - (k - 1)); p-value: t-test with n - 2 - (k - 1) dof.
    """
    X, Y = _check(X, Y)
    n, k = X.shape
    if n <= k + 3:
        raise ValueError(f"PRCC needs n > k + 3 runs (n = {n}, k = {k})")
    RX, RY = rank_columns(X), rank_columns(Y)
    r = _partial_rank_corr(RX, RY)
    lo, hi = _fisher_ci(r, 1.0 / np.sqrt(n - 3 - (k - 1)), conf)
    return CorrTable("prcc", _names(names_in, k, "x"), _names(names_out, Y.shape[1], "y"),
                     r, lo, hi, _t_pvalue(r, n - 2 - (k - 1)), n, conf, "fisher-z (n-3-(k-1))")

