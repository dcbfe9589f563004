"""The one-test summary's HTML page (:func:`render_html`): sections, tables and the embedded figures."""

from __future__ import annotations

import html
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from rig_sim import topics as T

from .. import page
from .result import TestSummary

__all__ = ["fmt", "render_html"]


def fmt(v: Any, spec: str = ".4g") -> str:
    """A cell as text (not escaped): floats with ``spec``, "–" where not finite."""
    if isinstance(v, (float, np.floating)):
        return "–" if not math.isfinite(float(v)) else format(float(v), spec)
    return str(v)


def _table(header: list[str], rows: list[list[Any]], caption: str = "") -> str:
    return page.table(header, rows, caption, fmt)


def render_html(s: TestSummary, figures: Mapping[str, tuple[bytes, str]]) -> str:
    """The summary page; ``figures``: name -> (PNG bytes, alt text)."""
    tid = s.test.get("test_id") or Path(s.bag).name
    title = f"Rig test summary: {tid}"
    p: list[str] = [page.head(title)]
    cls = "fault" if s.fault else ("ok" if s.final_state == "finished" else "note")
    head = (f"Status <b>{html.escape(s.final_state)}</b>; profile {html.escape(str(s.test.get('profile', '?')))}, "
            f"mode {html.escape(str(s.test.get('mode', '?')))}, {s.samples} samples at {s.sample_rate_hz:g} Hz "
            f"({s.duration_s:.3f} s). Bag: {html.escape(s.bag)}")
    p.append(f"<div class='{cls}'>{head}</div>")
    if s.fault:
        p.append(f"<div class='fault'>FAULT: {html.escape(s.fault['reason'])} (post "
                 f"{html.escape(s.fault['post'] or '–')}, limit {html.escape(s.fault['limit'] or '–')}, at "
                 f"{s.fault['elapsed_s']:.3f} s)</div>")
    key = []
    if s.comfort:
        key.append(f"seat a<sub>w</sub> (Wk) = {s.comfort['aw_rms_m_s2']:.3f} m/s² — "
                   f"{html.escape(s.comfort['band'])}")
    for r in s.resonances:
        key.append(f"{html.escape(r['label'])} resonance on {html.escape(r['path'])}: f<sub>n</sub> = "
                   f"{r['fn']:.3f} Hz, ζ = {r['zeta']:.3f} (|H| peak {r['peak']:.2f} at {r['f_peak']:.3f} Hz)")
    for r in s.step[:1] + [x for x in s.step if x["response"].startswith("body heave")]:
        key.append(f"step, {html.escape(r['response'])}: rise {r['rise_time']:.3f} s, overshoot "
                   f"{100 * r['overshoot']:.1f} %, settling ({100 * r['band']:g} %) "
                   f"{fmt(r['settling_time'], '.3f')} s")
    if key:
        p.append("<div class='box'><b>Key results</b><ul>" + "".join(f"<li>{k}</li>" for k in key) + "</ul></div>")
    for n in s.notes:
        p.append(f"<div class='note'>{html.escape(n)}</div>")
    toc = [("test", "Test description and rig parameters"), ("status", "Status"), ("channels", "Channels"),
           ("psd", "Power spectral densities"), ("frf", "Transmissibility"), ("comfort", "Ride comfort (ISO 2631-1)")]
    if s.step:
        toc.append(("step", "Step response"))
    p.append("<nav><b>Contents</b><ol>" + "".join(f"<li><a href='#{a}'>{html.escape(b)}</a></li>" for a, b in toc)
             + "</ol></nav>")

    p.append("<h2 id='test'>Test description and rig parameters</h2>")
    p.append(_table(["field", "value"], [[k, v] for k, v in s.test.items()], f"{T.TEST} (latched test description)"))
    if s.rig_parameters:
        p.append(_table(["rig parameter", "value"], [[k, v] for k, v in s.rig_parameters.items()],
                        "rig parameters set for this test (parameters_yaml); the others are the rig's defaults"))
    else:
        p.append("<p>Rig parameters: all at the rig's defaults (parameters_yaml is empty).</p>")
    if "time" in figures:
        p.append(page.img(*figures["time"]))

    p.append("<h2 id='status'>Status</h2>")
    t0 = s.status[0]["t_ns"] if s.status else 0
    changes = [x for i, x in enumerate(s.status)
               if i == 0 or i == len(s.status) - 1 or (x["state"], x["reason"]) != (s.status[i - 1]["state"],
                                                                                      s.status[i - 1]["reason"])]
    p.append(_table(["t [s]", "state", "reason", "fault post", "fault limit"],
                    [[(x["t_ns"] - t0) / 1e9, x["state"], x["reason"], x["fault_post"], x["fault_limit"]]
                     for x in changes],
                    f"{T.STATUS}: the {len(changes)} changes of {len(s.status)} messages (t from the first; every "
                    "message in summary.json)"))

    p.append("<h2 id='channels'>Channels: peak, RMS, crest factor</h2>")
    p.append("<p>About each channel's first sample (the rig at rest before the test); crest factor = peak / RMS.</p>")
    p.append(_table(["channel", "group", "unit", "peak", "RMS", "crest factor [-]", "value at rest"],
                    [[c["channel"], c["group"], c["unit"], c["peak"], c["rms"], c["crest_factor"], c["rest_value"]]
                     for c in s.channels]))

    p.append("<h2 id='psd'>Power spectral densities</h2>")
    p.append("<p>Welch, Hann segments with 75 % overlap (the PSD integrates to the variance); values in psd.csv.</p>")
    if "psd" in figures:
        p.append(page.img(*figures["psd"]))

    p.append("<h2 id='frf'>Transmissibility</h2>")
    p.append(f"<p>H1 = S<sub>xy</sub>/S<sub>xx</sub> from the post displacement to each response; accelerations "
             f"divided by −(2πf)², so |H| = z<sub>out</sub>/z<sub>post</sub> [-]. Estimate: {html.escape(s.frf_method)}"
             f"{' (deterministic excitation)' if s.frf_method == 'whole record' else ' (Welch averaging)'}; "
             "coherence from Hann segments; shown where the input has power and the coherence is ≥ 0.9. "
             "Resonances: natural frequency f<sub>n</sub> and damping ζ of a pole pair fitted to H1 around the "
             "peak; the |H| peak of a damped, base-excited mode lies a little below f<sub>n</sub>.</p>")
    if s.resonances:
        p.append(_table(["path", "resonance", "f_n [Hz]", "ζ [-]", "|H| peak [-]", "at [Hz]", "coherence [-]",
                         "fit band [Hz]"],
                        [[r["path"], r["label"], r["fn"], r["zeta"], r["peak"], r["f_peak"], r["coherence"],
                          f"{r['band'][0]:.2f}–{r['band'][1]:.2f}"] for r in s.resonances]))
    else:
        p.append("<p>No resonance identified (no pole with coherence ≥ 0.9 in the body / wheel-hop bands).</p>")
    if "frf" in figures:
        p.append(page.img(*figures["frf"]))

    p.append("<h2 id='comfort'>Ride comfort (ISO 2631-1)</h2>")
    if s.comfort:
        c = s.comfort
        p.append(_table(["channel", "weighting", "a_w RMS [m/s²]", "VDV [m/s^1.75]", "comfort band (Annex C)"],
                        [[c["channel"], c["weighting"], c["aw_rms_m_s2"], c["vdv_m_s175"], c["band"]]]))
        p.append("<p>Annex C bands: &lt; 0.315 not uncomfortable; 0.315–0.63 a little uncomfortable; 0.5–1 fairly "
                 "uncomfortable; 0.8–1.6 uncomfortable; 1.25–2.5 very uncomfortable; &gt; 2 extremely "
                 "uncomfortable [m/s²].</p>")
    else:
        p.append("<p>No seat accelerometer in the bag.</p>")
    if s.step:
        p.append("<h2 id='step'>Step response</h2>")
        p.append("<p>Against the commanded post displacement: rise time 10–90 % of the commanded step, overshoot "
                 "beyond the commanded value, settling time from the start of the command until the response stays "
                 "within the band around the commanded value.</p>")
        p.append(_table(["response", "step start [s]", "commanded [m]", "final [m]", "rise time [s]",
                         "overshoot [%]", "settling time [s]", "band [%]", "steady error [%]"],
                        [[r["response"], r["t_step"], r["target"] - r["initial"], r["final"] - r["initial"],
                          r["rise_time"], 100 * r["overshoot"], r["settling_time"], 100 * r["band"],
                          100 * r["steady_error"]] for r in s.step]))
        if "step" in figures:
            p.append(page.img(*figures["step"]))
    p.append("<p>Machine-readable: summary.json, psd.csv, transmissibility.csv; figures as PNG beside this page.</p>")
    p.append("</body></html>")
    return "\n".join(p)
