"""``python -m analysis export BAG --to rsp|mf4|csv``: a bag written by rig_sim's batch path opens in asammdf
(and rpc3-file, and our CSV reader) with every per-sample channel of its block streams, its unit from the .msg
and the bag's sample count and rate."""

from __future__ import annotations

import numpy as np
import pytest
import rpc3

from analysis.cli import main as analysis_main
from rig_sim import formats, topics
from rig_sim.bag.reader import open_bag
from rig_sim.engine.run import run_test
from rig_sim.model.params import load_vehicle
from rig_sim.recording import write_run_bag
from rig_sim.rig.description import TestSpec


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    spec = TestSpec(profile="sine", amplitude=0.005, frequency=2.0, duration=0.8, start_delay=0.1, model="corner")
    result = run_test(spec, load_vehicle(None))
    path = tmp_path_factory.mktemp("export") / "sine"
    write_run_bag(result, path, start_ns=1_766_300_000_000_000_000)  # a wall-clock start, as the live rig stamps
    with open_bag(path) as b:
        streams = b.read_many(topics.STREAMS)
    expected = {f"{t}/{k.replace('.', '/')}": np.asarray(v, dtype=float)
                for t, s in streams.items() for k, v in s.fields.items()}
    return path, result.n, expected


def export(bag_path, fmt, out):
    assert analysis_main(["export", str(bag_path), "--to", fmt, "-o", str(out)]) == 0
    return out


def test_mf4_export_opens_in_asammdf_with_every_channel_unit_and_sample(bag, tmp_path):
    from asammdf import MDF  # not at collection: asammdf pulls in sympy, heavy for every worker

    path, n, expected = bag
    out = export(path, "mf4", tmp_path / "run.mf4")
    mdf = MDF(str(out))
    got = {name: mdf.get(name) for name in mdf.channels_db if name != "time"}
    mdf.close()
    assert set(got) == set(expected)
    assert got["/suspension/sensors/acc_cg"].unit == "m/s^2"
    assert got["/rig/actuator_state/fl/displacement"].unit == "m"
    assert got["/suspension/state/fl/theta"].unit == "rad"
    assert got["/rig/actuator_state/rr/flags"].unit == "-"
    for name, sig in got.items():
        assert sig.samples.size == n, name
        assert np.array_equal(sig.samples.astype(float), expected[name]), name
    t = got["/suspension/sensors/acc_cg"].timestamps
    assert t[0] == 0.0 and abs(t[1] - 1e-3) < 1e-15


def test_rsp_export_reads_in_rpc3_file_to_half_an_lsb(bag, tmp_path):
    path, n, expected = bag
    out = export(path, "rsp", tmp_path / "run.rsp")
    chans, params = rpc3.read(str(out))
    assert params["DELTA_T"] == pytest.approx(1e-3, rel=1e-12) and params["SAMPLES"] == n
    assert {c.name for c in chans} == set(expected)
    for c in chans:
        peak = np.max(np.abs(expected[c.name]))
        lsb = peak / formats.rpc3.INT_FULL_SCALE if peak > 0 else 1.0
        err = np.abs(np.asarray(c.data, dtype=float) - expected[c.name])
        assert np.all(err <= 0.5 * lsb + 2.0**-24 * np.abs(expected[c.name]) + 1e-300), c.name


def test_csv_export_is_exact_and_plotjuggler_shaped(bag, tmp_path):
    path, n, expected = bag
    out = export(path, "csv", tmp_path / "run.csv")
    first = out.read_text().splitlines()[0].split(",")
    assert first[0] == "t [s]" and "/suspension/sensors/acc_seat [m/s^2]" in first
    cs = formats.read_channels(out)
    assert cs.n == n and cs.rate_hz == 1000.0
    for name in cs.names:
        assert np.array_equal(cs.column(name), expected[name]), name


def test_export_of_a_missing_bag_is_one_line_exit_2(tmp_path, capsys):
    assert analysis_main(["export", str(tmp_path / "nope"), "--to", "mf4"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "nope" in err and not list(tmp_path.iterdir())
