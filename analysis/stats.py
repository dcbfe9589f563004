"""Sampling-based sensitivity statistics over plain numpy arrays.

Everything here is a pure function of an input sample matrix ``X`` (n runs x k inputs) and an output matrix
``Y`` (n runs x m outputs); nothing depends on how the data were produced.

Statistics (see ``docs/analysis.md`` for meaning, assumptions and when to prefer which):

* :func:`pcc` -- signed Pearson correlation (paper Eqs 44-46) with a Fisher-z 95 % CI and a t-test p-value.
* :func:`spearman` -- Spearman rank correlation, same structure (Fisher z with the Fieller 1.06 variance factor).
* :func:`src` / :func:`srrc` -- standardised (rank) regression coefficients (paper Eqs 41-42) with the model R^2
  and seeded, vectorised bootstrap percentile CIs.
* :func:`prcc` -- partial rank correlation with Fisher-z CI (n - 3 - (k - 1) degrees of freedom) and p-value.
* :func:`input_correlation` -- the input-input Pearson matrix (paper Table 5).
* :func:`importance` -- Overall = sum over outputs of |coefficient| per input and rankings (paper Table 4 layout).

Results are small dataclasses with ``to_table()`` returning a :class:`Table` (CSV / Markdown / HTML).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats as _st

from .page import no_negative_zero, p_value
from .page import table as html_table

__all__ = [
    "CorrMatrix",
    "CorrTable",
    "Importance",
    "RegressionTable",
    "RoadPCC",
    "Table",
    "drop_nonfinite",
    "importance",
    "input_correlation",
    "null_correlation_bound",
    "pcc",
    "prcc",
    "rank_columns",
    "road_pcc",
    "spearman",
    "src",
    "srrc",
]


# ----------------------------------------------------------------------------------------------------------------------
# Table: the one tabular export format
# ----------------------------------------------------------------------------------------------------------------------
def _fmt(v: object, floatfmt: str) -> str:
    if isinstance(v, (float, np.floating)):
        if not np.isfinite(v):
            return "nan" if np.isnan(v) else str(float(v))
        return no_negative_zero(format(float(v), floatfmt))
    if isinstance(v, (np.integer,)):
        return str(int(v))
    return "" if v is None else str(v)


@dataclass
class Table:
    """A small rectangular table: ``columns`` names and ``rows`` of cells (str, int, float or None)."""

    columns: list[str]
    rows: list[list[object]]
    title: str = ""

    def to_csv(self, path: str | None = None) -> str:
        """Return (and optionally write) the table as CSV with full float precision."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.columns)
        for r in self.rows:
            w.writerow([repr(float(c)) if isinstance(c, (float, np.floating)) else ("" if c is None else c) for c in r])
        text = buf.getvalue()
        if path is not None:
            with open(path, "w", encoding="utf-8") as fh:
                fh.write(text)
        return text

    def _cells(self, floatfmt: str) -> list[list[str]]:
        """Each cell as text; p-value columns (``p_value``...) with 3 digits and "< 1e-300" for an underflow."""
        is_p = [c.startswith("p_value") for c in self.columns]
        return [[p_value(float(c)) if p and isinstance(c, (float, np.floating)) and np.isfinite(c)
                 else _fmt(c, floatfmt) for p, c in zip(is_p, r)] for r in self.rows]

    def to_markdown(self, floatfmt: str = ".3f") -> str:
        """GitHub-flavoured Markdown table."""
        cells = self._cells(floatfmt)
        out = []
        if self.title:
            out.append(f"**{self.title}**\n")
        out.append("| " + " | ".join(self.columns) + " |")
        out.append("|" + "|".join("---" for _ in self.columns) + "|")
        out.extend("| " + " | ".join(r) + " |" for r in cells)
        return "\n".join(out) + "\n"

    def to_html(self, floatfmt: str = ".3f") -> str:
        """An HTML ``<table>`` (escaped; ``analysis.page.table``)."""
        return html_table(self.columns, self._cells(floatfmt), self.title)


# ----------------------------------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------------------------------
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


# ----------------------------------------------------------------------------------------------------------------------
# correlation tables
# ----------------------------------------------------------------------------------------------------------------------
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


# ----------------------------------------------------------------------------------------------------------------------
# standardised regression
# ----------------------------------------------------------------------------------------------------------------------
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


# ----------------------------------------------------------------------------------------------------------------------
# input-input correlations (paper Table 5)
# ----------------------------------------------------------------------------------------------------------------------
@dataclass
class CorrMatrix:
    """Symmetric input-input correlation matrix with p-values."""

    names: list[str]
    r: np.ndarray
    p: np.ndarray
    n: int
    method: str = "pearson"

    @property
    def max_offdiag(self) -> float:
        """Largest |r| off the diagonal."""
        k = len(self.names)
        if k < 2:
            return 0.0
        return float(np.max(np.abs(self.r[~np.eye(k, dtype=bool)])))

    @property
    def null_bound(self) -> float:
        """95 % null bound on |r| for independent inputs (see :func:`null_correlation_bound`)."""
        return null_correlation_bound(self.n)

    def to_table(self, lower: bool = True, fmt: str = ".4f") -> Table:
        """Paper Table 5 layout: lower triangle, rows names[1:], columns names[:-1]."""
        k = len(self.names)
        if lower:
            rows = [[self.names[i]] + [format(self.r[i, j], fmt) if j < i else "" for j in range(k - 1)]
                    for i in range(1, k)]
            cols = ["", *self.names[:-1]]
        else:
            rows = [[self.names[i]] + [format(self.r[i, j], fmt) for j in range(k)] for i in range(k)]
            cols = ["", *self.names]
        return Table(cols, rows, f"input correlation ({self.method}, n = {self.n}; |r| < {self.null_bound:.3f} "
                                 f"is indistinguishable from 0 at 95 %)")


def input_correlation(X: np.ndarray, names: Sequence[str] | None = None, method: str = "pearson") -> CorrMatrix:
    """Input-input correlation matrix (paper Eq 46 / Table 5); ``method`` "pearson" or "spearman"."""
    X = _as_2d(X, "X")
    A = rank_columns(X) if method == "spearman" else X
    r = _corr_xy(A, A)
    np.fill_diagonal(r, 1.0)
    p = _t_pvalue(r, X.shape[0] - 2)
    np.fill_diagonal(p, 0.0)
    return CorrMatrix(_names(names, X.shape[1], "x"), r, p, X.shape[0], method)


# ----------------------------------------------------------------------------------------------------------------------
# Overall importance (paper Table 4)
# ----------------------------------------------------------------------------------------------------------------------
@dataclass
class Importance:
    """Paper Table 4 layout: per-output coefficients, Overall = sum_outputs |coef| per input, rankings."""

    names_in: list[str]
    names_out: list[str]
    coef: np.ndarray
    overall: np.ndarray
    per_output_rank: dict[str, list[str]] = field(default_factory=dict)
    overall_rank: list[str] = field(default_factory=list)
    method: str = "pearson"

    def to_table(self) -> Table:
        """Coefficient block, Overall row, then the importance ranking block (1 = most important)."""
        k = len(self.names_in)
        rows: list[list[object]] = [[o] + [float(v) for v in self.coef[i]] for i, o in enumerate(self.names_out)]
        rows.append(["Overall (sum |coef|)"] + [float(v) for v in self.overall])
        rows.append(["Importance"] + [str(i + 1) for i in range(k)])
        rows.extend([[o, *list(self.per_output_rank[o])] for o in self.names_out])
        rows.append(["Overall", *list(self.overall_rank)])
        return Table([self.method, *self.names_in], rows, f"Sensitivity ranking ({self.method}), paper Table 4 layout")


def importance(table: CorrTable | RegressionTable) -> Importance:
    """Overall = sum over outputs of |coefficient| per input, and the importance rankings (descending |.|)."""
    coef = table.r if isinstance(table, CorrTable) else table.coef
    overall = np.sum(np.abs(coef), axis=0)
    order = np.argsort(-overall, kind="stable")
    return Importance(list(table.names_in), list(table.names_out), coef, overall, table.ranking(),
                      [table.names_in[j] for j in order], table.method)


# ----------------------------------------------------------------------------------------------------------------------
# road realisations: the same design on R independent roads
# ----------------------------------------------------------------------------------------------------------------------
def _pcc_batch(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Pearson r of (..., n, m) outputs with (..., n, k) inputs -> (..., m, k)."""
    Xc = X - X.mean(axis=-2, keepdims=True)
    Yc = Y - Y.mean(axis=-2, keepdims=True)
    cov = np.einsum("...ni,...nj->...ij", Yc, Xc)
    return cov / np.sqrt(np.einsum("...ni,...ni->...i", Yc, Yc)[..., :, None]
                         * np.einsum("...nj,...nj->...j", Xc, Xc)[..., None, :])


def _ranks_desc(v: np.ndarray) -> np.ndarray:
    """1-based rank of each entry along the last axis, largest first (ties: first wins)."""
    return np.argsort(np.argsort(-v, axis=-1, kind="stable"), axis=-1, kind="stable") + 1


@dataclass
class RoadPCC:
    """PCC of the same design on R road realisations.

    ``r`` (R, m, k) per road; ``fisher_half`` (m, k): half-width of the 95 % Fisher-z CI of one road's PCC at the
    mean r (the design-sampling uncertainty the single-road tables show); ``overall`` (R, k) sum over outputs of
    |PCC| per road; ``boot_rank_p`` (k,): bootstrap over design points (the same resample on every road) of the
    probability that an input keeps the rank of the road-mean Overall; ``B`` resamples, ``seed``.
    """

    names_in: list[str]
    names_out: list[str]
    r: np.ndarray
    n: int
    fisher_half: np.ndarray
    boot_rank_p: np.ndarray
    B: int
    seed: int
    conf: float = 0.95

    @property
    def roads(self) -> int:
        """R."""
        return int(self.r.shape[0])

    @property
    def mean(self) -> np.ndarray:
        """(m, k) mean PCC over roads."""
        return self.r.mean(axis=0)

    @property
    def sd(self) -> np.ndarray:
        """(m, k) standard deviation across roads (ddof 1; 0 for one road)."""
        return self.r.std(axis=0, ddof=1) if self.roads > 1 else np.zeros(self.r.shape[1:])

    @property
    def overall(self) -> np.ndarray:
        """(R, k) Overall row (sum |PCC| over outputs) per road."""
        return np.abs(self.r).sum(axis=1)

    @property
    def overall_mean(self) -> np.ndarray:
        """(k,) Overall of the road-mean PCC."""
        return np.abs(self.mean).sum(axis=0)

    def to_table(self) -> Table:
        """One row per (output, input): mean over roads, SD, min, max, each road, the Fisher half-width."""
        lvl = round(self.conf * 100)
        rows = []
        for a, o in enumerate(self.names_out):
            for b, i in enumerate(self.names_in):
                x = self.r[:, a, b]
                rows.append([o, i, float(x.mean()), float(self.sd[a, b]), float(x.min()), float(x.max()),
                             float(x.max() - x.min()), float(self.fisher_half[a, b]),
                             *[float(v) for v in x]])
        return Table(["output", "input", "mean PCC", "SD across roads", "min", "max", "range",
                      f"Fisher {lvl} % half-width (one road)", *[f"road {r + 1}" for r in range(self.roads)]],
                     rows, f"PCC over R = {self.roads} road realisations (same design, n = {self.n} each)")

    def ranking_table(self) -> Table:
        """Overall ranking stability: rank of the road-mean Overall, its rank on each road, share of roads with
        the same rank, bootstrap P(same rank)."""
        om = self.overall_mean
        rank_mean = _ranks_desc(om)
        rank_roads = _ranks_desc(self.overall)  # (R, k)
        rows = []
        for j in np.argsort(-om, kind="stable"):
            rows.append([self.names_in[j], float(om[j]), int(rank_mean[j]),
                         " ".join(str(int(v)) for v in rank_roads[:, j]),
                         float(np.mean(rank_roads[:, j] == rank_mean[j])), float(self.boot_rank_p[j]),
                         float(self.overall[:, j].min()), float(self.overall[:, j].max())])
        return Table(["input", "Overall (mean PCC)", "rank", "rank per road", "share of roads same rank",
                      f"bootstrap P(same rank) (B = {self.B})", "Overall min over roads", "Overall max over roads"],
                     rows, f"Overall ranking across R = {self.roads} roads and bootstrap over design points")


def road_pcc(X: np.ndarray, Ys: Sequence[np.ndarray], names_in: Sequence[str] | None = None,
             names_out: Sequence[str] | None = None, B: int = 1000, seed: int = 0, conf: float = 0.95) -> RoadPCC:
    """PCC per road of one design ``X`` (n, k) and the outputs ``Ys`` on each road (R arrays (n, m), rows aligned
    with X), the spread across roads, and the bootstrap of the road-mean Overall ranking (design points
    resampled, the same resample on every road, ``B`` times with ``default_rng(seed)``)."""
    X = _as_2d(X, "X")
    Yr = np.stack([_as_2d(y, "Y") for y in Ys])  # (R, n, m)
    if Yr.shape[1] != X.shape[0]:
        raise ValueError(f"X has {X.shape[0]} rows, the road outputs {Yr.shape[1]}")
    n, k = X.shape
    r = _pcc_batch(X[None], Yr)  # (R, m, k)
    q = _st.norm.ppf(0.5 + conf / 2.0)
    z = np.arctanh(np.clip(r.mean(axis=0), -1 + 1e-16, 1 - 1e-16))
    fisher_half = (np.tanh(z + q / np.sqrt(n - 3)) - np.tanh(z - q / np.sqrt(n - 3))) / 2.0
    point_rank = _ranks_desc(np.abs(r.mean(axis=0)).sum(axis=0))
    rng = np.random.default_rng(seed)
    same = np.zeros(k)
    done = 0
    while done < B:
        b = min(50, B - done)
        idx = rng.integers(0, n, (b, n))
        rb = _pcc_batch(X[idx][:, None], Yr[:, idx].transpose(1, 0, 2, 3))  # (b, R, m, k)
        ov = np.abs(rb.mean(axis=1)).sum(axis=1)  # (b, k)
        same += (_ranks_desc(ov) == point_rank).sum(axis=0)
        done += b
    return RoadPCC(_names(names_in, k, "x"), _names(names_out, Yr.shape[2], "y"), r, n, fisher_half,
                   same / max(B, 1), B, seed, conf)
