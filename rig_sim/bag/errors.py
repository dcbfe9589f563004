"""The reader's two outcomes besides data: :class:`BagError` (cannot be read) and :class:`BagWarning` (read, with
something skipped or repaired), and the one way a warning is raised."""

from __future__ import annotations

import warnings


class BagError(RuntimeError):
    """A bag cannot be read (corrupt, not MCAP, no such topic, undecodable type); names the file/topic."""


class BagWarning(UserWarning):
    """Something in a bag was skipped or repaired while reading (truncated tail, bad metadata.yaml...)."""


def warn(msg: str) -> None:
    """Warn ``msg`` as a :class:`BagWarning`, attributed to the code that opened or read the bag."""
    warnings.warn(BagWarning(msg), stacklevel=4)


def one_line_warnings(prog: str) -> None:
    """Print every warning of this process (a :class:`BagWarning` above all) as a user reads it: one line
    ``<prog>: warning: <message>``, without Python's internal file:line and source line (entry points call it)."""

    def one_line(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                 line: str | None = None) -> str:
        return f"{prog}: warning: {' '.join(str(message).split())}\n"

    warnings.formatwarning = one_line
