"""Per-run objective functions from time series, and the ISO 2631-1 Wk frequency weighting.

The paper's outputs (Section 4.1) are RMS values of sprung-mass acceleration, control-arm angular acceleration,
control-arm angle theta, relative displacement d and relative velocity V; :func:`metrics_row` computes them over an
analysis window (the start-up transient discarded), plus peaks and the ISO 2631-1 frequency-weighted RMS a_w of the
seat accelerometer (vertical, weighting Wk) and its vibration dose value.

Wk (ISO 2631-1:1997 Annex A / ISO 8041 Table): product of
  band limiting   H_h = s^2 / (s^2 + w1 s / Q1 + w1^2),   H_l = w2^2 / (s^2 + w2 s / Q2 + w2^2),
                  f1 = 0.4 Hz, f2 = 100 Hz, Q1 = Q2 = 1/sqrt(2) (2nd-order Butterworth);
  a-v transition  H_t = (1 + s / w3) / (1 + s / (Q4 w4) + s^2 / w4^2),   f3 = f4 = 12.5 Hz, Q4 = 0.63;
  upward step     H_s = (1 + s / (Q5 w5) + s^2 / w5^2) / (1 + s / (Q6 w6) + s^2 / w6^2) (w5 / w6)^2,
                  f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91;   gain K = 1.
Time-domain filtering discretises each section separately with the bilinear transform, prewarped at that
section's characteristic frequency; :func:`wk_filter` with ``method="fft"`` applies the exact analogue response
in the frequency domain instead.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping

import numpy as np

__all__ = [
    "CHANNELS",
    "ISO2631_WK_TABLE",
    "METRIC_UNITS",
    "WK_PARAMS",
    "metrics_row",
    "peak",
    "rms",
    "vdv",
    "window_mask",
    "wk_filter",
    "wk_response",
    "wk_sos",
]

#: Wk parameters (Hz, dimensionless) from ISO 2631-1:1997 Table A.2 / ISO 8041.
WK_PARAMS: dict[str, float] = {
    "f1": 0.4, "Q1": 1 / np.sqrt(2), "f2": 100.0, "Q2": 1 / np.sqrt(2),
    "f3": 12.5, "f4": 12.5, "Q4": 0.63, "f5": 2.37, "Q5": 0.91, "f6": 3.35, "Q6": 0.91, "K": 1.0,
}

#: ISO 2631-1:1997 Table 3, Wk weighting factors at the nominal one-third-octave mid-band frequencies
#: (factor x 1000 in the standard). (Hz, factor).
ISO2631_WK_TABLE: tuple[tuple[float, float], ...] = (
    (0.1, 0.0312), (0.125, 0.0486), (0.16, 0.0790), (0.2, 0.121), (0.25, 0.182), (0.315, 0.263), (0.4, 0.352),
    (0.5, 0.418), (0.63, 0.459), (0.8, 0.477), (1.0, 0.482), (1.25, 0.484), (1.6, 0.494), (2.0, 0.531),
    (2.5, 0.631), (3.15, 0.804), (4.0, 0.967), (5.0, 1.039), (6.3, 1.054), (8.0, 1.036), (10.0, 0.988),
    (12.5, 0.902), (16.0, 0.768), (20.0, 0.636), (25.0, 0.513), (31.5, 0.405), (40.0, 0.314), (50.0, 0.246),
    (63.0, 0.186), (80.0, 0.132), (100.0, 0.0887),
)

#: channel name -> (unit suffix for column names, description)
CHANNELS: dict[str, tuple[str, str]] = {
    "acc_zs": ("m_s2", "sprung-mass vertical acceleration"),
    "theta_ddot": ("rad_s2", "control-arm angular acceleration"),
    "theta": ("rad", "control-arm angle"),
    "d": ("m", "relative displacement sprung-unsprung"),
    "v": ("m_s", "relative velocity sprung-unsprung"),
    "acc_seat": ("m_s2", "seat vertical acceleration"),
}

#: output column -> unit, for labelling
METRIC_UNITS: dict[str, str] = {}
for _c, (_u, _d) in CHANNELS.items():
    METRIC_UNITS[f"rms_{_c}_{_u}"] = _u
    METRIC_UNITS[f"peak_{_c}_{_u}"] = _u
METRIC_UNITS["awz_seat_m_s2"] = "m_s2"
METRIC_UNITS["vdv_seat_m_s175"] = "m_s175"
METRIC_UNITS["crest_seat"] = "1"


def _sections(p: Mapping[str, float]) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Analogue sections (b, a, characteristic frequency in Hz), polynomials in s, highest power first."""
    w = {k: 2 * np.pi * p[k] for k in ("f1", "f2", "f3", "f4", "f5", "f6")}
    hp = (np.array([1.0, 0, 0]), np.array([1.0, w["f1"] / p["Q1"], w["f1"] ** 2]), p["f1"])
    lp = (np.array([w["f2"] ** 2]), np.array([1.0, w["f2"] / p["Q2"], w["f2"] ** 2]), p["f2"])
    av = (np.array([1 / w["f3"], 1.0]), np.array([1 / w["f4"] ** 2, 1 / (p["Q4"] * w["f4"]), 1.0]), p["f4"])
    g = (w["f5"] / w["f6"]) ** 2
    st = (g * np.array([1 / w["f5"] ** 2, 1 / (p["Q5"] * w["f5"]), 1.0]),
          np.array([1 / w["f6"] ** 2, 1 / (p["Q6"] * w["f6"]), 1.0]), np.sqrt(p["f5"] * p["f6"]))
    return [hp, lp, av, st]


def wk_response(f: np.ndarray | float, params: Mapping[str, float] = WK_PARAMS) -> np.ndarray:
    """Complex analogue Wk response H(j 2 pi f) (|H| is the weighting factor)."""
    s = 2j * np.pi * np.asarray(f, dtype=float)
    H = np.full(s.shape, params["K"], dtype=complex)
    for b, a, _ in _sections(params):
        H = H * np.polyval(b, s) / np.polyval(a, s)
    return H


def wk_sos(fs: float, params: Mapping[str, float] = WK_PARAMS) -> np.ndarray:
    """Digital Wk filter as second-order sections for sample rate ``fs`` [Hz].

    Each analogue section is mapped by the bilinear transform prewarped at its characteristic frequency. If the
    100 Hz band-limiting low-pass is not below 0.45 fs it is omitted (a sampled signal has no content above
    Nyquist anyway) and a warning is issued.
    """
    sos = []
    for i, (b, a, fc) in enumerate(_sections(params)):
        if i == 1 and fc >= 0.45 * fs:
            warnings.warn(f"fs = {fs:g} Hz: Wk band-limiting low-pass at {fc:g} Hz omitted (>= 0.45 fs)",
                          stacklevel=2)
            continue
        wc = 2 * np.pi * fc
        k = wc / np.tan(wc / (2 * fs))  # s = k (z - 1) / (z + 1), exact at fc
        from scipy import signal as _sig  # imported when needed: 1-3 s of start-up per campaign worker

        bz, az = _sig.bilinear(b, a, fs=k / 2)
        bz = np.pad(bz, (3 - len(bz), 0)) if len(bz) < 3 else bz
        az = np.pad(az, (3 - len(az), 0)) if len(az) < 3 else az
        sos.append(np.concatenate([bz / az[0], az / az[0]]))
    out = np.array(sos)
    out[0, :3] *= params["K"]
    return out


_SOS_CACHE: dict[tuple, np.ndarray] = {}


def wk_filter(x: np.ndarray, fs: float, method: str = "iir", params: Mapping[str, float] = WK_PARAMS) -> np.ndarray:
    """Wk-weighted acceleration a_w(t) of ``x`` sampled at ``fs``.

    ``method="iir"``: causal time-domain filter (:func:`wk_sos`, as a measuring instrument does; discard the
    start-up transient). ``method="fft"``: exact analogue magnitude and phase applied to the DFT (treats the
    record as periodic; mean removed, since Wk is 0 at DC).
    """
    x = np.asarray(x, dtype=float)
    if method == "iir":
        key = (float(fs), tuple(sorted(params.items())))
        sos = _SOS_CACHE.get(key)
        if sos is None:  # designing the sections costs ~20 ms: once per (fs, params) per process
            sos = _SOS_CACHE[key] = wk_sos(fs, params)
        from scipy import signal as _sig

        return _sig.sosfilt(sos, x)
    if method == "fft":
        n = len(x)
        X = np.fft.rfft(x - x.mean())
        H = wk_response(np.fft.rfftfreq(n, 1.0 / fs), params)
        return np.fft.irfft(X * H, n)
    raise ValueError(f"method must be 'iir' or 'fft', got {method!r}")


def rms(x: np.ndarray) -> float:
    """Root mean square sqrt(mean(x^2))."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def peak(x: np.ndarray) -> float:
    """max |x|."""
    x = np.asarray(x, dtype=float)
    return float(np.max(np.abs(x))) if x.size else float("nan")


def vdv(aw: np.ndarray, fs: float) -> float:
    """Fourth-power vibration dose value (integral aw^4 dt)^(1/4) [m/s^1.75] (ISO 2631-1 6.3.2)."""
    aw = np.asarray(aw, dtype=float)
    return float((np.sum(aw**4) / fs) ** 0.25)


def window_mask(t: np.ndarray, window: float | tuple[float | None, float | None] | None) -> np.ndarray:
    """Boolean mask of samples inside the analysis window.

    ``window``: None (all), a float ``t_discard`` (keep t >= t[0] + t_discard) or ``(t0, t1)`` absolute times
    (either may be None for open).
    """
    t = np.asarray(t, dtype=float)
    if window is None:
        return np.ones(t.shape, bool)
    if np.isscalar(window):
        return t >= t[0] + float(window)
    t0, t1 = window
    m = np.ones(t.shape, bool)
    if t0 is not None:
        m &= t >= t0
    if t1 is not None:
        m &= t <= t1
    return m


def _uniform(t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    dt = np.diff(t)
    if dt.size == 0 or np.any(dt <= 0):
        raise ValueError("t must be strictly increasing with at least 2 samples")
    h = float(np.median(dt))
    if np.max(np.abs(dt - h)) > 1e-6 * h:
        tu = np.arange(t[0], t[-1] + 0.5 * h, h)
        return tu, np.interp(tu, t, x), 1.0 / h
    return t, x, 1.0 / h


def metrics_row(streams: Mapping[str, np.ndarray], t: np.ndarray,
                window: float | tuple[float | None, float | None] | None = None, wk_method: str = "iir",
                detrend: bool = False) -> dict[str, float]:
    """Objective functions of one run.

    ``streams``: channels from :data:`CHANNELS` (any subset; unknown names are ignored), each sampled at ``t`` [s].
    ``window``: see :func:`window_mask`; statistics use only samples inside it. Wk filtering runs over the whole
    record (the filter's own start-up falls in the discarded part) and is then windowed.
    ``detrend``: subtract the window mean before RMS / peak (use when a channel carries a static offset; by default
    channels are taken as deviations from static equilibrium, as the paper's outputs are).

    Returns ``rms_<ch>_<unit>``, ``peak_<ch>_<unit>`` for every channel given, and for ``acc_seat`` also
    ``awz_seat_m_s2`` (Wk-weighted RMS), ``vdv_seat_m_s175`` and ``crest_seat`` (peak a_w / a_w), plus
    ``window_t0_s``, ``window_t1_s``, ``window_n``.
    """
    t = np.asarray(t, dtype=float)
    m = window_mask(t, window)
    if m.sum() < 2:
        raise ValueError(f"analysis window {window!r} keeps {int(m.sum())} samples of t in [{t[0]}, {t[-1]}]")
    row: dict[str, float] = {}
    for ch, (unit, _) in CHANNELS.items():
        if ch not in streams:
            continue
        x = np.asarray(streams[ch], dtype=float)
        if x.shape != t.shape:
            raise ValueError(f"channel {ch!r} has shape {x.shape}, t has {t.shape}")
        xw = x[m]
        if detrend:
            xw = xw - xw.mean()
        row[f"rms_{ch}_{unit}"] = rms(xw)
        row[f"peak_{ch}_{unit}"] = peak(xw)
        if ch == "acc_seat":
            tu, xu, fs = _uniform(t, x)
            aw = wk_filter(xu, fs, wk_method)[window_mask(tu, window)]
            row["awz_seat_m_s2"] = rms(aw)
            row["vdv_seat_m_s175"] = vdv(aw, fs)
            row["crest_seat"] = peak(aw) / row["awz_seat_m_s2"] if row["awz_seat_m_s2"] > 0 else float("nan")
    tw = t[m]
    row["window_t0_s"] = float(tw[0])
    row["window_t1_s"] = float(tw[-1])
    row["window_n"] = float(m.sum())
    return row
