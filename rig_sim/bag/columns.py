"""Columns of a topic: messages added one by one (block messages expanded per sample), built into a
:class:`Stream` of per-sample arrays, duplicate sample indices dropped (the first kept) and rows in time order."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass
from functools import reduce
from pathlib import Path
from typing import Any

import numpy as np

from rig_sim.bag.errors import warn


@dataclass
class Stream:
    """A topic as arrays, one row per sample (block types) or per message (other types).

    Attributes:
        topic: topic name.
        type: message type.
        t: sample time [s] (header stamp based; log time for types without a header), float64.
        t_ns: the same [ns], int64.
        log_time: receive time of the message holding the sample [ns], int64.
        index: sample index (``first_index + k``) for block types; message number otherwise.
        fields: per-sample arrays by dotted field name.
        blocks: number of messages read.
    """

    topic: str
    type: str
    t: np.ndarray
    t_ns: np.ndarray
    log_time: np.ndarray
    index: np.ndarray
    fields: dict[str, np.ndarray]
    blocks: int

    def __getitem__(self, name: str) -> np.ndarray:
        return self.fields[name]

    def __len__(self) -> int:
        return len(self.t)


def _flatten(msg: dict, prefix: str, out: dict[str, Any]) -> None:
    for k, v in msg.items():
        name = prefix + k
        if isinstance(v, dict):
            _flatten(v, name + ".", out)
        else:
            out[name] = v


class StreamBuilder:
    """One topic's rows while its messages are read; :meth:`build` gives the :class:`Stream`."""

    def __init__(self, topic: str, msgtype: str, path: Path) -> None:
        self.topic = topic
        self.type = msgtype
        self.path = path
        self.parts: dict[str, list] = defaultdict(list)
        self.t_ns: list = []
        self.log: list = []
        self.index: list = []
        self.n = 0
        self.blocks = 0
        self.block = False
        self.warned = False

    def add(self, msg: dict, log_time: int) -> None:
        """One message of a type that is not a block type: one row."""
        self._add_message(msg, log_time)

    def add_block_object(self, obj: Any, log_time: int, plan: list[tuple[str, Any, bool]]) -> None:
        """One block message as rosbags' object (:meth:`rig_sim.bag.decoders.Decoder.block_plan`'s leaves)."""
        stamp = obj.header.stamp
        self._append_block(int(obj.count), stamp.sec * 1_000_000_000 + stamp.nanosec, obj.sample_period,
                           int(obj.first_index), log_time, ((name, get(obj), is_array) for name, get, is_array in plan))

    def add_block_flat(self, values: list, log_time: int, head: tuple[int, ...],
                       plan: list[tuple[int, str, bool]]) -> None:
        """One block message as the numpy codec's flat leaves (same result as :meth:`add_block_object`)."""
        sec, nanosec, first_index, sample_period, n = (values[i] for i in head)
        self._append_block(n, sec * 1_000_000_000 + nanosec, sample_period, first_index, log_time,
                           ((name, values[i], is_array) for i, name, is_array in plan))

    def _append_block(self, n: int, t0_ns: int, sample_period: float, first_index: int, log_time: int,
                      leaves: Iterable[tuple[str, Any, bool]]) -> None:
        """The one rule for a block's leaves ``(dotted name, value, is an array)``: an empty array is a field not
        recorded (lean campaign bags, ``record: metrics``) and is left out; an array of another length than
        ``count`` skips the block (warned once per stream); a scalar is repeated per sample."""
        self.block = True
        arrays = {}
        for name, v, is_array in leaves:
            if is_array:
                if v.shape != (n,):
                    if v.size == 0 and n > 0:
                        continue
                    if not self.warned:
                        warn(f"{self.path}: {self.topic}: block {self.blocks} (first_index {first_index}) "
                              f"field {name} has {v.shape[0]} samples, count is {n}: block skipped")
                        self.warned = True
                    return
                arrays[name] = v
            else:
                arrays[name] = np.full(n, v)
        k = np.arange(n, dtype=np.int64)
        self.t_ns.append(t0_ns + np.round(k * (sample_period * 1e9)).astype(np.int64))
        self.index.append(first_index + k)
        self.log.append(np.full(n, log_time, dtype=np.int64))
        for name, a in arrays.items():
            self.parts[name].append(a)
        self.n += n
        self.blocks += 1

    def _add_message(self, msg: dict, log_time: int) -> None:
        flat: dict[str, Any] = {}
        _flatten(msg, "", flat)
        hdr = msg.get("header")
        if isinstance(hdr, dict) and isinstance(hdr.get("stamp"), dict):
            t = hdr["stamp"]["sec"] * 1_000_000_000 + hdr["stamp"]["nanosec"]
        else:
            t = log_time
        self.t_ns.append(t)
        self.log.append(log_time)
        self.index.append(self.blocks)
        for name, v in flat.items():
            self.parts[name].append(v)
        self.blocks += 1
        self.n += 1

    def build(self) -> Stream:
        if self.block:
            cat = np.concatenate if self.t_ns else (lambda _: np.zeros(0, np.int64))
            t_ns = cat(self.t_ns)
            log = cat(self.log)
            index = cat(self.index)
            fields = _concatenate(self.parts)
            keep = _first_of_each(index)
            if keep is not None:
                dup = len(index) - len(keep)
                dropped = np.setdiff1d(np.arange(len(index)), keep)
                warn(f"{self.path}: {self.topic}: {dup} duplicate samples (sample indices "
                      f"{index[dropped].min()}..{index[dropped].max()}) removed; the first of each is kept")
                t_ns, log, index = t_ns[keep], log[keep], index[keep]
                fields = {k: v[keep] for k, v in fields.items()}
        else:
            t_ns = np.asarray(self.t_ns, dtype=np.int64)
            log = np.asarray(self.log, dtype=np.int64)
            index = np.asarray(self.index, dtype=np.int64)
            fields = {k: _column(v) for k, v in self.parts.items()}
        if len(log) > 1 and np.any(np.diff(t_ns) < 0):
            order = np.argsort(t_ns, kind="stable")
            t_ns, log, index = t_ns[order], log[order], index[order]
            fields = {k: v[order] for k, v in fields.items()}
        return Stream(self.topic, self.type, t_ns / 1e9, t_ns, log, index, fields, self.blocks)


def _concatenate(parts: dict[str, list[np.ndarray]]) -> dict[str, np.ndarray]:
    """``{name: np.concatenate(arrays)}``, each field a row of one preallocated 2-D array per (dtype, length).

    One allocation instead of one per field: the cost of a ``np.concatenate`` per field is mostly fresh memory, and
    a campaign bag has ~60 fields (bench/bench_bag.py's read; figure in docs/performance.md).
    """
    groups: dict[tuple[np.dtype, int], list[str]] = defaultdict(list)
    for name, arrays in parts.items():
        dtype = reduce(np.promote_types, (a.dtype for a in arrays))
        groups[(dtype, sum(len(a) for a in arrays))].append(name)
    out: dict[str, np.ndarray] = {}
    for (dtype, n), names in groups.items():
        block = np.empty((len(names), n), dtype=dtype)
        for row, name in zip(block, names, strict=True):
            np.concatenate(parts[name], out=row)
            out[name] = row
    return {name: out[name] for name in parts}


def _first_of_each(index: np.ndarray) -> np.ndarray | None:
    """Positions of the first occurrence of every sample index, in order; None if there is no duplicate."""
    if len(index) < 2 or bool(np.all(np.diff(index) > 0)):
        return None
    _, first = np.unique(index, return_index=True)
    if len(first) == len(index):
        return None
    return np.sort(first)


def _column(values: list) -> np.ndarray:
    """One column of a per-message stream: numbers -> numeric array, equal-length arrays -> 2-D."""
    if not values:
        return np.zeros(0)
    first = values[0]
    if isinstance(first, np.ndarray):
        if all(isinstance(v, np.ndarray) and v.shape == first.shape for v in values):
            return np.stack(values)
        out = np.empty(len(values), dtype=object)
        out[:] = values
        return out
    if isinstance(first, (bool, int, float, np.generic)):
        return np.asarray(values)
    out = np.empty(len(values), dtype=object)
    out[:] = values
    return out
