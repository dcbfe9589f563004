"""Measured-data files in and out, one small module per format on the library made for it.

    from rig_sim import formats
    names, units, rate_hz, data = formats.read_channels("road_measured.rsp")   # data (n, channels)
    formats.write_channels("out/drive.drv", formats.ChannelSet(names, units, rate_hz, data))

By extension: ``.rsp``, ``.drv``, ``.rpc``, ``.tim`` RPC III (``rpc3``, read + write); ``.mf4``, ``.mdf`` ASAM
MDF4 (``mdf4``, read + write); ``.tdms`` NI TDMS (``tdms``, read); ``.csv`` (``csvfile``, ``t [s], name [unit]``,
read + write). ``crg`` reads OpenCRG road surfaces (a road, not channels: ``rig_sim.rig.measured``).
Units are returned as the file states them; ``units.to_si`` converts (an unknown unit is an error).
This room sits in the core: it imports numpy, the format libraries and rig_sim's facts only.
"""

from __future__ import annotations

import os
from pathlib import Path

from rig_sim.errors import ParameterError
from rig_sim.formats import csvfile, mdf4, rpc3, tdms
from rig_sim.formats.base import ChannelSet, FormatWarning, checked, resample
from rig_sim.formats.units import SI_UNITS, si_unit, to_si

__all__ = [
    "READERS",
    "SI_UNITS",
    "WRITERS",
    "ChannelSet",
    "FormatWarning",
    "checked",
    "is_channel_file",
    "read_channels",
    "resample",
    "si_unit",
    "to_si",
    "write_channels",
]

#: extension -> reader(path) -> ChannelSet
READERS = {".rsp": rpc3.read, ".drv": rpc3.read, ".rpc": rpc3.read, ".tim": rpc3.read,
           ".mf4": mdf4.read, ".mdf": mdf4.read, ".tdms": tdms.read, ".csv": csvfile.read}
#: extension -> writer(path, ChannelSet) -> Path
WRITERS = {".rsp": rpc3.write, ".drv": rpc3.write, ".rpc": rpc3.write, ".mf4": mdf4.write, ".csv": csvfile.write}


def _ext(path: str | os.PathLike, table: dict, verb: str) -> str:
    ext = Path(path).suffix.lower()
    if ext not in table:
        raise ParameterError(f"file to {verb}", str(path), f"one of the extensions {sorted(table)}")
    return ext


def is_channel_file(path: str | os.PathLike) -> bool:
    """True if ``path``'s extension is one ``read_channels`` reads."""
    return Path(path).suffix.lower() in READERS


def read_channels(path: str | os.PathLike) -> ChannelSet:
    """The channels of a measured-data file, chosen by extension: ``(names, units, rate_hz, data[n, ch])``."""
    return READERS[_ext(path, READERS, "read")](path)


def write_channels(path: str | os.PathLike, cs: ChannelSet) -> Path:
    """Write ``cs`` in the format of ``path``'s extension (``.rsp``/``.drv``/``.rpc``, ``.mf4``, ``.csv``)."""
    return WRITERS[_ext(path, WRITERS, "write")](path, cs)
