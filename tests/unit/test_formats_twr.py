"""TWR on measured-data files end to end: an RPC III ``.rsp`` target (a run's sensors written as int16) in,
``python -m rig_sim.cli twr`` iterating on it, the best drive out as an RPC III ``.drv`` that a ``drive_file:``
test replays like the CSV drive (to the drive's int16 resolution)."""

from __future__ import annotations

import numpy as np
import pytest
import rpc3

from rig_sim import formats
from rig_sim.apps.cli import main
from rig_sim.control import identify, iterate, target
from rig_sim.engine.run import run_test
from rig_sim.errors import ParameterError
from rig_sim.model.params import load_vehicle
from rig_sim.paths import config_dir
from rig_sim.rig.description import load_test
from rig_sim.rig.profiles import command_track, load_drive_file

CHANNELS = ("acc_strut_fl", "acc_strut_fr", "acc_shock_rl", "acc_shock_rr", "disp_strut_fl", "disp_strut_fr")


@pytest.fixture(scope="module")
def rsp_target(tmp_path_factory):
    """A 4 s ISO road run's sensor channels as an .rsp (accelerations in g, string pots in mm: units at the
    edge): (path, run, work folder)."""
    work = tmp_path_factory.mktemp("twr_rsp")
    run = run_test(load_test(config_dir() / "tests" / "iso_road.yaml").replace(duration=4.0), load_vehicle())
    g = 9.80665
    data = np.column_stack([run.sensors[c] / g if c.startswith("acc") else run.sensors[c] * 1e3 for c in CHANNELS])
    units = tuple("g" if c.startswith("acc") else "mm" for c in CHANNELS)
    rsp = formats.write_channels(work / "road_measured.rsp", formats.ChannelSet(CHANNELS, units, 1000.0, data))
    return rsp, run, work


@pytest.fixture(scope="module")
def frf(rsp_target):
    """An FRF of the vehicle identified on 20 s of random drives (only the slow end-to-end test needs it)."""
    rsp, _, work = rsp_target
    tg = target.load_target(rsp)
    found, _, _ = identify.identify(load_vehicle(), iterate.base_spec(tg), tg.channels,
                                    identify.IdentifyConfig(duration=20.0, nperseg=4096), work)
    return found.save(work / "frf.npz")


def test_rsp_target_reads_to_si_within_half_an_lsb(rsp_target):
    rsp, run, _ = rsp_target
    tg = target.load_target(rsp)
    assert tg.channels == CHANNELS and tg.dt == 1e-3 and tg.n == run.n
    for i, c in enumerate(CHANNELS):
        x = run.sensors[c]
        lsb = np.max(np.abs(x)) / formats.rpc3.INT_FULL_SCALE
        assert np.max(np.abs(tg.data[i] - x)) <= 0.5 * lsb * (1 + 1e-6) + 2.0**-24 * np.max(np.abs(x))


def test_twr_on_an_rsp_target_writes_a_drv_drive_that_replays(rsp_target, frf, tmp_path, capsys):
    rsp = rsp_target[0]
    out = tmp_path / "out"
    assert main(["twr", "--target", str(rsp), "--frf", str(frf), "--iterations", "2", "--tolerance", "0",
                 "--no-bags", "--no-figures", "-o", str(out)]) == 0  # the file path is the point: two runs, no PNGs
    assert "best iteration" in capsys.readouterr().out
    chans, params = rpc3.read(str(out / "drive.drv"))
    assert params["TIME_TYPE"] == "DRIVE" and [c.name for c in chans] == ["FL", "FR", "RL", "RR"]
    assert {c.unit for c in chans} == {"m"} and params["DELTA_T"] == pytest.approx(1e-3, rel=1e-12)
    t_csv, z_csv = load_drive_file(out / "drive.csv")
    t_drv, z_drv = load_drive_file(out / "drive.drv")
    assert np.allclose(t_drv, t_csv, rtol=0, atol=1e-9)
    lsb = np.max(np.abs(z_csv), axis=1, keepdims=True) / formats.rpc3.INT_FULL_SCALE
    assert np.all(np.abs(z_drv - z_csv) <= 0.5 * lsb * (1 + 1e-6) + 2.0**-24 * np.abs(z_csv))
    # drive_file: accepts the .drv -- the same test as the CSV drive, to the int16 resolution
    csv_test = load_test(out / "drive.yaml")
    drv_test = csv_test.replace(drive_file=str(out / "drive.drv"))
    vehicle = load_vehicle()
    a, b = command_track(csv_test, vehicle), command_track(drv_test, vehicle)
    assert np.max(np.abs(a.displacement - b.displacement)) <= np.max(lsb)


def test_a_target_at_another_rate_is_resampled_with_a_warning_or_refused(tmp_path):
    import warnings

    t = np.arange(1000) / 500.0  # 2 s at 500 Hz
    acc = np.sin(2 * np.pi * 3.0 * t)
    f = formats.write_channels(tmp_path / "t500.mf4", formats.ChannelSet(("acc_cg",), ("m/s^2",), 500.0,
                                                                         acc[:, None]))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tg = target.load_target(f)
    assert any("500 Hz resampled to the rig's 1000 Hz" in str(w.message) for w in caught)
    assert tg.dt == 1e-3 and tg.n == 2000
    mid = slice(200, 1800)  # away from the ends' filter transients
    assert np.max(np.abs(tg.data[0][mid] - np.sin(2 * np.pi * 3.0 * tg.t[mid]))) < 1e-3
    odd = formats.write_channels(tmp_path / "odd.mf4", formats.ChannelSet(("acc_cg",), ("m/s^2",),
                                                                         1000 * 2**0.5, np.zeros((200, 1))))
    with pytest.raises(ParameterError) as e:
        target.load_target(odd)
    assert "sample rate" in str(e.value) and "\n" not in str(e.value)


def test_twr_on_a_truncated_rsp_is_one_line_exit_2(tmp_path, capsys):
    f = formats.write_channels(tmp_path / "t.rsp", formats.ChannelSet(("acc_cg",), ("m/s^2",), 1000.0,
                                                                      np.sin(np.arange(3000.0))[:, None]))
    f.write_bytes(f.read_bytes()[:-2000])
    assert main(["twr", "--target", str(f), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "truncated" in err and not (tmp_path / "out").exists()
