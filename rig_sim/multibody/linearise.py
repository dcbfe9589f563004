"""Modes of a twin about static equilibrium: the continuous-time Jacobian of xdot = (qvel, qacc(qpos, qvel)) by
centred differences of ``mj_forward`` (post held at 0), and its eigenvalues. (MuJoCo's own
``mjd_transitionFD`` does not support the RK4 integrator.) Every joint is a hinge or a slide, so qpos and qvel
have the same size and x = (qpos, qvel)."""

from __future__ import annotations

import mujoco
import numpy as np

from rig_sim.model.linear import Mode
from rig_sim.multibody.twin import Twin

#: oscillatory modes above this [Hz] are the constraint's own (its 2 ms time constant), not the suspension's
MAX_MODE_HZ = 60.0


def jacobian(tw: Twin, eps: float = 1e-7) -> np.ndarray:
    """A = d(qvel, qacc)/d(qpos, qvel) at rest, (2 nv, 2 nv), centred differences of step eps."""
    m = tw.model
    d = mujoco.MjData(m)
    nv = m.nv
    x0 = np.zeros(2 * nv)

    def f(x: np.ndarray) -> np.ndarray:
        d.qpos[:] = x[:nv]
        d.qvel[:] = x[nv:]
        d.act[:] = 0.0
        mujoco.mj_forward(m, d)
        return np.concatenate([d.qvel, d.qacc])

    A = np.empty((2 * nv, 2 * nv))
    for k in range(2 * nv):
        e = np.zeros(2 * nv)
        e[k] = eps
        A[:, k] = (f(x0 + e) - f(x0 - e)) / (2 * eps)
    return A


def twin_modes(tw: Twin) -> list[Mode]:
    """Oscillatory modes below ``MAX_MODE_HZ`` of the twin at rest, by frequency: for a corner the body (~1 Hz)
    and wheel-hop (~15 Hz) modes. fn [Hz] = |s| / 2 pi, zeta = -Re(s) / |s|."""
    out = []
    for s in np.linalg.eigvals(jacobian(tw)):
        wn = abs(s)
        if s.imag <= 1e-9 * max(wn, 1.0) or wn / (2 * np.pi) > MAX_MODE_HZ:
            continue  # one of each conjugate pair; real roots and the constraint's fast ones are not modes
        out.append(Mode(fn=wn / (2 * np.pi), zeta=float(-s.real / wn), fd=s.imag / (2 * np.pi), eigenvalue=complex(s),
                        shape=np.zeros(0)))
    return sorted(out, key=lambda md: md.fn)
