"""RPC III (rig_sim.formats.rpc3): our writer against rpc3-file's reader and the library's writer against our
reader (int16: to half an LSB of each channel's full scale), plus files parsed and written by hand from the
format's layout (128-byte keyword records, FORMAT / NUM_HEADER_BLOCKS / NUM_PARAMS first, int16 samples in
groups of PTS_PER_GROUP points per channel), so a library bug cannot hide behind a round trip."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import rpc3

from rig_sim import formats
from rig_sim.errors import ParameterError
from rig_sim.formats import ChannelSet, FormatWarning

FULL = 32752  # INT_FULL_SCALE of the format (2^15 - 16)


def channels(n=3000, rate=1000.0) -> ChannelSet:
    t = np.arange(n) / rate
    data = np.column_stack([0.012 * np.sin(2 * np.pi * 3.0 * t) * np.exp(-t),
                            9.80665 * np.cos(2 * np.pi * 0.7 * t) + 0.3 * np.sin(40 * t)])
    return ChannelSet(("fl", "acc_cg"), ("m", "m/s^2"), rate, data)


def within_half_lsb(got, want, full_scale):
    """|got - want| <= 1/2 LSB (LSB = full scale / 32752) + the float32 rounding of rpc3-file's read."""
    lsb = full_scale / FULL
    return np.all(np.abs(got - want) <= 0.5 * lsb + 2.0**-24 * np.abs(want) + 1e-18)


def records(raw: bytes) -> list[tuple[str, str]]:
    """The header's keyword records, in file order, read by hand: 32-byte keyword, 96-byte value, NUL-padded."""
    n_params = None
    out = []
    for i in range(len(raw) // 128):
        rec = raw[128 * i: 128 * (i + 1)]
        key = rec[:32].rstrip(b"\0 ").decode("latin-1")
        val = rec[32:].rstrip(b"\0 ").decode("latin-1")
        out.append((key, val))
        if key == "NUM_PARAMS":
            n_params = int(val)
        if n_params is not None and len(out) == n_params:
            break
    return out


@pytest.mark.parametrize("ext,time_type", [(".rsp", "RESPONSE"), (".drv", "DRIVE")])
def test_our_writer_read_by_hand_field_by_field(tmp_path, ext, time_type):
    cs = channels(n=3000)
    path = formats.write_channels(tmp_path / f"run{ext}", cs)
    raw = path.read_bytes()
    recs = records(raw)
    assert [k for k, _ in recs[:3]] == ["FORMAT", "NUM_HEADER_BLOCKS", "NUM_PARAMS"]
    head = dict(recs)
    assert len(head) == int(head["NUM_PARAMS"]) == len(recs)
    assert int(head["NUM_HEADER_BLOCKS"]) * 4 >= len(recs)
    assert head["FILE_TYPE"] == "TIME_HISTORY" and head["TIME_TYPE"] == time_type
    assert head["DATA_TYPE"] == "SHORT_INTEGER" and int(head["INT_FULL_SCALE"]) == FULL
    assert float(head["DELTA_T"]) == 1e-3 and int(head["CHANNELS"]) == 2 and int(head["SAMPLES"]) == 3000
    assert (head["DESC.CHAN_1"], head["UNITS.CHAN_1"]) == ("fl", "m")
    assert (head["DESC.CHAN_2"], head["UNITS.CHAN_2"]) == ("acc_cg", "m/s^2")
    pts = int(head["PTS_PER_GROUP"])
    groups = -(-int(head["FRAMES"]) * int(head["PTS_PER_FRAME"]) // pts)
    header_bytes = int(head["NUM_HEADER_BLOCKS"]) * 512
    assert len(raw) == header_bytes + groups * pts * 2 * 2
    ints = np.frombuffer(raw[header_bytes:], dtype="<i2").reshape(groups, 2, pts).transpose(1, 0, 2).reshape(2, -1)
    for j in range(2):
        x = cs.data[:, j]
        scale = float(head[f"SCALE.CHAN_{j + 1}"])
        assert scale == pytest.approx(np.max(np.abs(x)) / FULL, rel=1e-12)
        assert np.max(np.abs(ints[j, :3000])) == FULL  # the peak is the full scale
        assert np.all(np.abs(ints[j, :3000] * scale - x) <= 0.5 * scale * (1 + 1e-9))


def test_a_file_written_by_hand_reads_exactly(tmp_path):
    """Spec layout by hand: 2 channels, 3 frames of 256 points = 3 groups, channel after channel per group."""
    pts, n = 256, 768
    rng = np.random.default_rng(5)
    ints = rng.integers(-FULL, FULL + 1, size=(2, n)).astype("<i2")
    scales = (2.5e-7, 3.0e-4)
    params = [("FORMAT", "BINARY_IEEE_LITTLE_END"), ("NUM_HEADER_BLOCKS", "0"), ("NUM_PARAMS", "0"),
              ("FILE_TYPE", "TIME_HISTORY"), ("TIME_TYPE", "RESPONSE"), ("DELTA_T", "0.0005"), ("CHANNELS", "2"),
              ("DATA_TYPE", "SHORT_INTEGER"), ("PTS_PER_FRAME", str(pts)), ("PTS_PER_GROUP", str(pts)),
              ("FRAMES", "3"), ("HALF_FRAMES", "0"), ("REPEATS", "1"), ("BYPASS_FILTER", "0"),
              ("INT_FULL_SCALE", str(FULL)), ("PARTITIONS", "1"), ("PART.CHAN_1", "1"), ("PART.NCHAN_1", "2")]
    for i, (name, unit, scale) in enumerate((("disp_strut_fl", "m", scales[0]), ("acc_seat", "m/s^2", scales[1])), 1):
        params += [(f"DESC.CHAN_{i}", name), (f"UNITS.CHAN_{i}", unit), (f"SCALE.CHAN_{i}", repr(scale)),
                   (f"LOWER_LIMIT.CHAN_{i}", "-1"), (f"UPPER_LIMIT.CHAN_{i}", "1"), (f"MAP.CHAN_{i}", str(i))]
    blocks = -(-len(params) // 4)
    params[1] = ("NUM_HEADER_BLOCKS", str(blocks))
    params[2] = ("NUM_PARAMS", str(len(params)))
    head = b"".join(k.encode().ljust(32, b"\0") + v.encode().ljust(96, b"\0") for k, v in params)
    head = head.ljust(blocks * 512, b"\0")
    data = b"".join(ints[c, g * pts:(g + 1) * pts].tobytes() for g in range(3) for c in range(2))
    path = tmp_path / "hand.rsp"
    path.write_bytes(head + data)
    cs = formats.read_channels(path)
    assert cs.names == ("disp_strut_fl", "acc_seat") and cs.units == ("m", "m/s^2") and cs.rate_hz == 2000.0
    assert cs.n == n
    for j in range(2):
        want = ints[j].astype(float) * scales[j]
        assert np.all(np.abs(cs.data[:, j] - want) <= 2.0**-24 * np.abs(want))  # float32 of the library's read


def test_our_writer_against_the_library_reader(tmp_path):
    cs = channels()
    chans, params = rpc3.read(str(formats.write_channels(tmp_path / "a.rsp", cs)))
    assert [c.name for c in chans] == list(cs.names) and [c.unit for c in chans] == list(cs.units)
    assert params["DELTA_T"] == 1e-3
    for j, c in enumerate(chans):
        assert within_half_lsb(np.asarray(c.data, float), cs.data[:, j], np.max(np.abs(cs.data[:, j])))


def test_library_writer_against_our_reader(tmp_path):
    cs = channels(n=2500)
    lib = [rpc3.Channel(name=n, unit=u, dt=1e-3, data=cs.data[:, j]) for j, (n, u) in enumerate(zip(cs.names,
                                                                                                     cs.units))]
    rpc3.write(str(tmp_path / "lib.rsp"), lib)
    got = formats.read_channels(tmp_path / "lib.rsp")
    assert got.names == cs.names and got.units == cs.units and got.rate_hz == 1000.0 and got.n == 2500
    for j in range(2):
        assert within_half_lsb(got.data[:, j], cs.data[:, j], np.max(np.abs(cs.data[:, j])))


def test_truncated_file_is_a_one_line_error(tmp_path):
    path = formats.write_channels(tmp_path / "t.rsp", channels())
    raw = path.read_bytes()
    path.write_bytes(raw[:-1000])
    with pytest.raises(ParameterError) as e:
        formats.read_channels(path)
    assert "truncated" in str(e.value) and "\n" not in str(e.value)
    path.write_bytes(raw[:300])  # inside the header
    with pytest.raises(ParameterError) as e:
        formats.read_channels(path)
    assert "\n" not in str(e.value)


def test_clipped_int16_samples_are_reported_with_their_count(tmp_path):
    cs = channels(n=2048)
    path = formats.write_channels(tmp_path / "c.rsp", cs)
    raw = bytearray(path.read_bytes())
    header_bytes = int(dict(records(bytes(raw)))["NUM_HEADER_BLOCKS"]) * 512
    ints = np.frombuffer(bytes(raw[header_bytes:]), dtype="<i2").copy()
    ints[[10, 11, 12]] = 32767  # channel 1 (first group) on the rail
    ints[2048 + 5] = -32768  # channel 2
    raw[header_bytes:] = ints.tobytes()
    path.write_bytes(bytes(raw))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        formats.read_channels(path)
    texts = [str(w.message) for w in caught if issubclass(w.category, FormatWarning)]
    assert any("channel fl: 3 samples clipped" in t for t in texts)
    assert any("channel acc_cg: 1 samples clipped" in t for t in texts)


def test_a_name_longer_than_a_header_value_is_refused(tmp_path):
    cs = channels()
    with pytest.raises(ParameterError):
        formats.write_channels(tmp_path / "n.rsp", cs._replace(names=("x" * 96, "acc_cg")))


def test_float32_rpc3_files_read_to_float32(tmp_path):
    cs = channels(n=1000)
    lib = [rpc3.Channel(name=n, unit=u, dt=1e-3, data=cs.data[:, j]) for j, (n, u) in enumerate(zip(cs.names,
                                                                                                     cs.units))]
    rpc3.write(str(tmp_path / "f.rsp"), lib, datatype=float)
    got = formats.read_channels(tmp_path / "f.rsp")
    assert np.array_equal(got.data, cs.data.astype(np.float32).astype(np.float64))


def test_a_header_without_a_channel_keyword_is_a_one_line_error(tmp_path):
    path = formats.write_channels(tmp_path / "k.rsp", channels(n=600))
    raw = bytearray(path.read_bytes())
    for i in range(len(raw) // 128):
        if raw[128 * i:128 * i + 32].rstrip(b"\0") == b"UNITS.CHAN_2":
            raw[128 * i:128 * i + 32] = b"UNITS_CHAN_2".ljust(32, b"\0")  # keyword renamed: UNITS.CHAN_2 gone
            break
    path.write_bytes(bytes(raw))
    with pytest.raises(ParameterError) as e:
        formats.read_channels(path)
    assert "UNITS.CHAN_2" in str(e.value) and "\n" not in str(e.value)
