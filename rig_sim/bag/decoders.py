"""Decoders of a bag's schemas: a rosbags typestore per definition (``ros2msg`` or ``ros2idl``), the numpy block
codec where the type allows it, and the per-sample leaves of a block type; shared by every bag read in this
process (parsing a definition is slow)."""

from __future__ import annotations

from operator import attrgetter
from pathlib import Path
from typing import Any

from mcap.records import Schema
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

from rig_sim.bag.errors import BagError
from rig_sim.bag.serde import Codec, SerdeError, fields_of
from rig_sim.bag.typesys import is_block_type

SEPARATOR = "=" * 80 + "\n"
#: top-level fields of a block message that are not per-sample data (its head)
BLOCK_HEAD = ("header", "first_index", "sample_period", "count")

#: (type name, encoding, definition) -> decoder without error, shared by every bag read in this process
DECODER_CACHE: dict[tuple[str, str, bytes], Decoder] = {}


class Decoder:
    """Decoding of one schema with rosbags' serde (a private typestore per schema definition)."""

    def __init__(self, schema: Schema | None, path: Path) -> None:
        self.name = schema.name if schema is not None else ""
        self.error = ""
        self.block = False
        self.codec: Codec | None = None
        if schema is None:
            self.error = "the channel has no schema"
            return
        text = bytes(schema.data).decode(errors="replace")
        if schema.encoding not in ("ros2msg", "ros2idl") or (schema.encoding == "ros2idl" and not text.strip()):
            self.error = f"schema encoding {schema.encoding!r} with {len(schema.data)} bytes: no usable definition"
            return
        try:
            store = get_typestore(Stores.EMPTY)
            if schema.encoding == "ros2msg":  # a 0-byte definition is a type without fields (std_msgs/Empty)
                types = get_types_from_msg(text, schema.name)
            else:
                types = {}
                parts = text.split(SEPARATOR)[1:] if text.startswith(SEPARATOR + "IDL: ") else [text]
                for part in parts:
                    types.update(get_types_from_idl(part.split("\n", 1)[1] if part.startswith("IDL: ") else part))
            store.register(types)
            if schema.name not in store.fielddefs:
                raise KeyError(f"{schema.name} is not defined by its schema")
        except Exception as exc:
            self.error = f"definition of {schema.name} in {path} does not parse: {type(exc).__name__}: {exc}"
            return
        self.codec = Codec(store)
        self.block = is_block_type(store.fielddefs, schema.name)
        self.fast = self.codec.block_codec(schema.name) if self.block else None
        if self.fast is not None:
            leaves = self.fast.leaves
            where = {name: i for i, name in enumerate(leaves)}
            head = ("header.stamp.sec", "header.stamp.nanosec", "first_index", "sample_period", "count")
            if all(h in where for h in head):
                self.head_index = tuple(where[h] for h in head)
                #: per-sample leaves (index in decode_flat's list, dotted name, is an array), as block_plan()
                self.flat_plan = [(where[name], name, name in self.fast.array_leaves)
                                  for name, _, _ in self.block_plan()]
            else:
                self.fast = None

    def block_plan(self) -> list[tuple[str, Any, bool]]:
        """Per-sample leaves of a block type: (dotted name, attribute getter, is an array), from its layout.

        Strings and sequences of messages inside a block are not per-sample data and are left out (as the dict
        path of :class:`rig_sim.bag.columns.StreamBuilder` does); per-block scalars (``fl.geometry_model``) are
        repeated per sample.
        """
        plan = getattr(self, "_plan", None)
        if plan is None:
            assert self.codec is not None
            store = self.codec.store

            def leaves(msgtype: str, prefix: str) -> list[tuple[str, Any, bool]]:
                out: list[tuple[str, Any, bool]] = []
                for name, kind, detail in fields_of(store, msgtype):
                    if not prefix and name in BLOCK_HEAD:
                        continue
                    if kind == "message":
                        out += leaves(detail, prefix + name + ".")
                    elif kind in ("array", "scalar"):
                        out.append((prefix + name, attrgetter(prefix + name), kind == "array"))
                return out

            plan = self._plan = leaves(self.name, "")
        return plan

    def decode_object(self, data: bytes) -> Any:
        """rosbags' message object of ``data`` (no dict: the fast path of block streams)."""
        if self.codec is None:
            raise BagError(f"cannot decode {self.name}: {self.error}")
        try:
            return self.codec.store.deserialize_cdr(data, self.name)
        except Exception as exc:
            raise SerdeError(f"{self.name}: {len(data)} bytes do not decode: {type(exc).__name__}: {exc}") from exc

    def __call__(self, data: bytes | memoryview) -> dict:
        if self.codec is None:
            raise BagError(f"cannot decode {self.name}: {self.error}")
        return self.codec.decode(self.name, data)


def decoder_for(schema: Schema | None, path: Path) -> Decoder:
    if schema is None:
        return Decoder(None, path)
    key = (schema.name, schema.encoding, bytes(schema.data))
    dec = DECODER_CACHE.get(key)
    if dec is None:
        dec = Decoder(schema, path)
        if not dec.error:  # parsing a definition is slow: reuse it for every bag with the same schema
            DECODER_CACHE[key] = dec
    return dec
