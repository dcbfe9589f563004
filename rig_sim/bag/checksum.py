"""CRC-32 (the zlib / IEEE 802.3 polynomial MCAP uses) at memory speed: zlib-ng's SIMD ``crc32``.

The standard library's ``zlib.crc32`` is slower than zstd itself on a campaign-like bag's chunk records (in
the write and again in the read); ``zlib_ng.zlib_ng.crc32`` gives the same values an order of magnitude faster
(``bench/bench_bag.py``; figures in docs/performance.md, "Bag write and read"). :data:`ZLIB_FOR_MCAP` stands in
for the ``zlib`` module inside ``mcap.writer``, so the mcap writer's chunk, data-section and summary CRCs use it
too.
"""

from __future__ import annotations

import zlib
from typing import Any

from zlib_ng.zlib_ng import crc32

__all__ = ["ZLIB_FOR_MCAP", "crc32"]


class _Zlib:
    """The ``zlib`` module with zlib-ng's ``crc32`` (everything else is zlib's own)."""

    crc32 = staticmethod(crc32)

    def __getattr__(self, name: str) -> Any:
        return getattr(zlib, name)


ZLIB_FOR_MCAP = _Zlib()
