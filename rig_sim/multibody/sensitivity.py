"""The Table 3 design through the twin: one Macpherson twin per design (hard points re-derived from its A, B, C),
all run on the same post input with ``mujoco.rollout``, in chunks (memory: one chunk's states and sensors)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rig_sim.model.params import CornerParams, KinematicsParams
from rig_sim.multibody.hardpoints import MultibodyParams
from rig_sim.multibody.macpherson import Options, macpherson
from rig_sim.multibody.simulate import simulate

CHUNK = 25  # designs per rollout call: ~55 MB of states and sensors for 10 s at 1 kHz


def twin_rms(designs: Sequence[CornerParams], mb: MultibodyParams, kin: KinematicsParams, zr: np.ndarray,
             dt: float, transient: float, outputs: Sequence[str], opts: Options | None = None,
             threads: int = 2) -> np.ndarray:
    """(N, len(outputs)) RMS of each design's twin over t >= ``transient`` [s] on post input ``zr`` [m]."""
    t = np.arange(zr.size) * dt
    w = t >= transient
    out = np.empty((len(designs), len(outputs)))
    for a in range(0, len(designs), CHUNK):
        chunk = designs[a:a + CHUNK]
        twins = [macpherson(mb, p, kin, opts or Options(), dt, rederive=True, check=False) for p in chunk]
        for i, tr in enumerate(simulate(twins, zr, dt, threads=threads)):
            out[a + i] = [np.sqrt(np.mean(np.square(tr.outputs[k][w]))) for k in outputs]
    return out
