"""Size checks before allocation: refuse a run whose arrays would not fit this machine, naming what it needs.

A request for more memory than the machine has ends in a MemoryError (or the kernel's OOM killer) after seconds
or minutes of work; checked first, it is one line that says how many bytes were asked for and how many the
machine has. Only the standard library (``/proc/meminfo``, ``os.sysconf``).
"""

from __future__ import annotations

import os

from rig_sim.errors import ParameterError

#: a run may take at most this share of the memory available now [-] (the rest: the OS, the other processes)
SHARE = 0.8


def machine_bytes() -> tuple[int, int]:
    """(total, available now) memory of this machine [bytes] (available = MemAvailable; total if unknown)."""
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return total, int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return total, total


def gb(n: float) -> str:
    """``n`` bytes in GB (10^9), e.g. ``'25.3 GB'``."""
    return f"{n / 1e9:.1f} GB" if n >= 1e8 else f"{n / 1e6:.1f} MB"


def check(field: str, value: object, needed: float, what: str) -> None:
    """Raise ParameterError naming ``field=value`` when ``needed`` bytes (``what`` they are for) exceed
    :data:`SHARE` of the memory available now."""
    total, avail = machine_bytes()
    if needed > SHARE * avail:
        raise ParameterError(field, value, f"a size whose {what} fits this machine: it needs ~{gb(needed)}, the "
                                           f"machine has {gb(total)} ({gb(avail)} available now)")
