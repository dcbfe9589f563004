"""Where a block's time goes inside a live node: wall-clock marks per block, bounded memory, no per-block allocation.

A node calls :meth:`BlockTimes.record` once per block with the wall-clock times [ns] (``time.time_ns``, the clock
of the samples' stamps and of DDS's source / reception timestamps) at which the block passed each of its stages.
At the end of a test :meth:`BlockTimes.summary` gives, per stage, the time spent in it (mark minus the previous
mark) as p50 / p99 / max [us] for the node's log. With the environment variable ``RIG_SIM_TIMELINE`` naming a
folder, :meth:`BlockTimes.dump` also writes every mark to ``<folder>/<node>.csv`` (one row per block: the first
sample index, then one column per stage [ns]); ``bench/bench_live.py`` joins these files with what its listener
received into the per-block timeline of the chain.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

#: folder of the per-node timeline CSV files (unset: none written)
TIMELINE_VARIABLE = "RIG_SIM_TIMELINE"


class BlockTimes:
    """The stage marks [ns] of the last ``capacity`` blocks (a ring: memory stays bounded in a long test).

    stages: names of the marks in the order a block passes them (the first is where the node's clock for the
    block starts, e.g. the DDS reception or the block's due time).
    """

    def __init__(self, stages: Sequence[str], capacity: int = 1 << 16) -> None:
        self.stages = tuple(stages)
        self._rows = np.zeros((int(capacity), 1 + len(self.stages)), dtype=np.int64)
        self._written = 0  # blocks recorded since the last reset (may exceed capacity)

    def reset(self) -> None:
        """Forget every block (a new test)."""
        self._written = 0

    def record(self, first_index: int, marks: Sequence[int]) -> None:
        """One block: its first sample index and one wall-clock mark [ns] per stage."""
        row = self._rows[self._written % self._rows.shape[0]]
        row[0] = first_index
        row[1:] = marks
        self._written += 1

    def rows(self) -> np.ndarray:
        """The recorded rows (first_index, marks...) in recording order, (n, 1 + stages) int64 (a copy)."""
        cap = self._rows.shape[0]
        if self._written <= cap:
            return self._rows[:self._written].copy()
        k = self._written % cap
        return np.concatenate((self._rows[k:], self._rows[:k]))

    def summary(self) -> str:
        """``stage p50/p99/max`` [us] of every stage after the first (time since the previous mark); '' if empty."""
        rows = self.rows()
        if not len(rows):
            return ""
        spent = np.diff(rows[:, 1:], axis=1) / 1e3
        parts = []
        for j, name in enumerate(self.stages[1:]):
            p50, p99 = np.percentile(spent[:, j], (50, 99))
            parts.append(f"{name} {p50:.0f}/{p99:.0f}/{spent[:, j].max():.0f}")
        total = (rows[:, -1] - rows[:, 1]) / 1e3
        p50, p99 = np.percentile(total, (50, 99))
        return (f"per block [us, p50/p99/max over {len(rows)} blocks]: " + ", ".join(parts)
                + f"; {self.stages[0]} to {self.stages[-1]} {p50:.0f}/{p99:.0f}/{total.max():.0f}")

    def dump(self, node_name: str, environ: dict | None = None) -> Path | None:
        """Write the rows to ``$RIG_SIM_TIMELINE/<node_name>.csv`` when the variable is set; returns the file."""
        folder = (os.environ if environ is None else environ).get(TIMELINE_VARIABLE)
        if not folder:
            return None
        path = Path(folder) / f"{node_name}.csv"
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savetxt(path, self.rows(), fmt="%d", delimiter=",", header="first_index," + ",".join(self.stages),
                   comments="")
        return path


def read_timeline(path: Path) -> dict[str, np.ndarray]:
    """A file written by :meth:`BlockTimes.dump` -> column name -> (n,) int64."""
    with open(path) as f:
        names = f.readline().strip().split(",")
    data = np.loadtxt(path, dtype=np.int64, delimiter=",", skiprows=1, ndmin=2) if path.stat().st_size > len(
        ",".join(names)) + 1 else np.zeros((0, len(names)), dtype=np.int64)
    return {name: data[:, j] for j, name in enumerate(names)}
