"""Compiled kernels: ``kernel`` (numba's ``njit`` with the on-disk cache) and the cache's upkeep.

numba caches a compiled function next to its source (``__pycache__/*.nbi``, ``*.nbc``; or
under ``NUMBA_CACHE_DIR``) and re-compiles it only when that one source file changes. The
closed loop's kernels are inlined across files (``sim.loop`` -> ``controllers.kernels`` ->
``controllers.fastpath``) and bake in constants of the modules they import
(``robot.model.N_COORD``, ``sim.rules.CONTACT_FORCE_MIN``), so an edit of one of those would
leave a cached copy stale. ``refresh_cache`` therefore keys the cache of every kernel module on
the kernel modules' own sources and the project modules they import, transitively (found by
reading their import statements): when that fingerprint differs from the one recorded with the
cache, the kernel modules' cached kernels are dropped (numba then compiles them afresh, some
seconds, and caches them again). An edit of any other module (a report, a figure, the CLI)
leaves the cache alone. It runs once, on import, before any kernel is compiled or loaded.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import os
from pathlib import Path

from numba import njit

_ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("biped_mj", "controllers")  # the project's top-level packages
KERNEL_MODULES = (  # every module that defines a cached kernel
    "biped_mj.sim.loop", "controllers.kernels", "controllers.fastpath",
)
_STAMP = "biped_mj_kernels.sha256"


def module_file(name: str) -> Path | None:
    """The source file of project module ``name`` (None for a package-less name)."""
    base = _ROOT.joinpath(*name.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _runtime_nodes(tree: ast.AST) -> list[ast.AST]:
    """Every node of ``tree`` except those under ``if TYPE_CHECKING:`` (annotations only)."""
    out: list[ast.AST] = []
    todo = [tree]
    while todo:
        node = todo.pop()
        out.append(node)
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                todo += child.orelse
                continue
            todo.append(child)
    return out


def project_imports(path: Path) -> set[str]:
    """The project modules that ``path`` imports at run time (absolute imports of
    ``PACKAGES``; those under ``if TYPE_CHECKING:`` do not count)."""
    out: set[str] = set()
    for node in _runtime_nodes(ast.parse(path.read_text(), str(path))):
        names: list[str] = []
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        out |= {n for n in names if n.split(".")[0] in PACKAGES and module_file(n)}
    return out


def kernel_dependencies() -> list[Path]:
    """The kernel modules' source files and every project module they import, transitively
    (with each package's ``__init__``), sorted."""
    seen: set[str] = set()
    todo = list(KERNEL_MODULES)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        parts = name.split(".")
        todo += [".".join(parts[:i]) for i in range(1, len(parts))]  # the parent packages
        path = module_file(name)
        if path is not None:
            todo += sorted(project_imports(path) - seen)
    return sorted({p for n in seen if (p := module_file(n)) is not None})


def fingerprint() -> str:
    """SHA-256 of the sources ``kernel_dependencies`` lists, in order."""
    h = hashlib.sha256()
    for path in kernel_dependencies():
        h.update(str(path.relative_to(_ROOT)).encode())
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
    """Drop the cached kernels of ``KERNEL_MODULES`` unless they were compiled from the current
    sources; True if anything was dropped. An unwritable cache is left to numba (which then
    compiles in memory)."""
    digest = fingerprint()
    dropped = False
    for name in KERNEL_MODULES:
        path = module_file(name)
        if path is None:
            continue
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


def cache_is_fresh() -> bool:
    """Whether every kernel module has a cache stamped with the current fingerprint and
    cached kernels beside it (so a run will load, not compile)."""
    digest = fingerprint()
    for name in KERNEL_MODULES:
        path = module_file(name)
        if path is None:
            continue
        stamp = path.parent / "__pycache__" / f"{path.stem}.{_STAMP}"
        cached = any(any(d.glob(f"{path.stem}.*.nbc")) for d in _cache_dirs(path))
        if not (stamp.is_file() and stamp.read_text() == digest and cached):
            return False
    return True


refresh_cache()

kernel = functools.partial(njit, cache=True)

__all__ = ["cache_is_fresh", "fingerprint", "kernel", "kernel_dependencies", "refresh_cache"]
