"""NI TDMS (LabVIEW rigs) on ``nptdms``: read.

Every channel of every group, named ``channel`` (or ``group/channel`` when two groups share a channel name),
unit from the ``unit_string`` property, rate from the waveform property ``wf_increment`` [s] (a channel without
waveform timing is refused: a TDMS file's samples have no time otherwise). All channels: one rate, one length.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from rig_sim.errors import ParameterError
from rig_sim.formats.base import ChannelSet, checked


def read(path: str | os.PathLike) -> ChannelSet:
    """The channels of a TDMS file: names, units (``unit_string``), 1 / ``wf_increment``, samples (n, ch)."""
    from nptdms import TdmsFile

    p = Path(path)
    if not p.is_file():
        raise ParameterError("tdms file", str(path), "an existing TDMS file")
    try:
        f = TdmsFile.read(str(p))
        chans = [(g.name, c) for g in f.groups() for c in g.channels()]
    except Exception as exc:  # nptdms raises ValueError, struct.error, KeyError... on damaged files
        raise ParameterError("tdms file", f"{p}: {type(exc).__name__}: {exc}", "a readable TDMS file") from None
    if not chans:
        raise ParameterError("tdms file", str(p), "at least one channel")
    short = [c.name for _, c in chans]
    names, units, cols, steps = [], [], [], []
    for group, c in chans:
        name = c.name if short.count(c.name) == 1 else f"{group}/{c.name}"
        inc = c.properties.get("wf_increment")
        if inc is None:
            raise ParameterError(f"tdms file {p}: channel {name}", "no wf_increment", "waveform timing "
                                 "(wf_increment [s]) on every channel")
        names.append(name)
        units.append(str(c.properties.get("unit_string", "")))
        cols.append(np.asarray(c[:], dtype=np.float64))
        steps.append(float(inc))
    if len({x.size for x in cols}) != 1:
        raise ParameterError(f"tdms file {p}", f"channel lengths {sorted({x.size for x in cols})}",
                             "the same number of samples in every channel")
    if max(steps) - min(steps) > 1e-9 * max(steps):
        raise ParameterError(f"tdms file {p}", f"wf_increment {min(steps)}..{max(steps)} s", "one sample rate")
    if not steps[0] > 0.0:
        raise ParameterError(f"tdms file {p}: wf_increment", steps[0], "> 0 s")
    return checked(ChannelSet(tuple(names), tuple(units), 1.0 / steps[0], np.column_stack(cols)), f"tdms file {p}")
