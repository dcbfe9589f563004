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

These equations and the outputs are written once, compiled, in :mod:`rig_sim.model.corner_eqs`; this class
holds the parameters and evaluates them (scalar, time series or batches of parameter sets), and gives the
linear model. The plain transcription they are tested against is tests/oracle_models.py.
"""

from __future__ import annotations

import numpy as np

from rig_sim.errors import ParameterError, one_of
from rig_sim.model import corner_eqs as eq
from rig_sim.model.kinematics import MacphersonKinematics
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
        self.kinematics = MacphersonKinematics(params, kinematics)
        #: parameter vectors of the compiled equations (rig_sim.model.corner_eqs), one row per set: (N or 1, P);
        #: the one array every call hands them (writable, C-contiguous: one compiled signature)
        self.vectors = eq.kernel_array(self.kinematics.vectors, self.kinematics.vectors.shape)
        d = self.vectors.T
        pick = (lambda col: d[col].copy()) if self.batch_size else (lambda col: float(d[col][0]))
        self.a, self.b, self.phi = pick(eq.P_A2), pick(eq.P_B2), pick(eq.P_PHI)
        self.l0, self.sin0, self.cos0 = pick(eq.P_L0), pick(eq.P_SIN0), pick(eq.P_COS0)
        # l'(0): strut length change per unit arm rotation at equilibrium [m/rad] (negative: bump shortens)
        self.dl0 = pick(eq.P_DL0)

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
        """(l, dl/dtheta) of the strut w-p [m, m/rad] at arm angle theta [rad] (Eqs 7, 11; ``corner_eqs.strut``)."""
        one = np.ndim(theta) == 0 and not self.batch_size
        th = np.asarray(theta, dtype=float).reshape(-1)
        n = max(th.size, self.batch_size or 1)
        out = eq.strut_many(self._rows(n, "theta"), eq.kernel_array(th, (n,)))
        return (float(out[0, 0]), float(out[1, 0])) if one else (out[0], out[1])

    def _rows(self, n: int, field: str = "x") -> np.ndarray:
        """Parameter rows for n columns (the compiled functions read row k, or row 0 of a single row): one row
        for a single corner, else one per set (n == N)."""
        rows = self.vectors.shape[0]
        if rows > 1 and n != rows:
            raise ParameterError(field, f"{n} columns", f"{rows} columns, one per parameter set of this batch")
        return self.vectors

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

    def _evaluate(self, x, zr, angles: bool = True) -> tuple:
        """(xdot (4, n), outputs (15, n), one_sample) of the compiled equations (``corner_eqs.corner_eval``) for
        a state (4,), a time series (4, n) of this corner, or (4, N) with batch params (column i: set i)."""
        one = getattr(x, "ndim", 1) == 1 and np.ndim(zr) == 0 and not self.batch_size
        x = self._check_x(x)
        X = x.reshape(4, -1)
        n = max(X.shape[1], np.size(zr), self.batch_size or 1)
        X = eq.kernel_array(X, (4, n))
        ZR = eq.kernel_array(np.asarray(zr, dtype=float).reshape(-1), (n,))
        XD, Y = eq.corner_eval_many(self._rows(n), X, ZR, angles)
        return XD, Y, one

    def derivatives(self, x: np.ndarray, zr: float | np.ndarray = 0.0) -> np.ndarray:
        """xdot = f(x, zr) (Eq. 19) for x of shape (4,) or (4, N); zr [m] scalar or (N,)."""
        XD, _, one = self._evaluate(x, zr, angles=False)
        return XD[:, 0] if one else XD

    def outputs(self, x: np.ndarray, zr: float | np.ndarray = 0.0) -> dict[str, float | np.ndarray]:
        """Physical outputs (SI, SuspensionState signs): see the module doc and docs/model.md.

        x (4,) (floats out), (4, N) with batch params (N sets), or (4, n) with scalar params (a time series:
        every sample is the one-sample evaluation, bit for bit).

        Keys (``corner_eqs.OUTPUTS``): zs, theta, theta_dot, theta_ddot [rad/s^2], zu (ball joint q vertical
        displacement) [m], strut_length_change [m, + extension], strut_length_rate [m/s], d = zs - zu [m],
        v = d_dot [m/s], camber, caster, kingpin [rad], zs_ddot, zu_ddot [m/s^2], tyre_force (change of the
        vertical tyre load from static, + more compression) [N].
        """
        _, Y, one = self._evaluate(x, zr)
        if one:
            return {name: float(Y[i, 0]) for i, name in enumerate(eq.OUTPUTS)}
        return {name: Y[i] for i, name in enumerate(eq.OUTPUTS)}

    def energy(self, x: np.ndarray, zr: float | np.ndarray = 0.0) -> float | np.ndarray:
        """Mechanical energy T + V [J] (Appendix T and V) about static equilibrium (``corner_eqs.energy_many``)."""
        one = getattr(x, "ndim", np.ndim(x)) == 1 and np.ndim(zr) == 0 and not self.batch_size
        X = self._check_x(x).reshape(4, -1)
        n = max(X.shape[1], np.size(zr), self.batch_size or 1)
        X = eq.kernel_array(X, (4, n))
        ZR = eq.kernel_array(np.asarray(zr, dtype=float).reshape(-1), (n,))
        E = eq.energy_many(self._rows(n), X, ZR)
        return float(E[0]) if one else E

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
            raise ParameterError("names", exc.args[0], one_of(sorted(rows))) from exc
        return Cy, Dy
