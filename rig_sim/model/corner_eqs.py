"""The paper's modified-geometry Macpherson corner, written once and compiled (numba ``njit(cache=True)``).

Every consumer of the corner's equations calls these functions: the scalar ``MacphersonCorner`` methods, the
live ``Simulator`` (per block), ``run_test`` and ``run_batch`` (rig_sim/engine/kernel.py), and the front
corners of the full vehicle (rig_sim/model/vehicle_eqs.py). The plain-Python transcription of the same
equations is tests/oracle_models.py; tests/test_model_oracle.py proves both agree to 1e-12.

Parameters travel as one float64 vector ``d`` per parameter set, laid out by the named indices ``P_*`` below:
the raw ``CornerParams`` and ``KinematicsParams`` fields (``R_*``, SI units) followed by the constants derived
from them once by :func:`corner_derive` (static strut length, trig of theta0, strut top position, ...).
Intermediates of one evaluation are named entries ``W_*`` of a work vector, never positional tuples.

No fastmath: IEEE operations in source order (no reassociation, no FMA contraction), libm transcendentals, so
the result of a parameter set never depends on what else is computed with it (batch size, threads, blocks).
Equations: see rig_sim/model/corner.py's module doc and docs/model.md.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# ---------------------------------------------------------------------------------- raw parameters (SI units)
R_MS = 0  # sprung mass of the corner [kg]
R_MU = 1  # unsprung mass [kg]
R_KS = 2  # strut spring rate [N/m]
R_CS = 3  # strut damping [N s/m]
R_KT = 4  # tyre rate [N/m]
R_A = 5  # pivot o to strut top w [m]
R_B = 6  # pivot o to strut/arm point p [m]
R_C = 7  # pivot o to ball joint q (arm length) [m]
R_ALPHA = 8  # angle of o-w above the horizontal [rad]
R_THETA0 = 9  # static arm angle below the horizontal [rad]
R_TOP_MOUNT_X = 10  # strut top mount rearward of q [m] (caster)
R_STATIC_CAMBER = 11  # [rad]
R_TYRE_MIN = 12  # lower bound of the tyre force change [N]: -static load (unilateral tyre), -inf (linear)
N_RAW = 13
#: CornerParams field -> raw index (the KinematicsParams fields follow; then CornerParams.tyre_min_force)
RAW_FIELDS = ("ms", "mu", "ks", "cs", "kt", "A", "B", "C", "alpha", "theta0", "top_mount_x", "static_camber",
              "tyre_min_force")

# ---------------------------------------------------------------------------------- derived constants
P_A2 = 13  # a = A^2 + B^2 [m^2] (Eq. 7)
P_B2 = 14  # b = 2 A B [m^2]
P_PHI = 15  # phi = alpha + theta0 [rad] (Eq. 8)
P_L0 = 16  # static strut length l(0) [m]
P_SIN0 = 17  # sin(theta0)
P_COS0 = 18  # cos(theta0)
P_DL0 = 19  # l'(0) [m/rad]
P_WY = 20  # strut top w, outboard of o [m]
P_WZ = 21  # strut top w, above o [m]
P_SIGMA0 = 22  # static front-view strut inclination [rad]
P_COSA = 23  # cos(alpha)
P_SINA = 24  # sin(alpha)
N_PARAMS = 25

# ---------------------------------------------------------------------------------- intermediates of one evaluation
W_Z = 0  # tyre deflection zq - zr [m] (+ compression is negative: Z < 0 pushes up)
W_DLEN = 1  # strut length change l - l0 [m]
W_DL = 2  # l'(theta) [m/rad]
W_CB = 3  # cos(beta), beta = theta - theta0
W_SB = 4  # sin(beta)
W_Q2 = 5  # generalised force Q2 on theta [N m]
N_WORK = 6

# ---------------------------------------------------------------------------------- outputs (MacphersonCorner.outputs)
OUTPUTS = ("zs", "theta", "theta_dot", "theta_ddot", "zu", "strut_length_change", "strut_length_rate", "d", "v",
           "camber", "caster", "kingpin", "zs_ddot", "zu_ddot", "tyre_force")
Y_ZS, Y_THETA, Y_THETA_DOT, Y_THETA_DDOT, Y_ZU, Y_DLEN, Y_DLEN_RATE, Y_D, Y_V = range(9)
Y_CAMBER, Y_CASTER, Y_KINGPIN, Y_ZS_DDOT, Y_ZU_DDOT, Y_TYRE = range(9, 15)
N_OUTPUTS = 15
#: outputs that need the kinematic angles (three atan2; skipped when none of them is stored)
ANGLE_OUTPUTS = ("camber", "caster", "kingpin")


def kernel_array(a: object, shape: tuple) -> np.ndarray:
    """``a`` broadcast to ``shape`` as the compiled functions take every array: float64, C-contiguous, writable.

    One array type per argument, so each entry point compiles one signature (numba types a read-only array,
    e.g. a ``np.broadcast_to`` view, apart from a writable one). No copy when ``a`` already is such an array."""
    arr = np.asarray(a, dtype=float)
    if arr.shape == shape and arr.flags.c_contiguous and arr.flags.writeable:
        return arr
    return np.array(np.broadcast_to(arr, shape), dtype=float, order="C")


@njit(cache=True, error_model="numpy")
def corner_derive(raw: np.ndarray, d: np.ndarray) -> None:
    """Fill ``d`` (N_PARAMS,) from ``raw`` (N_RAW,): the raw fields, then the derived constants ``P_*``."""
    for i in range(N_RAW):
        d[i] = raw[i]
    A, B = raw[R_A], raw[R_B]
    alpha, th0 = raw[R_ALPHA], raw[R_THETA0]
    d[P_A2] = A * A + B * B
    d[P_B2] = 2.0 * A * B
    d[P_PHI] = alpha + th0
    d[P_COSA] = math.cos(alpha)
    d[P_SINA] = math.sin(alpha)
    d[P_SIN0] = math.sin(th0)
    d[P_COS0] = math.cos(th0)
    # the static strut length and lever exactly as strut() gives them at theta = 0, so that x = 0 is an
    # equilibrium to the last bit
    cb0, sb0 = arm_cos_sin(d, 0.0)
    l0, dl0 = strut(d, cb0, sb0)
    d[P_L0] = l0
    d[P_DL0] = dl0
    wy = A * d[P_COSA]
    wz = A * d[P_SINA]
    d[P_WY] = wy
    d[P_WZ] = wz
    d[P_SIGMA0] = math.atan2(B * math.cos(th0) - wy, wz + B * math.sin(th0))


@njit(cache=True, error_model="numpy")
def corner_derive_many(raw: np.ndarray) -> np.ndarray:
    """``corner_derive`` for every row of ``raw`` (N, N_RAW) -> (N, N_PARAMS)."""
    out = np.empty((raw.shape[0], N_PARAMS))
    for i in range(raw.shape[0]):
        corner_derive(raw[i], out[i])
    return out


@njit(cache=True, error_model="numpy", inline="always")
def strut(d: np.ndarray, cb: float, sb: float) -> tuple:
    """(l, l') of the strut w-p [m, m/rad] from cos/sin(beta) (Eqs 7, 11): l = sqrt(a - b cos(phi - theta)),
    l' = -b sin(phi - theta) / (2 l), with phi - theta = alpha - beta, so its cosine and sine come from those of
    alpha (constants) and beta (already needed): two libm calls per evaluation, not four."""
    ca, sa = d[P_COSA], d[P_SINA]
    cos_arg = ca * cb + sa * sb  # cos(alpha - beta)
    sin_arg = sa * cb - ca * sb  # sin(alpha - beta)
    b = d[P_B2]
    lth = math.sqrt(d[P_A2] - b * cos_arg)
    return lth, -b * sin_arg / (2.0 * lth)


@njit(cache=True, error_model="numpy", inline="always")
def geometry_forces(d: np.ndarray, zs: float, th: float, thd: float, zr: float, w: np.ndarray, o: int) -> float:
    """Generalised forces of one geometry corner (Eqs 5-16): returns Q1 [N]; fills w[o + W_*] (Q2 in W_Q2).

    zs: body vertical displacement at the strut top [m]; th, thd: arm angle [rad] and rate [rad/s]; zr: post
    displacement [m]. Q1 = mu C sin(beta) thd^2 + F, Q2 = -ks (l - l0) l' - cs l'^2 thd + C cos(beta) F with the
    tyre force change F = max(-kt Z, R_TYRE_MIN) (-kt Z for a linear tyre).
    """
    cb, sb = arm_cos_sin(d, th)
    return geometry_forces_cs(d, zs, thd, zr, cb, sb, w, o)


@njit(cache=True, error_model="numpy", inline="always")
def arm_cos_sin(d: np.ndarray, th: float) -> tuple:
    """(cos(beta), sin(beta)), beta = th - theta0, of arm angle th [rad]: the only libm calls of an evaluation.

    Split from :func:`geometry_forces_cs` so that the batch kernel can call libm once per parameter set and
    evaluate everything else for several sets at once (SIMD lanes); the same operations either way."""
    beta = th - d[R_THETA0]
    return math.cos(beta), math.sin(beta)


@njit(cache=True, error_model="numpy", inline="always")
def geometry_forces_cs(d: np.ndarray, zs: float, thd: float, zr: float, cb: float, sb: float, w: np.ndarray,
                       o: int) -> float:
    """:func:`geometry_forces` given cb, sb = :func:`arm_cos_sin` of the arm angle (no libm call)."""
    mu, ks, cs, kt, C = d[R_MU], d[R_KS], d[R_CS], d[R_KT], d[R_C]
    lth, dl = strut(d, cb, sb)
    Z = zs + C * (sb + d[P_SIN0]) - zr
    # the tyre force change F = -kt Z, bounded below by R_TYRE_MIN (a unilateral tyre off its pad carries
    # nothing; -inf for a linear tyre, where max() returns -kt Z itself)
    tyre_f = max(-(kt * Z), d[R_TYRE_MIN])
    q1 = mu * C * sb * thd * thd + tyre_f
    w[o + W_Q2] = -ks * (lth - d[P_L0]) * dl - cs * dl * dl * thd + C * cb * tyre_f
    w[o + W_Z] = Z
    w[o + W_DLEN] = lth - d[P_L0]
    w[o + W_DL] = dl
    w[o + W_CB] = cb
    w[o + W_SB] = sb
    return q1


@njit(cache=True, error_model="numpy", inline="always")
def corner_eval(d: np.ndarray, x: np.ndarray, u: np.ndarray, xd: np.ndarray, w: np.ndarray) -> None:
    """xdot (Eq. 19) of the stand-alone corner into ``xd`` (4,): x = [zs, zs_dot, theta, theta_dot], u[0] = zr
    (post FL) [m]; intermediates into ``w``. zs_ddot = (C Q1 - cb Q2) / (C den), theta_ddot = ((ms + mu) Q2 -
    mu C cb Q1) / (mu C^2 den), den = ms + mu sin^2(beta) (Eqs 20-22)."""
    cb, sb = arm_cos_sin(d, x[2])
    corner_eval_cs(d, x, u, xd, w, cb, sb)


@njit(cache=True, error_model="numpy", inline="always")
def corner_eval_cs(d: np.ndarray, x: np.ndarray, u: np.ndarray, xd: np.ndarray, w: np.ndarray, cb: float,
                   sb: float) -> None:
    """:func:`corner_eval` given cb, sb = :func:`arm_cos_sin` (d, x[2]) (no libm call)."""
    ms, mu, C = d[R_MS], d[R_MU], d[R_C]
    q1 = geometry_forces_cs(d, x[0], x[3], u[0], cb, sb, w, 0)
    q2 = w[W_Q2]
    den = ms + mu * sb * sb
    xd[0] = x[1]
    xd[1] = (C * q1 - cb * q2) / (C * den)
    xd[2] = x[3]
    xd[3] = ((ms + mu) * q2 - mu * C * cb * q1) / (mu * C * C * den)


@njit(cache=True, error_model="numpy", inline="always")
def geometry_angles(d: np.ndarray, cb: float, sb: float) -> tuple:
    """(camber, caster, kingpin) [rad] from cos/sin(beta) (rig_sim/model/kinematics.py's doc): kingpin =
    atan2(q_y - w_y, w_z - q_z), caster = atan2(w_x, w_z - q_z), camber = static_camber - (sigma - sigma0)."""
    C, B = d[R_C], d[R_B]
    wy, wz = d[P_WY], d[P_WZ]
    dz = wz - C * sb
    kingpin = math.atan2(C * cb - wy, dz)
    caster = math.atan2(d[R_TOP_MOUNT_X], dz)
    sigma = math.atan2(B * cb - wy, wz - B * sb)
    camber = d[R_STATIC_CAMBER] - (sigma - d[P_SIGMA0])
    return camber, caster, kingpin


@njit(cache=True, error_model="numpy", inline="always")
def geometry_angle_outputs(d: np.ndarray, w: np.ndarray, wo: int, y: np.ndarray, o: int) -> None:
    """camber, caster, kingpin (three atan2) into y[o + Y_CAMBER/CASTER/KINGPIN] from the intermediates w[wo + W_*]
    of ``geometry_forces``."""
    camber, caster, kingpin = geometry_angles(d, w[wo + W_CB], w[wo + W_SB])
    y[o + Y_CAMBER] = camber
    y[o + Y_CASTER] = caster
    y[o + Y_KINGPIN] = kingpin


@njit(cache=True, error_model="numpy", inline="always")
def geometry_outputs(d: np.ndarray, zs: float, th: float, thd: float, thdd: float, zsdd: float, w: np.ndarray,
                     wo: int, y: np.ndarray, o: int, angles: bool) -> None:
    """The 15 corner outputs (``OUTPUTS``) of a geometry corner into y[o:o + 15] (SuspensionState signs), from
    the intermediates w[wo + W_*] of ``geometry_forces``; zs [m] and zsdd [m/s^2] of the body at the strut top."""
    C = d[R_C]
    cb, sb = w[wo + W_CB], w[wo + W_SB]
    rel = C * (sb + d[P_SIN0])  # zu - zs
    y[o + Y_ZS] = zs
    y[o + Y_THETA] = th
    y[o + Y_THETA_DOT] = thd
    y[o + Y_THETA_DDOT] = thdd
    y[o + Y_ZU] = zs + rel
    y[o + Y_DLEN] = w[wo + W_DLEN]
    y[o + Y_DLEN_RATE] = w[wo + W_DL] * thd
    y[o + Y_D] = -rel
    y[o + Y_V] = -C * cb * thd
    if angles:
        geometry_angle_outputs(d, w, wo, y, o)
    else:
        y[o + Y_CAMBER] = 0.0
        y[o + Y_CASTER] = 0.0
        y[o + Y_KINGPIN] = 0.0
    y[o + Y_ZS_DDOT] = zsdd
    y[o + Y_ZU_DDOT] = zsdd + C * (cb * thdd - sb * thd * thd)
    y[o + Y_TYRE] = max(-d[R_KT] * w[wo + W_Z], d[R_TYRE_MIN])


@njit(cache=True, error_model="numpy", inline="always")
def corner_outputs(d: np.ndarray, x: np.ndarray, xd: np.ndarray, w: np.ndarray, y: np.ndarray, angles: bool) -> None:
    """Outputs (``OUTPUTS``) of the stand-alone corner into y (15,), from ``corner_eval``'s xd and w."""
    geometry_outputs(d, x[0], x[2], x[3], xd[3], xd[1], w, 0, y, 0, angles)


# ---------------------------------------------------------------------------------- vectorised wrappers
@njit(cache=True, error_model="numpy", inline="always")
def param_row(D: np.ndarray, k: int) -> np.ndarray:
    """The parameters of column k of a vectorised call: D[k] of rows (N, P), or D[0] of a single row (1, P)."""
    return D[k] if D.shape[0] > 1 else D[0]


@njit(cache=True, error_model="numpy")
def corner_eval_many(D: np.ndarray, X: np.ndarray, ZR: np.ndarray, angles: bool) -> tuple:
    """Per column k: parameters D[k or 0] (rows (N, N_PARAMS) or (1, N_PARAMS)), state X[:, k], post ZR[k]:
    -> (xdot (4, n), outputs (15, n)). Each column is exactly the one-sample evaluation."""
    n = X.shape[1]
    XD = np.empty((4, n))
    Y = np.empty((N_OUTPUTS, n))
    x = np.empty(4)
    xd = np.empty(4)
    u = np.zeros(4)
    w = np.empty(N_WORK)
    y = np.empty(N_OUTPUTS)
    for k in range(n):
        d = param_row(D, k)
        for i in range(4):
            x[i] = X[i, k]
        u[0] = ZR[k]
        corner_eval(d, x, u, xd, w)
        corner_outputs(d, x, xd, w, y, angles)
        for i in range(4):
            XD[i, k] = xd[i]
        for i in range(N_OUTPUTS):
            Y[i, k] = y[i]
    return XD, Y


@njit(cache=True, error_model="numpy")
def angles_many(D: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """(3, n) camber, caster, kingpin [rad] at arm angles theta (n,) with parameters D[k or 0]."""
    n = theta.shape[0]
    out = np.empty((3, n))
    for k in range(n):
        d = param_row(D, k)
        cb, sb = arm_cos_sin(d, theta[k])
        camber, caster, kingpin = geometry_angles(d, cb, sb)
        out[0, k] = camber
        out[1, k] = caster
        out[2, k] = kingpin
    return out


@njit(cache=True, error_model="numpy")
def strut_many(D: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """(2, n): strut length l [m] and l' [m/rad] at arm angles theta (n,) with parameters D[k or 0]."""
    n = theta.shape[0]
    out = np.empty((2, n))
    for k in range(n):
        d = param_row(D, k)
        cb, sb = arm_cos_sin(d, theta[k])
        lth, dl = strut(d, cb, sb)
        out[0, k] = lth
        out[1, k] = dl
    return out


@njit(cache=True, error_model="numpy")
def energy_many(D: np.ndarray, X: np.ndarray, ZR: np.ndarray) -> np.ndarray:
    """Mechanical energy T + V [J] about static equilibrium (Appendix T and V) per column of X (4, n), ZR (n,):
    T = 1/2 (ms + mu) zs'^2 + 1/2 mu C^2 theta'^2 + mu C cos(beta) zs' theta', V = 1/2 ks (l - l0)^2 + 1/2 kt Z^2."""
    n = X.shape[1]
    out = np.empty(n)
    w = np.empty(N_WORK)
    for k in range(n):
        d = param_row(D, k)
        zsd, thd = X[1, k], X[3, k]
        geometry_forces(d, X[0, k], X[2, k], thd, ZR[k], w, 0)
        ms, mu, C = d[R_MS], d[R_MU], d[R_C]
        T = 0.5 * (ms + mu) * zsd * zsd + 0.5 * mu * C * C * thd * thd + mu * C * w[W_CB] * zsd * thd
        out[k] = T + 0.5 * d[R_KS] * w[W_DLEN] * w[W_DLEN] + 0.5 * d[R_KT] * w[W_Z] * w[W_Z]
    return out
