"""MIMO random vibration control on the rig: the four post drives whose response CPSD on the control channels meets
a spec (``random_spec``), frame by frame, as Rattlesnake's random environment does.

Steps: the FRF (identified by ``identify`` or loaded) on the control lines (``nperseg`` samples per CPSD segment,
line spacing 1 / (nperseg dt)); the channel-weighted regularised pseudo-inverse H+ (``laws.weighted_pinv``,
weights 1 / RMS of the spec per channel, so every channel counts by its relative error); the open-loop drive
S_uu = H+ S_spec H+^H (``laws.open_loop``), checked against the actuator limits before the rig moves: a spec whose
predicted peak post motion (``crest`` x RMS through the servo, ``laws.drive_rms``) exceeds ``limit_fraction`` of a
limit is refused, naming the post, the limit and the frequency that contributes most.

Then frames of ``frame`` samples (``synthesis``: random-phase segments of 2 frame samples, sqrt-Hann overlap-add):
the level starts at ``start_db`` below full and rises linearly in dB to 0 over ``ramp_frames`` frames; after
every frame the drive and response CPSDs of its samples (with half a segment of the frame before) update the
drive by ``laws.closed_loop`` (normalised by the frame's level: the plant is taken as linear). Before a frame is
played, the servo is predicted on it (a copy of the rig's actuator bank, limits lifted): if it would pass
``limit_fraction`` of a limit, the frame's new segment is scaled down just enough (continuous: the segment's
window starts at 0) and the note says which post and limit. Convergence: the dB error of the running average of
the last ``averages`` frames' response CPSD (level-normalised) against the spec, per channel the RMS over the
lines of the spec's band; abort when more than ``abort_share`` of a channel's lines are beyond the abort line
once ``min_abort_frames`` frames are averaged. The drive ends by the last segment's falling half (at rest).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rig_sim.control import laws, spectra
from rig_sim.control.identify import FRF
from rig_sim.control.random_config import RandomConfig
from rig_sim.control.random_spec import RandomSpec
from rig_sim.control.synthesis import OverlapAdd, realise
from rig_sim.errors import ParameterError
from rig_sim.layout import POST_LABELS
from rig_sim.rig.actuator import ActuatorLimits
from rig_sim.rig.description import TestSpec

LIMIT_UNITS = {"stroke": "m", "velocity": "m/s", "acceleration": "m/s^2"}
#: Share of the allowed motion a capped segment may use in its falling half and run-out (the next frame's
#: rising half adds to them; with all of it used the next segment had to be scaled to 0).
NEXT_ROOM = 0.8


@dataclass
class Plan:
    """What the controller works with on its lines ``f`` [Hz]: ``H`` (nf, n_ch, 4), ``Hp`` (nf, 4, n_ch),
    the spec ``S_spec`` (nf, n, n), the open-loop drive ``S0`` (nf, 4, 4) [m^2/Hz], the scored ``lines`` (nf,)
    and the pre-check's predicted RMS per limit (``drive_rms``)."""

    f: np.ndarray
    H: np.ndarray
    Hp: np.ndarray
    S_spec: np.ndarray
    S0: np.ndarray
    lines: np.ndarray
    rms: dict
    notes: list[str] = field(default_factory=list)


def plan(frf: FRF, spec: RandomSpec, cfg: RandomConfig, rig) -> Plan:
    """FRF on the control lines, inverse, open-loop drive and the limit pre-check (module doc): a spec the rig
    cannot reach raises ``ParameterError`` naming the post, limit and frequency -- before anything moves."""
    sub = frf.select(spec.channels)
    f = np.fft.rfftfreq(cfg.nperseg, sub.dt)
    if spec.band[1] >= f[-1] or spec.band[0] < f[1]:
        raise ParameterError("spec.band", spec.band, f"{f[1]:.3g} .. {f[-1]:.4g} Hz (the control lines)")
    H = spectra.interp_lines(f, sub.f, sub.H)
    S_spec = spec.cpsd(f)
    lines = (f >= spec.band[0]) & (f <= spec.band[1]) & np.all(spectra.asd(S_spec) > 0.0, axis=1)
    if not np.any(lines):
        raise ParameterError("spec", spec.source, "a spec with content on the control lines of its band")
    level = np.mean(spectra.asd(S_spec)[lines], axis=0)
    Hp = laws.weighted_pinv(H, 1.0 / np.sqrt(level), cfg.beta, cfg.method)
    S0 = laws.open_loop(Hp, S_spec)
    rms = laws.drive_rms(f, S0, rig)
    limits = {"stroke": rig.stroke_limit, "velocity": rig.velocity_limit, "acceleration": rig.acceleration_limit}
    for name, (sigma, f_peak) in rms.items():
        allowed = cfg.limit_fraction * limits[name]
        p = int(np.argmax(sigma))
        if cfg.crest * sigma[p] > allowed:
            u = LIMIT_UNITS[name]
            raise ParameterError("spec", f"post {POST_LABELS[p]} {name}: predicted peak {cfg.crest:g} x RMS = "
                                         f"{cfg.crest * sigma[p]:.4g} {u}, most of it at {f_peak[p]:.3g} Hz",
                                 f"<= {allowed:.4g} {u} ({cfg.limit_fraction:g} x the {name} limit "
                                 f"{limits[name]:g} {u}); refused before the rig moves")
    return Plan(f, H, Hp, S_spec, S0, lines, rms, realisability(f, H, Hp, S_spec, lines, spec.channels))


def realisability(f, H, Hp, S_spec, lines, channels) -> list[str]:
    """A note when part of the spec lies outside what the posts can produce: the share of the spec's trace
    outside the range of H (H H+ is the projector onto it), worst line -- e.g. four body points of a rigid body
    move with three degrees of freedom, so their CPSD has rank 3 at most."""
    P = np.einsum("fcp,fpd->fcd", H, Hp)
    inside = np.real(np.einsum("fii->f", laws.sandwich(P, S_spec)))
    total = np.real(np.einsum("fii->f", S_spec))
    share = np.where(total > 0, 1.0 - inside / np.where(total > 0, total, 1.0), 0.0)
    share[~lines] = 0.0
    k = int(np.argmax(share))
    if share[k] <= 0.02:
        return []
    rank = int(np.linalg.matrix_rank(H[k], tol=1e-6 * np.linalg.norm(H[k], 2)))
    return [f"spec not fully realisable: {100 * share[k]:.1f} % of it (worst line {f[k]:.3g} Hz) lies outside what "
            f"the 4 posts can produce on {list(channels)} (rank {rank} there); it is met in the least-squares sense"]


def cap_factor(bank, pending: np.ndarray, segment: np.ndarray, rig, fraction: float) -> tuple[float, str]:
    """Largest scale 0..1 of the new windowed segment ``segment`` (4, 2h) such that the servo, continuing from
    ``bank``'s state on [pending, 0, 0] + scale * [segment, 0], stays within ``fraction`` of every limit over
    its rising half and within ``NEXT_ROOM`` of that over its falling half and the servo's run-out (so that the
    next segment is not left without room); and a note. Superposition of the linear servo: the response from
    the state to [pending, 0, 0] plus scale times the response from rest to [segment, 0]."""
    big = ActuatorLimits(1e9, 1e9, 1e12)
    shadow = copy.deepcopy(bank)
    shadow.limits = big
    fresh = copy.deepcopy(bank)
    fresh.limits = big
    fresh.reset()
    z = np.zeros_like(pending)
    bp = shadow.step_block(np.hstack([pending, z, z]))
    bn = fresh.step_block(np.hstack([segment, z]))
    allowed = {"stroke": rig.stroke_limit, "velocity": rig.velocity_limit, "acceleration": rig.acceleration_limit}
    best, note = 1.0, ""
    h = pending.shape[1]
    room = np.ones(3 * h)
    room[h:] = NEXT_ROOM  # the falling half and the run-out leave the next segment some room
    for name, fld in (("stroke", "displacement"), ("velocity", "velocity"), ("acceleration", "acceleration")):
        a = fraction * allowed[name] * room
        rp, rn = getattr(bp, fld), getattr(bn, fld)
        if np.all(np.abs(rp + rn) <= a):
            continue
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = np.where(rn > 0, (a - rp) / rn, np.where(rn < 0, (-a - rp) / rn, np.inf))
        s = float(np.clip(np.min(bound), 0.0, 1.0))
        if s < best:
            p = int(np.unravel_index(np.argmax(np.abs(rp + rn)), rp.shape)[0])
            best = s
            note = (f"post {POST_LABELS[p]} {name} would reach {np.max(np.abs(rp + rn)):.4g} {LIMIT_UNITS[name]} > "
                    f"{fraction * allowed[name]:.4g} (limit x {fraction:g})")
    return best, note


@dataclass
class RandomResult:
    """A random-control run: ``plan``; ``drive`` (4, N) [m] commanded from t = 0; ``response`` (n_ch, N) [SI];
    per frame ``levels_db``, ``rms_db`` (frames, n_ch) [dB], ``caps`` (frames,) [-]; ``S_resp`` (nf, n, n) the final
    running average; ``notes`` for the user; ``aborted`` reason or ""; ``dt`` [s]; ``frames_averaged``."""

    plan: Plan
    spec: RandomSpec
    config: RandomConfig
    drive: np.ndarray
    response: np.ndarray
    levels_db: list[float] = field(default_factory=list)
    rms_db: list[np.ndarray] = field(default_factory=list)
    caps: list[float] = field(default_factory=list)
    S_resp: np.ndarray | None = None
    notes: list[str] = field(default_factory=list)
    aborted: str = ""
    dt: float = 0.001
    frames_averaged: int = 0

    def converged_frame(self, tol_db: float) -> int | None:
        """First frame index at full level whose every channel's RMS dB error <= ``tol_db``."""
        for k, (lv, e) in enumerate(zip(self.levels_db, self.rms_db)):
            if lv == 0.0 and np.all(e <= tol_db):
                return k
        return None


def run_random(frf: FRF, spec: RandomSpec, vehicle, base: TestSpec, cfg: RandomConfig | None = None,
               log: Callable[[str], None] | None = None) -> RandomResult:
    """Control ``spec`` on ``vehicle`` on the rig of ``base`` (rig parameters, sample period, sensor model)."""
    from rig_sim.engine.run import make_chain

    cfg = (cfg or RandomConfig()).validate()
    spec.validate()
    rig = base.rig()
    pl = plan(frf, spec, cfg, rig)
    dt, hop = base.sample_period, cfg.frame
    bank, sim, sens = make_chain(base, vehicle)
    ola, rng = OverlapAdd(4, hop), np.random.default_rng(cfg.seed)
    u_parts, y_parts, window = [], [], []
    res = RandomResult(pl, spec, cfg, np.zeros((4, 0)), np.zeros((len(spec.channels), 0)), dt=dt)
    S_next, C = pl.S0, None
    say = log or (lambda _s: None)
    for note in pl.notes:
        res.notes.append(note)
        say(note)
    for k in range(cfg.frames):
        lv = cfg.level_db(k)
        a = 10.0 ** (lv / 10.0)
        seg = realise(pl.f, a * S_next, 2 * hop, dt, rng)
        scale, why = cap_factor(bank, ola.pending, seg * ola.window, rig, cfg.limit_fraction)
        if scale < 1.0:
            res.notes.append(f"frame {k}: drive capped x{scale:.3f}: {why}")
            say(res.notes[-1])
        u = ola.push(seg * scale)
        y = _play(bank, sim, sens, u, spec.channels)
        u_parts.append(u)
        y_parts.append(y)
        Suu, Syy = _frame_spectra(u_parts, y_parts, hop, cfg.nperseg, dt)
        S_next, C = laws.closed_loop(pl.Hp, pl.S_spec, Syy / a, Suu / a, C, cfg.gain)
        window = [*window, Syy / a][-cfg.averages:]
        res.S_resp = sum(window) / len(window)
        res.frames_averaged = len(window)
        err = spectra.rms_db_error(res.S_resp, pl.S_spec, pl.lines)
        res.levels_db.append(lv)
        res.rms_db.append(err)
        res.caps.append(scale)
        say(f"frame {k}: level {lv:+.1f} dB, RMS dB error per channel "
            + " ".join(f"{c} {e:.2f}" for c, e in zip(spec.channels, err)))
        why = _abort_reason(res, cfg)
        if why:
            res.aborted = f"frame {k}: {why}"
            say(f"abort: {res.aborted}")
            break
    u_parts.append(ola.tail())
    y_parts.append(_play(bank, sim, sens, u_parts[-1], spec.channels))
    res.drive, res.response = np.hstack(u_parts), np.hstack(y_parts)
    return res


def _play(bank, sim, sens, u: np.ndarray, channels) -> np.ndarray:
    """One frame through the rig chain (servo + limits, vehicle, sensors); the control channels (n_ch, h)."""
    ab = bank.step_block(u)
    if ab.fault is not None:
        raise ParameterError("drive", ab.fault.reason, "a frame within the actuator limits (rig stopped)")
    sb = sim.step_block(ab.t, ab.displacement)
    ys = sens.process(sb["channels"])
    return np.vstack([ys[c] for c in channels])


def _frame_spectra(u_parts: list, y_parts: list, hop: int, nperseg: int, dt: float):
    """Drive and response CPSDs of the last frame plus half a segment of the one before."""
    back = min(nperseg // 2, hop * (len(u_parts) - 1))
    u = np.hstack(u_parts[-2:])[:, -(hop + back):] if back else u_parts[-1]
    y = np.hstack(y_parts[-2:])[:, -(hop + back):] if back else y_parts[-1]
    Suu, _, Syy = spectra.cross_spectra(u, y, 1.0 / dt, nperseg)
    return Suu, Syy


def _abort_reason(res: RandomResult, cfg: RandomConfig) -> str:
    """The abort line: more than ``abort_share`` of a channel's lines beyond +-abort_db (at full level)."""
    if res.levels_db[-1] != 0.0 or res.frames_averaged < cfg.min_abort_frames:
        return ""
    e = spectra.db_error(res.S_resp, res.plan.S_spec, res.plan.lines)
    share = np.mean(np.abs(e) > res.spec.abort_db, axis=0)
    i = int(np.argmax(share))
    if share[i] > cfg.abort_share:
        return (f"{res.spec.channels[i]}: {100 * share[i]:.0f} % of its lines beyond +-{res.spec.abort_db:g} dB "
                f"(abort line)")
    return ""
