"""Identification of the rig + vehicle: band-limited random post drives and the H1 FRF matrix.

Drives: independent Gaussian noise per post (so the posts are uncorrelated), shaped by FFT to a constant
velocity spectrum (displacement amplitude ~ 1/f, as a road) inside ``band`` with half-cosine edges over half an
octave, each post scaled to ``rms_displacement`` [m], faded in and out over ``fade`` [s], then scaled down if the
servo would take a post past ``limit_fraction`` of a limit (``drive.fit_to_limits``; the note says which).

FRF: H1 = S_yu S_uu^-1 per frequency (responses x posts) by ``rig_sim.dsp.h1`` (Welch cross-spectra from
``scipy.signal.csd``, Hann window, ``nperseg`` samples, ``overlap`` fraction, no detrending) of the commanded post
displacement u [m] and the response channels y [SI]; the first ``settle`` seconds (start transient) are left out.
Per frequency: the multiple coherence of every channel, gamma^2 = S_yhat,yhat / S_yy (yhat = H u), and the
condition number of the channel-weighted H (each channel divided by its RMS response in ``band``).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rig_sim.control.bands import band_weight, check_band, edge_taper
from rig_sim.control.checks import Field, check_fields
from rig_sim.control.drive import LimitNote, fit_to_limits, run_drive
from rig_sim.control.plotting import new_figure, save_png, stack_margins
from rig_sim.control.target import check_channels, unit_of
from rig_sim.dsp import h1
from rig_sim.errors import ParameterError
from rig_sim.layout import POST_LABELS
from rig_sim.rig.description import TestSpec


@dataclass(frozen=True)
class IdentifyConfig:
    """Identification settings: ``band`` (f_lo, f_hi) [Hz] of the random drives; ``duration`` [s] of the record;
    ``nperseg`` Welch segment [samples] (frequency resolution 1 / (nperseg dt)); ``overlap`` [-] of the segments;
    ``rms_displacement`` [m] per post; ``limit_fraction`` [-] of the actuator limits the drive may reach; ``seed``;
    ``fade`` [s] fade-in/out of the drive; ``settle`` [s] left out at the start; ``knee`` [Hz]: below it the
    displacement spectrum is flat instead of ~ 1/f (0: 1/f down to the band's lower edge)."""

    band: tuple[float, float] = (0.1, 80.0)
    duration: float = 60.0
    nperseg: int = 16384
    overlap: float = 0.75
    rms_displacement: float = 0.003
    limit_fraction: float = 0.8
    seed: int = 12345
    fade: float = 0.5
    settle: float = 1.0
    knee: float = 1.0

    def validate(self, dt: float) -> IdentifyConfig:
        """Check every field at sample period ``dt`` [s]; return self."""
        check_band(self.band, "identify.band", 0.5 / dt)
        check_fields(self, _ID_FIELDS, "identify.")
        n_used = (self.duration - self.settle) / dt
        step = self.nperseg * (1.0 - self.overlap)
        if n_used < self.nperseg + 7 * step:
            raise ParameterError("identify.duration", self.duration,
                                 f">= {(self.nperseg + 7 * step) * dt + self.settle:.1f} s (8 Welch segments of "
                                 f"{self.nperseg} samples; 4 posts need several averages)")
        return self


_ID_FIELDS = (Field("nperseg", 64, integer=True), Field("overlap", 0.0, 1.0, hi_open=True),
              Field("rms_displacement", 0.0, 0.1, lo_open=True, unit="m"),
              Field("duration", 0.0, lo_open=True, unit="s"),
              Field("fade", 0.0, unit="s"), Field("settle", 0.0, unit="s"), Field("knee", 0.0, unit="Hz"),
              Field("limit_fraction", 0.0, 1.0, lo_open=True))


@dataclass
class FRF:
    """Frequency-response matrix: ``f`` (nf,) [Hz]; ``H`` (nf, n_ch, 4) complex [channel unit / m], columns posts
    FL, FR, RL, RR; ``coherence`` (nf, n_ch) multiple coherence [-]; ``cond`` (nf,) condition number of the
    channel-weighted H [-]; ``weights`` (n_ch,) [1 / channel unit] used for it; ``channels``; ``dt`` [s];
    ``info`` (identification settings and figures)."""

    f: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    cond: np.ndarray
    weights: np.ndarray
    channels: tuple[str, ...]
    dt: float
    info: dict = field(default_factory=dict)

    @property
    def units(self) -> tuple[str, ...]:
        """Unit of each row of H."""
        return tuple(f"{unit_of(c)}/m" for c in self.channels)

    def select(self, channels) -> FRF:
        """The rows of ``channels`` (a subset, any order)."""
        chans = check_channels(channels)
        missing = [c for c in chans if c not in self.channels]
        if missing:
            raise ParameterError("channels", missing, f"channels of the FRF: {list(self.channels)}")
        idx = [self.channels.index(c) for c in chans]
        w = self.weights[idx]
        return FRF(self.f, self.H[:, idx, :], self.coherence[:, idx], condition_numbers(self.H[:, idx, :], w), w,
                   chans, self.dt, dict(self.info))

    def save(self, path: str | Path) -> Path:
        """Store as ``.npz`` (arrays + JSON info)."""
        p = Path(path)
        np.savez_compressed(p, f=self.f, H=self.H, coherence=self.coherence, cond=self.cond, weights=self.weights,
                            channels=np.array(self.channels), dt=self.dt, info=json.dumps(self.info))
        return p if p.suffix == ".npz" else p.with_name(p.name + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> FRF:
        """Read a stored FRF."""
        p = Path(path)
        if not p.is_file():
            raise ParameterError("frf", str(path), "an existing .npz written by FRF.save")
        with np.load(p, allow_pickle=False) as z:
            try:
                return cls(z["f"], z["H"], z["coherence"], z["cond"], z["weights"],
                           tuple(str(c) for c in z["channels"]), float(z["dt"]), json.loads(str(z["info"])))
            except KeyError as exc:
                raise ParameterError("frf", str(path), f"an FRF .npz (missing {exc})") from None

    def excited(self, min_coherence: float = 0.5) -> np.ndarray:
        """Lines (nf,) where the FRF means something: inside the identification drive's band (``info``) and every
        channel's multiple coherence >= ``min_coherence`` (outside it H is noise over noise)."""
        band = self.info.get("config", {}).get("band")
        m = self.f > 0
        if band:
            m &= (self.f >= band[0]) & (self.f <= band[1])
        return m & np.all(self.coherence >= min_coherence, axis=1)

    def plot(self, path: str | Path, band: tuple[float, float] | None = None, max_points: int = 1500) -> Path:
        """PNG: |H| per channel and post, multiple coherence per channel, condition number (log f axes), on the
        excited lines only (``excited``; |H| and condition masked elsewhere, so an unexcited band's 1e5 is not
        drawn), thinned to about ``max_points`` log-spaced lines."""
        n_ch = len(self.channels)
        fig = new_figure(9, 2.0 * (n_ch + 2))
        ax = fig.subplots(n_ch + 2, 1, sharex=True)
        ok = self.excited()
        idx = np.flatnonzero(self.f > 0)
        if idx.size > max_points:  # log-spaced: a 0.06 Hz grid has 1300 lines above 80 Hz and 16 below 1 Hz
            want = np.geomspace(self.f[idx[0]], self.f[idx[-1]], max_points)
            idx = np.unique(np.searchsorted(self.f, want).clip(idx[0], self.f.size - 1))
        f = self.f[idx]
        mask = np.where(ok[idx], 1.0, np.nan)
        for i, c in enumerate(self.channels):
            for j, post in enumerate(POST_LABELS):
                ax[i].loglog(f, np.abs(self.H[idx, i, j]) * mask, label=post)
            ax[i].set_ylabel(f"|{c}/z| [{self.units[i]}]", fontsize=8)
        ax[0].legend(fontsize=7, ncol=4)
        for i, c in enumerate(self.channels):
            ax[n_ch].semilogx(f, self.coherence[idx, i], label=c)
        ax[n_ch].set_ylabel("multiple coherence [-]", fontsize=8)
        ax[n_ch].set_ylim(min(0.9, float(np.min(self.coherence[idx][ok[idx]], initial=0.9))), 1.005)
        ax[n_ch].legend(fontsize=6, ncol=3)
        ax[n_ch + 1].loglog(f, self.cond[idx] * mask)
        ax[n_ch + 1].set_ylabel("condition number [-]", fontsize=8)
        ax[-1].set_xlabel("frequency [Hz] (|H|, condition: excited lines only)")
        for a in ax:
            a.grid(True, which="major", alpha=0.3)
            if band is not None:
                a.axvspan(band[0], band[1], color="g", alpha=0.05)
        ax[0].set_title(f"H1 FRF: {self.info.get('segments', '?')} Welch averages, df = {self.f[1]:.3g} Hz")
        return save_png(fig, path, dpi=90, margins=stack_margins(fig))


def condition_numbers(H: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """sigma_max / sigma_min of diag(weights) H(f) per frequency (inf where sigma_min = 0)."""
    s = np.linalg.svd(H * weights[None, :, None], compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(s[:, -1] > 0, s[:, 0] / s[:, -1], np.inf)


def random_drives(cfg: IdentifyConfig, n: int, dt: float) -> np.ndarray:
    """The four uncorrelated band-limited random drives (4, n) [m] (before the limit check); see the module doc."""
    rng = np.random.default_rng(cfg.seed)
    white = rng.standard_normal((4, n))
    f = np.fft.rfftfreq(n, dt)
    shape = band_weight(f, cfg.band, edge=0.5) / np.maximum(f, max(cfg.band[0], cfg.knee))
    u = np.fft.irfft(np.fft.rfft(white, axis=1) * shape, n, axis=1)
    u *= cfg.rms_displacement / np.sqrt(np.mean(u * u, axis=1, keepdims=True))
    k = int(round(cfg.fade / dt))
    return u * edge_taper(n, k, k)


def estimate_frf(u: np.ndarray, y: np.ndarray, dt: float, nperseg: int, overlap: float = 0.5,
                 channels=None, band: tuple[float, float] | None = None) -> FRF:
    """H1 estimate from inputs ``u`` (4, n) [m] and responses ``y`` (n_ch, n): see the module doc."""
    est = h1(u, y, 1.0 / dt, nperseg=nperseg, noverlap=int(round(nperseg * overlap)))
    f, H, syy = est.f, est.H, est.syy.T
    chans = tuple(channels) if channels is not None else tuple(f"y{i}" for i in range(H.shape[1]))
    fb = band if band is not None else (f[1], f[-1])
    inb = (f >= fb[0]) & (f <= fb[1])
    rms = np.sqrt(np.sum(syy[:, inb], axis=1) * (f[1] - f[0]))
    weights = 1.0 / np.where(rms > 0, rms, 1.0)
    info = {"nperseg": nperseg, "overlap": overlap, "segments": est.segments, "window": "hann", "estimator": "H1"}
    return FRF(f, H, est.coherence, condition_numbers(H, weights), weights, chans, dt, info)


def identify(vehicle, base: TestSpec | None, channels, cfg: IdentifyConfig | None = None,
             work_dir: str | Path = ".") -> tuple[FRF, object, LimitNote | None]:
    """Run the random drives on ``vehicle`` (rig parameters and sample period of ``base``) and estimate the FRF of
    ``channels``. The drive file is written to ``work_dir/identify_drive.csv``. Returns (FRF, RunResult, note)."""
    base = base if base is not None else TestSpec()
    dt = base.sample_period
    cfg = (cfg or IdentifyConfig()).validate(dt)
    chans = check_channels(channels)
    n = int(round(cfg.duration / dt)) + 1
    u, note = fit_to_limits(random_drives(cfg, n, dt), base.rig(), dt, cfg.limit_fraction)
    _, res = run_drive(u, base, vehicle, Path(work_dir) / "identify_drive.csv", test_id="twr_identify",
                       seed_offset=1000)
    if res.status != "finished":
        raise ParameterError("identification drive", res.reason, "a run within the actuator limits")
    k0 = int(round(cfg.settle / dt))
    cmd = res.actuator["command_displacement"][:, k0:]
    y = np.vstack([res.sensors[c][k0:] for c in chans])
    frf = estimate_frf(cmd, y, dt, cfg.nperseg, cfg.overlap, chans, cfg.band)
    frf.info.update({"config": dataclasses.asdict(cfg), "drive_rms_m": np.sqrt(np.mean(u * u, axis=1)).tolist(),
                     "limit_note": note.message if note else ""})
    return frf, res, note
