"""Message classes from type names (``pkg/msg/Type``), as rosidl generates them."""

from __future__ import annotations

import importlib


def message_class(msgtype: str) -> type:
    """``rig_interfaces/msg/SensorFrame`` (or ``rig_interfaces/SensorFrame``) -> the generated class."""
    parts = msgtype.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3:
        raise ValueError(f"message type {msgtype!r} is invalid: allowed 'pkg/msg/Type'")
    pkg, kind, name = parts
    try:
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"message type {msgtype!r} is not installed ({exc})") from exc
