"""The one-test summary's HTML page (:func:`render_html`): sections, tables and the embedded figures.

Every number is written by :func:`fmt` (no "-0", "–" where not finite) and every cell escaped; one function per
section.
"""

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

Figures = Mapping[str, tuple[bytes, str]]


def fmt(v: Any, spec: str = ".4g") -> str:
    """A cell as text (not escaped): floats with ``spec`` (never "-0"), "–" where not finite or missing."""
    if v is None:
        return "–"
    if isinstance(v, (float, np.floating)):
        return "–" if not math.isfinite(float(v)) else page.no_negative_zero(format(float(v), spec))
    return str(v)


def _table(header: list[str], rows: list[list[Any]], caption: str = "") -> str:
    return page.table(header, rows, caption, fmt)


def _banner(s: TestSummary) -> list[str]:
    cls = "fault" if s.fault else ("ok" if s.final_state == "finished" else "note")
    head = (f"Status <b>{html.escape(s.final_state)}</b>; profile {html.escape(str(s.test.get('profile', '?')))}, "
            f"mode {html.escape(str(s.test.get('mode', '?')))}, {s.samples} samples at {s.sample_rate_hz:g} Hz "
            f"({fmt(s.duration_s, '.3f')} s). Bag: {html.escape(s.bag)}")
    out = [f"<div class='{cls}'>{head}</div>"]
    if s.fault:
        out.append(f"<div class='fault'>FAULT: {html.escape(s.fault['reason'])} (post "
                   f"{html.escape(s.fault['post'] or '–')}, limit {html.escape(s.fault['limit'] or '–')}, at "
                   f"{fmt(s.fault['elapsed_s'], '.3f')} s)</div>")
    return out


def _key_results(s: TestSummary) -> list[str]:
    """One line per named mode (its largest |H| path), the comfort value, the tyre loads and the step."""
    key = []
    if s.comfort:
        key.append(f"seat a<sub>w</sub> (Wk) = {fmt(s.comfort['aw_rms_m_s2'], '.3f')} m/s² — "
                   f"{html.escape(s.comfort['band'])}")
    for m in s.modes:
        on = [r for r in s.resonances if r.get("mode") == m["name"]]
        best = max(on, key=lambda r: r["peak"], default=None)
        where = (f" (|H| peak {fmt(best['peak'], '.2f')} at {fmt(best['f_peak'], '.3f')} Hz on "
                 f"{html.escape(best['path'])})" if best else "")
        key.append(f"{html.escape(m['name'])} mode: f<sub>n</sub> = {fmt(m['fn'], '.3f')} Hz, "
                   f"ζ = {fmt(m['zeta'], '.3f')}{where}")
    if s.tyre:
        worst = max(s.tyre, key=lambda r: r["rms_ratio"])
        key.append(f"tyre dynamic load: largest at {worst['corner']}, RMS {fmt(100 * worst['rms_ratio'], '.1f')} % "
                   f"and peak {fmt(100 * worst['peak_ratio'], '.0f')} % of its static load")
    for r in s.step[:1] + [x for x in s.step if x["response"].startswith("body heave")]:
        key.append(f"step, {html.escape(r['response'])}: rise {fmt(r['rise_time'], '.3f')} s, overshoot "
                   f"{fmt(100 * r['overshoot'], '.1f')} %, settling ({fmt(100 * r['band'], 'g')} %) "
                   f"{fmt(r['settling_time'], '.3f')} s")
    if not key:
        return []
    return ["<div class='box'><b>Key results</b><ul>" + "".join(f"<li>{k}</li>" for k in key) + "</ul></div>"]


def _test_section(s: TestSummary, figures: Figures) -> list[str]:
    out = ["<h2 id='test'>Test description and rig parameters</h2>"]
    rows = s.test_rows or [[k, v, ""] for k, v in s.test.items()]
    out.append(_table(["field", "value", "unit"], rows,
                      f"{T.TEST} (latched test description): the fields of a {s.test.get('profile', '?')} test"))
    if s.rig_parameters:
        out.append(_table(["rig parameter", "value"], [[k, v] for k, v in s.rig_parameters.items()],
                          "rig parameters set for this test (parameters_yaml); the others are the rig's defaults"))
    else:
        out.append("<p>Rig parameters: all at the rig's defaults (parameters_yaml is empty).</p>")
    if "time" in figures:
        out.append(page.img(*figures["time"]))
    return out


def _status_section(s: TestSummary) -> list[str]:
    t0 = s.status[0]["t_ns"] if s.status else 0
    changes = [x for i, x in enumerate(s.status)
               if i == 0 or i == len(s.status) - 1 or (x["state"], x["reason"]) != (s.status[i - 1]["state"],
                                                                                      s.status[i - 1]["reason"])]
    return ["<h2 id='status'>Status</h2>",
            _table(["t [s]", "state", "reason", "fault post", "fault limit"],
                   [[(x["t_ns"] - t0) / 1e9, x["state"], x["reason"], x["fault_post"] or "–", x["fault_limit"] or "–"]
                    for x in changes],
                   f"{T.STATUS}: the {len(changes)} changes of {len(s.status)} messages (t from the first; every "
                   "message in summary.json)")]


def _channel_sections(s: TestSummary, figures: Figures) -> list[str]:
    out = ["<h2 id='channels'>Channels: peak, RMS, crest factor</h2>",
           "<p>About each channel's first sample (the rig at rest before the test); crest factor = peak / RMS.</p>",
           _table(["channel", "group", "unit", "peak", "RMS", "crest factor [-]", "value at rest"],
                  [[c["channel"], c["group"], c["unit"], c["peak"], c["rms"], c["crest_factor"], c["rest_value"]]
                   for c in s.channels]),
           "<h2 id='psd'>Power spectral densities</h2>",
           "<p>Welch, Hann segments with 75 % overlap (the PSD integrates to the variance); values in psd.csv.</p>"]
    if "psd" in figures:
        out.append(page.img(*figures["psd"]))
    return out


def _frf_section(s: TestSummary, figures: Figures) -> list[str]:
    out = ["<h2 id='frf'>Transmissibility and modes</h2>",
           f"<p>H1 = S<sub>xy</sub>/S<sub>xx</sub> from the post displacement to each response; accelerations "
           f"divided by −(2πf)², so |H| = z<sub>out</sub>/z<sub>post</sub> [-]. Pitch and roll: from the posts' "
           f"pitch (front − rear)/2 or roll (left − right)/2 to the same combination of the four corner "
           f"accelerometers. Estimate: {html.escape(s.frf_method)}"
           f"{' (deterministic excitation)' if s.frf_method == 'whole record' else ' (Welch averaging)'}; "
           "coherence from Hann segments; shown where the input has power and the coherence is ≥ 0.9. "
           "Resonances: natural frequency f<sub>n</sub> and damping ζ of a pole pair fitted to H1 around the "
           "peak; the |H| peak of a damped, base-excited mode lies a little below f<sub>n</sub>.</p>"]
    if s.modes:
        coords = list(s.modes[0]["components"])
        out.append("<p>Modes named by their shapes: each distinct pole fitted to the H1 of the body's heave, "
                   "pitch and roll (at the corners) and of every wheel; the largest component names the mode.</p>")
        out.append(_table(["mode", "f_n [Hz]", "ζ [-]", *[f"{c} [m/m]" for c in coords]],
                          [[m["name"], m["fn"], m["zeta"], *[m["components"][c] for c in coords]] for m in s.modes],
                          "modal components: each coordinate's own resonant peak per metre of FL post motion"))
    if s.resonances:
        out.append(_table(["path", "mode", "f_n [Hz]", "ζ [-]", "|H| peak [-]", "at [Hz]", "coherence [-]",
                           "fit band [Hz]"],
                          [[r["path"], r.get("mode", r["label"]), r["fn"], r["zeta"], r["peak"], r["f_peak"],
                            r["coherence"], f"{r['band'][0]:.2f}–{r['band'][1]:.2f}"] for r in s.resonances]))
    else:
        out.append("<p>No resonance identified (no pole with coherence ≥ 0.9 in the body / wheel-hop bands).</p>")
    if "frf" in figures:
        out.append(page.img(*figures["frf"]))
    if s.mimo:
        out.append("<p>MIMO transmissibility (the posts move independently): the four-input H1 from each post to the "
                   "body, S<sub>uu</sub> H<sup>T</sup> = S<sub>uy</sub> per frequency; at low frequency the four "
                   "|H| add up to about 1 for the body's heave.</p>")
        out.append(_table(["output", "post", "|H| below 0.8 Hz [-]", "|H| peak [-]", "at [Hz]"],
                          [[r["output"], r["post"], r["low_frequency"], r["peak"], r["f_peak"]] for r in s.mimo]))
        if "mimo" in figures:
            out.append(page.img(*figures["mimo"]))
    return out


def _tyre_section(s: TestSummary) -> list[str]:
    out = ["<h2 id='tyre'>Road holding: dynamic tyre load</h2>"]
    if not s.tyre:
        return [*out, "<p>No wheel motion in the bag (no /suspension/state): no tyre load.</p>"]
    out.append("<p>F<sub>dyn</sub> = k<sub>t</sub> (z<sub>post</sub> − z<sub>u</sub>) per corner (the post is the "
               "road at the tyre), against the static corner load of the vehicle file; an RMS above about 30 % of "
               "the static load means poor road holding, a total load of 0 a wheel off the road. Off its pad: "
               "F<sub>dyn</sub> ≤ −(the load the model's tyre loses, the axle's mean static load); a linear tyre "
               "holds the wheel down, so there it is where a real wheel would have lifted off.</p>")
    out.append(_table(["corner", "k_t [N/m]", "static load [N]", "RMS F_dyn [N]", "RMS / static [%]",
                       "peak |F_dyn| [N]", "peak / static [%]", "least load [N]", "without load [s]",
                       "off its pad [% of time]", "longest off [s]"],
                      [[r["corner"], r["kt_n_m"], r["static_n"], r["rms_n"], 100 * r["rms_ratio"], r["peak_n"],
                        100 * r["peak_ratio"], r["min_total_n"], r["no_load_s"], 100 * r["off_pad_share"],
                        r["off_pad_longest_s"]] for r in s.tyre]))
    return out


def _comfort_section(s: TestSummary) -> list[str]:
    out = ["<h2 id='comfort'>Ride comfort (ISO 2631-1)</h2>"]
    if not s.comfort:
        return [*out, "<p>No seat accelerometer in the bag.</p>"]
    c = s.comfort
    out.append(_table(["channel", "weighting", "a_w RMS [m/s²]", "VDV [m/s^1.75]", "comfort band (Annex C)"],
                      [[c["channel"], c["weighting"], c["aw_rms_m_s2"], c["vdv_m_s175"], c["band"]]]))
    out.append("<p>Annex C bands: &lt; 0.315 not uncomfortable; 0.315–0.63 a little uncomfortable; 0.5–1 fairly "
               "uncomfortable; 0.8–1.6 uncomfortable; 1.25–2.5 very uncomfortable; &gt; 2 extremely "
               "uncomfortable [m/s²].</p>")
    return out


def _step_section(s: TestSummary, figures: Figures) -> list[str]:
    if not s.step:
        return []
    out = ["<h2 id='step'>Step response</h2>",
           "<p>Against the commanded post displacement: rise time 10–90 % of the commanded step, overshoot "
           "beyond the commanded value, settling time from the start of the command until the response stays "
           "within the band around the commanded value.</p>",
           _table(["response", "step start [s]", "commanded [m]", "final [m]", "rise time [s]", "overshoot [%]",
                   "settling time [s]", "band [%]", "steady error [%]"],
                  [[r["response"], r["t_step"], r["target"] - r["initial"], r["final"] - r["initial"],
                    r["rise_time"], 100 * r["overshoot"], r["settling_time"], 100 * r["band"],
                    100 * r["steady_error"]] for r in s.step])]
    if "step" in figures:
        out.append(page.img(*figures["step"]))
    return out


def render_html(s: TestSummary, figures: Figures) -> str:
    """The summary page; ``figures``: name -> (PNG bytes, alt text)."""
    tid = s.test.get("test_id") or Path(s.bag).name
    p: list[str] = [page.head(f"Rig test summary: {tid}"), *_banner(s), *_key_results(s)]
    p += [f"<div class='note'>{html.escape(n)}</div>" for n in s.notes]
    toc = [("test", "Test description and rig parameters"), ("status", "Status"), ("channels", "Channels"),
           ("psd", "Power spectral densities"), ("frf", "Transmissibility and modes"),
           ("tyre", "Road holding: dynamic tyre load"), ("comfort", "Ride comfort (ISO 2631-1)")]
    if s.step:
        toc.append(("step", "Step response"))
    p.append("<nav><b>Contents</b><ol>" + "".join(f"<li><a href='#{a}'>{html.escape(b)}</a></li>" for a, b in toc)
             + "</ol></nav>")
    p += [*_test_section(s, figures), *_status_section(s), *_channel_sections(s, figures), *_frf_section(s, figures),
          *_tyre_section(s), *_comfort_section(s), *_step_section(s, figures)]
    p.append("<p>Machine-readable: summary.json, psd.csv, transmissibility.csv; figures as PNG beside this page.</p>")
    p.append("</body></html>")
    return "\n".join(p)
