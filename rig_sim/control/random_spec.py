"""The random controller's target: a cross-power spectral density matrix on the control channels, as test specs
are written (ASD breakpoints with dB/octave slopes, plus coherence and phase between channels) or as a table.

YAML (``--spec SPEC.yaml``)::

    units: g^2/Hz                 # default of every channel: g^2/Hz or (m/s^2)^2/Hz; m^2/Hz or mm^2/Hz
    channels:
      acc_strut_fl: [[0.5, +20 dB/oct], [1, 0.005], [30, 0.005], [60, -20 dB/oct]]
      acc_strut_fr: {asd: [[1, 0.05], [30, 0.05]], units: (m/s^2)^2/Hz}
    coherence:                    # optional pairs: [channel, channel, coherence [-], phase [deg]]; default 0
      - [acc_strut_fl, acc_strut_fr, 0.5, 0.0]
    warning_db: 3                 # tolerance band around the spec [dB] (default 3)
    abort_db: 6                   # abort line [dB] (default 6)

A breakpoint is [f [Hz], level] or [f [Hz], "S dB/oct"]: a slope S (positive: rising with frequency) from the
neighbouring level breakpoint (the next one for the first entry, the previous one otherwise), so
L(f) = L_ref (f / f_ref)^(S / (10 log10 2)). Between breakpoints the ASD is straight on log-log axes; outside the
first and last it is 0. The default control band of the error figures is from the lowest to the highest
frequency given with a level (the plateau; the roll-offs are controlled but not scored).

CSV (``--spec SPEC.csv``): ``f [Hz], <channel> [<unit>], ...`` autospectra (log-log interpolated), and optionally
the full CPSD matrix as ``re <a>*<b> [<unit>]``, ``im <a>*<b> [<unit>]`` columns (S_ab = E[X_a conj(X_b)],
linearly interpolated). Units as in the YAML. Everything is held in SI: (m/s^2)^2/Hz and m^2/Hz.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rig_sim.control.target import check_channels
from rig_sim.errors import ParameterError, one_of, read_yaml_file
from rig_sim.formats.units import G0
from rig_sim.layout import DISP_CHANNELS

ACC_ASD_UNITS = {"g^2/Hz": G0**2, "g2/Hz": G0**2, "(m/s^2)^2/Hz": 1.0, "(m/s2)^2/Hz": 1.0, "m^2/s^4/Hz": 1.0}
DISP_ASD_UNITS = {"m^2/Hz": 1.0, "m2/Hz": 1.0, "mm^2/Hz": 1e-6, "mm2/Hz": 1e-6}
_OCTAVE_DB = 10.0 * math.log10(2.0)
_SLOPE = re.compile(r"^\s*([+-]?\d+(?:\.\d*)?)\s*dB\s*/\s*oct\s*$", re.IGNORECASE)


def asd_scale(channel: str, unit: str) -> float:
    """Factor from ``unit`` to the SI ASD unit of ``channel`` ((m/s^2)^2/Hz or m^2/Hz)."""
    table = DISP_ASD_UNITS if channel in DISP_CHANNELS else ACC_ASD_UNITS
    u = str(unit).replace(" ", "")
    if u not in table:
        raise ParameterError(f"spec.{channel}.units", unit, one_of(sorted(table)))
    return table[u]


def resolve_breakpoints(points, name: str) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    """Breakpoints [[f, level or 'S dB/oct'], ...] -> (f (m,) [Hz], level (m,) [spec unit], plateau (f_lo, f_hi))."""
    try:
        rows = [(float(p[0]), p[1]) for p in points]
    except (TypeError, ValueError, IndexError, KeyError):
        raise ParameterError(name, points, "a list of [f [Hz], level] or [f [Hz], 'S dB/oct']") from None
    f = np.array([r[0] for r in rows])
    if f.size < 2 or not np.all(np.isfinite(f)) or f[0] <= 0.0 or np.any(np.diff(f) <= 0.0):
        raise ParameterError(name, points, ">= 2 breakpoints at increasing frequencies > 0 Hz")
    level = np.full(f.size, np.nan)
    slope = [None] * f.size
    for i, (_, v) in enumerate(rows):
        m = _SLOPE.match(v) if isinstance(v, str) else None
        if m:
            slope[i] = float(m.group(1))
        elif isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0:
            level[i] = float(v)
        else:
            raise ParameterError(name, v, "a level > 0 or a slope like '-20 dB/oct'")
    lv = np.flatnonzero(np.isfinite(level))
    if lv.size == 0:
        raise ParameterError(name, points, "at least one breakpoint with a level")
    for i in range(lv[0] - 1, -1, -1):  # before the first level: slopes towards it
        level[i] = level[i + 1] * (f[i] / f[i + 1]) ** (slope[i] / _OCTAVE_DB)
    for i in range(lv[0] + 1, f.size):
        if slope[i] is not None:
            level[i] = level[i - 1] * (f[i] / f[i - 1]) ** (slope[i] / _OCTAVE_DB)
    return f, level, (float(f[lv[0]]), float(f[lv[-1]]))


def loglog(freqs: np.ndarray, f: np.ndarray, level: np.ndarray) -> np.ndarray:
    """Straight-line interpolation on log-log axes; 0 outside [f[0], f[-1]]."""
    freqs = np.asarray(freqs, dtype=float)
    out = np.zeros(freqs.size)
    inside = (freqs >= f[0]) & (freqs <= f[-1])
    out[inside] = np.exp(np.interp(np.log(freqs[inside]), np.log(f), np.log(level)))
    return out


@dataclass
class RandomSpec:
    """A CPSD target: ``channels``; per channel breakpoints ``f_bp``/``level_bp`` [Hz, SI ASD] (or a table of
    the full matrix ``table_f`` (m,), ``table_S`` (m, n, n) SI); ``coherence`` and ``phase`` [rad] (n, n)
    between channels (frequency independent); ``band`` (f_lo, f_hi) [Hz] scored; ``warning_db``, ``abort_db``."""

    channels: tuple[str, ...]
    f_bp: list[np.ndarray] = field(default_factory=list)
    level_bp: list[np.ndarray] = field(default_factory=list)
    coherence: np.ndarray | None = None
    phase: np.ndarray | None = None
    band: tuple[float, float] = (1.0, 30.0)
    warning_db: float = 3.0
    abort_db: float = 6.0
    table_f: np.ndarray | None = None
    table_S: np.ndarray | None = None
    source: str = ""

    def cpsd(self, freqs: np.ndarray) -> np.ndarray:
        """The target CPSD matrix (nf, n, n) [SI^2/Hz] on ``freqs`` [Hz]."""
        from rig_sim.control.spectra import interp_lines, nearest_psd

        if self.table_S is not None:
            S = interp_lines(freqs, self.table_f, self.table_S)
            d = np.array([loglog(freqs, self.table_f, np.maximum(self.table_S[:, i, i].real, 1e-300))
                          for i in range(len(self.channels))]).T
            idx = np.arange(len(self.channels))
            S[:, idx, idx] = d  # autospectra log-log, as the breakpoints
            return S
        a = np.array([loglog(freqs, f, lv) for f, lv in zip(self.f_bp, self.level_bp)]).T  # (nf, n)
        n = len(self.channels)
        coh = np.eye(n) if self.coherence is None else self.coherence
        ph = np.zeros((n, n)) if self.phase is None else self.phase
        return nearest_psd(np.sqrt(a[:, :, None] * a[:, None, :] * coh) * np.exp(1j * ph))

    def select(self, channels) -> RandomSpec:
        """The spec on ``channels`` (a subset of its channels, any order)."""
        chans = check_channels(channels)
        missing = [c for c in chans if c not in self.channels]
        if missing:
            raise ParameterError("channels", missing, f"channels of the spec: {list(self.channels)}")
        idx = [self.channels.index(c) for c in chans]
        ix = np.ix_(idx, idx)
        return RandomSpec(chans, [self.f_bp[i] for i in idx] if self.f_bp else [],
                          [self.level_bp[i] for i in idx] if self.level_bp else [],
                          None if self.coherence is None else self.coherence[ix],
                          None if self.phase is None else self.phase[ix], self.band, self.warning_db, self.abort_db,
                          self.table_f, None if self.table_S is None else self.table_S[:, idx][:, :, idx],
                          self.source).validate()

    def validate(self) -> RandomSpec:
        """Realisable: the coherence matrix positive semi-definite, levels and lines finite; return self."""
        if self.coherence is not None:
            c = np.sqrt(self.coherence) * np.exp(1j * self.phase)
            lam = np.linalg.eigvalsh(c)
            if lam[0] < -1e-3:  # rounded coherences of a rank-deficient (e.g. rigid-body) set pass
                raise ParameterError("spec.coherence", self.coherence.round(3).tolist(),
                                     "a realisable set (its matrix sqrt(coh) e^(i phase) positive semi-definite)")
        if not (0.0 < self.band[0] < self.band[1]):
            raise ParameterError("spec.band", self.band, "0 < f_lo < f_hi [Hz]")
        if not (0.0 < self.warning_db < self.abort_db):
            raise ParameterError("spec.warning_db/abort_db", (self.warning_db, self.abort_db), "0 < warning < abort dB")
        return self


def _pair_matrices(pairs, chans: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(coherence, phase [rad]) matrices from [[a, b, coherence, phase_deg], ...]."""
    n = len(chans)
    coh, ph = np.eye(n), np.zeros((n, n))
    for p in pairs or []:
        try:
            a, b, c = str(p[0]), str(p[1]), float(p[2])
            deg = float(p[3]) if len(p) > 3 else 0.0
        except (TypeError, ValueError, IndexError):
            raise ParameterError("spec.coherence", p, "[channel, channel, coherence 0..1, phase deg]") from None
        if a not in chans or b not in chans or a == b:
            raise ParameterError("spec.coherence", p, f"two different spec channels of {list(chans)}")
        if not 0.0 <= c <= 1.0:
            raise ParameterError("spec.coherence", p, "coherence 0 .. 1")
        i, j = chans.index(a), chans.index(b)
        coh[i, j] = coh[j, i] = c
        ph[i, j], ph[j, i] = math.radians(deg), -math.radians(deg)
    return coh, ph


def from_yaml(path: str | Path) -> RandomSpec:
    """Read a YAML spec (module doc)."""
    data = read_yaml_file(path, "spec file")
    if not isinstance(data, dict) or not isinstance(data.get("channels"), dict) or not data["channels"]:
        raise ParameterError("spec", str(path), "a mapping with 'channels: {<channel>: breakpoints, ...}'")
    chans = check_channels(list(data["channels"]))
    default_unit = data.get("units")
    f_bp, lv_bp, lo, hi = [], [], math.inf, 0.0
    for c in chans:
        entry = data["channels"][c]
        unit = entry.get("units", default_unit) if isinstance(entry, dict) else default_unit
        points = entry.get("asd") if isinstance(entry, dict) else entry
        if unit is None:
            raise ParameterError(f"spec.{c}.units", None, "a unit (per channel or top-level 'units')")
        f, lv, plateau = resolve_breakpoints(points, f"spec.{c}")
        f_bp.append(f)
        lv_bp.append(lv * asd_scale(c, unit))
        lo, hi = min(lo, plateau[0]), max(hi, plateau[1])
    coh, ph = _pair_matrices(data.get("coherence"), chans)
    band = tuple(float(b) for b in data.get("band", (lo, hi)))
    return RandomSpec(chans, f_bp, lv_bp, coh, ph, band, float(data.get("warning_db", 3.0)),
                      float(data.get("abort_db", 6.0)), source=str(path)).validate()


_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_COL = re.compile(rf"^\s*(?:(re|im)\s+)?({_NAME})(?:\*({_NAME}))?\s*\[\s*([^\]]+?)\s*\]\s*$")


def from_csv(path: str | Path) -> RandomSpec:
    """Read a CSV spec table (module doc)."""
    p = Path(path)
    lines = [ln for ln in p.read_text().splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    cols = [_COL.match(c) for c in lines[0].split(",")] if lines else []
    if len(lines) < 3 or not cols or cols[0] is None or cols[0].group(2) != "f" or any(m is None for m in cols):
        raise ParameterError("spec", str(path), "a CSV 'f [Hz], <channel> [<unit>], ..., re <a>*<b> [<unit>], ...' "
                                                "with >= 2 rows")
    try:
        data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    except ValueError as exc:
        raise ParameterError("spec", f"{path}: {exc}", "numbers in every row") from None
    chans = check_channels([m.group(2) for m in cols[1:] if m.group(1) is None])
    n = len(chans)
    S = np.zeros((data.shape[0], n, n), dtype=complex)
    for k, m in enumerate(cols[1:], start=1):
        part, a, b, unit = m.groups()
        b = b or a
        if a not in chans or b not in chans:
            raise ParameterError("spec", f"{path}: column {lines[0].split(',')[k].strip()!r}", f"channels {chans}")
        i, j = chans.index(a), chans.index(b)
        v = data[:, k] * math.sqrt(asd_scale(a, unit) * asd_scale(b, unit))
        if part == "im":
            S[:, i, j] += 1j * v
            S[:, j, i] -= 1j * v
        else:
            S[:, i, j] += v
            if i != j:
                S[:, j, i] += v
    f = data[:, 0]
    if np.any(np.diff(f) <= 0.0) or f[0] <= 0.0:
        raise ParameterError("spec", f"{path}: f", "increasing frequencies > 0 Hz")
    return RandomSpec(chans, band=(float(f[0]), float(f[-1])), table_f=f, table_S=S, source=str(p)).validate()


def load_spec(path: str | Path) -> RandomSpec:
    """A YAML (``.yaml``/``.yml``) or CSV spec."""
    p = Path(path)
    if not p.is_file():
        raise ParameterError("spec", str(path), "an existing .yaml or .csv spec file")
    return from_yaml(p) if p.suffix in (".yaml", ".yml") else from_csv(p)
