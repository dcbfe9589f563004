"""Deterministic pseudo-random content for any rosidl-generated Python message (tests only)."""

from __future__ import annotations

import importlib
import random
from typing import Any

_INT_RANGES = {
    "octet": (0, 255), "uint8": (0, 255), "int8": (-128, 127), "uint16": (0, 65535), "int16": (-32768, 32767),
    "uint32": (0, 2**32 - 1), "int32": (-(2**31), 2**31 - 1), "uint64": (0, 2**64 - 1), "int64": (-(2**63), 2**63 - 1),
}


def _message_class(type_name: str) -> type:
    pkg, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _value(type_name: str, rng: random.Random) -> Any:
    if type_name.startswith("sequence<"):
        inner = type_name[len("sequence<"):-1].split(",")[0]
        return [_value(inner, rng) for _ in range(rng.randint(0, 7))]
    if type_name in ("double", "float"):
        return rng.uniform(-1e3, 1e3) if type_name == "double" else float(rng.randint(-1000, 1000)) / 8.0
    if type_name in _INT_RANGES:
        lo, hi = _INT_RANGES[type_name]
        return rng.randint(lo, hi)
    if type_name == "boolean":
        return rng.random() < 0.5
    if type_name == "string":
        return "".join(rng.choice("abcdefghij-_ XYZ0123456789") for _ in range(rng.randint(0, 12)))
    if "/" in type_name:
        return fill(_message_class(type_name)(), rng)
    raise TypeError(f"unsupported field type {type_name}")


def fill(msg: Any, rng: random.Random) -> Any:
    """Set every field of ``msg`` (recursively) from ``rng``; return ``msg``."""
    for field, type_name in msg.get_fields_and_field_types().items():
        value = _value(type_name, rng)
        if type_name.startswith("sequence<"):
            current = getattr(msg, field)
            # numeric sequences are array.array in rosidl Python: keep the type
            if hasattr(current, "typecode"):
                value = type(current)(current.typecode, value)
        setattr(msg, field, value)
    return msg


def as_plain(msg: Any) -> Any:
    """Message -> nested dict/list of plain Python values, for field-by-field comparison."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: as_plain(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or hasattr(msg, "typecode"):
        return [as_plain(v) for v in msg]
    return msg
