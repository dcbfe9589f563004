"""Buffers that :meth:`rig_sim.bag.writer.BagWriter.reserve` lends out and takes back, kept from bag to bag.

A campaign writes thousands of bags, each run's block messages encoded straight into one buffer from which the mcap
writer takes them; a fresh buffer costs a page fault per 4 KiB, a kept one has its pages mapped already.
"""

from __future__ import annotations

import threading

_KEPT: list[bytearray] = []
_LOCK = threading.Lock()
#: a buffer larger than this [bytes] is not kept
KEEP_MAX = 256 << 20


def take(size: int) -> bytearray:
    """A buffer of >= ``size`` bytes: a kept one if it is large enough, else a new one (at least 1 MiB)."""
    with _LOCK:
        for i, buf in enumerate(_KEPT):
            if len(buf) >= size:
                return _KEPT.pop(i)
    return bytearray(max(size, 1 << 20))


def give_back(buf: bytearray) -> None:
    """Keep ``buf`` for a later :func:`take` (the two largest are kept)."""
    with _LOCK:
        if len(buf) <= KEEP_MAX:
            _KEPT.append(buf)
            _KEPT.sort(key=len)
            del _KEPT[:-2]
