"""Message <-> core conversions, the one place where core data meets rclpy message classes.

The core (and the batch bag writer) speak plain dicts keyed by .msg field names with numpy arrays
for sequences (see ``rig_sim.streams``); these helpers turn such a dict into a generated message and
back, so no message layout is written twice.
"""

from __future__ import annotations

import array
from typing import Any

import numpy as np

_TYPECODES = {"double": "d", "float": "f", "int8": "b", "uint8": "B", "int16": "h", "uint16": "H", "int32": "i",
              "uint32": "I", "int64": "q", "uint64": "Q"}
_NUMPY = {"d": np.float64, "f": np.float32, "b": np.int8, "B": np.uint8, "h": np.int16, "H": np.uint16,
          "i": np.int32, "I": np.uint32, "q": np.int64, "Q": np.uint64}


def to_ros(msg: Any, data: dict[str, Any]) -> Any:
    """Fill ``msg`` (a generated message instance) from ``data`` (field name -> value); return ``msg``.

    Numeric sequences accept numpy arrays (copied through ``array.array``, rclpy's fast path).
    Keys absent from ``data`` keep the message default.
    """
    types = msg.get_fields_and_field_types()
    for name, value in data.items():
        if name not in types:
            raise KeyError(f"{type(msg).__name__} has no field {name!r}")
        t = types[name]
        if t.startswith("sequence<"):
            inner = t[len("sequence<"):-1]
            code = _TYPECODES.get(inner)
            if code is not None:
                arr = np.ascontiguousarray(value, dtype=_NUMPY[code])
                a = array.array(code)
                a.frombytes(arr.tobytes())
                setattr(msg, name, a)
                continue
            if "/" in inner:
                raise TypeError(f"{type(msg).__name__}.{name}: sequences of messages are not converted from dicts")
            setattr(msg, name, list(value))
        elif isinstance(value, dict):
            to_ros(getattr(msg, name), value)
        elif t == "builtin_interfaces/Time" and isinstance(value, (int, np.integer)):
            stamp = getattr(msg, name)
            stamp.sec, stamp.nanosec = divmod(int(value), 1_000_000_000)
        elif t in ("double", "float"):
            setattr(msg, name, float(value))
        elif t == "boolean":
            setattr(msg, name, bool(value))
        elif t in _TYPECODES:
            setattr(msg, name, int(value))
        else:
            setattr(msg, name, value)
    return msg


def from_ros(msg: Any) -> dict[str, Any]:
    """Generated message -> dict (numeric sequences as numpy arrays, nested messages as dicts)."""
    out: dict[str, Any] = {}
    for name, t in msg.get_fields_and_field_types().items():
        value = getattr(msg, name)
        if hasattr(value, "get_fields_and_field_types"):
            out[name] = from_ros(value)
        elif isinstance(value, array.array):
            out[name] = np.frombuffer(value, dtype=_NUMPY[value.typecode]).copy()
        elif isinstance(value, np.ndarray):
            out[name] = value.copy()
        elif t.startswith("sequence<") and t[len("sequence<"):-1] in _TYPECODES:
            out[name] = np.asarray(value, dtype=_NUMPY[_TYPECODES[t[len("sequence<"):-1]]])
        else:
            out[name] = value
    return out


def stamp_ns(stamp: Any) -> int:
    """builtin_interfaces/Time -> integer nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
