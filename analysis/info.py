"""``python -m analysis info BAG``: a bag's metadata as ``ros2 bag info`` prints it, plus the rig test it holds.

The rosbag2 part (files, size, storage, distro, duration, start and end, message count, per topic type, count,
serialization format and offered QoS) comes from the bag's ``metadata.yaml`` where it has them (what ``ros2 bag
info`` reads) and otherwise from the MCAP files themselves (statistics, or the messages' log times), so a bag
without ``metadata.yaml`` (a bare ``.mcap``) is described too. Compression: rosbag2's file/message compression
from ``metadata.yaml`` and the MCAP chunk compression found in the files. The rig_sim part: the test id,
profile, mode and planned duration of ``/rig/test``, the last ``/rig/status`` (with a fault's reason) and the
samples in each block stream (a block message carries many samples). Times are printed as rosbag2 prints them
(local time, then seconds since the epoch).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rig_sim import topics as T
from rig_sim.bag import BagError, open_bag

__all__ = ["BagInfo", "TopicLine", "bag_info", "cmd_info", "format_info"]


@dataclass
class TopicLine:
    """One topic: name, type, messages, serialization format and its offered QoS in words."""

    name: str
    type: str
    count: int
    serialization: str
    qos: str


@dataclass
class BagInfo:
    """What :func:`format_info` prints; times [ns since the epoch], sizes [bytes]."""

    path: str
    files: list[str]
    size_bytes: int
    storage: str
    ros_distro: str
    start_ns: int
    end_ns: int
    messages: int
    compression: str
    topics: list[TopicLine]
    test: dict[str, Any] | None = None
    status: str = ""
    samples: dict[str, int] = field(default_factory=dict)

    @property
    def duration_ns(self) -> int:
        """End minus start [ns]."""
        return max(self.end_ns - self.start_ns, 0)


def _qos_words(profiles: Any) -> str:
    """Offered QoS profiles (rosbag2's YAML list, or its text) in words: ``reliable, transient_local, depth 1``."""
    if isinstance(profiles, str):
        try:
            profiles = yaml.safe_load(profiles) if profiles.strip() else []
        except yaml.YAMLError:
            return "unreadable"
    if not isinstance(profiles, list) or not profiles:
        return "not recorded"
    words = []
    for p in profiles:
        if not isinstance(p, dict):
            continue
        parts = [str(p.get("reliability", "?")), str(p.get("durability", "?"))]
        history, depth = str(p.get("history", "")), p.get("depth", 0)
        if history not in ("", "unknown") or depth:
            parts.append(f"{history.replace('_', ' ') or 'keep last'} {depth}" if history != "keep_all"
                         else "keep all")
        words.append(", ".join(parts))
    distinct = sorted(set(words))
    return "; ".join(distinct) + (f" ({len(profiles)} publishers)" if len(profiles) > 1 else "")


def _mcap_times_and_compression(files: list[Path]) -> tuple[int | None, int | None, set[str]]:
    """(first, last) log time [ns] from each file's MCAP statistics, and the chunk compressions used."""
    from mcap.reader import make_reader

    start, end, comp = None, None, set()
    for p in files:
        with open(p, "rb") as fh:
            try:
                summary = make_reader(fh).get_summary()
            except Exception:  # a damaged file: the messages' own times are used instead
                return None, None, comp
        if summary is None or summary.statistics is None or not summary.statistics.message_count:
            return None, None, comp
        st = summary.statistics
        start = st.message_start_time if start is None else min(start, st.message_start_time)
        end = st.message_end_time if end is None else max(end, st.message_end_time)
        comp |= {ci.compression or "none" for ci in summary.chunk_indexes}
    return start, end, comp


def _rig_part(bag: Any, info: BagInfo) -> None:
    """Test description, last status and samples per block stream into ``info``."""
    test = bag.test_description() if T.TEST in bag.topics and bag.topics[T.TEST].count else None
    info.test = test
    if T.STATUS in bag.topics and bag.topics[T.STATUS].count:
        last = None
        for rec in bag.read_messages(T.STATUS):
            last = rec.msg
        if last is not None:
            reason = last.get("reason", "")
            info.status = f"{last.get('state_name', '?')}" + (f": {reason}" if reason else "")
    for name, t in bag.topics.items():
        if t.count and bag.decodable(name) and bag.is_block_topic(name):
            info.samples[name] = len(bag.read(name).index)


def bag_info(path: str | Path) -> BagInfo:
    """Read the metadata of the bag at ``path`` (see the module doc); raises ``BagError``."""
    with open_bag(path) as bag:
        files = bag.files
        meta = bag.info or {}
        start, end, comp = _mcap_times_and_compression(files)
        if "starting_time" in meta and "duration" in meta:
            start = int(meta["starting_time"]["nanoseconds_since_epoch"])
            end = start + int(meta["duration"]["nanoseconds"])
        if start is None:
            times = [log for _, log, _, _ in bag.raw_messages(list(bag.topics))]
            start, end = (min(times), max(times)) if times else (0, 0)
        qos_of = {t["topic_metadata"]["name"]: t["topic_metadata"].get("offered_qos_profiles", "")
                  for t in meta.get("topics_with_message_count", []) if "topic_metadata" in t}
        fmt_of = {t["topic_metadata"]["name"]: t["topic_metadata"].get("serialization_format", "")
                  for t in meta.get("topics_with_message_count", []) if "topic_metadata" in t}
        topics = [TopicLine(n, t.type, t.count, fmt_of.get(n) or "cdr", _qos_words(qos_of.get(n) or t.qos))
                  for n, t in sorted(bag.topics.items())]
        rosbag2_comp = meta.get("compression_format", "") or ""
        mode = meta.get("compression_mode", "") or ""
        chunks = ", ".join(sorted(comp)) or "none"
        compression = (f"{rosbag2_comp} ({mode.lower()})" if rosbag2_comp else "none") + f"; MCAP chunks: {chunks}"
        info = BagInfo(str(path), [p.name for p in files], sum(p.stat().st_size for p in files),
                       str(meta.get("storage_identifier", "mcap")), str(meta.get("ros_distro", "") or ""),
                       int(start), int(end), sum(t.count for t in topics), compression, topics)
        _rig_part(bag, info)
    return info


def _size(n: int) -> str:
    """Bytes as rosbag2 writes them: ``17.7 KiB``."""
    v = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if v < 1024 or unit == "TiB":
            return f"{v:.0f} {unit}" if unit == "B" else f"{v:.1f} {unit}"
        v /= 1024
    return f"{n} B"


def _stamp(ns: int) -> str:
    """``Dec 21 2026 15:20:01.123456789 (1797866401.123456789)``, local time, as rosbag2 prints it."""
    sec, frac = divmod(int(ns), 1_000_000_000)
    return f"{time.strftime('%b %e %Y %H:%M:%S', time.localtime(sec))}.{frac:09d} ({sec}.{frac:09d})"


def format_info(info: BagInfo) -> str:
    """The text of ``python -m analysis info``: rosbag2's layout (labels padded to 19 columns), then ours."""
    def row(label: str, value: str) -> str:
        return f"{label + ':':<19}{value}"

    lines = [row("Files", info.files[0] if info.files else "")]
    lines += [" " * 19 + f for f in info.files[1:]]
    lines += [row("Bag size", _size(info.size_bytes)), row("Storage id", info.storage)]
    if info.ros_distro:
        lines.append(row("ROS Distro", info.ros_distro))
    lines += [row("Duration", f"{info.duration_ns / 1e9:.9f}s"), row("Start", _stamp(info.start_ns)),
              row("End", _stamp(info.end_ns)), row("Messages", str(info.messages)),
              row("Compression", info.compression)]
    for k, t in enumerate(info.topics):
        label = "Topic information" if k == 0 else ""
        lines.append(row(label, f"Topic: {t.name} | Type: {t.type} | Count: {t.count} | "
                                f"Serialization Format: {t.serialization} | QoS: {t.qos}")
                     if label else " " * 19 + f"Topic: {t.name} | Type: {t.type} | Count: {t.count} | "
                     f"Serialization Format: {t.serialization} | QoS: {t.qos}")
    if not info.topics:
        lines.append(row("Topic information", ""))
    lines.append("")
    if info.test is not None:
        t = info.test
        lines.append(row("Test", f"{t.get('test_id') or '(no id)'}: profile {t.get('profile', '?')}, mode "
                                 f"{t.get('mode', '?')}, {float(t.get('duration', 0.0)):g} s planned"))
    else:
        lines.append(row("Test", "no /rig/test in this bag (not a rig_sim test recording)"))
    lines.append(row("Status", info.status or "no /rig/status"))
    if info.samples:
        lines.append(row("Samples", "; ".join(f"{n} on {t}" for t, n in info.samples.items())))
    return "\n".join(lines)


def cmd_info(args: Any) -> int:
    """The subcommand: print :func:`format_info` of ``args.bag``; 2 on an unreadable bag (one line)."""
    try:
        info = bag_info(args.bag)
    except (BagError, OSError) as exc:
        print(f"analysis info: {exc}", file=sys.stderr)
        return 2
    print(format_info(info))
    return 0


def add_parser(sub: Any) -> None:
    """Register ``info BAG`` on an argparse subparsers object (``python -m analysis``, ``rig_sim bag``)."""
    p = sub.add_parser("info", help="a bag's metadata as `ros2 bag info` prints it, plus its rig test: test id, "
                                    "profile, status, samples")
    p.add_argument("bag", help="bag directory (metadata.yaml + .mcap) or .mcap file")
    p.set_defaults(fn=cmd_info, func=cmd_info)
