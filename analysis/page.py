"""The frame of the project's self-contained HTML pages, shared by the campaign report (``analysis/report.py``)
and the one-test summary (``analysis/summary/page.py``): one stylesheet, the page head, PNGs embedded as data URIs
(a page is one file that opens anywhere, no external resources)."""

from __future__ import annotations

import base64
import html
from collections.abc import Callable, Sequence

__all__ = ["CSS", "P_FLOOR_TEXT", "head", "img", "no_negative_zero", "p_value", "table"]

#: a p-value that underflowed to 0: below the smallest positive double (~5e-324), written as this
P_FLOOR_TEXT = "< 1e-300"

#: The one stylesheet; boxes: ``box`` (summary), ``note`` (caveat), ``fault``, ``ok`` (test outcome).
CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1200px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.45}
h1{border-bottom:2px solid #444}h2{border-bottom:1px solid #bbb;margin-top:2em}
table{border-collapse:collapse;margin:0.8em 0;font-size:0.85em}caption{font-weight:bold;text-align:left;
padding:0.3em 0}td,th{border:1px solid #ccc;padding:0.25em 0.5em;text-align:right}th{background:#f0f0f0}
td:first-child{text-align:left;font-weight:600}img{max-width:100%;border:1px solid #ddd;margin:0.5em 0}
pre{background:#f7f7f7;border:1px solid #ddd;padding:0.8em;overflow-x:auto;font-size:0.85em}
.box{background:#eef5ff;border-left:4px solid #3b78c4;padding:0.5em 1em}
.note{background:#fff8e1;border-left:4px solid #f0b400;padding:0.5em 1em}
.fault{background:#fdecea;border-left:4px solid #c62828;padding:0.5em 1em}
.ok{background:#e8f5e9;border-left:4px solid #2e7d32;padding:0.5em 1em}
"""


def head(title: str) -> str:
    """The page from ``<!DOCTYPE html>`` to the ``<h1>`` holding ``title`` (escaped), stylesheet inline."""
    t = html.escape(title)
    return (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{t}</title>"
            f"<style>{CSS}</style></head><body><h1>{t}</h1>")


def img(png: bytes, alt: str) -> str:
    """An ``<img>`` holding the PNG bytes ``png`` as a data URI, ``alt`` text escaped."""
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode("ascii")}">'


def table(header: Sequence[str], rows: Sequence[Sequence[object]], caption: str = "",
          fmt: Callable[[object], str] = str) -> str:
    """An HTML ``<table>``: ``caption``, ``header`` and each cell as ``fmt(cell)``, all escaped."""
    cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
    head_row = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(fmt(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table>{cap}<thead><tr>{head_row}</tr></thead><tbody>{body}</tbody></table>"


def no_negative_zero(text: str) -> str:
    """``"-0"``, ``"-0.000"``, ``"-0e+00"`` (a value that rounds to zero) without its minus sign."""
    if text.startswith("-") and not any(ch in "123456789" for ch in text.split("e")[0]):
        return text[1:]
    return text


def p_value(v: float) -> str:
    """A p-value as text: 3 significant digits, and :data:`P_FLOOR_TEXT` where it underflowed to 0."""
    return P_FLOOR_TEXT if v == 0.0 else format(float(v), ".3g")
