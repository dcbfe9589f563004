"""Message layouts read from ``rig_interfaces/msg/*.msg`` at import: posts, channels and per-sample fields.

The .msg files are the one definition of what a block carries; every list below is derived from their text,
so renaming a channel in ``SensorFrame.msg`` renames it everywhere (engine, DAQ model, summary, campaign).
Plain stdlib parsing of the ROS 2 interface syntax (``type name``, ``type NAME=value`` constants, ``#`` comments),
because this is the facts layer: no rosbags, no rclpy.
"""

from __future__ import annotations

import re
from functools import cache

from rig_sim.paths import interfaces_dir

#: the ROS 2 primitive types (a field of any other type is a nested message)
PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
    "int64", "uint64", "string", "wstring",
})
_FIELD = re.compile(r"^\s*([A-Za-z0-9_/]+)(<=\d+)?(\[[^\]]*\])?\s+([A-Za-z_][A-Za-z0-9_]*)\s*(=)?")


@cache
def msg_fields(msg: str) -> tuple[tuple[str, str, bool], ...]:
    """Fields of ``rig_interfaces/msg/<msg>.msg`` in file order: (type, name, is_array); constants skipped."""
    text = (interfaces_dir() / "msg" / f"{msg}.msg").read_text(encoding="utf-8")
    out = []
    for line in text.splitlines():
        m = _FIELD.match(line.split("#", 1)[0])
        if m and not m.group(5):
            out.append((m.group(1), m.group(4), m.group(3) is not None))
    return tuple(out)


def array_fields(msg: str) -> tuple[str, ...]:
    """Names of the primitive array fields of ``msg`` (the per-sample columns of a block), in file order."""
    return tuple(name for kind, name, is_array in msg_fields(msg) if is_array and kind in PRIMITIVES)


def fields_of_type(msg: str, kind: str) -> tuple[str, ...]:
    """Names of the (scalar) fields of ``msg`` whose type is ``kind`` (e.g. ActuatorState's PostBlock posts)."""
    return tuple(name for k, name, is_array in msg_fields(msg) if k == kind and not is_array)


#: the rig's four posts, field names of ActuatorState (and corners of SuspensionState): fl, fr, rl, rr
POSTS: tuple[str, ...] = fields_of_type("ActuatorState", "PostBlock")
#: the same posts as people write them (``"FL"``), in messages, logs and reports
POST_LABELS: tuple[str, ...] = tuple(p.upper() for p in POSTS)
#: a post's per-sample float columns (PostBlock.msg, without the uint8 ``flags``)
POST_ARRAYS: tuple[str, ...] = tuple(n for k, n, a in msg_fields("PostBlock") if a and k == "float64")
#: the DAQ channels of SensorFrame.msg, in message order; accelerometers (``acc_*``, [m/s^2]) then string pots
#: (``disp_*``, [m])
SENSOR_CHANNELS: tuple[str, ...] = array_fields("SensorFrame")
ACC_CHANNELS: tuple[str, ...] = tuple(c for c in SENSOR_CHANNELS if c.startswith("acc_"))
DISP_CHANNELS: tuple[str, ...] = tuple(c for c in SENSOR_CHANNELS if c.startswith("disp_"))
#: the accelerometers on the body (every ``acc_*`` but the wheel hub's ``acc_hub_*``)
BODY_ACC_CHANNELS: tuple[str, ...] = tuple(c for c in ACC_CHANNELS if not c.startswith("acc_hub_"))
#: CornerState's per-sample fields (zs .. kingpin), in message order
CORNER_STATE_FIELDS: tuple[str, ...] = array_fields("CornerState")
#: SuspensionState's body fields (heave, pitch, roll)
BODY_FIELDS: tuple[str, ...] = array_fields("SuspensionState")
#: the corners of SuspensionState (the same names as the posts)
CORNERS: tuple[str, ...] = fields_of_type("SuspensionState", "CornerState")
