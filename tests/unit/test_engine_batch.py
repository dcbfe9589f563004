"""Vectorised corner batch: equal to single runs, and a set's result independent of the batch composition."""

from __future__ import annotations

import numpy as np
import pytest

from rig_sim.engine import run_batch, run_test
from rig_sim.errors import ParameterError
from rig_sim.model.params import load_vehicle
from rig_sim.rig.description import TestSpec

VEHICLE = load_vehicle()
SPEC = TestSpec(profile="iso_shaping", model="corner", duration=1.2, seed=2)


def _sets(n, seed=0):
    rng = np.random.default_rng(seed)
    f = VEHICLE.front
    return [f.replace(ks=float(f.ks * rng.uniform(0.8, 1.2)), cs=float(f.cs * rng.uniform(0.8, 1.2)),
                      ms=float(f.ms * rng.uniform(0.9, 1.1))) for _ in range(n)]


def test_batch_equals_single_runs():
    sets = _sets(5)
    b = run_batch(SPEC, sets, VEHICLE, chunk=4)
    for i, p in enumerate(sets):
        r = run_test(SPEC, VEHICLE.with_front_overrides(ks=p.ks, cs=p.cs, ms=p.ms))
        for name in ("zs", "theta", "zs_ddot", "d", "camber", "kingpin"):
            ref = r.suspension["fl"][name]
            np.testing.assert_allclose(b.outputs[name][i], ref, rtol=0, atol=1e-12 * max(1.0, np.abs(ref).max()))


def test_a_set_alone_equals_the_same_set_inside_a_batch_bit_for_bit():
    sets = _sets(70, seed=1)
    whole = run_batch(SPEC, sets, VEHICLE)
    for i in (0, 33, 69):
        alone = run_batch(SPEC, [sets[i]], VEHICLE)
        for name, val in alone.outputs.items():
            np.testing.assert_array_equal(val[0], whole.outputs[name][i], err_msg=name)
    # order of the batch does not matter either
    rev = run_batch(SPEC, sets[::-1], VEHICLE)
    np.testing.assert_array_equal(rev.outputs["zs"][::-1], whole.outputs["zs"])


def test_batch_bad_input():
    with pytest.raises(ParameterError):
        run_batch(SPEC, [], VEHICLE)
