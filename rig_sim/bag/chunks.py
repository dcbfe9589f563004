"""Chunk bytes: an exact-read view over a buffer, decompression with its CRC check, the records of a chunk, and
the re-read of a chunk that the open scan did not keep.

A chunk is decompressed and CRC-checked here, and its records (schemas, channels, messages -- padding and unknown
records skipped) are parsed by a second ``mcap`` ``StreamReader`` over the decompressed bytes, so every valid
layout reads the same.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader

from rig_sim.bag.checksum import crc32
from rig_sim.bag.errors import BagError

#: decompressed chunks kept per bag for the reads after the open scan [bytes]
CACHE_BYTES = 256 << 20


class ExactReader:
    """A read-only file over a buffer whose ``read(n)`` returns exactly n bytes or raises ``EndOfFile``.

    (A plain file returns a short read at the end, which the mcap records would take as data.)
    """

    def __init__(self, buf: Any, pos: int = 0, end: int | None = None, views: bool = False) -> None:
        self.buf = buf
        self.pos = pos
        self.end = len(buf) if end is None else end
        #: reads of >= 256 bytes are read-only memoryviews on ``buf`` (no copy; for the decompressed chunks, whose
        #: message data is then a view on the chunk; mcap's record parsing takes them as it takes bytes)
        self.view = memoryview(buf).toreadonly() if views else None

    def read(self, n: int = -1) -> bytes:
        if n < 0:
            n = self.end - self.pos
        stop = self.pos + n
        if stop > self.end:
            self.pos = self.end
            raise EndOfFile()
        out = self.view[self.pos : stop] if self.view is not None and n >= 256 else bytes(self.buf[self.pos : stop])
        self.pos = stop
        return out  # type: ignore[return-value]


_LOCAL = threading.local()


def decompress(path: Path, chunk: Chunk, offset: int) -> bytes:
    """Uncompressed records of ``chunk`` (CRC checked); BagError if they are not what the chunk says.

    (``mcap.stream_reader.get_chunk_data_stream`` does the same through a BytesIO copy of every chunk.)
    """
    try:
        if chunk.compression == "zstd":
            dec = getattr(_LOCAL, "zstd", None)
            if dec is None:  # one decompression context per thread (a new one per chunk costs ~10 %)
                dec = _LOCAL.zstd = zstandard.ZstdDecompressor()
            data = dec.decompress(chunk.data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == "lz4":
            data = lz4.frame.decompress(chunk.data)
        elif chunk.compression == "":
            data = chunk.data
        else:
            raise BagError(f"{path}: the chunk at offset {offset} has an unsupported compression "
                           f"{chunk.compression!r} (allowed: zstd, lz4, none)")
    except BagError:
        raise
    except Exception as exc:  # zstd / lz4 errors
        raise BagError(f"{path}: the chunk at offset {offset} does not decompress ({chunk.compression}): "
                       f"{exc}") from exc
    if len(data) != chunk.uncompressed_size:
        raise BagError(f"{path}: the chunk at offset {offset} holds {len(data)} bytes, its record says "
                       f"{chunk.uncompressed_size}")
    if chunk.uncompressed_crc and crc32(data) != chunk.uncompressed_crc:
        raise BagError(f"{path}: the chunk at offset {offset} fails its CRC")
    return data


def chunk_records(path: Path, data: bytes, offset: int) -> list:
    """Records inside a decompressed chunk (schemas, channels, messages; padding and unknown records skipped)."""
    src = ExactReader(data, views=True)
    out = []
    end = 0
    try:
        for rec in StreamReader(src, skip_magic=True, emit_chunks=True, record_size_limit=None).records:
            out.append(rec)
            end = src.pos
    except EndOfFile:
        if end != len(data):
            raise BagError(f"{path}: the chunk at offset {offset} has a malformed record at byte {end} of "
                           f"{len(data)}") from None
    except Exception as exc:
        raise BagError(f"{path}: the chunk at offset {offset} has a malformed record: {exc}") from exc
    return out


def reread_messages(path: Path, buf: Any, start: int, end: int) -> list[Message]:
    """The messages of the chunk record at ``buf[start:end]``, decompressed again (a chunk not kept in the cache)."""
    src = ExactReader(buf, start + 9, end)  # opcode (1) + length (8)
    chunk = Chunk.read(ReadDataStream(src))
    return [r for r in chunk_records(path, decompress(path, chunk, start), start) if isinstance(r, Message)]
