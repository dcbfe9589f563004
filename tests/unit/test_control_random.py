"""MIMO random vibration control (rig_sim.control: spectra, random_spec, laws, synthesis, random_control): CPSD
estimates against scipy, spec breakpoints and units, the pseudo-inverse law against a plain-numpy oracle, the
realisation's spectrum and continuity, the closed loop on a wrong model, and the whole controller on the full
vehicle (a 4-channel spec: dB error, coherence, limits, refusal)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from rig_sim.control import identify, laws, random_control, random_spec, spectra, synthesis
from rig_sim.errors import ParameterError
from rig_sim.rig.description import RigParameters, TestSpec

DT = 0.001
FOUR = ("acc_strut_fl", "acc_strut_fr", "acc_shock_rl", "acc_shock_rr")
# Four body points of a rigid body move with 3 degrees of freedom: the coherences below make the CPSD rank 3
# (FL-FR 0.5 prescribed; the others follow from the sensor positions of config/vehicles/logan.yaml).
FOUR_POST_SPEC = """
units: (m/s^2)^2/Hz
channels:
  acc_strut_fl: [[0.5, +20 dB/oct], [1, {L}], [30, {L}], [60, -20 dB/oct]]
  acc_strut_fr: [[0.5, +20 dB/oct], [1, {L}], [30, {L}], [60, -20 dB/oct]]
  acc_shock_rl: [[0.5, +20 dB/oct], [1, {L}], [30, {L}], [60, -20 dB/oct]]
  acc_shock_rr: [[0.5, +20 dB/oct], [1, {L}], [30, {L}], [60, -20 dB/oct]]
coherence:
  - [acc_strut_fl, acc_strut_fr, 0.5, 0]
  - [acc_shock_rl, acc_shock_rr, 0.5465, 0]
  - [acc_strut_fl, acc_shock_rl, 0.0191, 0]
  - [acc_strut_fl, acc_shock_rr, 0.0191, 180]
  - [acc_strut_fr, acc_shock_rl, 0.0191, 180]
  - [acc_strut_fr, acc_shock_rr, 0.0191, 0]
"""


def write_spec(tmp_path, level: float = 0.001, name: str = "spec.yaml"):
    p = tmp_path / name
    p.write_text(FOUR_POST_SPEC.format(L=level))
    return p


# ------------------------------------------------------------------------------------------ spectra, spec
def test_cpsd_equals_scipy_welch_and_csd():
    rng = np.random.default_rng(1)
    x = rng.standard_normal((3, 20_000))
    x[1] += 0.5 * x[0]
    f, S = spectra.cpsd(x, 1000.0, 512)
    _, p = signal.welch(x, 1000.0, nperseg=512, detrend=False)
    _, c01 = signal.csd(x[1], x[0], 1000.0, nperseg=512, detrend=False)  # scipy: E[conj(X_1) X_0] = S[0, 1] here
    assert np.allclose(spectra.asd(S), p.T, rtol=1e-10)
    assert np.allclose(S[:, 0, 1], c01, rtol=1e-10)
    assert np.allclose(S, np.conj(np.swapaxes(S, 1, 2)))
    coh = spectra.coherence(S)[:, 0, 1]
    _, c_ref = signal.coherence(x[0], x[1], 1000.0, nperseg=512, detrend=False)
    assert np.allclose(coh, c_ref, rtol=1e-8)
    # the ASD integrates to the variance
    assert np.sum(spectra.asd(S)[:, 2]) * f[1] == pytest.approx(np.var(x[2]), rel=0.02)


def test_breakpoints_slopes_and_units(tmp_path):
    f, lv, plateau = random_spec.resolve_breakpoints([[10, "+6 dB/oct"], [20, 0.04], [80, 0.04], [160, "-12 dB/oct"]],
                                                     "x")
    assert plateau == (20.0, 80.0)
    assert lv[0] == pytest.approx(0.04 * 10 ** (-6 / 10), rel=1e-3)  # one octave below at +6 dB/oct: -6 dB
    assert lv[3] == pytest.approx(0.04 * 10 ** (-12 / 10), rel=1e-3)
    assert random_spec.loglog(np.array([5.0, 40.0, 200.0]), f, lv).tolist() == pytest.approx([0.0, 0.04, 0.0])
    spec = random_spec.load_spec(write_spec(tmp_path))
    assert spec.band == (1.0, 30.0) and spec.channels == FOUR
    S = spec.cpsd(np.array([0.75, 10.0]))
    assert spectra.asd(S)[1] == pytest.approx([0.001] * 4, rel=1e-4)  # rounded coherences: nearest PSD
    assert spectra.asd(S)[0, 0] == pytest.approx(0.001 * (0.75 / 1.0) ** (20 / (10 * math.log10(2))), rel=1e-4)
    assert spectra.coherence(S)[1, 0, 1] == pytest.approx(0.5, abs=2e-3)
    g = tmp_path / "g.yaml"
    g.write_text("units: g^2/Hz\nchannels:\n  acc_cg: [[1, 0.01], [10, 0.01]]\n  disp_strut_fl: "
                 "{asd: [[1, 4], [10, 4]], units: mm^2/Hz}\n")
    sg = random_spec.load_spec(g).cpsd(np.array([5.0]))
    assert spectra.asd(sg)[0].tolist() == pytest.approx([0.01 * 9.80665**2, 4e-6])
    g.write_text("units: g^2/Hz\nchannels:\n  disp_strut_fl: [[1, 4], [10, 4]]\n")
    with pytest.raises(ParameterError, match=r"disp_strut_fl\.units"):
        random_spec.load_spec(g)


def test_csv_spec_and_unrealisable_coherence(tmp_path):
    c = tmp_path / "s.csv"
    c.write_text("f [Hz],acc_cg [(m/s^2)^2/Hz],acc_seat [(m/s^2)^2/Hz],re acc_cg*acc_seat [(m/s^2)^2/Hz],"
                 "im acc_cg*acc_seat [(m/s^2)^2/Hz]\n1,0.02,0.08,0.02,0.01\n20,0.02,0.08,0.02,0.01\n")
    S = random_spec.load_spec(c).cpsd(np.array([5.0]))
    assert S[0, 0, 1] == pytest.approx(0.02 + 0.01j) and S[0, 1, 0] == pytest.approx(0.02 - 0.01j)
    y = tmp_path / "bad.yaml"
    y.write_text("units: (m/s^2)^2/Hz\nchannels:\n  acc_cg: [[1, 1], [9, 1]]\n  acc_seat: [[1, 1], [9, 1]]\n"
                 "  acc_hub_fl: [[1, 1], [9, 1]]\ncoherence:\n  - [acc_cg, acc_seat, 1.0, 0]\n"
                 "  - [acc_cg, acc_hub_fl, 1.0, 0]\n  - [acc_seat, acc_hub_fl, 0.0, 0]\n")
    with pytest.raises(ParameterError, match="realisable"):
        random_spec.load_spec(y)


# ------------------------------------------------------------------------------------------ laws, synthesis
def _random_frf(rng, nf, n_ch, n_in=4):
    return rng.standard_normal((nf, n_ch, n_in)) + 1j * rng.standard_normal((nf, n_ch, n_in))


def _random_cpsd(rng, nf, n):
    A = rng.standard_normal((nf, n, n)) + 1j * rng.standard_normal((nf, n, n))
    return np.einsum("fij,fkj->fik", A, np.conj(A))


def test_pseudo_inverse_law_equals_a_plain_numpy_oracle():
    rng = np.random.default_rng(7)
    for n_ch in (4, 7):
        H = _random_frf(rng, 16, n_ch)
        S = _random_cpsd(rng, 16, n_ch)
        got = laws.open_loop(laws.weighted_pinv(H, beta=0.0), S)
        for k in range(16):
            P = np.linalg.pinv(H[k])
            assert np.allclose(got[k], P @ S[k] @ P.conj().T, rtol=1e-9, atol=1e-12)
        # weighted Tikhonov: H+ = (A^H A + (beta s_max)^2 I)^-1 A^H W, A = W H
        w, beta = rng.uniform(0.5, 2.0, n_ch), 0.05
        got = laws.open_loop(laws.weighted_pinv(H, w, beta), S)
        for k in range(16):
            A = np.diag(w) @ H[k]
            smax = np.linalg.svd(A, compute_uv=False)[0]
            P = np.linalg.solve(A.conj().T @ A + (beta * smax) ** 2 * np.eye(4), A.conj().T @ np.diag(w))
            assert np.allclose(got[k], P @ S[k] @ P.conj().T, rtol=1e-9, atol=1e-12)


def test_closed_loop_meets_the_spec_with_a_wrong_frf():
    rng = np.random.default_rng(8)
    H_true = _random_frf(rng, 8, 4)
    H_model = H_true * (1.3 + 0.2j) + 0.1 * _random_frf(rng, 8, 4)  # 30 % gain, phase and shape error
    S_spec = _random_cpsd(rng, 8, 4)
    Hp = laws.weighted_pinv(H_model, beta=0.0)
    S_u, C = laws.open_loop(Hp, S_spec), None
    first = np.max(np.abs(laws.sandwich(H_true, S_u) - S_spec)) / np.max(np.abs(S_spec))
    for _ in range(40):
        S_y = laws.sandwich(H_true, S_u)  # expectations: the measured spectra of the last frame
        S_u, C = laws.closed_loop(Hp, S_spec, S_y, S_u, C, gain=0.5)
    last = np.max(np.abs(laws.sandwich(H_true, S_u) - S_spec)) / np.max(np.abs(S_spec))
    assert first > 0.3 and last < 1e-4


def test_realisation_has_the_cpsd_and_overlap_add_is_continuous():
    rng = np.random.default_rng(3)
    f = np.fft.rfftfreq(256, DT)
    S = np.zeros((f.size, 2, 2), dtype=complex)
    band = (f >= 20.0) & (f <= 200.0)
    S[band] = np.array([[1.0, 0.6 * np.exp(0.5j)], [0.6 * np.exp(-0.5j), 0.5]]) * 1e-3
    ola = synthesis.OverlapAdd(2, 1024)
    x = np.hstack([ola.push(synthesis.realise(f, S, 2048, DT, rng)) for _ in range(60)] + [ola.tail()])
    assert np.all(x[:, 0] == 0.0) and np.all(x[:, -1] == 0.0)  # from rest, back at rest
    d = np.abs(np.diff(x, axis=1))
    joints = np.arange(1024, x.shape[1] - 1, 1024) - 1
    assert np.max(d[:, joints]) <= np.percentile(d, 99.9)  # no jump where one segment hands over to the next
    fe, Se = spectra.cpsd(x[:, 2048:-2048], 1.0 / DT, 256)
    m = (fe >= 40.0) & (fe <= 180.0)
    assert np.mean(spectra.asd(Se)[m], axis=0) == pytest.approx([1e-3, 0.5e-3], rel=0.06)
    assert np.mean(spectra.coherence(Se)[m, 0, 1]) == pytest.approx(0.72, abs=0.06)  # 0.6^2 / 0.5
    assert np.angle(np.mean(Se[m, 0, 1])) == pytest.approx(0.5, abs=0.05)
    # constant variance over a segment (sqrt-Hann is power complementary): the envelope has no -3 dB dips
    ph = x[0, 4096:4096 + 50 * 1024].reshape(50, 4, 256)  # 4 phase bins of each 1024-sample frame
    v = np.mean(ph**2, axis=(0, 2))  # plain Hann at 50 % would give a max / min of ~2 (joint vs centre)
    assert np.max(v) / np.min(v) < 1.25


# ------------------------------------------------------------------------------------------ on the vehicle
@pytest.fixture(scope="module")
def frf4(tmp_path_factory):
    """FRF of the four body accelerometers, 30 s of random drives, 4096-sample segments."""
    from rig_sim.model.params import load_vehicle

    vehicle = load_vehicle()
    cfg = identify.IdentifyConfig(duration=30.0, nperseg=4096)
    frf, _, _ = identify.identify(vehicle, TestSpec(sample_period=DT), FOUR, cfg, tmp_path_factory.mktemp("rc"))
    return vehicle, frf


def test_random_control_reaches_a_four_channel_spec(frf4, tmp_path):
    vehicle, frf = frf4
    spec = random_spec.load_spec(write_spec(tmp_path))
    base = TestSpec(profile="drive_file", drive_file="-", sample_period=DT)
    res = random_control.run_random(frf, spec, vehicle, base, random_control.RandomConfig(frames=20))
    assert not res.aborted and len(res.rms_db) == 20
    k = res.converged_frame(1.0)
    assert k is not None and k < 20, np.array(res.rms_db).round(2)
    assert np.all(res.rms_db[-1] <= 1.0)
    assert res.rms_db[0].max() > res.rms_db[-1].max() + 0.5  # it did converge from the open loop
    coh = spectra.coherence(res.S_resp)[res.plan.lines, 0, 1]
    assert abs(np.mean(coh) - 0.5) <= 0.1 and np.mean(np.abs(coh - 0.5) <= 0.1) >= 0.8
    assert res.levels_db[:5] == [-6.0, -4.5, -3.0, -1.5, 0.0]
    assert np.all(res.drive[:, 0] == 0.0) and np.all(res.drive[:, -1] == 0.0)
    assert not any("capped" in n for n in res.notes)  # a level inside the limits


def test_replayed_drive_file_reproduces_the_controlled_response(frf4, tmp_path):
    from rig_sim.control.drive import run_drive

    vehicle, frf = frf4
    spec = random_spec.load_spec(write_spec(tmp_path))
    base = TestSpec(profile="drive_file", drive_file="-", sample_period=DT)
    res = random_control.run_random(frf, spec, vehicle, base, random_control.RandomConfig(frames=3, ramp_frames=1))
    _, run = run_drive(res.drive, base, vehicle, tmp_path / "d.csv")
    y = np.vstack([run.sensors[c] for c in FOUR])
    assert np.allclose(y, res.response, rtol=0, atol=1e-9 * np.max(np.abs(y)))  # %.12g file round trip


def test_unreachable_spec_is_refused_before_the_rig_moves(frf4, tmp_path):
    _, frf = frf4
    spec = random_spec.load_spec(write_spec(tmp_path, level=0.02))
    with pytest.raises(ParameterError, match=r"post (FL|FR|RL|RR) (acceleration|velocity).* Hz.*refused"):
        random_control.plan(frf, spec, random_control.RandomConfig(), RigParameters())


def test_a_frame_beyond_the_limits_is_capped_and_said(frf4, tmp_path):
    vehicle, frf = frf4
    spec = random_spec.load_spec(write_spec(tmp_path, level=0.004))
    base = TestSpec(profile="drive_file", drive_file="-", sample_period=DT, parameters_yaml="acceleration_limit: 150\n")
    cfg = random_control.RandomConfig(frames=4, ramp_frames=0, crest=1.0)  # the pre-check lets it through
    res = random_control.run_random(frf, spec, vehicle, base, cfg)
    caps = [n for n in res.notes if "capped" in n]
    assert caps and "acceleration" in caps[0] and min(res.caps) < 1.0
    _, _, a = __import__("rig_sim.control.drive", fromlist=["servo_response"]).servo_response(res.drive, base.rig(), DT)
    assert np.max(np.abs(a)) <= 0.9 * 150.0 + 1e-9  # the rig never faulted: every frame within 90 % of the limit


def test_abort_line_stops_the_test_at_rest(frf4, tmp_path):
    vehicle, frf = frf4
    spec = random_spec.load_spec(write_spec(tmp_path))
    wrong = identify.FRF(frf.f, frf.H * 10.0, frf.coherence, frf.cond, frf.weights, frf.channels, frf.dt, frf.info)
    base = TestSpec(profile="drive_file", drive_file="-", sample_period=DT)
    cfg = random_control.RandomConfig(frames=6, ramp_frames=0, min_abort_frames=1)
    res = random_control.run_random(wrong, spec, vehicle, base, cfg)  # a 10x too strong FRF: response -20 dB
    assert res.aborted.startswith("frame 0: ") and "beyond +-6 dB (abort line)" in res.aborted
    assert len(res.rms_db) == 1 and res.rms_db[0].min() > 15.0
    assert np.all(res.drive[:, -1] == 0.0)  # the falling half of the last segment: the posts back at rest


@pytest.mark.slow  # the CLI draws its four figures (FRF, ASD, coherence, history): 2-11 s at load 6-9
def test_cli_random(frf4, tmp_path, capsys):
    from rig_sim.cli import main

    _, frf = frf4
    frf_path = frf.save(tmp_path / "frf.npz")
    out = tmp_path / "out"
    rc = main(["random", "--spec", str(write_spec(tmp_path)), "--frf", str(frf_path), "--frames", "3",
               "--ramp-frames", "1", "-o", str(out), "--no-bag"])
    text = capsys.readouterr().out
    assert rc == 1 and "NOT reached" in text and "--tolerance-db 1" in text  # 3 frames are too few for 1 dB
    for name in ("drive.csv", "drive.yaml", "report.md", "report.json", "spectra.npz", "asd.png", "coherence.png",
                 "db_history.png"):
        assert (out / name).is_file(), name
    rc = main(["random", "--spec", str(write_spec(tmp_path, 0.02, "hot.yaml")), "--frf", str(frf_path), "-o",
               str(tmp_path / "hot")])
    err = capsys.readouterr().err
    assert rc == 2 and "refused before the rig moves" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "hot" / "drive.csv").exists()
