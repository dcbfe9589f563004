"""3-D hard points of the front Macpherson corner, consistent with the paper's 2-D geometry (Fig. 6, Eq. 4).

Corner frame (left corner; the right one is its mirror): origin at the control-arm pivot o (fixed to the body),
``x`` rearward, ``y`` outboard, ``z`` up; the whole frame moves up with the body by zs (the paper's corner model
has no body rotation, so no angle depends on zs).

Hard points (all from Table 1 except ``top_mount_x``, see docs/model.md):

* o = (0, 0, 0): control-arm pivot; the arm rotates about the x axis through o (pivot axis assumed
  longitudinal, i.e. no anti-dive inclination, as the 2-D model implies).
* w = (top_mount_x, A cos(alpha), A sin(alpha)): strut top mount (on the body).
* q = (0, C cos(beta), C sin(beta)), beta = theta - theta0: lower ball joint at the arm's end.
* p = (0, B cos(beta), B sin(beta)): the point where the strut line meets the arm (the paper's modified model).

Angles (SuspensionState sign conventions):

* kingpin inclination = atan((q_y - w_y) / (w_z - q_z)), front-view angle of the steering axis w-q, + top inboard;
* caster = atan((w_x - q_x) / (w_z - q_z)), side-view angle of w-q, + top rearward;
* camber = static_camber - (sigma(theta) - sigma(0)), where sigma = atan((p_y - w_y) / (w_z - p_z)) is the
  front-view inclination of the strut line w-p: the knuckle is taken rigid with the strut, so the wheel tilts
  with the strut; + top of the wheel outboard.

With Table 1 data this gives a static kingpin inclination of 11.18 deg, inside the paper's Fig. 7 range
(10.9-11.4 deg), with no tuning; ``top_mount_x`` = 45.4 mm sets the static caster to 4.0 deg (Fig. 7: 3.9-4.1).
"""

from __future__ import annotations

import math

import numpy as np

from rig_sim.errors import ParameterError
from rig_sim.model import corner_eqs as eq
from rig_sim.model.params import CornerParams, KinematicsParams

DEFAULT_CASTER = math.radians(4.0)


def default_kinematics(params: CornerParams, caster: float = DEFAULT_CASTER) -> KinematicsParams:
    """Kinematics data with the top mount placed behind q to give ``caster`` [rad] at theta = 0, zero camber.

    For a batch ``params`` (fields of shape (N,)) ``top_mount_x`` is an array of shape (N,).
    """
    height = params.A * np.sin(params.alpha) + params.C * np.sin(params.theta0)
    x = height * math.tan(caster)
    return KinematicsParams(top_mount_x=float(x) if np.ndim(x) == 0 else x, static_camber=0.0)


class MacphersonKinematics:
    """Camber, caster and kingpin inclination of one front corner as functions of the arm angle theta [rad].

    Works on floats or numpy arrays (theta of shape (N,), params fields floats or shape (N,)).
    """

    def __init__(self, params: CornerParams, kin: KinematicsParams | None = None) -> None:
        self.params = params
        self.kin = kin if kin is not None else default_kinematics(params)
        #: parameter vectors of the compiled corner equations (N or 1, corner_eqs.N_PARAMS)
        self.vectors = corner_vectors(params, self.kin)
        d = self.vectors.T
        pick = (lambda col: d[col].copy()) if self.vectors.shape[0] > 1 else (lambda col: float(d[col][0]))
        self._wx = self.kin.top_mount_x
        self._wy, self._wz, self._sigma0 = pick(eq.P_WY), pick(eq.P_WZ), pick(eq.P_SIGMA0)

    def hard_points(self, theta: float | np.ndarray = 0.0, zs: float | np.ndarray = 0.0) -> dict[str, np.ndarray]:
        """Positions [m] of o, w, p, q in the corner frame (origin at the static pivot position), body at zs."""
        p = self.params
        beta = theta - p.theta0
        o = np.array([0.0 * beta, 0.0 * beta, zs + 0.0 * beta])
        w = np.array([self._wx + 0.0 * beta, self._wy + 0.0 * beta, self._wz + zs + 0.0 * beta])
        pp = np.array([0.0 * beta, p.B * np.cos(beta), p.B * np.sin(beta) + zs])
        q = np.array([0.0 * beta, p.C * np.cos(beta), p.C * np.sin(beta) + zs])
        return {"o": o, "w": w, "p": pp, "q": q}

    def angles(self, theta: float | np.ndarray, zs: float | np.ndarray = 0.0) -> tuple:
        """(camber, caster, kingpin) [rad] at arm angle theta [rad]; zs [m] has no effect (body translates).

        The compiled ``corner_eqs.geometry_angles`` (the outputs use the same function): floats for a float
        theta and one parameter set, else arrays (theta (n,), one set or n sets).
        """
        one = np.ndim(theta) == 0 and self.vectors.shape[0] == 1
        th = np.asarray(theta, dtype=float).reshape(-1)
        n = max(th.size, self.vectors.shape[0])
        if self.vectors.shape[0] > 1 and n != self.vectors.shape[0]:
            raise ParameterError("theta", f"{th.size} values", f"{self.vectors.shape[0]}, one per parameter set")
        out = eq.angles_many(self.vectors, eq.kernel_array(th, (n,)))  # row k, or row 0 of a single set
        if one:
            return float(out[0, 0]), float(out[1, 0]), float(out[2, 0])
        return out[0], out[1], out[2]


def corner_vectors(params: CornerParams, kin: KinematicsParams) -> np.ndarray:
    """Parameter vectors (N or 1, corner_eqs.N_PARAMS) of the compiled corner equations: the raw fields
    (``corner_eqs.RAW_FIELDS``; CornerParams then KinematicsParams) and their derived constants."""
    cols = [np.asarray(getattr(params, f) if hasattr(params, f) else getattr(kin, f), dtype=float).reshape(-1)
            for f in eq.RAW_FIELDS]
    n = max(c.size for c in cols)
    raw = np.ascontiguousarray(np.stack([np.broadcast_to(c, (n,)) for c in cols], axis=1))
    return eq.corner_derive_many(raw)
