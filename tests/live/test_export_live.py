"""``python -m analysis export`` of a bag recorded LIVE (rig + suspension + recorder over Fast DDS, the session's
shared recording): the MDF4 file opens in asammdf with every per-sample channel of the block streams, its unit
from the .msg, the test's sample count and the rig's 1 kHz time base; values equal the bag's."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.cli import main as analysis_main
from rig_sim import topics
from rig_sim.bag.reader import open_bag

asammdf = pytest.importorskip("asammdf")


def test_mf4_export_of_a_live_bag_opens_in_asammdf(live_recording, tmp_path) -> None:
    with open_bag(live_recording.bag) as b:
        streams = b.read_many(topics.STREAMS)
        n = b.test_description()["duration"]
    expected = {f"{t}/{k.replace('.', '/')}": np.asarray(v, dtype=float)
                for t, s in streams.items() for k, v in s.fields.items()}
    out = tmp_path / "live.mf4"
    assert analysis_main(["export", str(live_recording.bag), "--to", "mf4", "-o", str(out)]) == 0
    mdf = asammdf.MDF(str(out))
    got = {name: mdf.get(name) for name in mdf.channels_db if name != "time"}
    mdf.close()
    assert set(got) == set(expected) and len(got) > 50
    assert got["/suspension/sensors/acc_cg"].unit == "m/s^2" and got["/suspension/sensors/disp_strut_fl"].unit == "m"
    assert got["/rig/actuator_state/fl/displacement"].unit == "m" and got["/suspension/state/fl/theta"].unit == "rad"
    samples = int(round(n / 1e-3)) + 1  # a 2 s test at 1 kHz: 2001 samples, sample 0 included
    for name, sig in got.items():
        assert sig.samples.size == samples, name
        assert np.array_equal(sig.samples.astype(float), expected[name]), name
    t = got["/suspension/sensors/acc_cg"].timestamps
    assert t[0] == 0.0 and np.allclose(np.diff(t), 1e-3, rtol=0, atol=1e-12)
