"""Drives: the drive-file format of ``config/tests/drives`` (``t, fl, fr, rl, rr`` [s, m]), the actuator-limit
check and scaling, and one rig run of a drive through the offline chain (``run_test`` of a ``drive_file`` test:
exactly what replaying the written file on the rig does).

Limits: the servo (``ActuatorBank``, same discretisation as the rig) is run on the drive with the limits lifted;
its peak measured displacement, velocity and acceleration are compared with ``fraction`` of the rig's stroke,
velocity and acceleration limits. The servo is linear, so a drive whose peak ratio r exceeds 1 is scaled by 1 / r,
and the note names the post and limit that set the scale.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rig_sim.errors import ParameterError
from rig_sim.layout import POST_LABELS
from rig_sim.rig.actuator import ActuatorBank, ActuatorLimits, ServoParams
from rig_sim.rig.description import RigParameters, TestSpec

_LIMIT_UNITS = {"stroke": "m", "velocity": "m/s", "acceleration": "m/s^2"}


@dataclass(frozen=True)
class LimitNote:
    """A drive scaled down to stay inside the limits: ``scale`` [-] applied, the ``post`` and ``limit`` that set it,
    the predicted peak ``value`` before scaling and the allowed ``allowed`` (= fraction * limit), SI units; where:
    ``t`` [s] of the peak on the drive's time line and ``f`` [Hz], the frequency that carries most of that post's
    motion in the limited quantity (displacement, velocity or acceleration)."""

    scale: float
    post: str
    limit: str
    value: float
    allowed: float
    t: float = float("nan")
    f: float = float("nan")

    @property
    def message(self) -> str:
        """One line for the user."""
        u = _LIMIT_UNITS[self.limit]
        return (f"drive scaled by {self.scale:.4f}: post {self.post} {self.limit} {self.value:.4g} {u} would exceed "
                f"{self.allowed:.4g} {u} (limit x fraction) at t = {self.t:.3f} s, mostly at {self.f:.3g} Hz")


def servo_response(u: np.ndarray, rig: RigParameters, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Measured post displacement [m], velocity [m/s], acceleration [m/s^2] (each (4, n)) the rig's servo gives for
    the commanded displacement ``u`` (4, n), limits lifted (nothing faults)."""
    big = ActuatorLimits(1e9, 1e9, 1e12)
    bank = ActuatorBank(big, ServoParams.from_rig(rig, dt))
    b = bank.step_block(np.asarray(u, dtype=float))
    return b.displacement, b.velocity, b.acceleration


def limit_ratios(u: np.ndarray, rig: RigParameters, dt: float, fraction: float = 0.9) -> dict[str, np.ndarray]:
    """Peak |measured| / (fraction * limit) per limit name, (4,) per post."""
    y, v, a = servo_response(u, rig, dt)
    return {"stroke": np.max(np.abs(y), axis=1) / (fraction * rig.stroke_limit),
            "velocity": np.max(np.abs(v), axis=1) / (fraction * rig.velocity_limit),
            "acceleration": np.max(np.abs(a), axis=1) / (fraction * rig.acceleration_limit)}


def fit_to_limits(u: np.ndarray, rig: RigParameters, dt: float,
                  fraction: float = 0.9) -> tuple[np.ndarray, LimitNote | None]:
    """``u`` unchanged if the servo keeps every post within ``fraction`` of every limit, else scaled down (see the
    module doc) with the note saying which limit set the scale."""
    if not 0.0 < fraction <= 1.0:
        raise ParameterError("limit_fraction", fraction, "0 < fraction <= 1")
    y, v, a = servo_response(u, rig, dt)
    lims = {"stroke": rig.stroke_limit, "velocity": rig.velocity_limit, "acceleration": rig.acceleration_limit}
    motion = {"stroke": y, "velocity": v, "acceleration": a}
    r = {k: np.max(np.abs(m), axis=1) / (fraction * lims[k]) for k, m in motion.items()}
    name = max(r, key=lambda k: float(np.max(r[k])))
    worst = float(np.max(r[name]))
    if worst <= 1.0:
        return u, None
    p = int(np.argmax(r[name]))
    x = motion[name][p]
    spec = np.abs(np.fft.rfft(x - x.mean())) ** 2
    f = np.fft.rfftfreq(x.size, dt)
    scale = 1.0 / worst
    return u * scale, LimitNote(scale, POST_LABELS[p], name, worst * fraction * lims[name], fraction * lims[name],
                                float(np.argmax(np.abs(x)) * dt), float(f[1 + np.argmax(spec[1:])]))


def write_drive_file(path: str | Path, u: np.ndarray, dt: float, comment: str = "") -> Path:
    """Write ``u`` (4, n) [m] sampled every ``dt`` [s] from t = 0 as a drive file (``t,fl,fr,rl,rr``, ``%.12g``).

    The first sample must be 0 (the rig starts at rest): the TWR drives are tapered to 0 at both ends."""
    u = np.asarray(u, dtype=float)
    if u.ndim != 2 or u.shape[0] != 4:
        raise ParameterError("drive", u.shape, "(4, n) post displacements")
    if not np.all(np.isfinite(u)):
        raise ParameterError("drive", "non-finite", "finite displacements")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    t = np.arange(u.shape[1]) * dt
    head = "t,fl,fr,rl,rr"
    if comment:
        head = "\n".join("# " + c for c in comment.splitlines()) + "\n" + head
    np.savetxt(p, np.column_stack([t, u.T]), delimiter=",", header=head, comments="", fmt="%.12g")
    return p


def drive_spec(base: TestSpec | None, drive_path: str | Path, n: int, dt: float, test_id: str = "twr",
               seed_offset: int = 0) -> TestSpec:
    """The drive-file test of a drive of ``n`` samples: rig parameters and model of ``base`` (defaults if None),
    ``start_delay`` 0 (the drive holds its own lead-in), ``duration`` (n - 1) dt, seed ``base.seed +
    seed_offset`` (a drive file draws nothing; the seed only picks the sensor noise when the sensor model has
    noise and no fixed ``sensor_seed``: every run of a real rig has its own noise)."""
    base = base if base is not None else TestSpec()
    d = dataclasses.asdict(base)
    d.update(profile="drive_file", drive_file=str(drive_path), start_delay=0.0, duration=(n - 1) * dt,
             sample_period=dt, test_id=test_id, start_stamp=0.0, seed=(base.seed + seed_offset) % 2**32)
    return TestSpec.from_dict(d)


def run_drive(u: np.ndarray, base: TestSpec, vehicle, drive_path: str | Path, test_id: str = "twr",
              seed_offset: int = 0):
    """Write ``u`` (4, n) [m], sampled every ``base.sample_period``, as a drive file at ``drive_path`` and run its
    drive-file test (rig parameters of ``base``, see ``drive_spec``) on ``vehicle``; returns ``(spec, RunResult)``."""
    from rig_sim.engine.run import run_test

    dt = base.sample_period
    write_drive_file(drive_path, u, dt)
    spec = drive_spec(base, drive_path, u.shape[1], dt, test_id, seed_offset)
    return spec, run_test(spec, vehicle)
