"""Time waveform replication (rig_sim.control): bands, metrics, H1 FRF, regularised inverse, limits, target files,
and the whole iteration on the full vehicle (a short ISO road record; the full demo is bench/bench_twr.py)."""

from __future__ import annotations

import dataclasses
import itertools
import json
import warnings

import numpy as np
import pytest
from scipy import signal

from rig_sim.control import bands, drive, identify, inverse, iterate, metrics, target
from rig_sim.errors import ParameterError
from rig_sim.formats.units import G0
from rig_sim.rig.description import RigParameters, TestSpec, load_test
from rig_sim.rig.profiles import load_drive_file

DT = 0.001


# ------------------------------------------------------------------------------------------ bands, metrics
def test_band_weight_and_tapers():
    f = np.linspace(0.0, 200.0, 200_001)
    w = bands.band_weight(f, (0.5, 30.0), edge=1.0)
    assert np.all(w[(f >= 0.5) & (f <= 30.0)] == 1.0)
    assert np.all(w[(f <= 0.25) | (f >= 60.0)] == 0.0)
    assert np.max(np.abs(np.diff(w))) < 0.01  # no step anywhere
    assert 0.0 < bands.band_weight(np.array([45.0]), (0.5, 30.0))[0] < 1.0
    t = bands.edge_taper(1000, 100, 50)
    assert t[0] == 0.0 and abs(t[-1]) < 1e-12 and np.all(t[100:950] == 1.0)
    with pytest.raises(ParameterError, match="band"):
        bands.check_band((30.0, 0.5))


def test_metrics_exact_cases():
    rng = np.random.default_rng(3)
    x = rng.standard_normal((2, 4096))
    names = ("a", "b")
    perfect = metrics.channel_metrics(names, x, x, DT, (1.0, 100.0))
    assert all(m.in_band == 0.0 and m.full_band == 0.0 and m.trac == pytest.approx(1.0) for m in perfect)
    # a response that is the target's in-band part exactly: in-band error 0, full-band error = the floor
    y = bands.band_filter(x, DT, (1.0, 100.0))
    ms = metrics.channel_metrics(names, x, y, DT, (1.0, 100.0))
    for m in ms:
        assert m.in_band < 1e-12 and m.trac_in_band == pytest.approx(1.0)
        assert m.full_band == pytest.approx(m.floor, rel=1e-9)
        assert m.floor == pytest.approx(np.sqrt(1.0 - 99.0 / 500.0), rel=0.05)  # white noise: 99 of 500 Hz in band
    assert metrics.trac(x[0], 3.0 * x[0])[0] == pytest.approx(1.0)
    assert metrics.trac(x[0], x[1])[0] < 0.01
    u = rng.standard_normal((4, 8000))
    assert np.allclose(metrics.drive_error(1.1 * u, u, DT, (0.5, 20.0), 1.0), 0.1)
    # a large difference below the band does not leak into the drive error (an FFT brick wall would)
    t = np.arange(20_000) * DT
    true = np.vstack([np.sin(2 * np.pi * 3.0 * t + k) for k in range(4)]) * 1e-3
    found = true + 0.002 * np.sin(2 * np.pi * 0.13 * t)  # twice the in-band amplitude, at 0.13 Hz
    assert np.max(metrics.drive_error(found, true, DT, (0.5, 20.0), 1.0)) < 0.005
    brick = bands.band_filter(found - true, DT, (0.5, 20.0))[:, 1000:-1000]
    assert np.sqrt(np.mean(brick**2)) > 0.01 * np.sqrt(np.mean(true**2))  # what an FFT brick wall would report


# ------------------------------------------------------------------------------------------ FRF and inverse
def _linear_system(u: np.ndarray):
    """Three outputs of four inputs through known 2nd-order filters (discrete, exact frequency responses)."""
    b1, a1 = signal.butter(2, 8.0, fs=1 / DT)
    b2, a2 = signal.butter(2, 25.0, fs=1 / DT)
    gains = np.array([[1.0, 0.5, -0.2, 0.1], [0.3, -1.0, 0.4, 0.2], [0.2, 0.1, 0.7, -0.9]])
    y = np.vstack([signal.lfilter(b1, a1, gains[0] @ u), signal.lfilter(b2, a2, gains[1] @ u),
                   signal.lfilter(b1, a1, signal.lfilter(b2, a2, gains[2] @ u))])

    def true_H(f):
        _, h1 = signal.freqz(b1, a1, worN=f, fs=1 / DT)
        _, h2 = signal.freqz(b2, a2, worN=f, fs=1 / DT)
        return np.stack([h1[:, None] * gains[0], h2[:, None] * gains[1], (h1 * h2)[:, None] * gains[2]], axis=1)

    return y, true_H


def test_h1_frf_of_a_known_mimo_system():
    rng = np.random.default_rng(1)
    u = rng.standard_normal((4, 200_000)) * 1e-3
    y, true_H = _linear_system(u)
    frf = identify.estimate_frf(u, y, DT, 2048, 0.5, ("c1", "c2", "c3"), (1.0, 40.0))
    m = (frf.f >= 1.0) & (frf.f <= 40.0)
    Ht = true_H(frf.f[m])
    err = np.abs(frf.H[m] - Ht) / np.abs(Ht).max(axis=(1, 2), keepdims=True)
    assert np.max(err) < 0.02
    assert np.min(frf.coherence[m]) > 0.99
    w = frf.weights
    assert np.allclose(frf.cond[m], identify.condition_numbers(Ht, w), rtol=0.05)
    # a channel that is pure noise has no coherence
    y2 = np.vstack([y, rng.standard_normal(u.shape[1])])
    frf2 = identify.estimate_frf(u, y2, DT, 2048, 0.5, ("c1", "c2", "c3", "n"))
    assert np.mean(frf2.coherence[m, 3]) < 0.05 and np.max(frf2.coherence[m, 3]) < 0.15  # bias ~ 4 / averages


def test_pseudo_inverse_least_squares_and_band():
    rng = np.random.default_rng(2)
    f = np.linspace(0.0, 100.0, 201)
    H = rng.standard_normal((f.size, 7, 4)) + 1j * rng.standard_normal((f.size, 7, 4))
    frf = identify.FRF(f, H, np.ones((f.size, 7)), identify.condition_numbers(H, np.ones(7)), np.ones(7),
                       target.DEFAULT_CHANNELS, DT)
    inv = inverse.pseudo_inverse(frf, (5.0, 30.0), method="tikhonov", beta=1e-6)
    inb = (f >= 5.0) & (f <= 30.0)
    eye = np.einsum("fpc,fcq->fpq", inv.Hinv, H)
    assert np.allclose(eye[inb], np.eye(4), atol=1e-8)  # left inverse of a tall H: least squares
    assert np.all(inv.Hinv[(f < 2.5) | (f > 60.0)] == 0.0)  # nothing outside the band and its edges
    lstsq = np.linalg.lstsq(H[40], np.ones(7), rcond=None)[0]
    assert np.allclose(inv.Hinv[40] @ np.ones(7), lstsq, atol=1e-8)
    # SVD truncation drops the weak direction of a nearly rank-3 H; Tikhonov damps it
    Hs = H.copy()
    Hs[:, :, 3] = Hs[:, :, 2] + 1e-6 * Hs[:, :, 3]
    frf_s = identify.FRF(f, Hs, frf.coherence, frf.cond, np.ones(7), frf.channels, DT)
    for method in ("svd", "tikhonov"):
        inv_s = inverse.pseudo_inverse(frf_s, (5.0, 30.0), method=method, beta=1e-3)
        assert np.max(np.abs(inv_s.Hinv[inb])) < 1e3  # no 1e6 blow-up
    with pytest.raises(ParameterError, match="method"):
        inverse.pseudo_inverse(frf, method="magic")


def test_inverse_apply_recovers_a_band_limited_input():
    rng = np.random.default_rng(4)
    n = 40_000
    u = bands.band_filter(rng.standard_normal((4, n)) * 1e-3, DT, (2.0, 20.0)) * bands.edge_taper(n, 2000, 2000)
    y, true_H = _linear_system(u)
    f = np.fft.rfftfreq(8192, DT)
    frf = identify.FRF(f, true_H(f), np.ones((f.size, 3)), np.ones(f.size), np.ones(3), ("c1", "c2", "c3"), DT)
    inv = inverse.pseudo_inverse(frf, (1.0, 40.0), method="tikhonov", beta=0.0)
    u_hat = inv.apply(y, DT)
    # 3 outputs, 4 inputs: the minimum-norm drive reproduces the outputs, not the drive
    y_hat, _ = _linear_system(u_hat)
    sl = slice(3000, n - 3000)
    assert np.sqrt(np.mean((y_hat[:, sl] - y[:, sl]) ** 2)) < 0.01 * np.sqrt(np.mean(y[:, sl] ** 2))


# ------------------------------------------------------------------------------------------ drives, targets
def test_limit_scaling_names_the_limit(tmp_path):
    rig = RigParameters()
    t = np.arange(5000) * DT
    small = 0.002 * np.sin(2 * np.pi * 2.0 * t)[None, :].repeat(4, 0) * bands.edge_taper(5000, 500, 500)
    same, note = drive.fit_to_limits(small, rig, DT, 0.9)
    assert note is None and same is small
    big = small.copy()
    big[2] = 0.015 * np.sin(2 * np.pi * 20.0 * t) * bands.edge_taper(5000, 500, 500)  # ~240 m/s^2 on RL
    scaled, note = drive.fit_to_limits(big, rig, DT, 0.9)
    assert note is not None and note.post == "RL" and note.limit == "acceleration"
    assert "RL acceleration" in note.message and note.scale < 1.0
    assert note.f == pytest.approx(20.0, abs=0.3) and 0.5 <= note.t <= 4.5  # which frequency, and when
    _, _, a = drive.servo_response(scaled, rig, DT)
    assert np.max(np.abs(a)) == pytest.approx(0.9 * rig.acceleration_limit, rel=1e-6)
    p = drive.write_drive_file(tmp_path / "d.csv", scaled, DT)
    tf, zf = load_drive_file(p)  # the rig's own loader accepts it
    assert np.allclose(zf, scaled, atol=1e-14) and tf[1] == pytest.approx(DT)


def test_target_csv_round_trip_units_and_errors(tmp_path):
    rng = np.random.default_rng(5)
    tg = target.Target(("acc_cg", "disp_strut_fl"), rng.standard_normal((2, 500)) * [[1.0], [0.01]], DT)
    back = target.from_csv(target.write_csv(tg, tmp_path / "t.csv"))
    assert back.channels == tg.channels and back.dt == DT and np.allclose(back.data, tg.data, rtol=1e-11)
    (tmp_path / "g.csv").write_text("t [s],acc_cg [g],disp_strut_fl [mm]\n"
                                    + "\n".join(f"{k * DT},{0.1},{2.0}" for k in range(100)))
    g = target.load_target(tmp_path / "g.csv")
    assert g.data[0, 0] == pytest.approx(0.1 * 9.80665) and g.data[1, 0] == pytest.approx(0.002)
    (tmp_path / "bad.csv").write_text("t [s],acc_cg\n0,1\n0.001,2\n0.002,3\n")
    with pytest.raises(ParameterError, match="name \\[unit\\]"):
        target.from_csv(tmp_path / "bad.csv")
    (tmp_path / "bad2.csv").write_text("t [s],acc_cg [furlong]\n0,1\n0.001,2\n0.002,3\n")
    with pytest.raises(ParameterError, match="unit of acc_cg"):
        target.from_csv(tmp_path / "bad2.csv")
    with pytest.raises(ParameterError, match="channels"):
        target.check_channels(["acc_nose"])
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "junk_0.mcap").write_bytes(b"not an mcap file at all")
    with warnings.catch_warnings(), pytest.raises(ParameterError, match="target"):
        warnings.simplefilter("ignore")  # the reader warns that the folder has no metadata.yaml
        target.load_target(tmp_path / "junk")


# ------------------------------------------------------------------------------------------ the whole loop
@pytest.fixture(scope="module")
def short_demo(tmp_path_factory):
    """A 6 s ISO class C target from the full vehicle, an FRF from 60 s of random drives, four runs; returns
    (target, FRF, identification run, TWRResult, target run)."""
    from rig_sim.engine.run import run_test
    from rig_sim.model.params import load_vehicle
    from rig_sim.paths import config_dir

    work = tmp_path_factory.mktemp("twr")
    vehicle = load_vehicle()
    spec = load_test(config_dir() / "tests" / "iso_road.yaml").replace(duration=6.0)
    run = run_test(spec, vehicle)
    tg = target.from_run(run)
    cfg = identify.IdentifyConfig()  # the defaults: 60 s, 16384-sample segments
    frf, id_run, _note = identify.identify(vehicle, iterate.base_spec(tg), tg.channels, cfg, work)
    res = iterate.replicate(tg, vehicle, frf, iterate.TWRConfig(max_iterations=4), work_dir=work)
    return tg, frf, id_run, res, run


def test_identification_of_the_vehicle(short_demo):
    _, frf, id_run, _, _ = short_demo
    assert id_run.status == "finished"
    cmd = id_run.actuator["command_displacement"]
    c = np.corrcoef(cmd[:, 1000:])
    assert np.max(np.abs(c - np.eye(4))) < 0.15  # uncorrelated posts
    m = (frf.f >= 2.0) & (frf.f <= 30.0)
    assert np.min(frf.coherence[m]) > 0.98  # noise-free, nearly linear: coherence ~ 1
    assert np.all(np.isfinite(frf.cond[m])) and np.max(frf.cond[m]) < 100.0
    # a front post moves its own string pot far more than the other side's at wheel hop
    k = np.argmin(np.abs(frf.f - 12.0))
    i_fl = frf.channels.index("disp_strut_fl")
    assert abs(frf.H[k, i_fl, 0]) > 3.0 * abs(frf.H[k, i_fl, 1])


def test_frf_store_and_select(short_demo, tmp_path):
    _, frf, _, _, _ = short_demo
    back = identify.FRF.load(frf.save(tmp_path / "frf.npz"))
    assert np.array_equal(back.H, frf.H) and back.channels == frf.channels
    assert back.info == json.loads(json.dumps(frf.info))  # its plot: the CLI test's frf.png
    sub = frf.select(["acc_cg", "disp_strut_fl"])
    assert np.array_equal(sub.H[:, 0], frf.H[:, frf.channels.index("acc_cg")])


def test_iteration_converges_on_the_full_vehicle(short_demo):
    _, _, _, res, _ = short_demo
    worst = [it.worst_in_band for it in res.iterations]
    assert worst[0] < 0.3  # u0 = H+ y_target already close
    assert all(b < a for a, b in itertools.pairwise(worst))  # every run better
    assert worst[-1] < 0.02 and worst[-1] < worst[0] / 5.0  # short record; the 20 s demo: bench/bench_twr.py
    last = res.iterations[-1]
    assert min(m.trac_in_band for m in last.metrics) > 0.999
    # outside the band the drive adds nothing the target lacks: full-band error within floor + in-band error
    assert all(m.full_band <= m.floor + m.in_band + 0.005 for m in last.metrics)
    assert max(m.full_band for m in last.metrics) > 3.0 * worst[-1]  # and the floor is what remains
    assert np.max(last.drive_error) < 0.15  # the found drive is the road's, in 0.5-20 Hz
    u = last.drive
    assert np.all(u[:, 0] == 0.0) and np.all(np.abs(u[:, -1]) < 1e-12)  # starts and ends at rest


def test_free_end_solves_the_window_alone():
    """After enough passes the error after the window is what the correction itself produces there (a fixed
    point), i.e. the correction is the least squares on the window with the response after it free."""
    rng = np.random.default_rng(6)
    n_pre, n, n_post = 500, 6000, 1000
    u = bands.band_filter(rng.standard_normal((4, n)) * 1e-3, DT, (2.0, 20.0))
    y, true_H = _linear_system(u)
    f = np.fft.rfftfreq(4096, DT)
    frf = identify.FRF(f, true_H(f), np.ones((f.size, 3)), np.ones(f.size), np.ones(3), ("c1", "c2", "c3"), DT)
    inv = inverse.pseudo_inverse(frf, (1.0, 40.0), beta=1e-3)
    taper = bands.edge_taper(n_pre + n + n_post, n_pre, n_post)
    e0 = iterate.extend_error(y, n_pre, n_post)
    e = iterate.free_end(e0, inv, frf, taper, n_pre + n, DT, 40)
    again = inverse.apply_lines(f, frf.H, inv.apply(e, DT) * taper, DT)[:, n_pre + n:]
    assert np.max(np.abs(again - e[:, n_pre + n:])) < 0.02 * np.max(np.abs(y))
    assert np.array_equal(e[:, :n_pre + n], e0[:, :n_pre + n])  # only the part after the window changes
    exact = metrics.drive_error_spans(1.1 * u, u, DT)
    assert np.allclose(exact, 0.1)  # the windowed drive error, ends included


def test_cli_twr_on_a_csv_target(short_demo, tmp_path, capsys):
    from rig_sim.bag.reader import open_bag
    from rig_sim.cli import main

    tg, frf, _, _, _ = short_demo
    tg = dataclasses.replace(tg, data=tg.data[:, :3001], true_drive=tg.true_drive[:, :3001])  # plumbing: 3 s do
    csv = target.write_csv(tg, tmp_path / "target.csv")
    frf_path = frf.save(tmp_path / "frf_in.npz")
    out = tmp_path / "out"
    rc = main(["twr", "--target", str(csv), "--frf", str(frf_path), "--iterations", "2", "--tolerance", "0",
               "-o", str(out)])
    assert rc == 0
    assert "iteration 1" in capsys.readouterr().out
    head = (out / "drive.csv").read_text().splitlines()[:3]
    assert "target t = 0 is drive t = 1 s" in head[1] and head[2] == "t,fl,fr,rl,rr"  # nothing scored apart
    assert "target t = 0 is drive t = 1 s" in (out / "drive.yaml").read_text()
    assert "wall time end to end [s]" in (out / "report.md").read_text()
    for name in ("drive.csv", "drive.yaml", "frf.npz", "frf.png", "report.md", "report.json", "convergence.png"):
        assert (out / name).is_file(), name
    assert (out / "frf.png").stat().st_size > 20_000
    replay = load_test(out / "drive.yaml")
    assert replay.profile == "drive_file" and replay.start_delay == 0.0
    tf, zf = load_drive_file(out / "drive.csv")
    assert zf.shape[0] == 4 and tf.size == round(replay.duration / replay.sample_period) + 1
    with open_bag(out / "bags" / "iteration_01") as bag:
        s = bag.read("/suspension/sensors")
    assert len(s) == tf.size
    assert "| acc_cg |" in (out / "report.md").read_text()
    # the tolerance (default 1 %) not reached in one run: exit 1 and a line naming the channel; a scored span is
    # said in the drive file, and the note on the target's end says how much lead-out the inverse needs
    assert main(["twr", "--target", str(csv), "--frf", str(frf_path), "--iterations", "1", "--no-bags",
                 "--no-figures", "--score", "0", "1", "-o", str(tmp_path / "one")]) == 1
    printed = capsys.readouterr().out.strip().splitlines()
    assert printed[-1].startswith("twr: NOT reached: ") and "> --tolerance 1 % after 1 runs" in printed[-1]
    assert any("the inverse reaches" in ln and "the scored span ends 2.00 s before it" in ln for ln in printed)
    assert "scored: target 0-1 s" in (tmp_path / "one" / "drive.csv").read_text().splitlines()[2]
    assert not list((tmp_path / "one").glob("*.png")) and (tmp_path / "one" / "report.md").is_file()
    assert json.loads((tmp_path / "one" / "report.json").read_text())["target"]["scored_span_s"] == [0.0, 1.0]
    # bad input: one line, exit 2
    assert main(["twr", "--target", str(csv), "--band", "30", "0.5", "-o", str(tmp_path / "x")]) == 2
    assert "band" in capsys.readouterr().err
    assert main(["twr", "--target", str(csv), "--score", "0", "9", "-o", str(tmp_path / "y")]) == 2
    err = capsys.readouterr().err.strip()
    assert "score" in err and "3.001 s (the target" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "y").exists()


def test_a_scored_span_is_judged_on_its_own(short_demo, tmp_path):
    """--score: errors over the span only, the band split made on the whole window (a cut mid-motion does not
    leak out-of-band error into the band); the whole window scored is the plain definition."""
    tg, frf, _, _, _ = short_demo
    from rig_sim.model.params import load_vehicle

    res = iterate.replicate(tg, load_vehicle(), frf, iterate.TWRConfig(max_iterations=1, score=(0.0, 4.0)),
                            work_dir=tmp_path)
    it = res.iterations[0]
    assert res.score == (0.0, 4.0)
    span = slice(0, 4000)
    e_b = bands.band_filter(tg.data - it.response, DT, (0.5, 30.0))[:, span]
    t_b = bands.band_filter(tg.data, DT, (0.5, 30.0))[:, span]
    assert np.allclose([m.in_band for m in it.metrics], np.sqrt(np.sum(e_b**2, 1) / np.sum(t_b**2, 1)), rtol=1e-12)
    win = slice(res.n_pre, res.n_pre + tg.n)
    rows = metrics.scored_drive_errors(it.drive[:, win], tg.true_drive, DT, (0.5, 20.0), (0.0, 4.0))
    assert np.array_equal(rows[0], it.drive_error) and np.array_equal(rows[2], it.drive_error_last_s)
    whole = metrics.channel_metrics(tg.channels, tg.data, it.response, DT, (0.5, 30.0))
    e_in, _ = bands.band_energy(tg.data - it.response, DT, (0.5, 30.0))
    t_in, _ = bands.band_energy(tg.data, DT, (0.5, 30.0))
    assert np.allclose([m.in_band for m in whole], np.sqrt(e_in / t_in), rtol=1e-9)  # Parseval: the FFT definition
    full = metrics.drive_error(it.drive[:, win], tg.true_drive, DT)
    assert np.allclose(metrics.scored_drive_errors(it.drive[:, win], tg.true_drive, DT, (0.5, 20.0),
                                                   (0.0, tg.n * DT))[0], full, rtol=1e-9)
    with pytest.raises(ParameterError, match="score"):
        iterate.replicate(tg, None, frf, iterate.TWRConfig(score=(0.0, 9.0)), work_dir=tmp_path)
    with pytest.raises(ParameterError, match="score"):
        iterate.TWRConfig(score=(3.0, 1.0)).validate(DT)


def test_lead_out_fixes_the_end_of_the_scored_drive(short_demo):
    """The drive's last second is weakly fixed by a target that ends there (the inverse is mostly anti-causal);
    with 2 s of target after the scored span its last second is as well fixed as the rest, and the drive error
    over the span falls at every run on every post (the iteration is the same: a span changes what is judged)."""
    tg, _, _, res, _ = short_demo
    win = slice(res.n_pre, res.n_pre + tg.n)
    whole, led = ([metrics.scored_drive_errors(it.drive[:, win], tg.true_drive, DT, (0.5, 20.0), (0.0, t1))
                   for it in res.iterations] for t1 in (tg.n * DT, tg.n * DT - 2.0))
    assert np.max(whole[-1][2]) > 0.05  # the target's own last second: several per cent off
    assert np.max(led[-1][2]) < 0.03 and np.max(led[-1][2]) < 0.2 * np.max(whole[-1][2])
    span = np.array([e[1] for e in led])  # (runs, 4) over the scored span
    assert np.all(np.diff(span, axis=0) < 0.0), span.round(4)


def test_future_reach_of_the_inverse_of_a_delay():
    """The inverse of a pure delay d is a lead d: the drive needs the response d seconds ahead (anti-causal)."""
    f = np.fft.rfftfreq(8192, DT)
    d = 0.2
    H = np.exp(-2j * np.pi * f * d)[:, None, None] * np.eye(4)[None]
    frf = identify.FRF(f, H, np.ones((f.size, 4)), np.ones(f.size), np.ones(4), ("c1", "c2", "c3", "c4"), DT)
    reach = inverse.future_reach(inverse.pseudo_inverse(frf, (1.0, 40.0)), 0.9)
    assert reach.shape == (4,) and np.all((reach > 0.19) & (reach < 0.25))
    later = dataclasses.replace(frf, H=H * np.exp(-2j * np.pi * f * 0.3)[:, None, None])  # a delay of 0.5 s
    assert np.all(np.abs(inverse.future_reach(inverse.pseudo_inverse(later, (1.0, 40.0)), 0.9) - reach - 0.3) < 0.01)


def test_one_validator_for_the_settings():
    from rig_sim.control.checks import Field, check_fields
    from rig_sim.control.random_control import RandomConfig

    for cfg, field, allowed in ((iterate.TWRConfig(gain=3.0), "gain", "0 < gain <= 2"),
                                (iterate.TWRConfig(max_iterations=2.0), "max_iterations", "an integer 1 .. 100"),
                                (iterate.TWRConfig(pre_roll=float("nan")), "pre_roll", "0 .. 60 s")):
        with pytest.raises(ParameterError) as exc:
            cfg.validate(DT)
        assert exc.value.field == field and exc.value.allowed == allowed and "\n" not in str(exc.value)
    with pytest.raises(ParameterError, match=r"identify\.overlap.*0 <= overlap < 1"):
        identify.IdentifyConfig(overlap=1.0).validate(DT)
    with pytest.raises(ParameterError, match=r"frames.*an integer 1 \.\. 100000"):
        RandomConfig(frames=True).validate()  # a bool is not a count
    ok = type("S", (), {"x": 5, "y": 0.5})()
    check_fields(ok, (Field("x", 1, 5, integer=True), Field("y", 0.0, 1.0, lo_open=True, hi_open=True)))
    assert Field("t", 0.0, note="0: off").allowed() == ">= 0 (0: off)"


def test_unit_check_flags_g_and_mm_mislabels(short_demo):
    from rig_sim.control import unitcheck

    tg, frf, _, _, _ = short_demo
    assert unitcheck.range_notes(tg) == [] and unitcheck.consistency_notes(tg, frf, (0.5, 30.0)) == []
    bad = dataclasses.replace(tg, data=tg.data.copy())
    bad.data[tg.channels.index("acc_cg")] *= G0  # 'acc_cg [g]' on data in m/s^2
    bad.data[tg.channels.index("disp_strut_fr")] *= 1e-3  # 'disp_strut_fr [mm]' on data in m
    notes = unitcheck.consistency_notes(bad, frf, (0.5, 30.0))
    assert len(notes) == 2
    assert any("acc_cg" in n and "factor 9.807" in n and "unit g on data in m/s^2" in n for n in notes)
    assert any("disp_strut_fr" in n and "factor 0.001" in n and "unit mm on data in m" in n for n in notes)
    tiny = dataclasses.replace(tg, data=tg.data * 1e-4)
    assert any("outside the plausible" in n for n in unitcheck.range_notes(tiny))


def test_target_from_a_bag_equals_the_run(short_demo, tmp_path):
    from rig_sim.recording import write_run_bag

    tg, run = short_demo[0], short_demo[4]
    bag = write_run_bag(run, tmp_path / "bag", start_ns=1_700_000_000_000_000_000)
    back = target.load_target(bag)
    assert back.channels == target.DEFAULT_CHANNELS and back.dt == DT
    assert np.array_equal(back.data, tg.data)
    assert np.array_equal(back.true_drive, tg.true_drive)
    assert back.spec is not None and back.spec.profile == "iso_shaping" and back.spec.duration == 6.0


def test_base_spec_keeps_the_rig():
    spec = TestSpec(parameters_yaml="velocity_limit: 1.5\n")
    tg = target.Target(("acc_cg",), np.zeros((1, 100)), 0.002, spec=spec)
    b = iterate.base_spec(tg)
    assert b.sample_period == 0.002 and b.rig().velocity_limit == 1.5 and b.profile == "drive_file"
    # every run draws its own sensor noise (a real rig never repeats its noise): distinct seeds per run
    seeds = {drive.drive_spec(b, "d.csv", 100, 0.002, seed_offset=k).seed for k in range(5)}
    assert len(seeds) == 5
