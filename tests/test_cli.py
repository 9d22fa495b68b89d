"""The command line on bad input, and the guard against a MuJoCo instability.

Every bad value gets exit status 2 and exactly one line on stderr that names it, with no
traceback, before any simulation starts, and nothing appears in ``--out``. A controller that
drives MuJoCo unstable raises ``SimulationError`` naming the time and the state, and nothing
is written.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import pytest

from biped_mj.app import commands
from biped_mj.app.cli import main
from biped_mj.gait.spec import GAIT_DIR
from biped_mj.sim import rollout
from biped_mj.sim.rollout import simulate
from biped_mj.sim.rules import SimulationError, load_model

IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


@pytest.fixture
def no_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if a run gets as far as simulating: bad input must be caught first."""

    def refuse(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("a simulation started before the bad input was reported")

    monkeypatch.setattr(rollout, "simulate", refuse)


def bad_input(argv: list[str], capsys: pytest.CaptureFixture[str], names: str) -> str:
    """Run ``biped-mj argv``: status 2, one stderr line containing ``names``; the line."""
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 2, err
    assert "Traceback" not in err
    assert err.endswith("\n") and len(err.splitlines()) == 1, err
    assert err.startswith("biped-mj: error:"), err
    assert names in err, err
    return err


def assert_nothing_written(tmp_path: Path, keep: set[str]) -> None:
    """Only the inputs the test made are in ``tmp_path``: no --out, no temporary files."""
    assert {p.name for p in tmp_path.iterdir()} == keep


# ------------------------------------------------------------------ help and a plain command
def _biped_mj() -> list[str]:
    script = Path(sys.executable).with_name("biped-mj")
    return [str(script)] if script.exists() else [sys.executable, "-m", "biped_mj.app.cli"]


@pytest.mark.parametrize("argv", [["--help"], ["models"]], ids=["help", "models"])
def test_help_and_models_exit_0(argv: list[str]) -> None:
    done = subprocess.run([*_biped_mj(), *argv], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert ("usage: biped-mj" if argv == ["--help"] else "Robot II") in done.stdout


# -------------------------------------------------------------------- run: bad command line
@pytest.mark.usefixtures("no_simulation")
@pytest.mark.parametrize(
    "args, names",
    [
        (["--robot", "III"], "'III'"),
        (["--robot", "i"], "'i'"),
        (["--robot", "I", "--strides", "-3"], "'-3'"),
        (["--robot", "I", "--strides", "0"], "'0'"),
        (["--robot", "I", "--strides", "2.5"], "'2.5'"),
        (["--robot", "I", "--strides", "ten"], "'ten'"),
        (["--robot", "I", "--push", "stride=1"], "'stride=1'"),
        (["--robot", "I", "--push", "impulse_x=5"], "'impulse_x=5'"),
        (["--robot", "I", "--push", "stride=x,impulse_x=5"], "'stride=x,impulse_x=5'"),
        (["--robot", "I", "--push", "stride=-1,impulse_x=5"], "'stride=-1,impulse_x=5'"),
        (["--robot", "I", "--push", "stride=1.5,impulse_x=5"], "'stride=1.5,impulse_x=5'"),
        (["--robot", "I", "--push", "stride=1,impulse_x=nan"], "'stride=1,impulse_x=nan'"),
        (["--robot", "I", "--push", "stride=1,impulse_x=5,spin=2"], "impulse_x=5,spin=2'"),
        (["--robot", "I", "--push", "stride 1 impulse_x 5"], "'stride 1 impulse_x 5'"),
        (["--robot", "I", "--push="], "''"),
    ],
)
def test_run_bad_arguments(
    args: list[str], names: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad_input(["run", *args, "--gait", "paper", "--out", str(tmp_path / "out")], capsys, names)
    assert_nothing_written(tmp_path, set())


# ------------------------------------------------------------ run and analyze: bad gait file
def _paper_json() -> dict[str, Any]:
    return json.loads((GAIT_DIR / "paper.json").read_text())


def _missing_field() -> str:
    data = _paper_json()
    del data["stance_s"]
    return json.dumps(data)


def _non_increasing_times() -> str:
    data = _paper_json()
    t = data["channels"]["hip"]["t_s"]
    t[3] = t[2]
    return json.dumps(data)


@pytest.mark.usefixtures("no_simulation")
@pytest.mark.parametrize("command", ["run", "analyze"])
@pytest.mark.parametrize(
    "content, detail",
    [
        (None, "no such file"),
        ("{not json", "not valid JSON"),
        ("[1, 2, 3]", "expected a JSON object"),
        (_missing_field(), "'stance_s'"),
        (_non_increasing_times(), "hip.t_s is not strictly increasing"),
    ],
    ids=["missing", "corrupt", "not-an-object", "missing-field", "non-increasing-times"],
)
def test_bad_gait_file(
    command: str, content: str | None, detail: str, tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    gait = tmp_path / "gait.json"
    if content is not None:
        gait.write_text(content)
    argv = [command, "--robot", "I", "--gait", str(gait), "--out", str(tmp_path / "out")]
    err = bad_input(argv, capsys, str(gait))
    assert detail in err
    assert_nothing_written(tmp_path, set() if content is None else {"gait.json"})


# --------------------------------------------------------------- run: unwritable destinations
@pytest.mark.usefixtures("no_simulation")
def test_out_is_an_existing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "taken"
    out.write_text("keep me\n")
    bad_input(["run", "--robot", "I", "--gait", "paper", "--out", str(out)], capsys, str(out))
    assert out.read_text() == "keep me\n"
    assert_nothing_written(tmp_path, {"taken"})


@pytest.mark.usefixtures("no_simulation")
def test_out_below_a_regular_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "file").write_text("keep me\n")
    out = tmp_path / "file" / "out"
    bad_input(["run", "--robot", "I", "--gait", "paper", "--out", str(out)], capsys, str(out))
    assert_nothing_written(tmp_path, {"file"})


@pytest.mark.usefixtures("no_simulation")
@pytest.mark.skipif(IS_ROOT, reason="root may write into a read-only directory")
def test_out_in_a_read_only_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        out = locked / "out"
        bad_input(["run", "--robot", "I", "--gait", "paper", "--out", str(out)], capsys,
                  str(out))
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o700)


@pytest.mark.usefixtures("no_simulation")
@pytest.mark.parametrize(
    "video",
    ["run.avi", "run", "run.mp4.txt", "missing/run.mp4"],
    ids=["avi", "no-suffix", "wrong-suffix", "missing-directory"],
)
def test_bad_video_path(video: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = str(tmp_path / video)
    argv = ["run", "--robot", "I", "--gait", "paper", "--out", str(tmp_path / "out"),
            "--video", path]
    bad_input(argv, capsys, path)
    assert_nothing_written(tmp_path, set())


@pytest.mark.usefixtures("no_simulation")
def test_video_path_is_a_directory(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "run.mp4").mkdir()
    path = str(tmp_path / "run.mp4")
    argv = ["run", "--robot", "I", "--gait", "paper", "--out", str(tmp_path / "out"),
            "--video", path]
    bad_input(argv, capsys, path)
    assert_nothing_written(tmp_path, {"run.mp4"})


# ----------------------------------------------------------------------------- the NaN guard
T_BAD = 0.05  # s: the controller behaves (zero torque) until then


class _Controller:
    """The interface ``simulate`` drives, returning ``value`` as every torque from ``T_BAD``
    on (zero before: a robot standing on one toe sags only millimetres in 50 ms)."""

    def __init__(self, value: float) -> None:
        self.value = value
        self.phase, self.stride, self.support = 0, 0, 0
        self.events: list[tuple[str, float]] = []
        self.reference_mj = np.zeros(8)

    def reset(self, support: int = 0, t: float = 0.0) -> None:
        self.support = support

    def control(self, t: float, qpos: np.ndarray, qvel: np.ndarray,
                touch: np.ndarray) -> np.ndarray:
        return np.full(8, self.value if t >= T_BAD else 0.0)


def _factory(value: float) -> Any:
    return lambda model, table, limits: _Controller(value)


@pytest.fixture
def mujoco_warnings() -> Iterator[list[str]]:
    """MuJoCo's warnings, collected instead of printed and appended to MUJOCO_LOG.TXT in the
    working directory (its default handler)."""
    seen: list[str] = []
    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(seen.append)
    try:
        yield seen
    finally:
        mujoco.set_mju_user_warning(previous)


# The fake controller ignores the gait; "paper" is the built-in that always exists.
def test_nan_torque_raises_with_time_and_state(mujoco_warnings: list[str]) -> None:
    with pytest.raises(SimulationError) as info:
        simulate("I", gait="paper", strides=1, controller_factory=_factory(np.nan),
                 progress=False, max_time=0.2)
    msg = str(info.value)
    found = re.search(r"t = ([0-9.]+) s", msg)
    assert found, msg
    # caught at the step that first received the bad torque: within one 1 ms step, plus the
    # message's 0.1 ms rounding
    assert abs(float(found.group(1)) - T_BAD) <= 0.0011 + 1e-4, msg
    assert "qpos" in msg
    assert any("CTRL" in w for w in mujoco_warnings)  # MuJoCo's own diagnosis: a bad control


@pytest.mark.parametrize("value", [1e12, np.inf, -1e12, -np.inf],
                         ids=["1e12", "inf", "-1e12", "-inf"])
def test_absurd_torque_is_clipped_not_unstable(value: float) -> None:
    """Torques beyond the actuator limits (the MJCF's ctrlrange), infinite ones included, are
    clipped as a real drive would saturate: the run goes on, every actuator at its limit."""
    ro = simulate("I", gait="paper", strides=1, controller_factory=_factory(value),
                  progress=False, max_time=T_BAD + 0.01)
    m, _ = load_model("I")
    late = ro.arrays["t"] >= T_BAD
    assert late.any()
    limit = m.actuator_ctrlrange[:, 1 if value > 0 else 0]
    np.testing.assert_array_equal(ro.arrays["actuator_force"][late],
                                  np.broadcast_to(limit, (late.sum(), 8)))


@pytest.mark.usefixtures("mujoco_warnings")
def test_instability_writes_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = rollout.simulate

    def unstable(*args: Any, **kwargs: Any) -> rollout.Rollout:
        return real(*args, controller_factory=_factory(np.nan), progress=False, **kwargs)

    monkeypatch.setattr(rollout, "simulate", unstable)
    with pytest.raises(SimulationError):
        commands.run_cmd("I", "paper", 1, str(tmp_path / "out"), None, 0,
                        str(tmp_path / "run.mp4"))
    assert_nothing_written(tmp_path, set())
