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
"""

from __future__ import annotations

import math

import numpy as np

from rig_sim.errors import ParameterError
from rig_sim.model.corner import MacphersonCorner
from rig_sim.model.kinematics import elementwise
from rig_sim.model.params import CORNERS, VehicleParams

CONSTRAINTS = (None, "heave", "quarter")
_GEOMETRY_ZERO_KEYS = ("theta", "theta_dot", "theta_ddot", "camber", "caster", "kingpin")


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
            raise ParameterError("constraint", constraint, f"one of {CONSTRAINTS}")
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
        c = self.front_corner
        # per-corner constant tuples for the fast path
        self._geo = (c.ms, c.mu, c.ks, c.cs, c.kt, c.C, c.theta0, c.phi, c.a, c.b, c.l0, c.sin0)
        self._lin = (rr.mu, rr.ks, rr.cs, rr.kt)
        self._cg_lever = (v.cg_x - self.x_s, v.cg_y - self.y_s)
        self._sensor_lever = {n: (s.x - self.x_s, s.y - self.y_s) for n, s in v.sensors.items()}
        # hot path (xdot_list): corner table and folded constants. Products are folded only where Python
        # evaluates them left to right anyway (mu * C * x == (mu * C) * x), so the bits do not change.
        self._spec = tuple((i, kinds[i] == "geometry", lx, ly) for i, (lx, ly) in enumerate(self.lever))
        self._muC, self._muCC, self._ktC = c.mu * c.C, c.mu * c.C * c.C, c.kt * c.C
        gi = [i for i in range(4) if kinds[i] == "geometry"]
        li = [i for i in range(4) if kinds[i] != "geometry"]
        self._series_idx = (gi, li, np.array([[lx] for lx, _ in self.lever]), np.array([[ly] for _, ly in self.lever]))
        body_s = [n for n, s in v.sensors.items() if s.quantity != "displacement" and s.body != "unsprung"]
        self._series_sensors = (body_s, np.array([[self._sensor_lever[n][0]] for n in body_s]).reshape(-1, 1),
                                np.array([[self._sensor_lever[n][1]] for n in body_s]).reshape(-1, 1))
        self._std = not self.locked and kinds == ("geometry", "geometry", "linear", "linear")
        if self._std:  # the free vehicle: one straight-line evaluation (xdot_list -> _xdot_std)
            self.xdot_list = self._xdot_std
            self.xdot_stage = self._xdot_stage_std

    # ------------------------------------------------------------------ core evaluation
    def _evaluate(self, x: np.ndarray, zr4) -> tuple:
        """Accelerations and per-corner intermediates (pure-Python floats, fast)."""
        xs = x.tolist() if isinstance(x, np.ndarray) else [float(v) for v in x]
        if len(xs) != 14:
            raise ParameterError("x", len(xs), "a state of 14 values (see FullVehicle.state_names)")
        zr = zr4.tolist() if isinstance(zr4, np.ndarray) else [float(v) for v in zr4]
        if len(zr) != 4:
            raise ParameterError("zr4", len(zr), "4 post displacements (FL, FR, RL, RR)")
        z, p, r = xs[0], xs[1], xs[2]
        zd, pd, rd = xs[7], xs[8], xs[9]
        if self.locked:  # pitch and roll states are ignored (held at zero)
            p = r = pd = rd = 0.0
            xs[1] = xs[2] = xs[8] = xs[9] = 0.0
        m0, m1, m2 = self.inertia
        s00, s01, s02, s11, s12, s22 = m0, 0.0, 0.0, m1, 0.0, m2
        g0 = g1 = g2 = 0.0
        _ms, mu, ks, cs, kt, C, th0, phi, a, b, l0, sin0 = self._geo
        mur, kr, cr, ktr = self._lin
        info = []
        for i in range(4):
            lx, ly = self.lever[i]
            qi, qid = xs[3 + i], xs[10 + i]
            zc = z + lx * p + ly * r
            zcd = zd + lx * pd + ly * rd
            if self.kinds[i] == "geometry":
                beta = qi - th0
                cb, sb = math.cos(beta), math.sin(beta)
                arg = phi - qi
                lth = math.sqrt(a - b * math.cos(arg))
                dl = -b * math.sin(arg) / (2.0 * lth)
                Z = zc + C * (sb + sin0) - zr[i]
                q1 = mu * C * sb * qid * qid - kt * Z
                q2 = -ks * (lth - l0) * dl - cs * dl * dl * qid - kt * C * cb * Z
                G = q1 - cb * q2 / C
                w = mu * sb * sb
                s00 += w
                s01 += w * lx
                s02 += w * ly
                s11 += w * lx * lx
                s12 += w * lx * ly
                s22 += w * ly * ly
                info.append(("geometry", zc, zcd, qi, qid, cb, sb, q2, lth - l0, dl, Z))
            else:
                dz, dzd = qi - zc, qid - zcd
                G = kr * dz + cr * dzd
                zudd = (-G - ktr * (qi - zr[i])) / mur
                info.append(("linear", zc, zcd, qi, qid, zudd, dz, dzd, ktr * (zr[i] - qi)))
            g0 += G
            g1 += G * lx
            g2 += G * ly
        if self.locked:
            a0, a1, a2 = g0 / s00, 0.0, 0.0
        else:  # symmetric 3x3 solve (Cramer)
            c00 = s11 * s22 - s12 * s12
            c01 = s02 * s12 - s01 * s22
            c02 = s01 * s12 - s02 * s11
            det = s00 * c00 + s01 * c01 + s02 * c02
            c11 = s00 * s22 - s02 * s02
            c12 = s01 * s02 - s00 * s12
            c22 = s00 * s11 - s01 * s01
            a0 = (c00 * g0 + c01 * g1 + c02 * g2) / det
            a1 = (c01 * g0 + c11 * g1 + c12 * g2) / det
            a2 = (c02 * g0 + c12 * g1 + c22 * g2) / det
        qdd = [a0, a1, a2, 0.0, 0.0, 0.0, 0.0]
        zcdd = []
        for i in range(4):
            lx, ly = self.lever[i]
            acc = a0 + lx * a1 + ly * a2
            zcdd.append(acc)
            inf = info[i]
            if inf[0] == "geometry":
                qdd[3 + i] = (inf[7] - mu * C * inf[5] * acc) / (mu * C * C)
            else:
                qdd[3 + i] = inf[5]
        return xs, qdd, zcdd, info

    def derivatives(self, x: np.ndarray, zr4: np.ndarray) -> np.ndarray:
        """xdot (14,) for state x (14,) and post displacements zr4 (4,) [m] (FL, FR, RL, RR)."""
        xs = x.tolist() if isinstance(x, np.ndarray) else [float(v) for v in x]
        if len(xs) != 14:
            raise ParameterError("x", len(xs), "a state of 14 values (see FullVehicle.state_names)")
        zr = zr4.tolist() if isinstance(zr4, np.ndarray) else [float(v) for v in zr4]
        if len(zr) != 4:
            raise ParameterError("zr4", len(zr), "4 post displacements (FL, FR, RL, RR)")
        return np.array(self.xdot_list(xs, zr))

    def _xdot_std(self, xs: list, zr: list) -> list:
        """``xdot_list`` of the free vehicle (see ``_xdot_core``)."""
        return self._xdot_core(*xs, zr)

    def _xdot_stage_std(self, x: list, k: list, h: float, zr: list) -> list:
        """``xdot_stage`` of the free vehicle: the RK4 stage state x + h k built inline (no list)."""
        x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11, x12, x13 = x
        k0, k1, k2, k3, k4, k5, k6, k7, k8, k9, k10, k11, k12, k13 = k
        return self._xdot_core(x0 + h * k0, x1 + h * k1, x2 + h * k2, x3 + h * k3, x4 + h * k4, x5 + h * k5,
                               x6 + h * k6, x7 + h * k7, x8 + h * k8, x9 + h * k9, x10 + h * k10, x11 + h * k11,
                               x12 + h * k12, x13 + h * k13, zr)

    def xdot_stage(self, x: list, k: list, h: float, zr: list) -> list:
        """``xdot_list(x + h k, zr)`` on plain floats (an RK4 stage; element by element a + h * b, the
        numpy ``x + h * k``)."""
        return self.xdot_list([a + h * b for a, b in zip(x, k)], zr)

    def _xdot_core(self, z, p, r, t0, t1, u2, u3, zd, pd, rd, t0d, t1d, u2d, u3d, zr) -> list:
        """xdot of the free vehicle (front geometry corners, rear linear) from the 14 state floats, unrolled:
        the operations of the generic loop in the same order (kept literally, e.g. ``0.0 + w * lx``), so the
        same bits."""
        (lx0, ly0), (lx1, ly1), (lx2, ly2), (lx3, ly3) = self.lever
        m0, m1, m2 = self.inertia
        _ms, mu, ks, cs, kt, C, th0, phi, a, b, l0, sin0 = self._geo
        mur, kr, cr, ktr = self._lin
        muC, ktC = self._muC, self._ktC
        cos, sin, sqrt = math.cos, math.sin, math.sqrt
        # FL (geometry)
        zc = z + lx0 * p + ly0 * r
        beta = t0 - th0
        cb0, sb = cos(beta), sin(beta)
        arg = phi - t0
        lth = sqrt(a - b * cos(arg))
        dl = -b * sin(arg) / (2.0 * lth)
        Z = zc + C * (sb + sin0) - zr[0]
        q1 = muC * sb * t0d * t0d - kt * Z
        q20 = -ks * (lth - l0) * dl - cs * dl * dl * t0d - ktC * cb0 * Z
        G = q1 - cb0 * q20 / C
        w = mu * sb * sb
        s00 = m0 + w
        s01 = 0.0 + w * lx0
        s02 = 0.0 + w * ly0
        s11 = m1 + w * lx0 * lx0
        s12 = 0.0 + w * lx0 * ly0
        s22 = m2 + w * ly0 * ly0
        g0 = 0.0 + G
        g1 = 0.0 + G * lx0
        g2 = 0.0 + G * ly0
        # FR (geometry)
        zc = z + lx1 * p + ly1 * r
        beta = t1 - th0
        cb1, sb = cos(beta), sin(beta)
        arg = phi - t1
        lth = sqrt(a - b * cos(arg))
        dl = -b * sin(arg) / (2.0 * lth)
        Z = zc + C * (sb + sin0) - zr[1]
        q1 = muC * sb * t1d * t1d - kt * Z
        q21 = -ks * (lth - l0) * dl - cs * dl * dl * t1d - ktC * cb1 * Z
        G = q1 - cb1 * q21 / C
        w = mu * sb * sb
        s00 += w
        s01 += w * lx1
        s02 += w * ly1
        s11 += w * lx1 * lx1
        s12 += w * lx1 * ly1
        s22 += w * ly1 * ly1
        g0 += G
        g1 += G * lx1
        g2 += G * ly1
        # RL, RR (linear)
        G = kr * (u2 - (z + lx2 * p + ly2 * r)) + cr * (u2d - (zd + lx2 * pd + ly2 * rd))
        zudd2 = (-G - ktr * (u2 - zr[2])) / mur
        g0 += G
        g1 += G * lx2
        g2 += G * ly2
        G = kr * (u3 - (z + lx3 * p + ly3 * r)) + cr * (u3d - (zd + lx3 * pd + ly3 * rd))
        zudd3 = (-G - ktr * (u3 - zr[3])) / mur
        g0 += G
        g1 += G * lx3
        g2 += G * ly3
        # body: symmetric 3x3 solve (Cramer)
        c00 = s11 * s22 - s12 * s12
        c01 = s02 * s12 - s01 * s22
        c02 = s01 * s12 - s02 * s11
        det = s00 * c00 + s01 * c01 + s02 * c02
        c11 = s00 * s22 - s02 * s02
        c12 = s01 * s02 - s00 * s12
        c22 = s00 * s11 - s01 * s01
        a0 = (c00 * g0 + c01 * g1 + c02 * g2) / det
        a1 = (c01 * g0 + c11 * g1 + c12 * g2) / det
        a2 = (c02 * g0 + c12 * g1 + c22 * g2) / det
        muCC = self._muCC
        return [zd, pd, rd, t0d, t1d, u2d, u3d, a0, a1, a2,
                (q20 - muC * cb0 * (a0 + lx0 * a1 + ly0 * a2)) / muCC,
                (q21 - muC * cb1 * (a0 + lx1 * a1 + ly1 * a2)) / muCC, zudd2, zudd3]

    def xdot_list(self, xs: list, zr: list) -> list:
        """``derivatives`` on plain floats: xs 14 floats, zr 4 floats -> list of 14 (the Simulator's RK4 hot
        path; no checks). The operations of ``_evaluate`` in the same order, so bit for bit the same xdot."""
        z, p, r = xs[0], xs[1], xs[2]
        zd, pd, rd = xs[7], xs[8], xs[9]
        if self.locked:
            p = r = pd = rd = 0.0
        s00, s11, s22 = self.inertia
        s01 = s02 = s12 = 0.0
        g0 = g1 = g2 = 0.0
        _ms, mu, ks, cs, kt, C, th0, phi, a, b, l0, sin0 = self._geo
        mur, kr, cr, ktr = self._lin
        muC, ktC = self._muC, self._ktC
        cos, sin, sqrt = math.cos, math.sin, math.sqrt
        post = []
        for i, geo, lx, ly in self._spec:
            qi, qid = xs[3 + i], xs[10 + i]
            zc = z + lx * p + ly * r
            if geo:
                beta = qi - th0
                cb, sb = cos(beta), sin(beta)
                arg = phi - qi
                lth = sqrt(a - b * cos(arg))
                dl = -b * sin(arg) / (2.0 * lth)
                Z = zc + C * (sb + sin0) - zr[i]
                q1 = muC * sb * qid * qid - kt * Z
                q2 = -ks * (lth - l0) * dl - cs * dl * dl * qid - ktC * cb * Z
                G = q1 - cb * q2 / C
                w = mu * sb * sb
                s00 += w
                s01 += w * lx
                s02 += w * ly
                s11 += w * lx * lx
                s12 += w * lx * ly
                s22 += w * ly * ly
                post.append((cb, q2))
            else:
                G = kr * (qi - zc) + cr * (qid - (zd + lx * pd + ly * rd))
                post.append((None, (-G - ktr * (qi - zr[i])) / mur))
            g0 += G
            g1 += G * lx
            g2 += G * ly
        if self.locked:
            a0, a1, a2 = g0 / s00, 0.0, 0.0
        else:  # symmetric 3x3 solve (Cramer)
            c00 = s11 * s22 - s12 * s12
            c01 = s02 * s12 - s01 * s22
            c02 = s01 * s12 - s02 * s11
            det = s00 * c00 + s01 * c01 + s02 * c02
            c11 = s00 * s22 - s02 * s02
            c12 = s01 * s02 - s00 * s12
            c22 = s00 * s11 - s01 * s01
            a0 = (c00 * g0 + c01 * g1 + c02 * g2) / det
            a1 = (c01 * g0 + c11 * g1 + c12 * g2) / det
            a2 = (c02 * g0 + c12 * g1 + c22 * g2) / det
        out = [zd, pd, rd, xs[10], xs[11], xs[12], xs[13], a0, a1, a2]
        muCC = self._muCC
        for (_i, _geo, lx, ly), (cb, q) in zip(self._spec, post):
            out.append(q if cb is None else (q - muC * cb * (a0 + lx * a1 + ly * a2)) / muCC)
        return out

    def outputs(self, x: np.ndarray, zr4: np.ndarray) -> dict:
        """Outputs at one instant (SI, SuspensionState/SensorFrame signs).

        Keys: heave, pitch, roll (heave at the vehicle CG of Table 1, a body point) and their ``_ddot``;
        ``corners``: {"FL": dict, ...} with the corner keys of :meth:`MacphersonCorner.outputs` plus
        ``geometry_model`` (rear: theta/camber/caster/kingpin are 0, strut_length_change = d, rate = v);
        ``sensors``: {name: value} for the 9 DAQ channels (vertical kinematic accelerations, gravity removed,
        and the strut relative displacements d); ``tyre_forces`` (4,) [N, + more load than static].

        x (14, n) and zr4 (4, n): a time series, evaluated at once -- every value an (n,) array (tyre_forces
        (4, n)), bit for bit the n one-sample results (same operations element by element, see
        ``_outputs_series``).
        """
        if np.ndim(x) == 2:
            return self._outputs_series(np.array(x, dtype=float), np.asarray(zr4, dtype=float))
        xs, qdd, zcdd, info = self._evaluate(x, zr4)
        z, p, r = xs[0], xs[1], xs[2]
        lxg, lyg = self._cg_lever
        corners: dict[str, dict] = {}
        kin = self.front_corner.kinematics
        C, sin0 = self.front_corner.C, self.front_corner.sin0
        tyre = []
        for i, name in enumerate(CORNERS):
            inf = info[i]
            if inf[0] == "geometry":
                _, zc, _zcd, th, thd, cb, sb, _q2, dlen, dl, Z = inf
                thdd = qdd[3 + i]
                rel = C * (sb + sin0)
                camber, caster, kingpin = kin.angles(th)
                d = {"geometry_model": True, "zs": zc, "theta": th, "theta_dot": thd, "theta_ddot": thdd,
                     "zu": zc + rel, "strut_length_change": dlen, "strut_length_rate": dl * thd,
                     "d": -rel, "v": -C * cb * thd, "camber": camber, "caster": caster, "kingpin": kingpin,
                     "zs_ddot": zcdd[i], "zu_ddot": zcdd[i] + C * (cb * thdd - sb * thd * thd),
                     "tyre_force": -self.front_corner.kt * Z}
            else:
                _, zc, _zcd, zu, _zud, zudd, dz, dzd, ftyre = inf
                d = {"geometry_model": False, "zs": zc, "zu": zu, "strut_length_change": -dz,
                     "strut_length_rate": -dzd, "d": -dz, "v": -dzd, "zs_ddot": zcdd[i], "zu_ddot": zudd,
                     "tyre_force": ftyre}
                d.update(dict.fromkeys(_GEOMETRY_ZERO_KEYS, 0.0))
            corners[name] = d
            tyre.append(d["tyre_force"])
        sensors = {}
        for sname, s in self.vehicle.sensors.items():
            if s.quantity == "displacement":
                sensors[sname] = corners[s.corner]["d"]
            elif s.body == "unsprung":
                sensors[sname] = corners[s.corner]["zu_ddot"]
            else:
                lx, ly = self._sensor_lever[sname]
                sensors[sname] = qdd[0] + lx * qdd[1] + ly * qdd[2]
        return {
            "heave": z + lxg * p + lyg * r, "pitch": p, "roll": r,
            "heave_ddot": qdd[0] + lxg * qdd[1] + lyg * qdd[2], "pitch_ddot": qdd[1], "roll_ddot": qdd[2],
            "heave_sprung_cg": z, "heave_sprung_cg_ddot": qdd[0],
            "corners": corners, "sensors": sensors, "tyre_forces": np.array(tyre),
        }

    def _outputs_series(self, X: np.ndarray, ZR: np.ndarray) -> dict:
        """``outputs`` over a time series X (14, n) (a private copy), ZR (4, n).

        A transcription of ``_evaluate`` + the one-sample ``outputs`` with arrays in place of floats: the
        corners of a kind are stacked ((k, n) arrays, lever arms as (k, 1) columns) to cut the number of numpy
        calls (each costs ~1-3 us here, whatever n); numpy + - * / and sqrt are IEEE-exact like Python's float
        operations and every sum keeps the one-sample order (corner by corner), transcendentals are libm
        element by element (``elementwise``), so sample k equals ``outputs(X[:, k], ZR[:, k])`` bit for bit
        whatever n (block-split invariance holds by construction; tests/test_model_full_vehicle.py).
        """
        if X.shape[0] != 14:
            raise ParameterError("x", X.shape, "states of shape (14, n) (see FullVehicle.state_names)")
        n = X.shape[1]
        if ZR.shape != (4, n):
            raise ParameterError("zr4", ZR.shape, f"post displacements of shape (4, {n})")
        gi, li, LX, LY = self._series_idx
        z, p, r = X[0], X[1], X[2]
        zd, pd, rd = X[7], X[8], X[9]
        if self.locked:
            p, r, pd, rd = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        m0, m1, m2 = self.inertia
        _ms, mu, ks, cs, kt, C, th0, phi, a, b, l0, sin0 = self._geo
        mur, kr, cr, ktr = self._lin
        muC, ktC, muCC = self._muC, self._ktC, self._muCC
        zc = z + LX * p + LY * r  # (4, n) body points above the corners
        G = np.empty((4, n))
        corners: dict[str, dict] = {}
        s00, s11, s22 = m0, m1, m2
        s01 = s02 = s12 = 0.0
        if gi:
            gLX, gLY = LX[gi], LY[gi]
            th, thd = X[[3 + i for i in gi]], X[[10 + i for i in gi]]
            beta = (th - th0).ravel()
            cb = elementwise(math.cos, beta).reshape(th.shape)
            sb = elementwise(math.sin, beta).reshape(th.shape)
            arg = (phi - th).ravel()
            lth = np.sqrt(a - b * elementwise(math.cos, arg).reshape(th.shape))
            dl = -b * elementwise(math.sin, arg).reshape(th.shape) / (2.0 * lth)
            zcg = zc[gi]
            Z = zcg + C * (sb + sin0) - ZR[gi]
            q1 = muC * sb * thd * thd - kt * Z
            q2 = -ks * (lth - l0) * dl - cs * dl * dl * thd - ktC * cb * Z
            G[gi] = q1 - cb * q2 / C
            w = mu * sb * sb
            wlx, wly = w * gLX, w * gLY
            wlxlx, wlxly, wlyly = wlx * gLX, wlx * gLY, wly * gLY
            for j in range(len(gi)):
                s00 = s00 + w[j]
                s01 = s01 + wlx[j]
                s02 = s02 + wly[j]
                s11 = s11 + wlxlx[j]
                s12 = s12 + wlxly[j]
                s22 = s22 + wlyly[j]
        if li:
            lLX, lLY = LX[li], LY[li]
            zu, zud = X[[3 + i for i in li]], X[[10 + i for i in li]]
            dz, dzd = zu - zc[li], zud - (zd + lLX * pd + lLY * rd)
            GR = kr * dz + cr * dzd
            G[li] = GR
            zr_l = ZR[li]
            zudd = (-GR - ktr * (zu - zr_l)) / mur
            ftyre = ktr * (zr_l - zu)
        GX, GY = G * LX, G * LY
        g0 = 0.0 + G[0] + G[1] + G[2] + G[3]
        g1 = 0.0 + GX[0] + GX[1] + GX[2] + GX[3]
        g2 = 0.0 + GY[0] + GY[1] + GY[2] + GY[3]
        if self.locked:
            a0, a1, a2 = g0 / s00, np.zeros(n), np.zeros(n)
        else:  # symmetric 3x3 solve (Cramer)
            c00 = s11 * s22 - s12 * s12
            c01 = s02 * s12 - s01 * s22
            c02 = s01 * s12 - s02 * s11
            det = s00 * c00 + s01 * c01 + s02 * c02
            c11 = s00 * s22 - s02 * s02
            c12 = s01 * s02 - s00 * s12
            c22 = s00 * s11 - s01 * s01
            a0 = (c00 * g0 + c01 * g1 + c02 * g2) / det
            a1 = (c01 * g0 + c11 * g1 + c12 * g2) / det
            a2 = (c02 * g0 + c12 * g1 + c22 * g2) / det
        acc = a0 + LX * a1 + LY * a2  # (4, n) body accelerations above the corners
        if gi:
            accg = acc[gi]
            thdd = (q2 - muC * cb * accg) / muCC
            rel = C * (sb + sin0)
            camber, caster, kingpin = self.front_corner.kinematics._angles_cs(cb.ravel(), sb.ravel())
            shape = th.shape
            camber, caster, kingpin = camber.reshape(shape), caster.reshape(shape), kingpin.reshape(shape)
            zu_g, dlen, rate = zcg + rel, lth - l0, dl * thd
            dg, vg = -rel, -C * cb * thd
            zuddg = accg + C * (cb * thdd - sb * thd * thd)
            ftg = -kt * Z
            for j, i in enumerate(gi):
                corners[CORNERS[i]] = {
                    "geometry_model": True, "zs": zcg[j], "theta": th[j], "theta_dot": thd[j],
                    "theta_ddot": thdd[j], "zu": zu_g[j], "strut_length_change": dlen[j],
                    "strut_length_rate": rate[j], "d": dg[j], "v": vg[j], "camber": camber[j],
                    "caster": caster[j], "kingpin": kingpin[j], "zs_ddot": accg[j], "zu_ddot": zuddg[j],
                    "tyre_force": ftg[j]}
        if li:
            ndz, ndzd = -dz, -dzd
            zcl, accl = zc[li], acc[li]
            for j, i in enumerate(li):
                d = {"geometry_model": False, "zs": zcl[j], "zu": zu[j], "strut_length_change": ndz[j],
                     "strut_length_rate": ndzd[j], "d": ndz[j], "v": ndzd[j], "zs_ddot": accl[j],
                     "zu_ddot": zudd[j], "tyre_force": ftyre[j]}
                d.update({k: np.zeros(n) for k in _GEOMETRY_ZERO_KEYS})
                corners[CORNERS[i]] = d
        corners = {c: corners[c] for c in CORNERS}
        names, SX, SY = self._series_sensors
        body = a0 + SX * a1 + SY * a2 if names else None
        sensors = {}
        for sname, sp in self.vehicle.sensors.items():
            if sp.quantity == "displacement":
                sensors[sname] = corners[sp.corner]["d"]
            elif sp.body == "unsprung":
                sensors[sname] = corners[sp.corner]["zu_ddot"]
            else:
                sensors[sname] = body[names.index(sname)]
        lxg, lyg = self._cg_lever
        return {
            "heave": z + lxg * p + lyg * r, "pitch": p, "roll": r,
            "heave_ddot": a0 + lxg * a1 + lyg * a2, "pitch_ddot": a1, "roll_ddot": a2,
            "heave_sprung_cg": z, "heave_sprung_cg_ddot": a0,
            "corners": corners, "sensors": sensors,
            "tyre_forces": np.array([corners[c]["tyre_force"] for c in CORNERS]),
        }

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
