"""Post drives in measured-data files: the four posts' displacement as channels of an RPC III ``.drv`` / ``.rsp``
(or any file ``read_channels`` reads but CSV, whose drive layout is ``t, fl, fr, rl, rr``: rig_sim.rig.profiles).

Channels are matched to the posts by name (``FL`` or ``.../fl``, any case, any order); a file with exactly four
unnamed-as-posts channels is taken in the order FL, FR, RL, RR. Units: any length unit, converted to m.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from rig_sim.errors import ParameterError
from rig_sim.formats import READERS, ChannelSet, read_channels, to_si, write_channels
from rig_sim.formats.base import uniform_rate
from rig_sim.layout import POST_LABELS, POSTS

#: drive-file extensions read here (the CSV drive has its own layout)
DRIVE_EXTENSIONS = tuple(sorted(ext for ext in READERS if ext != ".csv"))


def _post_order(names: tuple[str, ...], where: str) -> list[int]:
    """Index of the FL, FR, RL, RR channel in ``names``."""
    short = [n.replace(".", "/").rsplit("/", 1)[-1].lower() for n in names]
    if sorted(short) == sorted(POSTS):
        return [short.index(p) for p in POSTS]
    if len(names) == 4:
        return [0, 1, 2, 3]
    raise ParameterError(f"drive_file {where}: channels", list(names), f"four post channels {list(POST_LABELS)}")


def read_posts(path: str | os.PathLike) -> np.ndarray:
    """(n, 5) rows ``t, fl, fr, rl, rr`` [s, m] of a drive in a measured-data file, t = k / rate from 0."""
    where = str(path)
    cs = to_si(read_channels(path), f"drive_file {where}")
    order = _post_order(cs.names, where)
    for i in order:
        if cs.units[i] != "m":
            raise ParameterError(f"drive_file {where}: unit of {cs.names[i]}", cs.units[i], "a length (m, mm)")
    t = np.arange(cs.n) / cs.rate_hz
    return np.column_stack([t, cs.data[:, order]])


def write_posts(path: str | os.PathLike, t: np.ndarray, z: np.ndarray) -> Path:
    """Write post displacements ``z`` (4, n) [m] sampled at the uniform times ``t`` [s] as channels FL, FR, RL, RR
    in the format of ``path``'s extension (``.drv``: an RPC III drive)."""
    rate = uniform_rate(t, f"drive {path}")
    return write_channels(path, ChannelSet(POST_LABELS, ("m",) * len(POSTS), rate, np.asarray(z, float).T))
