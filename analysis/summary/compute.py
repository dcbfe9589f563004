"""The one-test summary's numbers (:func:`summarize`), from the bag alone.

Every number comes from the logged topics (``/rig/test``, ``/rig/status``, ``/rig/actuator_state``,
``/suspension/sensors``, ``/suspension/state``); units are the ``[unit]`` comments of the message definitions.
Peak, RMS and crest factor are taken about each channel's first sample (the rig at rest before the test), as a
DAQ zeroed at rest reports them.
"""

from __future__ import annotations

import re
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rig_sim import topics as T
from rig_sim.bag import BagError, open_bag
from rig_sim.layout import ACC_CHANNELS, DISP_CHANNELS, POSTS

from .. import metrics as M
from .. import spectra as SP
from .result import TestSummary

__all__ = ["CHANNEL_GROUPS", "PATHS", "summarize"]

#: channels of the statistics table: (group, topic, field) ; the label is the field name
CHANNEL_GROUPS: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("posts (measured displacement)", T.ACTUATOR, tuple(f"{p}.displacement" for p in POSTS)),
    ("accelerometers", T.SENSORS, ACC_CHANNELS),
    ("string pots", T.SENSORS, DISP_CHANNELS),
    ("control-arm angle θ", T.STATE, ("fl.theta", "fr.theta")),
    ("suspension relative displacement d", T.STATE, tuple(f"{p}.d" for p in POSTS)),
)

#: transmissibility paths: name -> (input post, output topic, output field, output is an acceleration)
PATHS: dict[str, tuple[str, str, str, bool]] = {
    "post FL -> body CG (acc_cg)": ("fl", T.SENSORS, "acc_cg", True),
    "post FL -> seat (acc_seat)": ("fl", T.SENSORS, "acc_seat", True),
    "post FL -> hub FL (acc_hub_fl)": ("fl", T.SENSORS, "acc_hub_fl", True),
    "post FL -> strut top FL (acc_strut_fl)": ("fl", T.SENSORS, "acc_strut_fl", True),
    "post RL -> shock top RL (acc_shock_rl)": ("rl", T.SENSORS, "acc_shock_rl", True),
}
#: where resonances are looked for: (f_lo [Hz], f_hi [Hz], pole pairs fitted). A car's body modes lie at 1-2 Hz
#: (two bounce modes, front- and rear-dominated), wheel hop at 10-18 Hz
BODY_BAND = (0.7, 2.5, 2)
WHEEL_HOP_BAND = (6.0, 30.0, 1)
#: profiles whose excitation is deterministic and starts/ends at rest (whole-record H1)
DETERMINISTIC = ("step", "sine", "sweep", "bounce")
#: PSD channels: (label, topic, field)
PSD_CHANNELS = (
    ("post FL displacement", T.ACTUATOR, "fl.displacement"),
    ("post RL displacement", T.ACTUATOR, "rl.displacement"),
    ("acc_cg", T.SENSORS, "acc_cg"),
    ("acc_seat", T.SENSORS, "acc_seat"),
    ("acc_strut_fl", T.SENSORS, "acc_strut_fl"),
    ("acc_hub_fl", T.SENSORS, "acc_hub_fl"),
    ("disp_strut_fl", T.SENSORS, "disp_strut_fl"),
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


def _status_list(bag: Any) -> list[dict[str, Any]]:
    if T.STATUS not in bag.topics:
        return []
    out = []
    for rec in bag.read_messages(T.STATUS):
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
        needed = [T.ACTUATOR, T.SENSORS]
        missing = [t for t in needed if t not in bag.topics or bag.topics[t].count == 0]
        if missing:
            raise BagError(f"{bag_path}: no samples on {missing}: a summary needs the posts and the sensors")
        test = bag.test_description() or {}
        status = _status_list(bag)
        names = [t for t in (T.ACTUATOR, T.SENSORS, T.STATE) if t in bag.topics]
        streams = bag.read_many(names)
        types = {t: bag.topics[t].type for t in names}
    act, sen = streams[T.ACTUATOR], streams[T.SENSORS]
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
        x = col(T.ACTUATOR, f"{post}.displacement")
        if np.ptp(x) <= 0:
            continue
        frf = SP.transmissibility(x, col(topic, name), fs, output_is_acceleration=is_acc,
                                  deterministic=deterministic)
        frfs[label] = frf
        bands = {"wheel hop": WHEEL_HOP_BAND} if "hub" in label else {"body": BODY_BAND}
        for r in SP.find_resonances(frf, bands):
            resonances.append({"path": label, **asdict(r)})
    fl = col(T.ACTUATOR, "fl.displacement")
    differ = [p.upper() for p in POSTS[1:]
              if np.max(np.abs(col(T.ACTUATOR, f"{p}.displacement") - fl)) > 0.01 * max(np.ptp(fl), 1e-12)]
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
        aw = M.wk_filter(col(T.SENSORS, "acc_seat"), fs, "iir")
        awr = M.rms(aw)
        comfort = {"channel": "acc_seat", "weighting": "Wk (ISO 2631-1:1997, vertical, seated)", "aw_rms_m_s2": awr,
                   "vdv_m_s175": M.vdv(aw, fs), "band": SP.comfort_band(awr),
                   "window_s": [float(t[0]), float(t[-1])]}

    # --- step metrics against the commanded value
    step = []
    if profile == "step" or (profile == "" and np.ptp(col(T.ACTUATOR, "fl.command_displacement")) > 0):
        cmd = col(T.ACTUATOR, "fl.command_displacement")
        candidates = [(f"post {p.upper()} displacement", col(T.ACTUATOR, f"{p}.displacement"),
                       col(T.ACTUATOR, f"{p}.command_displacement"), "m") for p in POSTS]
        if T.STATE in streams:
            st = streams[T.STATE].fields
            if "heave" in st:
                candidates.append(("body heave (CG)", col(T.STATE, "heave"), cmd, "m"))
            for p in ("fl", "rl"):
                if f"{p}.zs" in st:
                    candidates.append((f"body at corner {p.upper()} (zs)", col(T.STATE, f"{p}.zs"),
                                       col(T.ACTUATOR, f"{p}.command_displacement"), "m"))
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
