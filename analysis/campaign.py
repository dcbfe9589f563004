"""Monte Carlo campaigns of the corner model: design -> ``run_batch`` -> one bag per sample, resumable.

A campaign YAML (``config/campaigns/paper_table3.yaml``) names the vehicle, the parameters to vary with their
distributions, the sampler (``lhs``, ``sobol``, ``random`` from ``scipy.stats.qmc``, or ``saltelli`` through
:mod:`analysis.sobol`), N, the seed, the test (TestSpec fields), the analysis window and the bag layout.
:func:`run_campaign` writes::

    DIR/campaign.yaml     the resolved campaign (what was run; a resumed run must match it)
    DIR/design.csv        run_id, index and the sampled parameters (exact: shortest round-trip floats)
    DIR/runs/run_00042/   one rosbag2 MCAP bag per sample (metadata records rig_sim.sample, rig_sim.campaign)
    DIR/failures.csv      every failed sample with its parameters and the error

Determinism: samples are simulated in fixed chunks of ``chunk`` consecutive indices (chunk c holds indices
c*chunk .. c*chunk + chunk - 1), each one ``run_batch`` call of exactly that chunk, so a sample's result does not
depend on which worker (local process pool or Dask) computed it or on what else ran. Resuming: a sample whose bag
closed cleanly (MCAP footer present, final metadata.yaml with its message count) is skipped; a chunk with every
sample finished is not simulated at all. A sample that cannot run (``ParameterError``: impossible geometry;
``SimulationError``: blow-up) is taken out of its chunk (its slot recomputed with a valid set of the same chunk,
which does not change the others: the corner model is element-wise) and reported.

Metrics (:func:`collect_metrics`) read the bags back with :mod:`analysis.reader` only.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import functools
import hashlib
import json
import math
import os
import re
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy import stats as _st
from scipy.stats import qmc

from . import paper as P
from .metrics import metrics_row

__all__ = [
    "DEFAULT_CHANNELS",
    "Campaign",
    "CampaignError",
    "CampaignResult",
    "ChunkJob",
    "ChunkReport",
    "Distribution",
    "Failure",
    "MetricsResult",
    "bag_finished",
    "collect_metrics",
    "load_campaign",
    "read_metrics_csv",
    "run_campaign",
    "run_chunk",
    "run_id",
]

#: metric channel -> (topic, field) read from a run bag (corner mode: the FL corner; acc_zs is the FL strut-top
#: accelerometer, i.e. the corner's sprung mass; acc_seat the seat accelerometer).
DEFAULT_CHANNELS: dict[str, tuple[str, str]] = {
    "acc_zs": ("/suspension/sensors", "acc_strut_fl"),
    "theta_ddot": ("/suspension/state", "fl.theta_ddot"),
    "theta": ("/suspension/state", "fl.theta"),
    "d": ("/suspension/state", "fl.d"),
    "v": ("/suspension/state", "fl.v"),
    "acc_seat": ("/suspension/sensors", "acc_seat"),
}
#: Fig 7 panel key -> (topic, field)
TIME_HISTORY_CHANNELS: dict[str, tuple[str, str]] = {
    "zs": ("/suspension/state", "fl.zs"),
    "acc_zs": ("/suspension/sensors", "acc_strut_fl"),
    "acc_zu": ("/suspension/sensors", "acc_hub_fl"),
    "theta": ("/suspension/state", "fl.theta"),
    "theta_ddot": ("/suspension/state", "fl.theta_ddot"),
    "caster": ("/suspension/state", "fl.caster"),
    "kingpin": ("/suspension/state", "fl.kingpin"),
}
SAMPLERS = ("lhs", "sobol", "random", "saltelli")
DISTRIBUTIONS = ("uniform", "normal", "truncnormal", "loguniform")
SAMPLE_RECORD = "rig_sim.sample"
CAMPAIGN_RECORD = "rig_sim.campaign"
_MCAP_MAGIC = b"\x89MCAP0\r\n"
_PAPER_TO_FIELD = {"a": "A", "b": "B", "c": "C"}


class CampaignError(RuntimeError):
    """A campaign file or directory is invalid (names the file and the problem)."""


def run_id(index: int) -> str:
    """Run directory name of sample ``index`` (``run_00042``)."""
    return f"run_{index:05d}"


# ----------------------------------------------------------------------------------------------------------------------
# distributions and the design
# ----------------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Distribution:
    """One varied parameter: ``dist`` uniform (min, max), normal (mean, std), truncnormal (mean, std, min, max) or
    loguniform (min, max > 0); ``unit`` for labels. Values in the parameter's SI unit."""

    name: str
    dist: str = "uniform"
    min: float | None = None
    max: float | None = None
    mean: float | None = None
    std: float | None = None
    unit: str = ""

    @classmethod
    def from_dict(cls, name: str, d: Mapping[str, Any], where: str = "") -> Distribution:
        """From a campaign YAML entry; raise :class:`CampaignError` naming what is missing or invalid."""
        d = dict(d)
        kind = d.pop("dist", "uniform")
        unit = str(d.pop("unit", ""))
        allowed = {"min", "max", "mean", "std"}
        extra = set(d) - allowed
        if extra:
            raise CampaignError(f"{where}parameter {name}: unknown keys {sorted(extra)} (allowed: dist, unit, "
                                f"{sorted(allowed)})")
        vals = {k: float(v) for k, v in d.items()}
        dist = cls(name, kind, vals.get("min"), vals.get("max"), vals.get("mean"), vals.get("std"), unit)
        dist.validate(where)
        return dist

    def validate(self, where: str = "") -> None:
        """Raise :class:`CampaignError` if the distribution is incomplete or impossible."""
        need = {"uniform": ("min", "max"), "loguniform": ("min", "max"), "normal": ("mean", "std"),
                "truncnormal": ("mean", "std", "min", "max")}
        if self.dist not in need:
            raise CampaignError(f"{where}parameter {self.name}: dist {self.dist!r}, allowed {list(DISTRIBUTIONS)}")
        missing = [k for k in need[self.dist] if getattr(self, k) is None]
        if missing:
            raise CampaignError(f"{where}parameter {self.name}: {self.dist} needs {missing}")
        if self.min is not None and self.max is not None and not self.max > self.min:
            raise CampaignError(f"{where}parameter {self.name}: max {self.max} must exceed min {self.min}")
        if self.std is not None and not self.std > 0:
            raise CampaignError(f"{where}parameter {self.name}: std {self.std} must be > 0")
        if self.dist == "loguniform" and not (self.min or 0) > 0:
            raise CampaignError(f"{where}parameter {self.name}: loguniform needs min > 0")

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Unit-interval sample ``u`` -> parameter values (inverse CDF)."""
        u = np.asarray(u, dtype=float)
        if self.dist == "uniform":
            return self.min + (self.max - self.min) * u
        if self.dist == "loguniform":
            return np.exp(np.log(self.min) + (np.log(self.max) - np.log(self.min)) * u)
        if self.dist == "normal":
            return _st.norm.ppf(u, loc=self.mean, scale=self.std)
        a, b = (self.min - self.mean) / self.std, (self.max - self.mean) / self.std
        return _st.truncnorm.ppf(u, a, b, loc=self.mean, scale=self.std)

    @property
    def bounds(self) -> tuple[float, float]:
        """(min, max); for a normal distribution mean -/+ 3 std (used only for labels)."""
        if self.min is not None and self.max is not None:
            return float(self.min), float(self.max)
        return float(self.mean - 3 * self.std), float(self.mean + 3 * self.std)

    def to_dict(self) -> dict[str, Any]:
        """The YAML entry."""
        d: dict[str, Any] = {"dist": self.dist}
        for k in ("min", "max", "mean", "std"):
            if getattr(self, k) is not None:
                d[k] = getattr(self, k)
        if self.unit:
            d["unit"] = self.unit
        return d


def default_parameters() -> dict[str, Distribution]:
    """Uniform over the paper's Table 3 (``analysis.paper.TABLE3``), with CornerParams names (a, b, c -> A, B, C)."""
    return {_PAPER_TO_FIELD.get(k, k): Distribution(_PAPER_TO_FIELD.get(k, k), "uniform", lo, hi,
                                                    unit=P.TABLE3_UNITS[k]) for k, (lo, hi) in P.TABLE3.items()}


def unit_design(sampler: str, n: int, k: int, seed: int) -> np.ndarray:
    """(n, k) points in [0, 1)^k: ``lhs`` (Latin hypercube), ``sobol`` (scrambled Sobol'; n a power of 2 keeps it
    balanced) or ``random`` (independent uniforms), all seeded with ``numpy.random.default_rng(seed)``."""
    rng = np.random.default_rng(seed)
    if sampler == "lhs":
        return qmc.LatinHypercube(d=k, rng=rng).random(n)
    if sampler == "sobol":
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "balance properties ... n not a power of 2"
            return qmc.Sobol(d=k, scramble=True, rng=rng).random(n)
    if sampler == "random":
        return rng.random((n, k))
    raise CampaignError(f"sampler {sampler!r}: allowed {list(SAMPLERS)}")


# ----------------------------------------------------------------------------------------------------------------------
# the campaign file
# ----------------------------------------------------------------------------------------------------------------------
def _merge(base: dict, over: Mapping) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict) and k != "parameters":
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _read_yaml(path: Path, seen: tuple[Path, ...] = ()) -> dict:
    if path in seen:
        raise CampaignError(f"{path}: circular 'extends'")
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError) as exc:
        raise CampaignError(f"{path}: cannot read campaign file: {exc}") from exc
    if not isinstance(doc, dict):
        raise CampaignError(f"{path}: a campaign file is a mapping")
    base = doc.pop("extends", None)
    if base:
        bp = Path(base) if Path(base).is_absolute() else path.parent / base
        doc = _merge(_read_yaml(bp.resolve(), (*seen, path)), doc)
    return doc


def _vehicle_path(name: str, here: Path) -> Path:
    from rig_sim.paths import config_dir

    p = Path(name)
    cands = [here / p, Path.cwd() / p] if p.suffix else []
    cands.append(config_dir() / "vehicles" / (p.name if p.suffix else f"{name}.yaml"))
    for c in cands:
        if c.is_file():
            return c.resolve()
    raise CampaignError(f"vehicle {name!r}: no such file (tried {[str(c) for c in cands]})")


@dataclass
class Campaign:
    """A resolved campaign (see the module doc and ``config/campaigns/paper_table3.yaml``).

    ``parameters``: name (CornerParams field, or ``<field>_deg`` for alpha/theta0 in degrees) -> Distribution;
    ``test``: TestSpec fields; ``transient`` [s] discarded before the metrics; ``block_size`` samples per message;
    ``topics`` written; ``start_stamp`` [ns] of sample 0; ``channels`` metric channel -> (topic, field).
    """

    name: str
    vehicle: str
    parameters: dict[str, Distribution]
    sampler: str = "lhs"
    n: int = 1000
    seed: int = 0
    chunk: int = 256
    test: dict[str, Any] = field(default_factory=dict)
    transient: float = 2.0
    block_size: int = 1000
    compression: str = "zstd"
    topics: list[str] = field(default_factory=list)
    start_stamp: int = 0
    channels: dict[str, tuple[str, str]] = field(default_factory=lambda: dict(DEFAULT_CHANNELS))
    source: str = ""
    text: str = ""

    # ---------------------------------------------------------------- (de)serialisation
    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], source: str = "", here: Path | None = None) -> Campaign:
        """From a campaign mapping; ``here``: folder for relative vehicle paths. Raises :class:`CampaignError`."""
        from rig_sim import topics as T

        where = f"{source}: " if source else ""
        doc = dict(doc)
        known = {"name", "vehicle", "sampler", "n", "seed", "chunk", "parameters", "test", "analysis", "bag"}
        extra = set(doc) - known
        if extra:
            raise CampaignError(f"{where}unknown keys {sorted(extra)} (allowed {sorted(known)})")
        params_doc = doc.get("parameters")
        params = (default_parameters() if params_doc is None else
                  {str(k): Distribution.from_dict(str(k), v or {}, where) for k, v in params_doc.items()})
        fields = {f.name for f in dataclasses.fields(_corner_params_cls())}
        for k in params:
            base = k[:-4] if k.endswith("_deg") else k
            if base not in fields:
                raise CampaignError(f"{where}parameter {k!r} is not a CornerParams field ({sorted(fields)})")
        analysis = dict(doc.get("analysis") or {})
        bag = dict(doc.get("bag") or {})
        channels = dict(DEFAULT_CHANNELS)
        for k, v in (analysis.get("channels") or {}).items():
            topic, _, fld = str(v).partition(":")
            channels[str(k)] = (topic, fld)
        c = cls(
            name=str(doc.get("name") or Path(source).stem or "campaign"),
            vehicle=str(doc.get("vehicle") or "logan"),
            parameters=params,
            sampler=str(doc.get("sampler", "lhs")),
            n=int(doc.get("n", 1000)),
            seed=int(doc.get("seed", 0)),
            chunk=int(doc.get("chunk", 256)),
            test={"profile": "iso_shaping", "road_class": "C", "speed": 20.0, "duration": 10.0, "start_delay": 0.0,
                  "model": "corner", "seed": 1, **(doc.get("test") or {})},
            transient=float(analysis.get("transient", 2.0)),
            block_size=int(bag.get("block_size", 1000)),
            compression=str(bag.get("compression", "zstd")),
            topics=list(bag.get("topics") or [T.TEST, T.STATUS, T.SENSORS, T.STATE]),
            start_stamp=int(bag.get("start_stamp", 0)),
            channels=channels,
            source=source,
        )
        c._here = here or Path.cwd()  # type: ignore[attr-defined]
        c.validate()
        return c

    def to_dict(self) -> dict[str, Any]:
        """The campaign as a YAML-able mapping (the resolved file written to DIR/campaign.yaml)."""
        return {
            "name": self.name, "vehicle": self.vehicle, "sampler": self.sampler, "n": self.n, "seed": self.seed,
            "chunk": self.chunk, "parameters": {k: d.to_dict() for k, d in self.parameters.items()},
            "test": dict(self.test),
            "analysis": {"transient": self.transient,
                         "channels": {k: f"{t}:{f}" for k, (t, f) in self.channels.items()}},
            "bag": {"block_size": self.block_size, "compression": self.compression, "topics": list(self.topics),
                    "start_stamp": self.start_stamp},
        }

    def validate(self) -> Campaign:
        """Check sampler, sizes, test and vehicle; return self."""
        from rig_sim import topics as T
        from rig_sim.errors import ParameterError

        where = f"{self.source}: " if self.source else ""
        if self.sampler not in SAMPLERS:
            raise CampaignError(f"{where}sampler {self.sampler!r}: allowed {list(SAMPLERS)}")
        if self.n < 1 or self.chunk < 1 or self.block_size < 1:
            raise CampaignError(f"{where}n, chunk and block_size must be >= 1")
        if self.sampler == "saltelli":
            if self.n < 2 or self.n & (self.n - 1):
                raise CampaignError(f"{where}saltelli: n (base points) must be a power of 2, got {self.n}")
            bad = [k for k, d in self.parameters.items() if d.dist != "uniform"]
            if bad:
                raise CampaignError(f"{where}saltelli needs uniform parameters; not uniform: {bad}")
        unknown = [t for t in self.topics if t not in T.RECORDED]
        if unknown:
            raise CampaignError(f"{where}bag topics {unknown} unknown (known: {list(T.RECORDED)})")
        try:
            spec = self.spec()
        except (ParameterError, TypeError) as exc:
            raise CampaignError(f"{where}test: {exc}") from exc
        if spec.model != "corner":
            raise CampaignError(f"{where}test.model must be 'corner' (run_batch is the corner model)")
        if not 0 <= self.transient < spec.duration:
            raise CampaignError(f"{where}analysis.transient {self.transient} s must lie in [0, duration)")
        return self

    # ---------------------------------------------------------------- derived
    @property
    def names(self) -> list[str]:
        """Varied parameter names, in design column order."""
        return list(self.parameters)

    @property
    def n_runs(self) -> int:
        """Runs of the design (N, or N (k + 2) for saltelli)."""
        return self.n * (len(self.parameters) + 2) if self.sampler == "saltelli" else self.n

    def spec(self):
        """The TestSpec every run uses (test_id set per run)."""
        from rig_sim.rig.description import TestSpec

        return TestSpec.from_dict(dict(self.test)).validate()

    def vehicle_path(self) -> Path:
        """The vehicle YAML file."""
        return _vehicle_path(self.vehicle, getattr(self, "_here", Path.cwd()))

    def design(self) -> np.ndarray:
        """(n_runs, k) sampled parameter values, columns in :attr:`names` order."""
        k = len(self.parameters)
        if self.sampler == "saltelli":
            from .sobol import sample

            return sample(self.sobol_problem(), self.n, seed=self.seed)
        U = unit_design(self.sampler, self.n, k, self.seed)
        return np.column_stack([d.ppf(U[:, j]) for j, d in enumerate(self.parameters.values())]) if k else U

    def sobol_problem(self) -> dict:
        """SALib problem of the (uniform) parameters."""
        from .sobol import make_problem

        return make_problem(self.names, [d.bounds for d in self.parameters.values()])

    def fingerprint(self) -> str:
        """Hash of everything that determines the runs' contents (design, test, vehicle file, bag layout)."""
        d = self.to_dict()
        d["vehicle_sha256"] = hashlib.sha256(self.vehicle_path().read_bytes()).hexdigest()
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _corner_params_cls():
    from rig_sim.model.params import CornerParams

    return CornerParams


def load_campaign(path: str | os.PathLike, n: int | None = None, seed: int | None = None) -> Campaign:
    """Read a campaign YAML (``extends:`` a base file is merged under it); ``n`` / ``seed`` override the file."""
    p = Path(path).resolve()
    doc = _read_yaml(p)
    if n is not None:
        doc["n"] = int(n)
    if seed is not None:
        doc["seed"] = int(seed)
    c = Campaign.from_dict(doc, str(path), p.parent)
    c.text = p.read_text(encoding="utf-8")
    return c


# ----------------------------------------------------------------------------------------------------------------------
# one chunk (runs in a worker process: local pool or Dask)
# ----------------------------------------------------------------------------------------------------------------------
@dataclass
class Failure:
    """A sample that produced no bag: index, error type, message, parameters."""

    index: int
    error: str
    message: str
    params: dict[str, float]


@dataclass
class ChunkJob:
    """What a worker needs for one chunk (small and picklable)."""

    campaign: dict[str, Any]
    vehicle_path: str
    fingerprint: str
    out_dir: str
    chunk_index: int
    first: int
    X: np.ndarray  # (chunk rows, k) the chunk's full design rows
    write: list[int]  # indices (absolute) to write (unfinished and within the limit)


@dataclass
class ChunkReport:
    """What a worker returns: indices written, failures, wall times [s] of simulate and write."""

    chunk_index: int
    written: list[int]
    failures: list[Failure]
    simulate_s: float = 0.0
    write_s: float = 0.0
    samples: int = 0  # samples per run (time steps)
    worker: str = ""


@functools.lru_cache(maxsize=4)
def _vehicle(path: str):
    from rig_sim.model.params import load_vehicle

    return load_vehicle(path)


def _corner(front, names: Sequence[str], row: np.ndarray):
    vals = {}
    for nm, v in zip(names, row):
        if nm.endswith("_deg"):
            vals[nm[:-4]] = math.radians(float(v))
        else:
            vals[nm] = float(v)
    return front.replace(**vals)  # validates


_SET_RE = re.compile(r"parameter set (\d+)")


def _simulate(spec, items: list, vehicle, chunk: int, valid: list[bool], fail: Callable[[int, str, str], None]):
    """run_batch over the chunk's items; a blow-up of one set marks it failed, takes it out and runs again."""
    from rig_sim.engine.run import run_batch
    from rig_sim.errors import SimulationError

    while True:
        good = [i for i, ok in enumerate(valid) if ok]
        if not good:
            return None
        filler = items[good[0]]
        batch = [it if ok else filler for it, ok in zip(items, valid)]
        try:
            return run_batch(spec, batch, vehicle, chunk=chunk)
        except SimulationError as exc:
            m = _SET_RE.search(str(exc))
            bad = int(m.group(1)) if m else -1
            if not (0 <= bad < len(items)) or not valid[bad]:
                for i in good:
                    fail(i, "SimulationError", str(exc))
                    valid[i] = False
                return None
            fail(bad, "SimulationError", str(exc))
            valid[bad] = False


def _run_result(batch, j: int, spec):
    """Sample j of a BatchResult as the RunResult of a corner run (what ``run_test`` would return for it)."""
    from rig_sim.engine.run import RunResult
    from rig_sim.engine.sensors import SensorModel, ideal_channels
    from rig_sim.engine.simulator import BODY_FIELDS, CORNER_EXTRA, CORNER_FIELDS, CORNERS

    n = batch.t.size
    corner = {f: batch.outputs[f][j] for f in CORNER_FIELDS + CORNER_EXTRA}
    corner["geometry_model"] = True
    susp: dict[str, Any] = {"heave": corner["zs"], "pitch": np.zeros(n), "roll": np.zeros(n)}
    assert tuple(susp) == BODY_FIELDS
    for c in CORNERS:
        susp[c] = corner
    sens = SensorModel.from_rig(spec.rig(), spec.seed, spec.sample_period)
    sensors = sens.process(ideal_channels(susp, "corner"))
    fault = batch.fault
    return RunResult(spec=spec, t=batch.t, command=None, actuator={}, suspension=susp, sensors=sensors,
                     state=batch.state[:, j, :], status="fault" if fault else "finished",
                     reason=fault.reason if fault else "", fault=fault, blocks=1)


def run_chunk(job: ChunkJob) -> ChunkReport:
    """Simulate one chunk and write the bags of ``job.write`` (top-level, so process pools and Dask can ship it)."""
    import socket

    from rig_sim.batch import write_run_bag
    from rig_sim.errors import ParameterError

    c = Campaign.from_dict(job.campaign, here=Path(job.vehicle_path).parent)
    vehicle = _vehicle(job.vehicle_path)
    spec0 = c.spec()
    names = c.names
    rows = np.asarray(job.X, dtype=float)
    failures: dict[int, Failure] = {}

    def params_of(j: int) -> dict[str, float]:
        return {nm: float(v) for nm, v in zip(names, rows[j])}

    def fail(j: int, err: str, msg: str) -> None:
        failures.setdefault(job.first + j, Failure(job.first + j, err, msg, params_of(j)))

    t0 = time.perf_counter()
    items: list = []
    valid: list[bool] = []
    for j in range(rows.shape[0]):
        try:
            p = _corner(vehicle.front, names, rows[j])
            from rig_sim.model.corner import MacphersonCorner

            MacphersonCorner(p, vehicle.kinematics)
            items.append(p)
            valid.append(True)
        except (ParameterError, ValueError) as exc:
            items.append(None)
            valid.append(False)
            fail(j, type(exc).__name__, str(exc))
    batch = _simulate(spec0, items, vehicle, c.chunk, valid, fail)
    t1 = time.perf_counter()
    written: list[int] = []
    runs = Path(job.out_dir) / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    campaign_rec = {"name": c.name, "sampler": c.sampler, "n": c.n, "seed": c.seed, "chunk": c.chunk,
                    "transient": c.transient, "fingerprint": job.fingerprint, "parameters": names}
    for idx in job.write:
        j = idx - job.first
        if not valid[j] or batch is None:
            continue
        rid = run_id(idx)
        spec = dataclasses.replace(spec0, test_id=f"{c.name}/{rid}")
        res = _run_result(batch, j, spec)
        sample_rec = {"run_id": rid, "index": idx, "campaign": c.name, **params_of(j)}
        write_run_bag(res, runs / rid, c.start_stamp, c.block_size, include=c.topics,
                      metadata={SAMPLE_RECORD: sample_rec, CAMPAIGN_RECORD: campaign_rec}, overwrite=True,
                      compression=c.compression)
        written.append(idx)
    t2 = time.perf_counter()
    return ChunkReport(job.chunk_index, written, [failures[k] for k in sorted(failures)], t1 - t0, t2 - t1,
                       int(batch.t.size) if batch is not None else 0, f"{socket.gethostname()}:{os.getpid()}")


# ----------------------------------------------------------------------------------------------------------------------
# the campaign driver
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
    """Outcome of :func:`run_campaign`: counts, failures (sorted by index) and timings [s]."""

    out_dir: Path
    n_runs: int
    written: list[int]
    skipped: list[int]
    failures: list[Failure]
    chunks_run: int
    wall_s: float
    simulate_s: float
    write_s: float
    workers: set[str] = field(default_factory=set)

    def summary(self) -> str:
        """One line for the console."""
        return (f"{self.out_dir}: {self.n_runs} runs in the design; {len(self.written)} written, "
                f"{len(self.skipped)} already finished, {len(self.failures)} failed; {self.chunks_run} chunks "
                f"simulated in {self.wall_s:.1f} s wall (simulate {self.simulate_s:.1f} s, write "
                f"{self.write_s:.1f} s summed over {len(self.workers)} workers)")


def _fmt_float(v: float) -> str:
    return repr(float(v))


def _write_csv(path: Path, header: Sequence[str], rows: Iterable[Sequence[Any]]) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for r in rows:
            w.writerow([_fmt_float(v) if isinstance(v, (float, np.floating)) else v for v in r])
    os.replace(tmp, path)


def _prepare_dir(c: Campaign, out: Path, X: np.ndarray) -> str:
    fp = c.fingerprint()
    out.mkdir(parents=True, exist_ok=True)
    cy = out / "campaign.yaml"
    doc = {**c.to_dict(), "fingerprint": fp}
    if cy.exists():
        old = yaml.safe_load(cy.read_text(encoding="utf-8")) or {}
        if old.get("fingerprint") != fp:
            raise CampaignError(f"{out} holds another campaign (fingerprint {old.get('fingerprint')} != {fp}: "
                                "different design, test, vehicle or bag layout); use a new directory")
    else:
        cy.write_text("# resolved campaign (written by python -m analysis campaign)\n"
                      + yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
        if c.text:
            (out / "campaign_source.yaml").write_text(c.text, encoding="utf-8")
    _write_csv(out / "design.csv", ["run_id", "index", *c.names],
               ([run_id(i), i, *map(float, X[i])] for i in range(X.shape[0])))
    return fp


def _executor(workers: int | None, scheduler: str | None):
    """(submit(fn, job) -> future, as_completed(futures), close()) for a Dask scheduler or a local process pool."""
    if scheduler:
        from distributed import Client
        from distributed import as_completed as dask_completed

        client = Client(scheduler) if isinstance(scheduler, str) else scheduler

        def submit(fn, job):
            return client.submit(fn, job, pure=False)

        def close():
            if isinstance(scheduler, str):
                client.close()

        return submit, dask_completed, close
    import multiprocessing as mp
    from concurrent.futures import Future, ProcessPoolExecutor
    from concurrent.futures import as_completed as cf_completed

    if workers == 0:  # in this process, one chunk after the other (debugging, tests)
        def run_here(fn, job):
            f: Future = Future()
            f.set_result(fn(job))
            return f

        return run_here, cf_completed, lambda: None
    pool = ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1, mp_context=mp.get_context("spawn"))
    return pool.submit, cf_completed, lambda: pool.shutdown(wait=True, cancel_futures=True)


def run_campaign(c: Campaign, out_dir: str | os.PathLike, *, workers: int | None = None,
                 scheduler: Any = None, limit: int | None = None, progress: bool = True,
                 log: Callable[[str], None] | None = None) -> CampaignResult:
    """Run (or resume) campaign ``c`` into ``out_dir`` (see the module doc).

    ``workers``: local processes (default: every core; 0: in this process); ``scheduler``: a Dask scheduler
    address (or a ``distributed.Client``) instead of the local pool; ``limit``: only samples with index < limit
    (to split a campaign or to test resuming); ``progress``: tqdm bar on stderr; ``log``: console lines (stderr).
    Failures are written to ``out_dir/failures.csv`` and logged; they never stop the campaign.
    """
    log = log or (lambda s: print(s, file=sys.stderr))
    t_start = time.perf_counter()
    out = Path(out_dir)
    X = c.design()
    fp = _prepare_dir(c, out, X)
    n_runs = X.shape[0]
    upto = n_runs if limit is None else max(0, min(int(limit), n_runs))
    jobs: list[ChunkJob] = []
    skipped: list[int] = []
    cdict = c.to_dict()
    for ci, first in enumerate(range(0, n_runs, c.chunk)):
        if first >= upto:
            break
        last = min(first + c.chunk, n_runs)
        todo = []
        for i in range(first, min(last, upto)):
            (skipped if bag_finished(out / "runs" / run_id(i)) else todo).append(i)
        if todo:
            jobs.append(ChunkJob(cdict, str(c.vehicle_path()), fp, str(out), ci, first, X[first:last], todo))
    reports: list[ChunkReport] = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=upto, initial=len(skipped), unit="run", desc=c.name, file=sys.stderr, smoothing=0)
    if jobs:
        submit, completed, close = _executor(workers, scheduler)
        try:
            futs = [submit(run_chunk, j) for j in jobs]
            for f in completed(futs):
                r = f.result()
                reports.append(r)
                for fl in r.failures:
                    log(f"{c.name}: sample {run_id(fl.index)} failed ({fl.error}): {fl.message}; parameters "
                        + ", ".join(f"{k}={v:.6g}" for k, v in fl.params.items()))
                if bar is not None:
                    bar.update(len(next(j for j in jobs if j.chunk_index == r.chunk_index).write))
        finally:
            close()
    if bar is not None:
        bar.close()
    failures = sorted((f for r in reports for f in r.failures if f.index < upto), key=lambda f: f.index)
    _write_csv(out / "failures.csv", ["run_id", "index", "error", "message", *c.names],
               ([run_id(f.index), f.index, f.error, f.message, *[f.params[k] for k in c.names]] for f in failures))
    return CampaignResult(out, n_runs, sorted(i for r in reports for i in r.written), skipped, failures,
                          len(reports), time.perf_counter() - t_start, sum(r.simulate_s for r in reports),
                          sum(r.write_s for r in reports), {r.worker for r in reports})


# ----------------------------------------------------------------------------------------------------------------------
# metrics: read the bags back (analysis.reader only)
# ----------------------------------------------------------------------------------------------------------------------
def _num(s: str) -> Any:
    try:
        return json.loads(s)
    except (TypeError, ValueError):
        return s


def read_run(path: Path, channels: Mapping[str, tuple[str, str]], transient: float | None,
             extra: Mapping[str, tuple[str, str]] | None = None) -> dict[str, Any]:
    """One bag -> {"run_id", "index", "status", "samples", "params" {name: value}, "metrics" {...}} (reader only).

    ``transient`` [s]: analysis window start after t[0]; None: the bag's rig_sim.campaign record, else the test's
    start_delay. ``extra``: further (topic, field) to return as arrays under "streams" (with "t").
    """
    from .reader import open_bag

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with open_bag(path, strict=True) as bag:  # strict: a truncated file (unfinished chunk) is an error
            meta = bag.metadata
            sample = {k: _num(v) for k, v in meta.get(SAMPLE_RECORD, {}).items()}
            camp = {k: _num(v) for k, v in meta.get(CAMPAIGN_RECORD, {}).items()}
            wanted = {**channels, **(extra or {})}
            topics = sorted({t for t, _ in wanted.values() if t in bag.topics})
            streams = bag.read_many(topics)
            desc = bag.test_description() or {}
            status_final = None
            if "/rig/status" in bag.topics:
                for rec in bag.read_messages(["/rig/status"]):
                    status_final = rec.msg.get("state_name")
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
    names = camp.get("parameters") or [k for k in sample if k not in ("run_id", "index", "campaign")]
    out = {"run_id": sample.get("run_id", path.name), "index": sample.get("index", ""),
           "status": status_final or "", "samples": int(t.size),
           "params": {k: float(sample[k]) for k in names if k in sample}, "metrics": row,
           "warnings": [str(w.message) for w in caught]}
    if extra:
        out["streams"] = {"t": t, **{k: streams[tp].fields[f] for k, (tp, f) in extra.items()
                                     if tp in streams and f in streams[tp].fields}}
    return out


def _read_many(args: tuple[list[str], dict, float | None]) -> list[tuple[str, dict | None, str]]:
    paths, channels, transient = args
    out = []
    for p in paths:
        try:
            out.append((p, read_run(Path(p), channels, transient), ""))
        except Exception as exc:  # a corrupt bag: report it, go on with the rest
            out.append((p, None, f"{type(exc).__name__}: {exc}"))
    return out


@dataclass
class MetricsResult:
    """Rows (sorted by index, then run id), bags that could not be read (path, error), output files."""

    rows: list[dict[str, Any]]
    errors: list[tuple[str, str]]
    csv_path: Path
    parquet_path: Path | None
    param_names: list[str]
    metric_names: list[str]
    wall_s: float = 0.0


def _read_params_csv(path: Path) -> dict[str, dict[str, float]]:
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    if not rows or "run_id" not in rows[0]:
        raise CampaignError(f"{path}: a run-parameter CSV needs a run_id column")
    return {r["run_id"]: {k: float(v) for k, v in r.items() if k not in ("run_id", "index") and v not in ("", None)}
            for r in rows}


def collect_metrics(out_dir: str | os.PathLike, params_csv: str | os.PathLike | None = None, *,
                    workers: int | None = None, transient: float | None = None, progress: bool = True,
                    log: Callable[[str], None] | None = None) -> MetricsResult:
    """Read every bag under ``out_dir/runs`` and write ``out_dir/metrics.csv`` (+ ``metrics.parquet`` with pyarrow).

    One row per run: run_id, index, status, samples, the sample parameters (from the bag's rig_sim.sample record;
    ``params_csv`` -- run_id plus parameter columns -- for bags without it, e.g. real rig recordings), the metrics
    of ``analysis.metrics.metrics_row`` over the analysis window. Samples listed in ``failures.csv`` get a row with
    status ``failed`` and empty metrics, so nothing disappears. A bag that cannot be read is logged by name, listed
    in ``metrics_errors.csv`` and left out.
    """
    log = log or (lambda s: print(s, file=sys.stderr))
    t0 = time.perf_counter()
    out = Path(out_dir)
    runs = out / "runs"
    if not runs.is_dir():
        raise CampaignError(f"{out}: no runs/ folder")
    camp = None
    if (out / "campaign.yaml").exists():
        camp = Campaign.from_dict({k: v for k, v in (yaml.safe_load((out / "campaign.yaml").read_text()) or {}).items()
                                   if k != "fingerprint"}, str(out / "campaign.yaml"))
    channels = camp.channels if camp else dict(DEFAULT_CHANNELS)
    if transient is None and camp is not None:
        transient = camp.transient
    paths = sorted(str(p) for p in runs.iterdir() if p.is_dir())
    ext = _read_params_csv(Path(params_csv)) if params_csv else {}
    nw = max(1, min(workers or os.cpu_count() or 1, len(paths) // 8 or 1))
    groups = [paths[i:i + 16] for i in range(0, len(paths), 16)]
    results: list[tuple[str, dict | None, str]] = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(paths), unit="bag", desc="metrics", file=sys.stderr, smoothing=0)
    if nw > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(nw, mp_context=mp.get_context("spawn")) as pool:
            for part in pool.map(_read_many, [(g, channels, transient) for g in groups]):
                results.extend(part)
                if bar is not None:
                    bar.update(len(part))
    else:
        for g in groups:
            part = _read_many((g, channels, transient))
            results.extend(part)
            if bar is not None:
                bar.update(len(part))
    if bar is not None:
        bar.close()
    rows, errors = [], []
    for p, r, err in results:
        if r is None:
            log(f"metrics: cannot read bag {p}: {err}")
            errors.append((p, err))
            continue
        for w in r.get("warnings", []):
            log(f"metrics: {p}: {w}")
        if r["run_id"] in ext:
            r["params"] = {**ext[r["run_id"]], **r["params"]}
        rows.append(r)
    param_names = list(camp.names) if camp else []
    for r in rows:
        for k in r["params"]:
            if k not in param_names:
                param_names.append(k)
    fcsv = out / "failures.csv"
    if fcsv.exists():
        with open(fcsv, newline="", encoding="utf-8") as fh:
            for f in csv.DictReader(fh):
                rows.append({"run_id": f["run_id"], "index": int(f["index"]), "status": "failed", "samples": 0,
                             "params": {k: float(f[k]) for k in param_names if f.get(k)}, "metrics": {},
                             "error": f"{f['error']}: {f['message']}"})
    rows.sort(key=lambda r: (r["index"] if isinstance(r["index"], int) else 1 << 60, r["run_id"]))
    metric_names: list[str] = []
    for r in rows:
        for k in r["metrics"]:
            if k not in metric_names:
                metric_names.append(k)
    header = ["run_id", "index", "status", "samples", *param_names, *metric_names]
    _write_csv(out / "metrics.csv", header,
               ([r["run_id"], r["index"], r["status"], r["samples"],
                 *[r["params"].get(k, "") for k in param_names], *[r["metrics"].get(k, "") for k in metric_names]]
                for r in rows))
    _write_csv(out / "metrics_errors.csv", ["bag", "error"], errors)
    pq = None
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq_mod

        cols: dict[str, list] = {h: [] for h in header}
        for r in rows:
            vals = [r["run_id"], r["index"], r["status"], r["samples"],
                    *[r["params"].get(k) for k in param_names], *[r["metrics"].get(k) for k in metric_names]]
            for h, v in zip(header, vals):
                cols[h].append(v)
        pq = out / "metrics.parquet"
        pq_mod.write_table(pa.table(cols), pq)
    except ImportError:
        pass
    return MetricsResult(rows, errors, out / "metrics.csv", pq, param_names, metric_names, time.perf_counter() - t0)


def read_metrics_csv(path: str | os.PathLike) -> tuple[list[str], dict[str, np.ndarray], list[str]]:
    """metrics.csv -> (header, numeric columns as float arrays (empty -> NaN), run ids)."""
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    cols: dict[str, np.ndarray] = {}
    for j, h in enumerate(header):
        if h in ("run_id", "status"):
            continue
        cols[h] = np.array([float(r[j]) if r[j] != "" else np.nan for r in body])
    return header, cols, [r[0] for r in body]
