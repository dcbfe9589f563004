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

from rig_sim.model.params import CornerParams, KinematicsParams

DEFAULT_CASTER = math.radians(4.0)


def elementwise(f, *arrays) -> np.ndarray:
    """``f`` (a scalar ``math`` function) applied element by element to 1-D float arrays.

    Used instead of the numpy ufunc (np.cos, np.arctan2, ...) for time series of one parameter set: numpy's
    float64 transcendentals take SIMD code paths (AVX-512 here) whose last bit can depend on the array length
    and on the element's position, and differ from libm; ``math`` gives every sample exactly the value of the
    scalar, one-sample path, so a result never depends on how samples are grouped into blocks.
    """
    if len(arrays) == 1:
        a = arrays[0]
        return np.fromiter(map(f, a.tolist()), float, a.size)
    return np.fromiter(map(f, *(a.tolist() for a in arrays)), float, arrays[0].size)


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
        A, alpha = params.A, params.alpha
        self._wx = self.kin.top_mount_x
        self._wy = A * np.cos(alpha)
        self._wz = A * np.sin(alpha)
        th0 = params.theta0
        self._sigma0 = np.arctan2(params.B * np.cos(th0) - self._wy, self._wz + params.B * np.sin(th0))
        if np.ndim(self._sigma0) == 0:
            self._wy, self._wz, self._sigma0 = float(self._wy), float(self._wz), float(self._sigma0)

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
        """(camber, caster, kingpin) [rad] at arm angle theta [rad]; zs [m] has no effect (body translates)."""
        p = self.params
        if np.ndim(theta) == 0 and np.ndim(p.C) == 0:
            beta = float(theta) - float(p.theta0)
            cb, sb = math.cos(beta), math.sin(beta)
            qy, qz = p.C * cb, p.C * sb
            dz = self._wz - qz
            kingpin = math.atan2(qy - self._wy, dz)
            caster = math.atan2(self._wx, dz)
            sigma = math.atan2(p.B * cb - self._wy, self._wz - p.B * sb)
            camber = self.kin.static_camber - (sigma - self._sigma0)
            return camber, caster, kingpin
        if np.ndim(p.C) == 0 and np.ndim(theta) == 1:  # a time series of one corner: libm, as the scalar path
            beta = np.asarray(theta, dtype=float) - float(p.theta0)
            return self._angles_cs(elementwise(math.cos, beta), elementwise(math.sin, beta))
        beta = np.asarray(theta) - p.theta0
        cb, sb = np.cos(beta), np.sin(beta)
        dz = self._wz - p.C * sb
        kingpin = np.arctan2(p.C * cb - self._wy, dz)
        caster = np.arctan2(self._wx + 0.0 * dz, dz)
        sigma = np.arctan2(p.B * cb - self._wy, self._wz - p.B * sb)
        camber = self.kin.static_camber - (sigma - self._sigma0)
        return camber, caster, kingpin

    def _angles_cs(self, cb: np.ndarray, sb: np.ndarray) -> tuple:
        """(camber, caster, kingpin) of a time series from cos/sin(beta) (n,), scalar params: the scalar path's
        operations element by element (``elementwise`` atan2), so bit for bit the one-sample result."""
        p = self.params
        C, B = float(p.C), float(p.B)
        dz = self._wz - C * sb
        kingpin = elementwise(math.atan2, C * cb - self._wy, dz)
        caster = elementwise(math.atan2, np.full(cb.size, float(self._wx)), dz)
        sigma = elementwise(math.atan2, B * cb - self._wy, self._wz - B * sb)
        camber = self.kin.static_camber - (sigma - self._sigma0)
        return camber, caster, kingpin
