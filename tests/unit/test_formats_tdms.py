"""NI TDMS (rig_sim.formats.tdms, read): a file written with nptdms's writer, and one written by hand from the
TDMS file-format layout (lead-in, metadata with object paths, raw data index and properties, then the raw
doubles), read by our reader -- the hand-made one also by nptdms's reader, so both agree on what the spec says."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from nptdms import ChannelObject, GroupObject, TdmsFile, TdmsWriter

from rig_sim import formats
from rig_sim.errors import ParameterError

TOC_META, TOC_NEW_OBJ_LIST, TOC_RAW = 1 << 1, 1 << 2, 1 << 3
TDS_DOUBLE, TDS_STRING = 10, 0x20


def _string(s: str) -> bytes:
    b = s.encode("utf-8")
    return struct.pack("<I", len(b)) + b


def _prop(name: str, value) -> bytes:
    if isinstance(value, str):
        return _string(name) + struct.pack("<I", TDS_STRING) + _string(value)
    return _string(name) + struct.pack("<Id", TDS_DOUBLE, float(value))


def hand_tdms(path, group: str, chans: dict[str, tuple[str, np.ndarray]], increment: float) -> None:
    """One segment: root, group and channel objects (channel: raw data index of n doubles, unit_string,
    wf_increment, wf_start_offset), raw data channel after channel (not interleaved)."""
    n = len(next(iter(chans.values()))[1])
    objs = [_string("/") + struct.pack("<I", 0xFFFFFFFF) + struct.pack("<I", 0),
            _string(f"/'{group}'") + struct.pack("<I", 0xFFFFFFFF) + struct.pack("<I", 0)]
    raw = b""
    for name, (unit, values) in chans.items():
        index = struct.pack("<IIIQ", 20, TDS_DOUBLE, 1, n)
        props = [_prop("unit_string", unit), _prop("wf_increment", increment), _prop("wf_start_offset", 0.0)]
        objs.append(_string(f"/'{group}'/'{name}'") + index + struct.pack("<I", len(props)) + b"".join(props))
        raw += np.asarray(values, dtype="<f8").tobytes()
    meta = struct.pack("<I", len(objs)) + b"".join(objs)
    lead = b"TDSm" + struct.pack("<IIQQ", TOC_META | TOC_NEW_OBJ_LIST | TOC_RAW, 4713, len(meta) + len(raw),
                                 len(meta))
    path.write_bytes(lead + meta + raw)


def test_a_file_written_by_hand_from_the_spec(tmp_path):
    t = np.arange(1200) * 2e-3
    acc, disp = np.sin(5 * t), 0.01 * np.cos(2 * t)
    path = tmp_path / "hand.tdms"
    hand_tdms(path, "daq", {"acc_cg": ("m/s^2", acc), "disp_strut_fl": ("mm", disp)}, 2e-3)
    cs = formats.read_channels(path)
    assert cs.names == ("acc_cg", "disp_strut_fl") and cs.units == ("m/s^2", "mm") and cs.rate_hz == 500.0
    assert np.array_equal(cs.data[:, 0], acc) and np.array_equal(cs.data[:, 1], disp)
    lib = TdmsFile.read(str(path))  # the library reads our hand-made file the same way
    assert np.array_equal(lib["daq"]["acc_cg"][:], acc) and lib["daq"]["disp_strut_fl"].properties[
        "unit_string"] == "mm"


def test_nptdms_writer_against_our_reader(tmp_path):
    t = np.arange(800) * 1e-3
    with TdmsWriter(str(tmp_path / "lib.tdms")) as w:
        w.write_segment([GroupObject("rig"),
                         ChannelObject("rig", "acc_seat", np.cos(t), properties={"unit_string": "g",
                                                                                 "wf_increment": 1e-3}),
                         ChannelObject("rig", "fl", np.sin(t), properties={"unit_string": "m",
                                                                           "wf_increment": 1e-3})])
    cs = formats.read_channels(tmp_path / "lib.tdms")
    assert cs.names == ("acc_seat", "fl") and cs.units == ("g", "m") and cs.rate_hz == 1000.0
    assert np.array_equal(cs.data, np.column_stack([np.cos(t), np.sin(t)]))


def test_a_channel_without_timing_or_unit_is_refused(tmp_path):
    t = np.arange(100) * 1e-3
    with TdmsWriter(str(tmp_path / "a.tdms")) as w:
        w.write_segment([GroupObject("g"), ChannelObject("g", "x", t, properties={"unit_string": "m"})])
    with pytest.raises(ParameterError, match="wf_increment"):
        formats.read_channels(tmp_path / "a.tdms")
    with TdmsWriter(str(tmp_path / "b.tdms")) as w:
        w.write_segment([GroupObject("g"), ChannelObject("g", "x", t, properties={"wf_increment": 1e-3})])
    with pytest.raises(ParameterError, match="no unit"):
        formats.read_channels(tmp_path / "b.tdms")


def test_a_truncated_file_is_a_one_line_error(tmp_path):
    path = tmp_path / "t.tdms"
    hand_tdms(path, "daq", {"acc_cg": ("m/s^2", np.zeros(500))}, 1e-3)
    path.write_bytes(path.read_bytes()[:60])
    with pytest.raises(ParameterError) as e:
        formats.read_channels(path)
    assert "\n" not in str(e.value)


def test_a_time_channel_gives_the_rate_when_there_is_no_waveform_timing(tmp_path):
    t = np.arange(400) * 2.5e-3
    with TdmsWriter(str(tmp_path / "tc.tdms")) as w:
        w.write_segment([GroupObject("daq"), ChannelObject("daq", "Time", t, properties={"unit_string": "s"}),
                         ChannelObject("daq", "acc_cg", np.sin(t), properties={"unit_string": "m/s^2"})])
    cs = formats.read_channels(tmp_path / "tc.tdms")
    assert cs.names == ("acc_cg",) and cs.rate_hz == 400.0 and np.array_equal(cs.data[:, 0], np.sin(t))
