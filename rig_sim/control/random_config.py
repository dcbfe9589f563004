"""The settings of random vibration control (:class:`RandomConfig`), apart from the controller itself
(:mod:`rig_sim.control.random_control`): the command line takes its defaults and ranges from here without
importing the controller's numerics (scipy.signal, ~1-2 s of CPU at every ``python -m rig_sim.cli`` start)."""

from __future__ import annotations

from dataclasses import dataclass

from rig_sim.control.checks import Field, check_fields
from rig_sim.errors import ParameterError

__all__ = ["RandomConfig"]


@dataclass(frozen=True)
class RandomConfig:
    """Controller settings: ``frame`` [samples] per control frame; ``nperseg`` [samples] per CPSD segment;
    ``frames`` to run (ramp included); ``start_db`` [dB] open-loop level; ``ramp_frames`` to full level;
    ``averages`` [frames] of the running response average; ``gain`` [-] of the correction; ``beta`` [-] and
    ``method`` of the inverse; ``limit_fraction`` [-]; ``crest`` [-] peak / RMS assumed by the pre-check;
    ``abort_share`` [-], ``min_abort_frames``; ``seed`` of the random phases."""

    frame: int = 2048
    nperseg: int = 1024
    frames: int = 20
    start_db: float = -6.0
    ramp_frames: int = 4
    averages: int = 16
    gain: float = 0.5
    beta: float = 1e-3
    method: str = "tikhonov"
    limit_fraction: float = 0.9
    crest: float = 4.0
    abort_share: float = 0.1
    min_abort_frames: int = 4
    seed: int = 1

    def validate(self) -> RandomConfig:
        """Check every field; return self."""
        check_fields(self, _FIELDS)
        if self.nperseg > 2 * self.frame:
            raise ParameterError("nperseg", self.nperseg, f"<= 2 x frame ({2 * self.frame} samples)")
        return self

    def level_db(self, k: int) -> float:
        """Level of frame k [dB re full]."""
        if self.ramp_frames == 0 or k >= self.ramp_frames:
            return 0.0
        return self.start_db * (1.0 - k / self.ramp_frames)


_FIELDS = (*(Field(n, lo, hi, integer=True) for n, lo, hi in (
    ("frame", 64, 1 << 20), ("nperseg", 16, 1 << 20), ("frames", 1, 100_000), ("ramp_frames", 0, 1000),
    ("averages", 1, 10_000), ("min_abort_frames", 1, 10_000))),
    Field("start_db", -60.0, 0.0, unit="dB"), Field("gain", 1e-6, 1.0), Field("beta", 0.0, 0.999),
    Field("limit_fraction", 1e-3, 1.0), Field("crest", 1.0, 10.0), Field("abort_share", 0.0, 1.0))
