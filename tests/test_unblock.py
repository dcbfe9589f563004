"""Unblocking a bag keeps every sample, its stamp and value; the result reads the same with the reader."""

from __future__ import annotations

import numpy as np

from analysis.reader import open_bag
from analysis.unblock import unblock
from rig_sim.batch import write_run_bag
from rig_sim.engine.run import run_test
from rig_sim.model.params import load_vehicle
from rig_sim.rig.description import TestSpec


def test_unblock_keeps_every_sample(tmp_path) -> None:
    spec = TestSpec(test_id="u", profile="step", duration=0.3, start_delay=0.05, model="corner")
    src = write_run_bag(run_test(spec, load_vehicle()), tmp_path / "blocks", 7_000_000_000, 50)
    counts = unblock(src, tmp_path / "samples")
    assert counts["/suspension/sensors"] == 301 and counts["/rig/test"] == 1
    with open_bag(src) as a, open_bag(tmp_path / "samples") as b:
        for topic in ("/rig/actuator_state", "/suspension/sensors", "/suspension/state"):
            x, y = a.read(topic), b.read(topic)
            assert y.blocks == len(y) == len(x) == 301
            np.testing.assert_array_equal(x.t_ns, y.t_ns)
            np.testing.assert_array_equal(x.index, y.index)
            assert x.fields.keys() == y.fields.keys()
            for name in x.fields:
                np.testing.assert_array_equal(x.fields[name], y.fields[name], err_msg=f"{topic} {name}")
        assert a.test_description() == b.test_description()
        assert b.metadata["rig_sim.test"] == a.metadata["rig_sim.test"]
