"""What every format reader returns and every writer takes: ``ChannelSet`` (names, units, rate, samples), its
checks, and the warning category of the readers (stated, never silent: clipped samples, resampled tails).

A channel set is one common sample rate and one row per sample: ``data`` is (n, channels) float64, channel
``i`` called ``names[i]`` in unit ``units[i]`` (as the file states it; ``units.to_si`` converts), sampled at
``rate_hz`` [Hz] from t = 0.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rig_sim.errors import ParameterError


class FormatWarning(UserWarning):
    """Something in a measured-data file the user must know about (clipped int16 samples, a partial group...)."""


class ChannelSet(NamedTuple):
    """Channels on one time base: ``names``, ``units`` (one per channel), ``rate_hz`` [Hz], ``data`` (n, ch)."""

    names: tuple[str, ...]
    units: tuple[str, ...]
    rate_hz: float
    data: np.ndarray

    @property
    def n(self) -> int:
        """Samples per channel."""
        return int(self.data.shape[0])

    @property
    def dt(self) -> float:
        """Sample period [s]."""
        return 1.0 / self.rate_hz

    def column(self, name: str) -> np.ndarray:
        """The samples of channel ``name`` (n,)."""
        return self.data[:, self.names.index(name)]


def checked(cs: ChannelSet, where: str) -> ChannelSet:
    """``cs`` with names/units as tuples of str and data as float64, or a one-line ``ParameterError`` naming
    ``where`` (the file) and the first thing wrong: no channel, a repeated or empty name, a channel without a
    unit, a rate that is not a finite number > 0, fewer than 2 samples, non-finite samples."""
    names = tuple(str(n) for n in cs.names)
    units = tuple("" if u is None else str(u).strip() for u in cs.units)
    if not names:
        raise ParameterError(where, "no channel", "at least one channel")
    if len(units) != len(names):
        raise ParameterError(where, f"{len(names)} names, {len(units)} units", "one unit per channel")
    for name, unit in zip(names, units):
        if not name.strip():
            raise ParameterError(where, "a channel without a name", "a name per channel")
        if not unit:
            raise ParameterError(f"{where}: channel {name}", "no unit", "a unit per channel (m, m/s^2, g, ...)")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ParameterError(where, f"channel names repeated: {dup}", "each channel name once")
    rate = float(cs.rate_hz)
    if not (math.isfinite(rate) and rate > 0.0):
        raise ParameterError(f"{where}: sample rate", cs.rate_hz, "a finite rate > 0 Hz")
    data = np.asarray(cs.data, dtype=np.float64)
    if data.ndim != 2 or data.shape[1] != len(names):
        raise ParameterError(f"{where}: data", data.shape, f"(samples, {len(names)} channels)")
    if data.shape[0] < 2:
        raise ParameterError(where, f"{data.shape[0]} samples", "at least 2 samples per channel")
    bad = ~np.isfinite(data)
    if bad.any():
        i, j = (int(k) for k in np.argwhere(bad)[0])
        raise ParameterError(f"{where}: channel {names[j]}", f"non-finite sample {data[i, j]} at index {i}",
                             "finite samples only")
    return ChannelSet(names, units, rate, data)


def uniform_rate(t: np.ndarray, where: str, rel_tol: float = 1e-6) -> float:
    """Sample rate [Hz] of the time stamps ``t`` [s], refused unless strictly increasing and uniform (every step
    within ``rel_tol`` of the median step)."""
    t = np.asarray(t, dtype=np.float64)
    if t.size < 2:
        raise ParameterError(f"{where}: time", f"{t.size} samples", "at least 2 samples")
    steps = np.diff(t)
    step = float(np.median(steps))
    if not step > 0.0 or np.any(steps <= 0.0):
        k = int(np.argmax(steps <= 0.0))
        raise ParameterError(f"{where}: time", f"step {steps[k]} s at sample {k + 1}", "strictly increasing time")
    worst = float(np.max(np.abs(steps - step)))
    if worst > rel_tol * step:
        raise ParameterError(f"{where}: time", f"steps {steps.min():.9g}..{steps.max():.9g} s",
                             "a uniform sample rate (one time step)")
    # from the whole span, to 12 significant digits: a rate written as 1 kHz reads back as 1000.0, not 999.99..
    return float(f"{(t.size - 1) / (t[-1] - t[0]):.12g}")


def resample(cs: ChannelSet, rate_hz: float, where: str, max_den: int = 1000) -> ChannelSet:
    """``cs`` at ``rate_hz`` [Hz]: unchanged at that rate; else polyphase resampling by the exact ratio up / down
    (``scipy.signal.resample_poly``: its anti-alias FIR, zero phase), stated with a ``FormatWarning``; a ratio
    that is no fraction with a denominator <= ``max_den`` is refused (the samples would not land on the grid)."""
    import warnings
    from fractions import Fraction

    from scipy import signal

    if abs(cs.rate_hz - rate_hz) <= 1e-9 * rate_hz:
        return cs
    ratio = Fraction(rate_hz / cs.rate_hz).limit_denominator(max_den)
    if abs(float(ratio) * cs.rate_hz - rate_hz) > 1e-9 * rate_hz:
        raise ParameterError(f"{where}: sample rate", f"{cs.rate_hz:g} Hz", f"{rate_hz:g} Hz, or a rate in a "
                             f"ratio up/down (down <= {max_den}) to it")
    data = signal.resample_poly(cs.data, ratio.numerator, ratio.denominator, axis=0)
    warnings.warn(FormatWarning(f"{where}: {cs.rate_hz:g} Hz resampled to the rig's {rate_hz:g} Hz (x "
                                f"{ratio.numerator}/{ratio.denominator}, polyphase anti-alias filter)"), stacklevel=2)
    return ChannelSet(cs.names, cs.units, float(rate_hz), data)
