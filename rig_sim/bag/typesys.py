"""Message types of rig_sim bags: our .msg files plus the few standard types they use.

One place for every layout: the ``rig_interfaces/msg/*.msg`` files (found with
:func:`rig_sim.paths.interfaces_dir`). They are parsed with rosbags' ``get_types_from_msg`` and
registered in a rosbags typestore (``Stores.ROS2_JAZZY``) that already holds ``std_msgs/msg/Header``,
``builtin_interfaces/msg/Time`` and ``rosgraph_msgs/msg/Clock``.

:func:`schema_text` builds the ``ros2msg`` schema text the way rosbag2's MCAP storage plugin does
(``rosbag2_storage_mcap/src/message_definition_cache.cpp``): the raw text of the root ``.msg`` file,
then for every dependency, depth first, each dependency once, dependencies of one file in sorted
order: ``"\\n" + "=" * 80 + "\\nMSG: <name as written>\\n" + <raw text of that .msg file>``.
For the standard types the raw ``.msg`` file is taken from the ROS install when one is found
(``$AMENT_PREFIX_PATH``, ``sys.prefix``); otherwise the text rosbags generates from its typestore is
used (same fields, no comments), which decodes identically.
"""

from __future__ import annotations

import os
import re
import sys
from functools import cache, lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from rig_sim.paths import interfaces_dir

PACKAGE = "rig_interfaces"
SEPARATOR = "=" * 80

#: Block message types: ``header``, ``first_index``, ``sample_period``, ``count`` + per-sample arrays.
BLOCK_TYPES: tuple[str, ...] = tuple(f"{PACKAGE}/msg/{n}" for n in ("ActuatorState", "SensorFrame", "SuspensionState"))
#: Standard types our bags use.
STD_TYPES: tuple[str, ...] = ("std_msgs/msg/Header", "builtin_interfaces/msg/Time", "rosgraph_msgs/msg/Clock")

_PRIMITIVES = frozenset(
    [
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    ]
)
# Same pattern as rosbag2_storage_mcap's MSG_FIELD_TYPE_REGEX: the type at the start of a line.
_FIELD_TYPE_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")


def full_name(name: str, package_context: str = PACKAGE) -> str:
    """Return ``pkg/msg/Type`` for ``Type``, ``pkg/Type`` or ``pkg/msg/Type``."""
    parts = name.split("/")
    if len(parts) == 1:
        return f"{package_context}/msg/{parts[0]}"
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name


def _msg_files() -> dict[str, Path]:
    folder = interfaces_dir() / "msg"
    return {f"{PACKAGE}/msg/{p.stem}": p for p in sorted(folder.glob("*.msg"))}


#: Message types of our package (every ``rig_interfaces/msg/*.msg``), by full name.
OUR_TYPES: tuple[str, ...] = tuple(_msg_files())


def _share_dirs() -> list[Path]:
    dirs = [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    dirs.append(Path(sys.prefix) / "share")
    return dirs


@cache
def raw_msg_text(msgtype: str) -> str | None:
    """Return the raw text of the ``.msg`` file of ``msgtype`` (ours, or a ROS install's), or None."""
    ours = _msg_files()
    if msgtype in ours:
        return ours[msgtype].read_text(encoding="utf-8")
    pkg, _, name = msgtype.split("/")
    for share in _share_dirs():
        candidate = share / pkg / "msg" / f"{name}.msg"
        if candidate.is_file():
            return candidate.read_text(encoding="utf-8")
    return None


@lru_cache(maxsize=1)
def typestore() -> Typestore:
    """Return the process-wide rosbags typestore (ROS 2 Jazzy) with our types registered."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for msgtype, path in _msg_files().items():
        types.update(get_types_from_msg(path.read_text(encoding="utf-8"), msgtype))
    store.register(types)
    missing = [t for t in (*BLOCK_TYPES, *STD_TYPES) if t not in store.fielddefs]
    if missing:
        raise RuntimeError(f"message types missing from {interfaces_dir() / 'msg'}: {missing}")
    return store


def _generated_text(msgtype: str) -> str:
    """The definition (no dependencies) of ``msgtype`` as rosbags generates it."""
    text, _ = typestore().generate_msgdef(msgtype, ros_version=2)
    return text.split(SEPARATOR, 1)[0]


def _dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for match in _FIELD_TYPE_RE.finditer(text):
        typ = match.group(1)
        if typ in _PRIMITIVES:
            continue
        deps.add(typ if "/" in typ else f"{package}/{typ}")
    return sorted(deps)


@cache
def schema_text(msgtype: str) -> str:
    """Return the full ``ros2msg`` schema text of ``msgtype`` as rosbag2 writes it (see module doc).

    Raises:
        KeyError: ``msgtype`` is not a known type.
    """
    msgtype = full_name(msgtype)
    if msgtype not in typestore().fielddefs:
        raise KeyError(f"unknown message type {msgtype!r}")
    seen: set[str] = set()

    def text_of(name: str) -> str:
        raw = raw_msg_text(name)
        return raw if raw is not None else _generated_text(name)

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise RuntimeError(f"recursion too deep resolving the definition of {msgtype}")
        text = text_of(name)
        out = text
        for dep in _dependencies(text, name.split("/")[0]):
            if dep not in seen:
                seen.add(dep)
                out += f"\n{SEPARATOR}\nMSG: {dep}\n" + append(full_name(dep), depth - 1)
        return out

    return append(msgtype, 50)


@cache
def type_hash(msgtype: str) -> str:
    """Return the RIHS01 type description hash of ``msgtype`` (what rosbag2 stores as ``topic_type_hash``)."""
    return typestore().hash_rihs01(full_name(msgtype))


def is_block_type(fielddefs: dict, msgtype: str) -> bool:
    """True if ``msgtype`` is a block message: ``header``, ``sample_period`` (float64), ``count`` (uint32)."""
    if msgtype not in fielddefs:
        return False
    fields = dict(fielddefs[msgtype][1])
    try:
        return (
            fields["header"][1] == "std_msgs/msg/Header"
            and fields["sample_period"][1][0] == "float64"
            and fields["count"][1][0] == "uint32"
        )
    except (KeyError, IndexError, TypeError):
        return False
