"""Deterministic fixed-step classical Runge-Kutta (RK4) for ``xdot = derivatives(x, u)``.

The input u is linearly interpolated between the two samples of a step (u0 at the start, u1 at the end),
so the RK4 stages use u0, (u0 + u1) / 2, (u0 + u1) / 2, u1. x may be (n_states,) or (n_states, N) for N
independent systems. No adaptivity, no reductions across N: the same inputs always give the same bits.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Derivatives = Callable[[np.ndarray, object], np.ndarray]


def rk4_step(derivatives: Derivatives, x: np.ndarray, u0, u1, dt: float) -> np.ndarray:
    """One RK4 step of size ``dt`` [s] from x with u going linearly from u0 to u1; returns the new state."""
    um = 0.5 * (u0 + u1)
    h2 = 0.5 * dt
    k1 = derivatives(x, u0)
    k2 = derivatives(x + h2 * k1, um)
    k3 = derivatives(x + h2 * k2, um)
    k4 = derivatives(x + dt * k3, u1)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def integrate(derivatives: Derivatives, x0: np.ndarray, u: np.ndarray, dt: float, substeps: int = 1) -> np.ndarray:
    """States at every sample of ``u`` (shape (..., n), sample k at time k dt): returns (n_states[, N], n).

    Sample 0 is x0; each sample interval is split into ``substeps`` RK4 steps with u linearly interpolated.
    """
    u = np.asarray(u, dtype=float)
    n = u.shape[-1]
    x = np.array(x0, dtype=float)
    out = np.empty((*x.shape, n))
    out[..., 0] = x
    for k in range(1, n):
        x = advance(derivatives, x, u[..., k - 1], u[..., k], dt, substeps)
        out[..., k] = x
    return out


def advance(derivatives: Derivatives, x: np.ndarray, u0, u1, dt: float, substeps: int = 1) -> np.ndarray:
    """Advance one sample interval ``dt`` [s] in ``substeps`` RK4 steps, u linear from u0 to u1."""
    if substeps == 1:
        return rk4_step(derivatives, x, u0, u1, dt)
    h = dt / substeps
    du = u1 - u0
    for j in range(substeps):
        ua = u0 + (j / substeps) * du if j else u0
        ub = u0 + ((j + 1) / substeps) * du if j + 1 < substeps else u1
        x = rk4_step(derivatives, x, ua, ub, h)
    return x
