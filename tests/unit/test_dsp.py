"""rig_sim.dsp.h1, the one H1 estimator (its callers: test_control_twr.py for four inputs, test_summary.py for one)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from rig_sim.dsp import h1


def test_one_input_h1_is_scipys_csd_over_welch_and_its_coherence_scipys():
    rng = np.random.default_rng(5)
    x = rng.standard_normal(40_000)
    b, a = signal.butter(2, 50.0, fs=1000.0)
    y = signal.lfilter(b, a, x) + 0.3 * rng.standard_normal(x.size)
    kw = dict(fs=1000.0, window="hann", nperseg=1024, noverlap=512)
    est = h1(x, y, nperseg=1024, fs=1000.0, detrend="constant")
    f, pxy = signal.csd(x, y, **kw)
    _, pxx = signal.welch(x, **kw)
    _, coh = signal.coherence(x, y, **kw)
    assert est.H.shape == (f.size, 1, 1) and est.segments == 77
    assert np.array_equal(est.H[:, 0, 0], pxy / pxx)
    assert np.allclose(est.coherence[:, 0], coh, rtol=1e-10, atol=1e-12)
    # the noise shows: |G|^2 / (|G|^2 + 0.09) is ~0.92 in the pass band, < 0.1 where the filter has cut the signal
    assert np.all(est.coherence[(f > 1) & (f < 20), 0] > 0.85) and np.median(est.coherence[f > 200, 0]) < 0.1


def test_two_uncorrelated_inputs_are_separated_and_lengths_must_match():
    rng = np.random.default_rng(6)
    u = rng.standard_normal((2, 60_000))
    y = 2.0 * u[0] - 0.5 * u[1]
    est = h1(u, y, 1000.0, nperseg=512)
    assert np.allclose(est.H[1:, 0], [2.0, -0.5], rtol=1e-9)
    assert np.allclose(est.coherence[1:], 1.0, rtol=1e-9)
    with pytest.raises(ValueError, match="differ in length"):
        h1(u, y[:-1], 1000.0, nperseg=512)
