"""The one-test summary's numbers (:func:`summarize`), from the bag alone.

Every number comes from the logged topics (``/rig/test``, ``/rig/status``, ``/rig/actuator_state``,
``/suspension/sensors``, ``/suspension/state``); units are the ``[unit]`` comments of the message definitions.
Peak, RMS and crest factor are taken about each channel's first sample (the rig at rest before the test), as a
DAQ zeroed at rest reports them.
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rig_sim import topics as T
from rig_sim.bag import BagError, BagWarning, open_bag
from rig_sim.layout import ACC_CHANNELS, CORNERS, DISP_CHANNELS, POSTS
from rig_sim.model.params import VehicleParams, load_vehicle

from .. import metrics as M
from .. import spectra as SP
from .describe import iso_utc, test_rows
from .mimo import mimo_rows, mimo_transmissibility
from .paths import DETERMINISTIC, PATHS, frfs_and_modes
from .result import TestSummary
from .tyre import tyre_loads

__all__ = ["CHANNEL_GROUPS", "PATHS", "summarize"]

#: channels of the statistics table: (group, topic, field) ; the label is the field name
CHANNEL_GROUPS: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("posts (measured displacement)", T.ACTUATOR, tuple(f"{p}.displacement" for p in POSTS)),
    ("accelerometers", T.SENSORS, ACC_CHANNELS),
    ("string pots", T.SENSORS, DISP_CHANNELS),
    ("control-arm angle θ", T.STATE, ("fl.theta", "fr.theta")),
    ("suspension relative displacement d", T.STATE, tuple(f"{p}.d" for p in POSTS)),
)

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
#: the test description's message type (its field units for the test table)
TEST_TYPE = "rig_interfaces/msg/TestDescription"
#: shortest record [s] over which the ISO 2631-1 weighted RMS is read as a steady comfort value
COMFORT_MIN_S = 10.0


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


def _read(bag_path: str | Path) -> tuple[dict, list, dict, dict]:
    """(test description, status list, streams, topic types) of the bag; BagError without posts or sensors."""
    with open_bag(bag_path) as bag:
        needed = [T.ACTUATOR, T.SENSORS]
        missing = [t for t in needed if t not in bag.topics or bag.topics[t].count == 0]
        if missing:
            raise BagError(f"{bag_path}: no samples on {missing}: a summary needs the posts and the sensors")
        test = bag.test_description() or {}
        status = _status_list(bag)
        names = [t for t in (T.ACTUATOR, T.SENSORS, T.STATE) if t in bag.topics]
        return test, status, bag.read_many(names), {t: bag.topics[t].type for t in names}


def _channels(col: Callable, have: Callable, units: dict) -> list[dict[str, Any]]:
    return [{"group": group, "channel": name, "topic": topic, "unit": units[topic].get(name, ""),
             **_stats(col(topic, name))}
            for group, topic, fields in CHANNEL_GROUPS for name in fields if have(topic, name)]


def _psds(col: Callable, have: Callable, units: dict, fs: float) -> dict[str, tuple[np.ndarray, np.ndarray, str]]:
    psds = {}
    for label, topic, name in PSD_CHANNELS:
        if have(topic, name):
            f, p = SP.psd(col(topic, name), fs)
            u = units[topic].get(name, "")
            psds[label] = (f, p, f"({u})^2/Hz" if u else "1/Hz")
    return psds


def _comfort(col: Callable, have: Callable, fs: float, t: np.ndarray) -> dict[str, Any] | None:
    """ISO 2631-1 Wk-weighted seat RMS and VDV."""
    if not have(T.SENSORS, "acc_seat"):
        return None
    aw = M.wk_filter(col(T.SENSORS, "acc_seat"), fs, "iir")
    awr = M.rms(aw)
    return {"channel": "acc_seat", "weighting": "Wk (ISO 2631-1:1997, vertical, seated)", "aw_rms_m_s2": awr,
            "vdv_m_s175": M.vdv(aw, fs), "band": SP.comfort_band(awr), "window_s": [float(t[0]), float(t[-1])]}


def _step(col: Callable, have: Callable, t: np.ndarray, profile: str) -> list[dict[str, Any]]:
    """Step metrics of the posts and the body against the commanded value."""
    cmd = col(T.ACTUATOR, "fl.command_displacement")
    if not (profile == "step" or (profile == "" and np.ptp(cmd) > 0)):
        return []
    candidates = [(f"post {p.upper()} displacement", col(T.ACTUATOR, f"{p}.displacement"),
                   col(T.ACTUATOR, f"{p}.command_displacement")) for p in POSTS]
    if have(T.STATE, "heave"):
        candidates.append(("body heave (CG)", col(T.STATE, "heave"), cmd))
    for p in ("fl", "rl"):
        if have(T.STATE, f"{p}.zs"):
            candidates.append((f"body at corner {p.upper()} (zs)", col(T.STATE, f"{p}.zs"),
                               col(T.ACTUATOR, f"{p}.command_displacement")))
    out = []
    for label, y, c in candidates:
        r = SP.step_response(t, c, y)
        if r is not None:
            out.append({"response": label, "unit": "m", **asdict(r)})
    return out


def _tyres(col: Callable, have: Callable, t: np.ndarray, vehicle: VehicleParams | None,
           model: str) -> list[dict[str, Any]]:
    corners = [c for c in CORNERS if have(T.STATE, f"{c}.zu") and have(T.ACTUATOR, f"{c}.displacement")]
    if not corners:
        return []
    return tyre_loads({c: col(T.ACTUATOR, f"{c}.displacement") for c in corners},
                      {c: col(T.STATE, f"{c}.zu") for c in corners}, t, vehicle or load_vehicle(None), model)


def _caveats(test: dict, final: str, duration_s: float, comfort: dict | None) -> list[str]:
    """Why some numbers mean less than they seem: an aborted or short record."""
    planned = float(test.get("duration", 0.0) or 0.0)
    out = []
    if final != "finished" or (planned and duration_s < 0.98 * planned):
        out.append(f"The record ends at {duration_s:.3f} s of {planned:g} s planned (status {final}): every "
                   "statistic, spectrum and the comfort value describe only what ran, not the test as planned.")
    if comfort is not None and duration_s < COMFORT_MIN_S:
        out.append(f"The ISO 2631-1 comfort value is over {duration_s:.1f} s, shorter than the {COMFORT_MIN_S:g} s "
                   "a steady comfort estimate needs; read it as indicative only.")
    return out


def _fault(status: list[dict[str, Any]]) -> dict[str, Any] | None:
    fault = None
    for s in status:
        if s["state"] == "fault":
            fault = {"reason": s["reason"], "post": s["fault_post"], "limit": s["fault_limit"],
                     "elapsed_s": s["elapsed_s"]}
    return fault


def _rig_parameters(test: dict, notes: list[str]) -> dict[str, Any]:
    py = test.get("parameters_yaml") or ""
    if not py.strip():
        return {}
    try:
        return dict(yaml.safe_load(py) or {})
    except yaml.YAMLError as exc:
        notes.append(f"parameters_yaml of /rig/test does not parse: {exc}")
        return {}


def summarize(bag_path: str | Path, vehicle: VehicleParams | None = None) -> TestSummary:
    """Read the bag and compute every number of the summary (see the module doc); ``vehicle``: for the tyre
    rates and static loads (default the Logan, :mod:`.tyre`)."""
    said: list = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", BagWarning)
            try:
                test, status, streams, types = _read(bag_path)
            finally:
                said = list(caught)
    finally:  # said again outside, also when the bag cannot be summarised (the analysis CLI: one line each)
        for w in said:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    damaged = [w for w in said if issubclass(w.category, BagWarning)]
    # a truncated or damaged bag is summarised as far as it reads, and the page and summary.json say so
    notes: list[str] = [f"damaged bag, the summary covers what it holds: {w.message}" for w in damaged]
    act, sen = streams[T.ACTUATOR], streams[T.SENSORS]
    if len(act) != len(sen) or not np.array_equal(act.index, sen.index):
        notes.append(f"actuator ({len(act)}) and sensor ({len(sen)}) samples differ; the first "
                     f"{min(len(act), len(sen))} are used")
    n = min(len(s) for s in streams.values())
    t = (act.t_ns[:n] - act.t_ns[0]) / 1e9  # from the integer stamps: epoch seconds in float64 lose 0.2 us
    fs = SP.sample_rate(t)
    units: dict[str, dict[str, str]] = {tp: _msg_units(ty) for tp, ty in types.items()}

    def col(topic: str, name: str) -> np.ndarray:
        return np.asarray(streams[topic].fields[name][:n], dtype=float)

    def have(topic: str, name: str) -> bool:
        return topic in streams and name in streams[topic].fields

    profile = str(test.get("profile", ""))
    deterministic = profile in DETERMINISTIC
    state = {k: v[:n] for k, v in streams[T.STATE].fields.items()} if T.STATE in streams else {}
    frfs, resonances, modes = frfs_and_modes(col, have, state, fs, deterministic)
    notes += _path_notes(col, test, profile, frfs)
    comfort = _comfort(col, have, fs, t)
    final = status[-1]["state"] if status else "unknown (no /rig/status)"
    notes = _caveats(test, final, float(t[-1]), comfort) + notes
    rig_params = _rig_parameters(test, notes)
    test_fields = {k: v for k, v in test.items() if k != "parameters_yaml"}
    rows = test_rows(test_fields, _msg_units(TEST_TYPE)) if test_fields else []
    if isinstance(test_fields.get("start_stamp"), dict):
        test_fields["start_stamp"] = iso_utc(test_fields["start_stamp"])
    mimo = None if deterministic else mimo_transmissibility(col, have, fs)
    arrays = {"t": t, "psd": _psds(col, have, units, fs), "frf": frfs, "streams": streams, "n": n, "units": units,
              "mimo": mimo}
    return TestSummary(str(bag_path), test_fields, rig_params, status, final, _fault(status), n, fs, float(t[-1]),
                       _channels(col, have, units), comfort, _step(col, have, t, profile), resonances,
                       "whole record" if deterministic else "welch", notes, arrays, modes=modes,
                       tyre=_tyres(col, have, t, vehicle, str(test.get("model", ""))), test_rows=rows,
                       mimo=mimo_rows(mimo) if mimo else [])


def _path_notes(col: Callable, test: dict, profile: str, frfs: dict) -> list[str]:
    """What the single-post H1s mean when the posts do not move alike, or that nothing was coherent."""
    notes = []
    fl = col(T.ACTUATOR, "fl.displacement")
    differ = [p.upper() for p in POSTS[1:]
              if np.max(np.abs(col(T.ACTUATOR, f"{p}.displacement") - fl)) > 0.01 * max(np.ptp(fl), 1e-12)]
    if differ:
        notes.append(f"posts {', '.join(differ)} do not move as FL (mode {test.get('mode', '?')}, profile "
                     f"{profile or '?'}): each single-post H1 is from one post while the others also drive the "
                     "body, so body paths are single-input views of a multi-input response (the coherence shows "
                     "how much); the FL hub's wheel hop is driven by its own post and stays valid")
    if frfs and not any(f.valid.any() for f in frfs.values()):
        notes.append("no frequency band with input power and coherence >= 0.9: no resonance identified")
    return notes
