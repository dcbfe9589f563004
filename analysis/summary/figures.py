"""Figures of the one-test summary: time histories, PSDs, transmissibility, step.

Each function returns (PNG bytes, alt text); the alt text says what the figure shows and its main numbers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rig_sim import topics as T
from rig_sim.layout import DISP_CHANNELS, POSTS

from ..figures import grid_and_legends, png_bytes, stack_figure
from .result import TestSummary

__all__ = ["all_figures", "frf_axes", "frf_figure", "mimo_figure", "place_labels", "psd_figure", "step_figure",
           "time_figure"]


def _posts(s: TestSummary) -> tuple[np.ndarray, int, dict[str, np.ndarray]]:
    """Time since the first sample [s], the sample count and the actuator-state fields (SI) of the summary."""
    return s.arrays["t"], s.arrays["n"], s.arrays["streams"][T.ACTUATOR].fields


def time_figure(s: TestSummary) -> tuple[bytes, str]:
    """Post displacements (measured and commanded FL), body accelerometers, string pots."""
    t, n, act = _posts(s)
    sen = s.arrays["streams"][T.SENSORS].fields
    fig = stack_figure(10, 7.5, title=True)
    ax = fig.subplots(3, 1, sharex=True)
    for p in POSTS:
        ax[0].plot(t, 1e3 * act[f"{p}.displacement"][:n], lw=0.9, label=f"post {p.upper()}")
    ax[0].plot(t, 1e3 * act["fl.command_displacement"][:n], "k:", lw=0.9, label="commanded FL")
    ax[0].set_ylabel("post displacement [mm]")
    for name in ("acc_cg", "acc_seat", "acc_strut_fl", "acc_shock_rl"):
        if name in sen:
            ax[1].plot(t, sen[name][:n], lw=0.8, label=name)
    ax[1].set_ylabel("acceleration [m/s²]")
    for name in DISP_CHANNELS:
        if name in sen:
            ax[2].plot(t, 1e3 * (sen[name][:n] - sen[name][0]), lw=0.9, label=name)
    ax[2].set_ylabel("string pot change [mm]")
    ax[2].set_xlabel("time since the first sample [s]")
    grid_and_legends(ax, loc="upper right", fontsize=8)
    ax[0].set_title(f"{s.test.get('test_id', '')}: {s.test.get('profile', '')} / {s.test.get('mode', '')} — "
                    f"{s.final_state}")
    pk = {c["channel"]: c["peak"] for c in s.channels}
    alt = (f"Time histories over {s.duration_s:.1f} s: four post displacements (peak FL "
           f"{1e3 * pk.get('fl.displacement', float('nan')):.2f} mm) with the FL command, body accelerations "
           f"(peak acc_cg {pk.get('acc_cg', float('nan')):.3g} m/s²) and the two string pots.")
    return png_bytes(fig), alt


def psd_figure(s: TestSummary) -> tuple[bytes, str]:
    """PSD of post displacement (top) and of the responses (bottom), log-log."""
    psds = s.arrays["psd"]
    fig = stack_figure(10, 7)
    ax = fig.subplots(2, 1, sharex=True)
    fmax = 0.0
    for label, (f, p, unit) in psds.items():
        a = ax[0] if label.startswith("post") or label.startswith("disp") else ax[1]
        m = (f > 0) & (p > 0)
        if m.any():
            a.loglog(f[m], p[m], lw=0.9, label=f"{label} [{unit}]")
            fmax = max(fmax, float(f[m][-1]))
    ax[0].set_ylabel("displacement PSD [m²/Hz]")
    ax[1].set_ylabel("acceleration PSD [(m/s²)²/Hz]")
    ax[1].set_xlabel("frequency [Hz]")
    grid_and_legends(ax, "both", fontsize=8)
    alt = (f"Welch power spectral densities (log-log, up to {fmax:.0f} Hz) of the FL and RL post displacements and "
           f"string pot (top) and of the CG, seat, FL strut-top and FL hub accelerations (bottom).")
    return png_bytes(fig), alt


def place_labels(ax: Any, items: list[tuple[float, str, str]], y0: float = 0.97, step: float = 0.075) -> list[Any]:
    """Texts ``(x [data], label, colour)`` at the top of ``ax``, each moved down by ``step`` (axes fraction) until
    its box, measured by the renderer, overlaps no label placed before it; returns the texts."""
    fig = ax.figure
    renderer = fig.canvas.get_renderer()
    placed: list[Any] = []
    for x, label, colour in sorted(items):
        y = y0
        txt = ax.text(x, y, label, transform=ax.get_xaxis_transform(), fontsize=7, color=colour, ha="left",
                      va="top", bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.8})
        if txt.get_window_extent(renderer).x1 > ax.get_window_extent(renderer).x1:
            txt.set_ha("right")  # a label at the right edge reads leftwards from its line
        for _ in range(40):
            box = txt.get_window_extent(renderer)
            if not any(box.overlaps(o.get_window_extent(renderer)) for o in placed):
                break
            y -= step
            txt.set_y(y)
        placed.append(txt)
    return placed


def frf_axes(s: TestSummary) -> Any:
    """The transmissibility figure itself: |H|, phase and coherence of every path, one label per named mode."""
    frfs = s.arrays["frf"]
    fig = stack_figure(10, 9)
    ax = fig.subplots(3, 1, sharex=True)
    colors = {}
    for label, fr in frfs.items():
        v = fr.valid
        line, = ax[0].semilogy(fr.f, np.where(v, fr.magnitude, np.nan), lw=1.0, label=label)
        colors[label] = line.get_color()
        ax[1].plot(fr.f, np.where(v, fr.phase_deg, np.nan), lw=1.0, color=line.get_color())
        ax[2].plot(fr.f_coh, fr.coherence, lw=0.8, color=line.get_color())
    for r in s.resonances:
        ax[0].plot([r["f_peak"]], [r["peak"]], "o", color=colors.get(r["path"], "k"), ms=4)
    fmax = max((float(fr.f[fr.valid][-1]) for fr in frfs.values() if fr.valid.any()), default=25.0)
    ax[0].set_xscale("log")
    ax[0].set_xlim(0.3, min(1.3 * fmax, s.sample_rate_hz / 2))
    ax[0].set_ylabel("|H| = z_out / z_post [-]")
    ax[1].set_ylabel("phase [deg]")
    ax[2].set_ylabel("coherence [-]")
    ax[2].set_ylim(0, 1.05)
    ax[2].set_xlabel("frequency [Hz]")
    grid_and_legends(ax, "both", fontsize=7, loc="lower left")  # only |H| has labelled lines
    for m in s.modes:
        ax[0].axvline(m["fn"], color="0.35", ls="--", lw=0.8)
    fig.canvas.draw()  # the layout first: the labels are placed on the final axes
    place_labels(ax[0], [(m["fn"], f" {m['name']} {m['fn']:.2f} Hz", "0.2") for m in s.modes])
    return fig


def frf_figure(s: TestSummary) -> tuple[bytes, str]:
    """|H|, phase and coherence of every transmissibility path, the named modes marked."""
    fig = frf_axes(s)
    res = "; ".join(f"{m['name']} {m['fn']:.2f} Hz" for m in s.modes)
    alt = (f"Transmissibility |H1| (log scale), phase and coherence from the posts to body CG, seat, FL hub, FL strut "
           f"top and RL shock top (and body pitch / roll where the posts move so); modes marked by dashed lines: "
           f"{res or 'none identified'}.")
    return png_bytes(fig), alt


def step_figure(s: TestSummary) -> tuple[bytes, str]:
    """Step responses normalised by the commanded step, with the settling band."""
    t, n, act = _posts(s)
    st = s.arrays["streams"].get(T.STATE)
    fig = stack_figure(10, 4.5)
    ax = fig.subplots(1, 1)
    cmd = act["fl.command_displacement"][:n]
    step = float(cmd[-1] - cmd[0]) or 1.0
    ax.plot(t, (cmd - cmd[0]) / step, "k:", lw=1, label="commanded FL")
    ax.plot(t, (act["fl.displacement"][:n] - cmd[0]) / step, lw=1, label="post FL")
    if st is not None and "heave" in st.fields:
        ax.plot(t, (st.fields["heave"][:n] - cmd[0]) / step, lw=1, label="body heave (CG)")
    band = s.step[0]["band"] if s.step else 0.02
    ax.axhspan(1 - band, 1 + band, color="0.85", label=f"±{100 * band:g} % band")
    ax.set_xlabel("time since the first sample [s]")
    ax.set_ylabel("response / commanded step [-]")
    grid_and_legends(ax, fontsize=8)
    body = next((r for r in s.step if r["response"].startswith("body heave")), None)
    alt = (f"Step responses normalised by the commanded {1e3 * step:.1f} mm step: command, FL post and body heave"
           + (f" (overshoot {100 * body['overshoot']:.1f} %, settling {body['settling_time']:.2f} s)" if body else "")
           + f", with the ±{100 * band:g} % settling band.")
    return png_bytes(fig), alt


def mimo_figure(s: TestSummary) -> tuple[bytes, str]:
    """|H| from each post to each body output of the four-input H1."""
    m = s.arrays["mimo"]
    fig = stack_figure(10, 3.2 * len(m["outputs"]))
    axes = np.atleast_1d(fig.subplots(len(m["outputs"]), 1, sharex=True))
    for i, (ax, o) in enumerate(zip(axes, m["outputs"])):
        for k, p in enumerate(m["posts"]):
            ax.loglog(m["f"][m["valid"]], np.abs(m["H"][m["valid"], i, k]), lw=1.0, label=f"post {p}")
        ax.set_ylabel(f"|H| post -> {o} [-]")
    grid_and_legends(axes, "both", fontsize=7, loc="lower left")
    axes[-1].set_xlabel("frequency [Hz]")
    alt = (f"MIMO transmissibility |H| from each of the four independently moving posts to "
           f"{' and '.join(m['outputs'])} (four-input H1), log-log, where the multiple coherence is >= 0.9.")
    return png_bytes(fig), alt


def all_figures(s: TestSummary) -> dict[str, tuple[bytes, str]]:
    """name -> (PNG, alt text) of every figure that applies to ``s``."""
    out: dict[str, Any] = {"time": time_figure(s), "psd": psd_figure(s)}
    if s.arrays["frf"]:
        out["frf"] = frf_figure(s)
    if s.step:
        out["step"] = step_figure(s)
    if s.arrays.get("mimo"):
        out["mimo"] = mimo_figure(s)
    return out
