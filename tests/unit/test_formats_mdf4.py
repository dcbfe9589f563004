"""ASAM MDF4 (rig_sim.formats.mdf4): our writer against asammdf's reader, asammdf's writer against our reader,
and our file walked by hand along the MDF 4.1 block structure (ID block, HD -> DG -> CG -> CN links, TX names
and units, the DT records), so a library bug cannot hide behind a round trip."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from rig_sim import formats
from rig_sim.errors import ParameterError
from rig_sim.formats import ChannelSet


def channels(n=1500, rate=500.0) -> ChannelSet:
    t = np.arange(n) / rate
    return ChannelSet(("fl.displacement", "acc_seat", "theta"), ("m", "m/s^2", "rad"), rate,
                      np.column_stack([0.01 * np.sin(3 * t), 2.0 * np.cos(11 * t), 1e-3 * t]))


def block(raw: bytes, at: int):
    """An MDF4 block by hand: 24-byte header (id, reserved, length, link count), links, then its data."""
    bid, _, length, n_links = struct.unpack_from("<4s4sQQ", raw, at)
    links = struct.unpack_from(f"<{n_links}Q", raw, at + 24)
    return bid, length, links, at + 24 + 8 * n_links


def text(raw: bytes, at: int) -> str:
    bid, length, _, data = block(raw, at)
    assert bid in (b"##TX", b"##MD")
    return raw[data:at + length].rstrip(b"\0").decode("utf-8")


def test_our_writer_walked_by_hand(tmp_path):
    cs = channels()
    raw = formats.write_channels(tmp_path / "run.mf4", cs).read_bytes()
    assert raw[:8] == b"MDF     " and raw[8:12] == b"4.10"
    assert struct.unpack_from("<H", raw, 28)[0] == 410  # id_ver
    hd_id, _, hd_links, _ = block(raw, 64)
    assert hd_id == b"##HD"
    dg_id, _, dg_links, dg_data = block(raw, hd_links[0])
    assert dg_id == b"##DG" and dg_links[0] == 0  # one data group
    rec_id_size = raw[dg_data]
    cg_id, _, cg_links, cg_data = block(raw, dg_links[1])
    assert cg_id == b"##CG" and cg_links[0] == 0  # one channel group: one time base
    _rec_id, cycles, _flags, _sep, _res, data_bytes, inval_bytes = struct.unpack_from("<QQHH4sII", raw, cg_data)
    assert cycles == cs.n
    found = {}
    cn = cg_links[1]
    while cn:
        cn_id, _, cn_links, cn_data = block(raw, cn)
        assert cn_id == b"##CN"
        cn_type, sync, data_type, bit_offset, byte_offset, bit_count = struct.unpack_from("<BBBBII", raw, cn_data)
        assert bit_offset == 0  # byte-aligned values
        found[text(raw, cn_links[2])] = (text(raw, cn_links[6]) if cn_links[6] else "", cn_type, sync, data_type,
                                         byte_offset, bit_count)
        cn = cn_links[0]
    assert found["time"][:3] == ("s", 2, 1)  # master channel, time synchronisation
    for name, unit in zip(cs.names, cs.units):
        assert found[name][0] == unit and found[name][1] == 0  # fixed-length value channel
        assert found[name][3] == 4 and found[name][5] == 64  # IEEE 754 little-endian float64
    dt_id, dt_len, _, dt_data = block(raw, dg_links[2])
    assert dt_id == b"##DT" and dt_len - 24 == cs.n * (rec_id_size + data_bytes + inval_bytes)
    rec = rec_id_size + data_bytes + inval_bytes
    rows = np.frombuffer(raw[dt_data:dt_data + cs.n * rec], dtype=np.uint8).reshape(cs.n, rec)
    for j, name in enumerate(cs.names):
        off = rec_id_size + found[name][4]
        col = rows[:, off:off + 8].copy().view("<f8")[:, 0]
        assert np.array_equal(col, cs.data[:, j])
    t_off = rec_id_size + found["time"][4]
    assert np.array_equal(rows[:, t_off:t_off + 8].copy().view("<f8")[:, 0], np.arange(cs.n) / cs.rate_hz)


def test_our_writer_against_asammdf(tmp_path):
    from asammdf import MDF  # not at collection: asammdf pulls in sympy, heavy for every worker

    cs = channels()
    mdf = MDF(str(formats.write_channels(tmp_path / "a.mf4", cs)))
    for j, (name, unit) in enumerate(zip(cs.names, cs.units)):
        sig = mdf.get(name)
        assert sig.unit == unit and np.array_equal(sig.samples, cs.data[:, j])
        assert np.allclose(np.diff(sig.timestamps), 1 / cs.rate_hz, rtol=1e-12)
    mdf.close()


def test_asammdf_writer_against_our_reader(tmp_path):
    from asammdf import MDF, Signal  # not at collection: asammdf pulls in sympy, heavy for every worker

    t = np.arange(2000) * 1e-3
    mdf = MDF(version="4.10")
    mdf.append([Signal(np.sin(t), t, name="acc_cg", unit="g"), Signal(np.cos(t), t, name="disp_strut_fr",
                                                                      unit="mm")])
    mdf.save(str(tmp_path / "lib.mf4"), overwrite=True)
    mdf.close()
    cs = formats.read_channels(tmp_path / "lib.mf4")
    assert cs.names == ("acc_cg", "disp_strut_fr") and cs.units == ("g", "mm") and cs.rate_hz == 1000.0
    assert np.array_equal(cs.data[:, 0], np.sin(t)) and np.array_equal(cs.data[:, 1], np.cos(t))
    si = formats.to_si(cs)
    assert si.units == ("m/s^2", "m") and si.data[5, 0] == pytest.approx(9.80665 * np.sin(t[5]), rel=1e-15)


def test_two_time_bases_are_refused(tmp_path):
    from asammdf import MDF, Signal  # not at collection: asammdf pulls in sympy, heavy for every worker

    mdf = MDF(version="4.10")
    t1, t2 = np.arange(100) * 1e-3, np.arange(50) * 2e-3
    mdf.append([Signal(np.zeros(100), t1, name="a", unit="m")])
    mdf.append([Signal(np.zeros(50), t2, name="b", unit="m")])
    mdf.save(str(tmp_path / "two.mf4"), overwrite=True)
    mdf.close()
    with pytest.raises(ParameterError) as e:
        formats.read_channels(tmp_path / "two.mf4")
    assert "another time base" in str(e.value) and "\n" not in str(e.value)


def test_not_an_mdf_file_is_a_one_line_error(tmp_path):
    (tmp_path / "bad.mf4").write_bytes(b"MDF     4.10    " + b"\0" * 40)
    with pytest.raises(ParameterError) as e:
        formats.read_channels(tmp_path / "bad.mf4")
    assert "\n" not in str(e.value)
