"""Keep numba's on-disk cache of the compiled kernels honest across files.

numba (``cache=True``) revalidates a cached function against its *own* source file only, but the kernels inline
functions of other files (vehicle_eqs inlines corner_eqs, the engine loop inlines both). :func:`drop_if_stale`
records a digest of those other files next to the cache and flushes the module's cached code when they changed,
so an edited equation can never run from a stale cache.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def drop_if_stale(namespace: dict, module_name: str, dependencies: list[str]) -> None:
    """Flush the cache of every cached numba dispatcher in ``namespace`` (a module's ``globals()``) defined in
    ``module_name`` if the digest of the ``dependencies`` files differs from the one recorded last time."""
    disps = [v for v in namespace.values()
             if getattr(v, "_cache", None) is not None and getattr(v, "__module__", None) == module_name]
    path = next((getattr(d._cache, "_cache_path", None) for d in disps), None)
    if path is None:
        return
    digest = hashlib.sha256(b"".join(Path(f).read_bytes() for f in dependencies)).hexdigest()
    stamp = Path(path) / f"{module_name}.deps"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    for d in disps:
        d._cache.flush()
    try:
        os.makedirs(path, exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # a read-only install: nothing cached there either
        pass
