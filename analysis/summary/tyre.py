"""Road holding: the dynamic tyre load per corner, from the bag's post and wheel motion.

The tyre is the vehicle's spring between the post (the road at the tyre) and the wheel centre, so its dynamic
load is F_dyn = k_t (z_post - z_u) [N] (+ more load), with the measured post displacement of
``/rig/actuator_state`` and the wheel's ``zu`` of ``/suspension/state``; a unilateral tyre carries no less than
zero load (F_dyn >= -F_static: the wheel lifts off). The tyre rate k_t and the static corner load F_static
(the weight shared by the axles as the CG's position divides the wheelbase, and left / right as its lateral
offset divides the track; the unsprung mass included) come from the vehicle file, which the bag does not
name: the Logan of ``config/vehicles/logan.yaml`` unless another is given. Reported per corner: RMS and peak
|F_dyn| over F_static [-] (road holding: an RMS of 0.3 or more is poor), the least total load [N] and the time
the wheel had no load, if any.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from rig_sim.layout import CORNERS
from rig_sim.model.params import VehicleParams

__all__ = ["static_loads", "tyre_loads"]


def static_loads(v: VehicleParams) -> dict[str, float]:
    """Static vertical load per corner [N] (keys fl, fr, rl, rr) of the vehicle ``v`` at rest."""
    w = float(v.mass) * float(v.gravity)
    rear_share = float(v.cg_x) / float(v.wheelbase)
    out = {}
    for c in CORNERS:
        axle = rear_share if c.startswith("r") else 1.0 - rear_share
        track = float(v.track_rear if c.startswith("r") else v.track_front)
        side = 0.5 + (float(v.cg_y) / track if c.endswith("l") else -float(v.cg_y) / track)
        out[c] = w * axle * side
    return out


def _rate_and_tyre(v: VehicleParams, corner: str) -> tuple[float, str]:
    part = v.rear if corner.startswith("r") else v.front
    return float(np.asarray(part.kt, dtype=float)), str(part.tyre)


def tyre_loads(posts: Mapping[str, np.ndarray], wheels: Mapping[str, np.ndarray], t: np.ndarray,
               vehicle: VehicleParams) -> list[dict[str, Any]]:
    """One row per corner with both a post displacement ``posts[c]`` [m] and a wheel ``wheels[c]`` [m] (samples
    at ``t`` [s]): k_t [N/m], F_static [N], RMS and peak of F_dyn [N] and over F_static [-], least total load [N],
    time without load [s] (see the module doc)."""
    static = static_loads(vehicle)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    rows = []
    for c in CORNERS:
        if c not in posts or c not in wheels:
            continue
        kt, tyre = _rate_and_tyre(vehicle, c)
        f_dyn = kt * (np.asarray(posts[c], dtype=float) - np.asarray(wheels[c], dtype=float))
        if tyre == "unilateral":
            f_dyn = np.maximum(f_dyn, -static[c])
        rms, peak = float(np.sqrt(np.mean(f_dyn**2))), float(np.max(np.abs(f_dyn)))
        total = static[c] + f_dyn
        rows.append({"corner": c.upper(), "kt_n_m": kt, "static_n": static[c], "rms_n": rms, "peak_n": peak,
                     "rms_ratio": rms / static[c], "peak_ratio": peak / static[c], "min_total_n": float(total.min()),
                     "no_load_s": float(np.count_nonzero(total <= 0.0) * dt), "tyre": tyre})
    return rows
