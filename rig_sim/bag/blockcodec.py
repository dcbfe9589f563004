"""numpy CDR codec for the *block* message types (one ``tobytes``/``frombuffer`` per per-sample array).

Why a second codec beside rosbags' serde: a block message (ActuatorState, SensorFrame, SuspensionState) is
a few scalars and tens of ``float64[]``/``uint8[]`` sequences of 1000 samples. rosbags' generated code is
exact, but around it go a size pass, a message object per nested type (dict -> object -> bytes on write,
bytes -> object -> arrays on read) and a copy of the result. This codec compiles the flat field list into
one straight-line Python function each way: every array goes into the output with one buffer copy (write) or
comes out as a read-only ``np.frombuffer`` view (read); :meth:`BlockCodec.fill_series` encodes a whole run's
messages of one layout in place (one numpy copy per field for all of them: ``rig_sim.recording.write_run_bag``).
``python bench/bench_bag.py`` (its "block codec" lines) measures it against rosbags' serde on a campaign bag's
block messages, and the bag end to end with and without it (``--no-block-codec``); figures in docs/logs.md.
It is used only for types whose every field it supports (primitive scalars,
unbounded strings, nested messages, unbounded sequences of primitives); any other type returns ``None``
from :func:`codec_for` and goes through rosbags.

One place for the layout: the field list is built from the typestore's ``fielddefs`` (the ``.msg`` files),
and the padding follows rosbags' own rule (``rosbags.serde.utils.align`` / ``align_after``, the same static
tracking as its generated serializer), so the bytes are rosbags' ``serialize_cdr`` bytes:
``tests/test_bag_blockcodec.py`` checks encode and decode against rosbags over random messages of every
block type (also empty arrays and odd strings).
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
from rosbags.serde.utils import SIZEMAP, align, align_after
from rosbags.typesys.store import Typestore

BASE, NAME, SEQUENCE = 1, 2, 4
#: CDR little-endian encapsulation header
CDR_LE = b"\x00\x01\x00\x00"
_STRUCT = {
    "bool": "?", "byte": "B", "char": "B", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H", "int32": "i",
    "uint32": "I", "int64": "q", "uint64": "Q", "float32": "f", "float64": "d",
}
_DTYPE = {
    "bool": "?", "byte": "u1", "char": "u1", "int8": "i1", "uint8": "u1", "int16": "<i2", "uint16": "<u2",
    "int32": "<i4", "uint32": "<u4", "int64": "<i8", "uint64": "<u8", "float32": "<f4", "float64": "<f8",
}
SCALAR, STRING, ARRAY, OPEN, CLOSE = range(5)
_U32 = struct.Struct("<I")
_ZEROS = [b"\0" * n for n in range(16)]


class SeriesPlan(NamedTuple):
    """Where the bytes of a block message are (:meth:`BlockCodec.plan`): offsets from its first byte [bytes]."""

    size: int
    #: bytes that do not depend on array values (CDR header, scalars and strings, counts, pads) as runs
    #: (offset, step, repeats, bytes): the same bytes at offset, offset + step, ... (e.g. between equal arrays)
    glue: tuple[tuple[int, int, int, bytes], ...]
    #: per-sample arrays: (offset, dotted leaf name, dtype, length) -- empty arrays are in ``glue``
    arrays: tuple[tuple[int, str, np.dtype, int], ...]
    #: scalar leaves: dotted name -> (offset, numpy dtype string)
    scalars: dict[str, tuple[int, str]]


def _max_len(plan: SeriesPlan) -> int:
    return max((n for _, _, _, n in plan.arrays), default=0)


class BlockCodecError(ValueError):
    """Bytes that are not a message of the type (truncated, impossible length, bad string)."""


class _Unsupported(Exception):
    pass


def _ops(store: Typestore, msgtype: str, prefix: str, first: bool, aligned: int, out: list) -> int:
    """Append the flat field list of ``msgtype`` to ``out``; return the static alignment after it.

    An op is (kind, name, pad, detail): ``pad`` is the alignment [bytes] to pad to before the field (0: none),
    decided as rosbags' generator decides it (``aligned < align(field)``; none before a type's first field).
    """
    fields = store.fielddefs[msgtype][1]
    if not fields:
        raise _Unsupported
    for i, (name, desc) in enumerate(fields):
        if name == "structure_needs_at_least_one_member":  # an empty type: rosbags' serde handles its pad byte
            raise _Unsupported
        need = align(desc, store)
        pad = need if (not (first and i == 0) and aligned < need and need > 1) else 0
        full = prefix + name
        kind, info = desc
        if kind == BASE:
            base, bound = info
            if bound:
                raise _Unsupported
            if base == "string":
                out.append((STRING, full, pad, None))
            elif base in _STRUCT:
                out.append((SCALAR, full, pad, struct.Struct("<" + _STRUCT[base])))
            else:
                raise _Unsupported
            aligned = align_after(desc, store)
        elif kind == NAME:
            out.append((OPEN, full, pad, None))
            _ops(store, info, full + ".", True, 8, out)
            out.append((CLOSE, full, 0, None))
            aligned = align_after(desc, store)
        elif kind == SEQUENCE:
            (ekind, einfo), bound = info
            if bound or ekind != BASE or einfo[0] not in _DTYPE or einfo[1]:
                raise _Unsupported
            size = SIZEMAP[einfo[0]]
            # the sequence's own pad (to 4, for its count) is ``pad``; its elements pad to their size when non-empty
            out.append((ARRAY, full, pad, (np.dtype(_DTYPE[einfo[0]]), size, size if size > 4 else 0)))
            aligned = min(4, size)
        else:  # fixed-size arrays: not in the block types
            raise _Unsupported
    return aligned


class BlockCodec:
    """Encode a message dict to CDR bytes / decode CDR bytes to flat leaves, for one type (see the module doc)."""

    def __init__(self, store: Typestore, msgtype: str) -> None:
        self.msgtype = msgtype
        ops: list = []
        _ops(store, msgtype, "", True, 8, ops)
        self.ops = tuple(ops)
        #: dotted names of the leaves :meth:`decode_flat` returns, in its order
        self.leaves = tuple(name for kind, name, _, _ in ops if kind in (SCALAR, STRING, ARRAY))
        self.array_leaves = frozenset(name for kind, name, _, _ in ops if kind == ARRAY)
        self._compile()

    # ------------------------------------------------------------------ encode / decode
    def encode(self, msg: Mapping[str, Any]) -> bytes:
        """CDR bytes (with the little-endian encapsulation header) of the message dict ``msg``.

        Raises:
            KeyError: a field is missing. ValueError: an array is not 1-D. (struct.error: a scalar out of range.)
        """
        return b"".join(self._parts(msg, False))

    def decode_flat(self, data: bytes | memoryview) -> list[Any]:
        """The leaves of CDR bytes ``data`` in the order of :attr:`leaves` (arrays: read-only views on ``data``).

        Raises:
            BlockCodecError: not little-endian CDR, or the bytes end inside a field / hold an impossible length.
        """
        view = memoryview(data)
        if len(view) < 4 or view[0] != 0 or view[1] != 1:
            raise BlockCodecError(f"{self.msgtype}: not little-endian CDR")
        try:
            return self._decode(view[4:])
        except (struct.error, UnicodeDecodeError) as exc:
            raise BlockCodecError(f"{self.msgtype}: {type(exc).__name__}: {exc}") from None

    def _compile(self) -> None:
        """Python source of the two functions, straight-line from :attr:`ops` (no per-field dispatch at run time)."""
        env: dict[str, Any] = {"np": np, "U32": _U32.pack, "u32": _U32.unpack_from, "ZEROS": _ZEROS, "CDR_LE": CDR_LE,
                               "Error": BlockCodecError, "msgtype": self.msgtype}
        enc = ["def parts(m0, tag):", "    parts = [CDR_LE]", "    ap = parts.append", "    pos = 0"]
        dec = ["def decode(raw):", "    end = len(raw)", "    pos = 0", "    out = []", "    ap = out.append"]
        depth = 0
        for i, (kind, name, pad, detail) in enumerate(self.ops):
            key = name.rpartition(".")[2]
            src = f"m{depth}[{key!r}]"
            if pad:
                enc += [f"    if pos % {pad}:", f"        ap(ZEROS[{pad} - pos % {pad}])",
                        f"        pos += {pad} - pos % {pad}"]
                dec += [f"    if pos % {pad}:", f"        pos += {pad} - pos % {pad}"]
            if kind == OPEN:
                enc.append(f"    m{depth + 1} = {src}")
                depth += 1
            elif kind == CLOSE:
                depth -= 1
            elif kind == SCALAR:
                env[f"S{i}"] = detail
                enc += [f"    b = S{i}.pack({src})", f"    ap((S{i}, {name!r}, b) if tag else b)",
                        f"    pos += {detail.size}"]
                dec += [f"    ap(S{i}.unpack_from(raw, pos)[0])", f"    pos += {detail.size}"]
            elif kind == STRING:
                enc += [f"    b = str({src}).encode()", "    ap(U32(len(b) + 1))", "    ap(b)", "    ap(ZEROS[1])",
                        "    pos += 5 + len(b)"]
                dec += ["    if pos + 4 > end:", f"        raise Error(msgtype + ': {name}: bytes end at ' + str(end))",
                        "    n = u32(raw, pos)[0]", "    stop = pos + 4 + n",
                        "    if n < 1 or stop > end or raw[stop - 1] != 0:",
                        f"        raise Error(msgtype + ': {name}: invalid string length ' + str(n))",
                        "    ap(bytes(raw[pos + 4:stop - 1]).decode())", "    pos = stop"]
            else:
                dtype, size, epad = detail
                env[f"D{i}"] = dtype
                enc += [f"    a = np.asarray({src}, dtype=D{i})", "    if a.ndim != 1:",
                        f"        raise ValueError(msgtype + '.{name}: a 1-D array is needed, not ' + str(a.shape))",
                        "    n = a.shape[0]", "    ap(U32(n))", "    pos += 4", "    if n:"]
                dec += ["    if pos + 4 > end:", f"        raise Error(msgtype + ': {name}: bytes end at ' + str(end))",
                        "    n = u32(raw, pos)[0]", "    pos += 4", "    if n:"]
                if epad:
                    enc += [f"        if pos % {epad}:", f"            ap(ZEROS[{epad} - pos % {epad}])",
                            f"            pos += {epad} - pos % {epad}"]
                    dec += [f"        if pos % {epad}:", f"            pos += {epad} - pos % {epad}"]
                enc += ["        a = a if a.flags.c_contiguous else np.ascontiguousarray(a)",
                        f"        ap((D{i}, {name!r}, a) if tag else a)", f"        pos += n * {size}"]
                dec += [f"        stop = pos + n * {size}", "        if stop > end:",
                        f"            raise Error(msgtype + ': {name}: ' + str(n) + ' elements do not fit in '"
                        " + str(end) + ' bytes')",
                        f"        ap(np.frombuffer(raw, D{i}, n, pos))", "        pos = stop", "    else:",
                        f"        ap(np.zeros(0, D{i}))"]
        enc.append("    return parts")
        dec.append("    return out")
        exec(compile("\n".join(enc + dec) + "\n", f"<blockcodec {self.msgtype}>", "exec"), env)
        self._parts = env["parts"]
        self._decode = env["decode"]

    # ------------------------------------------------------------------ block series
    def plan(self, msg: Mapping[str, Any]) -> SeriesPlan:
        """The byte layout of ``msg``'s encoding, for :meth:`fill_series` of messages shaped like it.

        Messages of one series have the layout of ``msg`` when their strings and array lengths are ``msg``'s;
        then only the values of arrays and scalars differ.
        """
        glue: list[tuple[int, bytes]] = []
        arrays: list[tuple[int, str, np.dtype, int]] = []
        scalars: dict[str, tuple[int, str]] = {}
        pos = 0
        pending = b""
        for part in self._parts(msg, True):
            if isinstance(part, tuple):
                kind, name, value = part
                if isinstance(kind, np.dtype):
                    if pending:
                        glue.append((pos - len(pending), pending))
                        pending = b""
                    arrays.append((pos, name, kind, value.size))
                    pos += value.nbytes
                    continue
                scalars[name] = (pos, "<" + kind.format.lstrip("<"))
                part = value
            pending += part
            pos += len(part)
        if pending:
            glue.append((pos - len(pending), pending))
        runs: list[tuple[int, int, int, bytes]] = []
        for at, data in glue:
            if runs:
                first, step, count, same = runs[-1]
                if same == data and (count == 1 or at - first == step * count):
                    runs[-1] = (first, at - first if count == 1 else step, count + 1, same)
                    continue
            runs.append((at, 0, 1, data))
        return SeriesPlan(pos, tuple(runs), tuple(arrays), scalars)

    def fill_series(self, buf: np.ndarray, offsets: Sequence[int], plan: SeriesPlan, columns: Mapping[str, np.ndarray],
                    first: int, varying: Mapping[str, np.ndarray]) -> None:
        """Encode ``len(offsets)`` messages of ``plan``'s layout into ``buf`` at ``offsets``, one numpy copy per field.

        Message k holds samples ``first + k * n .. first + (k + 1) * n - 1`` of each array of ``columns`` (dotted
        leaf name -> the whole per-sample array; n: the plan's length of that array) and ``varying[name][k]`` for
        the scalar leaves that change per message (e.g. ``header.stamp.sec``, ``first_index``); every other byte
        is ``plan``'s. The bytes are :meth:`encode`'s of each message (tests/test_bag_blockcodec.py).
        """
        count = len(offsets)
        if not count:
            return
        offs = np.asarray(offsets, dtype=np.int64)
        steps = np.diff(offs)
        if count > 1 and not (steps[0] >= plan.size and np.all(steps == steps[0])):
            for k, off in enumerate(offsets):  # not evenly spaced: one message at a time
                self.fill_series(buf, [off], plan, columns, first + k * _max_len(plan),
                                 {name: v[k : k + 1] for name, v in varying.items()})
            return
        stride = int(steps[0]) if count > 1 else plan.size
        rows = np.lib.stride_tricks.as_strided(buf[int(offs[0]) :], shape=(count, plan.size), strides=(stride, 1),
                                               writeable=True)
        for at, step, repeats, data in plan.glue:
            if repeats == 1:
                rows[:, at : at + len(data)] = np.frombuffer(data, np.uint8)
            else:  # one strided write for the run
                np.lib.stride_tricks.as_strided(rows[:, at:], shape=(count, repeats, len(data)),
                                                strides=(stride, step, 1), writeable=True)[...] = np.frombuffer(
                                                    data, np.uint8)
        for at, name, dtype, n in plan.arrays:
            col = columns[name]
            if col.dtype != dtype or not col.flags.c_contiguous:
                col = np.ascontiguousarray(col, dtype=dtype)
            src = col[first : first + count * n]
            if src.size != count * n:
                raise ValueError(f"{self.msgtype}.{name}: {col.size} samples, {first + count * n} needed")
            rows[:, at : at + n * dtype.itemsize] = src.view(np.uint8).reshape(count, n * dtype.itemsize)
        for name, values in varying.items():
            at, fmt = plan.scalars[name]
            v = np.asarray(values, dtype=fmt)
            rows[:, at : at + v.itemsize] = v.view(np.uint8).reshape(count, v.itemsize)

    def decode(self, data: bytes | memoryview) -> dict:
        """The message dict of ``data`` (nested dicts; arrays are read-only views)."""
        msg: dict[str, Any] = {}
        for name, value in zip(self.leaves, self.decode_flat(data), strict=True):
            d = msg
            *path, last = name.split(".")
            for p in path:
                d = d.setdefault(p, {})
            d[last] = value
        return msg


def codec_for(store: Typestore, msgtype: str) -> BlockCodec | None:
    """The numpy codec of ``msgtype`` in ``store``, or None if a field is of a kind it does not support."""
    try:
        return BlockCodec(store, msgtype)
    except _Unsupported:
        return None
