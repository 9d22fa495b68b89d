"""Compiled kernels: ``kernel`` (numba's ``njit`` with the on-disk cache) and the cache's upkeep.

numba caches a compiled function next to its source (``__pycache__/*.nbi``, ``*.nbc``; or
under ``NUMBA_CACHE_DIR``) and re-compiles it only when that one source file changes. The
closed loop's kernels are inlined across files (``rollout`` -> ``controllers.tracker`` ->
``fastpath``) and bake in constants of other modules (``model.N_COORD``,
``metrics.CONTACT_FORCE_MIN``), so an edit elsewhere would leave a cached copy stale.
``refresh_cache`` therefore keys the cache on every source file of the project's two packages:
when their fingerprint differs from the one recorded with the cache, every cached kernel of the
kernel files is dropped (numba then compiles them afresh, some seconds, and caches them again).
It runs once, on import, before any kernel is compiled or loaded.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

from numba import njit

_ROOT = Path(__file__).resolve().parent.parent
KERNEL_SOURCES = (
    _ROOT / "biped_mj" / "fastpath.py",
    _ROOT / "controllers" / "tracker.py",
    _ROOT / "biped_mj" / "rollout.py",
)
_PACKAGES = (_ROOT / "biped_mj", _ROOT / "controllers")
_STAMP = "biped_mj_kernels.sha256"


def fingerprint() -> str:
    """SHA-256 of every source file of the two packages, in name order."""
    h = hashlib.sha256()
    for path in sorted(p for pkg in _PACKAGES for p in pkg.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _cache_dirs(path: Path) -> list[Path]:
    """Where numba may keep ``path``'s cached kernels: its ``__pycache__``, and the tree under
    ``NUMBA_CACHE_DIR`` when that is set."""
    dirs = [path.parent / "__pycache__"]
    root = os.environ.get("NUMBA_CACHE_DIR")
    if root and Path(root).is_dir():
        dirs += [d for d in Path(root).rglob("*") if d.is_dir()] + [Path(root)]
    return dirs


def refresh_cache() -> bool:
    """Drop the cached kernels of ``KERNEL_SOURCES`` unless they were compiled from the current
    sources; True if anything was dropped. An unwritable cache is left to numba (which then
    compiles in memory)."""
    digest = fingerprint()
    dropped = False
    for path in KERNEL_SOURCES:
        stamp = path.parent / "__pycache__" / f"{path.stem}.{_STAMP}"
        try:
            if stamp.is_file() and stamp.read_text() == digest:
                continue
            for cache in _cache_dirs(path):
                for pattern in (f"{path.stem}.*.nbi", f"{path.stem}.*.nbc"):
                    for f in cache.glob(pattern):
                        f.unlink()
                        dropped = True
            stamp.parent.mkdir(exist_ok=True)
            stamp.write_text(digest)
        except OSError:
            continue
    return dropped


refresh_cache()

kernel = functools.partial(njit, cache=True)
