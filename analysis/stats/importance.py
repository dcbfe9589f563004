"""Overall importance (paper Table 4): the sum over outputs of |coefficient| per input, and the rankings."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .table import Table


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


class Coefficients(Protocol):
    """What :func:`importance` reads of a coefficient table (a correlation or regression table)."""

    method: str
    names_in: list[str]
    names_out: list[str]

    @property
    def coef(self) -> np.ndarray:
        """(n_outputs, n_inputs) signed coefficients."""

    def ranking(self) -> dict[str, list[str]]:
        """Per output, inputs sorted by decreasing |coefficient|."""


def importance(table: Coefficients) -> Importance:
    """Overall = sum over outputs of |coefficient| per input, and the importance rankings (descending |.|)."""
    coef = table.coef
    overall = np.sum(np.abs(coef), axis=0)
    order = np.argsort(-overall, kind="stable")
    return Importance(list(table.names_in), list(table.names_out), coef, overall, table.ranking(),
                      [table.names_in[j] for j in order], table.method)

