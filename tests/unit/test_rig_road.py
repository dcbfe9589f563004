"""ISO 8608 roads: shaping-filter variance/autocorrelation (Eq 29), PSD slope -2, delay, coherence, determinism."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from rig_sim.rig import road
from rig_sim.rig.description import TestSpec
from rig_sim.rig.profiles import command_track


def test_table2_values_and_iso_doubling():
    assert road.shaping_sigma("A") == pytest.approx(2e-3)
    assert road.shaping_sigma("C") == pytest.approx(8e-3)
    assert road.shaping_sigma("H") == pytest.approx(256e-3)
    for c in "ABCDEFGH":
        assert road.shaping_sigma(c) ** 2 == pytest.approx(4 * road.shaping_phi0(c))  # paper: sigma^2 = 4 Phi0
    # the paper's Phi(Omega0 = 1 rad/m) is ISO's Gd(n0 = 0.1 c/m) moved to Omega0: Gd(n0) (2 pi n0)^2 / (2 pi)
    assert road.shaping_phi0("C") == pytest.approx(road.iso_gd0("C") * (2 * np.pi * 0.1) ** 2 / (2 * np.pi), rel=6e-3)
    assert road.iso_gd0("C") == pytest.approx(256e-6)


def test_shaping_filter_variance_and_autocorrelation():
    speed, dt = 20.0, 0.001
    tau = np.arange(400_000) * dt
    rng = np.random.default_rng(7)
    z, _, _ = road.shaping_filter_road(tau, "C", speed, 2.63, 0.0, rng)
    x = z[0]
    sigma = road.shaping_sigma("C")
    lam = road.SHAPING_ALPHA * speed
    # sampling error of the variance of an OU record of length T: ~ sigma^2 sqrt(2 / (lam T)) (1 sigma)
    rel = np.sqrt(2.0 / (lam * tau[-1]))
    assert x.var() == pytest.approx(sigma**2, rel=4 * rel)
    for lag_s in (0.05, 0.2, 0.5, 1.0):
        k = int(round(lag_s / dt))
        r = np.mean(x[:-k] * x[k:]) / x.var()
        assert r == pytest.approx(np.exp(-lam * lag_s), abs=4 * rel), lag_s
    # lag-1 coefficient is exactly the AR(1) pole exp(-alpha v dt) (very tight)
    phi_hat = np.dot(x[:-1], x[1:]) / np.dot(x[:-1], x[:-1])
    assert phi_hat == pytest.approx(np.exp(-lam * dt), abs=5e-4)


def test_shaping_filter_exact_for_coarse_steps():
    """The AR(1) discretisation keeps the variance whatever the step (an Euler step would not)."""
    tau = np.arange(200_000) * 0.05
    z, _, _ = road.shaping_filter_road(tau, "B", 30.0, 2.63, 1.0, np.random.default_rng(3))
    assert z[0].var() == pytest.approx(road.shaping_sigma("B") ** 2, rel=0.03)


def test_psd_road_spectrum_slope_is_minus_two_and_level_is_iso():
    speed, dt = 20.0, 0.001
    s = TestSpec(profile="iso_psd", road_class="D", speed=speed, duration=200.0, start_delay=0.0, sample_period=dt,
                 seed=5, parameters_yaml="taper: 0.0")
    tr = command_track(s, 2.63)
    f, p = signal.welch(tr.displacement[0], fs=1 / dt, nperseg=1 << 15)
    n = f / speed  # spatial frequency [cycles/m]
    gd = p * speed  # temporal one-sided PSD [m^2/Hz] -> spatial [m^3]
    band = (n > 0.05) & (n < 2.0)
    slope = np.polyfit(np.log(n[band]), np.log(gd[band]), 1)[0]
    assert slope == pytest.approx(-2.0, abs=0.05)
    level = np.exp(np.mean(np.log(gd[band] / (n[band] / 0.1) ** -2)))  # Gd(n0) estimate
    assert level == pytest.approx(road.iso_gd0("D"), rel=0.1)


@pytest.mark.parametrize("profile", ["iso_shaping", "iso_psd"])
def test_wheelbase_delay_by_cross_correlation(profile):
    speed, wb = 15.0, 2.63
    s = TestSpec(profile=profile, speed=speed, duration=60.0, start_delay=0.0, seed=2)
    tr = command_track(s, wb)
    front, rear = tr.displacement[0], tr.displacement[2]
    xc = signal.correlate(rear - rear.mean(), front - front.mean(), mode="full")
    lags = signal.correlation_lags(rear.size, front.size)
    lag = lags[np.argmax(xc)] * s.sample_period
    assert lag == pytest.approx(wb / speed, abs=s.sample_period)
    # and exactly: the rear track is the front track one wheelbase later (integer part of the delay)
    k = int(round(wb / speed / s.sample_period))
    if profile == "iso_psd" and abs(wb / speed / s.sample_period - k) < 1e-9:
        np.testing.assert_allclose(rear[k:], front[:-k], atol=1e-12)


def test_rear_equals_front_delayed_exactly_when_delay_is_on_the_grid():
    s = TestSpec(profile="iso_shaping", speed=20.0, duration=10.0, start_delay=0.0, seed=4)
    tr = command_track(s, 2.0)  # delay 0.1 s = 100 samples
    np.testing.assert_allclose(tr.displacement[2, 100:], tr.displacement[0, :-100], rtol=0, atol=1e-15)
    np.testing.assert_allclose(tr.displacement[3, 100:], tr.displacement[1, :-100], rtol=0, atol=1e-15)
    assert np.all(tr.displacement[2:, :100] == 0.0)


@pytest.mark.parametrize("profile", ["iso_shaping", "iso_psd"])
def test_coherence(profile):
    base = TestSpec(profile=profile, duration=100.0, seed=9)
    same = command_track(base.replace(coherence=1.0), 2.63).displacement
    np.testing.assert_array_equal(same[0], same[1])
    np.testing.assert_array_equal(same[2], same[3])
    indep = command_track(base.replace(coherence=0.0), 2.63).displacement
    half = command_track(base.replace(coherence=0.6), 2.63).displacement
    assert abs(np.corrcoef(indep[0], indep[1])[0, 1]) < 0.15
    assert np.corrcoef(half[0], half[1])[0, 1] == pytest.approx(0.6, abs=0.12)
    # the left track does not depend on the coherence
    np.testing.assert_array_equal(indep[0], half[0])


@pytest.mark.parametrize("profile", ["iso_shaping", "iso_psd"])
def test_deterministic_from_seed(profile):
    s = TestSpec(profile=profile, duration=5.0, seed=11)
    a, b = command_track(s, 2.63), command_track(s, 2.63)
    np.testing.assert_array_equal(a.displacement, b.displacement)
    c = command_track(s.replace(seed=12), 2.63)
    assert not np.array_equal(a.displacement, c.displacement)


def test_road_starts_from_rest_with_taper():
    s = TestSpec(profile="iso_psd", duration=5.0)
    tr = command_track(s, 2.63)
    tau = tr.t - s.start_delay
    assert np.all(tr.displacement[:, tau <= 0] == 0.0)
    assert np.all(tr.displacement[2:, tau <= 2.63 / s.speed] == 0.0)
    assert np.max(np.abs(np.diff(tr.displacement[:, :600], axis=1))) < 2e-4  # no jump at the start
