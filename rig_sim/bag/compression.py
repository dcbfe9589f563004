"""Chunk compression of the bags we write: the ``compression=`` choices and zstd at a chosen level.

``"zstd"`` (level :data:`ZSTD_LEVEL`), ``"zstd:<level>"`` (-7..22), ``"lz4"`` or ``"none"``. The default is zstd's
first "fast" level, -1: on campaign-like bags it compresses about twice as fast as level 1 and three times as fast
as level 3 for a ratio a few per cent lower, and lower levels gain little more speed (``bench/bench_bag.py``'s table
of levels; figures in docs/performance.md, "Bag write and read"). The mcap writer has no level option, so its
``zstandard`` module reference is replaced by :class:`ZstdAtLevel`, which compresses at the level of the writer in
progress (a thread-local value; level 3, zstandard's own default, when no BagWriter is calling); its ``zlib`` by
zlib-ng's (:mod:`rig_sim.bag.checksum`) for the chunk CRCs.
"""

from __future__ import annotations

import threading
from typing import Any

import mcap.writer
import zstandard
from mcap.writer import CompressionType

from rig_sim.bag.checksum import ZLIB_FOR_MCAP

#: the mcap writer's compression of each method name
METHODS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
#: zstd level of ``compression="zstd"`` (measured: bench/bench_bag.py, see the module doc)
ZSTD_LEVEL = -1


class ZstdAtLevel:
    """Stands in for the ``zstandard`` module inside ``mcap.writer``: ``compress`` at the calling writer's level."""

    def __init__(self) -> None:
        self.local = threading.local()

    def __getattr__(self, name: str) -> Any:
        return getattr(zstandard, name)

    def compress(self, data: bytes, level: int | None = None) -> bytes:
        lvl = level if level is not None else getattr(self.local, "level", None)
        lvl = 3 if lvl is None else lvl
        cache = self.local.__dict__.setdefault("compressors", {})
        comp = cache.get(lvl)
        if comp is None:
            comp = cache[lvl] = zstandard.ZstdCompressor(level=lvl)
        return comp.compress(data)


#: the one stand-in; a writer sets ``ZSTD.local.level`` while the mcap writer may compress a chunk for it
ZSTD = ZstdAtLevel()
mcap.writer.zstandard = ZSTD  # type: ignore[assignment]
mcap.writer.zlib = ZLIB_FOR_MCAP  # type: ignore[assignment]  # zlib-ng's crc32 (rig_sim.bag.checksum)


def parse_compression(spec: str) -> tuple[str, int]:
    """``"zstd"``, ``"zstd:<level>"``, ``"lz4"``, ``"none"`` -> (method, zstd level).

    Raises:
        ValueError: naming the allowed values.
    """
    method, _, level = str(spec).partition(":")
    allowed = "allowed 'zstd', 'zstd:<level>' (-7..22), 'lz4', 'none'"
    if method not in METHODS or (level and method != "zstd"):
        raise ValueError(f"compression={spec!r} is invalid: {allowed}")
    if not level:
        return method, ZSTD_LEVEL
    try:
        lvl = int(level)
    except ValueError:
        raise ValueError(f"compression={spec!r} is invalid: {allowed}") from None
    if not -7 <= lvl <= 22:
        raise ValueError(f"compression={spec!r} is invalid: {allowed}")
    return method, lvl
