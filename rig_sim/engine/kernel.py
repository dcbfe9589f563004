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
ranges on several threads at once. :func:`corner_sets` is the corner's batch loop: the same RK4 operations as
``simulate`` for ``LANES`` parameter sets side by side (structure of arrays), so that LLVM evaluates everything
but the libm sin/cos of the corner equations for all lanes in SIMD registers -- IEEE operations lane by lane in
the same order, hence bit for bit ``simulate``'s result (tests/unit/test_engine_determinism.py: batch == run_test).

RK4 has one definition, ``integrator.rk4_step`` (plain numpy, for any Python model: the test oracle and
``apps.validate``'s quarter car); :func:`_rk4` is its compiled transcription, in place on scratch arrays because
compiled code cannot call a Python model and must not allocate per stage. :func:`corner_group` writes the same
stages out once more because its state is (4, LANES) columns, not one vector: calling :func:`_rk4` per lane
would give up the SIMD evaluation across lanes that is the point of that loop.

Parameters and work values stay positional index maps (``d[R_CS]``, ``w[o + VW_GEO + W_Q2]``), measured: the
corner's parameters read by name through a record of floats (a namedtuple built from the vector or from a lane of
the structure-of-arrays table) compile to the same 8-lane loop and run the corner as fast, but the full vehicle
ran 7-13 % slower (the record's loads are held across the arm angle's libm calls), and the equations are shared
by both models (bench/bench_kernel_ab.py against the commit that tried it; docs/performance.md). A record is
immutable, so the work vectors, written in place at a per-corner offset, could not be one anyway.

The scratch arrays of :func:`corner_group` live in its stack frame (:func:`_stack`, numba's codegen API):
heap arrays (``np.empty``) instead make the corner batch ~1.7x slower, because LLVM can then no longer keep
them in registers (bench/bench_kernel_scratch.py; figures in docs/performance.md).
"""

from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic, overload
from numba.np.arrayobj import make_array, populate_array

from rig_sim.model.corner_eqs import (
    N_OUTPUTS,
    N_PARAMS,
    N_WORK,
    arm_cos_sin,
    corner_eval,
    corner_eval_cs,
    corner_outputs,
    geometry_angle_outputs,
)
from rig_sim.model.vehicle_eqs import N_VWORK, V_NSENS, VY_SENSOR, vehicle_eval, vehicle_outputs

#: model tags: their numba *types* differ (int8, int16), so every loop below is compiled once per model with
#: that model's equations inlined -- no run-time branch on the model in the inner loop.
MODEL_CORNER = np.int8(0)
MODEL_VEHICLE = np.int16(1)
_N_WORK = max(N_WORK, N_VWORK)
#: parameter sets integrated side by side by :func:`corner_sets` (8 float64 = one AVX-512 register; 4 and 16
#: were slower, docs/performance.md)
LANES = 8


def _stack_array(shape: tuple):
    """codegen of a float64 C array of a constant shape in the calling function's stack frame."""
    arrty = types.Array(types.float64, len(shape), "C")

    def codegen(context, builder, sig, args):
        item = context.get_value_type(types.float64)
        size = context.get_abi_sizeof(item)
        const = lambda v: context.get_constant(types.intp, v)  # noqa: E731
        strides = [size * int(np.prod(shape[i + 1:])) for i in range(len(shape))]
        ary = make_array(arrty)(context, builder)
        populate_array(ary, data=cgutils.alloca_once(builder, item, size=int(np.prod(shape))),
                       shape=[const(v) for v in shape], strides=[const(v) for v in strides], itemsize=const(size),
                       meminfo=None)
        return ary._getvalue()

    return arrty, codegen


@intrinsic(prefer_literal=True)
def _stack(typingctx, rows, cols):
    """A float64 C array (rows, cols) in the stack frame of the calling compiled function (rows, cols literal
    ints): scratch without allocation or reference count, which LLVM knows aliases no other array (so it keeps
    it in registers and vectorises loops over it). Never return it or keep it beyond the caller's frame."""
    if not (isinstance(rows, types.IntegerLiteral) and isinstance(cols, types.IntegerLiteral)):
        return None
    arrty, codegen = _stack_array((rows.literal_value, cols.literal_value))
    return arrty(rows, cols), codegen


@intrinsic(prefer_literal=True)
def _stack3(typingctx, pages, rows, cols):
    """:func:`_stack` of shape (pages, rows, cols)."""
    if not all(isinstance(v, types.IntegerLiteral) for v in (pages, rows, cols)):
        return None
    arrty, codegen = _stack_array((pages.literal_value, rows.literal_value, cols.literal_value))
    return arrty(pages, rows, cols), codegen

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
        if has_up:  # integrator.advance: u linear across the sample, substeps equal RK4 steps (h = dt / 1 = dt)
            h = dt / substeps
            for j in range(substeps):
                if j:
                    c = j / substeps
                    for i in range(4):
                        ua[i] = up[i] + c * (u[i] - up[i])
                else:
                    for i in range(4):
                        ua[i] = up[i]
                if j or not have_k1:  # (at j = 0, k1 = f(x, up) is the previous sample's evaluation)
                    _eval(model, d, x, ua, k1, w)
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
        has_up = s < 0  # False, typed a plain bool (a literal False compiles simulate again, ~1.4 s cold)
        k = simulate(model, D[s], x, up, has_up, U, dt, substeps, bound, sel, angles, Y[s],
                     S[s] if store_state else S[0], store_state)
        fault_k[s] = k
        if k >= 0:
            for i in range(ns):
                fault_x[s, i] = x[i]
            _clear_from(Y, S, store_state, s, k)


@njit(cache=True, error_model="numpy", inline="always")
def _clear_from(Y: np.ndarray, S: np.ndarray, store_state: bool, s: int, k: int) -> None:
    """The stopped set s's outputs (and states) from its fault sample k on: 0, never garbage."""
    for j in range(Y.shape[1]):
        for kk in range(k, Y.shape[2]):
            Y[s, j, kk] = 0.0
    if store_state:
        for i in range(S.shape[1]):
            for kk in range(k, S.shape[2]):
                S[s, i, kk] = 0.0


@njit(cache=True, error_model="numpy", nogil=True)
def corner_group(D: np.ndarray, U: np.ndarray, dt: float, bound: float, sel: np.ndarray, angles: bool,
                 Y: np.ndarray, S: np.ndarray, store_state: bool, s0: int, s1: int, fault_k: np.ndarray,
                 fault_x: np.ndarray) -> None:
    """The corner from rest through the samples of U (post FL = U[0]) for sets s0 <= s < s1 (at most ``LANES``),
    one RK4 step per sample: ``simulate`` with substeps 1, lane by lane (arrays (rows, LANES), lane g = set
    s0 + g). Each of the four evaluations of a sample (RK4 stages 2-4 of the step into the sample, then the
    sample's own, which is also stage 1 of the next step and gives the outputs): the stage states of all lanes,
    libm's cos/sin per lane (:func:`arm_cos_sin`), then the rest of the corner equations for all lanes
    (:func:`corner_eval_cs`, SIMD). Unused lanes run a copy of the last set and are never stored. Fault handling,
    Y, S, fault_k, fault_x as :func:`simulate_sets`."""
    n = U.shape[1]
    m = s1 - s0
    nsel = sel.shape[0]
    DT = _stack(N_PARAMS, LANES)
    X = _stack(4, LANES)
    XS = _stack(4, LANES)  # the state an evaluation sees
    K = _stack3(4, 4, LANES)  # k1..k4 of RK4
    W = _stack(N_WORK, LANES)
    YV = _stack(N_OUTPUTS, LANES)
    CS = _stack(2, LANES)  # cos, sin of beta
    LIVE = _stack(1, LANES)  # 1.0: the lane is a set still running
    u = _stack(1, 4)[0]
    up = _stack(1, 4)[0]
    um = _stack(1, 4)[0]
    _load_lanes(D, s0, s1, DT, X, LIVE)
    for i in range(4):
        up[i] = 0.0
    for g in range(m):
        fault_k[s0 + g] = -1
    live = m
    h2 = 0.5 * dt
    c6 = dt / 6.0
    for k in range(n):
        for i in range(4):
            u[i] = U[i, k]
            um[i] = 0.5 * (up[i] + u[i])
        for st in range(0 if k else 3, 4):  # _rk4's operations: stages at up, um, um, u; st 3 = the sample
            if st < 3:
                hh = h2 if st < 2 else dt
                for g in range(LANES):
                    for i in range(4):
                        XS[i, g] = X[i, g] + hh * K[st, i, g]
                us = um if st < 2 else u
                kn = st + 1
            else:
                if k:
                    for g in range(LANES):
                        for i in range(4):
                            X[i, g] = X[i, g] + c6 * (K[0, i, g] + 2.0 * K[1, i, g] + 2.0 * K[2, i, g] + K[3, i, g])
                    live -= _stop_blown_lanes(X, LIVE, bound, m, s0, k, fault_k, fault_x)
                for g in range(LANES):
                    for i in range(4):
                        XS[i, g] = X[i, g]
                us = u
                kn = 0
            Kn = K[kn]
            for g in range(LANES):
                CS[0, g], CS[1, g] = arm_cos_sin(DT[:, g], XS[2, g])
            for g in range(LANES):
                corner_eval_cs(DT[:, g], XS[:, g], us, Kn[:, g], W[:, g], CS[0, g], CS[1, g])
        if live == 0:
            break
        K1 = K[0]
        for g in range(LANES):
            corner_outputs(DT[:, g], X[:, g], K1[:, g], W[:, g], YV[:, g], False)
        if angles:
            for g in range(LANES):
                geometry_angle_outputs(DT[:, g], W[:, g], 0, YV[:, g], 0)
        for g in range(m):
            if LIVE[0, g] != 0.0:
                for j in range(nsel):
                    Y[s0 + g, j, k] = YV[sel[j], g]
                if store_state:
                    for i in range(4):
                        S[s0 + g, i, k] = X[i, g]
        for i in range(4):
            up[i] = u[i]
    for g in range(m):
        if fault_k[s0 + g] >= 0:
            _clear_from(Y, S, store_state, s0 + g, fault_k[s0 + g])


@njit(cache=True, error_model="numpy", inline="always")
def _load_lanes(D: np.ndarray, s0: int, s1: int, DT: np.ndarray, X: np.ndarray, LIVE: np.ndarray) -> None:
    """Lane g of DT = parameters of set s0 + g (unused lanes: a copy of the last set, not live), states at rest."""
    m = s1 - s0
    for g in range(LANES):
        s = s0 + g if g < m else s1 - 1
        for i in range(N_PARAMS):
            DT[i, g] = D[s, i]
        for i in range(4):
            X[i, g] = 0.0
        LIVE[0, g] = 1.0 if g < m else 0.0


@njit(cache=True, error_model="numpy", inline="always")
def _stop_blown_lanes(X: np.ndarray, LIVE: np.ndarray, bound: float, m: int, s0: int, k: int, fault_k: np.ndarray,
                      fault_x: np.ndarray) -> int:
    """After the step into sample k: every running lane g < m whose state is non-finite or beyond ``bound`` stops
    (fault_k, fault_x of set s0 + g; its lane runs on from rest, unstored); returns how many stopped. One scan
    over all lanes first (SIMD), the per-lane search only when something blew up."""
    ok = True
    for g in range(LANES):
        for i in range(4):
            if LIVE[0, g] != 0.0 and not (abs(X[i, g]) <= bound):  # also catches NaN
                ok = False
    stopped = 0
    if not ok:
        for g in range(m):
            bad = False
            for i in range(4):
                if LIVE[0, g] != 0.0 and not (abs(X[i, g]) <= bound):
                    bad = True
            if bad:
                fault_k[s0 + g] = k
                for i in range(4):
                    fault_x[s0 + g, i] = X[i, g]
                    X[i, g] = 0.0
                LIVE[0, g] = 0.0
                stopped += 1
    return stopped


@njit(cache=True, error_model="numpy", nogil=True)
def corner_sets(D: np.ndarray, U: np.ndarray, dt: float, bound: float, sel: np.ndarray, angles: bool, Y: np.ndarray,
                S: np.ndarray, store_state: bool, i0: int, i1: int, fault_k: np.ndarray, fault_x: np.ndarray) -> None:
    """:func:`simulate_sets` of the corner with substeps 1 (``run_batch``'s setting), ``LANES`` sets at a time
    (:func:`corner_group`); the same results bit for bit, whatever the sets' grouping."""
    for s0 in range(i0, i1, LANES):
        corner_group(D, U, dt, bound, sel, angles, Y, S, store_state, s0, min(s0 + LANES, i1), fault_k, fault_x)


from rig_sim.model import corner_eqs as _corner_eqs  # noqa: E402
from rig_sim.model import vehicle_eqs as _vehicle_eqs  # noqa: E402
from rig_sim.model.jitcache import drop_if_stale  # noqa: E402

drop_if_stale(globals(), __name__, [_corner_eqs.__file__, _vehicle_eqs.__file__])
