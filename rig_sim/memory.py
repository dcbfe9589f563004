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


def check(field: str, value: object, needed: float, what: str, detail: str = "") -> None:
    """Raise ParameterError naming ``field=value`` when ``needed`` bytes exceed :data:`SHARE` of the memory available
    now: "allowed <what> that fits in this machine's memory (...); this one needs ~N GB<detail>"."""
    total, avail = machine_bytes()
    if needed > SHARE * avail:
        raise ParameterError(field, value, f"{what} that fits in this machine's memory ({gb(total)}, {gb(avail)} "
                                           f"available now); this one needs ~{gb(needed)}{detail}")


def track_bytes(duration: float, sample_period: float) -> float:
    """Memory of a live test's command track [bytes]: displacement, velocity and acceleration (float64) of 4 posts
    per sample, three times (the track, the pre-flight's copy, the servo's measured motion)."""
    return (duration / sample_period + 1) * 4 * 3 * 8 * 3
