"""Each profile and mode does what its docstring says."""

from __future__ import annotations

import numpy as np
import pytest

from rig_sim.errors import ParameterError
from rig_sim.rig.description import TestSpec
from rig_sim.rig.profiles import MODE_SIGNS, command_track, step_rise_time, sweep_phase


def _dominant_frequency(x: np.ndarray, dt: float) -> float:
    x = x - x.mean()
    n = 1 << 20
    spec = np.abs(np.fft.rfft(x * np.hanning(x.size), n))
    return float(np.fft.rfftfreq(n, dt)[np.argmax(spec)])


def test_step_reaches_amplitude_with_limited_rate():
    s = TestSpec(duration=1.0)
    tr = command_track(s, 2.63)
    rig = s.rig()
    tau = tr.t - s.start_delay
    z = tr.displacement[0]
    assert np.all(z[tau < 0] == 0.0)
    t_rise = step_rise_time(s.amplitude, rig)
    assert z[tau >= t_rise] == pytest.approx(0.0125, abs=1e-15)
    assert np.all(np.diff(z) >= 0.0)  # monotonic rise, no overshoot in the command
    assert np.abs(tr.velocity).max() <= rig.ramp_fraction * rig.velocity_limit * (1 + 1e-9)
    assert np.abs(tr.acceleration).max() <= rig.ramp_fraction * rig.acceleration_limit * (1 + 1e-9)
    # the binding limit is reached (the ramp is the fastest allowed)
    v_use = np.abs(tr.velocity).max() / (rig.ramp_fraction * rig.velocity_limit)
    a_use = np.abs(tr.acceleration).max() / (rig.ramp_fraction * rig.acceleration_limit)
    assert max(v_use, a_use) > 0.99
    # derivatives are consistent with the displacement
    from scipy.integrate import cumulative_trapezoid

    np.testing.assert_allclose(cumulative_trapezoid(tr.velocity[0], tr.t, initial=0.0), z, atol=1e-5)
    np.testing.assert_allclose(cumulative_trapezoid(tr.acceleration[0], tr.t, initial=0.0), tr.velocity[0], atol=1e-2)


@pytest.mark.parametrize("f", [0.7, 3.0, 17.0])
def test_sine_frequency_by_fft_and_amplitude(f):
    s = TestSpec(profile="sine", frequency=f, amplitude=0.004, duration=20.0)
    tr = command_track(s, 2.63)
    steady = tr.t > s.start_delay + s.rig().taper
    assert _dominant_frequency(tr.displacement[0, steady], s.sample_period) == pytest.approx(f, rel=2e-3)
    assert np.abs(tr.displacement[0, steady]).max() == pytest.approx(0.004, rel=1e-3)
    np.testing.assert_allclose(tr.acceleration[0, steady], -(2 * np.pi * f) ** 2 * tr.displacement[0, steady],
                               atol=1e-9)


@pytest.mark.parametrize("kind", ["log", "linear"])
def test_sweep_instantaneous_frequency_and_phase_continuity(kind):
    s = TestSpec(profile="sweep", sweep_type=kind, frequency=1.0, frequency_end=20.0, amplitude=0.002,
                 duration=20.5, start_delay=0.5)
    tr = command_track(s, 2.63)
    length = s.duration - s.start_delay
    tau = tr.t - s.start_delay
    phi, f, _ = sweep_phase(np.clip(tau, 0, length), 1.0, 20.0, length, kind)
    # instantaneous frequency from the analytic phase derivative matches the law
    f_num = np.gradient(phi, s.sample_period) / (2 * np.pi)
    m = (tau > 0.01) & (tau < length - 0.01)
    np.testing.assert_allclose(f_num[m], f[m], rtol=1e-4)
    assert f[m][0] == pytest.approx(1.0, rel=1e-2) and f[m][-1] == pytest.approx(20.0, rel=1e-2)
    mid = np.argmin(np.abs(tau - length / 2))
    assert f[mid] == pytest.approx(np.sqrt(20.0) if kind == "log" else 10.5, rel=1e-3)
    # zero crossings of the signal: local frequency from crossing spacing equals f(tau)
    z = tr.displacement[0]
    cross = np.nonzero((z[:-1] < 0) & (z[1:] >= 0))[0]
    t_c = tr.t[cross]
    f_loc = 1.0 / np.diff(t_c)
    t_mid = 0.5 * (t_c[1:] + t_c[:-1]) - s.start_delay
    f_law = sweep_phase(t_mid, 1.0, 20.0, length, kind)[1]
    sel = t_mid > s.rig().taper + 1.0
    np.testing.assert_allclose(f_loc[sel], f_law[sel], rtol=0.02)
    # phase continuity: no jump bigger than the largest per-sample increment allowed
    assert np.abs(np.diff(z)).max() <= 2 * np.pi * 20.0 * 0.002 * s.sample_period * 1.01


def test_bounce_pulse_peak_and_duration():
    s = TestSpec(profile="bounce", frequency=0.2, duration=8.0)
    tr = command_track(s, 2.63)
    z = tr.displacement[0]
    k = int(np.argmax(z))
    assert z[k] == pytest.approx(0.0125, rel=1e-6)
    assert tr.t[k] - s.start_delay == pytest.approx(2.5, abs=1e-3)
    assert np.all(z[tr.t - s.start_delay > 5.0] == 0.0)


@pytest.mark.parametrize("mode", ["heave", "pitch", "roll", "warp"])
def test_mode_signs_per_post(mode):
    tr = command_track(TestSpec(profile="sine", mode=mode, frequency=2.0, amplitude=0.003, duration=2.0), 2.63)
    ref = tr.displacement[0]
    expected = {"heave": [1, 1, 1, 1], "pitch": [1, 1, -1, -1], "roll": [1, -1, 1, -1], "warp": [1, -1, -1, 1]}[mode]
    np.testing.assert_array_equal(MODE_SIGNS[mode], expected)
    for post in range(4):
        np.testing.assert_array_equal(tr.displacement[post], expected[post] * ref)
        np.testing.assert_array_equal(tr.velocity[post], expected[post] * tr.velocity[0])


def test_drive_file_interpolated_and_validated(tmp_path):
    t = np.linspace(0.0, 3.0, 31)
    z = np.vstack([0.01 * t, -0.01 * t, 0.02 * t, 0.0 * t])
    f = tmp_path / "drive.csv"
    f.write_text("t,fl,fr,rl,rr\n" + "\n".join(",".join(map(str, [ti, *z[:, i]])) for i, ti in enumerate(t)))
    s = TestSpec(profile="drive_file", drive_file=str(f), duration=2.5, start_delay=0.5)
    tr = command_track(s, 2.63)
    tau = tr.t - 0.5
    np.testing.assert_allclose(tr.displacement[2], np.where(tau >= 0, 0.02 * tau, 0.0), atol=1e-15)
    np.testing.assert_allclose(tr.velocity[0, (tau > 0.1) & (tau < 1.9)], 0.01, rtol=1e-9)
    # too short a file
    with pytest.raises(ParameterError, match="covers the test"):
        command_track(s.replace(duration=4.0), 2.63)
    # non-monotonic time
    g = tmp_path / "bad.csv"
    g.write_text("0,0,0,0,0\n1,0,0,0,0\n0.5,0,0,0,0\n")
    with pytest.raises(ParameterError, match="strictly increasing"):
        command_track(s.replace(drive_file=str(g)), 2.63)
    h = tmp_path / "cols.csv"
    h.write_text("0,0,0,0\n1,0,0,0\n")
    with pytest.raises(ParameterError, match="5 columns"):
        command_track(s.replace(drive_file=str(h)), 2.63)


def test_shipped_drive_file_example_runs():
    from rig_sim.paths import config_dir
    from rig_sim.rig.description import load_test

    tr = command_track(load_test(config_dir() / "tests" / "drive_file.yaml"), 2.63)
    np.testing.assert_array_equal(tr.displacement[0], -tr.displacement[2])
    assert np.abs(tr.displacement).max() == pytest.approx(0.005, rel=1e-3)
