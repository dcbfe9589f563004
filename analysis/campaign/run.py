"""Running a campaign: jobs of (chunk of design samples, road realisation) -> ``run_batch`` -> one bag per run
-> its metrics, read back from the bag; resumable, deterministic, on any :func:`~.executor.executor`.

Layout of the campaign directory::

    DIR/campaign.yaml     the resolved campaign (what was run; a resumed run must match its fingerprint)
    DIR/design.csv        run_id, index, road, road_seed and the sampled parameters (exact)
    DIR/runs/run_00042_r2/  the bag of sample 42 on road 2 (kept: keep_bags all, or index < K)
    DIR/parts/*.json      per job: the metrics rows its worker read from its bags, and its failures
    DIR/failures.csv      every failed run with its parameters and the error

The rooms: :mod:`.jobs` (typed job records, the plan, what is finished), :mod:`.execution` (one job simulated),
:mod:`.roundtrip` (its bags written and read back); this module runs a campaign over them.

Determinism: design samples are simulated in fixed chunks of ``chunk`` consecutive indices, one ``run_batch``
call per (chunk, road), so a run's result does not depend on which worker computed it or on what else ran.
Resuming: a job whose part file exists and whose kept bags all closed cleanly is not run again; any other job
runs again whole (its bags are rewritten with the same bytes). A sample that cannot run (``ParameterError``:
impossible geometry; ``SimulationError``: blow-up, located by the exception's ``set_index`` attribute) is taken
out of its chunk, its slot refilled with a valid set of the same chunk (the corner model is element-wise, so the
others do not change), and reported.
"""
from __future__ import annotations

import json
import os
import socket
import sys
import time
from collections.abc import Callable
from concurrent.futures import as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .design import design_matrix, write_csv, write_design
from .execution import simulate_job
from .executor import executor, keep_heap
from .jobs import Failure, Job, JobReport, finished_runs, plan_jobs
from .roundtrip import round_trip
from .spec import Campaign, CampaignError, check_output_dir, run_id

__all__ = ["CampaignResult", "run_campaign", "run_job"]


def run_job(job: Job) -> JobReport:
    """Simulate one (chunk, road), write its bags, read each back for its metrics, delete the bags not kept
    (top-level, so process pools and Dask can ship it)."""
    keep_heap()  # per-bag buffers reused, not page-faulted in again (see keep_heap)
    t0 = time.perf_counter()
    sim = simulate_job(job)
    t1 = time.perf_counter()
    trip = round_trip(job, sim)
    return JobReport(job.chunk_index, job.road, trip.rows, list(sim.failures), t1 - t0, trip.write_s,
                     trip.metrics_s, int(sim.batch.t.size) if sim.batch is not None else 0,
                     f"{socket.gethostname()}:{os.getpid()}", trip.bag_bytes)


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


def run_campaign(c: Campaign, out_dir: str | os.PathLike, *, workers: int | None = None,
                 scheduler: Any = None, limit: int | None = None, progress: bool = True,
                 log: Callable[[str], None] | None = None, run_into_limits: bool = False) -> CampaignResult:
    """Run (or resume) campaign ``c`` into ``out_dir`` (see the module doc).

    ``workers``: local processes (default: every core; 0: in this process); ``scheduler``: a Dask scheduler
    address (or a ``distributed.Client``) instead of the local pool; ``limit``: only design samples with index <
    limit, on every road (to split a campaign or to test resuming); ``progress``: a bar on stderr (or lines); ``log``:
    console lines (stderr). Failures are written to ``out_dir/failures.csv`` and logged; they never stop the
    campaign. Before anything runs, every road's test is checked against the rig's limits
    (:func:`preflight_roads`; ``run_into_limits`` lets a breaching road run, stated in the log).
    """
    log = log or (lambda s: print(s, file=sys.stderr))
    t_start = time.perf_counter()
    preflight_roads(c, run_into_limits, log)
    out = Path(out_dir)
    X = design_matrix(c)
    fp = _prepare_dir(c, out, X)
    n_runs = X.shape[0]
    upto = n_runs if limit is None else max(0, min(int(limit), n_runs))
    jobs, skipped = plan_jobs(c, X, fp, out, upto, finished_runs(c, out))
    bar = None
    if progress:  # tqdm on a terminal, a line per 10 % in a log
        from ..progress import bar as progress_bar

        bar = progress_bar(upto * c.roads, len(skipped), c.name, "run")
    try:
        reports = _run_jobs(jobs, out, c.name, workers, scheduler, log, bar.update if bar is not None else None)
    finally:
        if bar is not None:
            bar.close()
    failures = _write_failures(c, out)
    written = sorted(((int(r["index"]), int(r["road"])) for rep in reports for r in rep.rows),
                     key=lambda x: (x[1], x[0]))
    return CampaignResult(out, n_runs * c.roads, written, skipped, [f for f in failures if f.index < upto],
                          len(reports), time.perf_counter() - t_start, sum(r.simulate_s for r in reports),
                          sum(r.write_s for r in reports), sum(r.metrics_s for r in reports),
                          sum(r.bag_bytes for r in reports), {r.worker for r in reports})


def preflight_roads(c: Campaign, run_into_limits: bool, log: Callable[[str], None]) -> None:
    """Each road's test (the design varies the vehicle, not the rig's command) through the pre-flight check;
    a breach raises :class:`CampaignError` naming the road, unless ``run_into_limits``."""
    from rig_sim.model.params import load_vehicle
    from rig_sim.rig import preflight

    veh = load_vehicle(c.vehicle_path())
    for road in range(c.roads):
        try:
            preflight.gate(c.spec(road), veh, run_into_limits, lambda m, r=road: log(f"{c.name}: road {r}: {m}"))
        except preflight.PreflightError as exc:
            raise CampaignError(f"{c.name}: road {road}: {exc}") from None


def _run_jobs(jobs: list[Job], out: Path, name: str, workers: int | None, scheduler: Any,
              log: Callable[[str], None], advance: Callable[[int], Any] | None) -> list[JobReport]:
    """Run ``jobs`` on the executor; each report's part file is written (atomically) as it arrives."""
    reports: list[JobReport] = []
    if not jobs:
        return reports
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
                log(f"{name}: run {run_id(fl.index, fl.road)} failed ({fl.error}): {fl.message}; parameters "
                    + ", ".join(f"{k}={v:.6g}" for k, v in fl.params.items()))
            if advance is not None:
                advance(len(job.write))
    return reports


def _write_failures(c: Campaign, out: Path) -> list[Failure]:
    """Every failure of the part files (this call's and earlier ones'), sorted by (road, index), as failures.csv."""
    from .collect import read_parts

    _rows, fails = read_parts(out)
    failures = sorted((Failure(int(f["index"]), int(f["road"]), f["error"], f["message"], f["params"])
                       for f in fails), key=lambda f: (f.road, f.index))
    write_csv(out / "failures.csv", ["run_id", "index", "road", "error", "message", *c.names],
              ([run_id(f.index, f.road), f.index, f.road, f.error, f.message, *[f.params[k] for k in c.names]]
               for f in failures))
    return failures
