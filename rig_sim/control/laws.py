"""Random-control laws: plain functions of (FRF, spec, last response) -> next drive CPSD, apart from the loop.

Shapes: H (nf, n_ch, 4) [channel unit / m] (command displacement -> control channel), CPSD matrices (nf, n, n),
S[i, j] = E[X_i conj(X_j)] (``spectra``), so a drive u gives the response S_yy = H S_uu H^H.

- ``open_loop`` (Rattlesnake's pseudo-inverse law): S_uu = H+ S_spec H+^H with H+ the channel-weighted,
  regularised pseudo-inverse of ``inverse.regularised_pinv`` (W = diag(weights); H+ = (W H)+ W) -- the
  least-squares drive for more channels than posts, the exact one for as many.
- ``closed_loop``: the open-loop drive plus a drive-space correction C, C <- C + g (D - C), where
  D = S_uu,measured - H+ S_yy,measured H+^H is the part of the last drive that the FRF does not explain (0 when
  the FRF is exact, whatever the random realisation: drive and response come from the same samples, so their
  estimation noise cancels). At the fixed point H+ S_yy H+^H = H+ S_spec H+^H: the measured response meets the
  spec in the least-squares sense even with a wrong FRF, for 0 < g <= 1 while the FRF's error is moderate.
  The next drive is projected onto the positive semi-definite matrices (a CPSD must be realisable).
- ``drive_rms``: RMS of the post motion a drive CPSD asks for (displacement, velocity, acceleration through the
  servo), and the frequency that contributes most to each: what the limit check before the run reads.
"""

from __future__ import annotations

import numpy as np

from rig_sim.control.inverse import regularised_pinv
from rig_sim.control.spectra import nearest_psd


def weighted_pinv(H: np.ndarray, weights: np.ndarray | None = None, beta: float | np.ndarray = 1e-3,
                  method: str = "tikhonov") -> np.ndarray:
    """H+ = (W H)+ W (nf, 4, n_ch); ``weights`` (n_ch,) [1 / channel unit], None: all 1."""
    w = np.ones(H.shape[1]) if weights is None else np.asarray(weights, dtype=float)
    return regularised_pinv(H * w[None, :, None], beta, method) * w[None, None, :]


def sandwich(A: np.ndarray, S: np.ndarray) -> np.ndarray:
    """A S A^H per frequency: (nf, p, q) x (nf, q, q) -> (nf, p, p)."""
    return np.einsum("fpi,fij,fqj->fpq", A, S, np.conj(A))


def open_loop(Hp: np.ndarray, S_spec: np.ndarray) -> np.ndarray:
    """Drive CPSD (nf, 4, 4) [m^2/Hz] of the pseudo-inverse law from H+ (nf, 4, n_ch) and the spec (nf, n, n)."""
    return sandwich(Hp, S_spec)


def closed_loop(Hp: np.ndarray, S_spec: np.ndarray, S_resp: np.ndarray, S_drive: np.ndarray,
                correction: np.ndarray | None, gain: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Next drive CPSD and the updated correction (module doc) from the last measured response CPSD ``S_resp``
    (nf, n, n) and the measured drive CPSD ``S_drive`` (nf, 4, 4) of the same samples (both at full level)."""
    D = S_drive - sandwich(Hp, S_resp)
    C = D * gain if correction is None else correction + gain * (D - correction)
    return nearest_psd(open_loop(Hp, S_spec) + C), C


def servo_gain(f: np.ndarray, bandwidth: float, damping: float, actuator: str = "servo") -> np.ndarray:
    """Measured / commanded post displacement of the 2nd-order servo at ``f`` [Hz] (1 for ideal posts)."""
    if actuator == "ideal":
        return np.ones(np.shape(f), dtype=complex)
    wn, w = 2.0 * np.pi * bandwidth, 2.0 * np.pi * np.asarray(f, dtype=float)
    return wn * wn / (wn * wn - w * w + 2j * damping * wn * w)


def drive_rms(f: np.ndarray, S_drive: np.ndarray, rig) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per limit (stroke, velocity, acceleration): (RMS per post (4,) [m, m/s, m/s^2], frequency [Hz] of the
    largest contribution per post (4,)) of the measured post motion that the command CPSD ``S_drive`` asks for."""
    df = f[1] - f[0]
    g2 = np.abs(servo_gain(f, rig.servo_bandwidth, rig.servo_damping, rig.actuator)) ** 2
    a = np.real(np.einsum("fpp->fp", S_drive)) * g2[:, None]  # measured displacement ASD [m^2/Hz]
    w2 = (2.0 * np.pi * f[:, None]) ** 2
    out = {}
    for name, dens in (("stroke", a), ("velocity", a * w2), ("acceleration", a * w2 * w2)):
        out[name] = (np.sqrt(np.sum(dens, axis=0) * df), f[np.argmax(dens, axis=0)])
    return out
