"""The campaign file: YAML schema, ``extends:``, validation with one-line errors, the resolved ``Campaign``.

A campaign YAML (``config/campaigns/paper_table3.yaml``) names the vehicle, the parameters to vary with their
distributions, the sampler, N, the seed, the road realisations (``roads``: R independent road seeds, the same
design on each: common random numbers within a road), the test (TestSpec fields plus ``actuator: servo | ideal``),
the analysis window (``transient`` discarded) and the bag layout (``record: full | metrics``,
``keep_bags: all | K``). Every problem is a :class:`CampaignError` naming the file, the key and what is allowed.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rig_sim import topics as T
from rig_sim.rig.description import ACTUATORS

__all__ = [
    "DEFAULT_CHANNELS", "DISTRIBUTIONS", "RECORD_MODES", "SAMPLERS", "TIME_HISTORY_CHANNELS", "Campaign",
    "CampaignError", "Distribution", "check_output_dir", "default_parameters", "load_campaign", "run_id",
]

#: metric channel -> (topic, field) read from a run bag (corner mode: the FL corner; acc_zs is the FL strut-top
#: accelerometer, i.e. the corner's sprung mass; acc_seat the seat accelerometer).
DEFAULT_CHANNELS: dict[str, tuple[str, str]] = {
    "acc_zs": (T.SENSORS, "acc_strut_fl"),
    "theta_ddot": (T.STATE, "fl.theta_ddot"),
    "theta": (T.STATE, "fl.theta"),
    "d": (T.STATE, "fl.d"),
    "v": (T.STATE, "fl.v"),
    "acc_seat": (T.SENSORS, "acc_seat"),
}
#: Fig 7 panel key -> (topic, field)
TIME_HISTORY_CHANNELS: dict[str, tuple[str, str]] = {
    "zs": (T.STATE, "fl.zs"),
    "acc_zs": (T.SENSORS, "acc_strut_fl"),
    "acc_zu": (T.SENSORS, "acc_hub_fl"),
    "theta": (T.STATE, "fl.theta"),
    "theta_ddot": (T.STATE, "fl.theta_ddot"),
    "caster": (T.STATE, "fl.caster"),
    "kingpin": (T.STATE, "fl.kingpin"),
}
SAMPLERS = ("lhs", "sobol", "random", "saltelli")
DISTRIBUTIONS = ("uniform", "normal", "truncnormal", "loguniform")
RECORD_MODES = ("full", "metrics")
SAMPLE_RECORD = "rig_sim.sample"
CAMPAIGN_RECORD = "rig_sim.campaign"
_PAPER_TO_FIELD = {"a": "A", "b": "B", "c": "C"}
_KNOWN = ("name", "vehicle", "sampler", "n", "seed", "chunk", "roads", "parameters", "test", "analysis", "bag")


class CampaignError(RuntimeError):
    """A campaign file or directory is invalid (names the file and the problem, one line)."""


def run_id(index: int, road: int = 0) -> str:
    """Run directory name of design sample ``index`` on road realisation ``road`` (``run_00042_r2``)."""
    return f"run_{int(index):05d}_r{int(road)}"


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
        if not isinstance(d, Mapping):
            raise CampaignError(f"{where}parameter {name}: a mapping {{dist, min, max, ...}}, got {d!r}")
        d = dict(d)
        kind = d.pop("dist", "uniform")
        unit = str(d.pop("unit", ""))
        allowed = {"min", "max", "mean", "std"}
        extra = set(d) - allowed
        if extra:
            raise CampaignError(f"{where}parameter {name}: unknown keys {sorted(extra)} (allowed: dist, unit, "
                                f"{sorted(allowed)})")
        try:
            vals = {k: float(v) for k, v in d.items()}
        except (TypeError, ValueError):
            raise CampaignError(f"{where}parameter {name}: {d} must be numbers") from None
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
        from scipy import stats as _st  # imported when needed (campaign workers never call ppf)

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
    from .. import paper as P  # imported when needed (scipy.stats: start-up of every campaign worker)

    return {_PAPER_TO_FIELD.get(k, k): Distribution(_PAPER_TO_FIELD.get(k, k), "uniform", lo, hi,
                                                    unit=P.TABLE3_UNITS[k]) for k, (lo, hi) in P.TABLE3.items()}


# ----------------------------------------------------------------------------------------------------------------------
def _merge(base: dict, over: Mapping) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), dict) and k not in ("parameters", "channels"):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _read_yaml(path: Path, seen: tuple[Path, ...] = ()) -> dict:
    if path in seen:
        raise CampaignError(f"{path}: circular 'extends'")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CampaignError(f"{path}: no such campaign file") from None
    except IsADirectoryError:
        raise CampaignError(f"{path}: a folder, not a campaign file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CampaignError(f"{path}: cannot read campaign file: {exc}") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise CampaignError(f"{path}: not a plain YAML campaign file{at}: {problem}") from None
    if doc is None:
        raise CampaignError(f"{path}: the campaign file is empty (an empty file would silently run the 1000-run "
                            "default; write the keys, or 'extends: paper_table3.yaml' to run the paper campaign)")
    if not isinstance(doc, dict):
        raise CampaignError(f"{path}: a campaign file is a YAML mapping of {list(_KNOWN)} (+ extends), "
                            f"got {type(doc).__name__}")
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


def _int(doc: Mapping, key: str, default: int, where: str, lo: int = 0) -> int:
    v = doc.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise CampaignError(f"{where}{key}={v!r} is invalid: allowed an integer >= {lo}")
    return int(v)


def check_output_dir(out: str | os.PathLike) -> Path:
    """Create the campaign directory ``out`` (and parents) and prove it writable; a path that is a file, under a
    file, or on a read-only place -> one-line :class:`CampaignError`. Returns the path."""
    p = Path(out)
    if p.exists() and not p.is_dir():
        raise CampaignError(f"output {p}: is a file, not a directory (choose a new directory name)")
    try:
        p.mkdir(parents=True, exist_ok=True)
        probe = p / f".write_probe_{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise CampaignError(f"output {p}: cannot write there ({why}); choose a writable directory") from None
    return p


# ----------------------------------------------------------------------------------------------------------------------
@dataclass
class Campaign:
    """A resolved campaign (see the module doc and ``config/campaigns/paper_table3.yaml``).

    ``parameters``: name (CornerParams field, or ``<field>_deg`` for alpha/theta0 in degrees) -> Distribution;
    ``roads``: R road realisations, road r uses road seed ``test.seed + r`` (the same design on every road);
    ``test``: TestSpec fields (``actuator`` servo | ideal is moved into the rig parameters, so it is recorded in
    the test description); ``transient`` [s] discarded before the metrics; ``record`` full (every topic and
    field) or metrics (only the metric channels; corner mode: no copies of the corner); ``keep_bags``: "all" or
    K (bags of samples with index < K kept on every road, the others deleted after their metrics were read
    from them); ``block_size`` samples per message; ``topics`` written in full mode; ``start_stamp`` [ns] of
    sample 0; ``channels`` metric channel -> (topic, field).
    """

    name: str
    vehicle: str
    parameters: dict[str, Distribution]
    sampler: str = "lhs"
    n: int = 1000
    seed: int = 0
    chunk: int = 256
    roads: int = 1
    test: dict[str, Any] = field(default_factory=dict)
    transient: float = 2.0
    record: str = "full"
    keep_bags: str | int = "all"
    block_size: int = 1000
    compression: str = "zstd"
    topics: list[str] = field(default_factory=list)
    start_stamp: int = 0
    channels: dict[str, tuple[str, str]] = field(default_factory=lambda: dict(DEFAULT_CHANNELS))
    source: str = ""
    text: str = ""

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], source: str = "", here: Path | None = None) -> Campaign:
        """From a campaign mapping; ``here``: folder for relative vehicle paths. Raises :class:`CampaignError`."""
        from rig_sim import topics as T

        where = f"{source}: " if source else ""
        if not isinstance(doc, Mapping):
            raise CampaignError(f"{where}a campaign is a mapping of {list(_KNOWN)}")
        doc = dict(doc)
        extra = set(doc) - set(_KNOWN)
        if extra:
            raise CampaignError(f"{where}unknown keys {sorted(extra)} (allowed {sorted(_KNOWN)})")
        params_doc = doc.get("parameters")
        if params_doc is not None and not isinstance(params_doc, Mapping):
            raise CampaignError(f"{where}parameters: a mapping name -> distribution")
        params = (default_parameters() if params_doc is None else
                  {str(k): Distribution.from_dict(str(k), v or {}, where) for k, v in params_doc.items()})
        from rig_sim.model.params import CornerParams

        fields = {f.name for f in dataclasses.fields(CornerParams)}
        for k in params:
            base = k[:-4] if k.endswith("_deg") else k
            if base not in fields:
                raise CampaignError(f"{where}parameter {k!r} is not a CornerParams field ({sorted(fields)})")
        for sect in ("analysis", "bag", "test"):
            if doc.get(sect) is not None and not isinstance(doc[sect], Mapping):
                raise CampaignError(f"{where}{sect}: a mapping, got {doc[sect]!r}")
        analysis = dict(doc.get("analysis") or {})
        bag = dict(doc.get("bag") or {})
        extra_a = set(analysis) - {"transient", "channels"}
        extra_b = set(bag) - {"block_size", "compression", "topics", "start_stamp", "record", "keep_bags"}
        if extra_a or extra_b:
            raise CampaignError(f"{where}unknown keys {sorted(extra_a)} in analysis (allowed transient, channels) / "
                                f"{sorted(extra_b)} in bag (allowed block_size, compression, topics, start_stamp, "
                                "record, keep_bags)")
        if analysis.get("channels"):
            channels = {}
            for k, v in analysis["channels"].items():
                topic, _, fld = str(v).partition(":")
                channels[str(k)] = (topic, fld)
        else:
            channels = dict(DEFAULT_CHANNELS)
        keep = bag.get("keep_bags", "all")
        if keep != "all" and (isinstance(keep, bool) or not isinstance(keep, int) or keep < 0):
            raise CampaignError(f"{where}bag.keep_bags={keep!r} is invalid: allowed 'all' or an integer K >= 0")
        try:
            transient = float(analysis.get("transient", 2.0))
        except (TypeError, ValueError):
            raise CampaignError(f"{where}analysis.transient={analysis.get('transient')!r}: a number [s]") from None
        c = cls(
            name=str(doc.get("name") or Path(source).stem or "campaign"),
            vehicle=str(doc.get("vehicle") or "logan"),
            parameters=params,
            sampler=str(doc.get("sampler", "lhs")),
            n=_int(doc, "n", 1000, where, 1),
            seed=_int(doc, "seed", 0, where),
            chunk=_int(doc, "chunk", 256, where, 1),
            roads=_int(doc, "roads", 1, where, 1),
            test={"profile": "iso_shaping", "road_class": "C", "speed": 20.0, "duration": 10.0, "start_delay": 0.0,
                  "model": "corner", "seed": 1, **(doc.get("test") or {})},
            transient=transient,
            record=str(bag.get("record", "full")),
            keep_bags=keep,
            block_size=_int(bag, "block_size", 1000, where + "bag.", 1),
            compression=str(bag.get("compression", "zstd")),
            topics=list(bag.get("topics") or [T.TEST, T.STATUS, T.SENSORS, T.STATE]),
            start_stamp=_int(bag, "start_stamp", 0, where + "bag."),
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
            "chunk": self.chunk, "roads": self.roads,
            "parameters": {k: d.to_dict() for k, d in self.parameters.items()},
            "test": dict(self.test),
            "analysis": {"transient": self.transient,
                         "channels": {k: f"{t}:{f}" for k, (t, f) in self.channels.items()}},
            "bag": {"record": self.record, "keep_bags": self.keep_bags, "block_size": self.block_size,
                    "compression": self.compression, "topics": list(self.topics), "start_stamp": self.start_stamp},
        }

    def validate(self) -> Campaign:
        """Check sampler, sizes, test, bag layout and vehicle; return self."""
        from rig_sim import topics as T
        from rig_sim.errors import ParameterError

        where = f"{self.source}: " if self.source else ""
        if self.sampler not in SAMPLERS:
            raise CampaignError(f"{where}sampler {self.sampler!r}: allowed {list(SAMPLERS)}")
        if self.record not in RECORD_MODES:
            raise CampaignError(f"{where}bag.record {self.record!r}: allowed {list(RECORD_MODES)}")
        if self.sampler == "saltelli":
            if self.n < 2 or self.n & (self.n - 1):
                raise CampaignError(f"{where}saltelli: n (base points) must be a power of 2, got {self.n}")
            bad = [k for k, d in self.parameters.items() if d.dist != "uniform"]
            if bad:
                raise CampaignError(f"{where}saltelli needs uniform parameters; not uniform: {bad}")
        unknown = [t for t in self.topics if t not in T.RECORDED]
        unknown += [t for t, _ in self.channels.values() if t not in T.RECORDED]
        if unknown:
            raise CampaignError(f"{where}bag topics / analysis channels {unknown} unknown (known: {list(T.RECORDED)})")
        act = self.test.get("actuator", "servo")
        if act not in ACTUATORS:
            raise CampaignError(f"{where}test.actuator={act!r} is invalid: allowed {list(ACTUATORS)}")
        try:
            spec = self.spec()
        except (ParameterError, TypeError) as exc:
            raise CampaignError(f"{where}test: {exc}") from None
        if spec.model != "corner":
            raise CampaignError(f"{where}test.model must be 'corner' (run_batch is the corner model)")
        if not 0 <= self.transient < spec.duration:
            raise CampaignError(f"{where}analysis.transient {self.transient} s must lie in [0, duration "
                                f"{spec.duration} s)")
        if spec.seed + self.roads - 1 >= 2**32:
            raise CampaignError(f"{where}test.seed + roads - 1 must be < 2**32")
        self.vehicle_path()
        return self

    # ---------------------------------------------------------------- derived
    @property
    def names(self) -> list[str]:
        """Varied parameter names, in design column order."""
        return list(self.parameters)

    @property
    def n_runs(self) -> int:
        """Design points (N, or N (k + 2) for saltelli); each runs on every road."""
        return self.n * (len(self.parameters) + 2) if self.sampler == "saltelli" else self.n

    @property
    def actuator(self) -> str:
        """Post dynamics of every run: ``servo`` or ``ideal`` (the road at the tyre)."""
        return str(self.test.get("actuator", "servo"))

    def road_seeds(self) -> list[int]:
        """Road seed of each realisation r = 0 .. R-1: ``test.seed + r``."""
        return [int(self.test.get("seed", 0)) + r for r in range(self.roads)]

    def spec(self, road: int = 0):
        """The TestSpec of road realisation ``road`` (its seed ``test.seed + road``; test_id set per run).

        ``test.actuator`` goes into the rig parameters (``parameters_yaml``), where the bag's test description
        records it.
        """
        from rig_sim.rig.description import TestSpec

        t = dict(self.test)
        act = t.pop("actuator", None)
        if act is not None:
            rig = t.pop("parameters", None)
            if rig is None and t.get("parameters_yaml"):
                rig = yaml.safe_load(t.pop("parameters_yaml"))
            rig = dict(rig or {})
            rig["actuator"] = act
            t["parameters"] = rig
        t["seed"] = int(t.get("seed", 0)) + int(road)
        return TestSpec.from_dict(t).validate()

    def vehicle_path(self) -> Path:
        """The vehicle YAML file."""
        return _vehicle_path(self.vehicle, getattr(self, "_here", Path.cwd()))

    def sobol_problem(self) -> dict:
        """SALib problem of the (uniform) parameters."""
        from ..sobol import make_problem

        return make_problem(self.names, [d.bounds for d in self.parameters.values()])

    def kept(self, index: int) -> bool:
        """True if the bag of design sample ``index`` is kept (``keep_bags``)."""
        return self.keep_bags == "all" or int(index) < int(self.keep_bags)

    def fingerprint(self) -> str:
        """Hash of everything that determines the runs' contents (design, roads, test, vehicle file, bag layout;
        not ``keep_bags``, which only decides which bags stay on disk)."""
        d = self.to_dict()
        d["bag"].pop("keep_bags", None)
        d["vehicle_sha256"] = hashlib.sha256(self.vehicle_path().read_bytes()).hexdigest()
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:16]


def load_campaign(path: str | os.PathLike, n: int | None = None, seed: int | None = None,
                  roads: int | None = None) -> Campaign:
    """Read a campaign YAML (``extends:`` a base file is merged under it); ``n`` / ``seed`` / ``roads`` override
    the file. An empty file, a non-mapping, YAML errors: one-line :class:`CampaignError`."""
    p = Path(path).resolve()
    doc = _read_yaml(p)
    if n is not None:
        doc["n"] = int(n)
    if seed is not None:
        doc["seed"] = int(seed)
    if roads is not None:
        doc["roads"] = int(roads)
    c = Campaign.from_dict(doc, str(path), p.parent)
    c.text = p.read_text(encoding="utf-8")
    return c
