"""The examples run: ``examples/custom_controller.py`` (a controller of one's own through the
``controllers.base.Controller`` interface) and ``examples/quickstart.py`` (the notebook-style
tour: model, tracker run, ground-force plot, video), each with a short horizon.

The custom controller (joint PD holding the start pose) is expected to fall: it shows the
interface, not a gait. Its run must still be a complete closed-loop run under the project's
rules: steps logged, a summary with the fall and its reason.
"""

from __future__ import annotations

import os
import re
import runpy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import egl_available

from biped_mj.sim.rollout import ClosedLoop
from controllers.base import FLIGHT, STANCE, Controller

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"




def test_custom_controller_satisfies_the_protocol_and_runs(
    capsys: pytest.CaptureFixture[str],
) -> None:
    mod = runpy.run_path(str(EXAMPLES / "custom_controller.py"), run_name="custom_controller")
    loop = ClosedLoop("I", "consistent", mod["HoldPose"])
    assert isinstance(loop.ctl, Controller)  # runtime_checkable: the members exist
    assert not loop.compiled  # any controller but the tracker runs in the Python loop
    ro = mod["main"]("I", 1)
    s = ro.summary
    assert s["sim_steps"] > 0 and len(ro.arrays["t"]) == s["sim_steps"]
    assert {"fell", "fall_reason"} <= s.keys()
    assert s["fell"] and s["fall_reason"]  # holding a pose does not run: it falls (< 1 s)
    assert s["sim_steps"] < 1000
    assert f"{s['sim_steps']} steps" in capsys.readouterr().out
    # the touchdown counter: the other toe loaded is a stride and the new support leg
    ctl = loop.ctl
    ctl.reset(support=0)
    q = np.zeros(11)
    ctl.control(0.0, q, q, np.array([0.0, 0.0]))
    assert (ctl.stride, ctl.support, ctl.phase) == (0, 0, FLIGHT)
    ctl.control(0.001, q, q, np.array([0.0, 500.0]))
    assert (ctl.stride, ctl.support, ctl.phase) == (1, 1, STANCE)
    ctl.control(0.002, q, q, np.array([0.0, 800.0]))  # the same toe stays loaded: no stride
    assert ctl.stride == 1


def test_custom_controller_as_a_script() -> None:
    out = subprocess.run([sys.executable, str(EXAMPLES / "custom_controller.py"), "II", "1"],
                         check=True, capture_output=True, text=True, cwd=ROOT).stdout
    assert re.search(r"Robot II, HoldPose: \d+ steps .*fell \(", out), out


def test_quickstart_runs(tmp_path: Path) -> None:
    """Small settings: 2 strides, 0.3 s of 64 x 48 video (10 frames); the video part only
    where offscreen rendering works (else 0 s: none)."""
    video = egl_available()
    env = dict(os.environ, BIPED_QUICKSTART_OUT=str(tmp_path), BIPED_QUICKSTART_STRIDES="2",
               BIPED_QUICKSTART_VIDEO_S="0.3" if video else "0",
               BIPED_QUICKSTART_WIDTH="64", BIPED_QUICKSTART_HEIGHT="48")
    out = subprocess.run([sys.executable, str(EXAMPLES / "quickstart.py")], check=True,
                         capture_output=True, text=True, cwd=ROOT, env=env).stdout
    assert "torso" in out and "fell: False" in out and "strides 2" in out, out
    assert (tmp_path / "ground_force.png").stat().st_size > 1000
    if video:
        assert "(10 frames)" in out
        assert (tmp_path / "run.mp4").stat().st_size > 0
    else:
        assert not (tmp_path / "run.mp4").exists()


def test_quickstart_is_a_percent_format_notebook() -> None:
    """jupytext's percent format: a header, then cells each opened by ``# %%`` (code) or
    ``# %% [markdown]``, markdown cells made of comment lines only; it starts with markdown."""
    lines = (EXAMPLES / "quickstart.py").read_text().splitlines()
    markers = [i for i, line in enumerate(lines) if line.startswith("# %%")]
    assert markers and all(lines[i] in ("# %%", "# %% [markdown]") for i in markers)
    assert lines[markers[0]] == "# %% [markdown]"
    kinds = [lines[i] for i in markers]
    assert kinds.count("# %%") >= 4 and kinds.count("# %% [markdown]") >= 4
    for start, end in zip(markers, [*markers[1:], len(lines)], strict=True):
        if lines[start] == "# %% [markdown]":
            body = [x for x in lines[start + 1:end] if x.strip()]
            assert all(x.startswith("#") for x in body), lines[start + 1]
