"""Time signals with a prescribed CPSD matrix: random-phase realisation per segment and windowed overlap-add.

Realisation (one segment of ``n`` samples at sample period ``dt``): on the segment's FFT lines f_k = k / (n dt),
X_k = n sqrt(df / 2) L_k z_k with L_k L_k^H = S(f_k) (eigen-decomposition square root, so a singular S --
fully coherent channels -- is fine) and z_k a vector of independent unit phasors e^(i theta), theta uniform:
E[z z^H] = I, so E[X X^H] = n^2 (df / 2) S and the segment's variance is sum_k S(f_k) df (one-sided).

Overlap-add: segments of 2 h samples, each multiplied by the square root of a periodic Hann window, start every
h samples. sqrt(Hann) is the Hann window's power-complementary form: w(t)^2 + w(t + h)^2 = 1, so the sum of
two independent segments has the same variance at every instant (a plain Hann at 50 % overlap sums to 1 in
amplitude but dips to half the variance, -3 dB, between segment centres). Each window starts and ends at 0:
the drive is continuous (no step at a segment boundary, none at the start), and a new segment may be scaled
(level ramp, limit cap) without a discontinuity. The output of frame k is the h samples in which segment k-1
falls and segment k rises.
"""

from __future__ import annotations

import numpy as np

from rig_sim.control.spectra import interp_lines


def psd_sqrt(S: np.ndarray) -> np.ndarray:
    """L with L L^H = S per line (nf, n, n), from the Hermitian eigen-decomposition (negative eigenvalues -> 0)."""
    lam, V = np.linalg.eigh(0.5 * (S + np.conj(np.swapaxes(S, -1, -2))))
    return V * np.sqrt(np.maximum(lam, 0.0))[:, None, :]


def realise(f: np.ndarray, S: np.ndarray, n: int, dt: float, rng: np.random.Generator) -> np.ndarray:
    """One random-phase segment (n_ch, n) whose CPSD is ``S`` (nf, n_ch, n_ch) given on the grid ``f`` [Hz]
    (interpolated to the segment's lines); units of sqrt(S Hz)."""
    lines = np.fft.rfftfreq(n, dt)
    df = lines[1]
    L = psd_sqrt(interp_lines(lines, f, S))  # (nl, n_ch, n_ch)
    z = np.exp(2j * np.pi * rng.random((lines.size, S.shape[1])))
    X = n * np.sqrt(df / 2.0) * np.einsum("fij,fj->if", L, z)
    X[:, 0] = 0.0  # no mean
    if n % 2 == 0:
        X[:, -1] = 0.0  # the Nyquist line: a spec never reaches it, and it would be counted once, not twice
    return np.fft.irfft(X, n, axis=1)


def sqrt_hann(n: int) -> np.ndarray:
    """Square root of the periodic Hann window of ``n`` samples (0 at sample 0)."""
    return np.sqrt(0.5 * (1.0 - np.cos(2.0 * np.pi * np.arange(n) / n)))


class OverlapAdd:
    """Frames of ``hop`` samples from segments of 2 hop samples (module doc). ``push(segment)`` returns the next
    frame (n_ch, hop); ``tail()`` the falling half of the last segment (the drive back at rest)."""

    def __init__(self, n_ch: int, hop: int) -> None:
        self.hop = hop
        self.window = sqrt_hann(2 * hop)
        self._pending = np.zeros((n_ch, hop))

    def push(self, segment: np.ndarray) -> np.ndarray:
        """Add a segment (n_ch, 2 hop) (already scaled); return the completed frame (n_ch, hop)."""
        s = segment * self.window
        frame = self._pending + s[:, :self.hop]
        self._pending = s[:, self.hop:].copy()
        return frame

    @property
    def pending(self) -> np.ndarray:
        """The falling half of the last segment (n_ch, hop), not yet output."""
        return self._pending

    def tail(self) -> np.ndarray:
        """The last segment's falling half and one sample at 0 (n_ch, hop + 1): the signal back at rest (the
        periodic window's last sample is sin(pi / (2 hop)), not 0)."""
        out = np.hstack([self._pending, np.zeros((self._pending.shape[0], 1))])
        self._pending = np.zeros_like(self._pending)
        return out
