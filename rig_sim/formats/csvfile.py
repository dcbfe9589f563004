"""CSV with units in the header: ``name [unit], ...`` then one row of numbers per sample.

The time-history form (``read``/``write``) has ``t [s]`` first, uniform in time -- the layout PlotJuggler's CSV
loader reads (it offers the first column as the time axis). ``read_table`` is the shared parser; the
distance-domain road profiles (``rig_sim.rig.measured``) use it with ``x [m]`` first. Lines starting with ``#``
are comments.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from rig_sim.errors import ParameterError
from rig_sim.formats.base import ChannelSet, checked, uniform_rate
from rig_sim.formats.units import si_unit

_HEAD = re.compile(r"^\s*([^\[\]()]*?)\s*[\[(]\s*([^\])]*?)\s*[\])]\s*$")


def read_table(path: str | os.PathLike, what: str = "csv file") -> tuple[tuple[str, ...], tuple[str, ...],
                                                                          np.ndarray]:
    """(names, units, values (rows, columns)) of a CSV whose header is ``name [unit]`` per column; every row
    numeric, as many values as header columns; a column without a unit is an error naming it."""
    p = Path(path)
    if not p.is_file():
        raise ParameterError(what, str(path), "an existing CSV file")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError(what, str(p), f"UTF-8 text (byte {exc.start} is not UTF-8)") from None
    lines = [(k + 1, ln) for k, ln in enumerate(text.splitlines()) if ln.strip() and not ln.lstrip().startswith("#")]
    if len(lines) < 3:
        raise ParameterError(what, str(p), "a header 'name [unit], ...' and at least 2 rows")
    names, units = [], []
    for i, col in enumerate(lines[0][1].split(",")):
        m = _HEAD.match(col)
        if not m or not m.group(1):
            raise ParameterError(f"{what} {p}: header column {i + 1}", col.strip(),
                                 "'name [unit]', e.g. 't [s]', 'x [m]', 'acc_cg [m/s^2]'")
        if not m.group(2):
            raise ParameterError(f"{what} {p}: column {m.group(1)}", "no unit", "a unit in [ ] (m, m/s^2, g ...)")
        names.append(m.group(1))
        units.append(m.group(2))
    try:  # numpy's C parser; on any error the line-by-line check below names the first bad line
        values = np.loadtxt([ln for _, ln in lines[1:]], delimiter=",", dtype=np.float64, ndmin=2)
        if values.shape[1] == len(names):
            return tuple(names), tuple(units), values
    except ValueError:
        pass
    _first_bad_row(lines[1:], len(names), f"{what} {p}")
    raise ParameterError(f"{what} {p}", "unparsable rows", "numbers only, one per header column")


def _first_bad_row(lines: list[tuple[int, str]], n_cols: int, where: str) -> None:
    """ParameterError naming the first data line that is not ``n_cols`` numbers."""
    for line_no, ln in lines:
        parts = ln.split(",")
        if len(parts) != n_cols:
            raise ParameterError(f"{where}: line {line_no}", f"{len(parts)} values", f"{n_cols} columns")
        try:
            [float(c) for c in parts]
        except ValueError:
            raise ParameterError(f"{where}: line {line_no}", ln.strip()[:60], "numbers only") from None


def read(path: str | os.PathLike) -> ChannelSet:
    """A time-history CSV: first column time (``t`` or ``time``, in ``s`` or ``ms``), uniform."""
    p = Path(path)
    names, units, values = read_table(p)
    if names[0] not in ("t", "time"):
        raise ParameterError(f"csv file {p}: first column", names[0], "time: 't [s]'")
    unit, factor = si_unit(units[0], f"csv file {p}: column {names[0]}")
    if unit != "s":
        raise ParameterError(f"csv file {p}: unit of {names[0]}", units[0], "s or ms")
    rate = uniform_rate(values[:, 0] * factor, f"csv file {p}")
    return checked(ChannelSet(names[1:], units[1:], rate, values[:, 1:]), f"csv file {p}")


def write(path: str | os.PathLike, cs: ChannelSet) -> Path:
    """Write ``cs`` as ``t [s], name [unit], ...`` rows (``%.17g``: every float64 read back exactly)."""
    p = Path(path)
    cs = checked(cs, f"csv file {p}")
    p.parent.mkdir(parents=True, exist_ok=True)
    head = ",".join(["t [s]"] + [f"{n} [{u}]" for n, u in zip(cs.names, cs.units)])
    t = np.arange(cs.n) / cs.rate_hz
    np.savetxt(p, np.column_stack([t, cs.data]), delimiter=",", header=head, comments="", fmt="%.17g")
    return p
