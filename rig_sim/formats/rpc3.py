"""MTS RPC III time histories (``.rsp`` responses, ``.drv`` drives) on the ``rpc3-file`` library.

RPC III (MTS's format): a header of 128-byte records (32-byte keyword, 96-byte value; ``FORMAT``,
``NUM_HEADER_BLOCKS``, ``NUM_PARAMS`` first), then the samples in groups of ``PTS_PER_GROUP`` points per channel,
channel after channel, as int16 with a per-channel ``SCALE.CHAN_n`` (value = int * scale; ``INT_FULL_SCALE``
32752 is the largest integer the writer uses) or as float32. One ``DELTA_T`` [s] for every channel.

Reading: the library's reader; its errors (truncated file, missing keyword) become one-line ``ParameterError``s
and int16 samples on the rail (|int| >= 32767: a saturated channel) are reported per channel with their count
(``FormatWarning``). The length is ``SAMPLES`` when the header has it, else FRAMES x PTS_PER_FRAME: the
library's guess of the padding from repeated last values is not used (a drive that ends at rest repeats its last
value too). Writing: int16 (the format's default, what every RPC program reads), each channel scaled so
its peak is the full scale, so a value is kept to half an LSB = peak / (2 * 32752); ``.drv`` files are written
with ``TIME_TYPE`` ``DRIVE``.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import rpc3 as _rpc3
import rpc3.rpc3 as _rpc3_impl

from rig_sim.errors import ParameterError
from rig_sim.formats.base import ChannelSet, FormatWarning, checked

#: |int16| at or beyond this is on the rail: the channel was clipped when it was quantised
INT16_RAIL = 32767
#: the library's (and MTS's) integer full scale: the peak of a channel is written as +-32752
INT_FULL_SCALE = _rpc3_impl._INT_FULL_SCALE
#: the longest keyword value of a header record (96 bytes with its terminating NUL)
_VALUE_CHARS = 95
# the library draws a tqdm bar on stderr for every read and write; a rig log wants none
_rpc3_impl.progressbar = False

_ALLOWED = "a complete RPC III time history (.rsp / .drv)"


def read(path: str | os.PathLike) -> ChannelSet:
    """The channels of an RPC III file: names (``DESC.CHAN_n``), units (``UNITS.CHAN_n``), 1 / ``DELTA_T``,
    samples (n, ch) as float64. Clipped int16 channels are reported (``FormatWarning``, with the count)."""
    p = Path(path)
    if not p.is_file():
        raise ParameterError("rpc3 file", str(path), "an existing RPC III file")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            channels, params = _rpc3.read(str(p), strip=False)
    except (_rpc3.FileFormatError, ValueError, UnicodeDecodeError) as exc:
        raise ParameterError("rpc3 file", f"{p}: {exc}", _ALLOWED) from None
    except KeyError as exc:
        raise ParameterError("rpc3 file", f"{p}: header keyword {exc} missing", _ALLOWED) from None
    except (IndexError, TypeError) as exc:
        raise ParameterError("rpc3 file", f"{p}: unreadable header ({exc})", _ALLOWED) from None
    for w in caught:
        warnings.warn(FormatWarning(f"{p}: {' '.join(str(w.message).split())}"), stacklevel=2)
    if not channels:
        raise ParameterError("rpc3 file", str(p), "at least one channel")
    data = np.column_stack([np.asarray(ch.data, dtype=np.float64) for ch in channels])
    if params.get("DATA_TYPE", "SHORT_INTEGER") == "SHORT_INTEGER":
        _report_clipped(p, channels, data)
    cs = ChannelSet(tuple(str(ch.name) for ch in channels), tuple(str(ch.unit) for ch in channels),
                    1.0 / float(params["DELTA_T"]), data)
    return checked(cs, f"rpc3 file {p}")


def _report_clipped(p: Path, channels, data: np.ndarray) -> None:
    """FormatWarning per channel with samples on the int16 rail (the integer = value / SCALE)."""
    for i, ch in enumerate(channels):
        scale = float(ch.resolution)
        if not scale > 0.0:
            continue
        n = int(np.count_nonzero(np.abs(np.rint(data[:, i] / scale)) >= INT16_RAIL))
        if n:
            warnings.warn(FormatWarning(f"{p}: channel {ch.name}: {n} samples clipped (int16 at +-{INT16_RAIL})"),
                          stacklevel=3)


def write(path: str | os.PathLike, cs: ChannelSet, time_type: str | None = None) -> Path:
    """Write ``cs`` as an int16 RPC III file (``.rsp``/``.rpc``: TIME_TYPE RESPONSE; ``.drv``: DRIVE, unless
    ``time_type`` says). The file is complete or absent (written beside it, then renamed)."""
    p = Path(path)
    cs = checked(cs, f"rpc3 file {p}")
    for text in cs.names + cs.units:
        if len(text) > _VALUE_CHARS or not text.isascii():
            raise ParameterError("rpc3 channel name/unit", text, f"ASCII, at most {_VALUE_CHARS} characters")
    kind = time_type or ("DRIVE" if p.suffix.lower() == ".drv" else "RESPONSE")
    if kind not in ("RESPONSE", "DRIVE"):
        raise ParameterError("rpc3 time_type", kind, "RESPONSE or DRIVE")
    dt = 1.0 / cs.rate_hz
    chans = [_rpc3.Channel(name=n, unit=u, dt=dt, data=np.ascontiguousarray(cs.data[:, i]))
             for i, (n, u) in enumerate(zip(cs.names, cs.units))]
    # the library appends ".rpc" to any other extension (.drv): write a temporary .rsp, then rename it
    tmp = p.with_name(p.name + ".part.rsp")
    p.parent.mkdir(parents=True, exist_ok=True)
    try:
        _rpc3.write(str(tmp), chans, datatype=int, overwrite=True, extra_params={"TIME_TYPE": kind})
        os.replace(tmp, p)
    finally:
        tmp.unlink(missing_ok=True)
    return p
