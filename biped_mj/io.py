"""Output that is never half-written: files and directories appear complete or not at all."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np


def check_writable_dir(out: str | os.PathLike[str]) -> Path:
    """Return ``out`` as a Path if it can be created or written as a directory, else raise."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise ValueError(f"--out {str(path)!r} exists and is not a directory")
    parent = path if path.exists() else path.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"--out {str(path)!r} is not writable ({parent} is not a directory)")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"--out {str(path)!r} is not writable (no write permission on {parent})")
    return path


@contextmanager
def atomic_dir(out: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary directory beside ``out``; on success its files move into ``out``.

    On an exception nothing is left in ``out`` (an existing ``out`` keeps its old content).
    """
    path = check_writable_dir(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        yield tmp
        path.mkdir(exist_ok=True)
        for item in tmp.iterdir():
            os.replace(item, path / item.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def atomic_write(
    path: str | os.PathLike[str], write: Callable[[str], object], suffix: str = ""
) -> Path:
    """Call ``write(tmp_path)`` on a temporary file beside ``path``, then rename it to ``path``
    with ordinary permissions; on any error the temporary file is removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)  # mkstemp makes 0600; give the file what a new file would get
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, np.bool_):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating | float):
        v = float(x)
        return v if np.isfinite(v) else None
    return x


def write_json(path: str | os.PathLike[str], data: dict[str, Any]) -> Path:
    """Write ``data`` as indented JSON (numpy scalars and arrays converted), atomically."""
    return atomic_write_text(path, json.dumps(_jsonable(data), indent=2) + "\n")


def write_npz(path: str | os.PathLike[str], **arrays: Any) -> Path:
    """``np.savez_compressed`` through a temporary file and a rename."""
    return atomic_write(path, lambda tmp: np.savez_compressed(tmp, **arrays), suffix=".npz")
