"""Tests of analysis.metrics: objective functions and the ISO 2631-1 Wk weighting."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from analysis import metrics as M


@pytest.mark.parametrize("f, w", M.ISO2631_WK_TABLE)
def test_wk_matches_iso2631_table(f: float, w: float) -> None:
    # the standard tabulates 3 significant figures at nominal frequencies
    assert abs(M.wk_response(f)) == pytest.approx(w, rel=0.004, abs=5e-4)


def test_wk_key_values() -> None:
    assert abs(M.wk_response(1.0)) == pytest.approx(0.482, abs=0.001)
    assert abs(M.wk_response(6.3)) == pytest.approx(1.054, abs=0.001)
    assert abs(M.wk_response(0.0)) == 0.0


@pytest.mark.parametrize("f", [0.5, 1.0, 2.0, 4.0, 8.0, 12.5, 16.0, 31.5])
def test_wk_iir_filter_gain_on_sines(f: float) -> None:
    fs = 1000.0
    t = np.arange(0, 40, 1 / fs)
    x = np.sin(2 * np.pi * f * t)
    y = M.wk_filter(x, fs)
    m = t > 20
    assert M.rms(y[m]) / M.rms(x[m]) == pytest.approx(abs(M.wk_response(f)), rel=0.005)


def test_wk_fft_equals_analogue_for_periodic_signal() -> None:
    fs = 512.0
    t = np.arange(0, 8, 1 / fs)
    x = np.sin(2 * np.pi * 4 * t) + 0.5 * np.sin(2 * np.pi * 10 * t)
    y = M.wk_filter(x, fs, "fft")
    ref = np.sqrt((abs(M.wk_response(4.0)) ** 2 + 0.25 * abs(M.wk_response(10.0)) ** 2) / 2)
    assert M.rms(y) == pytest.approx(ref, rel=1e-9)


def test_wk_low_fs_drops_lowpass_with_warning() -> None:
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        sos = M.wk_sos(200.0)
    assert sos.shape == (3, 6) and any("omitted" in str(x.message) for x in w)
    assert M.wk_sos(1000.0).shape == (4, 6)


def test_metrics_row_names_units_and_values() -> None:
    fs = 500.0
    t = np.arange(0, 20, 1 / fs)
    s = {
        "acc_zs": 2.0 * np.sin(2 * np.pi * 1.5 * t),
        "theta_ddot": 10 * np.sin(2 * np.pi * 3 * t),
        "theta": 0.01 * np.sin(2 * np.pi * 1.5 * t),
        "d": 0.02 * np.cos(2 * np.pi * 1.5 * t),
        "v": 0.1 * np.cos(2 * np.pi * 1.5 * t),
        "acc_seat": np.sin(2 * np.pi * 5 * t),
    }
    s["acc_zs"][:100] = 50.0  # transient in the discarded part
    row = M.metrics_row(s, t, window=5.0)
    assert row["rms_acc_zs_m_s2"] == pytest.approx(2 / np.sqrt(2), rel=1e-3)
    assert row["peak_acc_zs_m_s2"] == pytest.approx(2.0, rel=1e-3)
    assert row["rms_theta_ddot_rad_s2"] == pytest.approx(10 / np.sqrt(2), rel=1e-3)
    assert row["rms_theta_rad"] == pytest.approx(0.01 / np.sqrt(2), rel=1e-3)
    assert row["rms_d_m"] == pytest.approx(0.02 / np.sqrt(2), rel=1e-3)
    assert row["rms_v_m_s"] == pytest.approx(0.1 / np.sqrt(2), rel=1e-3)
    assert row["awz_seat_m_s2"] == pytest.approx(abs(M.wk_response(5.0)) / np.sqrt(2), rel=2e-3)
    assert row["crest_seat"] == pytest.approx(np.sqrt(2), rel=0.01)
    assert row["window_t0_s"] == pytest.approx(5.0)
    for k in row:
        if k.startswith(("rms_", "peak_")):
            assert k in M.METRIC_UNITS
    fft = M.metrics_row(s, t, window=5.0, wk_method="fft")
    assert fft["awz_seat_m_s2"] == pytest.approx(row["awz_seat_m_s2"], rel=2e-3)


def test_metrics_row_window_and_detrend() -> None:
    t = np.linspace(0, 10, 1001)
    d = 0.5 + 0.01 * np.sin(2 * np.pi * t)
    assert M.metrics_row({"d": d}, t, (2.0, 8.0), detrend=True)["rms_d_m"] == pytest.approx(0.01 / np.sqrt(2),
                                                                                             rel=1e-2)
    with pytest.raises(ValueError):
        M.metrics_row({"d": d}, t, (20.0, 30.0))
    with pytest.raises(ValueError):
        M.metrics_row({"d": d[:-1]}, t, None)


def test_step_settling_time_is_measured_against_the_command() -> None:
    """Settling is judged against the commanded final value, so it does not depend on the test length (against
    zs at the end of the test, a still-converging value, it did); keys carry their units."""
    from analysis.run_metrics import step_metrics
    from rig_sim.engine.run import run_batch, run_test
    from rig_sim.model.params import load_vehicle
    from rig_sim.rig.description import TestSpec

    veh = load_vehicle()
    out = {}
    for dur in (4.0, 8.0):
        spec = TestSpec(profile="step", amplitude=0.0125, duration=dur, start_delay=0.5, model="corner").validate()
        out[dur] = step_metrics(run_test(spec, veh))
    assert out[4.0]["command_final_m"] == 0.0125
    assert out[4.0]["settling_time_s"] == out[8.0]["settling_time_s"] > 0
    # a batch set's view carries no command track: the step as the test states it gives the same metrics
    spec = TestSpec(profile="step", amplitude=0.0125, duration=4.0, start_delay=0.5, model="corner").validate()
    assert step_metrics(run_batch(spec, [veh.front], veh).run_result(0, spec)) == out[4.0]
    assert out[4.0]["final_zs_m"] != out[8.0]["final_zs_m"]  # the end value still moves with the test length
    assert all(k.endswith(("_m", "_m_s2", "_rad", "_s", "_ratio")) for k in out[4.0])
