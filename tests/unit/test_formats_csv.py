"""CSV with units in the header (rig_sim.formats.csvfile) and the dispatcher: our writer's text checked line by
line, a file written by hand read, exact float64 round trip, units to SI, bad files as one-line errors."""

from __future__ import annotations

import numpy as np
import pytest

from rig_sim import formats
from rig_sim.errors import ParameterError
from rig_sim.formats import ChannelSet


def test_written_text_is_the_plotjuggler_layout(tmp_path):
    cs = ChannelSet(("acc_cg", "fl.displacement"), ("m/s^2", "m"), 200.0,
                    np.array([[0.1, 1e-3], [0.2, 2e-3], [1 / 3, -5e-4]]))
    lines = formats.write_channels(tmp_path / "a.csv", cs).read_text().splitlines()
    assert lines[0] == "t [s],acc_cg [m/s^2],fl.displacement [m]"
    assert [float(v) for v in lines[1].split(",")] == [0.0, 0.1, 1e-3]
    assert [float(v) for v in lines[3].split(",")] == [0.01, 1 / 3, -5e-4]  # every digit kept
    back = formats.read_channels(tmp_path / "a.csv")
    assert back.names == cs.names and back.units == cs.units and back.rate_hz == 200.0
    assert np.array_equal(back.data, cs.data)


def test_a_file_written_by_hand(tmp_path):
    (tmp_path / "h.csv").write_text("# DAQ export\ntime [ms],acc_seat [g],disp_strut_fl [mm]\n"
                                    "0,0.5,1\n2,0.25,2\n4,0,3\n")
    cs = formats.read_channels(tmp_path / "h.csv")
    assert cs.rate_hz == 500.0 and cs.units == ("g", "mm")
    si = formats.to_si(cs)
    assert si.units == ("m/s^2", "m")
    assert np.array_equal(si.column("disp_strut_fl"), np.array([1, 2, 3]) * 1e-3)
    assert si.column("acc_seat")[0] == 0.5 * 9.80665


@pytest.mark.parametrize("text,needle", [
    ("t [s],a\n0,1\n1,2\n", "header column 2"),
    ("t [s],a []\n0,1\n1,2\n", "no unit"),
    ("t [s],a [m]\n0,1\n1,2\n3,4\n", "uniform sample rate"),
    ("t [s],a [m]\n0,1\n1,2\n0.5,4\n", "strictly increasing time"),
    ("t [s],a [m]\n0,1\n1,x\n2,4\n", "numbers only"),
    ("t [s],a [m]\n0,1\n1,2,3\n2,4\n", "2 columns"),
    ("x [m],a [m]\n0,1\n1,2\n2,4\n", "first column"),
    ("t [s],a [m],a [m]\n0,1,1\n1,2,2\n", "repeated"),
])
def test_bad_files_are_one_line_errors(tmp_path, text, needle):
    (tmp_path / "b.csv").write_text(text)
    with pytest.raises(ParameterError) as e:
        formats.read_channels(tmp_path / "b.csv")
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_unknown_unit_and_extension_are_refused(tmp_path):
    cs = ChannelSet(("a",), ("parsec",), 10.0, np.zeros((3, 1)))
    with pytest.raises(ParameterError, match="parsec"):
        formats.to_si(cs)
    with pytest.raises(ParameterError, match="extensions"):
        formats.read_channels(tmp_path / "x.wav")
    with pytest.raises(ParameterError, match="extensions"):
        formats.write_channels(tmp_path / "x.tdms", cs)
