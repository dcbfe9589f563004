"""Pre-flight check of a test: the posts' stroke, velocity and acceleration peaks against the rig's limits,
before anything moves.

The command track is deterministic (``profiles.command_track``: the same spec and seed give the same samples),
and so is the posts' response to it (``actuator.ActuatorBank``: the servo, or the ideal posts). The check runs
the posts' servo recursion (or the ideal posts) over the whole track with no limit to stop it: its peaks are the
ones the rig will measure (to rounding), and the first sample beyond a limit is the one at which the rig faults.
A test that would breach a limit is refused (:class:`PreflightError`, one line naming the post, the limit, the
peak and the time) unless the user asks to run into the limit; then the breach is stated (``breach_text``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rig_sim.errors import ParameterError
from rig_sim.layout import POST_LABELS as POSTS
from rig_sim.rig.actuator import ServoParams
from rig_sim.rig.description import RigParameters, TestSpec
from rig_sim.rig.profiles import CommandTrack, command_track

__all__ = ["CHOICES", "LIMITS", "OPT_IN_FLAG", "OPT_IN_HELP", "Peak", "Preflight", "PreflightError", "check",
           "check_track", "gate", "require", "servo_response"]

#: the command-line flag of every entry point that runs a test into a limit on purpose, and its help text
OPT_IN_FLAG = "--run-into-limits"
OPT_IN_HELP = ("run the test even if the pre-flight check finds a post beyond a rig limit (the rig then faults "
               "there: stated before the start); without it such a test is refused before anything moves")
#: the rig node's ``preflight`` parameter: refuse such a test (default) or allow it (the opt-in of a node)
CHOICES = ("refuse", "allow")
#: the three limits: (name, unit, RigParameters field)
LIMITS = (("stroke", "m", "stroke_limit"), ("velocity", "m/s", "velocity_limit"),
          ("acceleration", "m/s^2", "acceleration_limit"))


class PreflightError(ParameterError):
    """A test whose posts would breach a rig limit; the message names the post, the limit, the peak and the time."""

    def __init__(self, result: Preflight, opt_in: str = OPT_IN_FLAG) -> None:
        self.result = result
        first = result.first_breach
        assert first is not None
        super().__init__(f"post {first.post} {first.quantity}", f"{first.peak:.4g} {first.unit}",
                         f"at most the limit {first.limit:.4g} {first.unit}")
        self.args = (f"pre-flight: {result.breach_text()}; refused before the posts move (lower the test's "
                     f"amplitude / speed / road class, raise the limit, or run it anyway with {opt_in})",)

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True)
class Peak:
    """One post's peak of one quantity over the test: |value| [unit], its time [s] since the test's first
    sample, the limit [unit], and the time the limit is first exceeded (None: never)."""

    post: str
    quantity: str
    unit: str
    peak: float
    t_peak: float
    limit: float
    t_first_breach: float | None

    @property
    def breached(self) -> bool:
        """True if the limit is exceeded at some sample."""
        return self.t_first_breach is not None

    @property
    def margin(self) -> float:
        """Peak as a fraction of the limit [-] (> 1: breached)."""
        return self.peak / self.limit

    def text(self) -> str:
        """E.g. ``post FL: stroke peak 0.5 m at t=1.250 s exceeds the limit 0.1 m (first at t=0.664 s)``."""
        return (f"post {self.post}: {self.quantity} peak {self.peak:.4g} {self.unit} at t={self.t_peak:.3f} s "
                f"exceeds the limit {self.limit:.4g} {self.unit} (first at t={self.t_first_breach:.3f} s)")


@dataclass(frozen=True)
class Preflight:
    """The 12 peaks (4 posts x stroke, velocity, acceleration) of a test and the posts' model (servo/ideal)."""

    peaks: tuple[Peak, ...]
    actuator: str

    @property
    def breaches(self) -> list[Peak]:
        """The peaks beyond their limit, the earliest first."""
        return sorted((p for p in self.peaks if p.breached), key=lambda p: (p.t_first_breach, POSTS.index(p.post)))

    @property
    def ok(self) -> bool:
        """True if no limit is exceeded."""
        return not self.breaches

    @property
    def first_breach(self) -> Peak | None:
        """The breach the rig would fault on (the earliest), or None."""
        b = self.breaches
        return b[0] if b else None

    def breach_text(self) -> str:
        """One line: the first breach, and how many more there are."""
        b = self.breaches
        if not b:
            return "every peak within the rig's limits"
        more = f"; {len(b) - 1} more peak(s) beyond a limit" if len(b) > 1 else ""
        return b[0].text() + more

    def summary_line(self) -> str:
        """One line: the largest peak of each quantity as a share of its limit."""
        parts = []
        for name, unit, _ in LIMITS:
            p = max((x for x in self.peaks if x.quantity == name), key=lambda x: x.margin)
            parts.append(f"{name} {p.peak:.3g} {unit} ({100 * p.margin:.0f} % of the limit, post {p.post})")
        return f"pre-flight ({self.actuator} posts): " + ", ".join(parts)


#: samples per chunk of the servo recursion's scan: bounds its memory [(2, 4, CHUNK) floats] on a long test
CHUNK = 1 << 16


def _power_table(phi: np.ndarray, count: int) -> np.ndarray:
    """(count, 2, 2): Phi^1 .. Phi^count, by doubling (log2 ``count`` vectorised products)."""
    out = np.empty((count, 2, 2))
    out[0] = phi
    m = 1
    while m < count:
        k = min(m, count - m)
        out[m:m + k] = out[:k] @ out[m - 1]  # Phi^(m+j+1) = Phi^(j+1) Phi^m
        m += k
    return out


def _affine_scan(phi: np.ndarray, v: np.ndarray) -> np.ndarray:
    """w_k = Phi w_{k-1} + v_k with w_{-1} = 0, for v (2, p, n): w (2, p, n).

    Within a chunk, a Hillis-Steele scan (after step j every w_k holds its last 2^j inputs, each step one
    vectorised product with Phi^(2^j)); from chunk to chunk the state carries by the power table. The sum of the
    recursion in another order: equal to it to rounding (tests/unit/test_preflight.py), and numpy alone, without
    scipy.signal's import (a second of CPU at every rig node start)."""
    n = v.shape[2]
    c = max(min(CHUNK, n), 1)
    powers = _power_table(phi, c)
    w = np.empty_like(v)
    carry = np.zeros(v.shape[:2])
    for s0 in range(0, n, c):
        s = v[:, :, s0:s0 + c].copy()
        m, p = 1, phi
        while m < s.shape[2]:
            a, b = s[0, :, :-m], s[1, :, :-m]  # both rows from the previous step's values
            s[0, :, m:], s[1, :, m:] = (s[0, :, m:] + (p[0, 0] * a + p[0, 1] * b),
                                        s[1, :, m:] + (p[1, 0] * a + p[1, 1] * b))
            p = p @ p
            m *= 2
        s += (powers[:s.shape[2]] @ carry).transpose(1, 2, 0)  # + Phi^(r+1) w_(s0-1)
        w[:, :, s0:s0 + c] = s
        carry = s[:, :, -1]
    return w


def servo_response(u: np.ndarray, servo: ServoParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Measured displacement, velocity, acceleration (4, n) [m, m/s, m/s^2] of posts at rest at 0 driven by the
    commanded displacements ``u`` (4, n) [m]: the recursion of ``ActuatorBank.step_block`` (x_k = Phi x_{k-1} +
    G0 u_{k-1} + G1 (u_k - u_{k-1}), x_0 = 0) over the whole track at once as a vectorised scan -- the same numbers
    to rounding (tests/unit/test_preflight.py), in milliseconds where the bank's per-sample loop takes seconds on a
    long test. Ideal posts: the commands themselves (their velocity and acceleration are the caller's)."""
    phi, g0, g1 = servo.discrete()
    u = np.asarray(u, dtype=float)
    n = u.shape[1]
    if not n:
        x = np.zeros((2, 4, 0))
    else:
        # w_k = x_k - G1 u_k obeys w_k = Phi w_{k-1} + B u_{k-1}, B = Phi G1 + G0 - G1; from x_0 = 0, w_0 = -G1 u_0
        b = phi @ g1 + g0 - g1
        v = np.empty((2, 4, n))
        v[:, :, 0] = -g1[:, None] * u[None, :, 0]
        v[:, :, 1:] = b[:, None, None] * u[None, :, :-1]
        x = _affine_scan(phi, v) + g1[:, None, None] * u[None]
        x[:, :, 0] = 0.0  # the rest state at sample 0, whatever the first command
    wn = 2.0 * np.pi * servo.bandwidth
    acc = wn * wn * (u - x[0]) - 2.0 * servo.damping * wn * x[1]
    return x[0], x[1], acc


def check_track(track: CommandTrack, rig: RigParameters, sample_period: float) -> Preflight:
    """The peaks of the posts driven by ``track`` on the rig ``rig`` over the whole test (no limit stops it)."""
    servo = ServoParams.from_rig(rig, sample_period)
    if servo.actuator == "ideal":
        series = (track.displacement, track.velocity, track.acceleration)
    else:
        series = servo_response(np.asarray(track.displacement, dtype=float), servo)
    peaks = []
    for (name, unit, attr), x in zip(LIMITS, series):
        limit = float(getattr(rig, attr))
        ax = np.abs(x)
        for j, post in enumerate(POSTS):
            k = int(np.argmax(ax[j])) if ax.shape[1] else 0
            over = ax[j] > limit
            first = float(int(np.argmax(over)) * sample_period) if over.any() else None
            peaks.append(Peak(post, name, unit, float(ax[j, k]) if ax.shape[1] else 0.0, k * sample_period, limit,
                              first))
    return Preflight(tuple(peaks), rig.actuator)


def check(spec: TestSpec, vehicle_or_wheelbase: object) -> Preflight:
    """Pre-flight of the test ``spec`` (``vehicle_or_wheelbase``: the wheelbase delays the rear road posts)."""
    return check_track(command_track(spec, vehicle_or_wheelbase), spec.rig(), spec.sample_period)


def require(spec: TestSpec, vehicle_or_wheelbase: object, run_into_limits: bool = False) -> Preflight:
    """:func:`check`, raising :class:`PreflightError` on a breach unless ``run_into_limits`` (then the caller
    states ``result.breach_text()``)."""
    result = check(spec, vehicle_or_wheelbase)
    if not result.ok and not run_into_limits:
        raise PreflightError(result)
    return result


def gate(spec: TestSpec, vehicle_or_wheelbase: object, run_into_limits: bool,
         log: Callable[[str], object]) -> Preflight:
    """The entry points' pre-flight: :func:`require`, and with ``run_into_limits`` a breach stated through ``log``
    before the test starts (``log`` gets one line)."""
    result = require(spec, vehicle_or_wheelbase, run_into_limits)
    if not result.ok:
        log(f"pre-flight: running into the limit on purpose ({OPT_IN_FLAG}): {result.breach_text()}; the rig "
            f"faults there")
    return result
