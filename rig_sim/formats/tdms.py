"""NI TDMS (LabVIEW rigs) on ``nptdms``: read.

Every channel of every group, named ``channel`` (or ``group/channel`` when two groups share a channel name),
unit from the ``unit_string`` property, rate from the waveform property ``wf_increment`` [s], or, for channels
without waveform timing, from the file's one time channel (``time`` / ``t``, uniform; not returned as a channel).
Without either the file is refused (its samples have no time). All channels: one rate, one length.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from rig_sim.errors import ParameterError
from rig_sim.formats.base import ChannelSet, checked, uniform_rate

#: names of a time channel (any case), used when the channels carry no waveform timing
_TIME_NAMES = ("time", "t")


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
    time_ch = [c for _, c in chans if c.name.lower() in _TIME_NAMES]
    data_ch = [(g, c) for g, c in chans if c.name.lower() not in _TIME_NAMES]
    if not data_ch:
        raise ParameterError("tdms file", str(p), "at least one channel besides time")
    short = [c.name for _, c in data_ch]
    names, units, cols, steps = [], [], [], []
    for group, c in data_ch:
        name = c.name if short.count(c.name) == 1 else f"{group}/{c.name}"
        inc = c.properties.get("wf_increment")
        if inc is None and len(time_ch) == 1:  # no waveform timing: the file's time channel gives the rate
            inc = 1.0 / uniform_rate(np.asarray(time_ch[0][:], dtype=np.float64), f"tdms file {p}")
        if inc is None:
            raise ParameterError(f"tdms file {p}: channel {name}", "no wf_increment", "waveform timing "
                                 "(wf_increment [s]) on every channel, or one time channel")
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
