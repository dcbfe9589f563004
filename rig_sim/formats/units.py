"""Units at the edge: the unit strings measured-data files use, each with its SI unit and factor.

Everything inside rig_sim is SI (m, m/s, m/s^2, rad, s, N); a file may say ``mm``, ``g`` or ``km/h``. A unit not
in the table is refused with the list of known ones (a silent factor of 1 would be a wrong number).
"""

from __future__ import annotations

import math

import numpy as np

from rig_sim.errors import ParameterError, one_of
from rig_sim.formats.base import ChannelSet

G0 = 9.80665  # standard gravity [m/s^2], for channels given in g
#: unit as written in a file -> (SI unit, factor: value_SI = factor * value)
SI_UNITS: dict[str, tuple[str, float]] = {
    "m": ("m", 1.0), "mm": ("m", 1e-3), "cm": ("m", 1e-2), "km": ("m", 1e3), "um": ("m", 1e-6),
    "m/s": ("m/s", 1.0), "mm/s": ("m/s", 1e-3), "km/h": ("m/s", 1.0 / 3.6), "m_s": ("m/s", 1.0),
    "m/s^2": ("m/s^2", 1.0), "m/s2": ("m/s^2", 1.0), "m/s**2": ("m/s^2", 1.0), "m_s2": ("m/s^2", 1.0),
    "mm/s^2": ("m/s^2", 1e-3), "g": ("m/s^2", G0),
    "rad": ("rad", 1.0), "deg": ("rad", math.pi / 180.0),
    "rad/s": ("rad/s", 1.0), "deg/s": ("rad/s", math.pi / 180.0),
    "rad/s^2": ("rad/s^2", 1.0), "deg/s^2": ("rad/s^2", math.pi / 180.0),
    "s": ("s", 1.0), "ms": ("s", 1e-3),
    "N": ("N", 1.0), "kN": ("N", 1e3),
    "Hz": ("Hz", 1.0),
    "-": ("-", 1.0), "1": ("-", 1.0),
}


def si_unit(unit: str, what: str) -> tuple[str, float]:
    """(SI unit, factor) of ``unit``; ``what`` names the channel in the one-line error of an unknown unit."""
    key = unit.strip()
    if key in SI_UNITS:
        return SI_UNITS[key]
    raise ParameterError(f"unit of {what}", unit, one_of(sorted(SI_UNITS)))


def to_si(cs: ChannelSet, where: str = "file") -> ChannelSet:
    """``cs`` with every channel converted to its SI unit (``SI_UNITS``); an unknown unit is an error."""
    conv = [si_unit(u, f"{where}: channel {n}") for n, u in zip(cs.names, cs.units)]
    factors = np.array([f for _, f in conv])
    return ChannelSet(cs.names, tuple(u for u, _ in conv), cs.rate_hz, cs.data * factors[None, :])
