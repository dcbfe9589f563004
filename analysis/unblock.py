"""Rewrite a bag with one message per sample, for dashboards (Foxglove / PlotJuggler plot one value per message).

    python -m analysis unblock bags/step_01 bags/step_01_per_sample

Block messages (ActuatorState, SensorFrame, SuspensionState: ``header``, ``first_index``,
``sample_period``, ``count`` and per-sample arrays) are split into ``count`` messages of one sample:
stamp ``header.stamp + k * sample_period``, ``first_index + k``, ``count`` 1, the same per-block fields
(e.g. ``geometry_model``). The log time of sample k is its stamp shifted by the block's log time minus
the block's last-sample stamp (so the receive latency is kept). Other topics are copied byte for byte,
with their schemas, QoS metadata and the bag's metadata records.

Like the player: topics whose type has no definition here are left out with one warning each; a source
bag that is truncated or corrupt, or that holds no message to copy, is a :class:`BagError`. The output is
written to a temporary directory beside ``dst`` and renamed into place only when complete, so an error
never leaves a partial bag behind.
"""

from __future__ import annotations

import shutil
import tempfile
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rig_sim.bag.reader import BagError, BagWarning, open_bag
from rig_sim.bag.serde import encode
from rig_sim.bag.writer import BagExistsError, BagWriter


def _split(msg: dict[str, Any], k: int, count: int) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, value in msg.items():
        if isinstance(value, dict):
            out[name] = _split(value, k, count)
        elif isinstance(value, np.ndarray) and value.ndim == 1 and value.size == count:
            out[name] = value[k:k + 1]
        else:
            out[name] = value
    return out


def unblock(src: str | Path, dst: str | Path, overwrite: bool = False) -> dict[str, int]:
    """Write ``dst`` from ``src`` with one message per sample on block topics; return messages per topic.

    Topics whose type has no definition here (foreign types) are left out (one :class:`BagWarning` each)
    and reported in the result as -1.

    Raises:
        BagError: ``src`` is truncated or corrupt, or has no message that can be copied (nothing is written).
        BagExistsError: ``dst`` exists and ``overwrite`` is false.
    """
    dst = Path(dst)
    if dst.exists() and not overwrite:
        raise BagExistsError(f"{dst} exists already: not overwritten (--overwrite replaces it)")
    dst.parent.mkdir(parents=True, exist_ok=True)
    tmp_root = Path(tempfile.mkdtemp(prefix=f".{dst.name}.", dir=dst.parent))
    try:
        counts = _unblock(src, tmp_root / dst.name)
        if dst.exists():  # overwrite: BagWriter's rule (only a bag is replaced)
            BagWriter(dst, overwrite=True).close()
            shutil.rmtree(dst)
        (tmp_root / dst.name).rename(dst)
        return counts
    finally:
        shutil.rmtree(tmp_root, ignore_errors=True)


def _unblock(src: str | Path, dst: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    with open_bag(src, strict=True) as bag, BagWriter(dst) as out:
        block_topics = {t for t in bag.topics if bag.decodable(t) and bag.is_block_topic(t)}
        for topic, info in bag.topics.items():
            qos = yaml.safe_load(info.qos) if info.qos else None
            try:
                out.add_topic(topic, info.type, qos or None)
                counts[topic] = 0
            except ValueError:
                counts[topic] = -1
                warnings.warn(BagWarning(f"{src}: topic {topic}: type {info.type or '(none)'} is not known here: "
                                         "not copied"), stacklevel=3)
        for name, record in bag.metadata.items():
            if name != "rosbag2":
                out.write_metadata(name, record)
        copied = [t for t, c in counts.items() if c == 0]
        for topic, log_time, pub_time, data in bag.raw_messages(copied):
            if topic not in block_topics:
                out.write(topic, data, log_time, pub_time)
                counts[topic] += 1
                continue
            msg = bag.decode(topic, data)
            msgtype = bag.topics[topic].type
            n = int(msg["count"])
            stamp = int(msg["header"]["stamp"]["sec"]) * 1_000_000_000 + int(msg["header"]["stamp"]["nanosec"])
            period = round(float(msg["sample_period"]) * 1e9)
            lag = log_time - (stamp + (n - 1) * period)
            for k in range(n):
                one = _split(msg, k, n)
                ns = stamp + k * period
                one["header"] = {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000},
                                 "frame_id": msg["header"]["frame_id"]}
                one["first_index"] = int(msg["first_index"]) + k
                one["count"] = 1
                out.write(topic, encode(msgtype, one), ns + lag, ns + lag)
                counts[topic] += 1
        if not any(c > 0 for c in counts.values()):
            raise BagError(f"{src}: no message to unblock (topics: {sorted(bag.topics) or 'none'})")
    return counts
