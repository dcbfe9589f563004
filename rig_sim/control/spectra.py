"""Cross-power spectral density matrices and the random controller's error measures (shared by both controllers).

Convention (as the FRF's, and as Rattlesnake writes it): for records x (n_ch, n) the one-sided CPSD matrix
S(f) = E[X(f) X(f)^H] * scale, so S[i, j] = E[X_i conj(X_j)], S is Hermitian positive semi-definite, the
diagonal is the ASD [unit^2/Hz] and a response y = H u has S_yy = H S_uu H^H. Estimated by Welch's method:
Hann window, ``nperseg`` samples, 50 % overlap by default, no detrending, density scaling (the ASD integrates
to the variance: sum S_ii df = var x_i). The diagonal equals ``scipy.signal.welch`` and the off-diagonal
terms ``scipy.signal.csd(x_j, x_i)`` (tested); done here on one set of segment FFTs for every pair at once.

dB error of a response ASD against its spec, per channel: 10 log10(S_resp,ii / S_spec,ii) on every frequency
line of the control band, summarised as its RMS over those lines (the random controller's convergence figure).
"""

from __future__ import annotations

import numpy as np

from rig_sim.errors import ParameterError


def segment_spectra(x: np.ndarray, nperseg: int, noverlap: int | None = None) -> np.ndarray:
    """FFTs of the Hann-windowed Welch segments of ``x`` (n_ch, n): (n_seg, n_ch, nperseg // 2 + 1), unscaled."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    noverlap = nperseg // 2 if noverlap is None else noverlap
    step = nperseg - noverlap
    if x.shape[1] < nperseg or step <= 0:
        raise ParameterError("record", f"{x.shape[1]} samples", f">= nperseg {nperseg} samples, 0 <= overlap < nperseg")
    starts = np.arange(0, x.shape[1] - nperseg + 1, step)
    win = np.hanning(nperseg + 1)[:-1]  # periodic Hann, as scipy's get_window("hann")
    seg = np.stack([x[:, s:s + nperseg] for s in starts]) * win
    return np.fft.rfft(seg, axis=-1)


def density_scale(nperseg: int, fs: float) -> np.ndarray:
    """Per-line factor that turns mean(X X^H) of Hann segments into a one-sided density [unit^2/Hz]."""
    win = np.hanning(nperseg + 1)[:-1]
    s = np.full(nperseg // 2 + 1, 2.0 / (fs * np.sum(win * win)))
    s[0] /= 2.0
    if nperseg % 2 == 0:
        s[-1] /= 2.0
    return s


def cpsd(x: np.ndarray, fs: float, nperseg: int, noverlap: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Welch CPSD matrix of ``x`` (n_ch, n) sampled at ``fs`` [Hz]: (f (nf,) [Hz], S (nf, n_ch, n_ch) complex)."""
    X = segment_spectra(x, nperseg, noverlap)  # (n_seg, n_ch, nf)
    S = np.einsum("sif,sjf->fij", X, np.conj(X)) / X.shape[0]
    return np.fft.rfftfreq(nperseg, 1.0 / fs), S * density_scale(nperseg, fs)[:, None, None]


def cross_spectra(u: np.ndarray, y: np.ndarray, fs: float, nperseg: int,
                  noverlap: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Welch spectra of inputs ``u`` (n_u, n) and outputs ``y`` (n_y, n) from one set of segments:
    (S_uu (nf, n_u, n_u), S_yu (nf, n_y, n_u), S_yy (nf, n_y, n_y)), convention of the module doc."""
    U = segment_spectra(u, nperseg, noverlap)
    Y = segment_spectra(y, nperseg, noverlap)
    sc = density_scale(nperseg, fs)[:, None, None] / U.shape[0]
    return (np.einsum("sif,sjf->fij", U, np.conj(U)) * sc, np.einsum("sif,sjf->fij", Y, np.conj(U)) * sc,
            np.einsum("sif,sjf->fij", Y, np.conj(Y)) * sc)


def asd(S: np.ndarray) -> np.ndarray:
    """Autospectra (nf, n_ch) [unit^2/Hz]: the real diagonal of a CPSD matrix."""
    return np.real(np.einsum("fii->fi", S))


def coherence(S: np.ndarray) -> np.ndarray:
    """Ordinary coherence |S_ij|^2 / (S_ii S_jj) (nf, n_ch, n_ch) [-] (0 where an autospectrum is 0)."""
    d = asd(S)
    den = d[:, :, None] * d[:, None, :]
    return np.where(den > 0.0, np.abs(S) ** 2 / np.where(den > 0.0, den, 1.0), 0.0)


def phase(S: np.ndarray) -> np.ndarray:
    """Phase of S_ij [rad] (nf, n_ch, n_ch)."""
    return np.angle(S)


def db_error(S_resp: np.ndarray, S_spec: np.ndarray, lines: np.ndarray) -> np.ndarray:
    """10 log10(ASD_resp / ASD_spec) on the frequency ``lines`` (boolean mask (nf,)), (n_lines, n_ch) [dB];
    a line where the response is 0 counts as -300 dB (never as NaN)."""
    r, s = asd(S_resp)[lines], asd(S_spec)[lines]
    with np.errstate(divide="ignore"):
        return 10.0 * np.log10(np.maximum(r, 1e-30 * s) / s)


def rms_db_error(S_resp: np.ndarray, S_spec: np.ndarray, lines: np.ndarray) -> np.ndarray:
    """RMS over the ``lines`` of the dB error, per channel (n_ch,) [dB]."""
    e = db_error(S_resp, S_spec, lines)
    return np.sqrt(np.mean(e * e, axis=0))


def nearest_psd(S: np.ndarray) -> np.ndarray:
    """The Hermitian positive semi-definite matrices nearest (Frobenius) to ``S`` (nf, n, n): Hermitian part with
    negative eigenvalues set to 0 (a corrected spec or drive must stay a realisable CPSD)."""
    Hm = 0.5 * (S + np.conj(np.swapaxes(S, -1, -2)))
    lam, V = np.linalg.eigh(Hm)
    return np.einsum("fij,fj,fkj->fik", V, np.maximum(lam, 0.0), np.conj(V))


def interp_lines(freqs: np.ndarray, f: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Complex matrices ``M`` (nf, ...) on the grid ``f`` [Hz] interpolated to ``freqs`` [Hz] (linear in real and
    imaginary part; 0 beyond the grid). A convex combination of PSD matrices is PSD: CPSDs stay realisable."""
    freqs = np.asarray(freqs, dtype=float)
    flat = np.asarray(M).reshape(f.size, -1)
    out = np.empty((freqs.size, flat.shape[1]), dtype=complex)
    for k in range(flat.shape[1]):
        out[:, k] = (np.interp(freqs, f, flat[:, k].real, left=0.0, right=0.0)
                     + 1j * np.interp(freqs, f, flat[:, k].imag, left=0.0, right=0.0))
    return out.reshape(freqs.size, *np.asarray(M).shape[1:])
