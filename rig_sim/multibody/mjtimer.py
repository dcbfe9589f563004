"""MuJoCo's profiler clock off while the twins run.

MuJoCo times every stage of every model evaluation through the C callback ``mjcb_time`` (``mujoco.h``; NULL =
no timing). The Python bindings install a clock there at import, so each RK4 step of a twin reads the clock
~100 times (a quarter to a third of the step's CPU time for these small models); the readings only fill
``mjData.timer``, which nothing here uses, so the results are the same bit for bit without it.
:func:`profiler_clock_off` sets the callback to NULL for the duration of a ``with`` block and restores it; where
the library or its symbol cannot be found it changes nothing.
"""

from __future__ import annotations

import ctypes
import glob
import os
from collections.abc import Iterator
from contextlib import contextmanager

import mujoco

_POINTER: ctypes.c_void_p | None = None
_LOOKED = False


def _callback_pointer() -> ctypes.c_void_p | None:
    """The C global ``mjcb_time`` of the libmujoco the bindings loaded (None if not found)."""
    global _POINTER, _LOOKED
    if not _LOOKED:
        _LOOKED = True
        here = os.path.dirname(mujoco.__file__)
        for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
            for path in sorted(glob.glob(os.path.join(here, pattern))):
                try:
                    _POINTER = ctypes.c_void_p.in_dll(ctypes.CDLL(path), "mjcb_time")
                    return _POINTER
                except (OSError, ValueError):
                    continue
    return _POINTER


@contextmanager
def profiler_clock_off() -> Iterator[None]:
    """Within the block MuJoCo does not read the clock for its profiler timers (``mjData.timer`` stays 0)."""
    ptr = _callback_pointer()
    if ptr is None:
        yield
        return
    saved = ptr.value
    ptr.value = None
    try:
        yield
    finally:
        ptr.value = saved
