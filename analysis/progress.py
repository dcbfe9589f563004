"""Progress of a long loop on stderr: tqdm's bar on a terminal, plain lines elsewhere.

A bar redraws one line with carriage returns; piped into a CI log or a file that becomes one run-on line of
updates. Off a terminal :class:`Lines` writes one line per 10 % of the work instead, and one at least every
``heartbeat_s`` seconds while the share does not move, so a slow stage is never silent for long.
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

__all__ = ["Lines", "bar"]


class Lines:
    """The tqdm calls a campaign uses (``update``, ``close``) as plain progress lines (see the module doc)."""

    def __init__(self, total: int, initial: int = 0, desc: str = "", unit: str = "it", file: TextIO | None = None,
                 heartbeat_s: float = 10.0) -> None:
        self.total, self.n, self.desc, self.unit = max(int(total), 0), int(initial), desc, unit
        self.file = file or sys.stderr
        self.heartbeat_s = heartbeat_s
        self.t0 = self.t_last = time.monotonic()
        self.decile = self._decile()

    def _decile(self) -> int:
        return 10 * self.n // self.total if self.total else 10

    def _line(self) -> None:
        pct = 100 * self.n // self.total if self.total else 100
        elapsed = time.monotonic() - self.t0
        print(f"{self.desc}: {pct:3d} % ({self.n}/{self.total} {self.unit}, {elapsed:.0f} s)", file=self.file,
              flush=True)
        self.t_last = time.monotonic()

    def update(self, k: int = 1) -> None:
        """``k`` more units done: a line when a new 10 % is reached or the heartbeat is due."""
        self.n += int(k)
        d = self._decile()
        if d > self.decile or time.monotonic() - self.t_last >= self.heartbeat_s:
            self.decile = max(d, self.decile)
            self._line()

    def close(self) -> None:
        """The last line, if the work did not end on a 10 % step already printed."""
        if self.n and (self.decile < 10 or self.n < self.total):
            self._line()


def bar(total: int, initial: int = 0, desc: str = "", unit: str = "it", file: TextIO | None = None) -> Any:
    """tqdm on a terminal (``file`` a TTY, default stderr), :class:`Lines` otherwise."""
    out = file or sys.stderr
    if out.isatty():
        from tqdm import tqdm

        return tqdm(total=total, initial=initial, unit=unit, desc=desc, file=out, smoothing=0)
    return Lines(total, initial, desc, unit, out)
