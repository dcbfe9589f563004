"""The bag of a run: what a live recording of a described test would hold, written without DDS.

Same topics, types, QoS metadata, stamps and contents as ``recorder`` writes from a live ``rig`` +
``suspension`` session of the same test and block size -- faster than real time and without DDS.
The message contents come from the same core chain the nodes run (``rig_sim.engine.run.run_test``)
and the same dict builders (``rig_sim.streams``); only the receive times (MCAP log times) differ:
here a block is "received" at the stamp of its last sample. The command line is :mod:`rig_sim.apps.batch`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from rig_sim import streams, topics
from rig_sim.bag import qos as bag_qos
from rig_sim.bag import serde
from rig_sim.bag.writer import BagWriter
from rig_sim.engine.run import RunResult
from rig_sim.rig.description import TestSpec

#: RigStatus states, as in RigStatus.msg
_STATES = {"settling": 1, "running": 2, "finished": 3, "fault": 4}


#: RigStatus with every field zero (status_dict's base; its own fields replace the nested ones it sets)
_ZERO_STATUS: dict[str, Any] | None = None
#: bytes of block messages reserved and filled at once by write_run_bag (bounds its buffer on long runs)
_GROUP_BYTES = 16 << 20


def _leaves(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Dotted leaf name -> value of a nested message dict (the names of ``BlockCodec.plan``)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, Mapping):
            out.update(_leaves(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def _block(d: Mapping[str, Any], sl: slice) -> dict[str, Any]:
    return {k: (v[sl] if hasattr(v, "shape") else _block(v, sl) if isinstance(v, Mapping) else v) for k, v in d.items()}


def status_dict(state: str, reason: str, test_id: str, ns: int, samples: int, sample_period: float,
                post: str = "", limit: str = "") -> dict[str, Any]:
    """RigStatus fields (the live rig's progress fields -- duration, percent, margins, consumers -- left at 0)."""
    global _ZERO_STATUS
    if _ZERO_STATUS is None:
        _ZERO_STATUS = serde.zero_message("rig_interfaces/msg/RigStatus")
    return {**_ZERO_STATUS,
            "header": streams.header_dict(ns, "rig"), "state": _STATES[state], "state_name": state, "reason": reason,
            "test_id": test_id, "fault_post": post, "fault_limit": limit, "elapsed": samples * sample_period,
            "samples": samples}


def write_run_bag(result: RunResult, path: str | Path, start_ns: int = 0, block_size: int = 50,
                  include: Iterable[str] | None = None, metadata: Mapping[str, Mapping[str, str]] | None = None,
                  overwrite: bool = False, compression: str = "zstd") -> Path:
    """Write ``result`` as a rosbag2 MCAP bag at ``path``; return the path.

    start_ns: stamp of sample 0 [ns] (the live rig's ``start_stamp``); block_size: samples per message;
    include: topics to write (default: every recorded topic); metadata: extra MCAP metadata records
    (name -> str map), e.g. a campaign's sample parameters.

    The block streams are not built message by message: each topic's whole-run message dict is laid out once
    (``BlockCodec.plan`` of its first block) and its full blocks are encoded straight into the bag's chunk buffer
    (``BagWriter.reserve`` + ``BlockCodec.fill_series``: one numpy copy per field for up to _GROUP_BYTES of
    messages); only a last, shorter block goes through the message dict. Same bytes as encoding the dict of every
    block (tests/test_bag_batch.py, whose plain message-per-dict writer is the oracle).
    """
    spec = result.spec
    wanted = set(include) if include is not None else set(topics.RECORDED)
    with BagWriter(path, overwrite=overwrite, compression=compression) as bag:
        _write_head(bag, spec, wanted, start_ns, metadata)
        builders = _block_builders(result, start_ns)
        order = [t for t in builders if t in wanted]
        series = _series(bag, builders, order, result.n, block_size)
        running_sent = spec.start_delay <= 0 or topics.STATUS not in wanted
        i0 = 0
        while i0 < result.n:  # groups of blocks: reserved, filled and written at once
            entries, where, i0, running_sent = _group(bag, result, builders, order, series, start_ns, block_size,
                                                      i0, running_sent)
            _fill_group(bag, series, entries, where, start_ns, streams.period_ns(spec.sample_period))
        if topics.STATUS in wanted:
            _write_final_status(bag, result, start_ns)
    return Path(path)


def _write_head(bag: BagWriter, spec: TestSpec, wanted: set[str], start_ns: int,
                metadata: Mapping[str, Mapping[str, str]] | None) -> None:
    """Topics, metadata records, the test description and the first RigStatus (stamp ``start_ns`` [ns])."""
    for name, (msgtype, q) in topics.RECORDED.items():
        if name in wanted:
            bag.add_topic(name, msgtype, [bag_qos.offered(q)])
    desc = {**spec.to_dict(), "start_stamp": streams.time_dict(start_ns)}
    bag.write_metadata("rig_sim.test", streams.metadata_record(desc))
    for name, record in (metadata or {}).items():
        bag.write_metadata(name, streams.metadata_record(record))
    if topics.TEST in wanted:
        bag.write_message(topics.TEST, desc, start_ns)
    if topics.STATUS in wanted:
        first = "settling" if spec.start_delay > 0 else "running"
        bag.write_message(topics.STATUS, status_dict(first, f"test {spec.test_id} started: {spec.profile}, "
                                                     f"{spec.duration} s", spec.test_id, start_ns, 0,
                                                     spec.sample_period), start_ns)


def _block_builders(result: RunResult, start_ns: int) -> dict[str, Any]:
    """Per block, in the live recording's order: topic -> message dict of samples i0..i1-1 (None: /clock)."""
    sp = result.spec.sample_period
    return {
        topics.ACTUATOR: lambda i0, i1: streams.actuator_state_dict(
            _ActuatorView(result, slice(i0, i1), i0, sp), start_ns),
        topics.CLOCK: None,
        topics.SENSORS: lambda i0, i1: streams.sensor_frame_dict(
            start_ns, i0, sp, _block(result.sensors, slice(i0, i1))),
        topics.STATE: lambda i0, i1: streams.suspension_state_dict(
            start_ns, i0, sp, _block(result.suspension, slice(i0, i1))),
    }


def _series(bag: BagWriter, builders: Mapping[str, Any], order: list[str], n: int,
            block_size: int) -> dict[str, tuple[Any, Any, dict[str, Any]]]:
    """The block topics whose full blocks are encoded in place: topic -> (codec, layout, whole-run leaves)."""
    codec = serde.default_codec()
    series = {}
    for topic in order:
        fast = codec.block_codec(bag.topics[topic].msgtype) if builders[topic] and n >= block_size else None
        if fast is not None:
            series[topic] = (fast, fast.plan(builders[topic](0, block_size)), _leaves(builders[topic](0, n)))
    return series


def _group(bag: BagWriter, result: RunResult, builders: Mapping[str, Any], order: list[str],
           series: Mapping[str, Any], start_ns: int, block_size: int, i0: int,
           running_sent: bool) -> tuple[list[tuple[str, int, Any]], dict[str, tuple[list[int], list[int]]], int, bool]:
    """The bag entries of the blocks from sample ``i0`` on, up to about _GROUP_BYTES: (topic, log time [ns],
    encoded bytes or the byte size of an in-place block), where the in-place blocks go (topic -> entry indices,
    first samples), the next block's first sample, and whether the "running" RigStatus is written."""
    spec = result.spec
    sp = spec.sample_period
    period_ns = streams.period_ns(sp)
    entries: list[tuple[str, int, Any]] = []
    where: dict[str, tuple[list[int], list[int]]] = {t: ([], []) for t in series}
    group_bytes = 0
    while i0 < result.n and group_bytes < _GROUP_BYTES:
        i1 = min(i0 + block_size, result.n)
        log_ns = start_ns + (i1 - 1) * period_ns
        for topic in order:
            if topic in series and i1 - i0 == block_size:
                where[topic][0].append(len(entries))
                where[topic][1].append(i0)
                data: Any = series[topic][1].size
                group_bytes += data
            else:
                build = builders[topic]
                msg = build(i0, i1) if build else {"clock": streams.time_dict(log_ns)}
                data = serde.encode(bag.topics[topic].msgtype, msg)
                group_bytes += len(data)
            entries.append((topic, log_ns, data))
        if not running_sent and i1 * sp >= spec.start_delay:
            entries.append((topics.STATUS, log_ns, serde.encode(bag.topics[topics.STATUS].msgtype, status_dict(
                "running", f"test {spec.test_id} running", spec.test_id, log_ns, i1, sp))))
            running_sent = True
        i0 = i1
    return entries, where, i0, running_sent


def _fill_group(bag: BagWriter, series: Mapping[str, Any], entries: list[tuple[str, int, Any]],
                where: Mapping[str, tuple[list[int], list[int]]], start_ns: int, period_ns: int) -> None:
    """Reserve a group's entries in the bag and encode its in-place blocks straight into the reserved bytes."""
    with bag.reserve(entries) as (buf, offsets):
        for topic, (fast, plan, columns) in series.items():
            at, firsts = where[topic]
            if at:
                index = np.asarray(firsts, dtype=np.int64)
                stamps = start_ns + index * period_ns
                fast.fill_series(buf, [offsets[k] for k in at], plan, columns, firsts[0],
                                 {"header.stamp.sec": stamps // 1_000_000_000,
                                  "header.stamp.nanosec": stamps % 1_000_000_000, "first_index": index})


def _write_final_status(bag: BagWriter, result: RunResult, start_ns: int) -> None:
    """The last RigStatus: finished, or the fault that aborted the run, at the last sample's stamp."""
    spec = result.spec
    sp = spec.sample_period
    n = result.n
    end_ns = start_ns + max(n - 1, 0) * streams.period_ns(sp)
    if result.fault is not None:
        f = result.fault
        final = status_dict("fault", f"limit breach, test aborted: {f.reason}", spec.test_id, end_ns, n,
                            sp, f.post.lower(), f.limit)
    else:
        final = status_dict("finished", f"test {spec.test_id} completed", spec.test_id, end_ns, n, sp)
    bag.write_message(topics.STATUS, final, end_ns)


@dataclasses.dataclass
class _ActuatorView:
    """A slice of ``RunResult.actuator`` shaped like ``ActuatorBlock`` for ``streams.actuator_state_dict``."""

    result: RunResult
    sl: slice
    first_index: int
    sample_period: float

    def __getattr__(self, name: str) -> Any:
        return self.result.actuator[name][:, self.sl]

    @property
    def count(self) -> int:
        return self.sl.stop - self.sl.start
