"""H1 frequency-response estimation from sampled inputs and outputs: the one implementation of H1 in the project.

Used by the per-test summary (``analysis/spectra.py``: one post -> one response, the transmissibility read from a
bag) and by time waveform replication (``rig_sim/control/identify.py``: four posts -> the response channels).

Why this place: the estimator is plain signal processing on arrays, the same for a bag's columns and for a
simulated run. The analysis computes its numbers from logs only and must not import the simulator (engine, model,
rig) to get them; the twr package is a rig-side tool and should not depend on the analysis package. A module at the
top of ``rig_sim`` that imports nothing but numpy and scipy (as ``rig_sim/errors.py`` imports only the stdlib, and
``rig_sim/__init__.py`` imports nothing) is below both: the analysis imports it as it imports ``rig_sim.bag`` to
read logs, and twr imports it without pulling in the analysis.

Estimator: Welch cross-spectra from ``scipy.signal.csd`` (auto-spectra of the outputs from ``scipy.signal.welch``),
S_uu[k, l] = E[conj(U_k) U_l], S_uy[k, c] = E[conj(U_k) Y_c]; per frequency H1 solves S_uu H^T = S_uy (for one
input: H = S_uy / S_uu), H = 0 where S_uu is singular. Multiple coherence per output,
gamma^2 = S_yhat,yhat / S_yy with yhat = H u (for one input, the ordinary coherence |S_uy|^2 / (S_uu S_yy)).
Window, segment length, overlap, FFT length and detrending are the caller's (scipy's meaning).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

__all__ = ["H1", "h1"]


@dataclass
class H1:
    """An H1 estimate: ``f`` (nf,) [Hz]; ``H`` (nf, n_out, n_in) complex [output unit / input unit]; ``suu``
    (nf, n_in, n_in) input cross-spectra [input unit^2/Hz], ``suu[:, k, l]`` = E[conj(U_k) U_l]; ``syy`` (nf, n_out)
    output auto-spectra [output unit^2/Hz]; ``coherence`` (nf, n_out) multiple coherence [-]; ``segments``: the
    number of Welch segments averaged."""

    f: np.ndarray
    H: np.ndarray
    suu: np.ndarray
    syy: np.ndarray
    coherence: np.ndarray
    segments: int


def h1(u: np.ndarray, y: np.ndarray, fs: float, *, nperseg: int, noverlap: int | None = None,
       window: str = "hann", nfft: int | None = None, detrend: str | bool = False) -> H1:
    """H1 from inputs ``u`` (n_in, n) or (n,) to outputs ``y`` (n_out, n) or (n,) sampled at ``fs`` [Hz]
    (see the module doc); ``nperseg``, ``noverlap`` (default nperseg // 2), ``window``, ``nfft``, ``detrend`` as
    in ``scipy.signal.csd``."""
    u = np.atleast_2d(np.asarray(u, dtype=float))
    y = np.atleast_2d(np.asarray(y, dtype=float))
    if u.shape[1] != y.shape[1]:
        raise ValueError(f"inputs and outputs differ in length ({u.shape[1]} and {y.shape[1]} samples)")
    noverlap = nperseg // 2 if noverlap is None else noverlap
    kw = dict(fs=fs, window=window, nperseg=nperseg, noverlap=noverlap, nfft=nfft, detrend=detrend)
    f, suy = signal.csd(u[:, None, :], y[None, :, :], **kw)  # suy[k, c] = E[conj(U_k) Y_c]
    _, syy = signal.welch(y, **kw)
    suy_f = np.moveaxis(suy, -1, 0)  # (nf, n_in, n_out)
    Ht = np.zeros_like(suy_f)
    if u.shape[0] == 1:  # one input: S_uu is its (real) Welch PSD, and the 1x1 solve a division per bin
        _, suu = signal.welch(u, **kw)
        suu_f = suu.T[:, :, None].astype(complex)  # (nf, 1, 1)
        ok = suu[0] != 0
        Ht[ok] = suy_f[ok] / suu[0, ok, None, None]
    else:
        _, suu = signal.csd(u[:, None, :], u[None, :, :], **kw)  # suu[k, l] = E[conj(U_k) U_l]
        suu_f = np.moveaxis(suu, -1, 0)  # (nf, n_in, n_in)
        ok = np.abs(np.linalg.det(suu_f)) > 0
        Ht[ok] = np.linalg.solve(suu_f[ok], suy_f[ok])  # Suu H^T = Suy
    H = np.transpose(Ht, (0, 2, 1))  # (nf, n_out, n_in)
    # predicted output auto-spectrum sum_kl H_ck conj(H_cl) E[U_k conj(U_l)], E[U_k conj(U_l)] = suu[l, k]
    s_hat = np.einsum("fck,fcl,flk->fc", H, np.conj(H), suu_f).real
    syy_f = syy.T
    coh = np.where(syy_f > 0, s_hat / np.where(syy_f > 0, syy_f, 1.0), 0.0)
    segments = 1 + (u.shape[1] - nperseg) // (nperseg - noverlap)
    return H1(f, H, suu_f, syy_f, coh, int(segments))
