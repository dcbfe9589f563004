"""Frequency bands and time tapers shared by the TWR steps (one place for each definition).

A control band (f_lo, f_hi) [Hz] is controlled with full weight inside; outside it the weight falls to 0 by
a half-cosine over ``edge`` octaves (f_lo / 2**edge .. f_lo and f_hi .. f_hi * 2**edge), so the drive has no
sharp spectral edge (a brick-wall inverse would ring over the whole record). The error measures use the
band [f_lo, f_hi] itself (inside it the controller acts with full weight): by FFT for the responses
(``band_filter``, ``band_energy``), by a zero-phase Butterworth filter for the drive (``bandpass``).
"""

from __future__ import annotations

import math

import numpy as np

from rig_sim.errors import ParameterError


def check_band(band, name: str = "band", nyquist: float | None = None) -> tuple[float, float]:
    """Validate a band (f_lo, f_hi) [Hz]: finite, 0 < f_lo < f_hi (< Nyquist if given). Returns floats."""
    try:
        lo, hi = (float(b) for b in band)
    except (TypeError, ValueError):
        raise ParameterError(name, band, "two numbers f_lo f_hi [Hz]") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
        raise ParameterError(name, band, "0 < f_lo < f_hi, finite [Hz]")
    if nyquist is not None and hi >= nyquist:
        raise ParameterError(name, band, f"f_hi < Nyquist {nyquist:g} Hz")
    return lo, hi


def band_weight(f: np.ndarray, band: tuple[float, float], edge: float = 1.0) -> np.ndarray:
    """Control-band weight at frequencies ``f`` [Hz]: 1 in [f_lo, f_hi], half-cosine roll-off to 0 over ``edge``
    octaves below f_lo and above f_hi (log-frequency), 0 beyond and at f = 0. ``edge`` 0: brick wall."""
    f = np.asarray(f, dtype=float)
    lo, hi = band
    w = ((f >= lo) & (f <= hi)).astype(float)
    if edge > 0.0:
        with np.errstate(divide="ignore"):
            lf = np.log2(np.maximum(f, 1e-300))
        below = (f > lo * 2.0**-edge) & (f < lo)
        w[below] = 0.5 * (1.0 - np.cos(math.pi * (lf[below] - math.log2(lo) + edge) / edge))
        above = (f > hi) & (f < hi * 2.0**edge)
        w[above] = 0.5 * (1.0 + np.cos(math.pi * (lf[above] - math.log2(hi)) / edge))
    w[f <= 0.0] = 0.0
    return w


def band_filter(x: np.ndarray, dt: float, band: tuple[float, float] | None) -> np.ndarray:
    """Brick-wall band-pass of ``x`` (..., n) sampled every ``dt`` [s] by FFT (zero phase; the record taken as one
    period). ``band`` None: ``x`` unchanged (a copy)."""
    x = np.asarray(x, dtype=float)
    if band is None:
        return x.copy()
    n = x.shape[-1]
    f = np.fft.rfftfreq(n, dt)
    X = np.fft.rfft(x, axis=-1)
    X[..., (f < band[0]) | (f > band[1])] = 0.0
    return np.fft.irfft(X, n, axis=-1)


#: Order of the Butterworth band-pass of the drive error (zero phase: the magnitude is applied twice).
FILTER_ORDER = 4


def bandpass(x: np.ndarray, dt: float, band: tuple[float, float] | None, order: int = FILTER_ORDER,
             pad: float = 3.0) -> np.ndarray:
    """Zero-phase Butterworth band-pass of ``x`` (..., n) sampled every ``dt`` [s] (``scipy.signal.sosfiltfilt``,
    ``order`` per pass, odd extension over ``pad`` [s] at the ends); a high-pass if f_hi is at or above Nyquist.
    Its end transients last about a second at 0.5 Hz: leave the ends out of any measure."""
    from scipy import signal

    x = np.asarray(x, dtype=float)
    if band is None:
        return x.copy()
    fs = 1.0 / dt
    if band[1] >= 0.5 * fs:
        sos = signal.butter(order, band[0], btype="highpass", fs=fs, output="sos")
    else:
        sos = signal.butter(order, band, btype="bandpass", fs=fs, output="sos")
    padlen = min(int(round(pad / dt)), x.shape[-1] - 1)
    return signal.sosfiltfilt(sos, x, axis=-1, padtype="odd", padlen=padlen)


def band_energy(x: np.ndarray, dt: float, band: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Sum of |X(f)|^2 (one-sided, Parseval weights) inside and outside the band by FFT, per row of ``x`` (sum x^2 =
    (inside + outside) / n); used for channel scales, not for the error measures."""
    x = np.asarray(x, dtype=float)
    n = x.shape[-1]
    f = np.fft.rfftfreq(n, dt)
    p = np.abs(np.fft.rfft(x, axis=-1)) ** 2
    wgt = np.full(f.size, 2.0)
    wgt[0] = 1.0
    if n % 2 == 0:
        wgt[-1] = 1.0
    p = p * wgt
    inside = (f >= band[0]) & (f <= band[1])
    return p[..., inside].sum(axis=-1), p[..., ~inside].sum(axis=-1)


def edge_taper(n: int, n_in: int, n_out: int) -> np.ndarray:
    """Time window (n,): half-cosine rise over the first ``n_in`` samples (0 at sample 0), 1 in between, half-cosine
    fall over the last ``n_out`` samples (0 at the last sample)."""
    w = np.ones(n)
    if n_in > 0:
        k = np.arange(n_in)
        w[:n_in] = 0.5 * (1.0 - np.cos(math.pi * k / n_in))
    if n_out > 0:
        k = np.arange(n_out)
        w[n - n_out:] = 0.5 * (1.0 + np.cos(math.pi * (k + 1) / n_out))
    return w
