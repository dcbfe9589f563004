"""The campaign's work as typed records: one :class:`Job` per (chunk of design samples, road realisation), what
every job's bags look like (:class:`BagPlan`), what a job reports (:class:`JobReport`, :class:`Failure`), and
which runs a resumed campaign still has to do.

The records are frozen and carry resolved values only (the road's ``TestSpec``, the design rows, the bag
layout): a worker needs nothing from the :class:`~.spec.Campaign` and re-parses nothing.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from rig_sim.errors import safe_loader

from .spec import Campaign, run_id

if TYPE_CHECKING:
    from rig_sim.rig.description import TestSpec

__all__ = ["BagPlan", "Failure", "Job", "JobReport", "bag_finished", "bag_plan", "finished_runs", "plan_jobs"]

_MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class Failure:
    """A run that produced no bag: index, road, error type, message, parameters."""

    index: int
    road: int
    error: str
    message: str
    params: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        """As stored in a part file."""
        return {"run_id": run_id(self.index, self.road), **dataclasses.asdict(self)}


@dataclass(frozen=True)
class BagPlan:
    """How each run's bag is written and read back; the same for every job of a campaign.

    ``fields`` (``record: metrics``): topic -> the fields that carry samples, every other per-sample field is
    written empty; empty mapping: full bags. ``outputs``: the engine outputs those fields need (None: all).
    ``keep_bags``: "all" or K (bags of samples with index < K are kept). ``channels``: metric channel ->
    (topic, field); ``transient`` [s] discarded before the metrics; ``start_stamp`` [ns] of sample 0.
    """

    topics: tuple[str, ...]
    fields: Mapping[str, frozenset[str]]
    outputs: tuple[str, ...] | None
    block_size: int
    compression: str
    start_stamp: int
    keep_bags: str | int
    channels: Mapping[str, tuple[str, str]]
    transient: float
    campaign_record: Mapping[str, Any]

    def kept(self, index: int) -> bool:
        """True if the bag of design sample ``index`` is kept."""
        return self.keep_bags == "all" or int(index) < int(self.keep_bags)


@dataclass(frozen=True, eq=False)  # identity equality and hash: X is an array
class Job:
    """What a worker needs for one (chunk, road): small, picklable, resolved.

    ``X``: (chunk rows, k) the chunk's full design rows (column order ``names``), row 0 is sample ``first``;
    ``write``: absolute sample indices to run (unfinished and within the limit); ``chunk``: sets per compiled
    batch call; ``spec``: the road's TestSpec (its seed ``road_seed``).
    """

    campaign: str
    spec: TestSpec
    road: int
    road_seed: int
    chunk_index: int
    first: int
    names: tuple[str, ...]
    X: np.ndarray
    write: tuple[int, ...]
    chunk: int
    vehicle_path: str
    out_dir: str
    bag: BagPlan

    @property
    def part_name(self) -> str:
        """File name of this job's part (chunk, road, first index run)."""
        return f"c{self.chunk_index:04d}_r{self.road}_i{min(self.write):05d}.json"


@dataclass(frozen=True)
class JobReport:
    """What a worker returns: metrics rows, failures, wall times [s] of simulate, write, read+metrics."""

    chunk_index: int
    road: int
    rows: list[dict[str, Any]]
    failures: list[Failure]
    simulate_s: float = 0.0
    write_s: float = 0.0
    metrics_s: float = 0.0
    samples: int = 0  # samples per run (time steps)
    worker: str = ""
    bag_bytes: int = 0  # bytes of the bags written (before any deletion)


def _record_fields(c: Campaign) -> tuple[dict[str, frozenset[str]], tuple[str, ...] | None]:
    """record: metrics -> ({topic: fields written}, engine outputs needed); full -> ({}, None)."""
    if c.record != "metrics":
        return {}, None
    from rig_sim import topics as T
    from rig_sim.engine.sensors import CORNER_SOURCES

    want: dict[str, set[str]] = {T.TEST: set(), T.STATUS: set()}
    for topic, fld in c.channels.values():
        want.setdefault(topic, set()).add(fld)
    outs = {"zs"}  # heave = zs carries the sample count of SuspensionState
    for topic, flds in want.items():
        for f in flds:
            if topic == T.SENSORS:
                outs.add(CORNER_SOURCES.get(f, f))
            elif topic == T.STATE:
                outs.add(f.split(".")[-1])
    if T.SENSORS in want:
        outs.add("zs_ddot")  # acc_strut_fl carries the sample count of SensorFrame
    return {t: frozenset(f) for t, f in want.items()}, tuple(sorted(outs))


def bag_plan(c: Campaign, fingerprint: str) -> BagPlan:
    """The bag layout of campaign ``c`` (``fingerprint``: recorded in every bag's campaign record)."""
    fields, outputs = _record_fields(c)
    record = {"name": c.name, "sampler": c.sampler, "n": c.n, "seed": c.seed, "chunk": c.chunk, "roads": c.roads,
              "transient": c.transient, "fingerprint": fingerprint, "parameters": c.names, "record": c.record,
              "actuator": c.actuator}
    return BagPlan(tuple(fields) if fields else tuple(c.topics), fields, outputs, c.block_size, c.compression,
                   c.start_stamp, c.keep_bags, dict(c.channels), c.transient, record)


def plan_jobs(c: Campaign, X: np.ndarray, fingerprint: str, out: Path, upto: int,
              done: Mapping[tuple[int, int], str]) -> tuple[list[Job], list[tuple[int, int]]]:
    """The jobs of the runs with index < ``upto`` not in ``done``, and the (index, road) skipped as done."""
    plan = bag_plan(c, fingerprint)
    seeds = c.road_seeds()
    n_runs = X.shape[0]
    jobs: list[Job] = []
    skipped: list[tuple[int, int]] = []
    for road in range(c.roads):
        spec = c.spec(road)
        for ci, first in enumerate(range(0, n_runs, c.chunk)):
            if first >= upto:
                break
            last = min(first + c.chunk, n_runs)
            todo = []
            for i in range(first, min(last, upto)):
                (skipped if (i, road) in done else todo).append((i, road))
            if todo:
                jobs.append(Job(c.name, spec, road, seeds[road], ci, first, tuple(c.names), X[first:last],
                                tuple(i for i, _ in todo), c.chunk, str(c.vehicle_path()), str(out), plan))
    return jobs, skipped


def bag_finished(path: str | os.PathLike) -> bool:
    """True if the bag at ``path`` closed cleanly: its MCAP file ends with the footer magic and metadata.yaml is the
    final one (written at close, with a non-zero message count)."""
    p = Path(path)
    meta = p / "metadata.yaml"
    mcap = p / f"{p.name}_0.mcap"
    try:
        with open(mcap, "rb") as fh:
            fh.seek(-len(_MCAP_MAGIC), os.SEEK_END)
            if fh.read() != _MCAP_MAGIC:
                return False
        info = yaml.load(meta.read_text(encoding="utf-8"), Loader=safe_loader())
        return int(info["rosbag2_bagfile_information"]["message_count"]) > 0
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
        return False


def finished_runs(c: Campaign, out: Path) -> dict[tuple[int, int], str]:
    """(index, road) -> "row" / "failed", for every run a finished job holds whose kept bag (if kept) is intact."""
    from .collect import read_parts

    rows, fails = read_parts(out)
    done: dict[tuple[int, int], str] = {}
    for r in rows:
        i, road = int(r["index"]), int(r["road"])
        if c.kept(i) and not bag_finished(out / "runs" / run_id(i, road)):
            continue
        done[(i, road)] = "row"
    for f in fails:
        done[(int(f["index"]), int(f["road"]))] = "failed"
    return done
