"""Linear analysis: modes, frequency response and RMS checked against closed-form single-DOF results."""

from __future__ import annotations

import numpy as np
import pytest

from rig_sim.model.linear import frequency_response, iso8608_psd, modes, rms_response, transmissibility


def sdof(fn: float, zeta: float) -> tuple[np.ndarray, np.ndarray]:
    w = 2 * np.pi * fn
    return np.array([[0.0, 1.0], [-(w**2), -2 * zeta * w]]), np.array([0.0, 1.0])


def test_modes_of_sdof():
    A, _ = sdof(1.5, 0.2)
    (m,) = modes(A)
    assert m.fn == pytest.approx(1.5) and m.zeta == pytest.approx(0.2) and m.fd == pytest.approx(1.5 * 0.96**0.5)


def test_frequency_response_sdof_closed_form():
    A, B = sdof(2.0, 0.1)
    f = np.array([0.0, 1.0, 2.0, 5.0])
    w, W = 2 * np.pi * f, 2 * np.pi * 2.0
    H = frequency_response(A, B, np.array([1.0, 0.0]), 0.0, f)
    assert np.allclose(H, 1.0 / (W**2 - w**2 + 2j * 0.1 * W * w))
    # two outputs: displacement and velocity
    H2 = frequency_response(A, B, np.eye(2), 0.0, f)
    assert H2.shape == (2, 4) and np.allclose(H2[1], 1j * w * H2[0])
    assert transmissibility(A, B, np.array([1.0, 0.0]), 0.0, f)[2] == pytest.approx(1 / (2 * 0.1 * W**2))


def test_rms_white_noise_sdof():
    """x'' + 2 zeta w x' + w^2 x = u, one-sided PSD G: sigma_x^2 = G / (8 zeta w^3)."""
    fn, zeta, G = 1.2, 0.15, 3.0
    A, B = sdof(fn, zeta)
    f = np.concatenate([[0.0], np.logspace(-4, 3, 40001)])
    rms = rms_response(A, B, np.array([1.0, 0.0]), 0.0, lambda f: np.full_like(f, G), f)
    w = 2 * np.pi * fn
    assert rms == pytest.approx(np.sqrt(G / (8 * zeta * w**3)), rel=1e-3)


def test_iso8608_class_c():
    S = iso8608_psd("C", 20.0)
    # at n0 = 0.1 cycle/m, i.e. f = 2 Hz at 20 m/s: Gd(n0) / v
    assert S(np.array([2.0]))[0] == pytest.approx(256e-6 / 20.0)
    assert S(np.array([4.0]))[0] == pytest.approx(256e-6 / 20.0 / 4.0)
