"""Full vehicle on the 4-poster: body heave, pitch, roll and four corners (7 DOF, 14 states).

Front corners are the paper's modified-geometry Macpherson corners (:mod:`rig_sim.model.corner`); their
"zs" is the body's vertical displacement at the strut top. Rear corners are linear (twist-beam) corners
with a wheel rate acting between the body at ``rear_spring_x/y`` and the wheel.

Coordinates (SuspensionState signs), small body angles:

    q = [z, pitch, roll, theta_FL, theta_FR, zu_RL, zu_RR],  x = [q, q_dot]   (n_states = 14)

z: body (sprung-mass CG) heave [m, + up]; pitch [rad, + nose down]; roll [rad, + right side down];
theta_*: front control-arm angles [rad]; zu_*: rear wheel vertical displacements [m].
Vehicle frame: x rearward from the front wheel centres, y left. A body point at (x, y) moves vertically by
zc = z + (x - x_s) pitch + (y - y_s) roll, (x_s, y_s) the sprung-mass CG.

Lagrangian (each front corner as in corner.py with zs -> zc, rear corners linear):

    T = 1/2 Mb z'^2 + 1/2 Iyy pitch'^2 + 1/2 Ixx roll'^2
        + sum_front 1/2 mu [(zc' + C cos(beta) theta')^2 + (C sin(beta) theta')^2] + sum_rear 1/2 mu_r zu'^2
    V = sum_front [1/2 ks (l - l0)^2 + 1/2 kt (zc + C (sin beta + sin theta0) - zr)^2]
        + sum_rear [1/2 k_r (zu - zc)^2 + 1/2 kt_r (zu - zr)^2]
    D = sum_front 1/2 cs (l' theta')^2 + sum_rear 1/2 c_r (zu' - zc')^2

The arm equations are eliminated (Schur complement) so one evaluation solves only a 3x3 body system:
(diag(Mb, Iyy, Ixx) + sum_front mu sin^2(beta) J J^T) qb'' = sum J G, J = [1, x - x_s, y - y_s],
G_front = Q1 - cos(beta) Q2 / C, G_rear = k_r (zu - zc) + c_r (zu' - zc'), then
theta'' = (Q2 - mu C cos(beta) zc'') / (mu C^2) (Q1, Q2 as in corner.py).

Written once, compiled, in :mod:`rig_sim.model.vehicle_eqs` (every path -- this class, the live Simulator,
run_test, run_batch -- evaluates it there); tests/oracle_models.py holds the plain transcription (the 7x7 mass
matrix assembled and solved) it is tested against.
"""

from __future__ import annotations

import numpy as np

from rig_sim.errors import ParameterError, one_of
from rig_sim.model import corner_eqs as ceq
from rig_sim.model import vehicle_eqs as vq
from rig_sim.model.corner import MacphersonCorner
from rig_sim.model.params import CORNERS, VehicleParams

CONSTRAINTS = (None, "heave", "quarter")


def output_names(sensor_names: tuple[str, ...]) -> tuple[str, ...]:
    """Names of the compiled outputs in order: vehicle_eqs.BODY_OUTPUTS, "fl.zs" .. "rr.tyre_force" (corner_eqs
    .OUTPUTS per corner), then the sensor names."""
    corners = tuple(f"{c.lower()}.{o}" for c in CORNERS for o in ceq.OUTPUTS)
    return vq.BODY_OUTPUTS + corners + tuple(sensor_names)


def outputs_dict(Y: np.ndarray, kinds: tuple[str, ...], sensor_names: tuple[str, ...]) -> dict:
    """The ``FullVehicle.outputs`` dict of an output vector (n_outputs,) (floats) or (n_outputs, n) (arrays)."""
    one = Y.ndim == 1
    val = (lambda i: float(Y[i])) if one else (lambda i: Y[i])
    out: dict = {name: val(i) for i, name in enumerate(vq.BODY_OUTPUTS)}
    corners = {}
    for c, name in enumerate(CORNERS):
        o = vq.VY_CORNER + c * ceq.N_OUTPUTS
        d = {"geometry_model": kinds[c] == "geometry"}
        d.update({f: val(o + i) for i, f in enumerate(ceq.OUTPUTS)})
        corners[name] = d
    out["corners"] = corners
    out["sensors"] = {s: val(vq.VY_SENSOR + j) for j, s in enumerate(sensor_names)}
    tyre = [vq.VY_CORNER + c * ceq.N_OUTPUTS + ceq.Y_TYRE for c in range(4)]
    out["tyre_forces"] = np.array([Y[i] for i in tyre])
    return out


class FullVehicle:
    """Seven-DOF vehicle on four posts (FL, FR, RL, RR).

    ``constraint``: None (free body); ``"heave"`` (pitch and roll locked: their states are ignored and their
    derivatives are 0); ``"quarter"`` (the reduction check:
    pitch and roll locked, body mass 4 front.ms, all four corners geometry corners with the front parameters;
    with equal post inputs every corner then moves exactly as a single :class:`MacphersonCorner`).
    """

    n_dof = 7
    n_states = 14
    dof_names = ("z", "pitch", "roll", "theta_FL", "theta_FR", "zu_RL", "zu_RR")
    state_names = dof_names + tuple(n + "_dot" for n in dof_names)
    POS = slice(0, 7)
    VEL = slice(7, 14)
    BODY = slice(0, 3)
    BODY_VEL = slice(7, 10)
    CORNER_POS = slice(3, 7)
    CORNER_VEL = slice(10, 14)

    def __init__(self, vehicle: VehicleParams, constraint: str | None = None) -> None:
        vehicle.validate()
        if constraint not in CONSTRAINTS:
            raise ParameterError("constraint", constraint, one_of(CONSTRAINTS))
        self.vehicle = vehicle
        self.constraint = constraint
        self.locked = constraint is not None
        v = vehicle
        fr, rr = v.front, v.rear
        self.front_corner = MacphersonCorner(fr, v.kinematics)
        L = v.wheelbase
        if constraint == "quarter":
            self.body_mass = 4.0 * float(fr.ms)
            self.x_s, self.y_s = v.cg_x, v.cg_y
            kinds = ("geometry",) * 4
        else:
            self.body_mass = v.body_mass
            self.x_s = (v.mass * v.cg_x - 2 * rr.mu * L) / self.body_mass  # front wheel centres at x = 0
            self.y_s = v.mass * v.cg_y / self.body_mass
            kinds = ("geometry", "geometry", "linear", "linear")
        self.kinds = kinds
        pos = ((v.front_strut_x, v.front_strut_y), (v.front_strut_x, -v.front_strut_y),
               (v.rear_spring_x, v.rear_spring_y), (v.rear_spring_x, -v.rear_spring_y))
        self.corner_xy = pos
        self.lever = tuple((x - self.x_s, y - self.y_s) for x, y in pos)
        self.inertia = (self.body_mass, v.inertia_pitch, v.inertia_roll)
        self._lin = (rr.mu, rr.ks, rr.cs, rr.kt)
        self._cg_lever = (v.cg_x - self.x_s, v.cg_y - self.y_s)
        self._sensor_lever = {n: (s.x - self.x_s, s.y - self.y_s) for n, s in v.sensors.items()}
        self.sensor_names = tuple(v.sensors)
        #: output names of the compiled equations, in their order (vehicle_eqs: body, corners, sensors)
        self.output_names = output_names(self.sensor_names)
        #: the parameter vector of the compiled equations (rig_sim.model.vehicle_eqs), shape (1, P)
        self.vector = self._vector()[None, :]

    def _vector(self) -> np.ndarray:
        """The parameter vector (``vehicle_eqs.V_*`` layout) of this vehicle and constraint."""
        v = self.vehicle
        d = np.zeros(vq.n_vehicle_params(len(self.sensor_names)))
        d[:ceq.N_PARAMS] = self.front_corner.vectors[0]
        d[vq.V_MUR:vq.V_KTR + 1] = self._lin
        d[vq.V_M0:vq.V_M2 + 1] = self.inertia
        d[vq.V_LOCKED] = 1.0 if self.locked else 0.0
        for i in range(4):
            d[vq.V_KIND + i] = 1.0 if self.kinds[i] == "geometry" else 0.0
            d[vq.V_LX + i], d[vq.V_LY + i] = self.lever[i]
        d[vq.V_LXG], d[vq.V_LYG] = self._cg_lever
        # a unilateral tyre loses at most its static load: in the vehicle that is its share of the weight (the
        # mean of the axle's two corners: both front corners share one parameter block), not a corner's ms + mu
        loads = v.liftoff_loads()
        if v.front.tyre == "unilateral":
            d[ceq.R_TYRE_MIN] = -loads["FL"]
        d[vq.V_TMINR] = -loads["RL"] if v.rear.tyre == "unilateral" else -np.inf
        d[vq.V_NSENS] = len(self.sensor_names)
        for j, name in enumerate(self.sensor_names):
            s = v.sensors[name]
            o = vq.V_SENS + vq.SENS_STRIDE * j
            kind = (vq.SENSOR_DISPLACEMENT if s.quantity == "displacement"
                    else vq.SENSOR_UNSPRUNG if s.body == "unsprung" else vq.SENSOR_BODY)
            d[o + vq.SENS_KIND] = kind
            d[o + vq.SENS_CORNER] = CORNERS.index(s.corner) if s.corner is not None else 0
            d[o + vq.SENS_LX], d[o + vq.SENS_LY] = self._sensor_lever[name]
        return d

    # ------------------------------------------------------------------ evaluation (compiled, vehicle_eqs)
    def _evaluate(self, x, zr4, angles: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(xdot (14, n), outputs (n_outputs, n)) of states x (14,) or (14, n) and posts zr4 (4,) or (4, n)."""
        X = np.asarray(x, dtype=float)
        if X.shape[0] != 14 or X.ndim > 2:
            raise ParameterError("x", X.shape, "a state of 14 values or (14, n) (see FullVehicle.state_names)")
        X = X.reshape(14, -1)
        U = np.asarray(zr4, dtype=float)
        if U.shape[0] != 4 or U.ndim > 2:
            raise ParameterError("zr4", U.shape, "4 post displacements (FL, FR, RL, RR), or (4, n)")
        U = U.reshape(4, -1)
        if U.shape[1] != X.shape[1]:
            raise ParameterError("zr4", U.shape, f"post displacements of shape (4, {X.shape[1]})")
        return vq.vehicle_eval_many(self.vector, ceq.kernel_array(X, X.shape), ceq.kernel_array(U, U.shape), angles)

    def derivatives(self, x: np.ndarray, zr4: np.ndarray) -> np.ndarray:
        """xdot (14,) for state x (14,) and post displacements zr4 (4,) [m] (FL, FR, RL, RR); (14, n) for
        (14, n) and (4, n)."""
        XD, _ = self._evaluate(x, zr4, angles=False)
        return XD[:, 0] if np.ndim(x) == 1 else XD

    def outputs(self, x: np.ndarray, zr4: np.ndarray) -> dict:
        """Outputs at one instant (SI, SuspensionState/SensorFrame signs).

        Keys: heave, pitch, roll (heave at the vehicle CG of Table 1, a body point) and their ``_ddot``;
        ``heave_sprung_cg`` and its ``_ddot``; ``corners``: {"FL": dict, ...} with the corner keys of
        :meth:`MacphersonCorner.outputs` plus ``geometry_model`` (rear: theta/camber/caster/kingpin are 0,
        strut_length_change = d, rate = v); ``sensors``: {name: value} for the DAQ channels (vertical
        kinematic accelerations, gravity removed, and the strut relative displacements d); ``tyre_forces``
        (4,) [N, + more load than static].

        x (14, n) and zr4 (4, n): a time series -- every value an (n,) array (tyre_forces (4, n)), each
        sample exactly the one-sample result.
        """
        _, Y = self._evaluate(x, zr4)
        return outputs_dict(Y if np.ndim(x) == 2 else Y[:, 0], self.kinds, self.sensor_names)

    # ------------------------------------------------------------------ linear model
    def mck(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Linearised M q'' + Cd q' + K q = F zr4 about x = 0: M, Cd, K (7, 7), F (7, 4).

        Locked DOFs (constraints) get M = 1 and zero stiffness/damping rows and columns.
        """
        n = self.n_dof
        M = np.zeros((n, n))
        Cd = np.zeros((n, n))
        K = np.zeros((n, n))
        F = np.zeros((n, 4))
        M[0, 0], M[1, 1], M[2, 2] = self.inertia
        c = self.front_corner
        mur, kr, cr, ktr = self._lin
        Cc = c.C * c.cos0
        for i in range(4):
            lx, ly = self.lever[i]
            J = np.zeros(n)
            J[:3] = (1.0, lx, ly)
            e = np.zeros(n)
            e[3 + i] = 1.0
            if self.kinds[i] == "geometry":
                g = J + Cc * e  # d(zq)/dq
                M += c.mu * np.outer(g, g)
                M[3 + i, 3 + i] += c.mu * (c.C * c.sin0) ** 2
                K += c.kt * np.outer(g, g)
                K[3 + i, 3 + i] += c.ks * c.dl0**2
                Cd[3 + i, 3 + i] += c.cs * c.dl0**2
                F[:, i] = c.kt * g
            else:
                rel = e - J
                M[3 + i, 3 + i] += mur
                K += kr * np.outer(rel, rel)
                K[3 + i, 3 + i] += ktr
                Cd += cr * np.outer(rel, rel)
                F[3 + i, i] = ktr
        if self.locked:
            for k in (1, 2):
                for mat in (M, Cd, K):
                    mat[k, :] = 0.0
                    mat[:, k] = 0.0
                M[k, k] = 1.0
                F[k, :] = 0.0
        return M, Cd, K, F

    def linearise(self) -> tuple[np.ndarray, np.ndarray]:
        """Analytic (A (14, 14), B (14, 4)) of xdot = A x + B zr4 about x = 0 (locked DOFs: zero rows)."""
        M, Cd, K, F = self.mck()
        Minv = np.linalg.inv(M)
        n = self.n_dof
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -Minv @ K
        A[n:, n:] = -Minv @ Cd
        B = np.zeros((2 * n, 4))
        B[n:] = Minv @ F
        if self.locked:
            for k in (1, 2):
                A[k, :] = 0.0
        return A, B

    def sensor_matrix(self) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
        """Linear rows (Cy (9, 14), Dy (9, 4), names) of the 9 DAQ channels about x = 0."""
        A, B = self.linearise()
        n = self.n_dof
        Cc = self.front_corner.C * self.front_corner.cos0
        names = tuple(self.vehicle.sensors)
        Cy = np.zeros((len(names), 2 * n))
        Dy = np.zeros((len(names), 4))
        for k, sname in enumerate(names):
            s = self.vehicle.sensors[sname]
            if s.quantity == "displacement" or s.body == "unsprung":
                i = CORNERS.index(s.corner)
                lx, ly = self.lever[i]
                J = np.zeros(2 * n)
                J[:3] = (1.0, lx, ly)
                e = np.zeros(2 * n)
                e[3 + i] = Cc if self.kinds[i] == "geometry" else 1.0
                if s.quantity == "displacement":  # d = zc - zu
                    Cy[k] = -e if self.kinds[i] == "geometry" else J - e
                else:  # zu_ddot
                    zu = (J + e) if self.kinds[i] == "geometry" else e
                    Cy[k] = zu[:n] @ A[n:]
                    Dy[k] = zu[:n] @ B[n:]
            else:
                lx, ly = self._sensor_lever[sname]
                Cy[k] = A[n] + lx * A[n + 1] + ly * A[n + 2]
                Dy[k] = B[n] + lx * B[n + 1] + ly * B[n + 2]
        return Cy, Dy, names
