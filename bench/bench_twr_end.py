"""The end of a replicated drive (docs/control.md, "The end of the record"): prints figures, asserts nothing.

(d) delay: per post and drive octave, how long after a drive impulse its (channel-weighted) response has arrived
    (50 / 90 / 99 % of its energy), and how far into the future the inverse H+ reaches (its anti-causal part);
(b) wrap: the FFT update of an error in the window's last second, padded as in ``inverse.apply_lines`` and with
    twice the pad -- the largest difference, and the largest drive it puts into the record's first second;
(c) scored span (``TWRConfig.score``, ``--score``): the issue-14 demo (A, ISO class C, 20 s) and the class D target
    with events (F, bench_twr.py), 8 runs with the defaults, scored whole, 0-19 s and 0-18 s (the rest of the
    target a lead-out); and the same tests run 22 s, scored 0-20 s (A22, F22: 2 s more target than is scored);
    the drive error 0.5-20 Hz per post and run over the scored span, its last second and with 1 s edges out;
(e) the target continued past its end by an AR forecast of each channel (the target alone), the given part scored;
(a) time-domain least squares of the update (``EndLSQR``): the response after the window free, the drive (or its
    correction) pulled to rest over the post-roll and a ramp before it; 8 runs each, whole window scored.

``python bench/bench_twr_end.py [--only dbcae] [--post-roll-only]`` (default dbc; a: ~5 min; --post-roll-only: of
part a only the minimum-norm correction penalised in the post-roll alone).
"""

from __future__ import annotations

import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from bench_twr import events_target

from rig_sim.control import identify, iterate, target
from rig_sim.control.bands import band_weight
from rig_sim.control.inverse import apply_lines, future_reach, pseudo_inverse
from rig_sim.control.metrics import drive_error_spans
from rig_sim.engine.run import run_test
from rig_sim.layout import POST_LABELS
from rig_sim.model.params import load_vehicle
from rig_sim.paths import config_dir
from rig_sim.rig.description import load_test

OCTAVES = ((0.5, 1.0), (1.0, 2.0), (2.0, 4.0), (4.0, 8.0), (8.0, 20.0))


def arrival_times(frf, weights, fractions=(0.5, 0.9, 0.99)) -> np.ndarray:
    """(n_octaves, 4, n_fractions) [s]: time after a drive impulse band-limited to each octave by which that
    fraction of its weighted response energy (sum over channels) has arrived."""
    out = np.zeros((len(OCTAVES), 4, len(fractions)))
    dt = frf.dt
    for i, band in enumerate(OCTAVES):
        M = frf.H * weights[None, :, None] * band_weight(frf.f, band, 0.5)[:, None, None]
        h = np.fft.irfft(M, axis=0)  # (n, n_ch, 4): causal part at the start, anti-causal wrapped to the end
        n = h.shape[0]
        h = np.roll(h, n // 2, axis=0)  # t = 0 at n // 2
        e = np.sum(h * h, axis=1)  # (n, 4)
        c = np.cumsum(e, axis=0) / np.sum(e, axis=0)
        for j, fr in enumerate(fractions):
            out[i, :, j] = (np.argmax(c >= fr, axis=0) - n // 2) * dt
    return out


def inverse_reach(inv, fractions=(0.5, 0.9, 0.99)) -> tuple[np.ndarray, np.ndarray]:
    """Per post: the share of H+'s impulse-response energy at negative lag (drive from future response) and the
    lead [s] within which those fractions of that anti-causal energy lie. Inputs scaled to relative error."""
    M = inv.Hinv / inv.weights[None, None, :]
    g = np.fft.irfft(M, axis=0)  # (n, 4, n_ch)
    n = g.shape[0]
    e = np.sum(g * g, axis=2)  # (n, 4)
    anti = e[n // 2:][::-1]  # lag -1, -2, ... samples
    share = anti.sum(axis=0) / e.sum(axis=0)
    c = np.cumsum(anti, axis=0) / anti.sum(axis=0)
    reach = np.array([(np.argmax(c >= fr, axis=0) + 1) * inv_dt(inv) for fr in fractions]).T
    return share, reach


def inv_dt(inv) -> float:
    """Sample period of H+'s impulse response [s] (its grid reaches Nyquist)."""
    return 0.5 / inv.f[-1]


def part_d(frf, tg) -> None:
    from rig_sim.control.bands import band_energy

    t_in, _ = band_energy(tg.data, tg.dt, (0.5, 30.0))
    w = 1.0 / (np.sqrt(t_in) / tg.n)
    arr = arrival_times(frf.select(tg.channels), w)
    print("\n(d) response arrival after a drive impulse, 50 / 90 / 99 % of its weighted energy [s]")
    for i, band in enumerate(OCTAVES):
        print(f"  {band[0]:>4g}-{band[1]:<4g} Hz: " + "  ".join(
            f"{p} {arr[i, k, 0]:.3f}/{arr[i, k, 1]:.3f}/{arr[i, k, 2]:.3f}" for k, p in enumerate(POST_LABELS)))
    inv = pseudo_inverse(frf.select(tg.channels), (0.5, 30.0), w, limits=(0.09, 1.5, 200.0), limit_weight=0.3)
    share, reach = inverse_reach(inv)
    print("  inverse H+ (0.5-30 Hz): anti-causal share of its energy / lead holding 50, 90, 99 % of that part [s]")
    for k, p in enumerate(POST_LABELS):
        print(f"    {p}: {100 * share[k]:.1f} %  {reach[k, 0]:.3f} / {reach[k, 1]:.3f} / {reach[k, 2]:.3f}")


def part_b(frf, tg) -> None:
    sub = frf.select(tg.channels)
    from rig_sim.control.bands import band_energy

    t_in, _ = band_energy(tg.data, tg.dt, (0.5, 30.0))
    inv = pseudo_inverse(sub, (0.5, 30.0), 1.0 / (np.sqrt(t_in) / tg.n))
    n_pre = n_post = 1000
    e = np.zeros((len(tg.channels), n_pre + tg.n + n_post))
    e[:, n_pre + tg.n - 1000:n_pre + tg.n] = tg.data[:, -1000:]
    pad0 = int(round(2.0 / (inv.f[1] - inv.f[0]) / tg.dt))
    d1 = apply_lines(inv.f, inv.Hinv, e, tg.dt)
    d2 = apply_lines(inv.f, inv.Hinv, e, tg.dt, 2 * pad0)
    print(f"\n(b) FFT update of the last second's error: pad {pad0} samples vs {2 * pad0}: largest difference "
          f"{np.max(np.abs(d1 - d2)) / np.max(np.abs(d1)):.2e} of the largest drive; drive in the record's first "
          f"second {np.max(np.abs(d1[:, :1000])) / np.max(np.abs(d1)):.2e} of it (wrapped end -> start)")


def spans_for(res, true, lead_out: float, dt: float) -> np.ndarray:
    """(n_runs, 2, 4): drive error over [0, T - lead_out] and its last second, every run."""
    win = slice(res.n_pre, res.n_pre + res.target.n)
    t1 = res.target.n * dt - lead_out
    return np.array([drive_error_spans(it.drive[:, win], true, dt, (0.5, 20.0), ((0.0, t1), (t1 - 1.0, t1)))
                     for it in res.iterations])


def part_c(v, frf, tg, name: str, work: Path, score=None) -> None:
    t0 = time.perf_counter()
    res = iterate.replicate(tg, v, frf, iterate.TWRConfig(max_iterations=8, score=score), work_dir=work)
    reach = future_reach(res.inverse, 0.9)
    print(f"\n(c) {name}, target {tg.n * tg.dt:g} s, scored {res.score[0]:g}-{res.score[1]:g} s: "
          f"{len(res.iterations)} runs in {time.perf_counter() - t0:.1f} s; inverse reach (90 %) "
          + " ".join(f"{x:.2f}" for x in reach) + " s")
    print("  run  worst in-band %  | drive error FL FR RL RR [%]: scored span | its last second | 1 s edges out")
    for it in res.iterations:
        print(f"  {it.index:>3} {100 * it.worst_in_band:10.3f}       | "
              + " ".join(f"{100 * x:5.2f}" for x in it.drive_error_window) + " | "
              + " ".join(f"{100 * x:5.2f}" for x in it.drive_error_last_s) + " | "
              + " ".join(f"{100 * x:5.2f}" for x in it.drive_error))


class EndLSQR:
    """Stand-in for ``Inverse`` whose ``apply`` solves the update as a time-domain least squares (scipy ``lsqr``,
    started from the frequency-domain update H+ e): the channel-weighted error fitted up to the window's end only
    (the response after it free), the correction band-limited (H+'s band weight) and edge-tapered, plus
    ``mu`` / RMS(first update) times r(t) |u + du| (``on_drive``: the drive tapered to rest) or r(t) |du|, r 0 until
    ``ramp`` [s] before the window's end, a half-cosine to 1 at it, 1 over the post-roll."""

    def __init__(self, inv, frf, n_pre, n, n_post, dt, mu, ramp, on_drive, iters=60):
        self.inv, self.frf, self.dt, self.mu, self.iters, self.on_drive = inv, frf, dt, mu, iters, on_drive
        self.n_fit = n_pre + n
        N = n_pre + n + n_post
        from rig_sim.control.bands import edge_taper
        from rig_sim.control.spectra import interp_lines

        self.taper = edge_taper(N, n_pre, n_post)
        r = np.zeros(N)
        k = int(round(ramp / dt))
        if k > 0:
            r[self.n_fit - k:self.n_fit] = 0.5 * (1.0 - np.cos(np.pi * np.arange(k) / k))
        r[self.n_fit:] = 1.0
        self.r = r
        self.nfft = 1 << int(np.ceil(np.log2(N + 2 * int(round(2.0 / (frf.f[1] - frf.f[0]) / dt)))))
        fg = np.fft.rfftfreq(self.nfft, dt)
        self.G = interp_lines(fg, frf.f, frf.H * inv.weights[None, :, None])  # (nf, n_ch, 4)
        self.bw = np.interp(fg, inv.f, band_weight(inv.f, inv.band, inv.edge))
        self.u = np.zeros((4, N))
        self.lam = None
        self.N = N

    def _filt(self, x, M):
        X = np.fft.rfft(x, self.nfft, axis=1)
        return np.fft.irfft(np.einsum("fab,bf->af", M, X) if M.ndim == 3 else M[None, :] * X, self.nfft,
                            axis=1)[:, :self.N]

    def apply(self, e, dt, pad=None):
        from scipy.sparse.linalg import LinearOperator, lsqr

        N, nch, nf = self.N, e.shape[0], self.n_fit
        Gh = np.conj(np.transpose(self.G, (0, 2, 1)))
        du0 = self.inv.apply(e, dt)
        if self.lam is None:
            self.lam = self.mu / np.sqrt(np.mean(du0[:, :nf] ** 2))
        lam = self.lam
        w = self.inv.weights[:, None]

        def mv(v):
            du = self.taper * self._filt(v.reshape(4, N), self.bw)
            y = self._filt(du, self.G)[:, :nf]
            return np.concatenate([y.ravel(), (lam * self.r * du).ravel()])

        def rmv(z):
            y = np.zeros((nch, N))
            y[:, :nf] = z[:nch * nf].reshape(nch, nf)
            g = self._filt(y, Gh) + lam * self.r * z[nch * nf:].reshape(4, N)
            return self._filt(self.taper * g, self.bw).ravel()

        A = LinearOperator((nch * nf + 4 * N, 4 * N), matvec=mv, rmatvec=rmv)
        reg = -lam * self.r * self.u if self.on_drive else np.zeros((4, N))
        b = np.concatenate([(w * e[:, :nf]).ravel(), reg.ravel()])
        v = lsqr(A, b, x0=du0.ravel(), iter_lim=self.iters)[0]
        du = self.taper * self._filt(v.reshape(4, N), self.bw)
        self.u = self.u + du
        return du / self.taper.clip(1e-300)  # replicate multiplies by the taper again


def end_lsqr_factory(real, sub, tg, mu, ramp, on_drive):
    """A ``pseudo_inverse`` stand-in that wraps the real H+ in ``EndLSQR`` (1 s pre- and post-roll)."""
    n_roll = int(round(1.0 / tg.dt))
    return lambda *a, **k: EndLSQR(real(*a, **k), sub, n_roll, tg.n, n_roll, tg.dt, mu, ramp, on_drive)


def part_a(v, frf, tg, name: str, work: Path) -> None:
    variants = ((0.1, 0.5, True), (0.3, 0.5, True), (0.3, 1.0, False), (1.0, 0.5, True), (0.1, 0.0, False),
                (0.3, 0.0, False))
    if "--post-roll-only" in sys.argv:  # the minimum-norm correction in the post-roll alone
        variants = variants[4:]
    for mu, ramp, on_drive in variants:
        real = iterate.pseudo_inverse
        patched = end_lsqr_factory(real, frf.select(tg.channels), tg, mu, ramp, on_drive)
        iterate.pseudo_inverse = patched
        try:
            t0 = time.perf_counter()
            res = iterate.replicate(tg, v, frf, iterate.TWRConfig(max_iterations=8, free_end_passes=0),
                                    work_dir=work)
        finally:
            iterate.pseudo_inverse = real
        print(f"\n(a) {name}: mu {mu}, ramp {ramp} s, on {'u + du' if on_drive else 'du'}: "
              f"{time.perf_counter() - t0:.1f} s; worst in-band per run "
              + " ".join(f"{100 * it.worst_in_band:.3f}" for it in res.iterations) + " %")
        sp = spans_for(res, tg.true_drive, 0.0, tg.dt)
        for k, s in enumerate(sp):
            print(f"    run {k}: " + " ".join(f"{100 * x:5.2f}" for x in s[0]) + " | "
                  + " ".join(f"{100 * x:5.2f}" for x in s[1]))


def ar_extend(tg, seconds: float = 2.0, order: int = 60, step: int = 10):
    """The target continued past its end by an autoregressive forecast of each channel (least squares AR(order)
    on the target decimated by ``step``; the forecast upsampled back; the part the forecast cannot carry, the
    target's last high-frequency value, faded out over 50 ms). Uses the target alone."""
    from scipy import signal

    n_ext = int(round(seconds / tg.dt))
    out = np.zeros((tg.data.shape[0], tg.n + n_ext))
    out[:, :tg.n] = tg.data
    for c, y in enumerate(tg.data):
        lo = signal.decimate(y, step, ftype="fir", zero_phase=True)
        X = np.column_stack([lo[order - k - 1:lo.size - k - 1] for k in range(order)])
        a, *_ = np.linalg.lstsq(X, lo[order:], rcond=None)
        hist = list(lo[-order:])
        fc = []
        for _ in range(n_ext // step + 2):
            nxt = float(np.dot(a, hist[::-1][:order]))
            fc.append(nxt)
            hist = [*hist[1:], nxt]
        up = signal.resample_poly(np.concatenate([lo[-4:], fc]), step, 1)[4 * step:4 * step + n_ext]
        fade = 0.5 * (1.0 + np.cos(np.pi * np.minimum(np.arange(n_ext) * tg.dt / 0.05, 1.0)))
        out[c, tg.n:] = up + (y[-1] - up[0]) * fade  # no step at the joint
    true = None if tg.true_drive is None else np.pad(tg.true_drive, ((0, 0), (0, n_ext)))
    return dataclasses.replace(tg, data=out, true_drive=true)


def part_e(v, frf, tg, name: str, work: Path, seconds: float) -> None:
    ext = ar_extend(tg, seconds)
    res = iterate.replicate(ext, v, frf, iterate.TWRConfig(max_iterations=8, score=(0.0, tg.n * tg.dt)),
                            work_dir=work)
    win = slice(res.n_pre, res.n_pre + tg.n)
    print(f"\n(e) {name}: target continued {seconds:g} s by an AR forecast, scored over the given target; drive "
          "error cut to the given target [%] (comparable to the whole-target figures): window | last second")
    for it in res.iterations:
        sp = drive_error_spans(it.drive[:, win], tg.true_drive, tg.dt, (0.5, 20.0),
                               ((0.0, np.inf), (-1.0, np.inf)))
        print(f"  run {it.index}: in-band {100 * it.worst_in_band:.3f} % | "
              + " ".join(f"{100 * x:5.2f}" for x in sp[0]) + " | " + " ".join(f"{100 * x:5.2f}" for x in sp[1]))


def main() -> None:
    only = sys.argv[sys.argv.index("--only") + 1] if "--only" in sys.argv else "dbc"
    v = load_vehicle()
    work = Path(tempfile.mkdtemp(prefix="bench_twr_end_"))
    spec = load_test(config_dir() / "tests" / "iso_road.yaml")
    tg = target.from_run(run_test(spec, v))
    frf, _, _ = identify.identify(v, iterate.base_spec(tg), tg.channels, identify.IdentifyConfig(), work / "id")
    if "d" in only:
        part_d(frf, tg)
    if "b" in only:
        part_b(frf, tg)
    if "a" in only:
        part_a(v, frf, tg, "A", work / "aa")
        part_a(v, frf, events_target(v), "F", work / "af")
    if "e" in only:
        for sec in (1.0, 2.0):
            part_e(v, frf, tg, "A", work / "ea", sec)
            part_e(v, frf, events_target(v), "F", work / "ef", sec)
    if "c" in only:
        tg22, tg23 = (target.from_run(run_test(spec.replace(duration=d), v)) for d in (22.0, 23.0))
        for name, t, score in (("A: issue-14 demo", tg, None), ("A", tg, (0.0, 19.0)), ("A", tg, (0.0, 18.0)),
                               ("A22: the demo's road test run 22 s", tg22, (0.0, 20.0)),
                               ("A23: the demo's road test run 23 s", tg23, (0.0, 20.0))):
            part_c(v, frf, t, name, work / "a", score)
        tf, tf22, tf23 = events_target(v), *(events_target(v, d, last_bump=18.4) for d in (22.0, 23.0))
        for name, t, score in (("F: class D + events", tf, None), ("F", tf, (0.0, 19.0)), ("F", tf, (0.0, 18.0)),
                               ("F22: class D + events run 22 s (last bump at 18.4 s)", tf22, (0.0, 20.0)),
                               ("F23: the same run 23 s", tf23, (0.0, 20.0))):
            part_c(v, frf, t, name, work / "f", score)
    print(f"\nload average: {os.getloadavg()}")


if __name__ == "__main__":
    main()
