"""The full vehicle on the 4-poster (7 DOF, 14 states), written once and compiled (numba ``njit(cache=True)``).

The equations are those of rig_sim/model/full_vehicle.py's module doc: front geometry corners with the
generalised forces of :func:`rig_sim.model.corner_eqs.geometry_forces`, rear linear corners, the arm equations
eliminated so that one evaluation solves a symmetric 3x3 body system (Cramer's rule, here and nowhere else).
``FullVehicle``, the live ``Simulator``, ``run_test`` and ``run_batch`` all evaluate it through these
functions; tests/oracle_models.py holds the plain transcription (generic ``numpy.linalg.solve``) they are
proven against.

Parameters: one float64 vector per parameter set (``vehicle_vector``): the front corner's vector
(rig_sim/model/corner_eqs.py layout, at offset 0) followed by the named entries ``V_*`` (rear corner, body
inertia, the constraint, the kind, lever arms of each corner, the CG lever and the sensor table). Per-corner
intermediates are named entries ``VW_*`` of a work vector (stride ``VW_STRIDE`` per corner).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from rig_sim.model.corner_eqs import (
    N_OUTPUTS,
    N_PARAMS,
    R_C,
    R_MU,
    W_CB,
    W_Q2,
    W_SB,
    Y_CAMBER,
    Y_CASTER,
    Y_D,
    Y_DLEN,
    Y_DLEN_RATE,
    Y_KINGPIN,
    Y_THETA,
    Y_THETA_DDOT,
    Y_THETA_DOT,
    Y_TYRE,
    Y_V,
    Y_ZS,
    Y_ZS_DDOT,
    Y_ZU,
    Y_ZU_DDOT,
    geometry_forces,
    geometry_outputs,
    param_row,
)

# ---------------------------------------------------------------------------------- parameter vector
V_MUR = N_PARAMS  # rear unsprung mass [kg]
V_KR = N_PARAMS + 1  # rear wheel rate [N/m]
V_CR = N_PARAMS + 2  # rear wheel damping [N s/m]
V_KTR = N_PARAMS + 3  # rear tyre rate [N/m]
V_M0 = N_PARAMS + 4  # body (sprung) mass [kg]
V_M1 = N_PARAMS + 5  # pitch inertia about the sprung CG [kg m^2]
V_M2 = N_PARAMS + 6  # roll inertia [kg m^2]
V_LOCKED = N_PARAMS + 7  # 1: pitch and roll locked (constraints "heave", "quarter")
V_KIND = N_PARAMS + 8  # 4 entries: 1 geometry corner, 0 linear corner (FL, FR, RL, RR)
V_LX = N_PARAMS + 12  # 4 entries: corner body point x - x_s [m]
V_LY = N_PARAMS + 16  # 4 entries: corner body point y - y_s [m]
V_LXG = N_PARAMS + 20  # vehicle CG x - x_s [m] (heave is reported there)
V_LYG = N_PARAMS + 21
V_TMINR = N_PARAMS + 22  # rear tyre force change lower bound [N]: -static load (unilateral), -inf (linear)
V_NSENS = N_PARAMS + 23  # number of sensors
V_SENS = N_PARAMS + 24  # sensor table, SENS_STRIDE entries per sensor
SENS_KIND, SENS_CORNER, SENS_LX, SENS_LY = 0, 1, 2, 3
SENS_STRIDE = 4
SENSOR_BODY, SENSOR_UNSPRUNG, SENSOR_DISPLACEMENT = 0, 1, 2

# ---------------------------------------------------------------------------------- work vector
VW_ZC = 0  # body vertical displacement above the corner [m]
VW_ZCD = 1  # its rate [m/s]
VW_GEO = 2  # geometry corner: corner_eqs W_* block starts here
VW_ZUDD = 2  # linear corner: wheel acceleration [m/s^2]
VW_DZ = 3  # linear corner: zu - zc [m]
VW_DZD = 4  # its rate [m/s]
VW_FTYRE = 5  # linear corner: tyre force change [N]
VW_STRIDE = 8
VW_PITCH = 4 * VW_STRIDE  # pitch, roll as used (0 when locked)
VW_ROLL = 4 * VW_STRIDE + 1
N_VWORK = 4 * VW_STRIDE + 2

# ---------------------------------------------------------------------------------- outputs
BODY_OUTPUTS = ("heave", "pitch", "roll", "heave_ddot", "pitch_ddot", "roll_ddot", "heave_sprung_cg",
                "heave_sprung_cg_ddot")
VY_CORNER = len(BODY_OUTPUTS)  # corner c's outputs at VY_CORNER + N_OUTPUTS c (corner_eqs.OUTPUTS order)
VY_SENSOR = VY_CORNER + 4 * N_OUTPUTS  # then the sensors in vehicle.sensors order


def n_vehicle_outputs(n_sensors: int) -> int:
    """Length of the output vector of a vehicle with ``n_sensors`` sensors."""
    return VY_SENSOR + n_sensors


def n_vehicle_params(n_sensors: int) -> int:
    """Length of the parameter vector of a vehicle with ``n_sensors`` sensors."""
    return V_SENS + SENS_STRIDE * n_sensors


@njit(cache=True, error_model="numpy", inline="always")
def _body_accelerations(locked: bool, s00: float, s01: float, s02: float, s11: float, s12: float, s22: float,
                        g0: float, g1: float, g2: float) -> tuple:
    """(heave [m/s^2], pitch, roll [rad/s^2] accelerations) of the symmetric 3x3 body system S a = g (Cramer's
    rule); locked: heave only, a0 = g0 / s00."""
    if locked:
        return g0 / s00, 0.0, 0.0
    c00 = s11 * s22 - s12 * s12
    c01 = s02 * s12 - s01 * s22
    c02 = s01 * s12 - s02 * s11
    det = s00 * c00 + s01 * c01 + s02 * c02
    c11 = s00 * s22 - s02 * s02
    c12 = s01 * s02 - s00 * s12
    c22 = s00 * s11 - s01 * s01
    return ((c00 * g0 + c01 * g1 + c02 * g2) / det, (c01 * g0 + c11 * g1 + c12 * g2) / det,
            (c02 * g0 + c12 * g1 + c22 * g2) / det)


@njit(cache=True, error_model="numpy", inline="always")
def vehicle_eval(d: np.ndarray, x: np.ndarray, u: np.ndarray, xd: np.ndarray, w: np.ndarray) -> None:
    """xdot (14,) of the vehicle into ``xd`` for state x (14,) and post displacements u (4,) [m]; intermediates
    into ``w`` (N_VWORK,). Locked: pitch and roll states are read as 0 and their derivatives are 0."""
    z, p, r = x[0], x[1], x[2]
    zd, pd, rd = x[7], x[8], x[9]
    locked = d[V_LOCKED] != 0.0
    if locked:
        p = 0.0
        r = 0.0
        pd = 0.0
        rd = 0.0
    mu, C = d[R_MU], d[R_C]
    mur, kr, cr, ktr = d[V_MUR], d[V_KR], d[V_CR], d[V_KTR]
    s00, s11, s22 = d[V_M0], d[V_M1], d[V_M2]
    s01 = 0.0
    s02 = 0.0
    s12 = 0.0
    g0 = 0.0
    g1 = 0.0
    g2 = 0.0
    for i in range(4):
        lx, ly = d[V_LX + i], d[V_LY + i]
        qi, qid = x[3 + i], x[10 + i]
        o = i * VW_STRIDE
        zc = z + lx * p + ly * r
        zcd = zd + lx * pd + ly * rd
        w[o + VW_ZC] = zc
        w[o + VW_ZCD] = zcd
        if d[V_KIND + i] != 0.0:  # geometry corner: G = Q1 - cos(beta) Q2 / C, mass term mu sin^2(beta) J J^T
            q1 = geometry_forces(d, zc, qi, qid, u[i], w, o + VW_GEO)
            cb, sb = w[o + VW_GEO + W_CB], w[o + VW_GEO + W_SB]
            G = q1 - cb * w[o + VW_GEO + W_Q2] / C
            m = mu * sb * sb
            s00 += m
            s01 += m * lx
            s02 += m * ly
            s11 += m * lx * lx
            s12 += m * lx * ly
            s22 += m * ly * ly
        else:  # linear corner: G = k_r (zu - zc) + c_r (zu' - zc')
            dz = qi - zc
            dzd = qid - zcd
            G = kr * dz + cr * dzd
            # tyre force change ktr (zr - zu), bounded below as corner_eqs.geometry_forces_cs bounds the front's
            # (-inf for a linear tyre: then the same operations as -G - ktr (zu - zr), bit for bit)
            ftr = max(ktr * (u[i] - qi), d[V_TMINR])
            w[o + VW_ZUDD] = (-G + ftr) / mur
            w[o + VW_DZ] = dz
            w[o + VW_DZD] = dzd
            w[o + VW_FTYRE] = ftr
        g0 += G
        g1 += G * lx
        g2 += G * ly
    a0, a1, a2 = _body_accelerations(locked, s00, s01, s02, s11, s12, s22, g0, g1, g2)
    xd[0] = zd
    xd[1] = pd
    xd[2] = rd
    for i in range(4):
        xd[3 + i] = x[10 + i]
    xd[7] = a0
    xd[8] = a1
    xd[9] = a2
    for i in range(4):
        o = i * VW_STRIDE
        if d[V_KIND + i] != 0.0:  # theta'' = (Q2 - mu C cos(beta) zc'') / (mu C^2)
            acc = a0 + d[V_LX + i] * a1 + d[V_LY + i] * a2
            xd[10 + i] = (w[o + VW_GEO + W_Q2] - mu * C * w[o + VW_GEO + W_CB] * acc) / (mu * C * C)
        else:
            xd[10 + i] = w[o + VW_ZUDD]
    w[VW_PITCH] = p
    w[VW_ROLL] = r


@njit(cache=True, error_model="numpy", inline="always")
def vehicle_outputs(d: np.ndarray, x: np.ndarray, xd: np.ndarray, w: np.ndarray, y: np.ndarray, angles: bool) -> None:
    """Outputs of the vehicle into y (``n_vehicle_outputs``) from ``vehicle_eval``'s xd and w: BODY_OUTPUTS, the
    four corners' corner_eqs.OUTPUTS (rear: theta/camber/caster/kingpin 0, strut_length_change = d, rate = v),
    then the sensors (body accelerations at their positions, a corner's zu_ddot, or a corner's d)."""
    z = x[0]
    p, r = w[VW_PITCH], w[VW_ROLL]
    a0, a1, a2 = xd[7], xd[8], xd[9]
    lxg, lyg = d[V_LXG], d[V_LYG]
    y[0] = z + lxg * p + lyg * r
    y[1] = p
    y[2] = r
    y[3] = a0 + lxg * a1 + lyg * a2
    y[4] = a1
    y[5] = a2
    y[6] = z
    y[7] = a0
    for i in range(4):
        o = i * VW_STRIDE
        yo = VY_CORNER + i * N_OUTPUTS
        zc = w[o + VW_ZC]
        acc = a0 + d[V_LX + i] * a1 + d[V_LY + i] * a2
        if d[V_KIND + i] != 0.0:
            geometry_outputs(d, zc, x[3 + i], x[10 + i], xd[10 + i], acc, w, o + VW_GEO, y, yo, angles)
        else:
            dz, dzd = w[o + VW_DZ], w[o + VW_DZD]
            y[yo + Y_ZS] = zc
            y[yo + Y_THETA] = 0.0
            y[yo + Y_THETA_DOT] = 0.0
            y[yo + Y_THETA_DDOT] = 0.0
            y[yo + Y_ZU] = x[3 + i]
            y[yo + Y_DLEN] = -dz
            y[yo + Y_DLEN_RATE] = -dzd
            y[yo + Y_D] = -dz
            y[yo + Y_V] = -dzd
            y[yo + Y_CAMBER] = 0.0
            y[yo + Y_CASTER] = 0.0
            y[yo + Y_KINGPIN] = 0.0
            y[yo + Y_ZS_DDOT] = acc
            y[yo + Y_ZU_DDOT] = w[o + VW_ZUDD]
            y[yo + Y_TYRE] = w[o + VW_FTYRE]
    ns = int(d[V_NSENS])
    for j in range(ns):
        s = V_SENS + SENS_STRIDE * j
        kind = int(d[s + SENS_KIND])
        yo = VY_CORNER + int(d[s + SENS_CORNER]) * N_OUTPUTS
        if kind == SENSOR_DISPLACEMENT:
            y[VY_SENSOR + j] = y[yo + Y_D]
        elif kind == SENSOR_UNSPRUNG:
            y[VY_SENSOR + j] = y[yo + Y_ZU_DDOT]
        else:
            y[VY_SENSOR + j] = a0 + d[s + SENS_LX] * a1 + d[s + SENS_LY] * a2


@njit(cache=True, error_model="numpy")
def vehicle_eval_many(D: np.ndarray, X: np.ndarray, U: np.ndarray, angles: bool) -> tuple:
    """Per column k: parameters D[k or 0], state X[:, k] (14, n), posts U[:, k] (4, n) -> (xdot (14, n),
    outputs (n_outputs, n)); each column exactly the one-sample evaluation."""
    n = X.shape[1]
    ny = VY_SENSOR + int(D[0, V_NSENS])
    XD = np.empty((14, n))
    Y = np.empty((ny, n))
    x = np.empty(14)
    xd = np.empty(14)
    u = np.empty(4)
    w = np.empty(N_VWORK)
    y = np.empty(ny)
    for k in range(n):
        d = param_row(D, k)
        for i in range(14):
            x[i] = X[i, k]
        for i in range(4):
            u[i] = U[i, k]
        vehicle_eval(d, x, u, xd, w)
        vehicle_outputs(d, x, xd, w, y, angles)
        for i in range(14):
            XD[i, k] = xd[i]
        for i in range(ny):
            Y[i, k] = y[i]
    return XD, Y



from rig_sim.model import corner_eqs as _corner_eqs  # noqa: E402
from rig_sim.model.jitcache import drop_if_stale  # noqa: E402

drop_if_stale(globals(), __name__, [_corner_eqs.__file__])
