"""Run twins on the rig's post displacement with ``mujoco.rollout`` (many models in one call, in C).

Input convention (the engine's, rig_sim/engine/integrator.py): sample k at t = k dt; between two samples the post
moves linearly. The post displacement is each twin's tyre actuator state (``act``); the control of step k (of
every actuator) is the post velocity (zr[k+1] - zr[k]) / dt, so RK4 integrates the post exactly linearly.
Sample 0 is the initial state (static equilibrium, qpos = qvel = 0, act = zr[0]).

Sensors: MuJoCo evaluates them in the first stage of a step, i.e. at the state the step starts from, so the
sensor row of step k belongs to sample k; one extra step (control 0) gives the row of the last sample.

Faults, each one line: a non-finite or runaway state, or a state MuJoCo reset (its answer to an unstable
acceleration), raises ``BlowUp`` with the time and the last good state; a strut travel beyond the hard-point
file's limits raises ``StrutLimit`` naming the limit. Nothing non-finite is returned.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout

from rig_sim.engine.simulator import BlowUp
from rig_sim.errors import ParameterError, SimulationError
from rig_sim.multibody.mjtimer import profiler_clock_off
from rig_sim.multibody.twin import Twin, read_component

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
_log = logging.getLogger(__name__)
# MuJoCo's warnings (e.g. "Nan, Inf or huge value in QACC ... unstable") go to the log, not to the file
# MUJOCO_LOG.TXT it would append to in the working directory; the fault itself is raised as BlowUp below
mujoco.set_mju_user_warning(lambda msg: _log.warning("MuJoCo: %s", msg))
#: |qpos| [m, rad] or |qvel| [m/s, rad/s] beyond this is a blow-up (the engine's bound)
MAX_ABS_STATE = 1e3


class StrutLimit(SimulationError):
    """The strut travelled beyond a stroke limit of the hard-point file (bump stop / rebound)."""


@dataclass
class Trajectory:
    """One twin's response, sample by sample (n samples, t = k dt).

    outputs [SI]: zs, zs_dot, theta, theta_dot, zs_ddot, theta_ddot, zu (q's vertical displacement), d = zs - zu,
    v = d_dot, tyre_force (change of the vertical tyre load from static, + compression), tyre_load (total load,
    = tyre_force without gravity), strut_length_change (+ extension; macpherson only), closure_error (gap of
    the loop's ball joint q, arm side - knuckle side [m], macpherson only). ``qpos`` (n, nq), ``qvel`` (n, nv):
    the full state.
    """

    name: str
    t: np.ndarray
    outputs: dict[str, np.ndarray]
    qpos: np.ndarray
    qvel: np.ndarray


def _initial_state(twin: Twin, zr0: float) -> np.ndarray:
    data = mujoco.MjData(twin.model)
    data.act[0] = zr0
    out = np.empty(mujoco.mj_stateSize(twin.model, STATE_SPEC))
    mujoco.mj_getState(twin.model, data, out, STATE_SPEC)
    return out


def simulate(twins: Sequence[Twin], zr: np.ndarray, dt: float, threads: int = 1) -> list[Trajectory]:
    """Run every twin on post displacement ``zr`` [m]: (n,) for all, or (N, n) one row per twin; dt [s] must be
    each twin's time step. Returns one ``Trajectory`` per twin; raises ``BlowUp`` / ``StrutLimit``."""
    twins = list(twins)
    if not twins:
        raise ParameterError("twins", twins, "at least one Twin")
    for tw in twins:
        if abs(tw.model.opt.timestep - dt) > 1e-15 * dt:
            raise ParameterError("dt", dt, f"the twins' time step {tw.model.opt.timestep} s")
    zr = np.atleast_2d(np.asarray(zr, dtype=float))
    if zr.shape[0] not in (1, len(twins)) or zr.shape[1] < 2 or not np.all(np.isfinite(zr)):
        raise ParameterError("zr", zr.shape, f"finite post displacements (n >= 2,) or ({len(twins)}, n)")
    zr = np.broadcast_to(zr, (len(twins), zr.shape[1]))
    n = zr.shape[1]
    nu = max(tw.model.nu for tw in twins)
    ctrl = np.zeros((len(twins), n, nu))  # every actuator's control is the post velocity of the interval
    ctrl[:, :-1, :] = (np.diff(zr, axis=1) / dt)[:, :, None]
    x0 = np.stack([_initial_state(tw, z0) for tw, z0 in zip(twins, zr[:, 0], strict=True)])
    out: list[Trajectory | None] = [None] * len(twins)
    groups: dict[tuple, list[int]] = {}
    for i, tw in enumerate(twins):  # one rollout call per data layout (rollout's requirement)
        groups.setdefault(_layout(tw.model), []).append(i)
    for idx in groups.values():
        datas = [mujoco.MjData(twins[idx[0]].model) for _ in range(max(1, min(int(threads), len(idx))))]
        models = [twins[i].model for i in idx]
        nu_g = models[0].nu
        # one thread pool kept for every call (a batch of designs calls this once per chunk)
        with profiler_clock_off():
            state, sens = rollout.rollout(models if len(models) > 1 else models[0], datas, x0[idx],
                                          np.ascontiguousarray(ctrl[idx][:, :, :nu_g]), persistent_pool=True)
        for j, i in enumerate(idx):
            out[i] = _trajectory(twins[i], x0[i], state[j], sens[j], dt)
    return out


def _layout(m: mujoco.MjModel) -> tuple:
    """What must be equal for models to share one rollout call (sizes of mjData)."""
    return (m.nq, m.nv, m.na, m.nu, m.nbody, m.njnt, m.ntendon, m.neq, m.nsensordata, m.nsite, m.nwrap)


def _trajectory(tw: Twin, x0: np.ndarray, state: np.ndarray, sens: np.ndarray, dt: float) -> Trajectory:
    m = tw.model
    n = state.shape[0]
    states = np.concatenate([x0[None], state[:-1]])  # sample k = state before step k
    t = np.arange(n) * dt
    _check_blow_up(tw, states, t, dt)
    qpos = states[:, 1:1 + m.nq]
    qvel = states[:, 1 + m.nq:1 + m.nq + m.nv]
    zs, th = qpos[:, tw.qpos_index("zs")], qpos[:, tw.qpos_index("theta")]
    zs_dot, th_dot = qvel[:, tw.dof_index("zs")], qvel[:, tw.dof_index("theta")]
    zu = read_component(tw, sens, "zq") - tw.zq0
    load = read_component(tw, sens, "tyre_force")
    out = {"zs": zs, "zs_dot": zs_dot, "theta": th, "theta_dot": th_dot,
           "zs_ddot": read_component(tw, sens, "acc_zs") + float(m.opt.gravity[2]),
           "theta_ddot": read_component(tw, sens, "theta_ddot"),
           "zu": zu, "d": zs - zu, "v": zs_dot - read_component(tw, sens, "zq_dot"),
           "tyre_force": load - tw.tyre_static, "tyre_load": load}
    if tw.strut_joint is not None:
        out["strut_length_change"] = qpos[:, tw.qpos_index(tw.strut_joint)]
        _check_strut(tw, out["strut_length_change"], t)
    if tw.closure:
        gap = sens[:, tw.sensor("gap_arm")] - sens[:, tw.sensor("gap_knuckle")]
        out["closure_error"] = np.sqrt(np.sum(gap * gap, axis=1))
    return Trajectory(name=tw.name, t=t, outputs=out, qpos=qpos.copy(), qvel=qvel.copy())


def _check_blow_up(tw: Twin, states: np.ndarray, t: np.ndarray, dt: float) -> None:
    """Raise ``BlowUp`` at the first sample whose state is non-finite, runaway or reset by MuJoCo."""
    m = tw.model
    x = states[:, 1:1 + m.nq + m.nv]
    with np.errstate(invalid="ignore"):
        bad = ~np.all(np.isfinite(x), axis=1) | np.any(np.abs(x) > MAX_ABS_STATE, axis=1)
        bad |= np.abs(states[:, 0] - t) > 0.5 * dt  # MuJoCo resets time to 0 when it gives up on a step
    if np.any(bad):
        k = int(np.argmax(bad))
        last = x[max(k - 1, 0)]
        raise BlowUp(f"multibody: {tw.name}", float(t[k]), k, np.where(np.isfinite(last), last, 0.0))


def _check_strut(tw: Twin, travel: np.ndarray, t: np.ndarray) -> None:
    """Raise ``StrutLimit`` naming the limit when the strut travel leaves (-compression, +extension)."""
    if tw.strut_limits is None:
        return
    comp, ext = tw.strut_limits
    over = (travel < -comp) | (travel > ext)
    if np.any(over):
        k = int(np.argmax(over))
        which, lim = ("compression (bump stop)", comp) if travel[k] < 0 else ("extension (rebound)", ext)
        key = "strut_compression" if travel[k] < 0 else "strut_extension"
        raise StrutLimit(f"{tw.name}: the strut bottoms out at t={t[k]:.4f} s: strut length change "
                         f"{travel[k] * 1e3:+.1f} mm beyond its {which} limit {lim * 1e3:.1f} mm "
                         f"(multibody.limits.{key} of the vehicle file)")
