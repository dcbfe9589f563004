"""The MCAP file of a bag being written: unbuffered, whole records only.

The mcap writer only writes whole records (the header at start, then each chunk with its message indexes when the
chunk is full, metadata records, the summary at close), and this file object hands every write to the operating
system at once: each finished chunk survives a SIGKILL of the process (``fsync=True`` also makes it survive a power
cut). A write that fails (disk full, file too large) is cut off the file again (``ftruncate`` to the end of the
last whole record), so the file never ends in part of a record -- but for a SIGKILL inside a write: Linux may end a
write of many pages early on a fatal signal, and nothing runs after it. That part of a record follows the last whole
one; the reader stops before it, and metadata.yaml (``rig_sim.bag.metafile``) counts only the whole records.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Any


class DirectFile:
    """Unbuffered binary file for the mcap writer: every ``write`` goes to the OS immediately.

    Deliberately not an ``io.RawIOBase`` (the mcap writer would wrap that in a buffer).
    """

    def __init__(self, path: Path, fsync: bool) -> None:
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self.pos = 0
        self.fsync = fsync
        #: called before every write (BagWriter: metadata.yaml's next text is prepared before the data reaches the file)
        self.before_write: Any = None

    def write(self, data: bytes | memoryview) -> int:
        view = memoryview(data)
        total = len(view)
        if self.before_write is not None and total:
            self.before_write()
        try:
            while view:
                n = os.write(self.fd, view)
                view = view[n:]
        except OSError:
            self.cut(self.pos)  # the part that was written is not a whole record: the file ends before it
            raise
        self.pos += total
        if self.fsync and total:
            os.fsync(self.fd)
        return total

    def tell(self) -> int:
        return self.pos

    def cut(self, pos: int) -> None:
        """Shorten the file to ``pos`` bytes (the end of a whole record); frees what a failed write took."""
        with contextlib.suppress(OSError):
            os.ftruncate(self.fd, pos)
            os.lseek(self.fd, pos, os.SEEK_SET)
            self.pos = pos

    def flush(self) -> None:
        if self.fsync:
            os.fsync(self.fd)

    def close(self) -> None:
        if self.fd >= 0:
            if self.fsync:  # otherwise the OS has every byte (SIGKILL-safe); a campaign writes 1000s of bags
                os.fsync(self.fd)
            os.close(self.fd)
            self.fd = -1
