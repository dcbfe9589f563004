"""One self-contained HTML report of a sensitivity campaign (figures embedded as base64 PNG).

:func:`build_report` takes the campaign's input sample ``X`` and output matrix ``Y`` (plus optional one-run time
histories, Sobol results, campaign file text) and writes every table and figure, the comparison with the paper and
the provenance (package versions, seeds, git revision, date). :func:`analyse` computes the statistics alone.
"""

from __future__ import annotations

import base64
import datetime as _dt
import html
import platform
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from . import figures as F
from . import paper as P
from . import stats as S
from .sobol import PCCConvergence, SobolConvergence, SobolResult, pcc_convergence

__all__ = ["Analysis", "analyse", "build_report", "provenance", "write_tables"]

_PACKAGES = ("numpy", "scipy", "SALib", "matplotlib")


def provenance(seeds: Mapping[str, object] | None = None, repo: str | Path | None = None) -> dict[str, str]:
    """Versions (Python, numpy, scipy, SALib, matplotlib via importlib.metadata), git revision (``git rev-parse``,
    with "-dirty" if the work tree has changes; "unavailable" outside a repository), UTC date and seeds."""
    out: dict[str, str] = {"date_utc": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
                           "python": platform.python_version()}
    for p in _PACKAGES:
        try:
            out[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            out[p] = "not installed"
    cwd = str(repo) if repo is not None else str(Path(__file__).resolve().parent)
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, timeout=10,
                             check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=cwd,
                               capture_output=True, text=True, timeout=10, check=False).stdout.strip()
        out["git_revision"] = rev + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        out["git_revision"] = "unavailable"
    for k, v in (seeds or {}).items():
        out[f"seed_{k}"] = str(v)
    return out


@dataclass
class Analysis:
    """All sampling-based statistics of one campaign."""

    pcc: S.CorrTable
    spearman: S.CorrTable
    prcc: S.CorrTable | None
    src: S.RegressionTable | None
    srrc: S.RegressionTable | None
    importance: S.Importance
    inputs: S.CorrMatrix
    pcc_conv: PCCConvergence
    compare: S.Table | None = None
    agreement: P.RankingAgreement | None = None
    notes: list[str] = field(default_factory=list)

    def tables(self) -> dict[str, S.Table]:
        """Every table by file-friendly name."""
        t: dict[str, S.Table] = {
            "pcc": self.pcc.to_table(), "pcc_long": self.pcc.to_table(long=True),
            "spearman": self.spearman.to_table(), "importance": self.importance.to_table(),
            "input_correlation": self.inputs.to_table(),
        }
        if self.prcc is not None:
            t["prcc"] = self.prcc.to_table()
        if self.src is not None:
            t["src"] = self.src.to_table()
        if self.srrc is not None:
            t["srrc"] = self.srrc.to_table()
        if self.compare is not None:
            t["paper_compare"] = self.compare
        if self.agreement is not None:
            t["paper_ranking_agreement"] = self.agreement.to_table()
        return t


def analyse(X: np.ndarray, Y: np.ndarray, names_in: Sequence[str], names_out: Sequence[str], n_boot: int = 1000,
            seed: int = 0, output_map: Mapping[str, str] | None = None,
            input_map: Mapping[str, str] | None = None) -> Analysis:
    """PCC, Spearman, PRCC, SRC, SRRC (bootstrap with ``seed``), importance, input correlations, PCC convergence
    and -- when the names can be matched to the paper's -- the comparison with Table 4."""
    names_in, names_out = list(names_in), list(names_out)
    n, k = np.shape(X)
    notes = []
    t = S.pcc(X, Y, names_in, names_out)
    reg_ok = n > k + 3
    if not reg_ok:
        notes.append(f"n = {n} runs <= k + 3 = {k + 3}: PRCC / SRC / SRRC not computed.")
    a = Analysis(
        pcc=t, spearman=S.spearman(X, Y, names_in, names_out),
        prcc=S.prcc(X, Y, names_in, names_out) if reg_ok else None,
        src=S.src(X, Y, names_in, names_out, n_boot=n_boot, seed=seed) if reg_ok else None,
        srrc=S.srrc(X, Y, names_in, names_out, n_boot=n_boot, seed=seed + 1) if reg_ok else None,
        importance=S.importance(t), inputs=S.input_correlation(X, names_in),
        pcc_conv=pcc_convergence(X, Y, None, names_in, names_out), notes=notes)
    ag = P.ranking_agreement(t, output_map, input_map)
    if ag.names:
        a.compare = P.compare_pcc(t, output_map, input_map)
        a.agreement = ag
    return a


def write_tables(directory: str | Path, tables: Mapping[str, S.Table]) -> list[Path]:
    """Write each table as ``<name>.csv`` and ``<name>.md`` into ``directory``."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    out = []
    for name, t in tables.items():
        p = d / f"{name}.csv"
        t.to_csv(str(p))
        (d / f"{name}.md").write_text(t.to_markdown(), encoding="utf-8")
        out.append(p)
    return out


# ----------------------------------------------------------------------------------------------------------------------
_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1200px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.45}
h1{border-bottom:2px solid #444}h2{border-bottom:1px solid #bbb;margin-top:2em}
table{border-collapse:collapse;margin:0.8em 0;font-size:0.85em}caption{font-weight:bold;text-align:left;
padding:0.3em 0}td,th{border:1px solid #ccc;padding:0.25em 0.5em;text-align:right}th{background:#f0f0f0}
td:first-child{text-align:left;font-weight:600}img{max-width:100%;border:1px solid #ddd;margin:0.5em 0}
pre{background:#f7f7f7;border:1px solid #ddd;padding:0.8em;overflow-x:auto;font-size:0.85em}
.note{background:#fff8e1;border-left:4px solid #f0b400;padding:0.5em 1em}
"""


def _img(fig) -> str:
    b64 = base64.b64encode(F.png_bytes(fig)).decode("ascii")
    return f'<img alt="figure" src="data:image/png;base64,{b64}">'


def _p(text: str) -> str:
    return f"<p>{html.escape(text)}</p>"


def build_report(path: str | Path, X: np.ndarray, Y: np.ndarray, names_in: Sequence[str],
                 names_out: Sequence[str], *, units: Mapping[str, str] | None = None,
                 campaign_text: str | None = None, campaign_name: str = "campaign",
                 seeds: Mapping[str, object] | None = None, n_boot: int = 1000, seed: int = 0,
                 time_history: tuple[np.ndarray, Mapping[str, np.ndarray]] | None = None,
                 window: tuple[float, float] | None = None, sobol: SobolResult | None = None,
                 sobol_conv: SobolConvergence | None = None, output_map: Mapping[str, str] | None = None,
                 input_map: Mapping[str, str] | None = None, title: str = "Sensitivity analysis report",
                 notes: Sequence[str] = (), analysis: Analysis | None = None,
                 extra_tables: Sequence[S.Table] = ()) -> Path:
    """Write the HTML report to ``path`` and return it.

    ``X`` (n x k) inputs and ``Y`` (n x m) outputs of the Monte Carlo campaign; ``units``: name -> unit for axis
    labels; ``campaign_text``: the campaign file, included verbatim; ``seeds``: recorded in the provenance;
    ``time_history``: (t, streams) of one run for the Fig 7 panel; ``sobol`` / ``sobol_conv``: results on the
    separate Saltelli design.
    """
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    if Y.ndim == 1:
        Y = Y[:, None]
    a = analysis or analyse(X, Y, names_in, names_out, n_boot, seed, output_map, input_map)
    prov = provenance({"bootstrap": seed, **(seeds or {})})
    head = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
            f"<style>{_CSS}</style></head><body><h1>{html.escape(title)}</h1>")
    parts: list[str] = [head]
    parts.append(_p(f"{X.shape[0]} runs, {X.shape[1]} inputs ({', '.join(names_in)}), {Y.shape[1]} outputs "
                    f"({', '.join(names_out)}). Generated {prov['date_utc']}, revision {prov['git_revision']}."))
    for n in list(notes) + a.notes:
        parts.append(f"<div class='note'>{html.escape(n)}</div>")

    # --- headline
    imp = a.importance
    parts.append("<h2>1. Importance ranking (paper Table 4 layout)</h2>")
    parts.append(_p("Overall = sum over outputs of |PCC| per input (as in the paper); rankings by decreasing |PCC|."))
    parts.append(imp.to_table().to_html())
    parts.append("<h2>2. Pearson correlation coefficients (paper Fig 11)</h2>")
    parts.append(_p("Signed PCC with 95 % Fisher-z confidence intervals; p-values from the t-test (n - 2 dof)."))
    parts.append(a.pcc.to_table().to_html())
    parts.append(a.pcc.to_table(long=True).to_html(".4g"))
    parts.append(_img(F.pcc_bars(a.pcc, paper_overlay=a.agreement is not None, output_map=output_map,
                                 input_map=input_map)))

    # --- paper comparison
    parts.append("<h2>3. Comparison with the paper (Shojaeefard et al. 2017, Table 4)</h2>")
    chk = P.overall_check()
    parts.append(_p("The source text lost every minus sign, so paper values are magnitudes; comparisons use |PCC|. "
                    f"Table 4's printed Overall row has two typos ({', '.join(chk.typos)}); it is recomputed here."))
    parts.append(P.table3().to_html(".6g"))
    parts.append(P.table4().to_html(".4g"))
    parts.append(chk.to_table().to_html())
    if a.agreement is not None and a.compare is not None:
        parts.append(a.agreement.to_table().to_html())
        parts.append(a.compare.to_html())
        parts.append(_img(F.pcc_vs_paper(a.pcc, output_map=output_map, input_map=input_map)))
    else:
        parts.append(_p("Output / input names could not be matched to the paper's; no side-by-side comparison."))

    # --- other measures
    parts.append("<h2>4. Rank and regression measures</h2>")
    parts.append(_p("Spearman (monotonic association), PRCC (monotonic effect with the other inputs held fixed "
                    "by rank regression), SRC / SRRC (standardised (rank) regression coefficients with R², "
                    f"bootstrap percentile CIs, B = {n_boot})."))
    for tab in (a.spearman, a.prcc, a.src, a.srrc):
        if tab is not None:
            parts.append(tab.to_table().to_html())

    # --- inputs
    parts.append("<h2>5. Input sample (paper Fig 10, Table 5)</h2>")
    parts.append(_p(f"Largest off-diagonal |r| = {a.inputs.max_offdiag:.4f}; for independent sampling |r| below "
                    f"{a.inputs.null_bound:.4f} is indistinguishable from 0 at 95 %. The paper's Table 5 values "
                    f"(max 0.060) are likewise sampling noise (consistent with n ~ {P.table5_implied_n():.0f})."))
    parts.append(a.inputs.to_table().to_html())
    parts.append(P.table5().to_html())
    parts.append(_img(F.pair_scatter(X, names_in, units)))

    # --- outputs
    parts.append("<h2>6. Outputs (paper Fig 12)</h2>")
    qs = np.quantile(Y, [0.0, 0.25, 0.5, 0.75, 1.0], axis=0)
    rows = [[nm, float(Y[:, i].mean()), float(Y[:, i].std(ddof=1))] + [float(q) for q in qs[:, i]]
            for i, nm in enumerate(names_out)]
    parts.append(S.Table(["output", "mean", "std", "min", "q25", "median", "q75", "max"], rows,
                         "Output summary").to_html(".4g"))
    parts.append(_img(F.output_boxplots(Y, names_out)))
    if time_history is not None:
        parts.append("<h3>Time histories of one run (paper Fig 7)</h3>")
        parts.append(_img(F.time_history(time_history[0], time_history[1], window=window)))

    # --- convergence
    parts.append("<h2>7. Convergence with sample size</h2>")
    w = a.pcc_conv.width[-1]
    parts.append(_p(f"PCC 95 % CI width at n = {int(a.pcc_conv.Ns[-1])}: max {np.nanmax(w):.3f}. A half-width of "
                    f"0.05 at r = 0 needs about {a.pcc_conv.required_N(0.05)} runs."))
    for o in range(len(names_out)):
        parts.append(_img(F.convergence_plot(a.pcc_conv, output=o)))

    # --- sobol
    if sobol is not None or sobol_conv is not None:
        parts.append("<h2>8. Sobol indices (separate Saltelli design)</h2>")
        if sobol is not None:
            parts.append(sobol.to_table().to_html())
            parts.append(_img(F.sobol_bars(sobol)))
        if sobol_conv is not None:
            parts.append(_p(f"N at which every S1/ST CI half-width stays <= 0.05: {sobol_conv.converged_N(0.05)}"))
            for o in range(len(sobol_conv.names_out)):
                parts.append(_img(F.convergence_plot(sobol_conv, output=o)))

    for tab in extra_tables:
        parts.append(tab.to_html(".4g"))

    # --- campaign and provenance
    parts.append("<h2>Campaign file</h2>")
    parts.append(f"<p>{html.escape(campaign_name)}</p><pre>{html.escape(campaign_text or '(not given)')}</pre>")
    parts.append("<h2>Provenance</h2>")
    parts.append(S.Table(["item", "value"], [[k, v] for k, v in prov.items()]).to_html())
    parts.append("</body></html>")
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(parts), encoding="utf-8")
    return out
