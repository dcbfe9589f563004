"""Metrics from the bags: one bag -> one metrics row (:func:`read_run`, the reader only), a campaign directory ->
``metrics.csv`` (:func:`collect_metrics`).

In a campaign the workers read each bag back right after writing it (so ``keep_bags: K`` can delete it after)
and hand the rows to the driver, which stores them per job under ``DIR/parts/``; ``collect_metrics`` merges those
parts. ``from_bags=True`` (or a directory without parts, e.g. a real rig's recordings with ``--params``) reads
every bag under ``DIR/runs`` instead, on the same :func:`~analysis.campaign.executor.executor`.
"""

from __future__ import annotations

import csv
import json
import os
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rig_sim import topics as T

from ..metrics import metrics_row
from .design import write_csv
from .executor import executor, keep_heap
from .spec import CAMPAIGN_RECORD, DEFAULT_CHANNELS, SAMPLE_RECORD, Campaign, CampaignError

__all__ = ["MetricsResult", "collect_metrics", "load_dir_campaign", "read_metrics_csv", "read_run"]

#: metrics.csv columns before the parameters
LEAD_COLUMNS = ("run_id", "index", "road", "status", "samples")


def _num(s: str) -> Any:
    try:
        return json.loads(s)
    except (TypeError, ValueError):
        return s


def read_run(path: Path, channels: Mapping[str, tuple[str, str]], transient: float | None,
             extra: Mapping[str, tuple[str, str]] | None = None) -> dict[str, Any]:
    """One bag -> {"run_id", "index", "road", "status", "samples", "params", "metrics", "warnings"} (reader only).

    ``transient`` [s]: analysis window start after t[0]; None: the bag's rig_sim.campaign record, else the test's
    start_delay. ``extra``: further (topic, field) to return as arrays under "streams" (with "t").
    """
    from ..reader import open_bag

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with open_bag(path, strict=True) as bag:  # strict: a truncated file (unfinished chunk) is an error
            meta = bag.metadata
            sample = {k: _num(v) for k, v in meta.get(SAMPLE_RECORD, {}).items()}
            camp = {k: _num(v) for k, v in meta.get(CAMPAIGN_RECORD, {}).items()}
            wanted = {**channels, **(extra or {})}
            topics = sorted({t for t, _ in wanted.values() if t in bag.topics})
            status_topic = T.STATUS if T.STATUS in bag.topics else None
            streams = bag.read_many(topics + ([status_topic] if status_topic else []))  # one pass over the file
            status = streams.pop(status_topic, None) if status_topic else None
            status_final = str(status.fields["state_name"][-1]) if status is not None and len(status) else None
            need_desc = transient is None and not meta.get(CAMPAIGN_RECORD, {}).get("transient")
            desc = (bag.test_description() or {}) if need_desc else {}
    if not streams:
        raise ValueError(f"{path}: none of the metric topics {sorted({t for t, _ in channels.values()})}")
    ref = next(iter(streams.values()))
    t = ref.t
    chans = {}
    for k, (topic, fld) in channels.items():
        s = streams.get(topic)
        if s is not None and fld in s.fields:
            if s.t.shape != t.shape or not np.array_equal(s.t, t):
                raise ValueError(f"{path}: {topic} is not sampled like {ref.topic}")
            chans[k] = s.fields[fld]
    if transient is None:
        transient = float(camp.get("transient", desc.get("start_delay", 0.0) or 0.0))
    row = metrics_row(chans, t, float(transient))
    names = camp.get("parameters") or [k for k in sample if k not in ("run_id", "index", "campaign", "road",
                                                                       "road_seed")]
    out = {"run_id": sample.get("run_id", path.name), "index": sample.get("index", ""),
           "road": sample.get("road", ""), "status": status_final or "", "samples": int(t.size),
           "params": {k: float(sample[k]) for k in names if k in sample}, "metrics": row,
           "warnings": [str(w.message) for w in caught]}
    if extra:
        out["streams"] = {"t": t, **{k: streams[tp].fields[f] for k, (tp, f) in extra.items()
                                     if tp in streams and f in streams[tp].fields}}
    return out


def read_many(paths: list[str], channels: dict, transient: float | None) -> list[tuple[str, dict | None, str]]:
    """:func:`read_run` over ``paths``; a bag that cannot be read gives (path, None, error) (top-level: picklable)."""
    keep_heap()
    out = []
    for p in paths:
        try:
            out.append((p, read_run(Path(p), channels, transient), ""))
        except Exception as exc:  # a corrupt bag: report it, go on with the rest
            out.append((p, None, f"{type(exc).__name__}: {exc}"))
    return out


@dataclass
class MetricsResult:
    """Rows (sorted by road, index, run id), bags that could not be read (path, error), output files."""

    rows: list[dict[str, Any]]
    errors: list[tuple[str, str]]
    csv_path: Path
    parquet_path: Path | None
    param_names: list[str]
    metric_names: list[str]
    wall_s: float = 0.0


def load_dir_campaign(d: Path) -> Campaign | None:
    """The resolved campaign of a campaign directory (DIR/campaign.yaml), or None."""
    p = Path(d) / "campaign.yaml"
    if not p.exists():
        return None
    try:
        raw = yaml.safe_load(p.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise CampaignError(f"{p}: cannot read the resolved campaign: {exc}") from None
    c = Campaign.from_dict({k: v for k, v in raw.items() if k != "fingerprint"}, str(p))
    src = Path(d) / "campaign_source.yaml"
    c.text = src.read_text(encoding="utf-8") if src.exists() else p.read_text(encoding="utf-8")
    return c


def _read_params_csv(path: Path) -> dict[str, dict[str, float]]:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    if not rows or "run_id" not in rows[0]:
        raise CampaignError(f"{path}: a run-parameter CSV needs a run_id column")
    return {r["run_id"]: {k: float(v) for k, v in r.items() if k not in ("run_id", "index") and v not in ("", None)}
            for r in rows}


def read_parts(out: Path) -> tuple[list[dict], list[dict]]:
    """Rows and failures the campaign workers computed (DIR/parts/*.json), each (index, road) once."""
    rows: dict[tuple, dict] = {}
    fails: dict[tuple, dict] = {}
    pdir = out / "parts"
    if pdir.is_dir():
        for p in sorted(pdir.glob("*.json")):
            doc = json.loads(p.read_text(encoding="utf-8"))
            for r in doc.get("rows", []):
                rows[(r["index"], r["road"])] = r
            for f in doc.get("failures", []):
                fails[(f["index"], f["road"])] = f
    return list(rows.values()), [f for k, f in fails.items() if k not in rows]


def collect_metrics(out_dir: str | os.PathLike, params_csv: str | os.PathLike | None = None, *,
                    workers: int | None = None, scheduler: Any = None, transient: float | None = None,
                    progress: bool = True, from_bags: bool = False,
                    log: Callable[[str], None] | None = None) -> MetricsResult:
    """Write ``out_dir/metrics.csv`` (+ ``metrics.parquet`` with pyarrow) from the campaign's bags.

    One row per run: run_id, index, road, status, samples, the sample parameters (from the bag's rig_sim.sample
    record; ``params_csv`` -- run_id plus parameter columns -- for bags without it, e.g. real rig recordings),
    the metrics of ``analysis.metrics.metrics_row`` over the analysis window. Rows come from the workers' parts
    (computed from each bag right after it was written) unless ``from_bags``, ``params_csv`` or ``transient`` ask
    for a fresh read of the bags under ``out_dir/runs``. Failed samples get a row with status ``failed`` and empty
    metrics, so nothing disappears. A bag that cannot be read is logged by name, listed in
    ``metrics_errors.csv`` and left out.
    """
    log = log or (lambda s: print(s, file=sys.stderr))
    t0 = time.perf_counter()
    out = Path(out_dir)
    if not out.is_dir():
        raise CampaignError(f"{out}: no such campaign directory")
    camp = load_dir_campaign(out)
    rows, failures = read_parts(out)
    errors: list[tuple[str, str]] = []
    if (from_bags or params_csv is not None or transient is not None) and camp is not None and rows \
            and camp.keep_bags != "all":
        raise CampaignError(f"{out}: the campaign kept only the bags of samples < {camp.keep_bags} (bag.keep_bags); "
                            "re-reading them would replace its metrics.csv with those runs only; run the campaign "
                            "with keep_bags: all to re-read every bag")
    if from_bags or params_csv is not None or transient is not None or not rows:
        if transient is None and camp is not None:
            transient = camp.transient
        rows, errors = _read_bags(out, camp.channels if camp else dict(DEFAULT_CHANNELS), transient, params_csv,
                                  workers, scheduler, progress, log)
        have = {(r["index"], r["road"]) for r in rows}
        failures = [f for f in failures if (f["index"], f["road"]) not in have]
        if not failures:
            failures = _failures_csv(out / "failures.csv")
    param_names = list(dict.fromkeys([*(camp.names if camp else []), *(k for r in rows for k in r["params"])]))
    for f in failures:
        rows.append({"run_id": f["run_id"], "index": int(f["index"]), "road": int(f["road"]), "status": "failed",
                     "samples": 0, "params": dict(f["params"]), "metrics": {},
                     "error": f"{f['error']}: {f['message']}"})

    def key(r: dict) -> tuple:
        ok = isinstance(r["index"], int)
        return (r["road"] if isinstance(r["road"], int) else 0, r["index"] if ok else 1 << 60, r["run_id"])

    rows.sort(key=key)
    metric_names = list(dict.fromkeys(k for r in rows for k in r["metrics"]))  # first-seen order
    header = [*LEAD_COLUMNS, *param_names, *metric_names]

    def values(r: dict, missing: Any) -> list:
        return [r["run_id"], r["index"], r["road"], r["status"], r["samples"],
                *[r["params"].get(k, missing) for k in param_names], *[r["metrics"].get(k, missing)
                                                                       for k in metric_names]]

    write_csv(out / "metrics.csv", header, (values(r, "") for r in rows))
    write_csv(out / "metrics_errors.csv", ["bag", "error"], errors)
    pq = _write_parquet(out / "metrics.parquet", header, (values(r, None) for r in rows))
    return MetricsResult(rows, errors, out / "metrics.csv", pq, param_names, metric_names, time.perf_counter() - t0)


def _read_bags(out: Path, channels: Mapping[str, tuple[str, str]], transient: float | None,
               params_csv: str | os.PathLike | None, workers: int | None, scheduler: Any, progress: bool,
               log: Callable[[str], None]) -> tuple[list[dict], list[tuple[str, str]]]:
    """Metrics rows of every bag under ``out/runs`` (in groups of 16 on the executor) and the unreadable bags."""
    runs = out / "runs"
    if not runs.is_dir():
        raise CampaignError(f"{out}: no runs/ folder and no campaign parts (run the campaign first)")
    paths = sorted(str(p) for p in runs.iterdir() if p.is_dir())
    ext = _read_params_csv(Path(params_csv)) if params_csv else {}
    groups = [paths[i:i + 16] for i in range(0, len(paths), 16)]
    bar = None
    if progress:  # tqdm on a terminal, a line per 10 % in a log
        from ..progress import bar as progress_bar

        bar = progress_bar(len(paths), 0, "metrics", "bag")
    results: list[tuple[str, dict | None, str]] = []
    nw = 0 if len(groups) <= 1 else workers
    with executor(nw, scheduler) as ex:
        for f in as_completed([ex.submit(read_many, g, channels, transient) for g in groups]):
            part = f.result()
            results.extend(part)
            if bar is not None:
                bar.update(len(part))
    if bar is not None:
        bar.close()
    rows: list[dict] = []
    errors: list[tuple[str, str]] = []
    for p, r, err in sorted(results, key=lambda x: x[0]):
        if r is None:
            log(f"metrics: cannot read bag {p}: {err}")
            errors.append((p, err))
            continue
        for w in r.get("warnings", []):
            log(f"metrics: {p}: {w}")
        if r["run_id"] in ext:
            r["params"] = {**ext[r["run_id"]], **r["params"]}
        rows.append(r)
    return rows, errors


def _failures_csv(fcsv: Path) -> list[dict]:
    """The failed runs listed in a campaign's failures.csv (none if there is no such file)."""
    if not fcsv.exists():
        return []
    with open(fcsv, newline="", encoding="utf-8") as fh:
        return [{"run_id": f["run_id"], "index": int(f["index"]), "road": int(f.get("road") or 0),
                 "error": f["error"], "message": f["message"],
                 "params": {k: float(v) for k, v in f.items()
                            if k not in ("run_id", "index", "road", "error", "message") and v}}
                for f in csv.DictReader(fh)]


def _write_parquet(path: Path, header: list[str], rows: Iterable[list]) -> Path | None:
    """The metrics table as Parquet if pyarrow is installed (else None: the CSV is the table)."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq_mod
    except ImportError:
        return None
    cols: dict[str, list] = {h: [] for h in header}
    for r in rows:
        for h, v in zip(header, r):
            cols[h].append(v)
    pq_mod.write_table(pa.table(cols), path)
    return path


def read_metrics_csv(path: str | os.PathLike) -> tuple[list[str], dict[str, np.ndarray], list[str]]:
    """metrics.csv -> (header, numeric columns as float arrays (empty -> NaN), run ids)."""
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise CampaignError(f"{path}: no metrics.csv (run `python -m analysis metrics DIR` first)") from None
    if not rows:
        raise CampaignError(f"{path}: empty metrics.csv")
    header, body = rows[0], rows[1:]
    cols: dict[str, np.ndarray] = {}
    for j, h in enumerate(header):
        if h in ("run_id", "status"):
            continue
        cols[h] = np.array([float(r[j]) if r[j] != "" else np.nan for r in body])
    return header, cols, [r[0] for r in body]
