"""Compiled kernels: ``kernel`` (numba's ``njit`` with the on-disk cache) and the cache's upkeep.

numba caches a compiled function next to its source (``__pycache__/*.nbi``, ``*.nbc``) and
re-compiles it only when that one source file changes. The closed loop's kernels are inlined
across files (``rollout`` -> ``controllers.tracker`` -> ``fastpath``), so an edit of the
tracker would leave the loop's cached copy stale. ``refresh_cache`` therefore keys the cache on
all the kernel sources together: when their fingerprint differs from the one recorded with the
cache, every cached kernel of those files is dropped (numba then compiles them afresh, some
seconds, and caches them again). It runs once, on import, before any kernel is compiled or
loaded.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path

from numba import njit

_ROOT = Path(__file__).resolve().parent.parent
KERNEL_SOURCES = (
    _ROOT / "biped_mj" / "fastpath.py",
    _ROOT / "controllers" / "tracker.py",
    _ROOT / "biped_mj" / "rollout.py",
)
_STAMP = "biped_mj_kernels.sha256"


def fingerprint() -> str:
    """SHA-256 of the kernel sources, together."""
    h = hashlib.sha256()
    for path in KERNEL_SOURCES:
        h.update(path.read_bytes())
    return h.hexdigest()


def refresh_cache() -> bool:
    """Drop the cached kernels of ``KERNEL_SOURCES`` unless they were compiled from the current
    sources; True if anything was dropped. An unwritable cache is left to numba (which then
    compiles in memory)."""
    digest = fingerprint()
    dropped = False
    for path in KERNEL_SOURCES:
        cache = path.parent / "__pycache__"
        stamp = cache / f"{path.stem}.{_STAMP}"
        try:
            if stamp.is_file() and stamp.read_text() == digest:
                continue
            for pattern in (f"{path.stem}.*.nbi", f"{path.stem}.*.nbc"):
                for f in cache.glob(pattern):
                    f.unlink()
                    dropped = True
            cache.mkdir(exist_ok=True)
            stamp.write_text(digest)
        except OSError:
            continue
    return dropped


refresh_cache()

kernel = functools.partial(njit, cache=True)
