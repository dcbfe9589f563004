"""The rig's four posts: a 2nd-order servo each, with stroke, velocity and acceleration limits.

Servo: y'' = omega_n^2 (u - y) - 2 zeta omega_n y', omega_n = 2 pi * bandwidth [Hz], u the commanded
displacement linearly interpolated between samples (first-order hold). Discretised exactly (matrix exponential
of the FOH-augmented system) at the sample period, so the result does not depend on the block size.
The measured acceleration at a sample is the servo's y'' there.

A limit breach (|displacement| > stroke, |velocity| > velocity limit, |acceleration| > acceleration limit, all
measured) is a fault: the sample gets the limit's flag bit plus FLAG_FAULT (bits of ``PostBlock.msg``), the
block ends at that sample, ``ActuatorBlock.fault`` says which post and limit, and the bank refuses to go on
until ``reset()``. Nothing is ever clipped.

Ideal posts (``RigParameters.actuator = "ideal"``, ``ServoParams.actuator``): the same bank, limits and flags,
but the measured displacement, velocity and acceleration are the commanded ones -- the road at the tyre, as in
the paper's model (no servo between the road and the tyre). Chosen per test and recorded in its description
(``parameters_yaml``), so ``run_test`` and ``run_batch`` need no special case.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig_sim.errors import ParameterError, one_of
from rig_sim.layout import POST_LABELS
from rig_sim.rig.description import ACTUATORS, RigParameters

FLAG_NONE = 0
FLAG_STROKE_LIMIT = 1
FLAG_VELOCITY_LIMIT = 2
FLAG_ACCELERATION_LIMIT = 4
FLAG_FAULT = 128


def _require_positive(obj: object, group: str, names: tuple[str, ...]) -> None:
    """ParameterError naming ``group.name`` unless each field ``name`` of ``obj`` is a finite number > 0."""
    for name in names:
        v = getattr(obj, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
            raise ParameterError(f"{group}.{name}", v, "a finite number > 0")


@dataclass(frozen=True)
class ActuatorLimits:
    """Post limits: stroke [m] (|displacement| from mid-stroke), velocity [m/s], acceleration [m/s^2]."""

    stroke: float = RigParameters.stroke_limit
    velocity: float = RigParameters.velocity_limit
    acceleration: float = RigParameters.acceleration_limit

    def __post_init__(self) -> None:
        _require_positive(self, "limits", ("stroke", "velocity", "acceleration"))

    @classmethod
    def from_rig(cls, rig: RigParameters) -> ActuatorLimits:
        """The limits of ``RigParameters``."""
        return cls(rig.stroke_limit, rig.velocity_limit, rig.acceleration_limit)


@dataclass(frozen=True)
class ServoParams:
    """Post servo: ``bandwidth`` [Hz] natural frequency, ``damping`` [-] ratio, ``sample_period`` [s];
    ``actuator`` ``servo`` (this servo) or ``ideal`` (measured = commanded motion, see the module doc)."""

    bandwidth: float = RigParameters.servo_bandwidth
    damping: float = RigParameters.servo_damping
    sample_period: float = 0.001
    actuator: str = RigParameters.actuator

    def __post_init__(self) -> None:
        _require_positive(self, "servo", ("bandwidth", "damping", "sample_period"))
        if self.bandwidth >= 0.5 / self.sample_period:
            raise ParameterError("servo.bandwidth", self.bandwidth, f"< Nyquist {0.5 / self.sample_period} Hz")
        if self.actuator not in ACTUATORS:
            raise ParameterError("servo.actuator", self.actuator, one_of(list(ACTUATORS)))

    @classmethod
    def from_rig(cls, rig: RigParameters, sample_period: float) -> ServoParams:
        """The servo of ``RigParameters`` at ``sample_period`` [s] (``rig.actuator`` servo or ideal)."""
        return cls(rig.servo_bandwidth, rig.servo_damping, sample_period, rig.actuator)

    def discrete(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact FOH discretisation: x_k = Phi x_{k-1} + G0 u_{k-1} + G1 (u_k - u_{k-1}), x = [y, y'].

        From expm([[A, B, 0], [0, 0, 1/h], [0, 0, 0]] h) of the input-ramp-augmented system.
        """
        # imported here: scipy.linalg costs ~0.3 s of CPU to import, and most processes that name a servo (ctl,
        # the rig's parameter table, every --help) never discretise one
        from scipy.linalg import expm

        wn = 2.0 * math.pi * self.bandwidth
        h = self.sample_period
        m = np.zeros((4, 4))
        m[0, 1] = 1.0
        m[1, 0] = -wn * wn
        m[1, 1] = -2.0 * self.damping * wn
        m[1, 2] = wn * wn
        m[2, 3] = 1.0 / h
        e = expm(m * h)
        return e[:2, :2].copy(), e[:2, 2].copy(), e[:2, 3].copy()


@dataclass(frozen=True)
class ActuatorFault:
    """A limit breach: post ("FL".."RR"), limit ("stroke"/"velocity"/"acceleration"), measured value, limit
    value, time t [s] and sample index."""

    post: str
    limit: str
    value: float
    limit_value: float
    t: float
    index: int

    @property
    def reason(self) -> str:
        """E.g. ``"post FL: velocity 1.2 m/s exceeds limit 1.0 m/s at t=0.512 s"``."""
        unit = {"stroke": "m", "velocity": "m/s", "acceleration": "m/s^2"}[self.limit]
        return (f"post {self.post}: {self.limit} {abs(self.value):.4g} {unit} exceeds limit "
                f"{self.limit_value:.4g} {unit} at t={self.t:.3f} s")


@dataclass
class ActuatorBlock:
    """A block of consecutive samples of the four posts (rows FL, FR, RL, RR), as in ``ActuatorState.msg``.

    ``count`` may be shorter than the commanded block when a fault ended it (``fault`` is then set).
    """

    first_index: int
    sample_period: float
    command_displacement: np.ndarray
    command_velocity: np.ndarray
    command_acceleration: np.ndarray
    displacement: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    flags: np.ndarray
    fault: ActuatorFault | None = None

    @property
    def count(self) -> int:
        """Samples in the block."""
        return int(self.displacement.shape[1])

    @property
    def t(self) -> np.ndarray:
        """Sample times [s] since the test started."""
        return (self.first_index + np.arange(self.count)) * self.sample_period


class ActuatorBank:
    """The four posts. ``reset()``, then ``step_block`` block after block; state carries across blocks."""

    def __init__(self, limits: ActuatorLimits | None = None, servo: ServoParams | None = None) -> None:
        self.limits = limits or ActuatorLimits()
        self.servo = servo or ServoParams()
        self._phi, self._g0, self._g1 = self.servo.discrete()
        self.reset()

    def reset(self, displacement: np.ndarray | None = None) -> None:
        """Posts at rest at ``displacement`` (4,) [m] (default 0); the next sample is index 0."""
        self._y = np.zeros(4) if displacement is None else np.array(displacement, dtype=float).reshape(4)
        self._v = np.zeros(4)
        self._u_prev: np.ndarray | None = None
        self.index = 0
        self.fault: ActuatorFault | None = None

    def step_block(
        self,
        cmd_disp: np.ndarray,
        cmd_vel: np.ndarray | None = None,
        cmd_acc: np.ndarray | None = None,
    ) -> ActuatorBlock:
        """Advance the posts through the commanded samples ``cmd_disp`` (4, n) [m] (velocity/acceleration commands
        (4, n) are passed through to the block for publishing; zeros if omitted).

        Sample 0 after ``reset()`` is the rest state; sample k >= 1 is the exact servo response over
        [k-1, k]. Stops at the first limit breach (see module doc).
        """
        if self.fault is not None:
            raise RuntimeError(f"actuator bank in fault ({self.fault.reason}): reset() first")
        u = np.asarray(cmd_disp, dtype=float)
        if u.ndim != 2 or u.shape[0] != 4:
            raise ParameterError("cmd_disp", getattr(u, "shape", u), "an array of shape (4, n)")
        n = u.shape[1]
        if not np.all(np.isfinite(u)):
            raise ParameterError("cmd_disp", "non-finite", "finite displacements")
        cv = np.zeros_like(u) if cmd_vel is None else np.asarray(cmd_vel, dtype=float)
        ca = np.zeros_like(u) if cmd_acc is None else np.asarray(cmd_acc, dtype=float)
        if self.servo.actuator == "ideal":  # the road at the tyre: measured = commanded
            return self._finish_block(u, cv, ca, u.copy(), cv.copy(), ca.copy())
        p00, p01, p10, p11 = (float(self._phi[i, j]) for i in (0, 1) for j in (0, 1))
        g00, g01 = float(self._g0[0]), float(self._g0[1])
        g10, g11 = float(self._g1[0]), float(self._g1[1])
        wn = 2.0 * math.pi * self.servo.bandwidth
        wn2, c2 = wn * wn, 2.0 * self.servo.damping * wn
        # The recursion on plain floats, post by post (numpy's per-call overhead dominates a (4,) state): the
        # operations of a numpy step over all four posts, element by element in the same order, so the same
        # bits. Then the measured acceleration and the limits over the whole block at once; a breach ends the
        # block at its first sample (the samples after it are computed and dropped, nothing is clipped).
        up = None if self._u_prev is None else self._u_prev.tolist()
        rows_y, rows_v = [], []
        for j, (y, v, uj) in enumerate(zip(self._y.tolist(), self._v.tolist(), u.tolist())):
            yj, vj = [], []
            if up is None:
                seq, prev = uj[1:], (uj[0] if n else 0.0)
                if n:
                    yj.append(y)
                    vj.append(v)
            else:
                seq, prev = uj, up[j]
            for uk in seq:
                du = uk - prev
                y, v = p00 * y + p01 * v + g00 * prev + g10 * du, p10 * y + p11 * v + g01 * prev + g11 * du
                yj.append(y)
                vj.append(v)
                prev = uk
            rows_y.append(yj)
            rows_v.append(vj)
        ys = np.array(rows_y, dtype=float).reshape(4, n)
        vs = np.array(rows_v, dtype=float).reshape(4, n)
        acs = wn2 * (u - ys) - c2 * vs
        return self._finish_block(u, cv, ca, ys, vs, acs)

    def _finish_block(self, u: np.ndarray, cv: np.ndarray, ca: np.ndarray, ys: np.ndarray, vs: np.ndarray,
                      acs: np.ndarray) -> ActuatorBlock:
        """Limits over the measured block (4, n) [m, m/s, m/s^2]; the block ends at the first breach."""
        n = u.shape[1]
        lim = self.limits
        flags = np.zeros((4, n), dtype=np.uint8)
        fault = None
        count = n
        f = ((np.abs(ys) > lim.stroke) * FLAG_STROKE_LIMIT + (np.abs(vs) > lim.velocity) * FLAG_VELOCITY_LIMIT
             + (np.abs(acs) > lim.acceleration) * FLAG_ACCELERATION_LIMIT)
        breach = f.any(axis=0)
        if breach.any():
            k = int(np.argmax(breach))
            fk = f[:, k]
            idx = self.index + k
            p = int(np.argmax(fk > 0))
            fp = int(fk[p])
            if fp & FLAG_STROKE_LIMIT:
                name, val, lv = "stroke", ys[p, k], lim.stroke
            elif fp & FLAG_VELOCITY_LIMIT:
                name, val, lv = "velocity", vs[p, k], lim.velocity
            else:
                name, val, lv = "acceleration", acs[p, k], lim.acceleration
            fault = ActuatorFault(POST_LABELS[p], name, float(val), float(lv), idx * self.servo.sample_period, idx)
            flags[:, k] = np.where(fk > 0, fk | FLAG_FAULT, 0).astype(np.uint8)  # the breaching posts
            count = k + 1
        if count:
            y, v, up = ys[:, count - 1].copy(), vs[:, count - 1].copy(), u[:, count - 1].copy()
        else:
            y, v, up = self._y, self._v, self._u_prev
        block = ActuatorBlock(
            first_index=self.index,
            sample_period=self.servo.sample_period,
            command_displacement=u[:, :count].copy(),
            command_velocity=cv[:, :count].copy(),
            command_acceleration=ca[:, :count].copy(),
            displacement=ys[:, :count].copy() if count < n else ys,
            velocity=vs[:, :count].copy() if count < n else vs,
            acceleration=acs[:, :count].copy() if count < n else acs,
            flags=flags[:, :count].copy() if count < n else flags,
            fault=fault,
        )
        self._y, self._v, self._u_prev = y, v, up
        self.index += count
        self.fault = fault
        return block
