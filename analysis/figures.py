"""Figures of the sensitivity analysis (matplotlib, Agg canvas; no pyplot state is touched).

Each function builds a :class:`matplotlib.figure.Figure`, writes it as a 150 dpi PNG when ``path`` is given, and
returns the figure. Paper figure equivalents: :func:`pair_scatter` (Fig 10), :func:`pcc_bars` (Fig 11),
:func:`output_boxplots` (Fig 12), :func:`time_history` (Fig 7); plus :func:`sobol_bars`, :func:`convergence_plot`
(one output), :func:`convergence_overview` (every output in one figure) and :func:`pcc_vs_paper`.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from matplotlib.ticker import MaxNLocator

if TYPE_CHECKING:  # the campaign's result types; imported where needed: analysis.stats brings scipy.stats (~1 s of
    # CPU), and every one-test summary and `cli run` draws through this module
    from .sobol import PCCConvergence, SobolConvergence, SobolResult
    from .stats import CorrTable

__all__ = [
    "DPI",
    "convergence_overview",
    "convergence_plot",
    "grid_and_legends",
    "new_figure",
    "output_boxplots",
    "pair_scatter",
    "pcc_bars",
    "pcc_vs_paper",
    "png_bytes",
    "save",
    "sobol_bars",
    "stack_figure",
    "time_history",
]

DPI = 150
_RC = {"font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10, "legend.fontsize": 9}
_COLORS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
           "#17becf"]


def _fig(w: float, h: float, layout: str | None = "constrained") -> Figure:
    import matplotlib as mpl

    with mpl.rc_context(_RC):
        fig = Figure(figsize=(w, h), dpi=DPI, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def new_figure(w: float, h: float) -> Figure:
    """An empty figure ``w`` x ``h`` inches with this module's style and constrained layout (no pyplot state)."""
    return _fig(w, h)


def stack_figure(w: float, h: float, title: bool = False) -> Figure:
    """An empty figure ``w`` x ``h`` inches for panels stacked over one shared x axis, with fixed margins [in]
    (0.9 left for the y labels, 0.6 below for the x axis, 0.4 above for a ``title``, else 0.15) in place of
    constrained layout: its passes measured every tick label of every panel again and took 40 % of a one-test
    summary's figure time."""
    fig = _fig(w, h, layout=None)
    fig.subplots_adjust(left=0.9 / w, right=1.0 - 0.25 / w, bottom=0.6 / h, top=1.0 - (0.4 if title else 0.15) / h,
                        hspace=0.1)
    return fig


def grid_and_legends(axes: Any, which: str = "major", **legend: Any) -> None:
    """A light grid on every axes, and a legend (``legend``: its options) on each one that has labelled lines."""
    for a in np.atleast_1d(axes):
        a.grid(True, which=which, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(**legend)


def save(fig: Figure, path: str | Path | None) -> Figure:
    """Write ``fig`` as PNG at :data:`DPI` (parents created) and return it."""
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=DPI)
    return fig


def png_bytes(fig: Figure) -> bytes:
    """The figure as PNG bytes (for embedding)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return buf.getvalue()


def _label(name: str, units: Mapping[str, str] | None) -> str:
    u = (units or {}).get(name)
    return f"{name} [{u}]" if u else name


# ----------------------------------------------------------------------------------------------------------------------
def pair_scatter(X: np.ndarray, names: Sequence[str], units: Mapping[str, str] | None = None,
                 path: str | Path | None = None, max_points: int = 1500, seed: int = 0) -> Figure:
    """Pair scatter plot of the input sample (paper Fig 10): histograms on the diagonal, scatter below, Pearson r
    above (bold if significant at 95 %)."""
    from .stats import input_correlation

    X = np.asarray(X, dtype=float)
    n, k = X.shape
    idx = np.random.default_rng(seed).permutation(n)[:max_points] if n > max_points else np.arange(n)
    cm = input_correlation(X, list(names))
    size = max(7.0, 1.25 * k)
    fig = _fig(size, size, layout=None)  # constrained layout is slow with k^2 axes; fixed margins instead
    gs = fig.add_gridspec(k, k, left=0.09, right=0.99, bottom=0.07, top=0.95, wspace=0.08, hspace=0.08)
    for i in range(k):
        for j in range(i + 1, k):  # upper triangle: r in a framed cell, no Axes (Axes cost ~20 ms each in ticks)
            r = cm.r[i, j]
            sig = cm.p[i, j] < 0.05
            b = gs[i, j].get_position(fig)
            fig.patches.append(Rectangle((b.x0, b.y0), b.width, b.height, transform=fig.transFigure, fill=False,
                                         edgecolor="black", linewidth=0.8))
            fig.text(b.x0 + b.width / 2, b.y0 + b.height / 2, f"{r:+.3f}", ha="center", va="center", fontsize=11,
                     fontweight="bold" if sig else "normal", color="#d62728" if sig else "black")
    for i in range(k):
        for j in range(i + 1):
            ax = fig.add_subplot(gs[i, j])
            if i == j:
                ax.hist(X[:, j], bins=20, color="#8da0cb", edgecolor="white")
                ax.set_yticks([])
            else:
                ax.scatter(X[idx, j], X[idx, i], s=2, alpha=0.5, color="#1f77b4", rasterized=True)
            if i == k - 1:
                ax.set_xlabel(_label(names[j], units), fontsize=8)
            else:
                ax.set_xticklabels([])
            if j == 0 and i > 0:
                ax.set_ylabel(_label(names[i], units), fontsize=8)
            elif i != j:
                ax.set_yticklabels([])
            ax.tick_params(labelsize=6)
            ax.xaxis.set_major_locator(MaxNLocator(3))
            if i != j:
                ax.yaxis.set_major_locator(MaxNLocator(4))
    fig.suptitle(f"Input sample (n = {n}); upper triangle: Pearson r (red: p < 0.05, i.e. |r| >= "
                 f"{cm.null_bound:.3f}; about 5 % of the pairs are red by chance)", fontsize=10)
    return save(fig, path)


def pcc_bars(table: CorrTable, path: str | Path | None = None, paper_overlay: bool = False,
             output_map: Mapping[str, str] | None = None, input_map: Mapping[str, str] | None = None) -> Figure:
    """Sensitivity bar chart (paper Fig 11): one panel per output, signed coefficient per input with CI error bars.
    ``paper_overlay``: draw the paper's Table 4 magnitude as +-|PCC| markers where our output / input matches a
    paper one (``output_map`` / ``input_map`` as in :func:`analysis.paper.paper_pairs`)."""
    overlay: dict[tuple[str, str], float] = {}
    if paper_overlay:
        from . import paper as P

        for _po, _pi, paper, a, b in P.paper_pairs(table.names_out, table.names_in, output_map, input_map):
            if a is not None and b is not None:
                overlay[(table.names_out[a], table.names_in[b])] = paper
    m, k = table.r.shape
    fig = _fig(max(7.0, 0.7 * k + 2), 1.9 * m + 0.8)
    axs = fig.subplots(m, 1, sharex=True, squeeze=False)[:, 0]
    x = np.arange(k)
    for i, ax in enumerate(axs):
        r = table.r[i]
        err = np.vstack([r - table.lo[i], table.hi[i] - r])
        ax.bar(x, r, color=[_COLORS[0] if v >= 0 else _COLORS[1] for v in r], yerr=err, capsize=3,
               error_kw={"elinewidth": 1})
        first = True
        for j, nm in enumerate(table.names_in):
            v = overlay.get((table.names_out[i], nm))
            if v is not None:
                ax.plot([j + 0.3, j + 0.3], [v, -v], ls=":", lw=0.8, marker="D", ms=4, mfc="white", mec="black",
                        color="gray", label="paper Table 4 ±|PCC| (sign lost)" if first else None)
                first = False
        ax.axhline(0, color="black", lw=0.8)
        ax.set_ylim(-1.05, 1.05)
        ax.set_ylabel(f"{table.method}\n{table.names_out[i]}", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    if overlay:
        for ax in axs:
            if ax.get_legend_handles_labels()[0]:
                ax.legend(loc="upper left")
                break
    axs[-1].set_xticks(x, table.names_in)
    axs[-1].set_xlabel("input")
    fig.suptitle(f"{table.method} coefficient per output with {round(100 * table.conf)} % CI (n = {table.n})")
    return save(fig, path)


def pcc_vs_paper(table: CorrTable, path: str | Path | None = None, output_map: Mapping[str, str] | None = None,
                 input_map: Mapping[str, str] | None = None) -> Figure:
    """Our |PCC| against the paper's Table 4 |PCC|, one marker per (output, input), 45-degree line."""
    from . import paper as P

    cmp = P.compare_pcc(table, output_map, input_map)
    fig = _fig(7.2, 5.5)
    ax = fig.subplots()
    for q, po in enumerate(P.OUTPUTS):
        rows = [r for r in cmp.rows if r[0] == po and r[3] is not None]
        if not rows:
            continue
        px = np.array([r[2] for r in rows])
        oy = np.array([abs(r[3]) for r in rows])
        lo, hi = np.array([P.folded_ci(r[4], r[5]) for r in rows]).T
        ax.errorbar(px, oy, yerr=[oy - lo, hi - oy], fmt="o", ms=5, capsize=2, color=_COLORS[q % 10], label=po)
        for r, a, b in zip(rows, px, oy):
            ax.annotate(r[1], (a, b), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.plot([0, 1], [0, 1], color="gray", lw=1, ls="--")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_xlabel("paper |PCC| (Table 4)")
    ax.set_ylabel("our |PCC| with 95 % CI")
    ax.set_title("Our sensitivities vs the paper's")
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), title="output")
    ax.grid(alpha=0.3)
    return save(fig, path)


def output_boxplots(Y: np.ndarray, names: Sequence[str], path: str | Path | None = None,
                    normalise: str = "median") -> Figure:
    """Box plots of the outputs (paper Fig 12): quartile boxes, 1.5 IQR whiskers. ``normalise``: "median"
    (y / median, shows relative spread), "minmax" ((y - min) / (max - min)) or "none"."""
    Y = np.asarray(Y, dtype=float)
    if Y.ndim == 1:
        Y = Y[:, None]
    if normalise == "median":
        Z = Y / np.median(Y, axis=0)
        ylabel = "output / median of output [-]"
    elif normalise == "minmax":
        Z = (Y - Y.min(0)) / np.where(np.ptp(Y, 0) > 0, np.ptp(Y, 0), 1.0)
        ylabel = "(output - min) / (max - min) [-]"
    else:
        Z = Y
        ylabel = "output"
    fig = _fig(max(6.0, 1.1 * Y.shape[1] + 2), 4.5)
    ax = fig.subplots()
    ax.boxplot([Z[:, i] for i in range(Z.shape[1])], tick_labels=list(names), showfliers=True,
               flierprops={"markersize": 2, "alpha": 0.5})
    ax.set_ylabel(ylabel)
    ax.set_title(f"Distribution of the outputs over {Y.shape[0]} runs (box: quartiles, line: median)")
    ax.tick_params(axis="x", labelrotation=20)
    ax.grid(axis="y", alpha=0.3)
    return save(fig, path)


_TH = [  # key, label, scale, unit
    ("zs", "sprung mass displacement", 1e3, "mm"),
    ("acc_zs", "sprung mass acceleration", 1.0, "m/s²"),
    ("acc_zu", "unsprung mass acceleration", 1.0, "m/s²"),
    ("theta", "control-arm angle θ", 180 / np.pi, "deg"),
    ("theta_ddot", "control-arm angular acceleration θ̈", 180 / np.pi, "deg/s²"),
    ("caster", "caster angle", 180 / np.pi, "deg"),
    ("kingpin", "kingpin inclination", 180 / np.pi, "deg"),
]


def time_history(t: np.ndarray, streams: Mapping[str, np.ndarray], path: str | Path | None = None,
                 title: str = "Time histories of one run", window: tuple[float, float] | None = None) -> Figure:
    """Paper Fig 7: stacked time histories of the channels present among zs [m], acc_zs, acc_zu [m/s²],
    theta, theta_ddot, caster, kingpin [rad, rad/s²] -- inputs in SI, angles plotted in degrees.
    ``window`` (t0, t1) shades the analysis window."""
    rows = [r for r in _TH if r[0] in streams]
    if not rows:
        raise ValueError(f"none of {[r[0] for r in _TH]} in streams")
    t = np.asarray(t, dtype=float)
    fig = _fig(8.0, 1.45 * len(rows) + 0.9)
    axs = fig.subplots(len(rows), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (key, lab, sc, unit) in zip(axs, rows):
        ax.plot(t, np.asarray(streams[key], dtype=float) * sc, lw=0.9, color=_COLORS[0])
        ax.set_ylabel(f"[{unit}]")
        ax.set_title(lab, loc="left", fontsize=9, pad=2)
        ax.grid(alpha=0.3)
        if window is not None:
            ax.axvspan(window[0], window[1], color="#ffd92f", alpha=0.15, lw=0)
    axs[-1].set_xlabel("time [s]")
    fig.suptitle(title + (" (shaded: analysis window)" if window else ""))
    return save(fig, path)


def sobol_bars(res: SobolResult, path: str | Path | None = None) -> Figure:
    """S1 and ST with bootstrap CI per input, one panel per output."""
    m, k = res.S1.shape
    fig = _fig(max(7.0, 0.7 * k + 2), 2.0 * m + 0.8)
    axs = fig.subplots(m, 1, sharex=True, squeeze=False)[:, 0]
    x = np.arange(k)
    w = 0.38
    for i, ax in enumerate(axs):
        ax.bar(x - w / 2, res.S1[i], w, yerr=res.S1_conf[i], capsize=3, color=_COLORS[0], label="S1 (first order)")
        ax.bar(x + w / 2, res.ST[i], w, yerr=res.ST_conf[i], capsize=3, color=_COLORS[3], label="ST (total)")
        ax.axhline(0, color="black", lw=0.8)
        ax.set_ylabel(f"index [-]\n{res.names_out[i]}", fontsize=8)
        ax.set_ylim(min(-0.05, float(np.nanmin(res.S1[i] - res.S1_conf[i])) - 0.02),
                    max(1.0, float(np.nanmax(res.ST[i] + res.ST_conf[i])) + 0.02))
        ax.grid(axis="y", alpha=0.3)
    axs[0].legend(loc="upper right")
    axs[-1].set_xticks(x, res.names_in)
    axs[-1].set_xlabel("input")
    fig.suptitle(f"Sobol indices with {round(100 * res.conf)} % bootstrap CI (N = {res.N} base points, "
                 f"{res.N * (k + 2)} runs)")
    return save(fig, path)


def convergence_plot(conv: SobolConvergence | PCCConvergence, path: str | Path | None = None,
                     output: int | str = 0, reference: Sequence[float] | None = None) -> Figure:
    """Convergence with N for one output: left, the estimates with CI bands (``reference``: exact values per input,
    drawn dashed); right, the CI width (log-log) with the 1/sqrt(N) reference slope."""
    from .sobol import SobolConvergence

    o = conv.names_out.index(output) if isinstance(output, str) else int(output)
    fig = _fig(11.0, 4.3)
    a1, a2 = fig.subplots(1, 2)
    if isinstance(conv, SobolConvergence):
        N = conv.runs.astype(float)
        est, half = conv.ST[:, o, :], conv.ST_conf[:, o, :]
        lo, hi = est - half, est + half
        width = 2 * half
        ylab, xlab, what = "ST (total index)", "model runs N (k + 2)", "Sobol ST"
    else:
        N = conv.Ns.astype(float)
        est, lo, hi = conv.r[:, o, :], conv.lo[:, o, :], conv.hi[:, o, :]
        width = hi - lo
        ylab, xlab, what = "PCC", "runs N", "PCC"
    for j, nm in enumerate(conv.names_in):
        c = _COLORS[j % 10]
        a1.plot(N, est[:, j], "o-", ms=3, color=c, label=nm)
        a1.fill_between(N, lo[:, j], hi[:, j], color=c, alpha=0.15)
        if reference is not None:
            a1.axhline(reference[j], color=c, ls="--", lw=1)
        a2.loglog(N, np.maximum(width[:, j], 1e-6), "o-", ms=3, color=c, label=nm)
    ref = np.nanmax(width[0]) * np.sqrt(N[0] / N)
    a2.loglog(N, ref, "k--", lw=1, label="∝ 1/√N")
    for a in (a1, a2):
        a.set_xscale("log")
        a.set_xlabel(xlab)
        a.grid(alpha=0.3, which="both")
    a1.set_ylabel(ylab)
    a2.set_ylabel("95 % CI width [-]")
    a1.legend(fontsize=7, ncol=2)
    a2.legend(fontsize=7, ncol=2)
    fig.suptitle(f"{what} convergence with sample size, output {conv.names_out[o]}")
    return save(fig, path)


def convergence_overview(conv: SobolConvergence | PCCConvergence, path: str | Path | None = None) -> Figure:
    """Convergence with N for every output in one figure: one panel per output (estimates with CI bands, one line
    per input, a shared legend), and a last panel with the widest 95 % CI of each output against N (log-log) with
    the 1/sqrt(N) slope."""
    from .sobol import SobolConvergence

    m = len(conv.names_out)
    cols = 3
    rows = (m + 1 + cols - 1) // cols
    fig = _fig(4.0 * cols, 3.1 * rows, layout=None)  # fixed margins: constrained layout doubled the drawing time
    fig.subplots_adjust(left=0.06, right=0.99, top=1 - 0.45 / (3.1 * rows), bottom=0.75 / (3.1 * rows),
                        wspace=0.3, hspace=0.45)
    axs = fig.subplots(rows, cols, squeeze=False).ravel()
    if isinstance(conv, SobolConvergence):
        N = conv.runs.astype(float)
        est, lo, hi = conv.ST, conv.ST - conv.ST_conf, conv.ST + conv.ST_conf
        ylab, xlab, what = "ST (total index)", "model runs N (k + 2)", "Sobol ST"
    else:
        N = conv.Ns.astype(float)
        est, lo, hi = conv.r, conv.lo, conv.hi
        ylab, xlab, what = "PCC", "runs N", "PCC"
    for o, name in enumerate(conv.names_out):
        a = axs[o]
        for j, nm in enumerate(conv.names_in):
            c = _COLORS[j % 10]
            a.plot(N, est[:, o, j], "o-", ms=2.5, lw=1, color=c, label=nm)
            a.fill_between(N, lo[:, o, j], hi[:, o, j], color=c, alpha=0.12)
        a.set_xscale("log")
        a.set_title(name, fontsize=9)
        a.set_ylabel(ylab, fontsize=8)
        a.set_xlabel(xlab, fontsize=8)
        a.grid(alpha=0.3, which="both")
    w = axs[m]
    width = hi - lo
    for o, name in enumerate(conv.names_out):
        w.loglog(N, np.maximum(np.nanmax(width[:, o, :], axis=1), 1e-6), "o-", ms=2.5, lw=1,
                 color=_COLORS[o % 10], label=name)
    w.loglog(N, np.nanmax(width[0]) * np.sqrt(N[0] / N), "k--", lw=1, label="∝ 1/√N")
    w.set_title("widest 95 % CI per output", fontsize=9)
    w.set_xlabel(xlab, fontsize=8)
    w.set_ylabel("CI width [-]", fontsize=8)
    w.grid(alpha=0.3, which="both")
    w.legend(fontsize=6)
    for a in axs[m + 1:]:
        a.set_axis_off()
    handles, labels = axs[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 8), fontsize=8)
    fig.suptitle(f"{what} convergence with sample size: every output, estimate and 95 % CI per input")
    return save(fig, path)
