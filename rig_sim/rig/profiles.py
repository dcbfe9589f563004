"""Per-post commanded displacement, velocity and acceleration for a whole test: ``command_track(spec, vehicle)``.

Time t = k * sample_period, k = 0 .. n-1 (``TestSpec.n_samples``); the profile time is tau = t - start_delay
and every profile is at rest (0) for tau < 0. Post order FL, FR, RL, RR. Deterministic profiles (step, sine,
sweep, bounce) are one signal s(tau) times the mode's post signs (``MODE_SIGNS``); the road profiles
(iso_shaping, iso_psd) have their own post relation (wheelbase delay, left/right coherence) and the drive file
gives every post explicitly, so ``mode`` is ignored for those. Units: m, m/s, m/s^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rig_sim.errors import ParameterError
from rig_sim.layout import POST_LABELS as POSTS
from rig_sim.rig import road
from rig_sim.rig.description import RigParameters, TestSpec

#: Post signs per mode: heave all up; pitch front up / rear down; roll left up / right down; warp diagonal.
MODE_SIGNS = {
    "heave": np.array([1.0, 1.0, 1.0, 1.0]),
    "pitch": np.array([1.0, 1.0, -1.0, -1.0]),
    "roll": np.array([1.0, -1.0, 1.0, -1.0]),
    "warp": np.array([1.0, -1.0, -1.0, 1.0]),
}

#: Peak velocity and acceleration of the quintic (minimum-jerk) ramp of height A over time T: c A / T, c A / T^2.
_QUINTIC_PEAK_VEL = 1.875
_QUINTIC_PEAK_ACC = 10.0 / math.sqrt(3.0)  # 5.7735


@dataclass
class CommandTrack:
    """Commanded motion of the four posts for a whole test.

    t (n,) [s]; displacement, velocity, acceleration (4, n) [m, m/s, m/s^2], rows FL, FR, RL, RR.
    """

    t: np.ndarray
    displacement: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    posts: tuple[str, ...] = POSTS

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.size)


# --------------------------------------------------------------------------------------------- signals s(tau)
def step_rise_time(amplitude: float, rig: RigParameters) -> float:
    """Rise time [s] of the step: the shortest quintic ramp with peak velocity <= ramp_fraction * velocity_limit
    and peak acceleration <= ramp_fraction * acceleration_limit (for 12.5 mm, 1 m/s, 100 m/s^2, 0.5: 46.9 ms)."""
    a = abs(amplitude)
    if a == 0.0:
        return 0.0
    t_v = _QUINTIC_PEAK_VEL * a / (rig.ramp_fraction * rig.velocity_limit)
    t_a = math.sqrt(_QUINTIC_PEAK_ACC * a / (rig.ramp_fraction * rig.acceleration_limit))
    return max(t_v, t_a)


def step_signal(tau: np.ndarray, amplitude: float, rise_time: float):
    """Step (heave test) of height ``amplitude`` [m]: minimum-jerk quintic ramp 10u^3 - 15u^4 + 6u^5, u = tau/T_r,
    over ``rise_time`` T_r [s] from tau = 0, then constant. Continuous displacement, velocity and acceleration."""
    s = np.zeros_like(tau)
    v = np.zeros_like(tau)
    a = np.zeros_like(tau)
    if rise_time <= 0.0:
        s[tau >= 0.0] = amplitude
        return s, v, a
    m = (tau >= 0.0) & (tau < rise_time)
    u = tau[m] / rise_time
    s[m] = amplitude * u**3 * (10.0 - 15.0 * u + 6.0 * u * u)
    v[m] = amplitude / rise_time * 30.0 * u * u * (1.0 - u) ** 2
    a[m] = amplitude / rise_time**2 * 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)
    s[tau >= rise_time] = amplitude
    return s, v, a


def time_envelope(tau: np.ndarray, taper: float):
    """Half-cosine fade-in w(tau): 0 before 0, (1 - cos(pi tau / taper)) / 2 up to ``taper`` [s], then 1.
    Returns w, dw/dtau, d2w/dtau2."""
    return road._envelope(tau, taper)


def _with_envelope(s, ds, d2s, tau, taper):
    w, dw, d2w = time_envelope(tau, taper)
    return w * s, dw * s + w * ds, d2w * s + 2.0 * dw * ds + w * d2s


def sine_signal(tau: np.ndarray, amplitude: float, frequency: float, taper: float):
    """Sine ``amplitude * sin(2 pi f tau)`` for tau >= 0, amplitude faded in over ``taper`` [s]."""
    w = 2.0 * math.pi * frequency
    s = amplitude * np.sin(w * tau)
    ds = amplitude * w * np.cos(w * tau)
    d2s = -(w * w) * s
    return _with_envelope(s, ds, d2s, tau, taper)


def sweep_phase(tau: np.ndarray, f0: float, f1: float, length: float, kind: str):
    """Phase phi(tau) [rad], instantaneous frequency f(tau) [Hz] and df/dtau of a phase-continuous sweep from f0 to
    f1 over ``length`` [s]. log: f = f0 (f1/f0)^(tau/T), phi = 2 pi f0 T (r^(tau/T) - 1) / ln r;
    linear: f = f0 + (f1 - f0) tau / T, phi = 2 pi (f0 tau + (f1 - f0) tau^2 / (2 T))."""
    if kind == "log":
        k = math.log(f1 / f0) / length
        f = f0 * np.exp(k * tau)
        phi = 2.0 * math.pi * f0 * np.expm1(k * tau) / k
        dfdt = k * f
    elif kind == "linear":
        rate = (f1 - f0) / length
        f = f0 + rate * tau
        phi = 2.0 * math.pi * (f0 * tau + 0.5 * rate * tau * tau)
        dfdt = np.full_like(tau, rate)
    else:
        raise ParameterError("sweep_type", kind, "log or linear")
    return phi, f, dfdt


def sweep_signal(tau: np.ndarray, amplitude: float, f0: float, f1: float, length: float, kind: str, taper: float):
    """Swept sine ``amplitude * sin(phi(tau))`` (``sweep_phase``) for 0 <= tau <= length, faded in over ``taper``."""
    tt = np.clip(tau, 0.0, length)
    phi, f, dfdt = sweep_phase(tt, f0, f1, length, kind)
    om = 2.0 * math.pi * f
    s = amplitude * np.sin(phi)
    ds = amplitude * om * np.cos(phi)
    d2s = amplitude * (2.0 * math.pi * dfdt * np.cos(phi) - om * om * np.sin(phi))
    return _with_envelope(s, ds, d2s, tau, taper)


def bounce_signal(tau: np.ndarray, amplitude: float, frequency: float):
    """The paper's bounce pulse (Sec 3.2: 12.5 mm, 0.2 Hz): one raised-cosine period,
    ``amplitude * (1 - cos(2 pi f tau)) / 2`` for 0 <= tau <= 1/f (peak ``amplitude`` at tau = 1/(2f)), 0 after."""
    w = 2.0 * math.pi * frequency
    m = (tau >= 0.0) & (tau <= 1.0 / frequency)
    s = np.where(m, 0.5 * amplitude * (1.0 - np.cos(w * tau)), 0.0)
    ds = np.where(m, 0.5 * amplitude * w * np.sin(w * tau), 0.0)
    d2s = np.where(m, 0.5 * amplitude * w * w * np.cos(w * tau), 0.0)
    return s, ds, d2s


# --------------------------------------------------------------------------------------------- drive file
def load_drive_file(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a drive file: CSV rows ``t, fl, fr, rl, rr`` [s, m] (an optional non-numeric header line), or an RPC III
    ``.drv`` / ``.rsp`` (MDF4, TDMS) with the four posts as channels (``rig_sim.formats.drives``).

    Validated: 5 columns, >= 2 rows, finite, t strictly increasing from t[0] <= 0, |z| <= 1 m, posts at 0 at the
    first row (the rig starts at rest at 0). Returns t (m,), z (4, m).
    """
    p = Path(path)
    if not p.is_file():
        raise ParameterError("drive_file", str(path), "an existing CSV file of t, fl, fr, rl, rr (or .drv/.rsp)")
    from rig_sim.formats import drives  # RPC III / MDF4 / TDMS drives: the posts as channels FL, FR, RL, RR

    if p.suffix.lower() in drives.DRIVE_EXTENSIONS:
        data = drives.read_posts(p)
    else:
        data = _drive_csv_rows(p)
    if data.shape[0] < 2:
        raise ParameterError("drive_file", str(path), "at least 2 rows")
    if not np.all(np.isfinite(data)):
        raise ParameterError("drive_file", str(path), "finite values only")
    t, z = data[:, 0], data[:, 1:].T.copy()
    if np.any(np.diff(t) <= 0.0):
        k = int(np.argmax(np.diff(t) <= 0.0))
        raise ParameterError("drive_file", f"{path}: t[{k + 1}]={t[k + 1]}", "strictly increasing time")
    if t[0] > 0.0:
        raise ParameterError("drive_file", f"{path}: first t={t[0]}", "first time <= 0 s")
    if np.max(np.abs(z)) > 1.0:
        raise ParameterError("drive_file", f"{path}: max |z|={np.max(np.abs(z))}", "|displacement| <= 1 m")
    z0 = np.array([np.interp(0.0, t, row) for row in z])
    if np.max(np.abs(z0)) > 1e-6:
        raise ParameterError("drive_file", f"{path}: z(t=0)={z0.tolist()}", "0 m at t = 0 (posts start at rest)")
    return t, z


def _drive_csv_rows(p: Path) -> np.ndarray:
    """(m, 5) rows of a drive CSV ``t, fl, fr, rl, rr`` (an optional non-numeric header line, # comments)."""
    lines = [ln for ln in p.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    rows = []
    for i, ln in enumerate(lines):
        parts = [c.strip() for c in ln.split(",")]
        try:
            rows.append([float(c) for c in parts])
        except ValueError:
            if i == 0:
                continue  # header
            raise ParameterError("drive_file", f"{p}: line {i + 1}: {ln!r}", "numbers t, fl, fr, rl, rr") from None
        if len(parts) != 5:
            raise ParameterError("drive_file", f"{p}: line {i + 1}: {len(parts)} columns",
                                 "5 columns t, fl, fr, rl, rr")
    return np.array(rows, dtype=float).reshape(-1, 5)


def drive_file_track(tau: np.ndarray, path: str | Path):
    """Drive-file replay: linear interpolation to the sample grid (0 before tau = 0); velocity and acceleration
    by central finite differences. The file must cover the whole test (its last time >= the last tau)."""
    t_file, z_file = load_drive_file(path)
    if t_file[-1] < tau[-1] - 1e-9:
        raise ParameterError("drive_file", f"{path}: ends at t={t_file[-1]} s",
                             f"covers the test: t_end >= {tau[-1]} s")
    disp = np.vstack([np.where(tau >= 0.0, np.interp(tau, t_file, row), 0.0) for row in z_file])
    dt = float(tau[1] - tau[0])
    vel = np.gradient(disp, dt, axis=1)
    acc = np.gradient(vel, dt, axis=1)
    return disp, vel, acc


# --------------------------------------------------------------------------------------------- entry point
def wheelbase_of(vehicle_or_wheelbase) -> float:
    """Wheelbase [m] from a float or a vehicle object (attribute ``wheelbase``, or ``a + b`` CG distances)."""
    if isinstance(vehicle_or_wheelbase, (int, float)):
        wb = float(vehicle_or_wheelbase)
    elif hasattr(vehicle_or_wheelbase, "wheelbase"):
        wb = float(vehicle_or_wheelbase.wheelbase)
    elif hasattr(vehicle_or_wheelbase, "a") and hasattr(vehicle_or_wheelbase, "b"):
        wb = float(vehicle_or_wheelbase.a) + float(vehicle_or_wheelbase.b)
    else:
        raise ParameterError("vehicle", vehicle_or_wheelbase, "a wheelbase [m] or a VehicleParams")
    if not (math.isfinite(wb) and wb > 0.0):
        raise ParameterError("wheelbase", wb, "> 0 m")
    return wb


def command_track(spec: TestSpec, vehicle_or_wheelbase) -> CommandTrack:
    """The commanded displacement, velocity and acceleration of the four posts for the whole test.

    ``vehicle_or_wheelbase``: a ``VehicleParams`` or its wheelbase [m] (the rear posts' road delay); no default,
    the wheelbase is the vehicle's fact (``config/vehicles/``), not this module's.

    Deterministic from the spec: the random roads draw from ``numpy.random.default_rng(spec.seed)``.
    """
    spec.validate()
    rig = spec.rig()
    n = spec.n_samples
    t = np.arange(n) * spec.sample_period
    tau = t - spec.start_delay
    prof = spec.profile
    if prof in ("step", "sine", "sweep", "bounce"):
        if prof == "step":
            s = step_signal(tau, spec.amplitude, step_rise_time(spec.amplitude, rig))
        elif prof == "sine":
            s = sine_signal(tau, spec.amplitude, spec.frequency, rig.taper)
        elif prof == "sweep":
            length = spec.duration - spec.start_delay
            s = sweep_signal(tau, spec.amplitude, spec.frequency, spec.frequency_end, length, spec.sweep_type,
                             rig.taper)
        else:
            s = bounce_signal(tau, spec.amplitude, spec.frequency)
        signs = MODE_SIGNS[spec.mode][:, None]
        disp, vel, acc = (signs * x[None, :] for x in s)
    elif prof in ("iso_shaping", "iso_psd"):
        wb = wheelbase_of(vehicle_or_wheelbase)
        rng = np.random.default_rng(spec.seed)
        taper_len = rig.taper * spec.speed
        if prof == "iso_shaping":
            disp, vel, acc = road.shaping_filter_road(
                tau, spec.road_class, spec.speed, wb, spec.coherence, rng, taper_length=taper_len
            )
        else:
            disp, vel, acc = road.psd_road(
                tau, spec.road_class, spec.speed, wb, spec.coherence, rng,
                n_min=rig.psd_n_min, n_max=rig.psd_n_max, taper_length=taper_len,
            )
    elif prof == "measured":
        from rig_sim.rig import measured  # the format libraries load only for a measured road

        disp, vel, acc = measured.spec_road(tau, spec, wheelbase_of(vehicle_or_wheelbase),
                                            measured.vehicle_tracks(vehicle_or_wheelbase))
    else:
        disp, vel, acc = drive_file_track(tau, spec.drive_file)
    return CommandTrack(t=t, displacement=np.ascontiguousarray(disp), velocity=np.ascontiguousarray(vel),
                        acceleration=np.ascontiguousarray(acc))


def ramp_down(track: CommandTrack, index: int, rig: RigParameters, sample_period: float) -> CommandTrack:
    """The track with everything from sample ``index`` on replaced by a quintic ramp of every post to 0.

    The ramp starts at the command of sample ``index - 1`` (0 before the test), is the shortest quintic
    (minimum-jerk) ramp whose peak velocity and acceleration stay within half the rig's velocity and
    acceleration limits (at least 10 samples), and is followed by 10 servo time constants (1 / (2 pi f_n))
    at 0 so the measured posts settle too. The track never gets longer than it was; samples before
    ``index`` are unchanged. Returns a new track (``track`` is not modified). Units: m, m/s, m/s^2, s.
    """
    if not 0 <= index <= track.n:
        raise ParameterError("index", index, f"a sample index in [0, {track.n}]")
    if index >= track.n:
        return track
    x0 = track.displacement[:, index - 1].copy() if index > 0 else np.zeros(track.displacement.shape[0])
    amp = float(np.max(np.abs(x0)))
    t_ramp = max(_QUINTIC_PEAK_VEL * amp / (0.5 * rig.velocity_limit),
                 math.sqrt(_QUINTIC_PEAK_ACC * amp / (0.5 * rig.acceleration_limit)), 10 * sample_period)
    hold = 10.0 / (2.0 * math.pi * rig.servo_bandwidth)
    n = int(math.ceil((t_ramp + hold) / sample_period)) + 1
    s = np.minimum(np.arange(n) * sample_period / t_ramp, 1.0)
    shape = 1.0 - (10 * s**3 - 15 * s**4 + 6 * s**5)
    dshape = -(30 * s**2 - 60 * s**3 + 30 * s**4) / t_ramp
    ddshape = -(60 * s - 180 * s**2 + 120 * s**3) / t_ramp**2
    end = min(track.n, index + n)
    m = end - index
    disp, vel, acc = (a[:, :end].copy() for a in (track.displacement, track.velocity, track.acceleration))
    disp[:, index:] = x0[:, None] * shape[None, :m]
    vel[:, index:] = x0[:, None] * dshape[None, :m]
    acc[:, index:] = x0[:, None] * ddshape[None, :m]
    return CommandTrack(t=track.t[:end].copy(), displacement=disp, velocity=vel, acceleration=acc, posts=track.posts)
