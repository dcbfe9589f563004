"""Scalar summaries of a run for the docs table and the CLI: step-test peaks and settling, road RMS values."""

from __future__ import annotations

import numpy as np

from rig_sim.engine.run import RunResult


def step_metrics(result: RunResult, band: float = 0.02) -> dict[str, float]:
    """Heave-step metrics of corner FL (and the body CG accelerometer).

    peak_zs_ddot [m/s^2]: max |sprung acceleration| at the FL strut; peak_acc_cg [m/s^2]; peak_theta [rad]:
    max |control-arm angle|; settling_time [s]: time from the start of the step until zs stays within
    ``band`` * amplitude of its final value; overshoot [-]: (max zs - final) / amplitude.
    """
    spec = result.spec
    fl = result.suspension["fl"]
    zs = fl["zs"]
    t = result.t - spec.start_delay
    final = float(zs[-1])
    amp = abs(spec.amplitude) if spec.amplitude else 1.0
    outside = np.nonzero(np.abs(zs - final) > band * amp)[0]
    settle = float(t[outside[-1] + 1]) if outside.size and outside[-1] + 1 < t.size else float("nan")
    if not outside.size:
        settle = 0.0
    return {
        "peak_zs_ddot": float(np.max(np.abs(fl["zs_ddot"]))),
        "peak_acc_cg": float(np.max(np.abs(result.sensors["acc_cg"]))),
        "peak_theta": float(np.max(np.abs(fl["theta"]))),
        "settling_time": settle,
        "overshoot": float((np.max(zs) - final) / amp),
        "final_zs": final,
    }


def rms_metrics(result: RunResult, skip: float = 2.0) -> dict[str, float]:
    """RMS values over the run after ``start_delay + taper + skip`` [s] (transient discarded).

    zs_ddot, theta, d (FL corner) and the DAQ accelerations acc_cg, acc_seat [SI], plus post FL displacement.
    """
    spec = result.spec
    t0 = spec.start_delay + spec.rig().taper + skip
    m = result.t >= t0
    fl = result.suspension["fl"]

    def rms(x):
        return float(np.sqrt(np.mean(np.asarray(x)[m] ** 2)))

    return {
        "rms_zs_ddot": rms(fl["zs_ddot"]), "rms_theta": rms(fl["theta"]), "rms_d": rms(fl["d"] - fl["d"][0]),
        "rms_acc_cg": rms(result.sensors["acc_cg"]), "rms_acc_seat": rms(result.sensors["acc_seat"]),
        "rms_post_fl": rms(result.actuator["displacement"][0]), "duration_used": float(result.t[-1] - t0),
    }
