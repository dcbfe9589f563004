"""Running a campaign: jobs of (chunk of design samples, road realisation) -> ``run_batch`` -> one bag per run
-> its metrics, read back from the bag; resumable, deterministic, on any :func:`~.executor.executor`.

Layout of the campaign directory::

    DIR/campaign.yaml     the resolved campaign (what was run; a resumed run must match its fingerprint)
    DIR/design.csv        run_id, index, road, road_seed and the sampled parameters (exact)
    DIR/runs/run_00042_r2/  the bag of sample 42 on road 2 (kept: keep_bags all, or index < K)
    DIR/parts/*.json      per job: the metrics rows its worker read from its bags, and its failures
    DIR/failures.csv      every failed run with its parameters and the error

Determinism: design samples are simulated in fixed chunks of ``chunk`` consecutive indices, one ``run_batch``
call per (chunk, road), so a run's result does not depend on which worker computed it or on what else ran.
Resuming: a job whose part file exists and whose kept bags all closed cleanly is not run again; any other job
runs again whole (its bags are rewritten with the same bytes). A sample that cannot run (``ParameterError``:
impossible geometry; ``SimulationError``: blow-up, located by the exception's ``set_index`` attribute) is taken
out of its chunk, its slot refilled with a valid set of the same chunk (the corner model is element-wise, so the
others do not change), and reported.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import json
import math
import os
import shutil
import socket
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .collect import read_run
from .design import write_csv, write_design
from .executor import executor, keep_heap
from .spec import CAMPAIGN_RECORD, SAMPLE_RECORD, Campaign, CampaignError, check_output_dir, run_id

__all__ = ["CampaignResult", "Failure", "Job", "JobReport", "bag_finished", "run_campaign", "run_job"]

_MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass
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


@dataclass
class Job:
    """What a worker needs for one (chunk, road) (small and picklable)."""

    campaign: dict[str, Any]
    vehicle_path: str
    fingerprint: str
    out_dir: str
    chunk_index: int
    road: int
    first: int
    X: np.ndarray  # (chunk rows, k) the chunk's full design rows
    write: list[int]  # absolute indices to run (unfinished and within the limit)

    @property
    def part_name(self) -> str:
        """File name of this job's part (chunk, road, first index run)."""
        return f"c{self.chunk_index:04d}_r{self.road}_i{min(self.write):05d}.json"


@dataclass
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


@functools.lru_cache(maxsize=4)
def _vehicle(path: str):
    from rig_sim.model.params import load_vehicle

    return load_vehicle(path)


def _corner(front, names: list[str], row: np.ndarray):
    vals = {}
    for nm, v in zip(names, row):
        vals[nm[:-4] if nm.endswith("_deg") else nm] = math.radians(float(v)) if nm.endswith("_deg") else float(v)
    return front.replace(**vals)  # validates


def _failed_set(exc: Exception) -> int | None:
    """The parameter-set index of a ``SimulationError`` from its attributes (never from its text)."""
    for name in ("set_index", "parameter_set", "index"):
        v = getattr(exc, name, None)
        if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
            return int(v)
    return None


def _run_batch_kwargs(run_batch: Callable, chunk: int, channels: tuple[str, ...] | None) -> dict[str, Any]:
    kw: dict[str, Any] = {"chunk": chunk}
    if channels is not None and "channels" in inspect.signature(run_batch).parameters:
        kw["channels"] = channels
    return kw


def _simulate(spec, items: list, vehicle, chunk: int, valid: list[bool], fail: Callable[[int, str, str], None],
              channels: tuple[str, ...] | None):
    """run_batch over the chunk's items; a blown-up set is marked failed, taken out, and the rest run again.

    The set is found from the exception's attribute; without it (an engine that does not say), by halving: the
    valid sets are run in halves until the failing one is alone (each set's result is independent of the others).
    """
    from rig_sim.engine import run as engine
    from rig_sim.errors import SimulationError

    def attempt(ok: list[bool]):
        good = [i for i, v in enumerate(ok) if v]
        filler = items[good[0]]
        batch = [it if v else filler for it, v in zip(items, ok)]
        return engine.run_batch(spec, batch, vehicle, **_run_batch_kwargs(engine.run_batch, chunk, channels))

    def locate(cands: list[int], exc: Exception) -> int | None:
        while len(cands) > 1:
            half = cands[: len(cands) // 2]
            try:
                attempt([i in half for i in range(len(items))])
                cands = cands[len(cands) // 2:]
            except SimulationError:
                cands = half
        return cands[0] if cands else None

    if "on_fault" in inspect.signature(engine.run_batch).parameters and any(valid):
        # the engine reports every blown-up set at once (BatchResult.faults, each a SimulationError with its
        # set_index); the other sets are unaffected (each set is integrated on its own)
        good = [i for i, v in enumerate(valid) if v]
        filler = items[good[0]]
        batch = engine.run_batch(spec, [it if v else filler for it, v in zip(items, valid)], vehicle,
                                 on_fault="keep", **_run_batch_kwargs(engine.run_batch, chunk, channels))
        for i, exc in sorted(getattr(batch, "faults", {}).items()):
            if valid[i]:
                fail(i, "SimulationError", str(exc))
                valid[i] = False
        return batch if any(valid) else None
    while True:
        good = [i for i, ok in enumerate(valid) if ok]
        if not good:
            return None
        try:
            return attempt(valid)
        except SimulationError as exc:
            bad = _failed_set(exc)
            if bad is None or not (0 <= bad < len(items)) or not valid[bad]:
                bad = locate(good, exc)
            if bad is None:
                return None
            fail(bad, "SimulationError", str(exc))
            valid[bad] = False


def _needed(c: Campaign) -> tuple[dict[str, set[str]], tuple[str, ...] | None]:
    """record: metrics -> ({topic: fields written}, engine outputs needed); full -> ({}, None)."""
    if c.record != "metrics":
        return {}, None
    from rig_sim import topics as T

    want: dict[str, set[str]] = {T.TEST: set(), T.STATUS: set()}
    for topic, fld in c.channels.values():
        want.setdefault(topic, set()).add(fld)
    outs = {"zs"}  # heave = zs carries the sample count of SuspensionState
    sensor_src = {"acc_strut_fl": "zs_ddot", "acc_strut_fr": "zs_ddot", "acc_shock_rl": "zs_ddot",
                  "acc_shock_rr": "zs_ddot", "acc_seat": "zs_ddot", "acc_cg": "zs_ddot", "acc_hub_fl": "zu_ddot",
                  "disp_strut_fl": "d", "disp_strut_fr": "d"}
    for topic, flds in want.items():
        for f in flds:
            if topic == T.SENSORS:
                outs.add(sensor_src.get(f, f))
            elif topic == T.STATE:
                outs.add(f.split(".")[-1])
    if T.SENSORS in want:
        outs.add("zs_ddot")  # acc_strut_fl carries the sample count of SensorFrame
    return want, tuple(sorted(outs))


def _as_run(batch, j: int, spec, want: dict[str, set[str]], sens=None):
    """Run j of the engine's batch result as the per-run result the bag writer takes: the engine's own conversion
    (``BatchResult.run_result``; ``sens``: the job's sensor model, reused). ``want`` (record: metrics): only those
    fields carry samples, every other per-sample field is written empty (not recorded) -- in corner mode no
    copies of the one corner into the other three."""
    res = batch.run_result(j, spec, sensor_model=sens, sensors=not want or "/suspension/sensors" in want)
    if want:
        res = _lean(res, want)
    return res


def _lean(res, want: dict[str, set[str]]):
    """A copy of ``res`` whose per-sample fields not in ``want`` are empty arrays (not recorded)."""
    from rig_sim import topics as T

    empty = np.empty(0)
    sf = want.get(T.SENSORS, set()) | {"acc_strut_fl"}
    sensors = {k: (v if k in sf else empty) for k, v in res.sensors.items()} if T.SENSORS in want else {}
    state_f = want.get(T.STATE, set())
    susp: dict[str, Any] = {"heave": res.suspension["heave"], "pitch": empty, "roll": empty}
    for cn in ("fl", "fr", "rl", "rr"):
        src = res.suspension[cn]
        susp[cn] = {k: (v if (k == "geometry_model" or f"{cn}.{k}" in state_f) else empty) for k, v in src.items()}
    return dataclasses.replace(res, sensors=sensors, suspension=susp)


def run_job(job: Job) -> JobReport:
    """Simulate one (chunk, road), write its bags, read each back for its metrics, delete the bags not kept
    (top-level, so process pools and Dask can ship it)."""
    from rig_sim.errors import ParameterError
    from rig_sim.model.corner import MacphersonCorner

    keep_heap()  # per-bag buffers reused, not page-faulted in again (see keep_heap)
    c = Campaign.from_dict(job.campaign, here=Path(job.vehicle_path).parent)
    vehicle = _vehicle(job.vehicle_path)
    spec0 = c.spec(job.road)
    seed = c.road_seeds()[job.road]
    names = c.names
    rows = np.asarray(job.X, dtype=float)
    failures: dict[int, Failure] = {}

    def params_of(j: int) -> dict[str, float]:
        return {nm: float(v) for nm, v in zip(names, rows[j])}

    def fail(j: int, err: str, msg: str) -> None:
        failures.setdefault(job.first + j, Failure(job.first + j, job.road, err, msg, params_of(j)))

    t0 = time.perf_counter()
    items: list = []
    valid: list[bool] = []
    for j in range(rows.shape[0]):
        try:
            p = _corner(vehicle.front, names, rows[j])
            MacphersonCorner(p, vehicle.kinematics)
            items.append(p)
            valid.append(True)
        except (ParameterError, ValueError) as exc:
            items.append(None)
            valid.append(False)
            fail(j, type(exc).__name__, str(exc))
    want, outs = _needed(c)
    batch = _simulate(spec0, items, vehicle, c.chunk, valid, fail, outs)
    t1 = time.perf_counter()
    runs = Path(job.out_dir) / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    topics = list(want) if want else c.topics
    campaign_rec = {"name": c.name, "sampler": c.sampler, "n": c.n, "seed": c.seed, "chunk": c.chunk,
                    "roads": c.roads, "transient": c.transient, "fingerprint": job.fingerprint, "parameters": names,
                    "record": c.record, "actuator": c.actuator}
    out_rows: list[dict[str, Any]] = []
    timings = [0.0, 0.0, 0]  # write [s], read back + metrics [s], bytes written
    scratch = Path(tempfile.mkdtemp(prefix="rig_sim_campaign_", dir=_scratch_root(Path(job.out_dir))))
    try:
        _write_and_read(c, job, spec0, seed, names, rows, valid, batch, want, topics, campaign_rec, runs, scratch,
                        out_rows, timings)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    write_s, metrics_s, nbytes = timings
    return JobReport(job.chunk_index, job.road, out_rows, [failures[k] for k in sorted(failures)], t1 - t0, write_s,
                     metrics_s, int(batch.t.size) if batch is not None else 0,
                     f"{socket.gethostname()}:{os.getpid()}", nbytes)


def _scratch_root(out: Path) -> Path:
    """Where the bags that are not kept live between writing and reading back: ``$RIG_SIM_SCRATCH``, else
    ``/dev/shm`` (RAM: no disk metadata cost per bag; measured 4 ms per unlink on this machine's disk), else
    ``DIR/scratch``."""
    for cand in (os.environ.get("RIG_SIM_SCRATCH"), "/dev/shm"):
        if cand and os.path.isdir(cand) and os.access(cand, os.W_OK):
            return Path(cand)
    (out / "scratch").mkdir(parents=True, exist_ok=True)
    return out / "scratch"


def _write_and_read(c: Campaign, job: Job, spec0, seed: int, names: list[str], rows: np.ndarray, valid: list[bool],
                    batch, want, topics, campaign_rec, runs: Path, scratch: Path, out_rows: list, timings: list
                    ) -> None:
    """Write each run's bag (kept: DIR/runs, else scratch), read it back for its metrics, delete the scratch."""
    from rig_sim.recording import write_run_bag
    from rig_sim.engine.sensors import SensorModel

    sens = SensorModel.from_rig(spec0.rig(), spec0.seed, spec0.sample_period)
    for idx in job.write:
        j = idx - job.first
        if not valid[j] or batch is None:
            continue
        rid = run_id(idx, job.road)
        ta = time.perf_counter()
        spec = dataclasses.replace(spec0, test_id=f"{c.name}/{rid}")
        res = _as_run(batch, j, spec, want, sens)
        sample_rec = {"run_id": rid, "index": idx, "road": job.road, "road_seed": seed, "campaign": c.name,
                      **{nm: float(v) for nm, v in zip(names, rows[j])}}
        kept = c.kept(idx)
        path = write_run_bag(res, (runs if kept else scratch) / rid, c.start_stamp, c.block_size, include=topics,
                             metadata={SAMPLE_RECORD: sample_rec, CAMPAIGN_RECORD: campaign_rec}, overwrite=True,
                             compression=c.compression)
        tb = time.perf_counter()
        timings[2] += sum(f.stat().st_size for f in Path(path).iterdir())
        r = read_run(Path(path), c.channels, c.transient)
        for w in r.pop("warnings", []):
            print(f"metrics: {path}: {w}", file=sys.stderr)
        out_rows.append(r)
        if not kept:
            shutil.rmtree(path)
        timings[0] += tb - ta
        timings[1] += time.perf_counter() - tb


# ----------------------------------------------------------------------------------------------------------------------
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
        info = yaml.load(meta.read_text(encoding="utf-8"), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
        return int(info["rosbag2_bagfile_information"]["message_count"]) > 0
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
        return False


@dataclass
class CampaignResult:
    """Outcome of :func:`run_campaign`: counts, failures (sorted by road, index) and timings [s]."""

    out_dir: Path
    n_runs: int
    written: list[tuple[int, int]]  # (index, road) run in this call
    skipped: list[tuple[int, int]]  # (index, road) already finished
    failures: list[Failure]
    jobs_run: int
    wall_s: float
    simulate_s: float
    write_s: float
    metrics_s: float = 0.0
    bag_bytes: int = 0
    workers: set[str] = field(default_factory=set)

    @property
    def chunks_run(self) -> int:
        """Jobs (chunk, road) simulated in this call."""
        return self.jobs_run

    def summary(self) -> str:
        """One line for the console."""
        return (f"{self.out_dir}: {self.n_runs} runs in the design x roads; {len(self.written)} written, "
                f"{len(self.skipped)} already finished, {len(self.failures)} failed; {self.jobs_run} jobs in "
                f"{self.wall_s:.1f} s wall (summed over {len(self.workers)} workers: simulate {self.simulate_s:.1f} s, "
                f"write bags {self.write_s:.1f} s, read back + metrics {self.metrics_s:.1f} s; "
                f"{self.bag_bytes / 1e6:.0f} MB of bags written)")


def _prepare_dir(c: Campaign, out: Path, X: np.ndarray) -> str:
    fp = c.fingerprint()
    check_output_dir(out)
    cy = out / "campaign.yaml"
    doc = {**c.to_dict(), "fingerprint": fp}
    if cy.exists():
        old = yaml.safe_load(cy.read_text(encoding="utf-8")) or {}
        if old.get("fingerprint") != fp:
            raise CampaignError(f"{out} holds another campaign (fingerprint {old.get('fingerprint')} != {fp}: "
                                "different design, roads, test, vehicle or bag layout); use a new directory")
    cy.write_text("# resolved campaign (written by python -m analysis campaign)\n"
                  + yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    if c.text:
        (out / "campaign_source.yaml").write_text(c.text, encoding="utf-8")
    write_design(c, out, X)
    (out / "parts").mkdir(exist_ok=True)
    return fp


def _done(c: Campaign, out: Path) -> dict[tuple[int, int], str]:
    """(index, road) -> part file, for every run a finished job holds whose kept bag (if kept) is intact."""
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


def run_campaign(c: Campaign, out_dir: str | os.PathLike, *, workers: int | None = None,
                 scheduler: Any = None, limit: int | None = None, progress: bool = True,
                 log: Callable[[str], None] | None = None) -> CampaignResult:
    """Run (or resume) campaign ``c`` into ``out_dir`` (see the module doc).

    ``workers``: local processes (default: every core; 0: in this process); ``scheduler``: a Dask scheduler
    address (or a ``distributed.Client``) instead of the local pool; ``limit``: only design samples with index <
    limit, on every road (to split a campaign or to test resuming); ``progress``: tqdm bar on stderr; ``log``:
    console lines (stderr). Failures are written to ``out_dir/failures.csv`` and logged; they never stop the
    campaign.
    """
    log = log or (lambda s: print(s, file=sys.stderr))
    t_start = time.perf_counter()
    out = Path(out_dir)
    X = c.design()
    fp = _prepare_dir(c, out, X)
    n_runs = X.shape[0]
    upto = n_runs if limit is None else max(0, min(int(limit), n_runs))
    done = _done(c, out)
    jobs: list[Job] = []
    skipped: list[tuple[int, int]] = []
    cdict = c.to_dict()
    for road in range(c.roads):
        for ci, first in enumerate(range(0, n_runs, c.chunk)):
            if first >= upto:
                break
            last = min(first + c.chunk, n_runs)
            todo = []
            for i in range(first, min(last, upto)):
                (skipped if (i, road) in done else todo).append((i, road))
            if todo:
                jobs.append(Job(cdict, str(c.vehicle_path()), fp, str(out), ci, road, first, X[first:last],
                                [i for i, _ in todo]))
    reports: list[JobReport] = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=upto * c.roads, initial=len(skipped), unit="run", desc=c.name, file=sys.stderr,
                   smoothing=0)
    if jobs:
        with executor(workers, scheduler) as ex:
            futs = {ex.submit(run_job, j): j for j in jobs}
            for f in as_completed(futs):
                job = futs[f]
                r = f.result()
                reports.append(r)
                part = {"rows": r.rows, "failures": [fl.to_dict() for fl in r.failures]}
                tmp = out / "parts" / (job.part_name + ".tmp")
                tmp.write_text(json.dumps(part), encoding="utf-8")
                os.replace(tmp, out / "parts" / job.part_name)
                for fl in r.failures:
                    log(f"{c.name}: run {run_id(fl.index, fl.road)} failed ({fl.error}): {fl.message}; parameters "
                        + ", ".join(f"{k}={v:.6g}" for k, v in fl.params.items()))
                if bar is not None:
                    bar.update(len(job.write))
    if bar is not None:
        bar.close()
    from .collect import read_parts

    _rows, fails = read_parts(out)
    failures = sorted((Failure(int(f["index"]), int(f["road"]), f["error"], f["message"], f["params"])
                       for f in fails), key=lambda f: (f.road, f.index))
    write_csv(out / "failures.csv", ["run_id", "index", "road", "error", "message", *c.names],
              ([run_id(f.index, f.road), f.index, f.road, f.error, f.message, *[f.params[k] for k in c.names]]
               for f in failures))
    written = sorted(((int(r["index"]), int(r["road"])) for rep in reports for r in rep.rows),
                     key=lambda x: (x[1], x[0]))
    return CampaignResult(out, n_runs * c.roads, written, skipped, [f for f in failures if f.index < upto],
                          len(reports), time.perf_counter() - t_start, sum(r.simulate_s for r in reports),
                          sum(r.write_s for r in reports), sum(r.metrics_s for r in reports),
                          sum(r.bag_bytes for r in reports), {r.worker for r in reports})
