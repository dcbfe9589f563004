"""The target of a replication: response time histories of some SensorFrame channels on a uniform time grid.

Sources: a run (``from_run``: the channels of ``RunResult.sensors``, the true drive = its post command), a bag
(``/suspension/sensors``, and the command displacement of ``/rig/actuator_state`` as the true drive when the bag
holds one) or a CSV file: a header ``t [s], <channel> [<unit>], ...`` then one row per sample, uniform in time.
Units accepted in a CSV header: those of the one units table ``rig_sim.formats.units.SI_UNITS`` whose SI unit is
the channel's -- accelerations ``m/s^2`` (also ``m/s2``, ``m_s2``, ``mm/s^2``) or ``g`` (9.80665 m/s^2),
displacements ``m``, ``mm``, ``cm``, ...; everything is held in SI.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rig_sim.errors import ParameterError, one_of
from rig_sim.formats.units import SI_UNITS
from rig_sim.layout import DISP_CHANNELS
from rig_sim.layout import SENSOR_CHANNELS as CHANNELS
from rig_sim.rig.description import TestSpec

#: The demo's control channels: the four strut/shock accelerometers, both string pots and acc_cg.
DEFAULT_CHANNELS = ("acc_strut_fl", "acc_strut_fr", "acc_shock_rl", "acc_shock_rr", "disp_strut_fl",
                    "disp_strut_fr", "acc_cg")
#: CSV header units accepted per channel kind: those of the one units table whose SI unit is the channel's.
_ACC_UNITS = {u: f for u, (si, f) in SI_UNITS.items() if si == "m/s^2"}
_DISP_UNITS = {u: f for u, (si, f) in SI_UNITS.items() if si == "m"}


def unit_of(channel: str) -> str:
    """SI unit of a SensorFrame channel: ``m`` for the string pots, ``m/s^2`` for the accelerometers."""
    return "m" if channel in DISP_CHANNELS else "m/s^2"


def check_channels(channels) -> tuple[str, ...]:
    """Validate a channel list: non-empty, SensorFrame names, no repeats."""
    chans = tuple(str(c).strip() for c in channels)
    if not chans:
        raise ParameterError("channels", list(channels), f"at least {one_of(list(CHANNELS))}")
    bad = [c for c in chans if c not in CHANNELS]
    if bad:
        raise ParameterError("channels", bad, f"SensorFrame channels {list(CHANNELS)}")
    if len(set(chans)) != len(chans):
        raise ParameterError("channels", list(chans), "each channel once")
    return chans


@dataclass
class Target:
    """Target responses: ``channels`` names, ``data`` (n_ch, n) [SI], sample period ``dt`` [s], ``t0`` time of
    sample 0 [s]; ``spec`` the test that produced it (rig parameters, when known); ``true_drive`` (4, n) [m] the
    post command that produced it (when known, for the drive error)."""

    channels: tuple[str, ...]
    data: np.ndarray
    dt: float
    t0: float = 0.0
    spec: TestSpec | None = None
    true_drive: np.ndarray | None = None
    source: str = ""

    @property
    def n(self) -> int:
        """Samples."""
        return int(self.data.shape[1])

    @property
    def t(self) -> np.ndarray:
        """Sample times [s]."""
        return self.t0 + np.arange(self.n) * self.dt

    @property
    def units(self) -> tuple[str, ...]:
        """SI unit per channel."""
        return tuple(unit_of(c) for c in self.channels)

    def validate(self) -> Target:
        """Finite data of shape (n_ch, n >= 64), dt > 0; return self."""
        if self.data.ndim != 2 or self.data.shape[0] != len(self.channels):
            raise ParameterError("target.data", self.data.shape, f"(n_channels={len(self.channels)}, n)")
        if self.data.shape[1] < 64:
            raise ParameterError("target", f"{self.data.shape[1]} samples", ">= 64 samples")
        if not np.all(np.isfinite(self.data)):
            raise ParameterError("target.data", "non-finite", "finite values only")
        if not (np.isfinite(self.dt) and 0.0 < self.dt <= 0.1):
            raise ParameterError("target.dt", self.dt, "0 < sample period <= 0.1 s")
        return self


def from_run(result, channels=DEFAULT_CHANNELS) -> Target:
    """The target of a ``RunResult``: its sensor channels; the true drive is its commanded post displacement."""
    chans = check_channels(channels)
    data = np.vstack([result.sensors[c] for c in chans])
    return Target(chans, data, result.spec.sample_period, 0.0, result.spec,
                  np.array(result.actuator["command_displacement"], dtype=float), source=result.spec.test_id).validate()


def from_bag(path: str | Path, channels=DEFAULT_CHANNELS) -> Target:
    """Target from a bag's ``/suspension/sensors`` (the test description, when present, gives the rig parameters;
    the command of ``/rig/actuator_state``, when present, the true drive)."""
    from rig_sim import topics
    from rig_sim.bag.reader import BagError, open_bag
    from rig_sim.streams import POST_FIELDS

    chans = check_channels(channels)
    try:
        with open_bag(path) as bag:
            if topics.SENSORS not in bag.topics:
                raise ParameterError("target", str(path), f"a bag with {topics.SENSORS}")
            s = bag.read(topics.SENSORS)
            desc = bag.test_description()
            true = None
            if topics.ACTUATOR in bag.topics:
                a = bag.read(topics.ACTUATOR)
                true = np.vstack([a.fields[f"{p}.command_displacement"] for p in POST_FIELDS])
    except BagError as exc:
        raise ParameterError("target", f"{path}: {exc}", "a readable rosbag2 MCAP bag or a CSV") from None
    if len(s) < 2:
        raise ParameterError("target", str(path), "a bag with at least 2 sensor samples")
    dns = np.diff(np.asarray(s.t_ns, dtype=np.int64))  # integer ns: float seconds of a wall-clock stamp lose bits
    step = int(np.median(dns))
    if step <= 0 or np.max(np.abs(dns - step)) > max(1, step // 10_000):
        raise ParameterError("target", f"{path}: sensor sample spacing {dns.min()}..{dns.max()} ns",
                             "uniform sampling without gaps")
    dt = round(step * 1e-9, 12)
    data = np.vstack([np.asarray(s.fields[c], dtype=float) for c in chans])
    spec = None
    if desc is not None:
        d = {k: v for k, v in desc.items() if k in TestSpec.__dataclass_fields__ and k != "start_stamp"}
        try:
            spec = TestSpec.from_dict(d)
        except ParameterError:
            spec = None
    if true is not None and true.shape[1] != data.shape[1]:
        true = None
    return Target(chans, data, dt, 0.0, spec, true, source=str(path)).validate()


_HEAD = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*[\[(]\s*([^\])]+?)\s*[\])]\s*$")


def from_csv(path: str | Path, channels=None) -> Target:
    """Target from a CSV: header ``t [s], <channel> [<unit>], ...``; ``channels`` None: every column."""
    p = Path(path)
    if not p.is_file():
        raise ParameterError("target", str(path), "an existing CSV or bag")
    lines = [ln for ln in p.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if len(lines) < 3:
        raise ParameterError("target", str(path), "a header and at least 2 rows")
    names, scales = [], []
    for i, col in enumerate(lines[0].split(",")):
        m = _HEAD.match(col)
        if not m:
            raise ParameterError("target", f"{path}: header column {i + 1} {col.strip()!r}",
                                 "'name [unit]', e.g. 't [s]', 'acc_cg [m/s^2]', 'disp_strut_fl [m]'")
        name, unit = m.group(1), m.group(2).strip()
        if i == 0:
            if name != "t" or unit != "s":
                raise ParameterError("target", f"{path}: first column {col.strip()!r}", "'t [s]'")
        else:
            if name not in CHANNELS:
                raise ParameterError("target", f"{path}: column {name!r}", f"SensorFrame channels {list(CHANNELS)}")
            table = _DISP_UNITS if name in DISP_CHANNELS else _ACC_UNITS
            if unit not in table:
                raise ParameterError("target", f"{path}: unit of {name} {unit!r}", one_of(sorted(table)))
            names.append(name)
            scales.append(table[unit])
    try:
        data = np.array([[float(c) for c in ln.split(",")] for ln in lines[1:]], dtype=float)
    except ValueError as exc:
        raise ParameterError("target", f"{path}: {exc}", "numbers in every data row") from None
    if data.ndim != 2 or data.shape[1] != len(names) + 1:
        raise ParameterError("target", f"{path}: rows of different lengths", f"{len(names) + 1} columns per row")
    t = data[:, 0]
    dts = np.diff(t)
    dt = round(float(np.median(dts)), 12)
    if not (dt > 0.0) or np.max(np.abs(dts - dt)) > 1e-6 * dt + 1e-12:
        raise ParameterError("target", f"{path}: t spacing {dts.min()}..{dts.max()} s", "uniform, increasing t")
    chans = check_channels(channels if channels is not None else names)
    missing = [c for c in chans if c not in names]
    if missing:
        raise ParameterError("channels", missing, f"columns of {path}: {names}")
    rows = [data[:, 1 + names.index(c)] * scales[names.index(c)] for c in chans]
    return Target(chans, np.vstack(rows), dt, float(t[0]), source=str(path)).validate()


def from_file(path: str | Path, channels=None) -> Target:
    """Target from a measured-data file (RPC III ``.rsp``, MDF4 ``.mf4``, TDMS ``.tdms``: ``rig_sim.formats``), units
    to SI, resampled to the rig's rate (``TestSpec.sample_period``) with a stated warning when the file has another.
    A channel is a SensorFrame channel by its name or its last ``/`` part (``analysis export`` names
    ``/suspension/sensors/acc_cg``); ``channels`` None: every such channel of the file."""
    from rig_sim import formats

    cs = formats.to_si(formats.read_channels(path), f"target {path}")
    cs = formats.resample(cs, 1.0 / TestSpec.sample_period, f"target {path}")
    by_name = {n.rsplit("/", 1)[-1]: i for i, n in enumerate(cs.names) if n.rsplit("/", 1)[-1] in CHANNELS}
    chans = check_channels(channels if channels is not None else list(by_name))
    missing = [c for c in chans if c not in by_name]
    if missing:
        raise ParameterError("channels", missing, f"SensorFrame channels of {path}: {sorted(by_name)}")
    for c in chans:
        if cs.units[by_name[c]] != unit_of(c):
            raise ParameterError(f"target {path}: unit of {c}", cs.units[by_name[c]], f"a unit of {unit_of(c)}")
    data = np.vstack([cs.data[:, by_name[c]] for c in chans])
    return Target(chans, data, round(1.0 / cs.rate_hz, 12), 0.0, source=str(path)).validate()


def load_target(path: str | Path, channels=None) -> Target:
    """A bag (directory or ``.mcap``), a CSV, or an RPC III / MDF4 / TDMS file (``from_file``) target.
    ``channels`` None: the file's SensorFrame columns / ``DEFAULT_CHANNELS`` for a bag."""
    p = Path(path)
    if p.is_dir() or p.suffix == ".mcap":
        return from_bag(p, channels if channels is not None else DEFAULT_CHANNELS)
    if p.suffix.lower() != ".csv" and p.suffix.lower() in _channel_file_extensions():
        return from_file(p, channels)
    return from_csv(p, channels)


def _channel_file_extensions() -> tuple[str, ...]:
    from rig_sim.formats import READERS

    return tuple(READERS)


def write_csv(target: Target, path: str | Path) -> Path:
    """Write a target CSV (header with SI units, ``%.12g``)."""
    p = Path(path)
    head = ",".join(["t [s]"] + [f"{c} [{u}]" for c, u in zip(target.channels, target.units)])
    np.savetxt(p, np.column_stack([target.t, target.data.T]), delimiter=",", header=head, comments="", fmt="%.12g")
    return p
