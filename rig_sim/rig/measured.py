"""Measured roads: longitudinal profiles per wheel track in the distance domain, driven at a speed or along a
speed profile (``profile: measured``, ``road_file:``).

Files (``load_profile``): a distance-domain CSV (``x [m], left [m], right [m]`` or one track ``x [m], z [mm]``,
optional ``v [m/s]`` / ``speed [km/h]`` speed-vs-distance column; units in the header, converted to SI) or an
ASAM OpenCRG road (``.crg``: the wheel paths at +-track/2 of each axle, from the vehicle's ``track_front`` and
``track_rear``). Tracks to posts: one track -> all four posts; two tracks -> left posts the left track, right
posts the right one (``road_tracks: left_right``), or one of them on all four (``left`` / ``right``).

Driving (``measured_road``), in this order:
1. tyre enveloping (``tyre_contact_length`` L > 0): the fixed-footprint model, the tyre follows the mean road
   height over its contact patch, a centred moving average of length L (gain |sin(pi n L) / (pi n L)|, first
   zero at n = 1/L cycles/m);
2. anti-aliasing: a zero-phase Butterworth low-pass (order 4 applied forward and backward) at 0.8 x the spatial
   Nyquist frequency of the rig samples at the highest speed, 1 / (2 v_max dt), when the road holds shorter
   wavelengths than that;
3. resampling: a cubic spline z(x) of each track (displacement, slope and curvature exact), at the distance
   s(t) of each post: front s = x(tau), rear s = x(tau) - wheelbase (x(tau) = v tau at a constant speed; along a
   speed profile v(x), linear between the file's rows, x(tau) is the exact inverse of tau(x) = int dx / v);
   post velocity = z' ds/dt, acceleration = z'' (ds/dt)^2 + z' d2s/dt2;
4. the mean of all tracks is removed (one constant: the left/right cross level stays) and the road is faded in
   over ``taper`` x the starting speed metres (as the ISO roads), so every post starts at rest at 0.

The road's ISO 8608 class is estimated from its displacement PSD (``iso_class``: Welch, fit of
Gd(n) = Gd(n0) (n / n0)^-2 at n0 = 0.1 cycles/m) so the user sees what the road is.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import signal
from scipy.interpolate import CubicSpline
from scipy.ndimage import uniform_filter1d

from rig_sim.errors import ParameterError, one_of
from rig_sim.formats import FormatWarning, crg, csvfile, si_unit
from rig_sim.layout import POST_LABELS
from rig_sim.rig import road
from rig_sim.rig.description import ROAD_CLASSES, ROAD_TRACKS, TestSpec

#: anti-alias cut-off as a fraction of the rig samples' spatial Nyquist frequency 1 / (2 v_max dt)
ANTI_ALIAS_FRACTION = 0.8
_SPEED_NAMES = ("v", "speed")
_UNIFORM_TOL = 1e-6  # relative spread of the distance step still taken as uniform


@dataclass(frozen=True)
class RoadProfile:
    """A measured road: ``x`` (m,) [m] distance from the first row, uniform; ``z`` (k, m) [m] elevation of each
    track; ``track_names`` (k,); ``post_track`` the track of posts FL, FR, RL, RR; ``speed`` (m,) [m/s] along x
    (None: the test's constant speed); ``source`` the file."""

    x: np.ndarray
    z: np.ndarray
    track_names: tuple[str, ...]
    post_track: tuple[int, int, int, int]
    speed: np.ndarray | None = None
    source: str = ""

    @property
    def dx(self) -> float:
        """Distance step [m]."""
        return float(self.x[1] - self.x[0])

    @property
    def length(self) -> float:
        """Length of the profile [m]."""
        return float(self.x[-1] - self.x[0])


def vehicle_tracks(vehicle) -> tuple[float, float] | None:
    """(front, rear) track width [m] of a vehicle object (``track_front``, ``track_rear``), None for a bare
    wheelbase."""
    if hasattr(vehicle, "track_front") and hasattr(vehicle, "track_rear"):
        return float(vehicle.track_front), float(vehicle.track_rear)
    return None


def load_profile(path: str | os.PathLike, tracks: tuple[float, float] | None = None,
                 road_tracks: str = "left_right") -> RoadProfile:
    """Read a measured road (``.csv`` distance domain or ``.crg``); ``tracks`` (front, rear) [m] place the wheel
    paths on a CRG road; ``road_tracks`` assigns two tracks to the posts (see the module doc)."""
    if road_tracks not in ROAD_TRACKS:
        raise ParameterError("road_tracks", road_tracks, one_of(list(ROAD_TRACKS)))
    p = Path(path)
    if p.suffix.lower() == ".crg":
        return _load_crg(p, tracks, road_tracks)
    if p.suffix.lower() == ".csv":
        return _load_csv(p, road_tracks)
    raise ParameterError("road_file", str(path), "a distance-domain .csv or an OpenCRG .crg file")


def _assign(names: tuple[str, ...], road_tracks: str) -> tuple[int, int, int, int]:
    """Post -> track index for a CSV's tracks (one on all four, or left/right)."""
    if len(names) == 1:
        return (0, 0, 0, 0)
    left, right = names.index("left"), names.index("right")
    if road_tracks == "left":
        return (left,) * 4
    if road_tracks == "right":
        return (right,) * 4
    return (left, right, left, right)


def _load_csv(p: Path, road_tracks: str) -> RoadProfile:
    names, units, values = csvfile.read_table(p, "road_file")
    what = f"road_file {p}"
    if names[0] != "x":
        raise ParameterError(f"{what}: first column", names[0], "distance 'x [m]'")
    x = values[:, 0] * _factor(units[0], "m", f"{what}: column x")
    steps = np.diff(x)
    if np.any(steps <= 0.0):
        k = int(np.argmax(steps <= 0.0))
        raise ParameterError(f"{what}: x step at data row {k + 2}", f"{steps[k]:.6g} m", "strictly increasing distance")
    speed = None
    track_cols, track_names = [], []
    for j, (name, unit) in enumerate(zip(names[1:], units[1:]), start=1):
        if name in _SPEED_NAMES:
            speed = values[:, j] * _factor(unit, "m/s", f"{what}: column {name}")
        else:
            track_cols.append(values[:, j] * _factor(unit, "m", f"{what}: column {name}"))
            track_names.append(name)
    if len(track_cols) not in (1, 2) or (len(track_cols) == 2 and set(track_names) != {"left", "right"}):
        raise ParameterError(f"{what}: tracks", track_names, "one track column, or 'left' and 'right'")
    z = np.vstack(track_cols)
    if speed is not None and not np.all(speed > 0.0):
        k = int(np.argmax(~(speed > 0.0)))
        raise ParameterError(f"{what}: speed at data row {k + 1}", f"{speed[k]:.6g} m/s", "> 0 m/s on every row")
    x, z, speed = _uniform(x - x[0], z, speed, p)
    names_t = tuple(track_names)
    return RoadProfile(x, z, names_t, _assign(names_t, road_tracks), speed, str(p))


def _factor(unit: str, si: str, what: str) -> float:
    got, factor = si_unit(unit, what)
    if got != si:
        raise ParameterError(f"unit of {what}", unit, f"a unit of {si}")
    return factor


def _uniform(x: np.ndarray, z: np.ndarray, speed: np.ndarray | None, p: Path):
    """The profile on a uniform distance grid: as it is when uniform, else linearly resampled at the median step
    (stated with a FormatWarning)."""
    steps = np.diff(x)
    step = float(np.median(steps))
    if np.max(np.abs(steps - step)) <= _UNIFORM_TOL * step:
        return x, z, speed
    n = int(math.floor(x[-1] / step + 1e-9)) + 1
    xu = np.arange(n) * step
    warnings.warn(FormatWarning(f"{p}: distance steps {steps.min():.6g}..{steps.max():.6g} m resampled to a "
                                f"uniform {step:.6g} m (linear)"), stacklevel=3)
    zu = np.vstack([np.interp(xu, x, row) for row in z])
    return xu, zu, None if speed is None else np.interp(xu, x, speed)


def _load_crg(p: Path, tracks: tuple[float, float] | None, road_tracks: str) -> RoadProfile:
    if tracks is None:
        raise ParameterError("road_file", f"{p}: an OpenCRG road", "a vehicle with track_front / track_rear "
                             "(the wheel paths), not only a wheelbase")
    tf, tr = tracks
    v = np.array([tf / 2, -tf / 2, tr / 2, -tr / 2])  # FL, FR, RL, RR wheel paths (+ left)
    x, z = crg.long_sections(p, v)
    if road_tracks == "left":
        post = (0, 0, 2, 2)
    elif road_tracks == "right":
        post = (1, 1, 3, 3)
    else:
        post = (0, 1, 2, 3)
    names = tuple(f"{post_name} path v={vk:+.3f} m" for post_name, vk in zip(POST_LABELS, v))
    return RoadProfile(x, z, names, post, None, str(p))


# --------------------------------------------------------------------------------------------- filters
def envelope_tyre(z: np.ndarray, dx: float, contact_length: float) -> np.ndarray:
    """The fixed-footprint tyre: a centred moving average of ``contact_length`` [m] (odd number of samples,
    ends held at the edge value); unchanged for a length shorter than 2 steps."""
    if contact_length < 0.0 or not math.isfinite(contact_length):
        raise ParameterError("tyre_contact_length", contact_length, ">= 0 m")
    half = int(round(contact_length / dx / 2.0))
    if half < 1:
        return z
    return uniform_filter1d(z, size=2 * half + 1, axis=-1, mode="nearest")


def anti_alias(z: np.ndarray, dx: float, v_max: float, dt: float) -> np.ndarray:
    """Zero-phase Butterworth low-pass of the profile at ``ANTI_ALIAS_FRACTION`` / (2 v_max dt) cycles/m, the
    rig samples' spatial Nyquist frequency at the highest speed; unchanged when the road is coarser than that."""
    n_cut = ANTI_ALIAS_FRACTION / (2.0 * v_max * dt)
    n_road = 0.5 / dx
    if n_cut >= n_road:
        return z
    sos = signal.butter(4, n_cut / n_road, output="sos")
    return signal.sosfiltfilt(sos, z, axis=-1)


# --------------------------------------------------------------------------------------------- time <-> distance
def _row_times(x: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row interval of a speed profile linear in distance: its gradient a = dv/dx [1/s], whether a is
    negligible (constant speed: dx / v), and the time [s] the axle reaches each row, from 0."""
    dxs = np.diff(x)
    grad = np.diff(speed) / dxs
    flat = np.abs(grad) * dxs < 1e-9 * speed[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        seg = np.where(flat, dxs / speed[:-1], np.log(speed[1:] / speed[:-1]) / grad)
    return grad, flat, np.concatenate([[0.0], np.cumsum(seg)])


def distance_of_time(tau: np.ndarray, x: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                                     np.ndarray]:
    """Front-axle distance x(tau) [m], speed [m/s] and acceleration [m/s^2] along a speed profile ``speed``(x)
    linear between the rows of ``x``, exactly: on a row interval v = v_i + a (x - x_i), tau(x) - tau_i =
    ln(v / v_i) / a, so x(tau) = x_i + v_i (exp(a (tau - tau_i)) - 1) / a and dv/dtau = a v.
    tau < 0 (before the road) is at x = v_0 tau with the first speed."""
    grad, flat, t_row = _row_times(x, speed)
    tt = np.maximum(tau, 0.0)
    i = np.clip(np.searchsorted(t_row, tt, side="right") - 1, 0, x.size - 2)
    a, v0, h, fl = grad[i], speed[i], tt - t_row[i], flat[i]
    with np.errstate(over="ignore"):
        grow = np.where(fl, v0 * h, v0 * np.expm1(a * h) / np.where(fl, 1.0, a))
        v = np.where(fl, v0, v0 * np.exp(a * h))
    acc = np.where((tau >= 0.0) & ~fl, a * v, 0.0)
    return np.where(tau >= 0.0, x[i] + grow, speed[0] * tau), v, acc


def travel_time(profile: RoadProfile, speed: float) -> float:
    """Time [s] the front axle needs from the start to the end of the profile (``speed`` [m/s] without a speed
    column)."""
    if profile.speed is None:
        return profile.length / speed
    return float(_row_times(profile.x, profile.speed)[2][-1])


# --------------------------------------------------------------------------------------------- the posts
def measured_road(tau: np.ndarray, profile: RoadProfile, speed: float, wheelbase: float, dt: float,
                  taper_time: float = 0.0, contact_length: float = 0.0) -> tuple[np.ndarray, np.ndarray,
                                                                                  np.ndarray]:
    """Displacement, velocity, acceleration (each (4, n) [m, m/s, m/s^2], posts FL, FR, RL, RR) of the measured
    road at the profile times ``tau`` [s] (the module doc's steps 1-4). ``speed`` [m/s] is used when the
    profile has no speed column; ``taper_time`` [s] x the starting speed is the fade-in length.
    A profile shorter than the test is refused."""
    tau = np.asarray(tau, dtype=np.float64)
    if profile.speed is None:
        if not (math.isfinite(speed) and speed > 0.0):
            raise ParameterError("speed", speed, "> 0 m/s (the road file has no speed column)")
        s_front, s_dot, s_ddot = speed * tau, np.full(tau.size, speed), np.zeros(tau.size)
        v_start, v_max = speed, speed
    else:
        s_front, s_dot, s_ddot = distance_of_time(tau, profile.x, profile.speed)
        v_start, v_max = float(profile.speed[0]), float(np.max(profile.speed))
    need = float(s_front[-1]) if tau.size else 0.0
    if need > profile.length * (1.0 + 1e-12):
        raise ParameterError("road_file", f"{profile.source}: {profile.length:.6g} m long",
                             f"a profile covering the test: >= {need:.6g} m at the test's speed and duration")
    z = envelope_tyre(profile.z, profile.dx, contact_length)
    z = anti_alias(z, profile.dx, v_max, dt)
    z = z - np.mean(z)
    splines = [CubicSpline(profile.x, row) for row in z]
    taper_length = taper_time * v_start
    disp, vel, acc = (np.zeros((4, tau.size)) for _ in range(3))
    for post, offset in enumerate((0.0, 0.0, wheelbase, wheelbase)):
        s = s_front - offset
        on = s >= 0.0
        spl = splines[profile.post_track[post]]
        sc = np.clip(s, 0.0, profile.x[-1])
        f0, f1, f2 = spl(sc), spl(sc, 1), spl(sc, 2)
        w0, w1, w2 = road._envelope(s, taper_length)
        g0 = w0 * f0
        g1 = w1 * f0 + w0 * f1
        g2 = w2 * f0 + 2.0 * w1 * f1 + w0 * f2
        disp[post] = np.where(on, g0, 0.0)
        vel[post] = np.where(on, g1 * s_dot, 0.0)
        acc[post] = np.where(on, g2 * s_dot * s_dot + g1 * s_ddot, 0.0)
    return disp, vel, acc


def spec_road(tau: np.ndarray, spec: TestSpec, wheelbase: float, tracks: tuple[float, float] | None):
    """The measured road of ``spec`` (``profile: measured``, road file in ``drive_file``, rig parameters
    ``road_tracks``, ``tyre_contact_length``, ``taper``) at the profile times ``tau`` [s]: (disp, vel, acc)."""
    rig = spec.rig()
    profile = load_profile(spec.drive_file, tracks, rig.road_tracks)
    return measured_road(tau, profile, spec.speed, wheelbase, spec.sample_period, rig.taper,
                         rig.tyre_contact_length)


# --------------------------------------------------------------------------------------------- ISO 8608 class
@dataclass(frozen=True)
class IsoEstimate:
    """The ISO 8608 class of a track: ``gd0`` [m^3] fitted Gd(n0), n0 = 0.1 cycles/m; ``road_class`` A..H;
    ``band`` (n_lo, n_hi) [cycles/m] of the fit; ``n`` [cycles/m], ``psd`` [m^3] the Welch displacement PSD;
    ``waviness`` [-] w of a free fit Gd(n0) (n / n0)^-w over the same band (ISO 8608's classes assume w = 2: far
    from it, the class says less about the road)."""

    gd0: float
    road_class: str
    band: tuple[float, float]
    n: np.ndarray
    psd: np.ndarray
    waviness: float


def iso_class(z: np.ndarray, dx: float, n_min: float = 0.011, n_max: float = 2.83) -> IsoEstimate:
    """ISO 8608 class of a profile ``z`` (m,) [m] sampled every ``dx`` [m]: one-sided Welch PSD (Hann segments
    of the largest 2^k <= n / 4 samples, half overlap: 7 to 15 averages), least-squares fit of
    log Gd(n) = log Gd(n0) - 2 log(n / n0) over the bins in [n_min, n_max] that the record resolves (from 4 bins
    up, below 0.8 x the Nyquist frequency); the class is the one whose geometric mean Gd(n0) (16e-6 x 4^k m^3) is
    nearest in log (the ISO class limits)."""
    z = np.asarray(z, dtype=np.float64)
    nper = 1 << max(3, int(math.log2(max(z.size // 4, 8))))
    n, g = signal.welch(z, fs=1.0 / dx, window="hann", nperseg=nper, detrend="linear")
    lo = max(n_min, 4.0 / (nper * dx))
    hi = min(n_max, ANTI_ALIAS_FRACTION * 0.5 / dx)
    m = (n >= lo) & (n <= hi) & (g > 0.0)
    if np.count_nonzero(m) < 3:
        raise ParameterError("road_file", f"{z.size} samples at {dx} m", "a profile long enough to resolve the "
                             f"ISO 8608 band {n_min}..{n_max} cycles/m")
    gd0 = float(np.exp(np.mean(np.log(g[m]) + 2.0 * np.log(n[m] / road.ISO_N0))))
    k = int(np.clip(round(math.log(gd0 / road.iso_gd0(ROAD_CLASSES[0]), 4.0)), 0, len(ROAD_CLASSES) - 1))
    slope = float(np.polyfit(np.log(n[m] / road.ISO_N0), np.log(g[m]), 1)[0])
    return IsoEstimate(gd0, ROAD_CLASSES[k], (float(lo), float(hi)), n, g, -slope)


def describe(spec: TestSpec, vehicle) -> str:
    """One line for a ``profile: measured`` test: the road file, its length, speed and each track's ISO 8608 class
    (``iso_class``), so the user sees what the road is."""
    rig = spec.rig()
    prof = load_profile(spec.drive_file, vehicle_tracks(vehicle), rig.road_tracks)
    classes = ", ".join(f"{iso_class(z, prof.dx, rig.psd_n_min, rig.psd_n_max).road_class} ({name})"
                        for name, z in zip(prof.track_names, prof.z))
    speed = (f"{spec.speed:g} m/s" if prof.speed is None else
             f"{prof.speed.min():g}..{prof.speed.max():g} m/s (file)")
    return f"measured road {prof.source}: {prof.length:.1f} m at {speed}, ISO 8608 class {classes}"
