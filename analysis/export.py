"""Export a bag's sample streams to the files test engineers already use: ``python -m analysis export BAG --to
rsp|mf4|csv [-o FILE] [--topics T ...]``.

Every per-sample field of the block streams (``/rig/actuator_state``, ``/suspension/sensors``,
``/suspension/state``; blocks flattened to one row per sample by the bag reader) becomes one channel named
``<topic>/<field>`` with the field's dots as slashes (``/rig/actuator_state/fl/displacement``,
``/suspension/sensors/acc_cg``: the naming PlotJuggler gives ROS topics), with its unit from the ``[unit]``
comment of the .msg definition (``-`` for fields without one: flags, geometry_model), at the bag's sample rate.
Streams of one bag share the sample index; only the indices every exported stream holds are written (the number
dropped is stated). Formats: RPC III (``.rsp``, int16 to half an LSB of each channel's peak), MDF4 (``.mf4``,
float64, exact), CSV (``t [s], name [unit], ...``, ``%.17g``, exact) -- ``rig_sim.formats``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rig_sim import topics
from rig_sim.bag.reader import BagError, open_bag
from rig_sim.errors import ParameterError, one_of
from rig_sim.formats import ChannelSet, base, write_channels

from .summary.compute import _msg_units

#: --to -> file extension
FORMATS = {"rsp": ".rsp", "mf4": ".mf4", "csv": ".csv"}


def bag_channels(bag_path: str | Path, wanted: Sequence[str] | None = None, log=print) -> ChannelSet:
    """The per-sample channels of a bag's block streams (``wanted`` topics, default every block stream it has)."""
    with open_bag(bag_path) as bag:
        names = [t for t in (wanted or topics.STREAMS) if t in bag.topics]
        missing = [t for t in (wanted or ()) if t not in bag.topics]
        if missing or not names:
            raise ParameterError("export --topics", missing or list(wanted or topics.STREAMS),
                                 f"block streams of the bag: {[t for t in topics.STREAMS if t in bag.topics]}")
        streams = bag.read_many(names)
        types = {t: bag.topics[t].type for t in names}
    common = streams[names[0]].index
    for t in names[1:]:
        common = np.intersect1d(common, streams[t].index)
    if common.size < 2:
        raise ParameterError("export", str(bag_path), "streams sharing at least 2 sample indices")
    cols, chan, units, t_s = [], [], [], None
    for t in names:
        s = streams[t]
        keep = np.isin(s.index, common)
        if keep.sum() < len(s):
            log(f"{t}: {len(s) - int(keep.sum())} samples not in every stream, not exported")
        if t_s is None:  # from integer ns: float seconds of a wall-clock stamp keep only ~0.2 us
            t_ns = np.asarray(s.t_ns[keep], dtype=np.int64)
            t_s = (t_ns - t_ns[0]) * 1e-9
        unit_of = _msg_units(types[t])
        for field, values in s.fields.items():
            arr = np.asarray(values)
            if arr.ndim != 1 or arr.dtype.kind not in "biuf":
                continue
            chan.append(f"{t}/{field.replace('.', '/')}")
            units.append(unit_of.get(field, "-"))
            cols.append(arr[keep].astype(np.float64))
    rate = base.uniform_rate(t_s, f"bag {bag_path}")
    return base.checked(ChannelSet(tuple(chan), tuple(units), rate, np.column_stack(cols)), f"bag {bag_path}")


def export(bag_path: str | Path, fmt: str, out: str | Path | None = None, wanted: Sequence[str] | None = None,
           log=print) -> Path:
    """Write the bag's channels as ``fmt`` (rsp, mf4, csv) to ``out`` (default ``<bag>.<ext>``); the path."""
    if fmt not in FORMATS:
        raise ParameterError("--to", fmt, one_of(sorted(FORMATS)))
    src = Path(bag_path)
    dst = Path(out) if out else src.with_name(src.stem + FORMATS[fmt]) if src.suffix == ".mcap" else \
        src.parent / (src.name + FORMATS[fmt])
    if dst.suffix.lower() != FORMATS[fmt]:
        raise ParameterError("-o", str(dst), f"a {FORMATS[fmt]} file for --to {fmt}")
    cs = bag_channels(src, wanted, log)
    write_channels(dst, cs)
    log(f"{dst}: {len(cs.names)} channels x {cs.n} samples at {cs.rate_hz:g} Hz")
    return dst


def add_parser(sub) -> None:
    """The ``export`` subcommand of ``python -m analysis``."""
    p = sub.add_parser("export", help="a bag's sample streams to RPC III (.rsp), MDF4 (.mf4) or CSV (PlotJuggler)")
    p.add_argument("bag", help="bag directory or .mcap file")
    p.add_argument("--to", required=True, choices=sorted(FORMATS), help="file format")
    p.add_argument("-o", "--output", default=None, help="file to write (default <bag>.<ext> beside the bag)")
    p.add_argument("--topics", nargs="+", default=None, help=f"block streams to export (default {topics.STREAMS})")
    p.set_defaults(fn=cmd_export)


def cmd_export(args: argparse.Namespace) -> int:
    """Run ``export``; 2 with one line on stderr for bad input or an unreadable bag (nothing written)."""
    try:
        export(args.bag, args.to, args.output, args.topics)
    except (ParameterError, BagError) as exc:
        print(f"analysis: export: {exc}", file=sys.stderr)
        return 2
    return 0
