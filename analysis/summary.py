"""One-page summary of one rig test, from its bag alone: ``python -m analysis summary BAG [-o DIR]``.

Writes into DIR (default ``<BAG>_summary`` next to the bag):

- ``summary.html``: one self-contained page (figures embedded as PNG data URIs, no external resource): the test
  description and rig parameters, the status history with the fault and its reason, per channel peak / RMS /
  crest factor with units, Welch PSDs, transmissibility |H1| post -> body (acc_cg, acc_seat), post -> hub,
  post -> strut top (and post RL -> rear shock top) with phase and coherence and the body / wheel-hop resonances
  marked, the ISO 2631-1 Wk-weighted seat RMS with its comfort band, and for steps the rise time, overshoot and
  settling time against the commanded value;
- the same figures as ``*.png``; ``summary.json`` (every number); ``psd.csv`` and ``transmissibility.csv``
  (the spectra).

Every number comes from the logged topics (``/rig/test``, ``/rig/status``, ``/rig/actuator_state``,
``/suspension/sensors``, ``/suspension/state``); units are the ``[unit]`` comments of the message definitions.
Peak, RMS and crest factor are taken about each channel's first sample (the rig at rest before the test), as a
DAQ zeroed at rest reports them.
"""

from __future__ import annotations

import csv
import html
import json
import math
import re
import sys
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rig_sim.bag import BagError, open_bag

from . import metrics as M
from . import page
from . import spectra as SP

__all__ = ["CHANNEL_GROUPS", "PATHS", "TestSummary", "run_after_test", "summarize", "write_summary"]

POSTS = ("fl", "fr", "rl", "rr")
#: channels of the statistics table: (group, topic, field) ; the label is the field name
CHANNEL_GROUPS: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("posts (measured displacement)", "/rig/actuator_state", tuple(f"{p}.displacement" for p in POSTS)),
    ("accelerometers", "/suspension/sensors",
     ("acc_strut_fl", "acc_strut_fr", "acc_shock_rl", "acc_shock_rr", "acc_seat", "acc_cg", "acc_hub_fl")),
    ("string pots", "/suspension/sensors", ("disp_strut_fl", "disp_strut_fr")),
    ("control-arm angle θ", "/suspension/state", ("fl.theta", "fr.theta")),
    ("suspension relative displacement d", "/suspension/state", tuple(f"{p}.d" for p in POSTS)),
)

#: transmissibility paths: name -> (input post, output topic, output field, output is an acceleration)
PATHS: dict[str, tuple[str, str, str, bool]] = {
    "post FL -> body CG (acc_cg)": ("fl", "/suspension/sensors", "acc_cg", True),
    "post FL -> seat (acc_seat)": ("fl", "/suspension/sensors", "acc_seat", True),
    "post FL -> hub FL (acc_hub_fl)": ("fl", "/suspension/sensors", "acc_hub_fl", True),
    "post FL -> strut top FL (acc_strut_fl)": ("fl", "/suspension/sensors", "acc_strut_fl", True),
    "post RL -> shock top RL (acc_shock_rl)": ("rl", "/suspension/sensors", "acc_shock_rl", True),
}
#: where resonances are looked for: (f_lo [Hz], f_hi [Hz], pole pairs fitted). A car's body modes lie at 1-2 Hz
#: (two bounce modes, front- and rear-dominated), wheel hop at 10-18 Hz
BODY_BAND = (0.7, 2.5, 2)
WHEEL_HOP_BAND = (6.0, 30.0, 1)
#: profiles whose excitation is deterministic and starts/ends at rest (whole-record H1)
DETERMINISTIC = ("step", "sine", "sweep", "bounce")
#: PSD channels: (label, topic, field)
PSD_CHANNELS = (
    ("post FL displacement", "/rig/actuator_state", "fl.displacement"),
    ("post RL displacement", "/rig/actuator_state", "rl.displacement"),
    ("acc_cg", "/suspension/sensors", "acc_cg"),
    ("acc_seat", "/suspension/sensors", "acc_seat"),
    ("acc_strut_fl", "/suspension/sensors", "acc_strut_fl"),
    ("acc_hub_fl", "/suspension/sensors", "acc_hub_fl"),
    ("disp_strut_fl", "/suspension/sensors", "disp_strut_fl"),
)
_UNIT_RE = re.compile(r"\[([^\]]+)\]")


# ----------------------------------------------------------------------------------------------------------------------
def _msg_units(msgtype: str, prefix: str = "") -> dict[str, str]:
    """Field (dotted) -> unit from the ``[unit]`` comments of the .msg definition (nested types recursed)."""
    from rig_sim.bag.typesys import raw_msg_text

    text = raw_msg_text(msgtype) or ""
    pkg = msgtype.split("/")[0]
    out: dict[str, str] = {}
    for line in text.splitlines():
        code, _, comment = line.partition("#")
        parts = code.split()
        if len(parts) != 2 or "=" in code:
            continue
        typ, name = parts
        base = typ.replace("[]", "")
        if base[:1].isupper() or "/" in base:
            full = base if base.count("/") == 2 else (f"{base.split('/')[0]}/msg/{base.split('/')[1]}" if "/" in base
                                                      else f"{pkg}/msg/{base}")
            if not full.startswith(("std_msgs", "builtin_interfaces")):
                out.update(_msg_units(full, f"{prefix}{name}."))
            continue
        m = _UNIT_RE.findall(comment)
        if m:
            out[prefix + name] = m[-1]
    return out


def _stats(x: np.ndarray) -> dict[str, float]:
    dev = np.asarray(x, dtype=float) - float(x[0])
    pk = M.peak(dev)
    r = M.rms(dev)
    return {"peak": pk, "rms": r, "crest_factor": pk / r if r > 0 else float("nan"), "rest_value": float(x[0])}


@dataclass
class TestSummary:
    """Everything :func:`write_summary` shows; ``to_dict`` is ``summary.json``."""

    bag: str
    test: dict[str, Any]
    rig_parameters: dict[str, Any]
    status: list[dict[str, Any]]
    final_state: str
    fault: dict[str, str] | None
    samples: int
    sample_rate_hz: float
    duration_s: float
    channels: list[dict[str, Any]]
    comfort: dict[str, Any] | None
    step: list[dict[str, Any]]
    resonances: list[dict[str, Any]]
    frf_method: str
    notes: list[str] = field(default_factory=list)
    # arrays for figures and CSV (not in summary.json)
    arrays: dict[str, Any] = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN -> None)."""
        d = asdict(self)
        d.pop("arrays")
        return _clean(d)


def _clean(o: Any) -> Any:
    if isinstance(o, dict):
        return {k: _clean(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_clean(v) for v in o]
    if isinstance(o, (float, np.floating)):
        return None if not math.isfinite(float(o)) else float(o)
    if isinstance(o, np.integer):
        return int(o)
    return o


def _status_list(bag: Any) -> list[dict[str, Any]]:
    if "/rig/status" not in bag.topics:
        return []
    out = []
    for rec in bag.read_messages("/rig/status"):
        m = rec.msg
        st = m["header"]["stamp"]
        out.append({"t_ns": st["sec"] * 1_000_000_000 + st["nanosec"], "state": m.get("state_name", ""),
                    "reason": m.get("reason", ""), "fault_post": m.get("fault_post", ""),
                    "fault_limit": m.get("fault_limit", ""), "elapsed_s": float(m.get("elapsed", 0.0))})
    return out


def summarize(bag_path: str | Path) -> TestSummary:
    """Read the bag and compute every number of the summary (see the module doc)."""
    notes: list[str] = []
    with open_bag(bag_path) as bag:
        needed = ["/rig/actuator_state", "/suspension/sensors"]
        missing = [t for t in needed if t not in bag.topics or bag.topics[t].count == 0]
        if missing:
            raise BagError(f"{bag_path}: no samples on {missing}: a summary needs the posts and the sensors")
        test = bag.test_description() or {}
        status = _status_list(bag)
        names = [t for t in ("/rig/actuator_state", "/suspension/sensors", "/suspension/state") if t in bag.topics]
        streams = bag.read_many(names)
        types = {t: bag.topics[t].type for t in names}
    act, sen = streams["/rig/actuator_state"], streams["/suspension/sensors"]
    if len(act) != len(sen) or not np.array_equal(act.index, sen.index):
        n = min(len(act), len(sen))
        notes.append(f"actuator ({len(act)}) and sensor ({len(sen)}) samples differ; the first {n} are used")
    n = min(len(s) for s in streams.values())
    t = (act.t_ns[:n] - act.t_ns[0]) / 1e9  # from the integer stamps: epoch seconds in float64 lose 0.2 us
    fs = SP.sample_rate(t)
    units: dict[str, dict[str, str]] = {tp: _msg_units(ty) for tp, ty in types.items()}

    def col(topic: str, name: str) -> np.ndarray:
        return np.asarray(streams[topic].fields[name][:n], dtype=float)

    # --- per channel statistics
    channels = []
    for group, topic, fields in CHANNEL_GROUPS:
        if topic not in streams:
            continue
        for name in fields:
            if name not in streams[topic].fields:
                continue
            channels.append({"group": group, "channel": name, "topic": topic,
                             "unit": units[topic].get(name, ""), **_stats(col(topic, name))})

    # --- PSDs
    psds: dict[str, tuple[np.ndarray, np.ndarray, str]] = {}
    for label, topic, name in PSD_CHANNELS:
        if topic in streams and name in streams[topic].fields:
            f, p = SP.psd(col(topic, name), fs)
            u = units[topic].get(name, "")
            psds[label] = (f, p, f"({u})^2/Hz" if u else "1/Hz")

    # --- transmissibility and resonances
    profile = str(test.get("profile", ""))
    deterministic = profile in DETERMINISTIC
    frfs: dict[str, SP.Frf] = {}
    resonances = []
    for label, (post, topic, name, is_acc) in PATHS.items():
        if topic not in streams or name not in streams[topic].fields:
            continue
        x = col("/rig/actuator_state", f"{post}.displacement")
        if np.ptp(x) <= 0:
            continue
        frf = SP.transmissibility(x, col(topic, name), fs, output_is_acceleration=is_acc,
                                  deterministic=deterministic)
        frfs[label] = frf
        bands = {"wheel hop": WHEEL_HOP_BAND} if "hub" in label else {"body": BODY_BAND}
        for r in SP.find_resonances(frf, bands):
            resonances.append({"path": label, **asdict(r)})
    fl = col("/rig/actuator_state", "fl.displacement")
    differ = [p.upper() for p in POSTS[1:]
              if np.max(np.abs(col("/rig/actuator_state", f"{p}.displacement") - fl)) > 0.01 * max(np.ptp(fl), 1e-12)]
    if differ:
        notes.append(f"posts {', '.join(differ)} do not move as FL (mode {test.get('mode', '?')}, profile "
                     f"{profile or '?'}): each H1 is from one post while the others also drive the body, so body "
                     "paths are single-input views of a multi-input response (the coherence shows how much); the "
                     "FL hub's wheel hop is driven by its own post and stays valid")
    if frfs and not any(f.valid.any() for f in frfs.values()):
        notes.append("no frequency band with input power and coherence >= 0.9: no resonance identified")

    # --- ISO 2631-1 seat comfort
    comfort = None
    if "acc_seat" in sen.fields:
        aw = M.wk_filter(col("/suspension/sensors", "acc_seat"), fs, "iir")
        awr = M.rms(aw)
        comfort = {"channel": "acc_seat", "weighting": "Wk (ISO 2631-1:1997, vertical, seated)", "aw_rms_m_s2": awr,
                   "vdv_m_s175": M.vdv(aw, fs), "band": SP.comfort_band(awr),
                   "window_s": [float(t[0]), float(t[-1])]}

    # --- step metrics against the commanded value
    step = []
    if profile == "step" or (profile == "" and np.ptp(col("/rig/actuator_state", "fl.command_displacement")) > 0):
        cmd = col("/rig/actuator_state", "fl.command_displacement")
        candidates = [(f"post {p.upper()} displacement", col("/rig/actuator_state", f"{p}.displacement"),
                       col("/rig/actuator_state", f"{p}.command_displacement"), "m") for p in POSTS]
        if "/suspension/state" in streams:
            st = streams["/suspension/state"].fields
            if "heave" in st:
                candidates.append(("body heave (CG)", col("/suspension/state", "heave"), cmd, "m"))
            for p in ("fl", "rl"):
                if f"{p}.zs" in st:
                    candidates.append((f"body at corner {p.upper()} (zs)", col("/suspension/state", f"{p}.zs"),
                                       col("/rig/actuator_state", f"{p}.command_displacement"), "m"))
        for label, y, c, u in candidates:
            r = SP.step_response(t, c, y)
            if r is not None:
                step.append({"response": label, "unit": u, **asdict(r)})

    fault = None
    final = status[-1]["state"] if status else "unknown (no /rig/status)"
    for s in status:
        if s["state"] == "fault":
            fault = {"reason": s["reason"], "post": s["fault_post"], "limit": s["fault_limit"],
                     "elapsed_s": s["elapsed_s"]}
    rig_params: dict[str, Any] = {}
    py = test.get("parameters_yaml") or ""
    if py.strip():
        try:
            rig_params = dict(yaml.safe_load(py) or {})
        except yaml.YAMLError as exc:
            notes.append(f"parameters_yaml of /rig/test does not parse: {exc}")
    test_fields = {k: v for k, v in test.items() if k != "parameters_yaml"}
    if isinstance(test_fields.get("start_stamp"), dict):
        s0 = test_fields["start_stamp"]
        test_fields["start_stamp"] = f"{s0.get('sec', 0)}.{int(s0.get('nanosec', 0)):09d} s"
    arrays = {"t": t, "psd": psds, "frf": frfs, "streams": streams, "n": n, "units": units}
    return TestSummary(str(bag_path), test_fields, rig_params, status, final, fault, n, fs, float(t[-1]), channels,
                       comfort, step, resonances, "whole record" if deterministic else "welch", notes, arrays)


# ----------------------------------------------------------------------------------------------------------------------
def _fmt(v: Any, spec: str = ".4g") -> str:
    """A cell as text (not escaped): floats with ``spec``, "–" where not finite."""
    if isinstance(v, (float, np.floating)):
        return "–" if not math.isfinite(float(v)) else format(float(v), spec)
    return str(v)


def _table(header: list[str], rows: list[list[Any]], caption: str = "") -> str:
    return page.table(header, rows, caption, _fmt)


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
                   f"{_fmt(r['settling_time'], '.3f')} s")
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
    p.append(_table(["field", "value"], [[k, v] for k, v in s.test.items()], "/rig/test (latched test description)"))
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
                    f"/rig/status: the {len(changes)} changes of {len(s.status)} messages (t from the first; every "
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


def _write_csvs(s: TestSummary, out: Path) -> None:
    psds = s.arrays["psd"]
    if psds:
        f = next(iter(psds.values()))[0]
        with (out / "psd.csv").open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["f_Hz"] + [f"{k} [{u}]" for k, (_, _, u) in psds.items()])
            for i in range(f.size):
                w.writerow([repr(float(f[i]))] + [repr(float(v[1][i])) for v in psds.values()])
    frfs: dict[str, SP.Frf] = s.arrays["frf"]
    if frfs:
        f = next(iter(frfs.values())).f
        with (out / "transmissibility.csv").open("w", newline="") as fh:
            w = csv.writer(fh)
            hdr = ["f_Hz"]
            for k in frfs:
                hdr += [f"{k} |H| [-]", f"{k} phase [deg]", f"{k} coherence [-]", f"{k} valid"]
            w.writerow(hdr)
            cols = []
            for fr in frfs.values():
                cols += [fr.magnitude, fr.phase_deg, fr.coherence_at(fr.f), fr.valid.astype(int)]
            for i in range(f.size):
                w.writerow([repr(float(f[i]))] + [repr(float(c[i])) if c.dtype.kind == "f" else str(int(c[i]))
                                                  for c in cols])


def default_output(bag_path: str | Path) -> Path:
    """``<bag>_summary`` next to the bag directory (or .mcap file)."""
    bp = Path(bag_path)
    return bp.parent / f"{bp.name.removesuffix('.mcap')}_summary"


def save_summary(s: TestSummary, out_dir: str | Path) -> Path:
    """Write the page, PNGs, summary.json and the spectra CSVs of ``s`` into ``out_dir``; return the HTML path."""
    from . import summary_figures as SF

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = SF.all_figures(s)
    for name, (png, _alt) in figs.items():
        (out / f"{name}.png").write_bytes(png)
    (out / "summary.json").write_text(json.dumps(s.to_dict(), indent=2, ensure_ascii=False), encoding="utf-8")
    _write_csvs(s, out)
    page = out / "summary.html"
    page.write_text(render_html(s, figs), encoding="utf-8")
    return page


def write_summary(bag_path: str | Path, out_dir: str | Path | None = None) -> Path:
    """Summarise ``bag_path`` into ``out_dir`` (default :func:`default_output`); return the HTML path."""
    return save_summary(summarize(bag_path), out_dir or default_output(bag_path))


def text_report(s: TestSummary) -> str:
    """Plain aligned text for the terminal (no markdown)."""
    lines = [f"test {s.test.get('test_id', '?')}: {s.test.get('profile', '?')} / {s.test.get('mode', '?')}, "
             f"{s.samples} samples at {s.sample_rate_hz:g} Hz, status {s.final_state}"]
    if s.fault:
        lines.append(f"  FAULT: {s.fault['reason']}")
    w = max(len(c["channel"]) for c in s.channels) if s.channels else 8
    lines.append(f"  {'channel':<{w}}  {'unit':<8} {'peak':>11} {'RMS':>11} {'crest':>7}")
    for c in s.channels:
        lines.append(f"  {c['channel']:<{w}}  {c['unit']:<8} {c['peak']:11.4g} {c['rms']:11.4g} "
                     f"{c['crest_factor']:7.2f}")
    if s.comfort:
        lines.append(f"  seat a_w (ISO 2631-1 Wk) = {s.comfort['aw_rms_m_s2']:.4g} m/s^2: {s.comfort['band']}")
    for r in s.resonances:
        lines.append(f"  {r['label']:<9} {r['path']:<40} fn = {r['fn']:7.3f} Hz  zeta = {r['zeta']:.3f}  "
                     f"|H| peak {r['peak']:.2f} at {r['f_peak']:.3f} Hz")
    for r in s.step:
        lines.append(f"  step {r['response']:<28} rise {r['rise_time']:7.3f} s  overshoot {100 * r['overshoot']:6.1f} %"
                     f"  settling {r['settling_time']:7.3f} s")
    return "\n".join(lines)


def run_after_test(bag_path: str | Path, out_dir: str | Path | None = None,
                   log: Callable[[str], Any] = print) -> Path | None:
    """Summarise a bag just written by session / batch / cli run: print the page's path, never raise (a failed
    summary is reported in one line and leaves the test's own result alone)."""
    try:
        page = write_summary(bag_path, out_dir)
    except (BagError, OSError, ValueError) as exc:
        log(f"summary: not written: {exc}")
        return None
    log(f"summary: {page}")
    return page


def main(argv: list[str] | None = None) -> int:
    """``python -m analysis summary BAG [-o DIR]`` (also reachable through analysis.cli)."""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m analysis summary", description=__doc__.split("\n\n")[0])
    ap.add_argument("bag")
    ap.add_argument("-o", "--output", default=None)
    args = ap.parse_args(argv)
    return cmd_summary(args)


def cmd_summary(args: Any) -> int:
    """The subcommand: write the page, print the plain-text summary and the page's path."""
    try:
        s = summarize(args.bag)
        page = save_summary(s, args.output or default_output(args.bag))
    except BagError as exc:
        print(f"analysis summary: {exc}", file=sys.stderr)
        return 2
    print(text_report(s))
    print(f"summary: {page}")
    return 0
