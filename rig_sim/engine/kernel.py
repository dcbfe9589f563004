"""The compiled integration loop every run path uses: the live ``Simulator`` (per block), ``run_test`` (through
the Simulator) and ``run_batch`` (per parameter set). numba ``njit(cache=True, nogil=True)``, no fastmath.

One loop, :func:`simulate`, advances one parameter set of one model (``MODEL_CORNER`` or ``MODEL_VEHICLE``)
sample by sample with classical RK4 -- exactly ``rig_sim.engine.integrator.advance``'s operations in the same
order (the input linear between samples, stages at u0, (u0 + u1) / 2, (u0 + u1) / 2, u1; ``substeps`` RK4 steps
per sample) -- evaluates the model's outputs at every sample (the evaluation at sample k is also the first RK4
stage of step k -> k + 1, so it is computed once) and stores only the selected outputs. A parameter set's
result therefore depends only on its parameters and the input: not on how many sets run, in which order, on
how many threads, nor on how the samples are split into blocks.

:func:`simulate_sets` runs a contiguous range of parameter sets; it releases the GIL, so ``run_batch`` runs
ranges on several threads at once.
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.extending import overload

from rig_sim.model.corner_eqs import N_OUTPUTS, N_WORK, corner_eval, corner_outputs
from rig_sim.model.vehicle_eqs import N_VWORK, V_NSENS, VY_SENSOR, vehicle_eval, vehicle_outputs

#: model tags: their numba *types* differ (int8, int16), so every loop below is compiled once per model with
#: that model's equations inlined -- no run-time branch on the model in the inner loop.
MODEL_CORNER = np.int8(0)
MODEL_VEHICLE = np.int16(1)
_N_WORK = max(N_WORK, N_VWORK)


def _is_corner(model) -> bool:
    return isinstance(model, types.Integer) and model.bitwidth == 8


def model_tag(model: str):
    """The tag of a model name ("corner" or "full_vehicle")."""
    return MODEL_CORNER if model == "corner" else MODEL_VEHICLE


def n_states(model: str) -> int:
    """State length of a model name."""
    return 4 if model == "corner" else 14


def n_outputs(model: str, d: np.ndarray) -> int:
    """Length of the output vector of a model name with parameter vector d."""
    return N_OUTPUTS if model == "corner" else VY_SENSOR + int(d[V_NSENS])


def _eval(model, d, x, u, xd, w) -> None:
    """xdot of ``model`` (compiled only: the overload below picks the model's equations at compile time)."""
    raise NotImplementedError


def _outputs(model, d, x, xd, w, y, angles) -> None:
    """Outputs of ``model`` (compiled only, see ``_eval``)."""
    raise NotImplementedError


def _ns(model) -> int:
    """State length of ``model`` as a compile-time constant (the state loops unroll; compiled only)."""
    raise NotImplementedError


def _ny(model, d) -> int:
    """Output vector length of ``model`` (compiled only, see ``_eval``)."""
    raise NotImplementedError


@overload(_eval)
def _ov_eval(model, d, x, u, xd, w):
    if _is_corner(model):
        return lambda model, d, x, u, xd, w: corner_eval(d, x, u, xd, w)
    return lambda model, d, x, u, xd, w: vehicle_eval(d, x, u, xd, w)


@overload(_outputs)
def _ov_outputs(model, d, x, xd, w, y, angles):
    if _is_corner(model):
        return lambda model, d, x, xd, w, y, angles: corner_outputs(d, x, xd, w, y, angles)
    return lambda model, d, x, xd, w, y, angles: vehicle_outputs(d, x, xd, w, y, angles)


@overload(_ns)
def _ov_ns(model):
    if _is_corner(model):
        return lambda model: 4
    return lambda model: 14


@overload(_ny)
def _ov_ny(model, d):
    if _is_corner(model):
        return lambda model, d: N_OUTPUTS
    return lambda model, d: VY_SENSOR + int(d[V_NSENS])


@njit(cache=True, error_model="numpy", inline="always")
def _rk4(model: int, d: np.ndarray, x: np.ndarray, k1: np.ndarray, u0: np.ndarray, u1: np.ndarray, h: float,
         ns: int, um: np.ndarray, xs: np.ndarray, k2: np.ndarray, k3: np.ndarray, k4: np.ndarray,
         w: np.ndarray) -> None:
    """One RK4 step of size h [s] of x in place, k1 = f(x, u0) given (``integrator.rk4_step``)."""
    for i in range(4):
        um[i] = 0.5 * (u0[i] + u1[i])
    h2 = 0.5 * h
    for i in range(ns):
        xs[i] = x[i] + h2 * k1[i]
    _eval(model, d, xs, um, k2, w)
    for i in range(ns):
        xs[i] = x[i] + h2 * k2[i]
    _eval(model, d, xs, um, k3, w)
    for i in range(ns):
        xs[i] = x[i] + h * k3[i]
    _eval(model, d, xs, u1, k4, w)
    c = h / 6.0
    for i in range(ns):
        x[i] = x[i] + c * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, error_model="numpy", nogil=True)
def simulate(model: int, d: np.ndarray, x: np.ndarray, up: np.ndarray, has_up: bool, U: np.ndarray, dt: float,
             substeps: int, bound: float, sel: np.ndarray, angles: bool, Y: np.ndarray, S: np.ndarray,
             store_state: bool) -> int:
    """Advance one parameter set through the samples of U (4, n) [m] (posts FL, FR, RL, RR; the corner reads FL).

    x (n_states,): the state at the previous sample (``has_up``; ``up`` (4,) its input) or at sample 0 (not
    ``has_up``); both are updated in place to the last sample. Y (len(sel), n) receives outputs ``sel`` of
    every sample, S (n_states, n) the states if ``store_state``. ``angles``: compute camber/caster/kingpin.
    Returns -1, or the index k of the first sample whose state is non-finite or exceeds ``bound`` in
    magnitude (x then holds that state; nothing is stored for sample k).
    """
    ns = _ns(model)
    n = U.shape[1]
    ny = _ny(model, d)
    k1 = np.empty(ns)
    k2 = np.empty(ns)
    k3 = np.empty(ns)
    k4 = np.empty(ns)
    xs = np.empty(ns)
    u = np.empty(4)
    um = np.empty(4)
    ua = np.empty(4)
    ub = np.empty(4)
    w = np.empty(_N_WORK)
    y = np.empty(ny)
    nsel = sel.shape[0]
    have_k1 = False
    for k in range(n):
        for i in range(4):
            u[i] = U[i, k]
        if has_up:
            if not have_k1:
                _eval(model, d, x, up, k1, w)
            if substeps == 1:
                _rk4(model, d, x, k1, up, u, dt, ns, um, xs, k2, k3, k4, w)
            else:  # integrator.advance: u linear across the sample, substeps equal RK4 steps
                h = dt / substeps
                for j in range(substeps):
                    if j:
                        c = j / substeps
                        for i in range(4):
                            ua[i] = up[i] + c * (u[i] - up[i])
                        _eval(model, d, x, ua, k1, w)
                    else:
                        for i in range(4):
                            ua[i] = up[i]
                    if j + 1 < substeps:
                        c = (j + 1) / substeps
                        for i in range(4):
                            ub[i] = up[i] + c * (u[i] - up[i])
                    else:
                        for i in range(4):
                            ub[i] = u[i]
                    _rk4(model, d, x, k1, ua, ub, h, ns, um, xs, k2, k3, k4, w)
            for i in range(ns):
                if not (abs(x[i]) <= bound):  # also catches NaN
                    return k
        has_up = True
        _eval(model, d, x, u, k1, w)  # outputs at sample k = first stage of the next step
        have_k1 = True
        _outputs(model, d, x, k1, w, y, angles)
        for j in range(nsel):
            Y[j, k] = y[sel[j]]
        if store_state:
            for i in range(ns):
                S[i, k] = x[i]
        for i in range(4):
            up[i] = u[i]
    return -1


@njit(cache=True, error_model="numpy", nogil=True)
def simulate_sets(model: int, D: np.ndarray, U: np.ndarray, dt: float, substeps: int, bound: float,
                  sel: np.ndarray, angles: bool, Y: np.ndarray, S: np.ndarray, store_state: bool, i0: int, i1: int,
                  fault_k: np.ndarray, fault_x: np.ndarray) -> None:
    """``simulate`` from rest (x = 0) for parameter sets i0 <= s < i1 (rows of D): outputs into Y[s] (len(sel),
    n), states into S[s] (n_states, n) if ``store_state``; fault_k[s] = the blow-up sample or -1, fault_x[s] the
    state there."""
    ns = fault_x.shape[1]
    for s in range(i0, i1):
        x = np.zeros(ns)
        up = np.zeros(4)
        k = simulate(model, D[s], x, up, False, U, dt, substeps, bound, sel, angles, Y[s],
                     S[s] if store_state else S[0], store_state)
        fault_k[s] = k
        if k >= 0:
            for i in range(ns):
                fault_x[s, i] = x[i]
            for j in range(Y.shape[1]):  # the stopped set's samples from the fault on: 0, never garbage
                for kk in range(k, Y.shape[2]):
                    Y[s, j, kk] = 0.0


from rig_sim.model import corner_eqs as _corner_eqs  # noqa: E402
from rig_sim.model import vehicle_eqs as _vehicle_eqs  # noqa: E402
from rig_sim.model.jitcache import drop_if_stale  # noqa: E402

drop_if_stale(globals(), __name__, [_corner_eqs.__file__, _vehicle_eqs.__file__])
