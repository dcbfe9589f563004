"""Fast CDR (XCDR1, little endian) encoding and decoding of ROS 2 messages as dicts of numpy arrays.

The code of every type is generated once from the parsed message definition (the typestore's
``fielddefs``, i.e. the ``.msg`` files): there is no hand-written layout anywhere.

Wire format (what rmw_fastrtps and rosbags' ``serialize_cdr`` produce): a 4-byte encapsulation header
``00 01 00 00`` (CDR little endian), then the fields in order; every primitive is aligned to its size
relative to the end of that header; a string is a uint32 length (bytes + 1, 4-aligned), the UTF-8 bytes
and a NUL; a sequence is a uint32 length then the elements, element alignment applied only when the
sequence is not empty; a fixed array is its elements; a nested message is its fields, in place.

Values of a message dict: nested dicts for nested messages, ``int``/``float``/``bool`` for scalars,
``str`` for strings, numpy arrays (anything ``np.asarray`` takes) for primitive arrays and sequences,
lists of dicts / str for sequences or arrays of messages / strings. Decoded primitive arrays are
read-only views on the input buffer (copy them to keep them beyond the buffer's life or to modify).
"""

from __future__ import annotations

import struct
import sys
from collections.abc import Callable
from typing import Any

import numpy as np
from rosbags.typesys.store import Typestore

from rig_sim.bag import typesys

if sys.byteorder != "little":  # pragma: no cover - every supported machine is little endian
    raise ImportError("rig_sim.bag.cdr supports little-endian hosts only")

ENCAPSULATION_LE = b"\x00\x01\x00\x00"

# Nodetype values of rosbags' fielddefs
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4

# ros2 primitive -> (struct char, size, numpy dtype)
_PRIM: dict[str, tuple[str, int, str]] = {
    "bool": ("?", 1, "?"),
    "byte": ("b", 1, "u1"),  # rosbags: int scalar (int8), uint8 arrays
    "char": ("B", 1, "u1"),
    "int8": ("b", 1, "i1"),
    "uint8": ("B", 1, "u1"),
    "int16": ("h", 2, "<i2"),
    "uint16": ("H", 2, "<u2"),
    "int32": ("i", 4, "<i4"),
    "uint32": ("I", 4, "<u4"),
    "int64": ("q", 8, "<i8"),
    "uint64": ("Q", 8, "<u8"),
    "float32": ("f", 4, "<f4"),
    "float64": ("d", 8, "<f8"),
}


class CdrError(ValueError):
    """A message cannot be encoded or decoded (wrong content, truncated or foreign encoding)."""


def _ident(msgtype: str) -> str:
    return msgtype.replace("/", "__")


class _Gen:
    """Generates the Python source of the encoder and decoder of one type (and its dependencies)."""

    def __init__(self, fielddefs: dict) -> None:
        self.fielddefs = fielddefs
        self.done: set[str] = set()
        self.lines: list[str] = []
        self.consts: dict[str, Any] = {}
        self.counter = 0

    def const(self, value: Any) -> str:
        self.counter += 1
        name = f"_k{self.counter}"
        self.consts[name] = value
        return name

    def generate(self, msgtype: str) -> None:
        if msgtype in self.done:
            return
        self.done.add(msgtype)
        if msgtype not in self.fielddefs:
            raise CdrError(f"unknown message type {msgtype!r}")
        fields = self.fielddefs[msgtype][1]
        for _, desc in fields:
            for sub in self._subtypes(desc):
                self.generate(sub)
        self._encoder(msgtype, fields)
        self._decoder(msgtype, fields)

    @staticmethod
    def _subtypes(desc: tuple) -> list[str]:
        if desc[0] == _NAME:
            return [desc[1]]
        if desc[0] in (_ARRAY, _SEQUENCE) and desc[1][0][0] == _NAME:
            return [desc[1][0][1]]
        return []

    @staticmethod
    def _prim(name: str, msgtype: str) -> tuple[str, int, str]:
        if name not in _PRIM:
            raise CdrError(f"{msgtype}: primitive type {name!r} is not supported by the fast CDR codec")
        return _PRIM[name]

    def _primitive_run(self, fields: list, i: int, al: int, msgtype: str) -> tuple:
        """The run of consecutive non-string primitives starting at field ``i`` that one struct format covers
        (the encoder packs it, the decoder unpacks it): (size of the first, alignment at its start, struct
        format, field names, byte length, index after the run). ``al``: alignment known before field ``i``."""
        ch, size, _ = self._prim(fields[i][1][1][0], msgtype)
        start_al = max(al, size)
        fmt, names, off = "<" + ch, [fields[i][0]], size
        j = i + 1
        while j < len(fields) and fields[j][1][0] == _BASE and fields[j][1][1][0] != "string":
            ch2, size2, _ = self._prim(fields[j][1][1][0], msgtype)
            if size2 > start_al:
                break
            pad = -off % size2
            fmt += "x" * pad + ch2
            off += pad + size2
            names.append(fields[j][0])
            j += 1
        return size, start_al, fmt, names, off, j

    # ------------------------------------------------------------------ encoder
    def _encoder(self, msgtype: str, fields: list) -> None:
        L = self.lines
        L.append(f"def enc_{_ident(msgtype)}(m, out, pos):")
        al = 1  # alignment of pos known at generation time
        i = 0
        while i < len(fields):
            name, desc = fields[i]
            kind = desc[0]
            if kind == _BASE and desc[1][0] != "string":
                # a run of primitives packed with one struct call
                size, start_al, fmt, names, off, j = self._primitive_run(fields, i, al, msgtype)
                if al < size:
                    _align(L, size, 1)
                packer = self.const(struct.Struct(fmt).pack)
                args = ", ".join(f"m[{n!r}]" for n in names)
                L.append(f"    out.append({packer}({args}))")
                L.append(f"    pos += {off}")
                al = _known_alignment(start_al, off)
                i = j
                continue
            if kind == _BASE:  # string
                L.append(f"    b = m[{name!r}].encode()")
                if al < 4:
                    _align(L, 4, 1)
                L.append("    out.append(_u32(len(b) + 1))")
                L.append("    out.append(b)")
                L.append("    out.append(b'\\x00')")
                L.append("    pos += len(b) + 5")
                al = 1
            elif kind == _NAME:
                L.append(f"    pos = enc_{_ident(desc[1])}(m[{name!r}], out, pos)")
                al = 1
            elif kind == _SEQUENCE or kind == _ARRAY:
                sub, length = desc[1]
                prim = sub[0] == _BASE and sub[1][0] != "string"
                if prim:
                    _, size, dtype = self._prim(sub[1][0], msgtype)
                    L.append(f"    a = _np.ascontiguousarray(m[{name!r}], dtype={dtype!r})")
                    L.append("    if a.ndim != 1:")
                    msg = f"{msgtype}.{name}: expected a 1-D array, got shape %s"
                    L.append(f"        raise CdrError('{msg}' % (a.shape,))")
                    L.append("    n = a.shape[0]")
                else:
                    L.append(f"    v = m[{name!r}]")
                    L.append("    n = len(v)")
                if kind == _SEQUENCE:
                    if al < 4:
                        _align(L, 4, 1)
                    L.append("    out.append(_u32(n))")
                    L.append("    pos += 4")
                    al = 4
                else:
                    L.append(f"    if n != {length}:")
                    L.append(f"        raise CdrError('{msgtype}.{name}: expected {length} elements, got %d' % n)")
                if prim:
                    if al < size:
                        if kind == _SEQUENCE:
                            L.append("    if n:")
                            _align(L, size, 2)
                        else:
                            _align(L, size, 1)
                    L.append("    out.append(a.data)")
                    L.append(f"    pos += n * {size}" if size > 1 else "    pos += n")
                    al = min(4, size) if kind == _SEQUENCE else size
                elif sub[0] == _BASE:  # strings
                    L.append("    for s in v:")
                    L.append("        b = s.encode()")
                    _align(L, 4, 2)
                    L.append("        out.append(_u32(len(b) + 1))")
                    L.append("        out.append(b)")
                    L.append("        out.append(b'\\x00')")
                    L.append("        pos += len(b) + 5")
                    al = 1
                else:
                    L.append("    for s in v:")
                    L.append(f"        pos = enc_{_ident(sub[1])}(s, out, pos)")
                    al = 1
            else:  # pragma: no cover
                raise CdrError(f"{msgtype}.{name}: unsupported field kind {kind}")
            i += 1
        L.append("    return pos")
        L.append("")

    # ------------------------------------------------------------------ decoder
    def _decoder(self, msgtype: str, fields: list) -> None:
        L = self.lines
        L.append(f"def dec_{_ident(msgtype)}(d, pos):")
        L.append("    r = {}")
        al = 1
        i = 0
        while i < len(fields):
            name, desc = fields[i]
            kind = desc[0]
            if kind == _BASE and desc[1][0] != "string":
                size, start_al, fmt, names, off, j = self._primitive_run(fields, i, al, msgtype)
                if al < size:
                    L.append(f"    pos += -pos & {size - 1}")
                unpacker = self.const(struct.Struct(fmt).unpack_from)
                targets = ", ".join(f"r[{n!r}]" for n in names)
                L.append(f"    ({targets},) = {unpacker}(d, pos)")
                L.append(f"    pos += {off}")
                al = _known_alignment(start_al, off)
                i = j
                continue
            if kind == _BASE:
                if al < 4:
                    L.append("    pos += -pos & 3")
                L.append("    n = _u32u(d, pos)[0]")
                L.append(f"    r[{name!r}] = _str(d, pos, n)")
                L.append("    pos += 4 + n")
                al = 1
            elif kind == _NAME:
                L.append(f"    r[{name!r}], pos = dec_{_ident(desc[1])}(d, pos)")
                al = 1
            else:
                sub, length = desc[1]
                if kind == _SEQUENCE:
                    if al < 4:
                        L.append("    pos += -pos & 3")
                    L.append("    n = _u32u(d, pos)[0]")
                    L.append("    pos += 4")
                    al = 4
                else:
                    L.append(f"    n = {length}")
                if sub[0] == _BASE and sub[1][0] != "string":
                    _, size, dtype = self._prim(sub[1][0], msgtype)
                    dt = self.const(np.dtype(dtype))
                    if al < size:
                        if kind == _SEQUENCE:
                            L.append(f"    if n:\n        pos += -pos & {size - 1}")
                        else:
                            L.append(f"    pos += -pos & {size - 1}")
                    L.append(f"    r[{name!r}] = _frombuffer(d, {dt}, n, pos)")
                    L.append(f"    pos += n * {size}" if size > 1 else "    pos += n")
                    al = min(4, size) if kind == _SEQUENCE else size
                elif sub[0] == _BASE:
                    L.append("    lst = []")
                    L.append("    for _ in range(n):")
                    L.append("        pos += -pos & 3")
                    L.append("        k = _u32u(d, pos)[0]")
                    L.append("        lst.append(_str(d, pos, k))")
                    L.append("        pos += 4 + k")
                    L.append(f"    r[{name!r}] = lst")
                    al = 1
                else:
                    L.append("    lst = []")
                    L.append("    for _ in range(n):")
                    L.append(f"        s, pos = dec_{_ident(sub[1])}(d, pos)")
                    L.append("        lst.append(s)")
                    L.append(f"    r[{name!r}] = lst")
                    al = 1
            i += 1
        L.append("    return r, pos")
        L.append("")


def _known_alignment(start_al: int, off: int) -> int:
    """Alignment known after writing ``off`` bytes from a position aligned to ``start_al``."""
    al = start_al
    while off % al:
        al //= 2
    return al


def _align(lines: list[str], size: int, indent: int) -> None:
    """Emit encoder code padding ``out``/``pos`` to a multiple of ``size``."""
    if size <= 1:
        return
    sp = "    " * indent
    lines.append(f"{sp}p = -pos & {size - 1}")
    lines.append(f"{sp}if p:")
    lines.append(f"{sp}    out.append(_pad[p])")
    lines.append(f"{sp}    pos += p")


def _str(d: memoryview, pos: int, n: int) -> str:
    if n == 0 or d[pos + 3 + n] != 0:
        raise CdrError(f"string at offset {pos} is not NUL terminated")
    return bytes(d[pos + 4 : pos + 3 + n]).decode()


def _frombuffer(d: memoryview, dtype: np.dtype, n: int, pos: int) -> np.ndarray:
    return np.frombuffer(d, dtype=dtype, count=n, offset=pos)


class CdrCodec:
    """Encoder/decoder of the message types of one typestore (fields as rosbags parsed them).

    Args:
        store: a rosbags typestore; default: :func:`rig_sim.bag.typesys.typestore` (our types + Jazzy).
    """

    def __init__(self, store: Typestore | None = None) -> None:
        self.store = store if store is not None else typesys.typestore()
        self._enc: dict[str, Callable] = {}
        self._dec: dict[str, Callable] = {}

    def _build(self, msgtype: str) -> None:
        gen = _Gen(self.store.fielddefs)
        gen.generate(msgtype)
        namespace: dict[str, Any] = {
            "_np": np,
            "CdrError": CdrError,
            "_u32": struct.Struct("<I").pack,
            "_u32u": struct.Struct("<I").unpack_from,
            "_pad": [b"\x00" * k for k in range(8)],
            "_str": _str,
            "_frombuffer": _frombuffer,
            **gen.consts,
        }
        source = "\n".join(gen.lines)
        exec(compile(source, f"<cdr {msgtype}>", "exec"), namespace)
        for t in gen.done:
            self._enc.setdefault(t, namespace[f"enc_{_ident(t)}"])
            self._dec.setdefault(t, namespace[f"dec_{_ident(t)}"])

    def encoder(self, msgtype: str) -> Callable[[dict], bytes]:
        """Return a function ``msg dict -> CDR bytes`` (with the encapsulation header) for ``msgtype``."""
        msgtype = typesys.full_name(msgtype)
        if msgtype not in self._enc:
            self._build(msgtype)
        enc = self._enc[msgtype]

        def encode(msg: dict) -> bytes:
            out: list = [ENCAPSULATION_LE]
            try:
                enc(msg, out, 0)
            except CdrError:
                raise
            except (KeyError, TypeError, ValueError, AttributeError, struct.error) as exc:
                raise CdrError(f"cannot encode {msgtype}: {type(exc).__name__}: {exc}") from exc
            return b"".join(out)

        return encode

    def decoder(self, msgtype: str) -> Callable[[bytes | memoryview], dict]:
        """Return a function ``CDR bytes -> msg dict`` for ``msgtype``."""
        msgtype = typesys.full_name(msgtype)
        if msgtype not in self._dec:
            self._build(msgtype)
        dec = self._dec[msgtype]

        def decode(data: bytes | memoryview) -> dict:
            view = memoryview(data)
            if len(view) < 4 or view[1] != 1 or view[0] != 0:
                head = bytes(view[:4]).hex(" ")
                raise CdrError(f"{msgtype}: not little-endian XCDR1 (encapsulation header {head!r})")
            try:
                msg, _ = dec(view[4:], 0)
            except CdrError as exc:
                raise CdrError(f"{msgtype}: {exc}") from exc
            except (struct.error, ValueError, IndexError, UnicodeDecodeError) as exc:
                raise CdrError(f"cannot decode {msgtype} ({len(view)} bytes): {exc}") from exc
            return msg

        return decode

    def encode(self, msgtype: str, msg: dict) -> bytes:
        """Encode ``msg`` (dict) of ``msgtype`` to CDR bytes with the encapsulation header."""
        return self.encoder(msgtype)(msg)

    def decode(self, msgtype: str, data: bytes | memoryview) -> dict:
        """Decode CDR bytes (with the encapsulation header) of ``msgtype`` to a dict."""
        return self.decoder(msgtype)(data)


_default: CdrCodec | None = None


def default_codec() -> CdrCodec:
    """Return the process-wide codec of our types (:func:`rig_sim.bag.typesys.typestore`)."""
    global _default
    if _default is None:
        _default = CdrCodec()
    return _default


def encode(msgtype: str, msg: dict) -> bytes:
    """Encode ``msg`` of ``msgtype`` (ours or a Jazzy standard type) to CDR bytes."""
    return default_codec().encode(msgtype, msg)


def decode(msgtype: str, data: bytes | memoryview) -> dict:
    """Decode CDR bytes of ``msgtype`` (ours or a Jazzy standard type) to a dict."""
    return default_codec().decode(msgtype, data)


def header(stamp_ns: int, frame_id: str = "") -> dict:
    """Return a ``std_msgs/Header`` dict for a stamp in [ns] since the epoch (or sim start)."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id}


def stamp_ns(hdr: dict) -> int:
    """Return the stamp of a decoded ``std_msgs/Header`` dict in [ns]."""
    return hdr["stamp"]["sec"] * 1_000_000_000 + hdr["stamp"]["nanosec"]


def zero_message(msgtype: str, store: Typestore | None = None) -> dict:
    """Return a message dict of ``msgtype`` with every field at its zero value (0, "", empty arrays).

    Fixed-size arrays get their length of zeros. Handy to fill only some fields of a message.
    """
    store = store if store is not None else typesys.typestore()
    msgtype = typesys.full_name(msgtype)
    out: dict = {}
    for name, desc in store.fielddefs[msgtype][1]:
        kind = desc[0]
        if kind == _BASE:
            typ = desc[1][0]
            out[name] = "" if typ == "string" else False if typ == "bool" else 0.0 if typ.startswith("float") else 0
        elif kind == _NAME:
            out[name] = zero_message(desc[1], store)
        else:
            sub, length = desc[1]
            n = length if kind == _ARRAY else 0
            if sub[0] == _BASE and sub[1][0] != "string":
                out[name] = np.zeros(n, dtype=_PRIM[sub[1][0]][2])
            elif sub[0] == _BASE:
                out[name] = [""] * n
            else:
                out[name] = [zero_message(sub[1], store) for _ in range(n)]
    return out
