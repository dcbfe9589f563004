"""ASAM MDF4 (``.mf4``: what vehicle DAQs log) on ``asammdf``: read and write.

Written as MDF 4.10 with one channel group (one time base, master channel ``time`` [s]) holding every channel
with its name and unit. Read: every non-master channel of every group; all must share one uniform time base
(a DAQ file with several rates is refused with the rates; resample it in the DAQ software first).
"""

from __future__ import annotations

import gc
import os
import sys
from pathlib import Path

import numpy as np

from rig_sim.errors import ParameterError
from rig_sim.formats.base import ChannelSet, checked, uniform_rate

_ALLOWED = "a readable ASAM MDF file (.mf4)"


def read(path: str | os.PathLike) -> ChannelSet:
    """The channels of an MDF file on their common time base: names, units, rate [Hz], samples (n, ch)."""
    p = Path(path)
    if not p.is_file():
        raise ParameterError("mdf file", str(path), "an existing MDF file")
    mdf = _open(p)
    try:
        wanted = [(None, gi, ci) for gi, group in enumerate(mdf.groups) for ci in range(len(group.channels))
                  if ci != mdf.masters_db.get(gi)]
        signals = mdf.select(wanted) if wanted else []  # one pass per group (get() re-reads it per channel)
    finally:
        mdf.close()
    names, units, cols, times = [], [], [], None
    for sig in signals:
        if times is None:
            times = np.asarray(sig.timestamps, dtype=np.float64)
        elif sig.timestamps.shape != times.shape or not np.allclose(sig.timestamps, times, rtol=0,
                                                                    atol=1e-9 * max(1.0, times[-1])):
            raise ParameterError(f"mdf file {p}: channel {sig.name}", f"{sig.timestamps.size} samples on another "
                                 "time base", f"one time base for every channel ({times.size} samples); resample "
                                 "in the DAQ software first")
        names.append(str(sig.name))
        units.append(str(sig.unit))
        cols.append(np.asarray(sig.samples, dtype=np.float64))
    if not cols:
        raise ParameterError("mdf file", str(p), "at least one channel")
    rate = uniform_rate(times, f"mdf file {p}")
    return checked(ChannelSet(tuple(names), tuple(units), rate, np.column_stack(cols)), f"mdf file {p}")


def _open(p: Path):
    """``asammdf.MDF`` of ``p``, or a one-line ParameterError. A failed ``MDF()`` leaves a half-built object whose
    ``__del__`` raises AttributeError wherever it is finally freed, in a reference cycle, so possibly inside
    another library's C code (there it corrupts CPython 3.11's AST recursion count): it is collected here, once
    the exception is gone, with the unraisable noise of that ``__del__`` muted."""
    from asammdf import MDF

    hook = sys.unraisablehook
    sys.unraisablehook = lambda _unraisable: None
    try:
        try:
            return MDF(str(p))
        except Exception as exc:  # asammdf raises many types (MdfException, struct.error, ValueError) on bad files
            failure = f"{type(exc).__name__}: {exc}"
        gc.collect()
    finally:
        sys.unraisablehook = hook
    raise ParameterError("mdf file", f"{p}: {failure}", _ALLOWED)


def write(path: str | os.PathLike, cs: ChannelSet, comment: str = "rig_sim") -> Path:
    """Write ``cs`` as MDF 4.10, one channel group (master ``time`` [s] = k / rate); float64 samples."""
    from asammdf import MDF, Signal

    p = Path(path)
    cs = checked(cs, f"mdf file {p}")
    t = np.arange(cs.n) / cs.rate_hz
    mdf = MDF(version="4.10")
    try:
        mdf.append([Signal(np.ascontiguousarray(cs.data[:, i]), t, name=n, unit=u)
                    for i, (n, u) in enumerate(zip(cs.names, cs.units))], comment=comment)
        p.parent.mkdir(parents=True, exist_ok=True)
        mdf.save(str(p), overwrite=True)
    finally:
        mdf.close()
    return p
