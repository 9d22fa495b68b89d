"""biped_mj: two planar 9-link running bipeds (rotary and prismatic knees) in MuJoCo.

Importing the package chooses MuJoCo's rendering backend in one place, and only where the user
has not: ``MUJOCO_GL=egl`` (offscreen, Mesa renders on the CPU) on a Linux machine without a
display (no ``DISPLAY``, no ``WAYLAND_DISPLAY``); elsewhere MuJoCo's own default (GLFW, which
the interactive viewer needs, and the only choice on macOS). It must happen before mujoco is
first imported, so every module that renders is a submodule of this package.
"""

import os
import sys

__version__ = "0.1.0"  # keep equal to pyproject.toml's version (tests/test_layout.py)


def version() -> str:
    """The installed distribution's version, else ``__version__`` (a source tree on the path)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("biped_mj")
    except PackageNotFoundError:
        return __version__


def _choose_gl_backend() -> None:
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if sys.platform.startswith("linux") and headless:
        os.environ.setdefault("MUJOCO_GL", "egl")


_choose_gl_backend()
