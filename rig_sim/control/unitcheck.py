"""Plausibility of a target's units against the channels' physics: a header unit that is valid but wrong (``[g]``
on data in m/s^2, ``[mm]`` on data in metres) scales a channel by 9.81 or 1/1000 and the iteration then chases a
response the rig cannot give. Two checks, each a one-line note naming the channel and the factor:

- ``range_notes`` (before anything runs): the channel's RMS against what a vehicle on a 4-poster gives --
  accelerometers 0.01 .. 100 m/s^2, string pots 1e-5 .. 0.1 m;
- ``consistency_notes`` (with the FRF): with at least five channels, each channel is predicted from the others
  through the FRF (the post drives that best explain the others, y_c = H_c H_others+ y_others, in the control
  band) and the ratio RMS(target) / RMS(prediction) compared with the factors of the usual mislabels
  (9.80665 g <-> m/s^2, 1000 mm <-> m) and their inverses; a ratio within 25 % of one is flagged.
"""

from __future__ import annotations

import numpy as np

from rig_sim.control.bands import band_filter
from rig_sim.control.inverse import regularised_pinv
from rig_sim.control.spectra import interp_lines
from rig_sim.control.target import Target
from rig_sim.formats.units import G0
from rig_sim.layout import DISP_CHANNELS

#: Plausible RMS of a channel on a 4-poster [SI]: accelerometers [m/s^2], string pots [m].
RMS_RANGE = {"acc": (0.01, 100.0), "disp": (1e-5, 0.1)}
#: The mislabels looked for: factor by which the loaded data is off, and what it means.
MISLABELS = {G0: "unit g on data in m/s^2", 1.0 / G0: "unit m/s^2 on data in g",
             1e-3: "unit mm on data in m", 1e3: "unit m on data in mm"}


def range_notes(target: Target) -> list[str]:
    """Channels whose RMS is outside ``RMS_RANGE`` (see the module doc)."""
    notes = []
    for c, x in zip(target.channels, target.data):
        kind = "disp" if c in DISP_CHANNELS else "acc"
        lo, hi = RMS_RANGE[kind]
        rms = float(np.sqrt(np.mean((x - x.mean()) ** 2)))
        if not lo <= rms <= hi:
            unit = "m" if kind == "disp" else "m/s^2"
            notes.append(f"unit check: {c} RMS {rms:.3g} {unit} is outside the plausible {lo:g} .. {hi:g} {unit} "
                         f"for a vehicle on the rig -- is the header unit right?")
    return notes


def level_ratios(target: Target, frf, band: tuple[float, float], exclude=()) -> np.ndarray:
    """RMS(target) / RMS(prediction from the other channels, ``exclude`` left out) per channel, in ``band``."""
    n_ch = len(target.channels)
    sub = frf.select(target.channels)
    freqs = np.fft.rfftfreq(target.n, target.dt)
    H = interp_lines(freqs, sub.f, sub.H)  # (nf, n_ch, 4)
    Y = np.fft.rfft(band_filter(target.data, target.dt, band), axis=1)  # (n_ch, nf)
    scale = 1.0 / np.maximum(np.sqrt(np.mean(target.data**2, axis=1)), 1e-300)  # relative errors, any unit
    ratios = np.full(n_ch, np.nan)
    for c in range(n_ch):
        others = [i for i in range(n_ch) if i != c and i not in exclude]
        if len(others) < 4:
            continue
        w = scale[others]
        P = regularised_pinv(H[:, others, :] * w[None, :, None], 1e-3) * w[None, None, :]  # (nf, 4, n_others)
        pred = np.einsum("fp,pf->f", H[:, c, :], np.einsum("fpc,cf->pf", P, Y[others]))
        ratios[c] = np.sqrt(np.sum(np.abs(Y[c]) ** 2) / max(np.sum(np.abs(pred) ** 2), 1e-300))
    return ratios


def _mislabel(ratio: float, tol: float) -> tuple[float, str] | None:
    for factor, meaning in MISLABELS.items():
        if np.isfinite(ratio) and abs(ratio / factor - 1.0) <= tol:
            return factor, meaning
    return None


def consistency_notes(target: Target, frf, band: tuple[float, float], tol: float = 0.25) -> list[str]:
    """Channels whose level disagrees with the others' through the FRF by a mislabel factor (module doc). A
    flagged channel is left out of the others' prediction and the rest checked again (two mislabels at once)."""
    if len(target.channels) < 5:
        return []
    flagged: dict[int, tuple[float, float, str]] = {}
    for _ in range(len(target.channels)):
        ratios = level_ratios(target, frf, band, exclude=tuple(flagged))
        new = {c: (r, *m) for c, r in enumerate(ratios) if c not in flagged and (m := _mislabel(r, tol))}
        if not new:
            break
        worst = max(new, key=lambda c: abs(np.log(new[c][0])))
        flagged[worst] = new[worst]
    return [f"unit check: {target.channels[c]} is {r:.4g} x what the other channels imply through the FRF "
            f"(factor {f:.4g}: {meaning}?)" for c, (r, f, meaning) in sorted(flagged.items())]
