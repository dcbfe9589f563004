"""The oracle: plain, readable transcriptions of the models' equations (the module docs of rig_sim/model/corner.py,
full_vehicle.py and kinematics.py), written from the physics, not from the compiled kernels.

Nothing here is fast or shared with the package: parameters are read from the dataclasses, the static strut length
and the body-frame geometry are recomputed, the mass matrices are assembled and solved with ``numpy.linalg.solve``
(no Schur complement, no Cramer), the angles come from the hard points with ``atan``. tests/test_model_oracle.py
proves the compiled kernels (rig_sim/model/corner_eqs.py, vehicle_eqs.py) equal these to 1e-12.

The one exception is the last section, :class:`PlainSimulator`: it oracles the *loop*, not the equations, so it
drives the package's own model objects (their numpy ``derivatives`` / ``outputs``) through the plain RK4
(``rig_sim.engine.integrator``), and tests/unit/test_engine_fastpath.py proves the Simulator's compiled loop equal
to it bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from rig_sim.model.params import CORNERS, CornerParams, KinematicsParams, VehicleParams


def strut(p: CornerParams, theta: float) -> tuple[float, float]:
    """Strut length l(theta) [m] (Eq. 7) and l'(theta) [m/rad] (Eq. 11)."""
    a = p.A**2 + p.B**2
    b = 2.0 * p.A * p.B
    phi = p.alpha + p.theta0
    l_ = math.sqrt(a - b * math.cos(phi - theta))
    return l_, -b * math.sin(phi - theta) / (2.0 * l_)


def angles(p: CornerParams, kin: KinematicsParams, theta: float) -> tuple[float, float, float]:
    """(camber, caster, kingpin) [rad] from the hard points w, p, q (kinematics.py's module doc)."""
    def strut_inclination(beta: float) -> float:
        wy, wz = p.A * math.cos(p.alpha), p.A * math.sin(p.alpha)
        return math.atan((p.B * math.cos(beta) - wy) / (wz - p.B * math.sin(beta)))

    beta = theta - p.theta0
    wx, wy, wz = kin.top_mount_x, p.A * math.cos(p.alpha), p.A * math.sin(p.alpha)
    qy, qz = p.C * math.cos(beta), p.C * math.sin(beta)
    kingpin = math.atan((qy - wy) / (wz - qz))
    caster = math.atan(wx / (wz - qz))
    camber = kin.static_camber - (strut_inclination(beta) - strut_inclination(-p.theta0))
    return camber, caster, kingpin


def corner_forces(p: CornerParams, zs: float, th: float, thd: float, zr: float) -> dict:
    """Q1, Q2 and the named intermediates of one geometry corner (corner.py's module doc)."""
    beta = th - p.theta0
    l_, dl = strut(p, th)
    l0, _ = strut(p, 0.0)
    Z = zs + p.C * (math.sin(beta) + math.sin(p.theta0)) - zr
    q1 = p.mu * p.C * math.sin(beta) * thd**2 - p.kt * Z
    q2 = -p.ks * (l_ - l0) * dl - p.cs * dl**2 * thd - p.kt * p.C * math.cos(beta) * Z
    return {"q1": q1, "q2": q2, "Z": Z, "dlen": l_ - l0, "dl": dl, "beta": beta}


def corner_outputs(p: CornerParams, kin: KinematicsParams, zs, th, thd, thdd, zsdd, f) -> dict:
    """The 15 corner outputs of ``MacphersonCorner.outputs`` from the state, accelerations and forces f."""
    beta = f["beta"]
    rel = p.C * (math.sin(beta) + math.sin(p.theta0))
    camber, caster, kingpin = angles(p, kin, th)
    return {"zs": zs, "theta": th, "theta_dot": thd, "theta_ddot": thdd, "zu": zs + rel,
            "strut_length_change": f["dlen"], "strut_length_rate": f["dl"] * thd, "d": -rel,
            "v": -p.C * math.cos(beta) * thd, "camber": camber, "caster": caster, "kingpin": kingpin,
            "zs_ddot": zsdd, "zu_ddot": zsdd + p.C * (math.cos(beta) * thdd - math.sin(beta) * thd**2),
            "tyre_force": -p.kt * f["Z"]}


def corner(p: CornerParams, kin: KinematicsParams, x, zr: float) -> tuple[np.ndarray, dict]:
    """(xdot (4,), outputs) of the stand-alone corner: M(theta) [zs'', theta''] = [Q1, Q2] solved as it stands."""
    zs, zsd, th, thd = (float(v) for v in x)
    f = corner_forces(p, zs, th, thd, float(zr))
    cb = math.cos(f["beta"])
    M = np.array([[p.ms + p.mu, p.mu * p.C * cb], [p.mu * p.C * cb, p.mu * p.C**2]])
    zsdd, thdd = np.linalg.solve(M, [f["q1"], f["q2"]])
    return np.array([zsd, zsdd, thd, thdd]), corner_outputs(p, kin, zs, th, thd, thdd, zsdd, f)


def vehicle_geometry(v: VehicleParams, constraint: str | None) -> dict:
    """Sprung mass and CG, lever arms of the corners, CG and sensors, corner kinds (full_vehicle.py's doc)."""
    if constraint == "quarter":
        mb, xs, ys = 4.0 * v.front.ms, v.cg_x, v.cg_y
        kinds = ("geometry",) * 4
    else:
        mb = v.mass - 2 * v.front.mu - 2 * v.rear.mu
        xs = (v.mass * v.cg_x - 2 * v.rear.mu * v.wheelbase) / mb
        ys = v.mass * v.cg_y / mb
        kinds = ("geometry", "geometry", "linear", "linear")
    pos = ((v.front_strut_x, v.front_strut_y), (v.front_strut_x, -v.front_strut_y),
           (v.rear_spring_x, v.rear_spring_y), (v.rear_spring_x, -v.rear_spring_y))
    return {"mb": mb, "kinds": kinds, "lever": [(x - xs, y - ys) for x, y in pos], "cg": (v.cg_x - xs, v.cg_y - ys),
            "sensors": {n: (s.x - xs, s.y - ys) for n, s in v.sensors.items()}}


def vehicle(v: VehicleParams, x, zr, constraint: str | None = None) -> tuple[np.ndarray, dict]:
    """(xdot (14,), outputs) of the full vehicle: the 7x7 mass matrix of the Lagrangian assembled and solved."""
    g = vehicle_geometry(v, constraint)
    fr, rr = v.front, v.rear
    x = [float(a) for a in x]
    zr = [float(a) for a in zr]
    locked = constraint is not None
    if locked:
        x[1] = x[2] = x[8] = x[9] = 0.0
    z, p, r, zd, pd, rd = x[0], x[1], x[2], x[7], x[8], x[9]
    # generalised coordinates q = [z, pitch, roll, q_FL, q_FR, q_RL, q_RR]; M q'' = rhs
    M = np.zeros((7, 7))
    rhs = np.zeros(7)
    M[0, 0], M[1, 1], M[2, 2] = g["mb"], v.inertia_pitch, v.inertia_roll
    per = []
    for i in range(4):
        lx, ly = g["lever"][i]
        J = np.zeros(7)
        J[:3] = (1.0, lx, ly)
        zc, zcd = z + lx * p + ly * r, zd + lx * pd + ly * rd
        q, qd = x[3 + i], x[10 + i]
        if g["kinds"][i] == "geometry":
            f = corner_forces(fr, zc, q, qd, zr[i])
            cb, sb = math.cos(f["beta"]), math.sin(f["beta"])
            # unsprung point q: zq = zc + C (sin beta + sin theta0), yq = C cos beta; T = 1/2 mu (zq'^2 + yq'^2)
            Jq = J.copy()
            Jq[3 + i] = fr.C * cb
            Jy = np.zeros(7)
            Jy[3 + i] = -fr.C * sb
            M += fr.mu * (np.outer(Jq, Jq) + np.outer(Jy, Jy))
            # velocity-dependent (centripetal) terms of the unsprung point, and the forces
            rhs[:3] += J[:3] * (fr.mu * fr.C * sb * qd**2 - fr.kt * f["Z"])
            rhs[3 + i] += f["q2"]
            per.append(("g", zc, q, qd, f))
        else:
            G = rr.ks * (q - zc) + rr.cs * (qd - zcd)
            M[3 + i, 3 + i] += rr.mu
            rhs[:3] += J[:3] * G
            rhs[3 + i] += -G - rr.kt * (q - zr[i])
            per.append(("l", zc, q, qd, zcd))
    if locked:  # pitch and roll rows/columns removed
        keep = [0, 3, 4, 5, 6]
        sol = np.linalg.solve(M[np.ix_(keep, keep)], rhs[keep])
        qdd = np.zeros(7)
        qdd[keep] = sol
    else:
        qdd = np.linalg.solve(M, rhs)
    a0, a1, a2 = qdd[:3]
    corners = {}
    for i, name in enumerate(CORNERS):
        lx, ly = g["lever"][i]
        acc = a0 + lx * a1 + ly * a2
        kind, zc, q, qd, extra = per[i]
        if kind == "g":
            corners[name] = corner_outputs(fr, v.kinematics, zc, q, qd, qdd[3 + i], acc, extra)
        else:
            zcd = extra
            corners[name] = {"zs": zc, "theta": 0.0, "theta_dot": 0.0, "theta_ddot": 0.0, "zu": q,
                             "strut_length_change": zc - q, "strut_length_rate": zcd - qd, "d": zc - q,
                             "v": zcd - qd, "camber": 0.0, "caster": 0.0, "kingpin": 0.0, "zs_ddot": acc,
                             "zu_ddot": qdd[3 + i], "tyre_force": rr.kt * (zr[i] - q)}
    sensors = {}
    for sname, s in v.sensors.items():
        if s.quantity == "displacement":
            sensors[sname] = corners[s.corner]["d"]
        elif s.body == "unsprung":
            sensors[sname] = corners[s.corner]["zu_ddot"]
        else:
            lx, ly = g["sensors"][sname]
            sensors[sname] = a0 + lx * a1 + ly * a2
    lxg, lyg = g["cg"]
    out = {"heave": z + lxg * p + lyg * r, "pitch": p, "roll": r, "heave_ddot": a0 + lxg * a1 + lyg * a2,
           "pitch_ddot": a1, "roll_ddot": a2, "heave_sprung_cg": z, "heave_sprung_cg_ddot": a0,
           "corners": corners, "sensors": sensors}
    return np.array(x[7:] + list(qdd)), out



# ----------------------------------------------------------------------------- the Simulator's loop, plainly
class PlainSimulator:
    """``rig_sim.engine.Simulator.step_block``'s arithmetic as a plain per-sample loop over a model object's
    ``derivatives`` / ``outputs`` (numpy) with ``integrator.advance`` (RK4, u linear across the sample): the
    oracle of the compiled loop (tests/unit/test_engine_fastpath.py: equal bit for bit, states and outputs).
    ``model``: "corner" (reads post FL) or "full_vehicle" (all four posts)."""

    def __init__(self, plant, model: str, dt: float = 0.001, substeps: int = 1) -> None:
        self.plant, self.model, self.dt, self.substeps = plant, model, dt, substeps
        self.x = np.zeros(plant.n_states)
        self.up = None

    def step_block(self, zr: np.ndarray) -> tuple[np.ndarray, list[dict]]:
        """States (n_states, n) and the model's output dict of each sample, post displacements ``zr`` (4, n) [m]."""
        from rig_sim.engine.integrator import advance

        n = zr.shape[1]
        states = np.empty((self.plant.n_states, n))
        samples = []
        for k in range(n):
            uk = float(zr[0, k]) if self.model == "corner" else zr[:, k]
            if self.up is not None:
                self.x = advance(self.plant.derivatives, self.x, self.up, uk, self.dt, self.substeps)
            states[:, k] = self.x
            samples.append(self.plant.outputs(self.x, uk))
            self.up = uk
        return states, samples
