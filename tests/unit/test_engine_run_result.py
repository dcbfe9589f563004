"""BatchResult.run_result: one set of a corner batch as the RunResult of its test -- the streams run_test gives
for the same parameters (bit for bit), so the bag a campaign writes from a batch holds what a single run would."""

from __future__ import annotations

import numpy as np
import pytest

from rig_sim.engine import run_batch, run_test
from rig_sim.engine.run import RunResult
from rig_sim.engine.sensors import CHANNELS, SensorModel
from rig_sim.engine.simulator import CORNER_EXTRA, CORNER_FIELDS, CORNERS
from rig_sim.errors import ParameterError
from rig_sim.model.params import load_vehicle
from rig_sim.rig.description import TestSpec

VEHICLE = load_vehicle()
SPEC = TestSpec(profile="iso_shaping", model="corner", duration=0.8, seed=4,
                parameters_yaml="sensor_noise_acc: 0.05\nsensor_lowpass: 200.0\n")


def _sets(n: int) -> list:
    rng = np.random.default_rng(7)
    f = VEHICLE.front
    return [f.replace(ks=float(f.ks * rng.uniform(0.8, 1.2)), cs=float(f.cs * rng.uniform(0.6, 1.4)))
            for _ in range(n)]


def test_run_result_equals_run_test_bit_for_bit():
    sets = _sets(3)
    b = run_batch(SPEC, sets, VEHICLE, chunk=2)
    sm = SensorModel.from_rig(SPEC.rig(), SPEC.seed, SPEC.sample_period)
    for j, p in enumerate(sets):
        ref = run_test(SPEC, VEHICLE.with_front_overrides(ks=p.ks, cs=p.cs), block_size=50)
        for model in (None, sm):  # a fresh sensor model and a reused one give the same channels
            r = b.run_result(j, SPEC, sensor_model=model)
            assert isinstance(r, RunResult) and r.n == ref.n and r.status == ref.status == "finished"
            np.testing.assert_array_equal(r.t, ref.t)
            for c in CORNERS:
                for f in CORNER_FIELDS + CORNER_EXTRA:
                    np.testing.assert_array_equal(r.suspension[c][f], ref.suspension[c][f], err_msg=f"{c}.{f}")
            for f in ("heave", "pitch", "roll"):
                np.testing.assert_array_equal(r.suspension[f], ref.suspension[f], err_msg=f)
            for ch in CHANNELS:  # noise and low-pass on: the same sensor stream as the live chain
                np.testing.assert_array_equal(r.sensors[ch], ref.sensors[ch], err_msg=ch)
            np.testing.assert_array_equal(r.state, ref.state)


def test_run_result_of_a_lean_batch_and_bad_input():
    b = run_batch(SPEC, _sets(2), VEHICLE, channels=("zs", "d"))
    r = b.run_result(1, SPEC, sensors=False)
    assert r.sensors == {} and r.state is None
    assert r.suspension["fl"]["theta"].size == 0  # not stored: an empty field (not recorded)
    np.testing.assert_array_equal(r.suspension["rr"]["d"], b.outputs["d"][1])
    for j in (2, -1, 1.0):
        with pytest.raises(ParameterError, match="j"):
            b.run_result(j, SPEC)
