"""The paper's modified-geometry Macpherson corner (Shojaeefard et al. 2017, Section 3, Eqs 4-28, Appendix).

Two degrees of freedom: zs, the vertical displacement of the body (the arm pivot o and the strut top w move
with it), and theta, the control-arm rotation from static equilibrium. State x = [zs, zs_dot, theta, theta_dot]
(Eq. 18), input zr, the post (road) displacement under the tyre. All displacements are measured from static
equilibrium, so x = 0, zr = 0 is an equilibrium for every parameter set (gravity is balanced by the static
spring preload; see docs/model.md for this and every sign decision).

Energies (Eqs 6, 10, 12, 15 and the Appendix, re-derived), beta = theta - theta0, arm pointing down by theta0:

    T = 1/2 (ms + mu) zs_dot^2 + 1/2 mu C^2 theta_dot^2 + mu C cos(beta) zs_dot theta_dot
    V = 1/2 ks (l(theta) - l0)^2 + 1/2 kt (zs + C (sin(beta) + sin(theta0)) - zr)^2
    D = 1/2 cs (l'(theta) theta_dot)^2
    l(theta) = sqrt(a - b cos(phi - theta)), a = A^2 + B^2, b = 2 A B, phi = alpha + theta0   (Eqs 7-8)
    l'(theta) = -b sin(phi - theta) / (2 l)                                                   (Eq. 11)

Lagrange (Eq. 5) gives M(theta) [zs_ddot, theta_ddot] = [Q1, Q2] with
M = [[ms + mu, mu C cos(beta)], [mu C cos(beta), mu C^2]] and

    Q1 = mu C sin(beta) theta_dot^2 - kt Z
    Q2 = -ks (l - l0) l' - cs l'^2 theta_dot - kt C cos(beta) Z,     Z = zq - zr (tyre deflection)

so (Eqs 17, 20-22): zs_ddot = (C Q1 - cos(beta) Q2) / D1, theta_ddot = ((ms + mu) Q2 - mu C cos(beta) Q1) / D2,
D1 = C (ms + mu sin^2 beta), D2 = mu C^2 (ms + mu sin^2 beta).
"""

from __future__ import annotations

import math

import numpy as np

from rig_sim.errors import ParameterError
from rig_sim.model.kinematics import MacphersonKinematics, elementwise
from rig_sim.model.params import CornerParams, KinematicsParams


class MacphersonCorner:
    """One front corner, the paper's modified geometry model; scalar or batch (params fields of shape (N,)).

    Batch use: pass a ``CornerParams`` whose fields are arrays of shape (N,) (``CornerParams.stack``), and
    states of shape (4, N); every method then returns arrays over the last axis.
    """

    n_states = 4
    state_names = ("zs", "zs_dot", "theta", "theta_dot")

    def __init__(self, params: CornerParams, kinematics: KinematicsParams | None = None) -> None:
        params.validate()
        self.params = params
        self.batch_size = params.batch_size
        self._scalar = not self.batch_size
        f = (lambda v: np.asarray(v, dtype=float)) if self.batch_size else float
        self.ms, self.mu, self.ks, self.cs, self.kt = (f(params.ms), f(params.mu), f(params.ks), f(params.cs),
                                                       f(params.kt))
        self.A, self.B, self.C = f(params.A), f(params.B), f(params.C)
        self.alpha, self.theta0 = f(params.alpha), f(params.theta0)
        self.a = self.A**2 + self.B**2
        self.b = 2.0 * self.A * self.B
        self.phi = self.alpha + self.theta0
        self.l0 = np.sqrt(self.a - self.b * np.cos(self.phi))
        self.sin0 = np.sin(self.theta0)
        self.cos0 = np.cos(self.theta0)
        # l'(0): strut length change per unit arm rotation at equilibrium [m/rad] (negative: bump shortens)
        self.dl0 = -self.b * np.sin(self.phi) / (2.0 * self.l0)
        if not self.batch_size:
            self.l0, self.sin0 = float(self.l0), float(self.sin0)
            self.cos0, self.dl0 = float(self.cos0), float(self.dl0)
        self.kinematics = MacphersonKinematics(params, kinematics)

    # ------------------------------------------------------------------ geometry helpers
    @property
    def motion_ratio(self) -> float | np.ndarray:
        """Static strut-to-wheel motion ratio |dl/dzu| = |l'(0)| / (C cos(theta0)) [-]."""
        return abs(self.dl0) / (self.C * self.cos0)

    @property
    def wheel_rate(self) -> float | np.ndarray:
        """Static suspension rate referred to the wheel (ball joint q) vertical travel: ks MR^2 [N/m]."""
        return self.ks * self.motion_ratio**2

    @property
    def wheel_damping(self) -> float | np.ndarray:
        """Static damping referred to the wheel vertical travel: cs MR^2 [N s/m]."""
        return self.cs * self.motion_ratio**2

    def strut_length(self, theta: float | np.ndarray) -> tuple:
        """(l, dl/dtheta) of the strut w-p [m, m/rad] at arm angle theta [rad] (Eqs 7, 11)."""
        arg = self.phi - theta
        lth = np.sqrt(self.a - self.b * np.cos(arg))
        return lth, -self.b * np.sin(arg) / (2.0 * lth)

    def key_points(self, x: np.ndarray) -> dict[str, np.ndarray | float]:
        """Eq. 4: displacements [m] of the key points w, p, q from their static positions (y outboard, z up)."""
        zs, th = x[0], x[2]
        beta = th - self.theta0
        cb, sb = np.cos(beta), np.sin(beta)
        return {
            "yw": 0.0 * zs, "zw": zs,
            "yp": self.B * (cb - self.cos0), "zp": zs + self.B * (sb + self.sin0),
            "yq": self.C * (cb - self.cos0), "zq": zs + self.C * (sb + self.sin0),
        }

    # ------------------------------------------------------------------ dynamics
    def _check_x(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape[0] != 4:
            raise ParameterError("x", x.shape, "a state of shape (4,) or (4, N)")
        if self.batch_size and x.ndim == 2 and x.shape[1] != self.batch_size:
            raise ParameterError("x", x.shape, f"shape (4, {self.batch_size}) for this batch")
        return x

    def _acc(self, zs, th, thd, zr, cos, sin, sqrt) -> tuple:
        """Eqs 20-22 as implemented (docs/model.md): (zs_ddot, theta_ddot, Z, l - l0, l', cos beta, sin beta).

        Written once; ``cos``/``sin``/``sqrt`` select the arithmetic: ``math`` for the scalar hot path,
        ``elementwise(math.*)`` for a time series (every sample then equals the one-sample result bit for bit),
        numpy for batches of parameter sets.
        """
        beta = th - self.theta0
        cb, sb = cos(beta), sin(beta)
        arg = self.phi - th
        lth = sqrt(self.a - self.b * cos(arg))
        dl = -self.b * sin(arg) / (2.0 * lth)
        C, mu = self.C, self.mu
        Z = zs + C * (sb + self.sin0) - zr
        q1 = mu * C * sb * thd * thd - self.kt * Z
        q2 = -self.ks * (lth - self.l0) * dl - self.cs * dl * dl * thd - self.kt * C * cb * Z
        den = self.ms + mu * sb * sb
        zsdd = (C * q1 - cb * q2) / (C * den)
        thdd = ((self.ms + mu) * q2 - mu * C * cb * q1) / (mu * C * C * den)
        return zsdd, thdd, Z, lth - self.l0, dl, cb, sb

    def _scalar_acc(self, zs: float, zsd: float, th: float, thd: float, zr: float) -> tuple:
        """Fast scalar path (plain floats): see ``_acc``."""
        return self._acc(zs, th, thd, zr, math.cos, math.sin, math.sqrt)

    def _series_acc(self, x: np.ndarray, zr) -> tuple:
        """``_acc`` over a time series x (4, n) of one parameter set, zr scalar or (n,), transcendentals element
        by element so that every sample equals the one-sample result bit for bit."""
        return self._acc(x[0], x[2], x[3], zr, lambda v: elementwise(math.cos, v),
                         lambda v: elementwise(math.sin, v), np.sqrt)

    def xdot_list(self, xs: list, zr: float) -> list:
        """``derivatives`` on plain floats (scalar params): xs a list of 4 floats -> list of 4 (hot path of the
        Simulator's RK4; the same operations as ``derivatives``, bit for bit)."""
        zs, zsd, th, thd = xs
        zsdd, thdd, *_ = self._scalar_acc(zs, zsd, th, thd, zr)
        return [zsd, zsdd, thd, thdd]

    def xdot_stage(self, x: list, k: list, h: float, zr: float) -> list:
        """``xdot_list(x + h k, zr)`` (an RK4 stage), the stage state built inline."""
        zsd, thd = x[1] + h * k[1], x[3] + h * k[3]
        zsdd, thdd, *_ = self._scalar_acc(x[0] + h * k[0], zsd, x[2] + h * k[2], thd, zr)
        return [zsd, zsdd, thd, thdd]

    def _vector_acc(self, x: np.ndarray, zr) -> tuple:
        """``_acc`` with numpy over (4, N) batches of parameter sets."""
        return self._acc(x[0], x[2], x[3], zr, np.cos, np.sin, np.sqrt)

    def derivatives(self, x: np.ndarray, zr: float | np.ndarray = 0.0) -> np.ndarray:
        """xdot = f(x, zr) (Eq. 19) for x of shape (4,) or (4, N); zr [m] scalar or (N,)."""
        if self._scalar and isinstance(zr, (float, int)) and getattr(x, "ndim", 1) == 1:
            zs, zsd, th, thd = x.tolist() if isinstance(x, np.ndarray) else (float(v) for v in x)
            zsdd, thdd, *_ = self._scalar_acc(zs, zsd, th, thd, zr)
            return np.array((zsd, zsdd, thd, thdd))
        x = self._check_x(x)
        zsdd, thdd, *_ = self._vector_acc(x, zr)
        return np.stack(np.broadcast_arrays(x[1], zsdd, x[3], thdd))

    def outputs(self, x: np.ndarray, zr: float | np.ndarray = 0.0) -> dict[str, float | np.ndarray]:
        """Physical outputs (SI, SuspensionState signs): see the module doc and docs/model.md.

        x (4,) (floats out), (4, N) with batch params (N sets), or (4, n) with scalar params (a time series:
        evaluated with the one-sample formulas element by element, bit for bit equal to n one-sample calls).

        Keys: zs, theta, theta_dot, theta_ddot [rad/s^2], zu (ball joint q vertical displacement) [m],
        strut_length_change [m, + extension], strut_length_rate [m/s], d = zs - zu [m], v = d_dot [m/s],
        camber, caster, kingpin [rad], zs_ddot, zu_ddot [m/s^2], tyre_force (change of the vertical tyre load
        from static, + more compression) [N].
        """
        if self._scalar and isinstance(zr, (float, int)) and getattr(x, "ndim", 1) == 1:
            zs, zsd, th, thd = x.tolist() if isinstance(x, np.ndarray) else (float(v) for v in x)
            zsdd, thdd, Z, dlen, dl, cb, sb = self._scalar_acc(zs, zsd, th, thd, zr)
        elif self._scalar and np.ndim(x) == 2:  # time series (4, n): the scalar formulas element by element
            x = self._check_x(x)
            zs, zsd, th, thd = x[0], x[1], x[2], x[3]
            zsdd, thdd, Z, dlen, dl, cb, sb = self._series_acc(x, np.asarray(zr, dtype=float))
        else:
            x = self._check_x(x)
            zs, zsd, th, thd = x[0], x[1], x[2], x[3]
            zsdd, thdd, Z, dlen, dl, cb, sb = self._vector_acc(x, zr)
        C = self.C
        rel = C * (sb + self.sin0)  # zu - zs
        if self._scalar and np.ndim(x) == 2:
            camber, caster, kingpin = self.kinematics._angles_cs(cb, sb)
        else:
            camber, caster, kingpin = self.kinematics.angles(th)
        return {
            "zs": zs, "theta": th, "theta_dot": thd, "theta_ddot": thdd,
            "zu": zs + rel,
            "strut_length_change": dlen, "strut_length_rate": dl * thd,
            "d": -rel, "v": -C * cb * thd,
            "camber": camber, "caster": caster, "kingpin": kingpin,
            "zs_ddot": zsdd, "zu_ddot": zsdd + C * (cb * thdd - sb * thd * thd),
            "tyre_force": -self.kt * Z,
        }

    def energy(self, x: np.ndarray, zr: float | np.ndarray = 0.0) -> float | np.ndarray:
        """Mechanical energy T + V [J] (Appendix T and V) about static equilibrium."""
        x = np.asarray(x, dtype=float)
        zs, zsd, th, thd = x[0], x[1], x[2], x[3]
        beta = th - self.theta0
        lth, _ = self.strut_length(th)
        T = 0.5 * (self.ms + self.mu) * zsd**2 + 0.5 * self.mu * self.C**2 * thd**2 \
            + self.mu * self.C * np.cos(beta) * zsd * thd
        Z = zs + self.C * (np.sin(beta) + self.sin0) - zr
        return T + 0.5 * self.ks * (lth - self.l0) ** 2 + 0.5 * self.kt * Z**2

    # ------------------------------------------------------------------ linear model
    def mck(self) -> tuple:
        """Linearised second-order model about x = 0 in q = [zs, theta]: (M, Cd, K, F), M q'' + Cd q' + K q = F zr.

        Scalar params: 2x2 arrays and F of shape (2,); batch: shapes (N, 2, 2) and (N, 2).
        """
        ms, mu, C, c0 = self.ms, self.mu, self.C, self.cos0
        kth = self.ks * self.dl0**2
        z = 0.0 * ms
        M = np.array([[ms + mu, mu * C * c0], [mu * C * c0, mu * C**2 + z]])
        Cd = np.array([[z, z], [z, self.cs * self.dl0**2 + z]])
        K = np.array([[self.kt + z, self.kt * C * c0], [self.kt * C * c0, kth + self.kt * (C * c0) ** 2]])
        F = np.array([self.kt + z, self.kt * C * c0])
        if self.batch_size:
            return (np.moveaxis(M, -1, 0), np.moveaxis(Cd, -1, 0), np.moveaxis(K, -1, 0), np.moveaxis(F, -1, 0))
        return M, Cd, K, F

    def linearise(self) -> tuple[np.ndarray, np.ndarray]:
        """Analytic (A, B) of xdot = A x + B zr about x = 0, zr = 0 (Eqs 27-28, re-derived).

        With den = ms + mu sin^2(theta0), c0 = cos(theta0), s0 = sin(theta0), L = l'(0) = -b sin(phi)/(2 l0):
        df1/dx1 = -kt s0^2/den, df1/dx3 = c0 (ks L^2 - kt C^2 s0^2)/(C den), df1/dx4 = c0 cs L^2/(C den),
        df2/dx1 = -ms kt c0/(mu C den), df2/dx3 = -((ms + mu) ks L^2 + ms kt C^2 c0^2)/(mu C^2 den),
        df2/dx4 = -(ms + mu) cs L^2/(mu C^2 den), B = [0, kt s0^2/den, 0, ms kt c0/(mu C den)].
        Returns A (4, 4), B (4,) (batch: (N, 4, 4), (N, 4)).
        """
        ms, mu, C, c0, s0, L = self.ms, self.mu, self.C, self.cos0, self.sin0, self.dl0
        den = ms + mu * s0**2
        one, zero = 1.0 + 0.0 * ms, 0.0 * ms
        A = np.array([
            [zero, one, zero, zero],
            [-self.kt * s0**2 / den, zero, c0 * (self.ks * L**2 - self.kt * C**2 * s0**2) / (C * den),
             c0 * self.cs * L**2 / (C * den)],
            [zero, zero, zero, one],
            [-ms * self.kt * c0 / (mu * C * den), zero,
             -((ms + mu) * self.ks * L**2 + ms * self.kt * C**2 * c0**2) / (mu * C**2 * den),
             -(ms + mu) * self.cs * L**2 / (mu * C**2 * den)],
        ])
        B = np.array([zero, self.kt * s0**2 / den, zero, ms * self.kt * c0 / (mu * C * den)])
        if self.batch_size:
            return np.moveaxis(A, -1, 0), np.moveaxis(B, -1, 0)
        return A, B

    def output_matrix(self, names: tuple[str, ...] = ("zs", "theta", "zs_ddot", "zu", "d")) -> tuple:
        """Linear output rows (Cy, Dy) about x = 0 for selected outputs, y = Cy x + Dy zr (scalar params only)."""
        if self.batch_size:
            raise ParameterError("params", "batch", "scalar CornerParams for output_matrix")
        A, B = self.linearise()
        Cc = self.C * self.cos0
        rows = {
            "zs": (np.array([1.0, 0, 0, 0]), 0.0),
            "theta": (np.array([0, 0, 1.0, 0]), 0.0),
            "zu": (np.array([1.0, 0, Cc, 0]), 0.0),
            "d": (np.array([0, 0, -Cc, 0]), 0.0),
            "v": (np.array([0, 0, 0, -Cc]), 0.0),
            "strut_length_change": (np.array([0, 0, self.dl0, 0]), 0.0),
            "zs_ddot": (A[1], B[1]),
            "theta_ddot": (A[3], B[3]),
            "zu_ddot": (A[1] + Cc * A[3], B[1] + Cc * B[3]),
            "tyre_force": (-self.kt * np.array([1.0, 0, Cc, 0]), self.kt),
        }
        try:
            Cy = np.array([rows[n][0] for n in names])
            Dy = np.array([rows[n][1] for n in names])
        except KeyError as exc:
            raise ParameterError("names", exc.args[0], f"one of {sorted(rows)}") from exc
        return Cy, Dy
