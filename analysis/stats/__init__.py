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

One module per job: ``table`` (the export format), ``arrays`` (checks, ranks, r, p-value, Fisher z),
``correlation``, ``regression``, ``inputs`` (input-input matrix), ``importance``, ``roads`` (R road realisations).
This module only gathers their public names (and the few private helpers the report and tests use).
"""

from .arrays import _t_pvalue as _t_pvalue  # the tests check the p-value underflow with it
from .arrays import drop_nonfinite, null_correlation_bound, rank_columns
from .correlation import CorrTable, pcc, prcc, spearman
from .importance import Importance, importance
from .inputs import CorrMatrix, input_correlation
from .regression import RegressionTable, src, srrc
from .regression import _resample_ranks as _resample_ranks
from .roads import RoadPCC, road_pcc
from .table import Table
from .table import _fmt as _fmt  # analysis.report formats its own tables' cells alike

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
