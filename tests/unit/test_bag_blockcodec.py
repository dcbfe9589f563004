"""The numpy block codec (rig_sim.bag.blockcodec) writes rosbags' serialize_cdr bytes and reads them back equal."""

from __future__ import annotations

import numpy as np
import pytest

from rig_sim.bag import blockcodec, serde, typesys

BLOCK_TYPES = typesys.BLOCK_TYPES


def _random_message(store, msgtype: str, rng: np.random.Generator, n: int) -> dict:
    """A dict of ``msgtype`` with random values; arrays of ``n`` samples (some empty), odd-length strings."""
    out: dict = {}
    for name, kind, detail in serde.fields_of(store, msgtype):
        if kind == "scalar":
            if detail == "bool":
                out[name] = bool(rng.integers(2))
            elif detail.startswith("float"):
                out[name] = float(rng.normal() * 10.0 ** rng.integers(-5, 5))
            else:
                info = np.iinfo(serde.DTYPES[detail])
                out[name] = int(rng.integers(info.min, info.max, endpoint=True, dtype=np.int64)
                                if info.max <= 2**62 else rng.integers(0, 2**63))
        elif kind == "string":
            out[name] = "".join(rng.choice(list("abcé/_ 7"), size=int(rng.integers(0, 9))))
        elif kind == "array":
            m = 0 if rng.random() < 0.15 else n
            dtype = detail
            if dtype.kind == "f":
                out[name] = rng.normal(size=m).astype(dtype)
            elif dtype.kind == "b":
                out[name] = rng.integers(0, 2, size=m).astype(bool)
            else:
                out[name] = rng.integers(0, 200, size=m).astype(dtype)
        elif kind == "message":
            out[name] = _random_message(store, detail, rng, n)
        else:
            raise AssertionError(f"{msgtype}.{name}: {kind} is not in a block type")
    return out


def _equal(a, b) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], dict):
            _equal(a[k], b[k])
        elif isinstance(a[k], np.ndarray):
            assert np.asarray(b[k]).dtype == a[k].dtype, k
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        else:
            assert a[k] == b[k], k


@pytest.mark.parametrize("msgtype", BLOCK_TYPES)
def test_bytes_equal_rosbags_serialize_cdr_over_random_messages(msgtype: str) -> None:
    store = typesys.typestore()
    codec = blockcodec.codec_for(store, msgtype)
    assert codec is not None, f"{msgtype}: the block codec must support every block type"
    ref = serde.Codec(store)
    ref.block_codec = lambda t: None  # rosbags' serialize_cdr / deserialize_cdr only
    rng = np.random.default_rng(10)
    for i in range(200):
        msg = _random_message(store, msgtype, rng, int(rng.choice([0, 1, 2, 3, 5, 7, 1000])))
        ours = codec.encode(msg)
        theirs = ref.encode(msgtype, msg)
        assert ours == theirs, f"{msgtype} message {i}: {len(ours)} vs {len(theirs)} bytes"
        _equal(ref.decode(msgtype, theirs), codec.decode(theirs))


@pytest.mark.parametrize("msgtype", BLOCK_TYPES)
def test_truncated_bytes_raise_not_misread(msgtype: str) -> None:
    store = typesys.typestore()
    codec = blockcodec.codec_for(store, msgtype)
    msg = _random_message(store, msgtype, np.random.default_rng(3), 5)
    data = codec.encode(msg)
    for cut in range(0, len(data) - 1, 7):
        with pytest.raises(blockcodec.BlockCodecError):
            codec.decode_flat(data[:cut])


def test_unsupported_types_fall_back_to_rosbags() -> None:
    store = typesys.typestore()
    # sequences of strings / messages are not in the codec: None, so the caller uses rosbags' serde
    assert blockcodec.codec_for(store, "rcl_interfaces/msg/ParameterEvent") is None
    assert blockcodec.codec_for(store, "std_msgs/msg/Empty") is None


def test_strided_arrays_and_bad_shapes() -> None:
    store = typesys.typestore()
    msgtype = "rig_interfaces/msg/SensorFrame"
    codec = blockcodec.codec_for(store, msgtype)
    ref = serde.Codec(store)
    ref.block_codec = lambda t: None  # rosbags only
    msg = _random_message(store, msgtype, np.random.default_rng(5), 40)
    msg["acc_seat"] = np.arange(80.0)[::2]  # not contiguous (rosbags needs a contiguous copy, ours takes it)
    assert codec.encode(msg) == ref.encode(msgtype, {**msg, "acc_seat": np.ascontiguousarray(msg["acc_seat"])})
    assert serde.default_codec().block_codec(msgtype) is not None  # serde.encode takes this codec for block types
    msg["acc_seat"] = np.zeros((2, 20))
    with pytest.raises(serde.SerdeError, match="acc_seat"):
        serde.encode(msgtype, msg)
    msg["acc_seat"] = np.zeros(40)
    del msg["acc_cg"]
    with pytest.raises(serde.SerdeError, match="acc_cg"):
        serde.encode(msgtype, msg)
