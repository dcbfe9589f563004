"""One self-contained HTML report of a sensitivity campaign (figures embedded as base64 PNG).

:func:`build_report` takes the campaign's input sample ``X`` and output matrix ``Y`` (plus optional one-run time
histories, Sobol results, campaign file text) and writes every table and figure, the comparison with the paper and
the provenance (package versions, seeds, git revision, date). :func:`analyse` computes the statistics alone.
"""

from __future__ import annotations

import datetime as _dt
import html
import os
import platform
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from . import figures as F
from . import page
from . import paper as P
from . import stats as S
from .sobol import PCCConvergence, SobolConvergence, SobolResult, pcc_convergence

__all__ = ["Analysis", "analyse", "build_report", "paper_renamer", "provenance", "text_table", "write_tables"]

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
def _img(fig, alt: str) -> str:
    return page.img(F.png_bytes(fig), alt)


def _p(text: str) -> str:
    return f"<p>{html.escape(text)}</p>"


def text_table(t: S.Table, floatfmt: str = ".3f") -> str:
    """A table as plain text for a terminal: title line, then columns padded to a common width (numbers right-
    aligned), no markdown."""
    cells = [[S._fmt(c, floatfmt) for c in r] for r in t.rows]
    cols = [str(c) for c in t.columns]
    widths = [max([len(cols[j])] + [len(r[j]) for r in cells if j < len(r)]) for j in range(len(cols))]

    def num(x: str) -> bool:
        try:
            float(x)
            return True
        except ValueError:
            return False

    def line(r: Sequence[str]) -> str:
        return "  ".join(c.rjust(w) if (j and num(c)) else c.ljust(w) for j, (c, w) in enumerate(zip(r, widths)))

    out = [t.title] if t.title else []
    out.append(line(cols).rstrip())
    out.extend(line(r).rstrip() for r in cells)
    return "\n".join(out) + "\n"


def paper_renamer(names_in: Sequence[str], input_map: Mapping[str, str] | None = None):
    """Table -> Table with the paper's input names (a, b, c) shown as the campaign's (``names_in``, e.g. A, B, C)."""
    return _renamer(P.resolve_names(list(names_in), P.INPUTS, input_map))


def _renamer(mapping: Mapping[str, str]):
    """Table -> Table with the paper's input names replaced by ours (headers, cells and "a > b > c" chains)."""
    if not mapping:
        return lambda t: t

    def cell(c: object) -> object:
        if isinstance(c, str):
            if c in mapping:
                return mapping[c]
            if " > " in c:
                return " > ".join(mapping.get(x, x) for x in c.split(" > "))
        return c

    def rename(t: S.Table) -> S.Table:
        return S.Table([str(cell(c)) for c in t.columns], [[cell(c) for c in r] for r in t.rows], t.title)

    return rename


def _summary_box(a: Analysis, overall: S.Table | None, rename, live_summary: str | None) -> str:
    """The report's headline: ranking, the top three with their CIs, and what matches the paper."""
    imp = a.importance
    items = [f"<li><b>Ranking</b> (Overall = Σ|PCC| over the outputs, as the paper's Table 4): "
             f"{html.escape(' > '.join(imp.overall_rank))}</li>"]
    if overall is not None and overall.rows:
        lo_c = next(i for i, c in enumerate(overall.columns) if c.endswith("_lo"))
        p_c = overall.columns.index("P(same rank)") if "P(same rank)" in overall.columns else None
        tops = []
        for r in overall.rows[:3]:
            extra = f", P(rank {r[4]}) = {r[p_c]:.2f}" if p_c is not None else ""
            tops.append(f"{html.escape(str(r[0]))}: {r[1]:.3f} [{r[lo_c]:.3f}, {r[lo_c + 1]:.3f}]{extra}")
        items.append("<li><b>Top three</b> (Overall with 95 % bootstrap CI over runs): " + "; ".join(tops) + "</li>")
    else:
        top = [f"{n}: {imp.overall[imp.names_in.index(n)]:.3f}" for n in imp.overall_rank[:3]]
        items.append("<li><b>Top three</b> (Overall): " + html.escape("; ".join(top)) + "</li>")
    ag = a.agreement
    if ag is not None and ag.names:
        i = ag.names.index("Overall") if "Overall" in ag.names else len(ag.names) - 1
        same = [n for n, t1 in zip(ag.names, ag.top1) if t1 and n != "Overall"]
        differ = [n for n, t1 in zip(ag.names, ag.top1) if not t1 and n != "Overall"]
        paper_rank = rename(S.Table(["x"], [[" > ".join(ag.paper_rank[ag.names[i]])]])).rows[0][0]
        items.append(
            f"<li><b>Against the paper</b> (Table 4, |PCC|): Overall ranking Kendall τ = {ag.tau[i]:.2f} "
            f"(p = {page.p_value(ag.tau_p[i])}), top-{ag.k} overlap {ag.topk[i] * ag.k:.0f} of {ag.k}, most "
            f"important input {'the same' if ag.top1[i] else 'different'}; paper Overall ranking "
            f"{html.escape(str(paper_rank))}. "
            f"Same most important input for {html.escape(', '.join(same) or 'no output')}"
            f"{'; different for ' + html.escape(', '.join(differ)) if differ else ''}.</li>")
    else:
        items.append("<li>No comparison with the paper: input / output names not matched to Table 4.</li>")
    if live_summary:
        items.append(f"<li><b>Live rig test</b> of this run: <a href='{html.escape(live_summary)}'>its one-page "
                     "summary</a> (statistics, PSDs, transmissibility, comfort, step response).</li>")
    return "<div class='box'><b>Summary</b><ul>" + "".join(items) + "</ul></div>"


class _Page:
    """The report under construction: its parts and the contents (anchor, heading) of its sections."""

    def __init__(self, parts: list[str]) -> None:
        self.parts = parts
        self.toc: list[tuple[str, str]] = []

    def h2(self, anchor: str, text: str) -> None:
        self.toc.append((anchor, text))
        self.parts.append(f"<h2 id='{anchor}'>{html.escape(text)}</h2>")

    def add(self, *items: str) -> None:
        self.parts.extend(items)


def _ranking_sections(pg: _Page, a: Analysis, names_in: Sequence[str], names_out: Sequence[str],
                      output_map: Mapping[str, str] | None, input_map: Mapping[str, str] | None) -> None:
    """1. the importance ranking, 2. the PCC with CIs and their bar chart."""
    imp = a.importance
    pg.h2("ranking", "1. Importance ranking (paper Table 4 layout)")
    pg.add(_p("Overall = sum over outputs of |PCC| per input (as in the paper); rankings by decreasing |PCC|."),
           imp.to_table().to_html())
    pg.h2("pcc", "2. Pearson correlation coefficients (paper Fig 11)")
    pg.add(_p("Signed PCC with 95 % Fisher-z confidence intervals; p-values from the t-test (n - 2 dof)."),
           a.pcc.to_table().to_html(), a.pcc.to_table(long=True).to_html(".4g"))
    strongest = np.unravel_index(int(np.nanargmax(np.abs(a.pcc.r))), a.pcc.r.shape)
    pg.add(_img(F.pcc_bars(a.pcc, paper_overlay=a.agreement is not None, output_map=output_map, input_map=input_map),
                f"Bar chart of the PCC of each of the {len(names_in)} inputs for each of the {len(names_out)} "
                f"outputs with 95 % CIs{', paper |PCC| overlaid' if a.agreement is not None else ''}; the "
                f"strongest is {names_in[strongest[1]]} on {names_out[strongest[0]]} "
                f"(r = {a.pcc.r[strongest]:.2f})."))


def _paper_section(pg: _Page, a: Analysis, rename, output_map: Mapping[str, str] | None,
                   input_map: Mapping[str, str] | None, n_boot: int) -> None:
    """3. the comparison with the paper's tables, 4. the rank and regression measures."""
    pg.h2("paper", "3. Comparison with the paper (Shojaeefard et al. 2017, Table 4)")
    chk = P.overall_check()
    typos = ", ".join(rename(S.Table(list(chk.typos), [])).columns)
    pg.add(_p("The source text lost every minus sign, so paper values are magnitudes; comparisons use |PCC|. "
              f"Table 4's printed Overall row has two typos ({typos}); "
              "it is recomputed here. The paper's input names are shown as this campaign's."),
           rename(P.table3()).to_html(".6g"), rename(P.table4()).to_html(".4g"), rename(chk.to_table()).to_html())
    if a.agreement is not None and a.compare is not None:
        pg.add(rename(a.agreement.to_table()).to_html(), rename(a.compare).to_html(),
               _img(F.pcc_vs_paper(a.pcc, output_map=output_map, input_map=input_map),
                    "Scatter of this campaign's |PCC| against the paper's Table 4 |PCC|, one point per input and "
                    "output, with the line of equality."))
    else:
        pg.add(_p("Output / input names could not be matched to the paper's; no side-by-side comparison."))
    pg.h2("measures", "4. Rank and regression measures")
    pg.add(_p("Spearman (monotonic association), PRCC (monotonic effect with the other inputs held fixed "
              "by rank regression), SRC / SRRC (standardised (rank) regression coefficients with R², "
              f"bootstrap percentile CIs, B = {n_boot})."))
    pg.add(*[tab.to_table().to_html() for tab in (a.spearman, a.prcc, a.src, a.srrc) if tab is not None])


def _sample_sections(pg: _Page, a: Analysis, X: np.ndarray, Y: np.ndarray, names_in: Sequence[str],
                     names_out: Sequence[str], units: Mapping[str, str] | None, rename,
                     time_history: tuple[np.ndarray, Mapping[str, np.ndarray]] | None,
                     window: tuple[float, float] | None) -> None:
    """5. the input sample, 6. the outputs (and one run's time histories), 7. convergence with N."""
    pg.h2("inputs", "5. Input sample (paper Fig 10, Table 5)")
    pg.add(_p(f"Largest off-diagonal |r| = {a.inputs.max_offdiag:.4f}; for independent sampling |r| below "
              f"{a.inputs.null_bound:.4f} is indistinguishable from 0 at 95 %. The paper's Table 5 values "
              f"(max 0.060) are likewise sampling noise (consistent with n ~ {P.table5_implied_n():.0f})."),
           a.inputs.to_table().to_html(), rename(P.table5()).to_html(),
           _img(F.pair_scatter(X, names_in, units),
                f"Pair scatter matrix of the {len(names_in)} sampled inputs ({', '.join(names_in)}), "
                f"{X.shape[0]} runs, histograms on the diagonal; largest off-diagonal |r| = "
                f"{a.inputs.max_offdiag:.3f}."))
    pg.h2("outputs", "6. Outputs (paper Fig 12)")
    qs = np.quantile(Y, [0.0, 0.25, 0.5, 0.75, 1.0], axis=0)
    rows = [[nm, float(Y[:, i].mean()), float(Y[:, i].std(ddof=1))] + [float(q) for q in qs[:, i]]
            for i, nm in enumerate(names_out)]
    pg.add(S.Table(["output", "mean", "std", "min", "q25", "median", "q75", "max"], rows,
                   "Output summary").to_html(".4g"),
           _img(F.output_boxplots(Y, names_out),
                f"Box plots of the {len(names_out)} outputs over the {Y.shape[0]} runs: "
                + "; ".join(f"{nm} median {qs[2, i]:.3g}" for i, nm in enumerate(names_out)) + "."))
    if time_history is not None:
        chans = ", ".join(time_history[1])
        pg.add("<h3>Time histories of one run (paper Fig 7)</h3>",
               _img(F.time_history(time_history[0], time_history[1], window=window),
                    f"Time histories of one run ({chans}) over {time_history[0][-1] - time_history[0][0]:.1f} "
                    f"s{f', analysis window {window[0]:.1f}-{window[1]:.1f} s shaded' if window else ''}."))
    pg.h2("convergence", "7. Convergence with sample size")
    w = a.pcc_conv.width[-1]
    pg.add(_p(f"PCC 95 % CI width at n = {int(a.pcc_conv.Ns[-1])}: max {np.nanmax(w):.3f}. A half-width of "
              f"0.05 at r = 0 needs about {a.pcc_conv.required_N(0.05)} runs."),
           _img(F.convergence_overview(a.pcc_conv),
                f"PCC estimates with 95 % CI bands against the number of runs, one panel per output "
                f"({', '.join(names_out)}), one line per input; the last panel shows the widest CI per output "
                f"falling as 1/√N to {np.nanmax(w):.3f} at n = {int(a.pcc_conv.Ns[-1])}."))


def _sobol_section(pg: _Page, sobol: SobolResult | None, sobol_conv: SobolConvergence | None) -> None:
    """8. Sobol indices (S1, ST and S2 when the design has it) and their convergence."""
    if sobol is None and sobol_conv is None:
        return
    pg.h2("sobol", "8. Sobol indices (separate Saltelli design)")
    if sobol is not None:
        pg.add(sobol.to_table().to_html(),
               _img(F.sobol_bars(sobol), f"Sobol first-order (S1) and total (ST) indices with bootstrap CIs per "
                                         f"input, one panel per output, N = {sobol.N} base points."))
        if sobol.S2 is not None:
            pg.add(_p("Second-order indices S2 (the share of the variance from the interaction of two inputs alone), "
                      "with bootstrap CI half-widths:"), sobol.s2_table().to_html())
    if sobol_conv is not None:
        reached = sobol_conv.converged_N(0.05)
        pg.add(_p("N from which every S1/ST CI half-width stays ≤ 0.05: " + "; ".join(
                   f"{o}: {n if n is not None else f'not reached by N = {int(sobol_conv.Ns[-1])}'}"
                   for o, n in reached.items()) + "."),
               _img(F.convergence_overview(sobol_conv),
                    "Sobol total indices with CI bands against the number of model runs, one panel per output, and "
                    "the widest CI per output in the last panel."))


def build_report(path: str | Path, X: np.ndarray, Y: np.ndarray, names_in: Sequence[str],
                 names_out: Sequence[str], *, units: Mapping[str, str] | None = None,
                 campaign_text: str | None = None, campaign_name: str = "campaign",
                 seeds: Mapping[str, object] | None = None, n_boot: int = 1000, seed: int = 0,
                 time_history: tuple[np.ndarray, Mapping[str, np.ndarray]] | None = None,
                 window: tuple[float, float] | None = None, sobol: SobolResult | None = None,
                 sobol_conv: SobolConvergence | None = None, output_map: Mapping[str, str] | None = None,
                 input_map: Mapping[str, str] | None = None, title: str = "Sensitivity analysis report",
                 notes: Sequence[str] = (), analysis: Analysis | None = None,
                 extra_tables: Sequence[S.Table] = (), overall: S.Table | None = None,
                 design: Mapping[str, object] | None = None, live_summary: str | Path | None = None,
                 roads: int = 1) -> Path:
    """Write the HTML report to ``path`` and return it.

    ``X`` (n x k) inputs and ``Y`` (n x m) outputs of the Monte Carlo campaign; ``units``: name -> unit for axis
    labels; ``campaign_text``: the campaign file, included verbatim; ``seeds``: recorded in the provenance;
    ``design``: other design facts for the provenance (sampler, N); ``time_history``: (t, streams) of one run for
    the Fig 7 panel; ``sobol`` / ``sobol_conv``: results on the separate Saltelli design; ``overall``: the Overall
    bootstrap table (CIs of the top three in the summary box); ``live_summary``: a test summary page to link
    (relative to the report's folder when possible); ``roads``: road realisations of the campaign (each design ran
    on every road; ``X``, ``Y`` are the runs of one road). The paper's tables are shown with our input names.
    """
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    if Y.ndim == 1:
        Y = Y[:, None]
    a = analysis or analyse(X, Y, names_in, names_out, n_boot, seed, output_map, input_map)
    prov = provenance({"bootstrap": seed, **(seeds or {})})
    prov.update({k: str(v) for k, v in (design or {}).items()})
    rename = paper_renamer(names_in, input_map)
    out = Path(path)
    link = None
    if live_summary is not None:
        ls = Path(live_summary)
        try:
            link = os.path.relpath(ls.resolve(), out.parent.resolve())
        except ValueError:  # another drive
            link = ls.resolve().as_uri()
    parts: list[str] = [page.head(title)]
    runs = (f"{X.shape[0]} designs × {roads} roads = {X.shape[0] * roads} runs (the single-road tables use the "
            f"{X.shape[0]} runs of road 1)" if roads > 1 else f"{X.shape[0]} runs")
    parts.append(_p(f"{runs}, {X.shape[1]} inputs ({', '.join(names_in)}), {Y.shape[1]} outputs "
                    f"({', '.join(names_out)}). Generated {prov['date_utc']}, revision {prov['git_revision']}."))
    parts.append(_summary_box(a, overall, rename, link))
    toc_at = len(parts)
    pg = _Page(parts)
    pg.add(*[f"<div class='note'>{html.escape(n)}</div>" for n in list(notes) + a.notes])
    _ranking_sections(pg, a, names_in, names_out, output_map, input_map)
    _paper_section(pg, a, rename, output_map, input_map, n_boot)
    _sample_sections(pg, a, X, Y, names_in, names_out, units, rename, time_history, window)
    _sobol_section(pg, sobol, sobol_conv)
    if extra_tables:
        pg.h2("more", "Further tables: Overall bootstrap, road realisations")
        pg.add(*[rename(tab).to_html(".4g") for tab in extra_tables])
    pg.h2("campaign", "Campaign file")
    pg.add(f"<p>{html.escape(campaign_name)}</p><pre>{html.escape(campaign_text or '(not given)')}</pre>")
    pg.h2("provenance", "Provenance")
    pg.add(S.Table(["item", "value"], [[k, v] for k, v in prov.items()]).to_html())
    toc = pg.toc
    parts.insert(toc_at, "<nav><b>Contents</b><ol>" + "".join(
        f"<li><a href='#{k}'>{html.escape(v)}</a></li>" for k, v in toc) + "</ol></nav>")
    parts.append("</body></html>")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(parts), encoding="utf-8")
    return out
