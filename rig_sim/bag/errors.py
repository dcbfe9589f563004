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
