"""Linear analysis of xdot = A x + B u, y = C x + D u: modes, frequency response, RMS response to a PSD (Eq. 31).

Works for the corner (``MacphersonCorner.linearise``), the quarter car and the full vehicle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import trapezoid

from rig_sim.errors import ParameterError, one_of


@dataclass(frozen=True)
class Mode:
    """One mode: natural frequency ``fn`` [Hz] (undamped, |lambda| / 2 pi), damping ratio ``zeta`` [-],
    damped frequency ``fd`` [Hz], eigenvalue ``eigenvalue`` [1/s] and right eigenvector ``shape`` (state space)."""

    fn: float
    zeta: float
    fd: float
    eigenvalue: complex
    shape: np.ndarray


def modes(A: np.ndarray, tol: float = 1e-9) -> list[Mode]:
    """Oscillatory and real modes of A, sorted by natural frequency; one entry per complex-conjugate pair.

    Eigenvalues with |lambda| < tol (locked or rigid-body states) are dropped. A real (overdamped) eigenvalue
    lambda < 0 is reported with fn = |lambda| / 2 pi, zeta = 1 (>= 1 is not resolved for single real roots).
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ParameterError("A", A.shape, "a square matrix")
    lam, vec = np.linalg.eig(A)
    out: list[Mode] = []
    for i, li in enumerate(lam):
        wn = abs(li)
        if wn < tol or li.imag < -1e-12 * max(wn, 1.0):
            continue  # keep one of each pair (positive imaginary part)
        zeta = -li.real / wn
        out.append(Mode(fn=wn / (2 * np.pi), zeta=float(min(zeta, 1.0)) if abs(li.imag) <= 1e-12 * wn else float(zeta),
                        fd=abs(li.imag) / (2 * np.pi), eigenvalue=complex(li), shape=vec[:, i]))
    return sorted(out, key=lambda m: m.fn)


def frequency_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray | float,
                       f: np.ndarray) -> np.ndarray:
    """H(f) = C (j 2 pi f I - A)^-1 B + D for every frequency f [Hz].

    B: (n,) for one input or (n, m); C: (p, n) or (n,); D: scalar, (p,), or (p, m).
    Returns complex H of shape (p, m, nf); a single input and/or output squeezes those axes away
    (1 input, p outputs -> (p, nf); 1 input, 1 output -> (nf,)).
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    B2 = np.asarray(B, dtype=float).reshape(n, -1)
    C2 = np.atleast_2d(np.asarray(C, dtype=float))
    p, m = C2.shape[0], B2.shape[1]
    D2 = np.broadcast_to(np.asarray(D, dtype=float).reshape(p, -1) if np.ndim(D) else np.full((p, m), float(D)),
                         (p, m))
    f = np.atleast_1d(np.asarray(f, dtype=float))
    s = 2j * np.pi * f
    # solve (sI - A) X = B for all s at once
    M = s[:, None, None] * np.eye(n)[None] - A[None]
    X = np.linalg.solve(M, np.broadcast_to(B2, (len(f), n, m)))
    H = np.einsum("pn,fnm->pmf", C2, X) + D2[:, :, None]
    if m == 1:
        H = H[:, 0, :]
        if p == 1:
            H = H[0]
    elif p == 1:
        H = H[0]
    return H


def transmissibility(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray | float,
                     f: np.ndarray) -> np.ndarray:
    """|H(f)| (magnitude of :func:`frequency_response`); for displacement outputs, the transmissibility ratio."""
    return np.abs(frequency_response(A, B, C, D, f))


def rms_response(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray | float,
                 psd: Callable[[np.ndarray], np.ndarray] | np.ndarray, f: np.ndarray) -> np.ndarray:
    """Stationary RMS of each output for a single input of one-sided PSD S(f) (Eq. 31):
    rms = sqrt(integral |H(f)|^2 S(f) df), trapezoid over the given grid f [Hz] (use a fine, e.g. log, grid).

    ``psd``: callable S(f) or array on the grid, in input-unit^2 / Hz. Returns shape (p,) (or a float for p = 1).
    """
    f = np.asarray(f, dtype=float)
    S = psd(f) if callable(psd) else np.asarray(psd, dtype=float)
    if np.shape(S) != f.shape:
        raise ParameterError("psd", np.shape(S), f"an array of the grid's shape {f.shape}")
    H = frequency_response(A, B, C, D, f)
    val = np.sqrt(trapezoid(np.abs(H) ** 2 * S, f, axis=-1))
    return float(val) if np.ndim(val) == 0 else val


# ISO 8608 displacement PSD at n0 = 0.1 cycle/m, geometric mean of each class [m^3] (Gd(n0)); the paper's
# Table 2 gives the same classes at Omega0 = 1 rad/m: Gd(Omega0) = Gd(n0) (2 pi n0)^2 / (2 pi) = 16e-6 m^3 for C.
ISO8608_GD_N0 = {"A": 16e-6, "B": 64e-6, "C": 256e-6, "D": 1024e-6, "E": 4096e-6}


def iso8608_psd(road_class: str, speed: float, waviness: float = 2.0) -> Callable[[np.ndarray], np.ndarray]:
    """Temporal one-sided displacement PSD S(f) [m^2/Hz] of an ISO 8608 road driven at ``speed`` [m/s]:
    S(f) = Gd(n0) (n / n0)^-w / v, n = f / v, n0 = 0.1 cycle/m (analysis helper; the rig's road generator
    in rig_sim.rig is the authority for time signals)."""
    if road_class not in ISO8608_GD_N0:
        raise ParameterError("road_class", road_class, one_of(sorted(ISO8608_GD_N0)))
    if not speed > 0:
        raise ParameterError("speed", speed, "> 0 m/s")
    gd = ISO8608_GD_N0[road_class]

    def S(f: np.ndarray) -> np.ndarray:
        n = np.asarray(f, dtype=float) / speed
        return gd * (n / 0.1) ** (-waviness) / speed

    return S
