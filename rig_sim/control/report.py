"""The TWR report: a markdown summary (settings, limit notes, per-channel table per iteration), a convergence plot
(worst and per-channel in-band error per iteration, full-band error beside its floor) and a time plot of target
and final response per channel, all in one folder."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from rig_sim.control.iterate import TWRResult
from rig_sim.control.plotting import new_figure, save_png, stack_margins
from rig_sim.layout import POST_LABELS


def convergence_plot(res: TWRResult, path: str | Path) -> Path:
    """PNG: in-band and full-band error [%] per channel and iteration (log scale), floors dashed."""
    its = res.iterations
    k = [it.index for it in its]
    fig = new_figure(11, 4.2)
    ax = fig.subplots(1, 2, sharey=True)
    for i, c in enumerate(res.target.channels):
        line, = ax[0].semilogy(k, [100 * it.metrics[i].in_band for it in its], "o-", label=c)
        ax[1].semilogy(k, [100 * it.metrics[i].full_band for it in its], "o-", color=line.get_color())
        ax[1].axhline(100 * its[0].metrics[i].floor, color=line.get_color(), ls="--", lw=0.8)
    ax[0].set_title(f"in-band error {res.config.band[0]:g}-{res.config.band[1]:g} Hz")
    ax[1].set_title("full-band error (dashed: out-of-band floor)")
    for a in ax:
        a.set_xlabel("iteration (run)")
        a.grid(True, which="both", alpha=0.3)
        a.set_xticks(k)
    ax[0].set_ylabel("RMS error / RMS target [%]")
    ax[0].legend(fontsize=7)
    return save_png(fig, path, dpi=100)


def time_plot(res: TWRResult, path: str | Path) -> Path:
    """PNG: target and best response per channel over the target window, and the best drive."""
    tg, best = res.target, res.best
    n_ch = len(tg.channels)
    fig = new_figure(10, 1.6 * (n_ch + 1))
    ax = fig.subplots(n_ch + 1, 1, sharex=True)
    t = tg.t
    for i, (c, u) in enumerate(zip(tg.channels, tg.units)):
        ax[i].plot(t, tg.data[i], "k", lw=0.8, label="target")
        ax[i].plot(t, best.response[i], "r", lw=0.6, alpha=0.8, label=f"iteration {best.index}")
        ax[i].set_ylabel(f"{c}\n[{u}]", fontsize=7)
    ax[0].legend(fontsize=7, loc="upper right")
    win = slice(res.n_pre, res.n_pre + tg.n)
    for j, post in enumerate(POST_LABELS):
        ax[-1].plot(t, 1e3 * best.drive[j, win], lw=0.6, label=post)
    if tg.true_drive is not None:
        ax[-1].plot(t, 1e3 * tg.true_drive[0], "k:", lw=0.6, label="true FL")
    ax[-1].set_ylabel("drive [mm]", fontsize=7)
    if res.config.score is not None:  # the judged span; the rest of the target is lead-in / lead-out
        for a in ax:
            a.axvspan(tg.t0 + res.score[0], tg.t0 + res.score[1], color="g", alpha=0.06)
    ax[-1].legend(fontsize=6, ncol=5)
    ax[-1].set_xlabel("target time [s]")
    return save_png(fig, path, dpi=90, margins=stack_margins(fig, title=False))


def summary_dict(res: TWRResult) -> dict:
    """Every figure of the result as plain data (also written as JSON)."""
    import dataclasses

    return {
        "config": dataclasses.asdict(res.config),
        "target": {"source": res.target.source, "channels": list(res.target.channels), "samples": res.target.n,
                   "dt_s": res.target.dt, "scored_span_s": list(res.score)},
        "best_iteration": res.best.index,
        "iterations": [{"index": it.index, "drive_file": it.drive_file.name,
                        "limit_note": it.limit.message if it.limit else "",
                        "worst_in_band": it.worst_in_band, "worst_full_band": it.worst_full_band,
                        "min_trac": it.min_trac,
                        "drive_error": None if it.drive_error is None else it.drive_error.tolist(),
                        "drive_error_window": None if it.drive_error_window is None else it.drive_error_window.tolist(),
                        "drive_error_last_s": None if it.drive_error_last_s is None else it.drive_error_last_s.tolist(),
                        "channels": [m.to_dict() for m in it.metrics]} for it in res.iterations],
    }


def write_report(res: TWRResult, out_dir: str | Path, extra: dict | None = None, clock=None,
                 figures: bool = True) -> Path:
    """Write ``report.md``, ``report.json`` and (``figures``) ``convergence.png`` and ``time_histories.png`` into
    ``out_dir``; ``clock()`` (if given) is read after the figures: the wall time end to end [s] in the report."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if figures:
        convergence_plot(res, out / "convergence.png")
        time_plot(res, out / "time_histories.png")
    data = summary_dict(res)
    extra = dict(extra or {})
    if clock is not None:
        extra["wall time end to end [s]"] = clock()
    if extra:
        data["extra"] = extra
    (out / "report.json").write_text(json.dumps(data, indent=2))
    cfg = res.config
    lines = [f"# Time waveform replication: {res.target.source or 'target'}", "",
             f"Control band {cfg.band[0]:g}-{cfg.band[1]:g} Hz (cosine edges over {cfg.edge:g} octave), inverse "
             f"{cfg.method} beta={cfg.beta:g}, gain {cfg.gain:g}, pre-roll {cfg.pre_roll:g} s, post-roll "
             f"{cfg.post_roll:g} s, {len(res.iterations)} runs; best: iteration {res.best.index} "
             f"(drive file `{res.best.drive_file.name}`).", ""]
    for k, v in (extra or {}).items():
        lines.append(f"- {k}: {v}")
    notes = [f"- iteration {it.index}: {it.limit.message}" for it in res.iterations if it.limit]
    if notes:
        lines += ["", "Actuator limits:", *notes]
    lines += ["", "![convergence](convergence.png)" if figures else "(figures not drawn: --no-figures)", "",
              "## Worst channel per iteration", "",
              "| iteration | worst in-band [%] | worst full-band [%] | min TRAC | max drive error [%] |",
              "|---|---|---|---|---|"]
    for it in res.iterations:
        de = "-" if it.drive_error is None else f"{100 * float(np.max(it.drive_error)):.2f}"
        lines.append(f"| {it.index} | {100 * it.worst_in_band:.3f} | {100 * it.worst_full_band:.2f} | "
                     f"{it.min_trac:.5f} | {de} |")
    lines += ["", "## Per channel", "",
              "| channel | " + " | ".join(f"it {it.index} in-band [%]" for it in res.iterations)
              + " | full-band [%] | floor [%] | TRAC | TRAC in band |",
              "|---|" + "---|" * (len(res.iterations) + 4)]
    last = res.best
    for i, c in enumerate(res.target.channels):
        m = last.metrics[i]
        lines.append(f"| {c} | " + " | ".join(f"{100 * it.metrics[i].in_band:.3f}" for it in res.iterations)
                     + f" | {100 * m.full_band:.2f} | {100 * m.floor:.2f} | {m.trac:.5f} | {m.trac_in_band:.6f} |")
    span = "the whole window" if cfg.score is None else f"the scored span {res.score[0]:g}-{res.score[1]:g} s"
    if cfg.score is not None:
        lines += ["", f"Errors over {span} of the target (`--score`); the rest of it replicated as lead-in/out."]
    if last.drive_error is not None:
        lines += ["", f"Drive error against the true drive ({cfg.drive_band[0]:g}-{cfg.drive_band[1]:g} Hz, "
                      f"{min(cfg.drive_edge, 0.25 * (res.score[1] - res.score[0])):g} s edges of {span} left out), "
                      f"iteration {last.index}: "
                  + ", ".join(f"{p} {100 * e:.2f} %" for p, e in zip(POST_LABELS, last.drive_error))]
        if last.drive_error_window is not None:
            lines += ["", f"The same over {span}, ends included: "
                      + ", ".join(f"{p} {100 * e:.2f} %" for p, e in zip(POST_LABELS, last.drive_error_window))
                      + "; its last second: "
                      + ", ".join(f"{p} {100 * e:.1f} %" for p, e in zip(POST_LABELS, last.drive_error_last_s))]
    lines += ["", "Floor: the target's RMS outside the control band / its RMS (full-band error of a perfect "
                  "in-band controller; the cosine edges act a little beyond the band, so it can be undercut).", "",
              "![time histories](time_histories.png)" if figures else "", ""]
    p = out / "report.md"
    p.write_text("\n".join(lines))
    return p
