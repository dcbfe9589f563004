"""A bag's ``metadata.yaml`` kept in step with its MCAP file while the file grows.

It is replaced atomically (a temporary file renamed over it) at open, after every finished chunk and at close, so a
SIGKILL or a full disk leaves a parseable file whose counts are those of the messages in the MCAP file. Before a
write reaches the MCAP file, the next text (with every message counted so far, all of them in the chunk being
written) goes to ``metadata.yaml.tmp`` (:meth:`MetadataFile.prepare`); after it only the rename is left
(:meth:`MetadataFile.commit`): the moment in which a SIGKILL leaves metadata.yaml one chunk behind its file is one
``rename`` long, and ``python -m analysis reindex`` (:func:`rig_sim.bag.reindex.reindex`) rebuilds it from the file,
as ``ros2 bag reindex`` does. When even that small file cannot be written any more, the writer cuts the MCAP file
back to :attr:`MetadataFile.pos`, the size the metadata.yaml on disk describes.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable
from pathlib import Path

from rig_sim.bag.bagmeta import nested, write_atomic, write_file


class MetadataFile:
    """``<bag>/metadata.yaml`` of a bag being written (``fsync``: also fsync each text written)."""

    def __init__(self, bag_dir: Path, fsync: bool) -> None:
        self.path = bag_dir / "metadata.yaml"
        self.tmp = bag_dir / "metadata.yaml.tmp"
        self.fsync = fsync
        #: (messages, topics) that the metadata.yaml on disk counts, and those of the text prepared in ``tmp``
        self.state: tuple[int, int] = (0, 0)
        self.prepared: tuple[int, int] | None = None
        #: MCAP file size [bytes] that the metadata.yaml on disk describes (every message before it is counted)
        self.pos = 0
        #: texts prepared and the CPU time [s] of the writing thread they and their renames took (for benches)
        self.writes = 0
        self.seconds = 0.0

    def write(self, text: str) -> None:
        """Replace metadata.yaml by ``text`` (the map's YAML) now, atomically (a SIGKILL or a full disk leaves the
        old text or the new one, never part of one; rosbag2 itself rewrites the file in place)."""
        write_atomic(self.path, nested(text).encode(), fsync=self.fsync)

    def prepare(self, state: tuple[int, int], text: Callable[[], str]) -> None:
        """Before the MCAP file grows: ``text()`` -- the metadata of ``state`` (messages, topics) -- to ``tmp``,
        unless that state is on disk or prepared already."""
        if state in (self.state, self.prepared):
            return
        t0 = time.thread_time()
        try:
            write_file(self.tmp, nested(text()).encode(), self.fsync)
        finally:
            self.seconds += time.thread_time() - t0
            self.writes += 1
        self.prepared = state

    def commit(self, file_pos: int) -> None:
        """After a write that ends the MCAP file at ``file_pos`` [bytes]: the prepared text replaces metadata.yaml
        (none prepared, e.g. after a metadata record: the counts on disk are still right).

        Raises:
            OSError: the rename failed; nothing is prepared any more and :attr:`pos` is unchanged.
        """
        if self.prepared is None:
            self.pos = file_pos
            return
        t0 = time.thread_time()
        try:
            os.replace(self.tmp, self.path)
        except OSError:
            self.discard()
            raise
        finally:
            self.seconds += time.thread_time() - t0
        self.pos = file_pos
        self.state, self.prepared = self.prepared, None

    def discard(self) -> None:
        """Forget the prepared text (its write did not complete: the text on disk stays)."""
        if self.prepared is not None:
            self.prepared = None
            with contextlib.suppress(OSError):
                os.unlink(self.tmp)
