"""The bag round trip of a simulated job: each run's bag written (kept: ``DIR/runs``, else a scratch directory),
read back for its metrics (the metrics come from the bag, never from the engine's arrays), the scratch deleted."""

from __future__ import annotations

import dataclasses
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .collect import read_run
from .execution import Simulated
from .jobs import Job
from .spec import CAMPAIGN_RECORD, SAMPLE_RECORD, run_id

if TYPE_CHECKING:
    from rig_sim.engine.run import BatchResult, RunResult
    from rig_sim.engine.sensors import SensorModel

__all__ = ["RoundTrip", "lean", "round_trip", "run_of", "scratch_root"]


@dataclass(frozen=True)
class RoundTrip:
    """The metrics rows of a job's bags, wall times [s] of writing and of reading back + metrics, bytes written."""

    rows: list[dict[str, Any]]
    write_s: float
    metrics_s: float
    bag_bytes: int


def run_of(batch: BatchResult, j: int, spec, fields: Mapping[str, frozenset[str]],
           sens: SensorModel | None = None) -> RunResult:
    """Run j of the engine's batch result as the per-run result the bag writer takes: the engine's own conversion
    (``BatchResult.run_result``; ``sens``: the job's sensor model, reused). ``fields`` (record: metrics): only those
    fields carry samples, every other per-sample field is written empty (not recorded) -- in corner mode no
    copies of the one corner into the other three."""
    from rig_sim import topics as T

    res = batch.run_result(j, spec, sensor_model=sens, sensors=not fields or T.SENSORS in fields)
    if fields:
        res = lean(res, fields)
    return res


def lean(res: RunResult, fields: Mapping[str, frozenset[str]]) -> RunResult:
    """A copy of ``res`` whose per-sample fields not in ``fields`` are empty arrays (not recorded)."""
    from rig_sim import topics as T
    from rig_sim.layout import CORNERS

    empty = np.empty(0)
    sf = fields.get(T.SENSORS, frozenset()) | {"acc_strut_fl"}
    sensors = {k: (v if k in sf else empty) for k, v in res.sensors.items()} if T.SENSORS in fields else {}
    state_f = fields.get(T.STATE, frozenset())
    susp: dict[str, Any] = {"heave": res.suspension["heave"], "pitch": empty, "roll": empty}
    for cn in CORNERS:
        src = res.suspension[cn]
        susp[cn] = {k: (v if (k == "geometry_model" or f"{cn}.{k}" in state_f) else empty) for k, v in src.items()}
    return dataclasses.replace(res, sensors=sensors, suspension=susp)


def scratch_root(out: Path) -> Path:
    """Where the bags that are not kept live between writing and reading back: ``$RIG_SIM_SCRATCH``, else
    ``/dev/shm`` (RAM: no disk metadata cost per bag, which is a few ms per unlink on a disk), else
    ``DIR/scratch``."""
    for cand in (os.environ.get("RIG_SIM_SCRATCH"), "/dev/shm"):
        if cand and os.path.isdir(cand) and os.access(cand, os.W_OK):
            return Path(cand)
    (out / "scratch").mkdir(parents=True, exist_ok=True)
    return out / "scratch"


def round_trip(job: Job, sim: Simulated) -> RoundTrip:
    """Write each valid run's bag, read it back for its metrics, delete the bags not kept."""
    runs = Path(job.out_dir) / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix="rig_sim_campaign_", dir=scratch_root(Path(job.out_dir))))
    try:
        return _write_and_read(job, sim, runs, scratch)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _write_and_read(job: Job, sim: Simulated, runs: Path, scratch: Path) -> RoundTrip:
    from rig_sim.engine.sensors import SensorModel
    from rig_sim.recording import write_run_bag

    plan = job.bag
    spec0 = job.spec
    sens = SensorModel.from_rig(spec0.rig(), spec0.seed, spec0.sample_period)
    rows: list[dict[str, Any]] = []
    write_s = metrics_s = 0.0
    nbytes = 0
    for idx in job.write:
        j = idx - job.first
        if sim.batch is None or not sim.valid[j]:
            continue
        rid = run_id(idx, job.road)
        ta = time.perf_counter()
        spec = dataclasses.replace(spec0, test_id=f"{job.campaign}/{rid}")
        res = run_of(sim.batch, j, spec, plan.fields, sens)
        sample_rec = {"run_id": rid, "index": idx, "road": job.road, "road_seed": job.road_seed,
                      "campaign": job.campaign, **{nm: float(v) for nm, v in zip(job.names, job.X[j])}}
        kept = plan.kept(idx)
        path = write_run_bag(res, (runs if kept else scratch) / rid, plan.start_stamp, plan.block_size,
                             include=list(plan.topics), overwrite=True, compression=plan.compression,
                             metadata={SAMPLE_RECORD: sample_rec, CAMPAIGN_RECORD: dict(plan.campaign_record)})
        tb = time.perf_counter()
        nbytes += sum(f.stat().st_size for f in Path(path).iterdir())
        r = read_run(Path(path), plan.channels, plan.transient)
        for w in r.pop("warnings", []):
            print(f"metrics: {path}: {w}", file=sys.stderr)
        rows.append(r)
        if not kept:
            shutil.rmtree(path)
        write_s += tb - ta
        metrics_s += time.perf_counter() - tb
    return RoundTrip(rows, write_s, metrics_s, nbytes)
