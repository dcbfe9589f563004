"""The random-control report: ASD of target vs response with the tolerance (warning) and abort bands, coherence
of every channel pair (target vs response), the dB-error history per frame, a markdown page, JSON figures and
the spectra as ``.npz``. Plots show the spec's band only (plus its roll-offs where the spec is non-zero): outside
it nothing is controlled and the estimates are not meaningful."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np

from rig_sim.control import spectra
from rig_sim.control.plotting import new_figure, save_png, stack_margins
from rig_sim.control.random_control import RandomResult
from rig_sim.control.target import unit_of


def _shown(res: RandomResult) -> np.ndarray:
    """Lines plotted: where every channel's spec is non-zero."""
    return np.all(spectra.asd(res.plan.S_spec) > 0.0, axis=1) & (res.plan.f > 0)


def asd_plot(res: RandomResult, path: str | Path) -> Path:
    """PNG per channel: spec ASD, +-warning and +-abort lines, response ASD (running average) [SI^2/Hz]."""
    pl, m = res.plan, _shown(res)
    n = len(res.spec.channels)
    fig = new_figure(9, 2.2 * n)
    ax = np.atleast_1d(fig.subplots(n, 1, sharex=True))
    s, r = spectra.asd(pl.S_spec), spectra.asd(res.S_resp)
    for i, c in enumerate(res.spec.channels):
        ax[i].loglog(pl.f[m], s[m, i], "k", lw=1.2, label="spec")
        for db, style in ((res.spec.warning_db, ":"), (res.spec.abort_db, "--")):
            for sign in (1, -1):
                ax[i].loglog(pl.f[m], s[m, i] * 10 ** (sign * db / 10), "k" + style, lw=0.7)
        ax[i].loglog(pl.f[m], r[m, i], "r", lw=0.9, label=f"response ({res.frames_averaged} frames)")
        ax[i].set_ylabel(f"{c}\n[({unit_of(c)})^2/Hz]", fontsize=7)
        ax[i].grid(True, which="both", alpha=0.3)
        ax[i].axvspan(*res.spec.band, color="g", alpha=0.05)
    ax[0].legend(fontsize=7)
    ax[0].set_title(f"ASD: spec, +-{res.spec.warning_db:g} dB (dotted), +-{res.spec.abort_db:g} dB (dashed)")
    ax[-1].set_xlabel("frequency [Hz]")
    return save_png(fig, path, dpi=90, margins=stack_margins(fig))


def coherence_plot(res: RandomResult, path: str | Path) -> Path:
    """PNG: coherence of every channel pair, spec (dashed) and response."""
    pl, m = res.plan, _shown(res)
    pairs = list(itertools.combinations(range(len(res.spec.channels)), 2)) or [(0, 0)]
    fig = new_figure(9, 4)
    ax = fig.subplots(1, 1)
    cs, cr = spectra.coherence(pl.S_spec), spectra.coherence(res.S_resp)
    for i, j in pairs:
        line, = ax.semilogx(pl.f[m], cr[m, i, j], lw=0.9,
                            label=f"{res.spec.channels[i]}-{res.spec.channels[j]}")
        ax.semilogx(pl.f[m], cs[m, i, j], "--", color=line.get_color(), lw=0.8)
    ax.set_ylim(-0.02, 1.02)
    ax.set_ylabel("coherence [-]")
    ax.set_xlabel("frequency [Hz]")
    ax.set_title("coherence: response (solid), spec (dashed)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    return save_png(fig, path, dpi=90)


def history_plot(res: RandomResult, path: str | Path) -> Path:
    """PNG: RMS dB error per channel and frame, and the level [dB re full]."""
    e = np.array(res.rms_db)
    k = np.arange(e.shape[0])
    fig = new_figure(9, 3.6)
    ax = fig.subplots(1, 1)
    for i, c in enumerate(res.spec.channels):
        ax.plot(k, e[:, i], "o-", ms=3, label=c)
    ax.plot(k, -np.array(res.levels_db), "k:", label="level below full [dB]")
    ax.axhline(res.spec.warning_db, color="orange", lw=0.8)
    ax.set_xlabel("frame")
    ax.set_ylabel("RMS dB error over the band [dB]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return save_png(fig, path, dpi=90)


def summary_dict(res: RandomResult, tol_db: float) -> dict:
    """Every figure as plain data."""
    pl = res.plan
    e = spectra.db_error(res.S_resp, pl.S_spec, pl.lines)
    coh_s, coh_r = spectra.coherence(pl.S_spec)[pl.lines], spectra.coherence(res.S_resp)[pl.lines]
    n = len(res.spec.channels)
    pairs = {f"{res.spec.channels[i]}-{res.spec.channels[j]}":
             {"spec_mean": float(coh_s[:, i, j].mean()), "response_mean": float(coh_r[:, i, j].mean()),
              "max_abs_dev": float(np.max(np.abs(coh_r[:, i, j] - coh_s[:, i, j])))}
             for i, j in itertools.combinations(range(n), 2)}
    return {"spec": res.spec.source, "channels": list(res.spec.channels), "band_hz": list(res.spec.band),
            "line_spacing_hz": float(pl.f[1]), "lines": int(pl.lines.sum()), "frames": len(res.rms_db),
            "frame_s": res.config.frame * res.dt, "levels_db": res.levels_db,
            "rms_db_history": [r.tolist() for r in res.rms_db], "final_rms_db": res.rms_db[-1].tolist(),
            "lines_beyond_warning": np.sum(np.abs(e) > res.spec.warning_db, axis=0).tolist(),
            "converged_frame": res.converged_frame(tol_db), "tolerance_db": tol_db, "coherence": pairs,
            "caps": res.caps, "notes": res.notes, "aborted": res.aborted,
            "drive_rms_m": np.sqrt(np.mean(res.drive**2, axis=1)).tolist(),
            "predicted_rms": {k: v[0].tolist() for k, v in pl.rms.items()}}


def write_report(res: RandomResult, out_dir: str | Path, tol_db: float, extra: dict | None = None,
                 clock=None) -> Path:
    """``report.md``, ``report.json``, ``spectra.npz``, ``asd.png``, ``coherence.png``, ``db_history.png``;
    ``clock()`` (if given) is read after the figures: the wall time end to end [s]."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    asd_plot(res, out / "asd.png")
    coherence_plot(res, out / "coherence.png")
    history_plot(res, out / "db_history.png")
    np.savez_compressed(out / "spectra.npz", f=res.plan.f, S_spec=res.plan.S_spec, S_resp=res.S_resp,
                        lines=res.plan.lines, channels=np.array(res.spec.channels), rms_db=np.array(res.rms_db))
    data = summary_dict(res, tol_db)
    extra = dict(extra or {})
    if clock is not None:
        extra["wall time end to end [s]"] = clock()
    data["extra"] = extra
    (out / "report.json").write_text(json.dumps(data, indent=2))
    conv = data["converged_frame"]
    lines = [f"# Random vibration control: {res.spec.source or 'spec'}", "",
             f"Channels {', '.join(res.spec.channels)}; band {res.spec.band[0]:g}-{res.spec.band[1]:g} Hz, "
             f"{data['lines']} lines of {data['line_spacing_hz']:.3g} Hz; {data['frames']} frames of "
             f"{data['frame_s']:.3g} s; start {res.config.start_db:g} dB, full level from frame "
             f"{res.config.ramp_frames}; response averaged over the last {res.frames_averaged} frames.", "",
             f"Result: {'ABORTED ' + res.aborted if res.aborted else 'completed'}; every channel within "
             f"{tol_db:g} dB RMS from frame {conv}." if conv is not None else
             f"Result: {'ABORTED ' + res.aborted if res.aborted else 'completed'}; NOT within {tol_db:g} dB RMS.", ""]
    lines += [f"- {k}: {v}" for k, v in (extra or {}).items()]
    lines += [f"- note: {n}" for n in res.notes]
    lines += ["", "| channel | final RMS dB error | lines beyond +-warning |", "|---|---|---|"]
    for c, e, w in zip(res.spec.channels, data["final_rms_db"], data["lines_beyond_warning"]):
        lines.append(f"| {c} | {e:.2f} | {w} |")
    lines += ["", "| pair | spec coherence (mean) | response (mean) | max abs deviation |", "|---|---|---|---|"]
    for k, v in data["coherence"].items():
        lines.append(f"| {k} | {v['spec_mean']:.3f} | {v['response_mean']:.3f} | {v['max_abs_dev']:.3f} |")
    lines += ["", "![ASD](asd.png)", "", "![coherence](coherence.png)", "", "![dB error](db_history.png)", ""]
    p = out / "report.md"
    p.write_text("\n".join(lines))
    return p
