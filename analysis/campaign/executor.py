"""One executor for every parallel step of a campaign (simulation and metrics alike).

:func:`executor` returns a :class:`concurrent.futures.Executor`: a local process pool (spawned workers), the
calling process itself (``workers=0``: debugging, tests), or a Dask cluster through
``distributed.Client.get_executor()`` -- the same ``submit`` / ``as_completed`` code drives all three.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import Executor, Future
from typing import Any

__all__ = ["InProcessExecutor", "executor", "keep_heap"]


#: glibc mallopt parameters (malloc.h) and the values :func:`keep_heap` sets
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_MMAP_THRESHOLD_B = 32 * 1024 * 1024  # the largest glibc accepts (HEAP_MAX_SIZE / 2 on 64-bit)
_TRIM_THRESHOLD_B = 1024 * 1024 * 1024
_heap_kept: bool | None = None


def keep_heap() -> bool:
    """Let this process reuse its freed memory instead of handing it back to the kernel (glibc ``mallopt``: blocks
    up to 32 MiB from the heap, not from ``mmap``; no trimming below 1 GiB free). Once per process; True if set.

    A campaign worker allocates and frees several MB per bag (message buffers, decoded arrays); with glibc's
    default thresholds every such buffer is a fresh ``mmap`` whose pages fault in again and are zeroed, a large
    share of a paper campaign's time (figures in docs/performance.md, "Campaign end to end"). Memory only; no
    result changes. Elsewhere than glibc (or without ctypes) nothing happens."""
    global _heap_kept
    if _heap_kept is None:
        _heap_kept = False
        try:
            import ctypes
            import ctypes.util

            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
            _heap_kept = bool(libc.mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_B)) and bool(
                libc.mallopt(_M_TRIM_THRESHOLD, _TRIM_THRESHOLD_B))
        except (OSError, AttributeError, TypeError):
            pass
    return _heap_kept


class InProcessExecutor(Executor):
    """Runs each submitted call at once in this process; the future is done when ``submit`` returns."""

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> Future:
        """Call ``fn(*args, **kwargs)`` now; its result or exception goes into the returned future."""
        f: Future = Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except Exception as exc:  # delivered through the future, as a pool would
            f.set_exception(exc)
        return f


class _DaskExecutor(Executor):
    """``Client.get_executor()`` plus closing the client this module opened (a scheduler address was given)."""

    def __init__(self, client: Any, owned: bool) -> None:
        self._client = client
        self._owned = owned
        self._ex = client.get_executor(pure=False)

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> Future:
        """Submit to the Dask cluster; returns a ``concurrent.futures.Future``."""
        return self._ex.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """Shut the executor down; close the client if this module created it."""
        self._ex.shutdown(wait=wait)
        if self._owned:
            self._client.close()


def executor(workers: int | None = None, scheduler: Any = None) -> Executor:
    """The campaign's executor: ``scheduler`` (a Dask address ``tcp://host:8786`` or a ``distributed.Client``)
    -> the cluster; else ``workers`` local processes (None: every core; 0: in this process).

    Use it as a context manager; results never depend on which one ran a job (jobs are deterministic)."""
    if scheduler:
        from distributed import Client

        owned = isinstance(scheduler, str)
        return _DaskExecutor(Client(scheduler) if owned else scheduler, owned)
    if workers == 0:
        return InProcessExecutor()
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1, mp_context=mp.get_context("spawn"))
