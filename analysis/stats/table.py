"""The one tabular export format of the statistics: :class:`Table` (CSV with full precision, Markdown,
HTML through ``analysis.page``)."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass

import numpy as np

from ..page import no_negative_zero, p_value
from ..page import table as html_table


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

