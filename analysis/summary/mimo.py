"""MIMO transmissibility of a test whose four posts move independently (uncorrelated random drives).

With several posts moving at once a single-post H1 mixes in the other posts' share of the response. When the
posts are uncorrelated with each other, the four-input H1 (``rig_sim.dsp.h1``: S_uu H^T = S_uy per frequency)
separates it: one FRF from each post to each body response, the multiple coherence telling how much of the
response the four posts explain. ISO roads are not such a test: each rear post replays its front post one
wheelbase later, fully coherent with it, and the input matrix is singular; so the MIMO estimate is made only when
every pair of posts has a mean coherence below ``MAX_PAIR_COHERENCE`` over the band where they carry power.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from scipy import signal

from rig_sim import topics as T
from rig_sim.dsp import h1
from rig_sim.layout import CORNERS

from .. import spectra as SP

__all__ = ["MAX_PAIR_COHERENCE", "OUTPUTS", "mimo_rows", "mimo_transmissibility"]

#: the body responses of the MIMO estimate (accelerometers, turned into displacements)
OUTPUTS = ("acc_cg", "acc_seat")
#: posts whose mean pairwise coherence stays below this are independent enough for the four-input H1 [-]
MAX_PAIR_COHERENCE = 0.3


def _pair_coherence(posts: np.ndarray, fs: float, nperseg: int) -> float:
    """The largest mean coherence of any two posts over the bins where both carry power [-]."""
    worst = 0.0
    for i in range(posts.shape[0]):
        for j in range(i + 1, posts.shape[0]):
            f, c = signal.coherence(posts[i], posts[j], fs=fs, nperseg=nperseg)
            _, pi = signal.welch(posts[i], fs=fs, nperseg=nperseg)
            _, pj = signal.welch(posts[j], fs=fs, nperseg=nperseg)
            m = (pi > 1e-4 * pi.max()) & (pj > 1e-4 * pj.max()) & (f > 0)
            if m.any():
                worst = max(worst, float(np.mean(c[m])))
    return worst


def mimo_transmissibility(col: Callable[[str, str], np.ndarray], have: Callable[[str, str], bool],
                          fs: float) -> dict[str, Any] | None:
    """f [Hz], H (nf, outputs, posts) [m/m], multiple coherence (nf, outputs), ``valid`` bins, outputs, posts and
    the largest pairwise post coherence; None when the posts are not independent or a channel is missing."""
    outputs = [o for o in OUTPUTS if have(T.SENSORS, o)]
    if not outputs or not all(have(T.ACTUATOR, f"{c}.displacement") for c in CORNERS):
        return None
    posts = np.vstack([col(T.ACTUATOR, f"{c}.displacement") for c in CORNERS])
    if np.min(np.ptp(posts, axis=1)) <= 0:
        return None
    nseg = SP.segment_length(posts.shape[1], fs)
    pair = _pair_coherence(posts, fs, nseg)
    if pair >= MAX_PAIR_COHERENCE:
        return None
    y = np.vstack([col(T.SENSORS, o) for o in outputs])
    est = h1(posts, y, fs, window="hann", nperseg=nseg, noverlap=nseg // 2, detrend="constant")
    w2 = (2 * np.pi * est.f) ** 2
    H = np.where(est.f[:, None, None] > 0, -est.H / np.where(w2 > 0, w2, 1.0)[:, None, None], 0.0)
    power = np.min(np.real(np.einsum("fkk->fk", est.suu)), axis=1)
    valid = (power > 1e-4 * power.max()) & (est.f > 0) & (np.min(est.coherence, axis=1) >= 0.9)
    return {"f": est.f, "H": H, "coherence": est.coherence, "valid": valid, "outputs": outputs,
            "posts": [c.upper() for c in CORNERS], "pair_coherence": pair}


def mimo_rows(m: dict[str, Any]) -> list[dict[str, Any]]:
    """Per output and post: |H| peak [-] and its frequency [Hz] over the valid bins, and the low-frequency |H|
    (mean over the valid bins below 0.8 Hz: the share of the body's motion that post carries quasi-statically)."""
    rows = []
    f, v = m["f"], m["valid"]
    low = v & (f < 0.8)
    for i, o in enumerate(m["outputs"]):
        for k, p in enumerate(m["posts"]):
            mag = np.abs(m["H"][:, i, k])
            j = int(np.argmax(np.where(v, mag, -1.0))) if v.any() else 0
            rows.append({"output": o, "post": p, "peak": float(mag[j]) if v.any() else float("nan"),
                         "f_peak": float(f[j]) if v.any() else float("nan"),
                         "low_frequency": float(np.mean(mag[low])) if low.any() else float("nan")})
    return rows
