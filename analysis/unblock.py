"""Rewrite a bag with one message per sample, for dashboards (Foxglove / PlotJuggler plot one value per message).

    python -m analysis unblock bags/step_01 bags/step_01_per_sample

Block messages (ActuatorState, SensorFrame, SuspensionState: ``header``, ``first_index``,
``sample_period``, ``count`` and per-sample arrays) are split into ``count`` messages of one sample:
stamp ``header.stamp + k * sample_period``, ``first_index + k``, ``count`` 1, the same per-block fields
(e.g. ``geometry_model``). The log time of sample k is its stamp shifted by the block's log time minus
the block's last-sample stamp (so the receive latency is kept). Other topics are copied byte for byte,
with their schemas, QoS metadata and the bag's metadata records.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rig_sim.bag.cdr import decode, encode
from rig_sim.bag.writer import BagWriter

from .reader import open_bag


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

    Topics whose type has no definition here (foreign types) are left out and reported in the result as -1.
    """
    counts: dict[str, int] = {}
    with open_bag(src) as bag, BagWriter(dst, overwrite=overwrite) as out:
        block_topics = {t for t in bag.topics if bag.is_block_topic(t)}
        for topic, info in bag.topics.items():
            qos = yaml.safe_load(info.qos) if info.qos else None
            try:
                out.add_topic(topic, info.type, qos or None)
                counts[topic] = 0
            except ValueError:
                counts[topic] = -1  # unknown type: not copied
        for name, record in bag.metadata.items():
            if name != "rosbag2":
                out.write_metadata(name, record)
        for topic, log_time, pub_time, data in bag.raw_messages([t for t, c in counts.items() if c == 0]):
            msgtype = bag.topics[topic].type
            if topic not in block_topics:
                out.write(topic, data, log_time, pub_time)
                counts[topic] += 1
                continue
            msg = decode(msgtype, data)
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
    return counts
