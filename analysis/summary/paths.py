"""The summary's transmissibility paths, their resonances and the modes' names.

Single-post paths: H1 from one post's displacement to a sensor. Pitch and roll paths: H1 from the posts' pitch
(front minus rear, halved) or roll (left minus right, halved) displacement to the same combination of the body's
four corner accelerometers (strut tops FL/FR, shock tops RL/RR), so |H| is the body's pitch or roll motion at
its sensors over the posts' [-]; shown when the test moves the posts that way (pitch, roll, warp tests and
roads). Resonances: pole fits in the body and wheel-hop bands (``spectra.find_resonances``); the distinct poles
are then named by their shapes (:mod:`.modes`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np

from rig_sim import topics as T
from rig_sim.layout import CORNERS

from .. import spectra as SP
from . import modes as MD

__all__ = ["BODY_BAND", "DETERMINISTIC", "PATHS", "WHEEL_HOP_BAND", "frfs_and_modes"]

#: transmissibility paths: name -> (input post, output topic, output field, output is an acceleration)
PATHS: dict[str, tuple[str, str, str, bool]] = {
    "post FL -> body CG (acc_cg)": ("fl", T.SENSORS, "acc_cg", True),
    "post FL -> seat (acc_seat)": ("fl", T.SENSORS, "acc_seat", True),
    "post FL -> hub FL (acc_hub_fl)": ("fl", T.SENSORS, "acc_hub_fl", True),
    "post FL -> strut top FL (acc_strut_fl)": ("fl", T.SENSORS, "acc_strut_fl", True),
    "post RL -> shock top RL (acc_shock_rl)": ("rl", T.SENSORS, "acc_shock_rl", True),
}
#: body pitch / roll paths: name -> (signs on the posts fl, fr, rl, rr and on the corner accelerometers)
BODY_PATHS: dict[str, tuple[float, float, float, float]] = {
    "posts pitch -> body pitch (strut/shock tops)": (0.5, 0.5, -0.5, -0.5),
    "posts roll -> body roll (strut/shock tops)": (0.5, -0.5, 0.5, -0.5),
}
#: the corner accelerometers of the body, in corner order
CORNER_ACCS = ("acc_strut_fl", "acc_strut_fr", "acc_shock_rl", "acc_shock_rr")
#: where resonances are looked for: (f_lo [Hz], f_hi [Hz], pole pairs fitted). A car's body modes lie at 1-2 Hz
#: (heave and pitch coupled, and roll), wheel hop at 10-18 Hz
BODY_BAND = (0.7, 2.5, 2)
WHEEL_HOP_BAND = (6.0, 30.0, 1)
#: profiles whose excitation is deterministic and starts/ends at rest (whole-record H1)
DETERMINISTIC = ("step", "sine", "sweep", "bounce")
#: poles closer than this share of f_n are one mode seen on several paths [-]
SAME_MODE = 0.04


def _body_inputs(col: Callable[[str, str], np.ndarray], have: Callable[[str, str], bool]
                 ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The pitch / roll paths' (input, output) series where the test moves the posts that way."""
    if not all(have(T.SENSORS, a) for a in CORNER_ACCS):
        return {}
    posts = [col(T.ACTUATOR, f"{c}.displacement") for c in CORNERS]
    accs = [col(T.SENSORS, a) for a in CORNER_ACCS]
    out = {}
    for label, w in BODY_PATHS.items():
        u = sum(wi * p for wi, p in zip(w, posts))
        if np.ptp(u) > 0.01 * max(np.ptp(posts[0]), 1e-12):
            out[label] = (u, sum(wi * a for wi, a in zip(w, accs)))
    return out


def _distinct_poles(resonances: list[dict[str, Any]]) -> list[tuple[float, float]]:
    """One (f_n, zeta) per mode: the highest-coherence fit among poles within ``SAME_MODE`` of each other."""
    out: list[tuple[float, float, float]] = []
    for r in sorted(resonances, key=lambda r: r["fn"]):
        if out and abs(r["fn"] - out[-1][0]) < SAME_MODE * r["fn"]:
            if r["coherence"] > out[-1][2]:
                out[-1] = (r["fn"], r["zeta"], r["coherence"])
            continue
        out.append((r["fn"], r["zeta"], r["coherence"]))
    return [(fn, z) for fn, z, _ in out]


def frfs_and_modes(col: Callable[[str, str], np.ndarray], have: Callable[[str, str], bool], state: dict[str, Any],
                   fs: float, deterministic: bool) -> tuple[dict[str, SP.Frf], list[dict], list[dict]]:
    """(path -> Frf, resonances, named modes) of a test; ``col(topic, field)`` its samples, ``have`` whether a
    field is in the bag, ``state``: ``/suspension/state`` fields (empty without it)."""
    frfs: dict[str, SP.Frf] = {}
    resonances: list[dict[str, Any]] = []
    series: dict[str, tuple[np.ndarray, np.ndarray, bool]] = {}
    for label, (post, topic, name, is_acc) in PATHS.items():
        if have(topic, name) and np.ptp(col(T.ACTUATOR, f"{post}.displacement")) > 0:
            series[label] = (col(T.ACTUATOR, f"{post}.displacement"), col(topic, name), is_acc)
    for label, (u, y) in _body_inputs(col, have).items():
        series[label] = (u, y, True)
    for label, (x, y, is_acc) in series.items():
        if not np.ptp(y) > 0:  # a response that never moves (the corner model's body pitch, roll) has no H1
            continue
        frf = SP.transmissibility(x, y, fs, output_is_acceleration=is_acc, deterministic=deterministic)
        frfs[label] = frf
        bands = {"wheel hop": WHEEL_HOP_BAND} if "hub" in label else {"body": BODY_BAND}
        resonances += [{"path": label, **asdict(r)} for r in SP.find_resonances(frf, bands)]
    coords = MD.shape_coordinates({k: np.asarray(v, dtype=float) for k, v in state.items()})
    ref = col(T.ACTUATOR, "fl.displacement")
    poles = [(r["fn"], r["zeta"]) for r in resonances]
    for c in CORNERS:  # every wheel's hop, also where no sensor path shows it (the rear wheels)
        y = coords.get(f"wheel hop {c.upper()}")
        if y is not None and np.ptp(ref) > 0:
            frf = SP.transmissibility(ref, y, fs, output_is_acceleration=False, deterministic=deterministic)
            poles += [(r.fn, r.zeta) for r in SP.find_resonances(frf, {"wheel hop": WHEEL_HOP_BAND})]
    named = MD.name_modes(ref, coords, fs, _distinct_poles([{"fn": f, "zeta": z, "coherence": 1.0}
                                                             for f, z in poles]), deterministic) if coords else []
    modes = [asdict(m) for m in named]
    for r in resonances:  # each path's resonance carries the name of its mode
        near = min(modes, key=lambda m: abs(m["fn"] - r["fn"]), default=None)
        r["mode"] = near["name"] if near and abs(near["fn"] - r["fn"]) < SAME_MODE * r["fn"] else r["label"]
    return frfs, resonances, modes
