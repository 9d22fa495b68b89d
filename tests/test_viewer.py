"""``biped-mj view``: refused in one line with exit status 2 where there is no display (before
anything is loaded), and, driven without a window (a stand-in viewer and a simulated clock),
its pacing keeps the closed loop's simulated time on the wall clock.

Timing tolerances: the pacing steps the physics until it is within half a 1 ms step of the
scaled wall clock at each sync, so simulated and wall time agree to 0.5 ms (+1e-9 s for the
rounding of ``d.time``, a sum of 1e-3 s steps); anything looser would hide a frame's worth of
drift (16.7 ms at 60 Hz).
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from typing import Any

import mujoco
import pytest

from biped_mj.analysis import viewer
from biped_mj.analysis.viewer import (
    FRAME_DT,
    KEY_PAUSE,
    KEY_RESTART,
    Controls,
    display_problem,
    run_paced,
    use_model_camera,
)
from biped_mj.app.cli import main
from biped_mj.sim import rollout
from biped_mj.sim.rollout import ClosedLoop

DT = 0.001  # s, the MJCF's timestep
GAP_TOL = 0.5 * DT + 1e-9  # s: half a physics step (see the module docstring)


class FakeClock:
    """Wall time that only ``sleep`` (or a test) advances."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        assert seconds > 0
        self.t += seconds


class FakeViewer:
    """``mujoco.viewer.Handle`` without a window: open for ``frames`` syncs; ``on_sync(k)``
    runs after sync k (1-based), where a test presses keys or stalls the clock."""

    def __init__(self, frames: int, on_sync: Any = None) -> None:
        self.cam = mujoco.MjvCamera()
        self.frames, self.synced, self.on_sync, self.texts = frames, 0, on_sync, None

    def is_running(self) -> bool:
        return self.synced < self.frames

    def sync(self) -> None:
        self.synced += 1
        if self.on_sync:
            self.on_sync(self.synced)

    def lock(self) -> contextlib.AbstractContextManager[None]:
        return contextlib.nullcontext()

    def set_texts(self, texts: Any) -> None:
        self.texts = texts


@pytest.fixture(scope="module")
def loop() -> ClosedLoop:
    return ClosedLoop("I", "collocated")


def _started(loop: ClosedLoop) -> ClosedLoop:
    loop.start(0)
    return loop


# ---------------------------------------------------------------------------- no display
def test_display_problem_reads_the_environment() -> None:
    assert display_problem({}, "linux")
    assert display_problem({"DISPLAY": ""}, "linux")  # set but empty: no display either
    assert display_problem({"DISPLAY": ":0"}, "linux") == ""
    assert display_problem({"WAYLAND_DISPLAY": "wayland-0"}, "linux") == ""
    assert display_problem({}, "darwin") == display_problem({}, "win32") == ""


def test_view_refuses_without_a_display_before_any_work(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """No DISPLAY, no WAYLAND_DISPLAY (as on this machine): exit status 2, one line on stderr,
    nothing on stdout, and neither the closed loop nor the viewer was touched."""
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    touched = []
    monkeypatch.setattr(rollout, "ClosedLoop", lambda *a, **k: touched.append("loop"))
    monkeypatch.setattr(viewer, "run_paced", lambda *a, **k: touched.append("viewer"))
    for robot in ("I", "II"):
        assert main(["view", "--robot", robot, "--gait", "paper"]) == 2
        out, err = capsys.readouterr()
        assert out == ""
        assert err.count("\n") == 1 and err.startswith("biped-mj: error: no display")
    assert touched == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="displays are a Linux rule")
def test_view_command_exits_2_without_a_display() -> None:
    """The installed entry point, as a user runs it, with both display variables unset."""
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = subprocess.run(
        [sys.executable, "-c", "import sys; from biped_mj.app.cli import main; "
         "sys.exit(main(['view', '--robot', 'II']))"],
        env=env, capture_output=True, text=True, timeout=120, check=False,
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "no display" in proc.stderr


# ------------------------------------------------------------------------------ pacing
def test_model_camera_is_the_tracking_side_camera(loop: ClosedLoop) -> None:
    cam = mujoco.MjvCamera()
    use_model_camera(cam, loop.m)
    assert cam.type == mujoco.mjtCamera.mjCAMERA_FIXED
    side = loop.m.camera("side")
    assert cam.fixedcamid == side.id
    assert loop.m.cam_mode[side.id] == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
    with pytest.raises(ValueError, match="no camera"):
        use_model_camera(cam, loop.m, "nonexistent")


@pytest.mark.parametrize("speed", [1.0, 0.5])
def test_simulated_time_follows_the_wall_clock(loop: ClosedLoop, speed: float) -> None:
    """120 frames (2 s of wall time at 60 Hz): after frame k the run has simulated
    speed * k / 60 s, to half a step, and the tracker kept the robot running."""
    clock = FakeClock()
    t0 = _started(loop).d.time
    gaps = []

    def on_sync(k: int) -> None:
        gaps.append(loop.d.time - t0 - speed * (k - 1) * FRAME_DT)

    view = FakeViewer(120, on_sync)
    run = run_paced(loop, view, Controls(), speed=speed, clock=clock, sleep=clock.sleep)
    assert run.frames == 120 and not run.fall and not loop.fell
    assert max(abs(g) for g in gaps) <= GAP_TOL
    assert run.worst_gap <= GAP_TOL
    assert run.sim_time == pytest.approx(speed * 119 * FRAME_DT, abs=GAP_TOL)
    assert run.steps == round(run.sim_time / DT)
    assert clock.t - 100.0 == pytest.approx(120 * FRAME_DT)  # one frame per 1/60 s
    assert "running" in view.texts[3]


def test_a_stall_is_dropped_not_raced(loop: ClosedLoop) -> None:
    """A window stalled for 5 s (the clock jumps) does not make the run race 5 s ahead: the lag
    past ``max_lag`` is dropped, and the run goes on in real time from where it was."""
    clock = FakeClock()
    t0 = _started(loop).d.time

    def on_sync(k: int) -> None:
        if k == 30:
            clock.t += 5.0

    run = run_paced(loop, FakeViewer(120, on_sync), clock=clock, sleep=clock.sleep)
    # 119 frame intervals, the stalled one (5 s + a frame) replaced by nothing; re-anchoring
    # at the last whole step adds a second half-step rounding: one step of tolerance
    assert run.sim_time == pytest.approx(118 * FRAME_DT, abs=DT + 1e-9)
    assert loop.d.time - t0 == pytest.approx(run.sim_time, abs=1e-9)


def test_space_pauses_and_backspace_restarts(loop: ClosedLoop) -> None:
    clock = FakeClock()
    t0 = _started(loop).d.time
    controls = Controls()
    at: dict[int, float] = {}

    def on_sync(k: int) -> None:
        at[k] = loop.d.time
        if k in (40, 70):
            controls.on_key(KEY_PAUSE)
        if k == 100:
            controls.on_key(KEY_RESTART)

    run = run_paced(loop, FakeViewer(120, on_sync), controls, clock=clock, sleep=clock.sleep)
    assert at[41] == at[70]  # paused from the frame after the press to the second press
    assert at[71] == pytest.approx(at[70] + FRAME_DT, abs=GAP_TOL)  # resumes without a jump
    assert run.restarts == 1
    assert at[101] == t0  # restarted at the start state, time 0 of the run
    assert at[120] - t0 == pytest.approx(19 * FRAME_DT, abs=GAP_TOL)
    assert not controls.paused and not run.fall
