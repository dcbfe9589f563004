"""Fast CDR codec: bytes identical to rosbags' serialize_cdr, decode identical to its deserialize_cdr."""

from __future__ import annotations

import numpy as np
import pytest

from rig_sim.bag import cdr, typesys

_BASE, _NAME, _ARRAY, _SEQ = 1, 2, 3, 4
STORE = typesys.typestore()


def _rand_prim(rng: np.random.Generator, typ: str) -> object:
    if typ == "bool":
        return bool(rng.integers(2))
    if typ == "string":
        return "".join(rng.choice(list("abcxyzé_ "), int(rng.integers(0, 12))))
    if typ == "float32":
        return float(np.float32(rng.normal()))
    if typ == "float64":
        return float(rng.normal())
    info = np.iinfo({"byte": "i1", "char": "u1"}.get(typ, typ))
    return int(rng.integers(info.min, info.max, endpoint=True, dtype=info.dtype))


def _rand_array(rng: np.random.Generator, typ: str, n: int) -> np.ndarray:
    if typ == "bool":
        return rng.integers(0, 2, n).astype(bool)
    dtype = np.dtype(cdr._PRIM[typ][2])
    if dtype.kind == "f":
        return rng.normal(size=n).astype(dtype)
    info = np.iinfo(dtype)
    return rng.integers(info.min, info.max, n, endpoint=True, dtype=dtype)


def random_message(rng: np.random.Generator, msgtype: str, max_len: int = 5) -> dict:
    """A message dict of ``msgtype`` with random content (sequence lengths 0..max_len)."""
    out: dict = {}
    for name, desc in STORE.fielddefs[msgtype][1]:
        kind = desc[0]
        if kind == _BASE:
            out[name] = _rand_prim(rng, desc[1][0])
        elif kind == _NAME:
            out[name] = random_message(rng, desc[1], max_len)
        else:
            sub, length = desc[1]
            n = length if kind == _ARRAY else int(rng.integers(0, max_len + 1))
            if sub[0] == _BASE and sub[1][0] != "string":
                out[name] = _rand_array(rng, sub[1][0], n)
            elif sub[0] == _BASE:
                out[name] = [_rand_prim(rng, "string") for _ in range(n)]
            else:
                out[name] = [random_message(rng, sub[1], max_len) for _ in range(n)]
    return out


def to_rosbags(msgtype: str, msg: dict) -> object:
    """Convert a message dict to a rosbags message object."""
    kwargs = {}
    for name, desc in STORE.fielddefs[msgtype][1]:
        value = msg[name]
        if desc[0] == _NAME:
            value = to_rosbags(desc[1], value)
        elif desc[0] in (_ARRAY, _SEQ) and desc[1][0][0] == _NAME:
            value = [to_rosbags(desc[1][0][1], v) for v in value]
        kwargs[name] = value
    return STORE.types[msgtype](**kwargs)


def assert_same(msgtype: str, ours: dict, theirs: object) -> None:
    """Compare a decoded dict with a rosbags message object, field by field."""
    for name, desc in STORE.fielddefs[msgtype][1]:
        a, b = ours[name], getattr(theirs, name)
        if desc[0] == _NAME:
            assert_same(desc[1], a, b)
        elif desc[0] in (_ARRAY, _SEQ) and desc[1][0][0] == _NAME:
            assert len(a) == len(b)
            for x, y in zip(a, b, strict=True):
                assert_same(desc[1][0][1], x, y)
        elif isinstance(b, np.ndarray):
            assert isinstance(a, np.ndarray) and a.dtype == b.dtype, name
            np.testing.assert_array_equal(a, b)
        else:
            assert a == b, (msgtype, name, a, b)


@pytest.mark.parametrize("msgtype", [*typesys.OUR_TYPES, *typesys.STD_TYPES])
def test_our_types_bytes_identical_and_round_trip(msgtype: str) -> None:
    rng = np.random.default_rng(abs(hash(msgtype)) % 2**32)
    for max_len in (0, 1, 3, 17):
        for _ in range(5):
            msg = random_message(rng, msgtype, max_len)
            ours = cdr.encode(msgtype, msg)
            theirs = bytes(STORE.serialize_cdr(to_rosbags(msgtype, msg), msgtype))
            assert ours == theirs
            assert ours[:4] == b"\x00\x01\x00\x00"
            back = cdr.decode(msgtype, ours)
            assert_same(msgtype, back, STORE.deserialize_cdr(ours, msgtype))
            assert cdr.encode(msgtype, back) == ours


def test_every_jazzy_type_bytes_identical() -> None:
    """The generator is generic: all ~170 types of the Jazzy store (arrays, strings, nested sequences)."""
    rng = np.random.default_rng(7)
    for msgtype in sorted(STORE.fielddefs):
        for _ in range(2):
            msg = random_message(rng, msgtype, 3)
            assert cdr.encode(msgtype, msg) == bytes(STORE.serialize_cdr(to_rosbags(msgtype, msg), msgtype)), msgtype


def test_block_message_layout_by_hand() -> None:
    """Alignment spelled out once for a SensorFrame with 2 samples (offsets after the 4-byte header)."""
    msg = {"header": cdr.header(1_500_000_000, "v"), "first_index": 7, "sample_period": 1e-3, "count": 2}
    names = [n for n, _ in STORE.fielddefs["rig_interfaces/msg/SensorFrame"][1][4:]]
    for i, name in enumerate(names):
        msg[name] = np.array([i, i + 0.5])
    data = cdr.encode("rig_interfaces/msg/SensorFrame", msg)
    body = data[4:]
    assert body[0:8] == np.array([1, 500_000_000], "<i4").tobytes()  # stamp sec, nanosec
    assert body[8:12] == (2).to_bytes(4, "little") and body[12:14] == b"v\x00"  # frame_id incl. NUL
    assert body[16:24] == (7).to_bytes(8, "little")  # first_index aligned to 8 (2 bytes padding)
    assert np.frombuffer(body[24:32], "<f8")[0] == 1e-3
    assert body[32:36] == (2).to_bytes(4, "little")  # count
    assert body[36:40] == (2).to_bytes(4, "little")  # acc_strut_fl length, then data aligned to 8 at 40
    assert np.array_equal(np.frombuffer(body[40:56], "<f8"), [0, 0.5])
    assert len(data) == 4 + 56 + 8 * (4 + 4 + 16)  # each later array: length, 4 bytes padding, 2 doubles


def test_errors_are_clear() -> None:
    with pytest.raises(cdr.CdrError, match="not little-endian"):
        cdr.decode("std_msgs/msg/Header", b"\x00\x00\x00\x00" + bytes(12))
    with pytest.raises(cdr.CdrError, match="Header"):
        cdr.decode("std_msgs/msg/Header", b"\x00\x01\x00\x00" + bytes(6))
    with pytest.raises(cdr.CdrError, match=r"frame_id|KeyError"):
        cdr.encode("std_msgs/msg/Header", {"stamp": {"sec": 0, "nanosec": 0}})
    with pytest.raises(cdr.CdrError, match="1-D"):
        cdr.encode("rig_interfaces/msg/PostBlock", {k: np.zeros((2, 2)) for k in ["command_displacement"]})
