"""Rebuild a bag's ``metadata.yaml`` from its MCAP file(s), as ``ros2 bag reindex`` does.

For a bag whose ``metadata.yaml`` is missing, unreadable, or behind its file (a recorder killed between a chunk and
its metadata update, a bag copied half-way): the topics (type, offered QoS, type hash), the message counts and the
time span are read from what the MCAP files hold (complete records only, as :mod:`rig_sim.bag.reader` reads
them); ``custom_data`` and ``ros_distro`` from the file's last ``rosbag2`` metadata record when it has one.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any

import yaml

from rig_sim.bag.bagmeta import ROS_DISTRO, metadata_map, metadata_yaml_text, write_atomic
from rig_sim.bag.reader import Bag


def _profiles(text: str) -> list[dict]:
    try:
        profiles = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    return profiles if isinstance(profiles, list) else []


def _recorded_info(bag: Bag) -> tuple[dict | None, str]:
    """``custom_data`` and ``ros_distro`` of the ``rosbag2`` metadata record in the file (defaults if none)."""
    text = bag.metadata.get("rosbag2", {}).get("serialized_metadata", "")
    try:
        info = yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        info = None
    if not isinstance(info, dict):
        return None, ROS_DISTRO
    custom = info.get("custom_data")
    return (custom if isinstance(custom, dict) else None), str(info.get("ros_distro") or ROS_DISTRO)


def held(mcap: Path) -> tuple[dict[str, Any], list[int], tuple[dict | None, str] | None]:
    """What one MCAP file holds as :mod:`rig_sim.bag.reader` reads it (complete records up to the first unreadable
    one; the truncation that makes us ask is not warned about): its topics (the reader's ``TopicInfo`` by name),
    every message's log time [ns], and the (custom_data, ros_distro) of its ``rosbag2`` record (None: none).

    Raises:
        rig_sim.bag.errors.BagError: the file is not MCAP at all (or any error of reading it).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a truncated file is why we ask
        with Bag(mcap) as bag:
            topics = dict(bag.topics)
            times = [t for _, t, _, _ in bag.raw_messages(list(bag.topics))]
            recorded = _recorded_info(bag) if bag.metadata.get("rosbag2") else None
    return topics, times, recorded


def reindex(path: str | os.PathLike) -> dict:
    """Write ``<path>/metadata.yaml`` from the MCAP files in the bag directory ``path``; return its map.

    Raises:
        FileNotFoundError: ``path`` is not a directory or holds no ``.mcap`` file.
        rig_sim.bag.errors.BagError: a file is not MCAP at all.
        OSError: metadata.yaml cannot be written (the old one, if any, is left as it was).
    """
    bag_dir = Path(path)
    if not bag_dir.is_dir():
        raise FileNotFoundError(f"{bag_dir} is not a bag directory")
    mcaps = sorted(p for p in bag_dir.iterdir() if p.suffix == ".mcap" and p.is_file())
    if not mcaps:
        raise FileNotFoundError(f"{bag_dir} holds no .mcap file to reindex")
    topics: dict[str, list] = {}
    files = []
    custom, distro = None, ROS_DISTRO
    for mcap in mcaps:
        infos, times, recorded = held(mcap)
        for name, info in infos.items():
            entry = topics.setdefault(name, [name, info.type, _profiles(info.qos), info.type_hash, 0])
            entry[4] += info.count
        custom, distro = recorded or (custom, distro)
        t0, t1 = (min(times), max(times)) if times else (0, 0)
        files.append((mcap.name, t0, t1 - t0, len(times)))
    meta = metadata_map([tuple(t) for t in topics.values()], files, custom, distro)
    write_atomic(bag_dir / "metadata.yaml", metadata_yaml_text(meta).encode())
    return meta
