"""Road holding: the dynamic tyre load per corner, from the bag's post and wheel motion.

The tyre is the vehicle's spring between the post (the road at the tyre) and the wheel centre, so its dynamic
load is F_dyn = k_t (z_post - z_u) [N] (+ more load), with the measured post displacement of
``/rig/actuator_state`` and the wheel's ``zu`` of ``/suspension/state``; a unilateral tyre carries no less than
zero load (F_dyn >= -F_static: the wheel lifts off). The tyre rate k_t and the static corner load F_static
(the weight shared by the axles as the CG's position divides the wheelbase, and left / right as its lateral
offset divides the track; the unsprung mass included) come from the vehicle file, which the bag does not
name: the Logan of ``config/vehicles/logan.yaml`` unless another is given (``VehicleParams.static_tyre_loads``;
a test of the ``corner`` model: its post FL only, F_static = (ms + mu) g). Reported per corner: RMS and peak
|F_dyn| over F_static [-] (road holding: an RMS of 0.3 or more is poor), the least total load [N], the time
the wheel had no load, if any, and the contact loss: the share of the time and the longest interval [s] the tyre
is off its pad, F_dyn <= -F_lift, F_lift the load the model's tyre loses (``VehicleParams.liftoff_loads``: the
axle's mean of F_static, the model keeping one bound per axle); with a linear tyre, which pulls, the wheel
would have left its pad then.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rig_sim.layout import CORNERS
from rig_sim.model.params import VehicleParams

__all__ = ["contact_loss", "static_loads", "tyre_loads"]


def static_loads(v: VehicleParams, model: str = "full_vehicle") -> dict[str, float]:
    """Static vertical load per corner [N] (keys fl, fr, rl, rr; the corner model: fl) of the vehicle ``v`` at
    rest."""
    loads = v.static_tyre_loads() if model != "corner" else v.liftoff_loads(model)
    return {c.lower(): float(f) for c, f in loads.items()}


def contact_loss(off: np.ndarray, dt: float) -> tuple[float, float]:
    """(share of the samples [-], longest run of consecutive samples [s]) with ``off`` true; samples ``dt`` [s]
    apart."""
    off = np.asarray(off, dtype=bool)
    if not off.size:
        return 0.0, 0.0
    edges = np.diff(np.concatenate(([0], off.view(np.int8), [0])))
    runs = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    return float(np.mean(off)), float(runs.max(initial=0) * dt)


def _rate_and_tyre(v: VehicleParams, corner: str) -> tuple[float, str]:
    part = v.rear if corner.startswith("r") else v.front
    return float(np.asarray(part.kt, dtype=float)), str(part.tyre)


def tyre_loads(posts: Mapping[str, np.ndarray], wheels: Mapping[str, np.ndarray], t: np.ndarray,
               vehicle: VehicleParams, model: str = "full_vehicle") -> list[dict[str, Any]]:
    """One row per corner of the test's ``model`` with both a post displacement ``posts[c]`` [m] and a wheel
    ``wheels[c]`` [m] (samples at ``t`` [s]): k_t [N/m], F_static [N], RMS and peak of F_dyn [N] and over F_static
    [-], least total load [N], time without load [s], F_lift [N], share off the pad [-] and its longest interval
    [s] (see the module doc)."""
    model = "corner" if model == "corner" else "full_vehicle"
    static, lift = static_loads(vehicle, model), vehicle.liftoff_loads(model)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    rows = []
    for c in CORNERS:
        if c not in posts or c not in wheels or c not in static:
            continue
        kt, tyre = _rate_and_tyre(vehicle, c)
        f_dyn = kt * (np.asarray(posts[c], dtype=float) - np.asarray(wheels[c], dtype=float))
        off = f_dyn <= -lift[c.upper()]
        if tyre == "unilateral":
            f_dyn = np.maximum(f_dyn, -lift[c.upper()])
        share, longest = contact_loss(off, dt)
        rms, peak = float(np.sqrt(np.mean(f_dyn**2))), float(np.max(np.abs(f_dyn)))
        total = static[c] + f_dyn
        rows.append({"corner": c.upper(), "kt_n_m": kt, "static_n": static[c], "rms_n": rms, "peak_n": peak,
                     "rms_ratio": rms / static[c], "peak_ratio": peak / static[c], "min_total_n": float(total.min()),
                     "no_load_s": float(np.count_nonzero(total <= 0.0) * dt), "tyre": tyre,
                     "liftoff_n": lift[c.upper()], "off_pad_share": share, "off_pad_longest_s": longest})
    return rows
