"""CDR encoding/decoding of messages held as dicts, on rosbags' typestore serde.

The wire format is rosbags' ``serialize_cdr`` / ``deserialize_cdr`` (XCDR1 little endian with the 4-byte
encapsulation header, what rmw_fastrtps sends). This module only converts between the dicts the rest of
rig_sim uses and rosbags' message objects, with the *layout* of every type derived once from the parsed
definitions (the typestore's ``fielddefs``, i.e. the ``.msg`` files): :func:`layout`.

Values of a message dict: nested dicts for nested messages, ``int``/``float``/``bool`` for scalars, ``str``
for strings, numpy arrays (anything ``np.asarray`` takes) for primitive arrays and sequences, lists of
dicts / str for sequences or arrays of messages / strings. Decoded primitive arrays are read-only numpy
views on the message bytes. A type without fields (``std_msgs/msg/Empty``, or a ``.msg`` with no fields)
is ``{}``: the ``structure_needs_at_least_one_member`` byte CDR needs is added and removed here.

Block types (ActuatorState, SensorFrame, SuspensionState) are encoded by :mod:`rig_sim.bag.blockcodec`, a
numpy codec built from the same fielddefs that writes rosbags' bytes (tested) at ~2x its speed on the campaign
bag's messages (``bench/bench_bag.py``, see that module); every other type goes through rosbags.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import cache
from typing import Any

import numpy as np
from rosbags.typesys.store import Typestore

from rig_sim.bag import blockcodec, typesys

#: Nodetype values of rosbags' fielddefs
BASE, NAME, ARRAY, SEQUENCE = 1, 2, 3, 4
#: the pad member rosbags (and rosidl) give a message type without fields
EMPTY_MEMBER = "structure_needs_at_least_one_member"

#: ros2 primitive -> numpy dtype of its arrays (as rosbags' deserializer returns them)
DTYPES: dict[str, np.dtype] = {
    "bool": np.dtype("?"),
    "byte": np.dtype("u1"),
    "char": np.dtype("u1"),
    "int8": np.dtype("i1"),
    "uint8": np.dtype("u1"),
    "int16": np.dtype("<i2"),
    "uint16": np.dtype("<u2"),
    "int32": np.dtype("<i4"),
    "uint32": np.dtype("<u4"),
    "int64": np.dtype("<i8"),
    "uint64": np.dtype("<u8"),
    "float32": np.dtype("<f4"),
    "float64": np.dtype("<f8"),
}
_STRINGS = ("string", "wstring")


class SerdeError(ValueError):
    """A message cannot be encoded or decoded (missing field, wrong shape, truncated bytes); names the type."""


# ----------------------------------------------------------------------------- layouts
#: one field: (name, kind, detail) with kind one of "scalar", "string", "array" (detail: dtype), "message"
#: (detail: type), "messages" (detail: element type), "strings"
Field = tuple[str, str, Any]


def fields_of(store: Typestore, msgtype: str) -> tuple[Field, ...]:
    """The layout of ``msgtype`` in ``store``: its fields in wire order, classified (see :data:`Field`)."""
    out: list[Field] = []
    for name, (kind, info) in store.fielddefs[msgtype][1]:
        if name == EMPTY_MEMBER:
            continue
        if kind == BASE:
            out.append((name, "string" if info[0] in _STRINGS else "scalar", info[0]))
        elif kind == NAME:
            out.append((name, "message", info))
        else:
            (ekind, einfo), _ = info
            if ekind == NAME:
                out.append((name, "messages", einfo))
            elif einfo[0] in _STRINGS:
                out.append((name, "strings", einfo[0]))
            else:
                out.append((name, "array", DTYPES[einfo[0]]))
    return tuple(out)


@cache
def layout(msgtype: str) -> tuple[Field, ...]:
    """Layout of one of rig_sim's types (our .msg files + the Jazzy standard types): see :func:`fields_of`."""
    return fields_of(typesys.typestore(), typesys.full_name(msgtype))


def array_fields(msgtype: str) -> tuple[str, ...]:
    """Names of the primitive array/sequence fields of ``msgtype`` (e.g. SensorFrame's nine channels)."""
    return tuple(name for name, kind, _ in layout(msgtype) if kind == "array")


# ----------------------------------------------------------------------------- conversion
class Codec:
    """dict <-> rosbags objects <-> CDR bytes for every type of one typestore (converters built once per type)."""

    def __init__(self, store: Typestore) -> None:
        self.store = store
        self._to_obj: dict[str, Callable[[Mapping[str, Any]], Any]] = {}
        self._to_dict: dict[str, Callable[[Any], dict]] = {}
        self._block: dict[str, blockcodec.BlockCodec | None] = {}

    def block_codec(self, msgtype: str) -> blockcodec.BlockCodec | None:
        """The numpy codec of a block type (:mod:`rig_sim.bag.blockcodec`: same bytes, ~2x faster), else None."""
        try:
            return self._block[msgtype]
        except KeyError:
            fast = None
            if msgtype in self.store.fielddefs and typesys.is_block_type(self.store.fielddefs, msgtype):
                fast = blockcodec.codec_for(self.store, msgtype)
            self._block[msgtype] = fast
            return fast

    def _obj_converter(self, msgtype: str) -> Callable[[Mapping[str, Any]], Any]:
        conv = self._to_obj.get(msgtype)
        if conv is not None:
            return conv
        cls = self.store.types[msgtype]
        fields = fields_of(self.store, msgtype)
        subs = {name: self._obj_converter(detail) for name, kind, detail in fields if kind in ("message", "messages")}

        def conv(d: Mapping[str, Any]) -> Any:
            kwargs = {}
            for name, kind, detail in fields:
                v = d[name]
                if kind == "array":
                    v = np.asarray(v, dtype=detail)
                    if v.ndim != 1:
                        raise SerdeError(f"{msgtype}.{name}: a 1-D array is needed, got shape {v.shape}")
                elif kind == "message":
                    v = subs[name](v)
                elif kind == "messages":
                    v = [subs[name](x) for x in v]
                elif kind == "strings":
                    v = [str(x) for x in v]
                kwargs[name] = v
            return cls(**kwargs)

        self._to_obj[msgtype] = conv
        return conv

    def _dict_converter(self, msgtype: str) -> Callable[[Any], dict]:
        conv = self._to_dict.get(msgtype)
        if conv is not None:
            return conv
        fields = fields_of(self.store, msgtype)
        subs = {name: self._dict_converter(detail) for name, kind, detail in fields if kind in ("message", "messages")}

        def conv(obj: Any) -> dict:
            out = {}
            for name, kind, _ in fields:
                v = getattr(obj, name)
                if kind == "message":
                    v = subs[name](v)
                elif kind == "messages":
                    v = [subs[name](x) for x in v]
                out[name] = v
            return out

        self._to_dict[msgtype] = conv
        return conv

    def encode(self, msgtype: str, msg: Mapping[str, Any]) -> bytes:
        """CDR bytes (with encapsulation header) of ``msg``.

        Raises:
            SerdeError: a field is missing or has the wrong shape / type.
        """
        try:
            fast = self.block_codec(msgtype)
            if fast is not None:
                return fast.encode(msg)
            obj = self._obj_converter(msgtype)(msg)
            return bytes(self.store.serialize_cdr(obj, msgtype))
        except SerdeError:
            raise
        except KeyError as exc:
            raise SerdeError(f"{msgtype}: field {exc} missing from the message") from exc
        except Exception as exc:
            raise SerdeError(f"{msgtype}: cannot encode: {type(exc).__name__}: {exc}") from exc

    def decode(self, msgtype: str, data: bytes | memoryview) -> dict:
        """The message dict of CDR bytes ``data``.

        Raises:
            SerdeError: the bytes are not a (little-endian CDR) ``msgtype``.
        """
        if len(data) < 4 or bytes(data[:2]) != b"\x00\x01":
            raise SerdeError(f"{msgtype}: not little-endian CDR (encapsulation {bytes(data[:4])!r})")
        try:
            return self._dict_converter(msgtype)(self.store.deserialize_cdr(data, msgtype))
        except Exception as exc:
            raise SerdeError(f"{msgtype}: {len(data)} bytes do not decode: {type(exc).__name__}: {exc}") from exc

    def zero_message(self, msgtype: str) -> dict:
        """A message dict of ``msgtype`` with every field at its zero value (empty arrays and strings)."""
        out: dict[str, Any] = {}
        for name, kind, detail in fields_of(self.store, msgtype):
            if kind == "scalar":
                out[name] = False if detail == "bool" else 0.0 if detail.startswith("float") else 0
            elif kind == "string":
                out[name] = ""
            elif kind == "array":
                out[name] = np.zeros(0, dtype=detail)
            elif kind == "message":
                out[name] = self.zero_message(detail)
            else:
                out[name] = []
        return out


@cache
def default_codec() -> Codec:
    """The codec of rig_sim's typestore (our .msg types + Jazzy's standard types)."""
    return Codec(typesys.typestore())


def encode(msgtype: str, msg: Mapping[str, Any]) -> bytes:
    """CDR bytes of ``msg`` (a dict) of one of rig_sim's types (``pkg/msg/T``)."""
    return default_codec().encode(typesys.full_name(msgtype), msg)


def decode(msgtype: str, data: bytes | memoryview) -> dict:
    """The dict of CDR bytes ``data`` of one of rig_sim's types."""
    return default_codec().decode(typesys.full_name(msgtype), data)


def zero_message(msgtype: str) -> dict:
    """A dict of ``msgtype`` with every field zero / empty."""
    return default_codec().zero_message(typesys.full_name(msgtype))


def header(stamp_ns: int, frame_id: str = "") -> dict:
    """A ``std_msgs/Header`` dict for a stamp [ns]."""
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return {"stamp": {"sec": sec, "nanosec": nanosec}, "frame_id": frame_id}
