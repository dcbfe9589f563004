"""Scalar summaries of one simulated run (a ``RunResult``) for the docs table and ``rig_sim.cli run``: step-test
peaks, settling and overshoot (:func:`analysis.spectra.step_response`, the one step-response definition), road
RMS values (:func:`analysis.metrics.rms`, the one RMS).

Every key carries its SI unit as a suffix (``_m``, ``_m_s2``, ``_rad``, ``_s``; ``_ratio`` for dimensionless).
"""

from __future__ import annotations

import numpy as np

from rig_sim.engine.run import RunResult

from .metrics import rms as _rms
from .spectra import step_response


def step_metrics(result: RunResult, band: float = 0.02) -> dict[str, float]:
    """Heave-step metrics of corner FL (and the body CG accelerometer).

    peak_zs_ddot_m_s2: max |sprung acceleration| at the FL strut; peak_acc_cg_m_s2; peak_theta_rad: max
    |control-arm angle|; settling_time_s and overshoot_ratio: :func:`analysis.spectra.step_response` (the one
    step-response definition, also the summary page's) of ``zs`` against post FL's **command** -- settling from
    the command's start until zs stays within ``band`` x step of the commanded final value (the static response
    of a heave step on a linear suspension is the post displacement, and the command does not depend on the test
    length, whereas ``zs`` at the end of a finite test is still converging), overshoot = max excursion beyond it /
    step (0 if none); NaN where not reached or the command does not move; final_zs_m: zs at the end of the test;
    command_final_m: the commanded final displacement of post FL.
    """
    spec = result.spec
    fl = result.suspension["fl"]
    zs = fl["zs"]
    if result.command is not None:
        command = result.command.displacement[0]
    else:  # a batch set's view carries no command track: the step as the test states it
        command = np.where(result.t > spec.start_delay, float(spec.amplitude), 0.0)
    step = step_response(result.t, command, zs, band)
    nan = float("nan")
    return {
        "peak_zs_ddot_m_s2": float(np.max(np.abs(fl["zs_ddot"]))),
        "peak_acc_cg_m_s2": float(np.max(np.abs(result.sensors["acc_cg"]))),
        "peak_theta_rad": float(np.max(np.abs(fl["theta"]))),
        "settling_time_s": step.settling_time if step else nan,
        "overshoot_ratio": step.overshoot if step else nan,
        "final_zs_m": float(zs[-1]),
        "command_final_m": float(command[-1]),
    }


def rms_metrics(result: RunResult, skip: float = 2.0) -> dict[str, float]:
    """RMS values over the run after ``start_delay + taper + skip`` [s] (transient discarded).

    zs_ddot [m/s^2], theta [rad], d [m] (FL corner) and the DAQ accelerations acc_cg, acc_seat [m/s^2], plus post
    FL displacement [m] and the duration used [s].
    """
    spec = result.spec
    t0 = spec.start_delay + spec.rig().taper + skip
    m = result.t >= t0
    fl = result.suspension["fl"]

    def rms(x):
        return _rms(np.asarray(x)[m])

    return {
        "rms_zs_ddot_m_s2": rms(fl["zs_ddot"]), "rms_theta_rad": rms(fl["theta"]), "rms_d_m": rms(fl["d"] - fl["d"][0]),
        "rms_acc_cg_m_s2": rms(result.sensors["acc_cg"]), "rms_acc_seat_m_s2": rms(result.sensors["acc_seat"]),
        "rms_post_fl_m": rms(result.actuator["displacement"][0]), "duration_used_s": float(result.t[-1] - t0),
    }
