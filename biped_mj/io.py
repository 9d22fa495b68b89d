"""Output that is never half-written: files and directories appear complete or not at all.

An output directory (``atomic_dir``) is written whole into a temporary directory beside it and
then put in place of the old one, so a reused ``--out`` never keeps a previous run's files.
Only a new or empty directory, or one that a ``biped-mj`` command of the same name wrote (it
holds the marker file ``OUTPUT_MARKER``), is ever replaced: anything else is refused
(``check_output_dir``), so ``--out .`` or ``--out ~`` cannot delete a user's files.
"""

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

# The file that marks a directory as a biped-mj command's output: {"written_by": "biped-mj
# <command>"}. Deterministic content (no time stamp), so a committed output directory (renders/)
# does not change with every run.
OUTPUT_MARKER = ".biped-mj-output.json"


def _given(out: str | os.PathLike[str], what: str) -> str:
    text = os.fspath(out)
    if not str(text).strip():
        raise ValueError(f"{what} {str(text)!r} is not allowed; allowed: a non-empty path")
    return str(text)


def _check_creatable(parent: Path, text: str, what: str) -> None:
    """The nearest existing ancestor of ``parent`` (itself included) is a writable directory."""
    while not parent.exists() and not parent.is_symlink():
        parent = parent.parent
    if not parent.is_dir():
        raise ValueError(f"{what} {text!r} is not writable ({parent} is not a directory)")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"{what} {text!r} is not writable (no write permission on {parent})")


def check_writable_dir(out: str | os.PathLike[str], what: str = "--out") -> Path:
    """Return ``out`` as a Path if it can be created or written as a directory, else raise a
    one-line ValueError (``what`` names the option in it)."""
    text = _given(out, what)
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{what} {text!r} exists and is not a directory; allowed: a directory")
    _check_creatable(path if path.exists() else path.parent, text, what)
    return path


def check_writable_file(path: str | os.PathLike[str], what: str = "--out",
                        suffix: str | None = None) -> Path:
    """Return ``path`` as a Path if a file can be written there (its directory exists, or can be
    created, and is writable; ``path`` is not a directory; it ends in ``suffix`` when given),
    else raise a one-line ValueError."""
    text = _given(path, what)
    p = Path(text)
    if suffix is not None and (p.suffix.lower() != suffix or p.name.lower() == suffix):
        raise ValueError(f"{what} {text!r} is not allowed; allowed: a file name ending in "
                         f"{suffix} (e.g. name{suffix})")
    if p.is_dir():
        raise ValueError(f"{what} {text!r} is a directory; allowed: a file path")
    if p.exists() and not os.access(p, os.W_OK):
        raise ValueError(f"{what} {text!r} is not writable (no write permission on the file)")
    _check_creatable(p.parent, text, what)
    return p


def _marker(owner: str) -> dict[str, str]:
    return {"written_by": f"biped-mj {owner}"}


def check_output_dir(out: str | os.PathLike[str], owner: str, what: str = "--out") -> Path:
    """``check_writable_dir``, and ``out`` may be replaced: it does not exist, is empty, or holds
    the ``OUTPUT_MARKER`` of ``biped-mj <owner>``; it does not contain the working directory."""
    path = check_writable_dir(out, what)
    text = os.fspath(out)
    if not path.is_dir():
        return path
    real = Path(os.path.realpath(path))
    cwd = Path.cwd().resolve()
    if real == cwd or real in cwd.parents:
        raise ValueError(f"{what} {text!r} contains the working directory and would be "
                         "replaced; allowed: a directory outside it")
    entries = list(path.iterdir())
    if not entries:
        return path
    marker = path / OUTPUT_MARKER
    try:
        found = json.loads(marker.read_text()) if marker.is_file() else None
    except (OSError, ValueError):
        found = None
    if found != _marker(owner):
        whose = (f"it holds the output of {found.get('written_by')!r}"
                 if isinstance(found, dict) and found.get("written_by") else
                 f"not a biped-mj {owner} output (no {OUTPUT_MARKER})")
        raise ValueError(
            f"{what} {text!r} is a non-empty directory, {whose}; allowed: a new or empty "
            f"directory, or one `biped-mj {owner}` wrote (its contents are replaced)"
        )
    return path


@contextmanager
def atomic_dir(out: str | os.PathLike[str], owner: str = "output") -> Iterator[Path]:
    """Yield a temporary directory beside ``out``; on success it replaces ``out`` whole.

    Replacing, not merging: a reused output directory must not keep files of an earlier run
    that this one did not write (stale figures or data next to new ones would read as one
    run). Replacing is only safe for a directory this program wrote, so ``out`` must pass
    ``check_output_dir(out, owner)`` (new, empty, or marked as ``biped-mj <owner>``'s output);
    the marker is written into the new directory. The swap is two renames (the old directory
    aside, the new one in) and then the old one is deleted; on an exception nothing changes
    in ``out``. ``out`` itself may be a symbolic link to a directory: the directory it points
    to is replaced, the link kept.
    """
    check_output_dir(out, owner)
    path = Path(os.path.realpath(out))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        yield tmp
        (tmp / OUTPUT_MARKER).write_text(json.dumps(_marker(owner)) + "\n")
        umask = os.umask(0)  # mkdtemp makes 0700; give the directory what mkdir would
        os.umask(umask)
        os.chmod(tmp, 0o777 & ~umask)
        if path.is_dir():
            old = Path(tempfile.mkdtemp(prefix=f".{path.name}.old.", dir=path.parent))
            os.replace(path, old)  # onto the empty directory just made
            try:
                os.replace(tmp, path)
            except BaseException:
                os.replace(old, path)
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def inside(path: str | os.PathLike[str], directory: str | os.PathLike[str]) -> Path | None:
    """``path`` relative to ``directory`` if it lies inside it (after resolving both), else
    None."""
    p = Path(os.path.realpath(path))
    d = Path(os.path.realpath(directory))
    try:
        rel = p.relative_to(d)
    except ValueError:
        return None
    return rel if rel.parts else None


def no_mujoco_log_file() -> None:
    """Stop MuJoCo's default log handler from appending to ``MUJOCO_LOG.TXT`` in the working
    directory (``mjLogConfig.logto_file``, MuJoCo >= 3.10; its console output stays on).

    A run reports MuJoCo's warnings itself (``sim.rules.SimulationError`` names them), so a
    log file in whatever directory the user happened to be in is only litter. Process-wide, as
    MuJoCo's log configuration is; a handler installed with ``mujoco.set_mju_user_warning``
    still takes precedence.
    """
    import mujoco

    config = mujoco.MjLogConfig.get()
    if config.logto_file:
        config.logto_file = False
        config.set()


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


def read_json(path: str | os.PathLike[str], where: str) -> Any:
    """The JSON value in the file ``path``; a one-line ``ValueError`` starting with ``where``
    when it cannot be read or is not JSON (the caller checks that the file exists, and says
    what is allowed when it does not)."""
    import json

    try:
        return json.loads(Path(path).read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{where} is not valid JSON: {e}") from None
    except OSError as e:
        raise ValueError(f"{where} cannot be read: {e.strerror}") from None
