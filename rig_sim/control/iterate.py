"""The TWR iteration: u_0 = H+ y_target, u_{k+1} = u_k + g H+ (y_target - y_k), every y_k a run of the rig.

Time line of a drive (sample period of the target): ``pre_roll`` [s] of lead-in, then the target window (the
target's n samples), then ``post_roll`` [s]. The error is taken on the target window; outside it, its first and
last values are continued and faded to 0 by a half-cosine over ``error_fade`` [s] (a target cut off mid-motion
would otherwise make the error a step, which the inverse turns into a broadband drive spike). The correction
g H+ e is multiplied by the edge taper (``bands.edge_taper``: half-cosine from 0 at the first sample to 1 at the
start of the window, and from 1 at its end to 0 at the last sample), so every drive starts and ends at rest and
the inverse's non-causal part (drive before the response it causes) has the pre-roll to live in.
Before each run the drive is checked against the actuator limits (``drive.fit_to_limits``): a drive that would
take a post past ``limit_fraction`` of a limit is scaled down and the note names the post and the limit.

The end of the record: the rig is causal and the vehicle lags (a post's motion reaches a body accelerometer
through tyre, wheel and spring), so the inverse is mostly anti-causal and the drive of the window's last second
shows mostly in the response after the window, which the target does not prescribe: the last second of a found
drive is weakly determined, whatever is assumed after the window (docs/control.md, "The end of the record").
Three things act on it. The inverse is limit-aware (``limit_weight``, ``inverse.pseudo_inverse``): directions
that need a drive beyond the limits for little response are damped, so the end does not drift to the stroke
limit at wide bands. ``free_end_passes`` > 0 finds the first drive with the response after the window partly
free (``free_end``: the error there replaced by the response the correction itself produces, that many times;
infinitely many would be the least squares on the window alone) instead of "no change after the window"; later
corrections keep the held error, because with the end free at every run the weakly seen rear drives drift
further at each run. And where the end must be right, the target is given longer than the part that matters:
``score`` (t0, t1) [s] is judged (in-band errors, tolerance, the best run, the drive error) and the rest of the
target is replicated as a lead-out, which fixes the drive up to t1. How much lead-out: ``inverse.future_reach``.

The iteration stops after ``max_iterations`` runs or as soon as every channel's in-band error is at most
``tolerance``. Iteration k is the k-th run (k = 0: the drive u_0). The result's ``best`` is the run with the
smallest worst-channel in-band error (normally the last).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rig_sim.control.bands import band_energy, check_band, edge_taper
from rig_sim.control.checks import Field, check_fields
from rig_sim.control.drive import LimitNote, fit_to_limits, run_drive
from rig_sim.control.identify import FRF
from rig_sim.control.inverse import METHODS, Inverse, apply_lines, pseudo_inverse
from rig_sim.control.metrics import ChannelMetrics, channel_metrics, scored_drive_errors
from rig_sim.control.target import Target
from rig_sim.errors import ParameterError, one_of
from rig_sim.rig.description import TestSpec


@dataclass(frozen=True)
class TWRConfig:
    """Iteration settings: control ``band`` [Hz] with cosine ``edge`` [octaves]; inverse ``method`` (tikhonov, svd)
    and ``beta`` [-]; ``gain`` g [-]; ``max_iterations`` (runs); ``tolerance`` [-] in-band error that ends the
    iteration (0: run all); ``pre_roll``, ``post_roll`` [s]; ``limit_fraction`` [-] of the actuator limits;
    ``drive_band`` [Hz] and ``drive_edge`` [s] of the drive error against a known true drive; ``limit_weight`` mu
    [-] of the limit-aware regularisation (``inverse.pseudo_inverse``; 0: off); ``free_end_passes`` of the first
    drive's free end (module doc; 0: the error after the window held); ``score`` (t0, t1) [s] of target time
    (from its first sample) that is judged, None: the whole target (module doc)."""

    band: tuple[float, float] = (0.5, 30.0)
    edge: float = 1.0
    method: str = "tikhonov"
    beta: float = 1e-3
    gain: float = 1.0
    max_iterations: int = 8
    tolerance: float = 0.0
    pre_roll: float = 1.0
    post_roll: float = 1.0
    error_fade: float = 0.2
    limit_weight: float = 0.3
    free_end_passes: int = 3
    limit_fraction: float = 0.9
    drive_band: tuple[float, float] = (0.5, 20.0)
    drive_edge: float = 1.0
    score: tuple[float, float] | None = None

    def validate(self, dt: float) -> TWRConfig:
        """Check the fields at sample period ``dt`` [s]; return self."""
        check_band(self.band, "band", 0.5 / dt)
        check_band(self.drive_band, "drive_band", 0.5 / dt)
        if self.method not in METHODS:
            raise ParameterError("method", self.method, one_of(list(METHODS)))
        check_fields(self, _FIELDS)
        if self.score is not None:
            try:
                t0, t1 = (float(x) for x in self.score)
            except (TypeError, ValueError):
                raise ParameterError("score", self.score, "two numbers t0 t1 [s]") from None
            if not (np.isfinite(t0) and np.isfinite(t1) and 0.0 <= t0 < t1):
                raise ParameterError("score", self.score, "0 <= t0 < t1, finite [s] of target time")
        return self


_FIELDS = (Field("edge", 0.0, 4.0, unit="octaves"), Field("gain", 0.0, 2.0, lo_open=True),
           Field("max_iterations", 1, 100, integer=True), Field("tolerance", 0.0, note="0: run every iteration"),
           Field("free_end_passes", 0, 100, integer=True),
           Field("limit_weight", 0.0, 100.0, note="0: no limit-aware regularisation"),
           *(Field(n, 0.0, 60.0, unit="s") for n in ("pre_roll", "post_roll", "error_fade")))


@dataclass
class Iteration:
    """One run: ``index`` k; ``drive`` (4, N) [m] on the whole time line; ``response`` (n_ch, n) on the target
    window [SI]; ``metrics`` per channel; ``drive_error`` (4,) [-] or None; ``limit`` note or None; ``spec`` of
    the run; ``drive_file`` written."""

    index: int
    drive: np.ndarray
    response: np.ndarray
    metrics: list[ChannelMetrics]
    drive_error: np.ndarray | None
    limit: LimitNote | None
    spec: TestSpec
    drive_file: Path
    drive_error_window: np.ndarray | None = None
    drive_error_last_s: np.ndarray | None = None

    @property
    def worst_in_band(self) -> float:
        """Largest in-band error over the channels [-]."""
        return max(m.in_band for m in self.metrics)

    @property
    def worst_full_band(self) -> float:
        """Largest full-band error over the channels [-]."""
        return max(m.full_band for m in self.metrics)

    @property
    def min_trac(self) -> float:
        """Smallest full-band TRAC over the channels [-]."""
        return min(m.trac for m in self.metrics)


@dataclass
class TWRResult:
    """Every iteration, the inverse used, the time line (``n_pre``, ``n``, ``n_post`` samples, ``dt`` [s]), the
    judged span ``score`` (t0, t1) [s] of target time and the target."""

    target: Target
    config: TWRConfig
    inverse: Inverse
    iterations: list[Iteration] = field(default_factory=list)
    n_pre: int = 0
    n_post: int = 0
    dt: float = 0.001
    score: tuple[float, float] = (0.0, 0.0)

    @property
    def best(self) -> Iteration:
        """The run with the smallest worst-channel in-band error."""
        return min(self.iterations, key=lambda it: it.worst_in_band)

    @property
    def t(self) -> np.ndarray:
        """Drive time line [s] (0 at the first drive sample; the target window starts at n_pre dt)."""
        n = self.n_pre + self.target.n + self.n_post
        return np.arange(n) * self.dt

    def floors(self) -> np.ndarray:
        """The target's out-of-band floor per channel [-]."""
        return np.array([m.floor for m in self.iterations[0].metrics])


def score_span(cfg: TWRConfig, target: Target) -> tuple[float, float]:
    """The judged span (t0, t1) [s] of target time: ``cfg.score`` checked against the target (at least 1 s, inside
    it), or the whole target."""
    dur = target.n * target.dt
    if cfg.score is None:
        return 0.0, dur
    t0, t1 = (float(x) for x in cfg.score)
    if not (0.0 <= t0 and t1 <= dur + 0.5 * target.dt and t1 - t0 >= 1.0):
        raise ParameterError("score", [t0, t1], f"0 <= t0, t1 <= {dur:g} s (the target's span), t1 - t0 >= 1 s")
    return t0, min(t1, dur)


def base_spec(target: Target, spec: TestSpec | None = None) -> TestSpec:
    """The test the iteration runs are built on: ``spec`` (or the target's own test, or the defaults) at the
    target's sample period (its rig parameters, sensor model and model are kept)."""
    s = spec if spec is not None else (target.spec if target.spec is not None else TestSpec())
    d = dataclasses.asdict(s)
    d.update(sample_period=target.dt, profile="drive_file", drive_file="-", start_delay=0.0, start_stamp=0.0)
    return TestSpec.from_dict(d)


def extend_error(err: np.ndarray, n_pre: int, n_post: int, n_fade: int = 200) -> np.ndarray:
    """The window's error (n_ch, n) on the drive's whole time line (n_pre + n + n_post): outside the window its
    first / last value held and faded to 0 over ``n_fade`` samples (a target cut off mid-motion would otherwise
    make the error a step, which the inverse turns into a broadband drive spike)."""
    n_ch, n = err.shape
    e = np.zeros((n_ch, n_pre + n + n_post))
    e[:, n_pre:n_pre + n] = err
    f_pre, f_post = min(n_fade, n_pre), min(n_fade, n_post)
    e[:, n_pre - f_pre:n_pre] = err[:, :1] * edge_taper(f_pre, f_pre, 0)
    e[:, n_pre + n:n_pre + n + f_post] = err[:, -1:] * edge_taper(f_post, 0, f_post)
    return e


def free_end(e_ext: np.ndarray, inv: Inverse, frf: FRF, taper: np.ndarray, n_end: int, dt: float,
              passes: int) -> np.ndarray:
    """The error after sample ``n_end`` replaced by the response the drive correction itself gives there, ``passes``
    times (alternating projection): the correction then solves the least squares on the window alone, with the
    response after it free, instead of "no change after the window" (see the module doc)."""
    e = e_ext.copy()
    for _ in range(passes):
        e[:, n_end:] = apply_lines(frf.f, frf.H, inv.apply(e, dt) * taper, dt)[:, n_end:]
    return e


def replicate(target: Target, vehicle, frf: FRF, config: TWRConfig | None = None, spec: TestSpec | None = None,
              work_dir: str | Path = ".", on_iteration: Callable[[Iteration, object], None] | None = None,
              log: Callable[[str], None] | None = None) -> TWRResult:
    """Iterate the drive of ``vehicle`` on the rig until it reproduces ``target`` (see the module doc).

    ``frf``: identified FRF holding at least the target's channels; ``spec``: rig parameters (default: the
    target's test); ``work_dir``: where the drive files ``drive_XX.csv`` go; ``on_iteration(it, run_result)`` is
    called after every run (e.g. to write its bag); ``log`` receives one line per run and per limit note."""
    target.validate()
    dt = target.dt
    cfg = (config or TWRConfig()).validate(dt)
    if abs(frf.dt - dt) > 1e-12:
        raise ParameterError("frf.dt", frf.dt, f"the target's sample period {dt} s")
    sub = frf.select(target.channels)
    t_in, _ = band_energy(target.data, dt, cfg.band)
    rms_in = np.sqrt(t_in) / target.n
    if np.any(rms_in <= 0.0):
        dead = [c for c, r in zip(target.channels, rms_in) if r <= 0.0]
        raise ParameterError("target", dead, f"channels with content in the control band {cfg.band} Hz")
    base = base_spec(target, spec)
    rig = base.rig()
    inv = pseudo_inverse(sub, cfg.band, 1.0 / rms_in, cfg.method, cfg.beta, cfg.edge,
                         (rig.stroke_limit, rig.velocity_limit, rig.acceleration_limit), cfg.limit_weight)
    n_pre, n_post = int(round(cfg.pre_roll / dt)), int(round(cfg.post_roll / dt))
    n = target.n
    total = n_pre + n + n_post
    win = slice(n_pre, n_pre + n)
    taper = edge_taper(total, n_pre, n_post)
    span = score_span(cfg, target)
    sc = slice(int(round(span[0] / dt)), int(round(span[1] / dt)))
    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    out = TWRResult(target, cfg, inv, n_pre=n_pre, n_post=n_post, dt=dt, score=span)
    u = np.zeros((4, total))
    err = target.data.copy()
    for k in range(cfg.max_iterations):
        e_ext = extend_error(err, n_pre, n_post, int(round(cfg.error_fade / dt)))
        if k == 0:  # the first drive: the response after the window left free (module doc)
            e_ext = free_end(e_ext, inv, sub, taper, n_pre + n, dt, cfg.free_end_passes)
        du = inv.apply(e_ext, dt) * taper
        u_new, note = fit_to_limits(u + (1.0 if k == 0 else cfg.gain) * du, rig, dt, cfg.limit_fraction)
        if note is not None and log is not None:
            log(f"iteration {k}: {note.message}")
        path = work / f"drive_{k:02d}.csv"
        run_spec, res = run_drive(u_new, base, vehicle, path, test_id=f"twr_{k:02d}", seed_offset=1 + k)
        if res.status != "finished":
            raise ParameterError("drive", res.reason, "a run within the actuator limits")
        y = np.vstack([res.sensors[c][win] for c in target.channels])
        mets = channel_metrics(target.channels, target.data, y, dt, cfg.band, sc)
        de = (None,) * 3
        if target.true_drive is not None:
            de = scored_drive_errors(u_new[:, win], target.true_drive, dt, cfg.drive_band, span, cfg.drive_edge)
        it = Iteration(k, u_new, y, mets, de[0], note, run_spec, path, de[1], de[2])
        out.iterations.append(it)
        if on_iteration is not None:
            on_iteration(it, res)
        if log is not None:
            log(f"iteration {k}: worst in-band error {100 * it.worst_in_band:.3f} %, worst full-band "
                f"{100 * it.worst_full_band:.3f} %, min TRAC {it.min_trac:.5f}"
                + ("" if de[0] is None else f", drive error {100 * float(np.max(de[0])):.2f} %"))
        u = u_new
        err = target.data - y
        if cfg.tolerance > 0.0 and it.worst_in_band <= cfg.tolerance:
            break
    return out
