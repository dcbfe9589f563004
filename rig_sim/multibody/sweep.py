"""The closed linkage, quasi-statically: loop closure at a given arm angle (Newton on MuJoCo's own kinematics),
the check that the hard points close over the strut travel, the static preloads (virtual work), and the
camber / caster / kingpin curves against wheel travel.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from rig_sim.errors import ParameterError
from rig_sim.multibody.hardpoints import MultibodyParams
from rig_sim.multibody.twin import Twin

LOOP_JOINTS = ("top_x", "top_y", "strut")
CLOSE_TOL = 1e-12  # m: ball-joint gap of a kinematic solution
#: arm angles [rad] over which the loop must close (about +-60 mm at q for C = 0.31 m), unless the strut
#: reaches a stroke limit first
CHECK_RANGE = 0.2


def close_loop(tw: Twin, theta: float, data: mujoco.MjData | None = None, guess: np.ndarray | None = None,
               ) -> np.ndarray | None:
    """qpos with arm angle ``theta`` [rad], zs = 0 and the rod/knuckle joints solving the ball-joint gap to
    ``CLOSE_TOL``; None when Newton does not converge (the loop cannot close there)."""
    m = tw.model
    d = data if data is not None else mujoco.MjData(m)
    idx = [tw.qpos_index(j) for j in LOOP_JOINTS]
    q = np.zeros(m.nq) if guess is None else guess.copy()
    q[tw.qpos_index("theta")] = theta
    q[tw.qpos_index("zs")] = 0.0

    def gap(x: np.ndarray) -> np.ndarray:
        q[idx] = x
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        return d.site("q").xpos - d.site("q_k").xpos

    x = q[idx].copy()
    for _ in range(40):
        r = gap(x)
        if np.linalg.norm(r) < CLOSE_TOL:
            q[idx] = x
            return q
        J = np.empty((3, 3))
        for k in range(3):
            e = np.zeros(3)
            e[k] = 1e-7
            J[:, k] = (gap(x + e) - gap(x - e)) / 2e-7
        if not np.isfinite(J).all() or abs(np.linalg.det(J)) < 1e-12:
            return None
        x = x - np.linalg.solve(J, r)
    return None


def check_closes(tw: Twin, mb: MultibodyParams) -> None:
    """Raise a one-line ``ParameterError`` naming the hard point when the loop does not close at static or over
    +-``CHECK_RANGE`` rad of arm travel (stopping where the strut reaches a stroke limit)."""
    s, w, q, o = (mb.point(n) for n in ("s", "w", "q", "o"))
    for name, a, b in (("s", s, w), ("q", q, o)):
        if np.linalg.norm(a - b) < 0.01:
            raise ParameterError(f"multibody.hard_points.{name}", a.tolist(), f"a point >= 10 mm from "
                                 f"{'w' if name == 's' else 'o'} (the {'strut axis' if name == 's' else 'arm'} "
                                 f"has no length)")
    d = mujoco.MjData(tw.model)
    ref = close_loop(tw, 0.0, d)
    if ref is None or np.max(np.abs(ref)) > 1e-9:
        raise ParameterError("multibody.hard_points.w", w.tolist(), "a top mount on the strut axis through s at "
                             "static (the loop does not close at qpos = 0)")
    k = tw.qpos_index("strut")
    for sign in (1.0, -1.0):
        guess = ref
        for th in np.linspace(0.0, sign * CHECK_RANGE, 41)[1:]:
            sol = close_loop(tw, float(th), d, guess)
            if sol is None:
                raise ParameterError("multibody.hard_points.w", w.tolist(), f"a linkage that closes over the "
                                     f"strut travel: the strut axis cannot reach the top mount at arm angle "
                                     f"{math.degrees(th):+.1f} deg")
            if not -mb.strut_compression <= sol[k] <= mb.strut_extension:
                break
            guess = sol


def _strut_length(tw: Twin, d: mujoco.MjData) -> float:
    opts = tw.info.get("options")
    if opts is not None and opts.strut == "arm_point":
        return float(np.linalg.norm(d.site("w_body").xpos - d.site("p").xpos))
    return float(d.qpos[tw.qpos_index("strut")])


def static_preloads(tw: Twin, h: float = 1e-5) -> tuple[float, float]:
    """(tyre load [N], strut force [N], + pushing) that make qpos = 0 the static equilibrium under gravity:
    virtual work over the closed linkage, dU/dzs = dU/dtheta = 0 (central differences of step h [rad])."""
    m = tw.model
    g = -float(m.opt.gravity[2])
    tyre_site = m.actuator("tyre").trnid[0]
    d = mujoco.MjData(m)
    vals = []
    for th in (h, -h):
        q = close_loop(tw, th, d)
        if q is None:
            raise ParameterError("multibody.hard_points.w", "-", "a loop that closes next to static")
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        vals.append((float(np.dot(m.body_mass, d.xipos[:, 2])), float(d.site_xpos[tyre_site][2]),
                     _strut_length(tw, d)))
    (e1, c1, l1), (e2, c2, l2) = vals
    weight = g * float(np.sum(m.body_mass))
    dmz, dzc, dl = (e1 - e2) / (2 * h), (c1 - c2) / (2 * h), (l1 - l2) / (2 * h)
    return weight, (g * dmz - weight * dzc) / dl


def kinematic_curves(tw: Twin, thetas: np.ndarray, static_camber: float = 0.0) -> dict[str, np.ndarray]:
    """Over arm angles ``thetas`` [rad] (zs = 0): wheel travel (q's vertical displacement) [m], strut length
    change [m], camber (wheel spin axis, + top outboard), caster and kingpin (steering axis w-q) [rad]."""
    m = tw.model
    d = mujoco.MjData(m)
    out = {k: np.empty(len(thetas)) for k in ("travel", "strut", "camber", "caster", "kingpin")}
    guess = None
    order = np.argsort(np.abs(thetas))  # from static outwards, each solution the next guess
    for i in order:
        q = close_loop(tw, float(thetas[i]), d, guess)
        if q is None:
            raise ParameterError("theta", float(thetas[i]), "arm angles where the linkage closes")
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        spin = d.body("knuckle").xmat.reshape(3, 3)[:, 1]
        qk, w = d.site("q_k").xpos, d.site("w_body").xpos
        out["travel"][i] = qk[2] - tw.zq0
        out["strut"][i] = q[tw.qpos_index("strut")]
        out["camber"][i] = static_camber + math.atan2(-spin[2], spin[1])
        out["caster"][i] = math.atan2(w[0] - qk[0], w[2] - qk[2])
        out["kingpin"][i] = math.atan2(qk[1] - w[1], w[2] - qk[2])
        guess = q
    return out
