"""Spectra of one test from its logged time histories: Welch PSDs, H1 transmissibility with coherence, resonance
identification, and step-response metrics. numpy/scipy only; every input is an array read from a bag.

- :func:`psd`: one-sided Welch PSD [unit^2/Hz], Hann window with 75 % overlap, the record's mean removed. Hann^2
  overlap-added at a quarter-segment shift is constant and the record is zero-padded at both ends, so every sample
  weighs the same and the integral of the PSD equals the variance of the record (Parseval, to rounding; checked in
  ``tests/test_summary.py``).
- :func:`transmissibility`: H1 = S_xy / S_xx (``rig_sim.dsp.h1``, the project's one H1 estimator: numpy/scipy
  only, no simulator import) from a post displacement x [m] to a response y. Accelerations
  [m/s^2] are turned into displacement transmissibility by dividing by -(2 pi f)^2, so |H| is dimensionless
  (z_out / z_post). For deterministic excitations that start and end at rest within the record (sweep, sine,
  bounce, step) one boxcar segment over the whole record is used (zero-padded x2): Welch averaging with segments
  shorter than the sweep smears a swept resonance (measured: a 16 Hz wheel hop identified 1.5-5 % low with 4-16 s
  segments, 0.1 % with the whole record). For random excitation (ISO roads, drive files) Hann segments are
  averaged. The coherence is always estimated with Hann segments, since one segment gives 1 identically.
- :func:`fit_poles`: the modes' natural frequencies and damping from H1 over a band, by fitting a rational model
  with one or two complex pole pairs with Sanathanan-Koerner iterations (linear least squares, re-weighted by
  1/|denominator|). Two pairs in the body band, because a car's body shows two bounce modes (front- and
  rear-dominated) at every body accelerometer; one pair in the wheel-hop band. The peak of |H| of a base-excited,
  damped mode lies below f_n (by 2 % at zeta = 0.16, 4 % at zeta = 0.21), so the *pole* is what compares with the
  model's modes; both are reported. Measured on a 60 s heave sweep (tests/test_summary.py): strut top, shock top and
  hub within 0.3 % of the model's modes, CG and seat (where the two body modes overlap) within 1.3 %.
- :func:`step_response`: rise time (10-90 %), overshoot and settling time of a response to a commanded step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from rig_sim.dsp import h1

__all__ = [
    "Frf",
    "Resonance",
    "StepResponse",
    "comfort_band",
    "find_resonances",
    "fit_poles",
    "psd",
    "sample_rate",
    "segment_length",
    "step_response",
    "transmissibility",
]

#: ISO 2631-1:1997 Annex C.2.3: approximate comfort reactions to the overall weighted RMS a_w [m/s^2] in public
#: transport (the ranges overlap in the standard).
COMFORT_BANDS: tuple[tuple[float, float, str], ...] = (
    (0.0, 0.315, "not uncomfortable"),
    (0.315, 0.63, "a little uncomfortable"),
    (0.5, 1.0, "fairly uncomfortable"),
    (0.8, 1.6, "uncomfortable"),
    (1.25, 2.5, "very uncomfortable"),
    (2.0, float("inf"), "extremely uncomfortable"),
)


def comfort_band(aw: float) -> str:
    """ISO 2631-1 Annex C comfort reaction(s) of the weighted RMS ``aw`` [m/s^2]; overlapping bands joined by " / "."""
    if not np.isfinite(aw):
        return "n/a"
    names = [n for lo, hi, n in COMFORT_BANDS if lo <= aw < hi]
    return " / ".join(names)


def sample_rate(t: np.ndarray) -> float:
    """Sample rate [Hz] of the uniform time vector ``t`` [s] (median spacing); raises ValueError if not uniform."""
    dt = np.diff(np.asarray(t, dtype=float))
    if dt.size == 0:
        raise ValueError("need at least 2 samples")
    h = float(np.median(dt))
    if h <= 0 or np.max(np.abs(dt - h)) > 1e-3 * h:
        raise ValueError(f"samples are not uniformly spaced (median {h:g} s, spread {np.ptp(dt):g} s)")
    return 1.0 / h


def segment_length(n: int, fs: float, resolution: float = 0.125) -> int:
    """Welch segment length: the power of two giving a bin width <= ``resolution`` [Hz], at most ``n`` samples."""
    want = int(2 ** np.ceil(np.log2(max(fs / resolution, 8))))
    while want > n and want > 8:
        want //= 2
    return max(min(want, n), 1)


def psd(x: np.ndarray, fs: float, nperseg: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Welch PSD (f [Hz], P [unit^2/Hz]) of ``x``, Hann segments with 75 % overlap, the record's mean
    removed; ``sum(P) * df`` is the variance of ``x`` (Parseval, to the edge segments' weighting)."""
    x = np.asarray(x, dtype=float)
    n = nperseg or segment_length(x.size, fs)
    hop = max(n // 4, 1)
    # The record's mean, not each segment's, is removed: per-segment detrending drops the power of variations
    # slower than a segment (measured: 4 % of a class C road's displacement variance with 8 s segments).
    # Zero padding by n - hop on both sides gives the first and last samples the same total window weight as the
    # others (Hann^2 at a quarter-segment hop sums to a constant); the factor K hop / N undoes the padding in the
    # average over K segments, so that sum(P) df = var(x) exactly.
    pad = n - hop
    tail = pad + (-(x.size + pad) % hop)  # the last segment ends on the last zero: every sample fully covered
    xp = np.concatenate([np.zeros(pad), x - x.mean(), np.zeros(tail)])
    f, p = signal.welch(xp, fs=fs, window="hann", nperseg=n, noverlap=n - hop, detrend=False, scaling="density")
    k = (xp.size - n) // hop + 1
    return f, p * (k * hop / x.size)


@dataclass
class Frf:
    """A frequency response estimate from one input to one output.

    f [Hz]; H: complex H1 (output unit / input unit, or dimensionless for transmissibility); coherence [-] on
    ``f_coh`` [Hz]; ``valid``: bins of ``f`` where the input carries power (> 1e-4 of its maximum PSD) and the
    coherence is >= 0.9; ``method``: "whole record" or "welch".
    """

    f: np.ndarray
    H: np.ndarray
    f_coh: np.ndarray
    coherence: np.ndarray
    valid: np.ndarray
    method: str

    @property
    def magnitude(self) -> np.ndarray:
        """|H| [-]."""
        return np.abs(self.H)

    @property
    def phase_deg(self) -> np.ndarray:
        """Phase of H [deg], unwrapped over the valid band."""
        ph = np.angle(self.H)
        if self.valid.any():
            i = np.nonzero(self.valid)[0]
            ph[i[0]: i[-1] + 1] = np.unwrap(ph[i[0]: i[-1] + 1])
        return np.degrees(ph)

    def coherence_at(self, f: np.ndarray | float) -> np.ndarray:
        """Coherence interpolated at ``f`` [Hz]."""
        return np.interp(f, self.f_coh, self.coherence)


def transmissibility(x: np.ndarray, y: np.ndarray, fs: float, *, output_is_acceleration: bool,
                     deterministic: bool, nperseg: int | None = None) -> Frf:
    """H1 from post displacement ``x`` [m] to response ``y`` (see the module doc).

    ``output_is_acceleration``: divide by -(2 pi f)^2 so |H| = z_out / z_post. ``deterministic``: one whole-record
    segment (sweep, sine, step, bounce), else Welch averaging with Hann segments of ``nperseg`` samples.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = x.size
    nc = nperseg or segment_length(n, fs, 0.125)
    f_c, coh = signal.coherence(x, y, fs=fs, window="hann", nperseg=nc, noverlap=nc // 2)
    if deterministic:
        # An input that does not end where it started (a step) is differenced, input and output alike (the same
        # linear filter on both leaves H unchanged): the step becomes a pulse that ends at rest, so the record
        # holds the whole transient. A sweep is not (measured: the abrupt end at full amplitude then leaks into
        # the low band, the body mode identified 7 % low).
        ends_moved = abs(np.mean(x[-max(n // 10, 1):]) - x[0]) > 0.1 * np.ptp(x)  # the last tenth's mean level
        dx, dy = (np.diff(x), np.diff(y)) if ends_moved else (x[1:], y[1:])
        est = h1(dx, dy, fs, window="boxcar", nperseg=n - 1, nfft=2 * n, detrend=False)
        method = "whole record"
    else:
        nw = nperseg or segment_length(n, fs)
        est = h1(x, y, fs, window="hann", nperseg=nw, noverlap=nw // 2, detrend="constant")
        method = "welch"
    f, H, pxx = est.f, est.H[:, 0, 0], est.suu[:, 0, 0].real
    if output_is_acceleration:
        w2 = (2 * np.pi * f) ** 2
        H = np.where(f > 0, -H / np.where(w2 > 0, w2, 1.0), 0.0)
    powered = pxx > 1e-4 * np.max(pxx) if pxx.size else np.zeros(0, bool)
    valid = powered & (np.interp(f, f_c, coh) >= 0.9) & (f > 0) & np.isfinite(H)
    return Frf(f, np.where(np.isfinite(H), H, 0.0), f_c, coh, valid, method)


@dataclass
class Resonance:
    """A resonance identified on one FRF: ``f_peak`` [Hz] where |H| is largest, ``peak`` |H| there [-],
    ``fn`` [Hz] and ``zeta`` [-] of the fitted pole, ``band`` (f_lo, f_hi) [Hz] used for the fit, ``coherence`` at
    the peak [-]."""

    label: str
    f_peak: float
    peak: float
    fn: float
    zeta: float
    band: tuple[float, float]
    coherence: float


def fit_poles(f: np.ndarray, H: np.ndarray, weight: np.ndarray | None = None, pairs: int = 1,
              iterations: int = 20, min_share: float = 0.15) -> list[tuple[float, float]]:
    """Natural frequencies and damping [(fn [Hz], zeta [-]), ...] of a rational model with ``pairs`` complex pole
    pairs, H(s) = (b_0 + ... + b_{2p-1} s^{2p-1}) / (a_0 + ... + s^{2p}), fitted to ``H`` at ``f`` [Hz] by
    Sanathanan-Koerner iterations (see the module doc). A pole is kept when it is a mode of the data: inside the
    fitted band, zeta > 0.02, and its own peak |residue / Re(pole)| at least ``min_share`` of max |H| (measured:
    real modes 0.32-0.96, the surplus pole of a one-mode band 0.01-0.1); sorted by frequency."""
    f = np.asarray(f, dtype=float)
    H = np.asarray(H, dtype=complex)
    na = 2 * pairs
    if f.size < 2 * (2 * na + 1):
        return []
    w = np.ones(f.size) if weight is None else np.asarray(weight, dtype=float)
    sc = 2 * np.pi * float(f.max())  # s scaled for conditioning
    s = 2j * np.pi * f / sc
    den = np.ones(f.size, dtype=complex)
    acoef = np.zeros(na + 1)
    bcoef = np.zeros(na)
    for _ in range(iterations):
        ww = w / np.maximum(np.abs(den), 1e-12)
        cols = [H * s**k for k in range(na)] + [-(s**k) for k in range(na)]
        A = np.column_stack(cols) * ww[:, None]
        rhs = -H * s**na * ww
        coef = np.linalg.lstsq(np.vstack([A.real, A.imag]), np.concatenate([rhs.real, rhs.imag]), rcond=None)[0]
        acoef, bcoef = np.concatenate([coef[:na], [1.0]]), coef[na:]
        den = np.polyval(acoef[::-1], s)
    out = []
    hmax = float(np.max(np.abs(H)))
    dden = np.polyder(acoef[::-1])
    for q in np.roots(acoef[::-1]):  # in scaled s
        if q.imag <= 0:
            continue
        share = abs(np.polyval(bcoef[::-1], q) / np.polyval(dden, q)) / abs(q.real) / hmax if q.real else np.inf
        p = q * sc
        fn, zeta = abs(p) / (2 * np.pi), -p.real / abs(p)
        if zeta > 0.02 and share >= min_share and f.min() <= fn <= f.max():
            out.append((float(fn), float(zeta)))
    return sorted(out)


def find_resonances(frf: Frf, bands: dict[str, tuple[float, float, int]]) -> list[Resonance]:
    """Resonances in named bands ``label -> (f_lo [Hz], f_hi [Hz], pole pairs)``: :func:`fit_poles` on the valid
    bins of the band, coherence-weighted; each pole is reported with the |H| maximum within +-15 % of its fn.
    Labels get " 1", " 2" when a band holds several poles."""
    out = []
    mag = frf.magnitude
    for label, (lo, hi, pairs) in bands.items():
        m = frf.valid & (frf.f >= lo) & (frf.f <= hi)
        if m.sum() < 10:
            continue
        f, H = frf.f[m], frf.H[m]
        poles = fit_poles(f, H, np.sqrt(frf.coherence_at(f)), pairs)
        for k, (fn, zeta) in enumerate(poles):
            near = m & (np.abs(frf.f - fn) <= 0.15 * fn)
            i = int(np.nonzero(near)[0][np.argmax(mag[near])]) if near.any() else int(np.argmin(np.abs(frf.f - fn)))
            name = label if len(poles) == 1 else f"{label} {k + 1}"
            out.append(Resonance(name, float(frf.f[i]), float(mag[i]), fn, zeta, (float(f[0]), float(f[-1])),
                                 float(frf.coherence_at(frf.f[i]))))
    return out


@dataclass
class StepResponse:
    """Step metrics of one response against the commanded step: ``t_step`` [s] when the command starts moving,
    ``initial``/``target`` the command before and after [unit], ``final`` the response's last value [unit],
    ``rise_time`` 10-90 % of the commanded step [s], ``overshoot`` (max excursion beyond the target) / step [-],
    ``settling_time`` [s] after ``t_step`` until the response stays within ``band`` x step of the target,
    ``steady_error`` (final - target) / step [-]. NaN where not reached."""

    t_step: float
    initial: float
    target: float
    final: float
    rise_time: float
    overshoot: float
    settling_time: float
    steady_error: float
    band: float


def step_response(t: np.ndarray, command: np.ndarray, y: np.ndarray, band: float = 0.02) -> StepResponse | None:
    """Step metrics of ``y`` against the commanded ``command`` (same samples, time ``t`` [s]); None if the command
    does not change."""
    t = np.asarray(t, dtype=float)
    c = np.asarray(command, dtype=float)
    y = np.asarray(y, dtype=float)
    c0, c1 = float(c[0]), float(c[-1])
    step = c1 - c0
    if t.size < 3 or abs(step) <= 1e-12:
        return None
    moving = np.nonzero(np.abs(c - c0) > 1e-9 * abs(step))[0]
    i0 = max(int(moving[0]) - 1, 0)  # the last sample at rest
    ts = float(t[i0])
    u = (y - c0) / step  # normalised: 0 before, 1 at the target
    nan = float("nan")
    after = slice(i0, None)
    tt, uu = t[after], u[after]
    i10 = np.nonzero(uu >= 0.1)[0]
    i90 = np.nonzero(uu >= 0.9)[0]
    rise = float(tt[i90[0]] - tt[i10[0]]) if i10.size and i90.size else nan
    overshoot = float(max(np.max(uu) - 1.0, 0.0))
    outside = np.nonzero(np.abs(uu - 1.0) > band)[0]
    if outside.size == 0:
        settle = 0.0
    elif outside[-1] + 1 < tt.size:
        settle = float(tt[outside[-1] + 1] - ts)
    else:
        settle = nan
    return StepResponse(ts, c0, c1, float(y[-1]), rise, overshoot, settle, float(u[-1] - 1.0), band)
