"""The regularised, channel-weighted pseudo-inverse H+(f) of the FRF and its application to time histories.

Per frequency, with W = diag(w_c) the channel weights (1 / RMS of the target channel in the control band, so
every channel counts by its relative error whatever its unit) and A = W H (n_ch x 4):

- ``tikhonov``: H+ = (A^H A + (beta s_max)^2 I)^-1 A^H W, s_max the largest singular value of A at that
  frequency -- the least-squares drive for more channels than posts, damped in directions weaker than beta s_max;
- ``svd``: H+ = V S^-1 U^H W keeping only the singular values s_i >= beta s_max (truncation).

Outside the control band H+ is multiplied by the band weight (``bands.band_weight``: 1 in the band, half-cosine
edges over ``edge`` octaves, 0 beyond): the drive gets no content there. ``apply`` takes a record (n_ch, n) to
the frequency domain (zero-padded by ``pad`` samples against circular wrap-around), multiplies by H+ linearly
interpolated (real and imaginary parts) from the FRF grid to the record's FFT grid, and returns the drive
(4, n) [m]. The inverse is non-causal: a response at time t asks for drive before t (the pre-roll's job).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import fft as sfft

from rig_sim.control.bands import band_weight, check_band
from rig_sim.control.identify import FRF
from rig_sim.control.spectra import interp_lines
from rig_sim.errors import ParameterError, one_of

METHODS = ("tikhonov", "svd")


@dataclass
class Inverse:
    """H+ on the FRF grid: ``f`` (nf,) [Hz], ``Hinv`` (nf, 4, n_ch) [m / channel unit] (band weight included),
    ``band`` [Hz], ``edge`` [octaves], ``method``, ``beta`` [-], ``weights`` (n_ch,)."""

    f: np.ndarray
    Hinv: np.ndarray
    band: tuple[float, float]
    edge: float
    method: str
    beta: float
    weights: np.ndarray

    def on_grid(self, freqs: np.ndarray) -> np.ndarray:
        """H+ interpolated to ``freqs`` [Hz] (linear in real and imaginary parts; 0 beyond the FRF grid)."""
        return interp_lines(freqs, self.f, self.Hinv)

    def apply(self, e: np.ndarray, dt: float, pad: int | None = None) -> np.ndarray:
        """Drive (4, n) [m] for the response record ``e`` (n_ch, n) sampled every ``dt`` [s]."""
        return apply_lines(self.f, self.Hinv, e, dt, pad)


def apply_lines(f: np.ndarray, M: np.ndarray, x: np.ndarray, dt: float, pad: int | None = None) -> np.ndarray:
    """Records (n_out, n) = the frequency-response matrices ``M`` (nf, n_out, n_in) on the grid ``f`` [Hz] applied
    to the records ``x`` (n_in, n) sampled every ``dt`` [s], by FFT zero-padded by ``pad`` samples (default twice
    the impulse-response length 1 / df) against circular wrap-around; M linearly interpolated to the FFT grid."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    n = x.shape[1]
    if pad is None:
        pad = int(round(2.0 / (f[1] - f[0]) / dt))
    nfft = sfft.next_fast_len(n + pad, real=True)
    X = sfft.rfft(x, nfft, axis=1)  # (n_in, nf)
    G = interp_lines(np.fft.rfftfreq(nfft, dt), f, M)  # (nf, n_out, n_in)
    return sfft.irfft(np.einsum("fpc,cf->pf", G, X), nfft, axis=1)[:, :n]


def future_reach(inv: Inverse, fraction: float = 0.9) -> np.ndarray:
    """Per post [s]: how far into the future the inverse reaches -- the lead within which ``fraction`` of the
    anti-causal part of H+'s impulse response lies (drive at t from the response error at t + lead; channels as
    relative errors, summed). The drive of the last that-many seconds before a target's end is only partly
    determined by the target: the response it causes falls after it."""
    g = np.fft.irfft(inv.Hinv / inv.weights[None, None, :], axis=0)  # (n, 4, n_ch), lag 0 first, lag < 0 wrapped
    e = np.sum(g * g, axis=2)
    anti = e[:-(e.shape[0] // 2) - 1:-1]  # lags -1, -2, ... samples
    c = np.cumsum(anti, axis=0) / np.maximum(anti.sum(axis=0), 1e-300)
    return (np.argmax(c >= fraction, axis=0) + 1) * (0.5 / inv.f[-1])


def regularised_pinv(A: np.ndarray, beta: float | np.ndarray = 1e-3, method: str = "tikhonov") -> np.ndarray:
    """Regularised pseudo-inverse A+ (nf, n_in, n_out) of ``A`` (nf, n_out, n_in) per frequency by its SVD
    A = U S V^H: ``tikhonov`` 1/s -> s / (s^2 + (beta s_max)^2), ``svd`` 1/s kept for s >= beta s_max, else 0
    (module doc). ``beta`` [-]: a number or one per frequency (nf,). beta = 0: the Moore-Penrose inverse.
    The one inverse of the project: the drive iteration and the random controller both call it."""
    if method not in METHODS:
        raise ParameterError("method", method, one_of(list(METHODS)))
    U, s, Vh = np.linalg.svd(A, full_matrices=False)  # U (nf, n_out, r), s (nf, r), Vh (nf, r, n_in)
    smax = s[:, :1]
    b = np.broadcast_to(np.asarray(beta, dtype=float), (A.shape[0],))[:, None]
    if method == "tikhonov":
        den = s * s + (b * smax) ** 2
        inv_s = np.where(den > 0, s / np.where(den > 0, den, 1.0), 0.0)
    else:
        keep = (s >= b * smax) & (s > 0)
        inv_s = np.where(keep, 1.0 / np.where(s > 0, s, 1.0), 0.0)
    inv_s = np.where(smax > 0, inv_s, 0.0)
    return np.einsum("frp,fr,fcr->fpc", np.conj(Vh), inv_s, np.conj(U))


def limit_cost(f: np.ndarray, stroke: float, velocity: float, acceleration: float) -> np.ndarray:
    """Per frequency [1/m]: 1 / (the largest drive amplitude [m] a sine at f may have within the stroke [m],
    velocity [m/s] and acceleration [m/s^2] limits) = max(1 / stroke, w / velocity, w^2 / acceleration), w = 2 pi f."""
    w = 2.0 * np.pi * np.asarray(f, dtype=float)
    return np.maximum.reduce([np.full(w.shape, 1.0 / stroke), w / velocity, w * w / acceleration])


def pseudo_inverse(frf: FRF, band: tuple[float, float] = (0.5, 30.0), weights: np.ndarray | None = None,
                   method: str = "tikhonov", beta: float = 1e-3, edge: float = 1.0, limits=None,
                   limit_weight: float = 0.0) -> Inverse:
    """H+ of ``frf`` (see the module doc). ``weights`` (n_ch,) [1 / channel unit]; None: the FRF's own (1 / RMS of
    the identification response in its band). ``limits`` (stroke [m], velocity [m/s], acceleration [m/s^2]) and
    ``limit_weight`` mu [-] > 0: limit-aware Tikhonov, the penalty (mu c(f))^2 |u|^2 with c = ``limit_cost`` -- a
    drive as large as the limits allow at f costs as much as a relative response error mu -- i.e. per frequency
    beta(f) = max(beta, mu c(f) / s_max(f)). It damps the directions that need a drive beyond the limits for
    little response (a weak, ill-conditioned FRF: slow rigid-body motion) and leaves the rest alone; the iteration's
    fixed point is unchanged (H+ e = 0 still means A^H W e = 0), only how fast each direction gets there."""
    if method not in METHODS:
        raise ParameterError("method", method, one_of(list(METHODS)))
    if not (np.isfinite(beta) and 0.0 <= beta < 1.0):
        raise ParameterError("beta", beta, "0 <= beta < 1 (relative to the largest singular value)")
    if not (np.isfinite(edge) and 0.0 <= edge <= 4.0):
        raise ParameterError("edge", edge, "0 .. 4 octaves")
    band = check_band(band, "band", 0.5 / frf.dt)
    if band[0] < frf.f[1]:
        raise ParameterError("band", band, f"f_lo >= the FRF's resolution {frf.f[1]:.3g} Hz (identify with a longer "
                                           f"nperseg for lower frequencies)")
    w = np.asarray(frf.weights if weights is None else weights, dtype=float)
    if w.shape != (len(frf.channels),) or not np.all(np.isfinite(w) & (w > 0)):
        raise ParameterError("weights", w, f"{len(frf.channels)} finite values > 0")
    A = frf.H * w[None, :, None]
    b = beta
    if limits is not None and limit_weight > 0.0:
        smax = np.linalg.norm(A, ord=2, axis=(1, 2))
        b = np.maximum(beta, limit_weight * limit_cost(frf.f, *limits) / np.where(smax > 0, smax, np.inf))
    Ainv = regularised_pinv(A, b, method)  # A = W H, A+ (nf, 4, n_ch)
    Hinv = Ainv * w[None, None, :] * band_weight(frf.f, band, edge)[:, None, None]
    return Inverse(frf.f, Hinv, band, edge, method, beta, w)
