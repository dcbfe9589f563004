"""The input-input correlation matrix (paper Eq 46 / Table 5)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .arrays import _as_2d, _corr_xy, _names, _t_pvalue, null_correlation_bound, rank_columns
from .table import Table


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

