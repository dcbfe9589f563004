"""Names of the vehicle's modes from their shapes: heave, pitch, roll, wheel hop per corner.

The resonances of the transmissibility paths give the poles p_j (f_n, zeta). Their shapes come from the bag's
state: the body at the four corners (``zs``) and the four wheels (``zu``) of ``/suspension/state``, each as an
H1 from the FL post. Every shape coordinate's H1 is fitted with the common poles (partial fractions
r_kj / (s - p_j) + conj, plus a constant and an s term for what lies outside the band), a linear least-squares
fit, coherence-weighted; |r_kj| / |Re p_j| is mode j's own peak in coordinate k -- the mode's modal vector,
scaled by how much the FL post excites it, the same scale for every coordinate. The body coordinates are its
heave at the CG and its pitch and roll angles times half the lever between the corners (metres of body motion
at the corners, see :func:`shape_coordinates`), so they compare with each other and with the wheels' ``zu``.
A mode is named by its largest coordinate; a wheel hop lists every corner within ``WHEEL_SHARE`` of the largest
(a symmetric axle hops on both sides at one frequency).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from rig_sim.layout import CORNERS

from .. import spectra as SP

__all__ = ["WHEEL_SHARE", "ModeShape", "name_modes", "shape_coordinates"]

#: corners whose wheel-hop component is at least this share of the largest are named together [-]
WHEEL_SHARE = 0.5
#: fitted band around the poles: from F_LO [Hz] to F_HI_FACTOR times the highest f_n
F_LO = 0.4
F_HI_FACTOR = 1.6


@dataclass(frozen=True)
class ModeShape:
    """One mode: its name, f_n [Hz], zeta [-], and each shape coordinate's peak [m per m of FL post]."""

    name: str
    fn: float
    zeta: float
    components: dict[str, float]


def _lever(angle: np.ndarray, difference: np.ndarray) -> float:
    """Metres of corner-displacement difference per radian of body angle, least squares (0 without motion)."""
    aa = float(np.dot(angle, angle))
    return abs(float(np.dot(angle, difference)) / aa) if aa > 0 else 0.0


def shape_coordinates(state: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The shape coordinates [m] from the ``/suspension/state`` fields ``state`` (heave, pitch, roll, <c>.zs,
    <c>.zu): the body's heave at its CG, its pitch and roll times half the lever between the measurement points
    (from the corners' ``zs`` themselves, so no vehicle file is needed) and each wheel's ``zu``."""
    out: dict[str, np.ndarray] = {}
    if "heave" in state:
        out["heave"] = np.asarray(state["heave"], dtype=float)
    zs = {c: np.asarray(state[f"{c}.zs"], dtype=float) for c in CORNERS if f"{c}.zs" in state}
    if len(zs) == 4:
        front, rear = (zs["fl"] + zs["fr"]) / 2, (zs["rl"] + zs["rr"]) / 2
        left, right = (zs["fl"] + zs["rl"]) / 2, (zs["fr"] + zs["rr"]) / 2
        for name, diff in (("pitch", rear - front), ("roll", right - left)):
            if name in state:
                angle = np.asarray(state[name], dtype=float)
                out[name] = angle * _lever(angle, diff) / 2
    for c in CORNERS:
        if f"{c}.zu" in state:
            out[f"wheel hop {c.upper()}"] = np.asarray(state[f"{c}.zu"], dtype=float)
    return out


def _pole(fn: float, zeta: float) -> complex:
    wn = 2 * np.pi * fn
    return complex(-zeta * wn, wn * np.sqrt(max(1.0 - zeta * zeta, 0.0)))


def _peaks(frf: SP.Frf, poles: Sequence[complex], band: tuple[float, float]) -> np.ndarray | None:
    """|r_j| / |Re p_j| of each pole in the coordinate's H1 (see the module doc), or None without enough bins."""
    m = frf.valid & (frf.f >= band[0]) & (frf.f <= band[1])
    if m.sum() < 4 * len(poles) + 4:
        return None
    s = 2j * np.pi * frf.f[m]
    cols = []
    for p in poles:
        a, b = 1 / (s - p), 1 / (s - np.conj(p))
        cols += [a + b, 1j * (a - b)]  # r = x + i y: r/(s-p) + conj(r)/(s-conj p) = x (a + b) + y i (a - b)
    scale = 2 * np.pi * band[1]
    cols += [np.ones_like(s), s / scale]
    w = np.sqrt(frf.coherence_at(frf.f[m]))
    A = np.column_stack(cols) * w[:, None]
    rhs = frf.H[m] * w
    x = np.linalg.lstsq(np.vstack([A.real, A.imag]), np.concatenate([rhs.real, rhs.imag]), rcond=None)[0]
    r = x[0:2 * len(poles):2] + 1j * x[1:2 * len(poles):2]
    return np.abs(r) / np.abs(np.array([p.real for p in poles]))


def name_modes(reference: np.ndarray, coordinates: Mapping[str, np.ndarray], fs: float,
               poles: Sequence[tuple[float, float]], deterministic: bool) -> list[ModeShape]:
    """The modes ``poles`` [(f_n [Hz], zeta [-])] named from ``coordinates`` (name -> time series [m]: ``heave``,
    ``pitch``, ``roll`` and ``wheel hop FL``...) driven by ``reference`` (the FL post [m]) sampled at ``fs`` [Hz];
    sorted by f_n. Empty if no coordinate has enough coherent bins."""
    if not poles:
        return []
    ps = [_pole(fn, z) for fn, z in poles]
    band = (F_LO, F_HI_FACTOR * max(fn for fn, _ in poles))
    comps: dict[str, np.ndarray] = {}
    for name, y in coordinates.items():
        if not np.ptp(y) > 0:  # a coordinate that never moves (the corner model's pitch, roll) shows no mode
            continue
        frf = SP.transmissibility(reference, y, fs, output_is_acceleration=False, deterministic=deterministic)
        pk = _peaks(frf, ps, band)
        if pk is not None:
            comps[name] = pk
    if not comps:
        return []
    out = []
    for j, (fn, zeta) in enumerate(poles):
        c = {k: float(v[j]) for k, v in comps.items()}
        best = max(c, key=c.get)
        if best.startswith("wheel hop"):
            wheels = [k for k in c if k.startswith("wheel hop") and c[k] >= WHEEL_SHARE * c[best]]
            name = "wheel hop " + ", ".join(k.removeprefix("wheel hop ") for k in wheels)
        else:
            name = best
        out.append(ModeShape(name, float(fn), float(zeta), c))
    return sorted(out, key=lambda m: m.fn)
