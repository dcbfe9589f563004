"""rosbag2's ``metadata.yaml``: its map (version 9), its text, and its atomic replacement.

The writer (:mod:`rig_sim.bag.writer`) fills the text from a template per bag shape (numbers and the file name are
the only slots) and replaces the file atomically at open, with every chunk and at close; :mod:`rig_sim.bag.reindex`
builds it from what an MCAP file holds.
"""

from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

ROS_DISTRO = "jazzy"
METADATA_VERSION = 9
#: libyaml's emitter when available (same text as yaml.SafeDumper, faster)
_BASE_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


class _DUMPER(_BASE_DUMPER):
    """Never writes YAML anchors/aliases (rosbag2 does not; an entry dumped alone and joined must stay valid)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def write_atomic(path: Path, data: bytes, fsync: bool = False) -> None:
    """Replace ``path`` by ``data`` atomically: a temporary file beside it, written whole (and fsynced with
    ``fsync``), renamed over it. On an OSError (disk full) the temporary file is removed and ``path`` is as it was.
    """
    tmp = path.with_name(path.name + ".tmp")
    try:
        write_file(tmp, data, fsync)
        os.replace(tmp, path)
    except OSError:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_file(path: Path, data: bytes, fsync: bool = False) -> None:
    """Write ``data`` as the whole of ``path`` (created or truncated; fsynced with ``fsync``)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    try:
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view):]
        if fsync:
            os.fsync(fd)
    finally:
        os.close(fd)


def metadata_map(topics: Sequence[tuple[str, str, list[dict], str, int]],
                 files: Sequence[tuple[str, int, int, int]], custom_data: Mapping[str, str] | None = None,
                 ros_distro: str = ROS_DISTRO) -> dict:
    """The rosbag2 ``BagMetadata`` map (version 9, the layout rosbag2 writes).

    Args:
        topics: (name, type, offered QoS profiles, RIHS01 type hash, message count) per topic.
        files: (file name, start [ns since the epoch], duration [ns], message count) per MCAP file.
        custom_data: the ``custom_data`` map (str -> str).
        ros_distro: ``ros_distro``.
    """
    counted = [f for f in files if f[3]]
    start = min(f[1] for f in counted) if counted else 0
    end = max(f[1] + f[2] for f in counted) if counted else 0
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f[3] for f in files),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": name,
                    "type": msgtype,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": profiles,
                    "type_description_hash": type_hash,
                },
                "message_count": count,
            }
            for name, msgtype, profiles, type_hash, count in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f[0] for f in files],
        "files": [
            {
                "path": name,
                "starting_time": {"nanoseconds_since_epoch": t0},
                "duration": {"nanoseconds": dt},
                "message_count": n,
            }
            for name, t0, dt, n in files
        ],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ros_distro,
    }


def metadata_yaml_text(meta: Mapping[str, Any]) -> str:
    """The text of ``metadata.yaml`` for a :func:`metadata_map` map."""
    return nested(dump(dict(meta)))


#: metadata text templates by bag shape (see metadata_text)
TEMPLATES: dict[tuple, list[str | int]] = {}
#: number slot k of a template is dumped as MARK + k (19 digits; no QoS number or name has them)
MARK = 1_234_567_890_123_456_000
NAME_MARK = "rigsimnameslot_0.mcap"
SLOT_RE = re.compile(r"(1234567890123456\d{3}|rigsimnameslot_0\.mcap)")
#: file names YAML writes plain (no quotes): letters, digits, ``_.-``, not starting with ``-``, ending ``.mcap``
PLAIN_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*\.mcap")


def nested(text: str) -> str:
    """metadata.yaml: the map under ``rosbag2_bagfile_information`` -- the same text indented (block style, no
    multi-line scalars but quoted ones, whose continuation indentation is free)."""
    return "rosbag2_bagfile_information:\n" + "".join("  " + line for line in text.splitlines(keepends=True))


def dump(value: Any) -> str:
    return yaml.dump(value, Dumper=_DUMPER, sort_keys=False, default_flow_style=False)


def plain(value: Any) -> Any:
    """numpy scalars/arrays, tuples and Paths -> plain Python for YAML."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    return value


def yaml_text(value: Any) -> str:
    text = yaml.safe_dump(plain(value), default_flow_style=True, sort_keys=False).strip()
    return text[:-4].rstrip() if text.endswith("\n...") else text


def metadata_text(topics: Sequence[Any], mcap_name: str, start: int, duration: int, count: int,
                  custom_data: Mapping[str, str] | None, ros_distro: str) -> str:
    """``yaml.dump`` of the :func:`metadata_map` of one file ``mcap_name`` (block style, keys in order) -- from a
    template. ``topics``: objects with ``name``, ``msgtype``, ``qos_profiles``, ``qos_text`` (their YAML text),
    ``type_hash`` and ``count``; ``start`` [ns since the epoch], ``duration`` [ns], ``count`` messages.

    Between bags only the numbers and the file name change, so the text of a bag's shape (its topics with their
    QoS text and hash, custom data, distro) is dumped once per process with marker values in the number and name
    slots and then filled in (tests/unit/test_bag_io.py checks it equal to a dump of the whole map, also for names
    that YAML must quote: those take the dump).
    """
    def whole() -> dict:
        return metadata_map([(t.name, t.msgtype, t.qos_profiles, t.type_hash, t.count) for t in topics],
                            [(mcap_name, start, duration, count)], custom_data, ros_distro)

    if not PLAIN_NAME.fullmatch(mcap_name):
        return dump(whole())
    key = (tuple((t.name, t.msgtype, t.qos_text, t.type_hash) for t in topics),
           tuple((custom_data or {}).items()), ros_distro)
    parts = TEMPLATES.get(key)
    if parts is None:
        if len(TEMPLATES) > 1024:
            TEMPLATES.clear()
        parts = TEMPLATES[key] = _template(whole(), len(topics))
    numbers = [duration, start, count, *(t.count for t in topics), start, duration, count]
    return "".join(p if isinstance(p, str) else mcap_name if p < 0 else str(int(numbers[p])) for p in parts)


def _template(meta: dict, n_topics: int) -> list[str | int]:
    """The text of ``meta`` split at its slots: str pieces, number slot k (>= 0) or the file name (-1)."""
    mark = [MARK + k for k in range(6 + n_topics)]
    meta["duration"]["nanoseconds"], meta["starting_time"]["nanoseconds_since_epoch"] = mark[0], mark[1]
    meta["message_count"] = mark[2]
    for k, entry in enumerate(meta["topics_with_message_count"]):
        entry["message_count"] = mark[3 + k]
    f = meta["files"][0]
    f["starting_time"]["nanoseconds_since_epoch"], f["duration"]["nanoseconds"] = mark[3 + n_topics], mark[
        4 + n_topics]
    f["message_count"] = mark[5 + n_topics]
    meta["relative_file_paths"] = [NAME_MARK]
    f["path"] = NAME_MARK
    pieces = SLOT_RE.split(dump(meta))
    return [piece if i % 2 == 0 else -1 if piece == NAME_MARK else int(piece) - MARK for i, piece in enumerate(pieces)]
