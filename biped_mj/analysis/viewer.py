"""The closed loop in MuJoCo's interactive viewer, in real time (``biped-mj view``).

``view_closed_loop`` builds a ``biped_mj.sim.rollout.ClosedLoop`` (the robot's scene, the
tracker and the run's rules), starts it at mid-stance of the reference and opens
``mujoco.viewer.launch_passive`` on its model and data. Each frame steps the loop's physics
(1 ms steps, ``ClosedLoop.step``) until the simulated time has caught up with the wall clock,
then syncs the viewer: simulated time runs at ``speed`` times real time (the loop itself runs
about 90 times faster than real time, so it always keeps up). The view is the model's own
tracking camera ``side`` (``mode="trackcom"``, 4 m to the robot's right, following its centre of
mass), as in the videos; the viewer's camera controls still work (double-click selects a body,
Ctrl + right drag pushes it; a push on the torso's x and z is overwritten by the run's push
channel, so grab another link). An overlay shows the time and stride.

Keys (besides MuJoCo's own): space pauses and resumes the run; Backspace restarts it from the
start state. After a fall the run stops where it lies and the overlay says why; the window stays
open until closed.

A window needs a display: ``check_display`` refuses, before any work, on Linux without
``DISPLAY`` or ``WAYLAND_DISPLAY`` (``biped_mj/__init__`` has then already picked the offscreen
EGL backend, with which no window can open). For pictures without a display use
``biped-mj run --video``.

The closed loop's kernels are compiled (or loaded from the cache) before the window opens, so
the first frame does not stall. The frame pacing (``run_paced``) takes the clock, the sleep and
the viewer as arguments, so a test can drive it without a window.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import Any, Protocol

from biped_mj import jit
from biped_mj.gait.spec import TRACKED_GAIT

CAMERA = "side"  # the MJCF's tracking camera (in the torso body)
COMPILING = "compiling the closed loop's kernels (once; later runs load them from the cache) ..."
FRAME_DT = 1.0 / 60.0  # s of wall time between viewer syncs
MAX_LAG = 0.1  # s of wall time: further behind (a stalled window), the clock is re-anchored
KEY_PAUSE = 32  # GLFW key code of the space bar
KEY_RESTART = 259  # GLFW key code of Backspace


class ViewerUnavailable(ValueError):
    """No interactive window can open here (no display): one line, ``biped-mj`` exit status 2."""


def display_problem(environ: dict[str, str] | None = None, platform: str | None = None) -> str:
    """Why no interactive window can open here ('' when one can): on Linux a display is a
    ``DISPLAY`` (X11) or ``WAYLAND_DISPLAY``; macOS and Windows always have one."""
    env = os.environ if environ is None else environ
    plat = sys.platform if platform is None else platform
    if plat.startswith("linux") and not (env.get("DISPLAY") or env.get("WAYLAND_DISPLAY")):
        return ("no display (DISPLAY and WAYLAND_DISPLAY are unset): the interactive viewer "
                "needs a desktop session; `biped-mj run --video PATH.mp4` renders offscreen")
    return ""


def check_display() -> None:
    """Raise ``ViewerUnavailable`` (a one-line ``ValueError``) where no window can open."""
    problem = display_problem()
    if problem:
        raise ViewerUnavailable(problem)


class ViewerHandle(Protocol):
    """What ``run_paced`` uses of ``mujoco.viewer.Handle``."""

    cam: Any

    def is_running(self) -> bool: ...

    def sync(self) -> None: ...

    def lock(self) -> AbstractContextManager[Any]: ...

    def set_texts(self, texts: Any) -> None: ...


@dataclass
class Controls:
    """Key presses from the viewer's thread, read by the stepping loop."""

    paused: bool = False
    restart: bool = False

    def on_key(self, keycode: int) -> None:
        """``launch_passive``'s key callback (GLFW key codes)."""
        if keycode == KEY_PAUSE:
            self.paused = not self.paused
        elif keycode == KEY_RESTART:
            self.restart = True


@dataclass
class PacedRun:
    """What ``run_paced`` did: frames synced, physics steps taken, simulated time stepped (s),
    restarts, the fall (why, '' if none), and the largest gap (s) between the simulated time and
    the scaled wall clock at a sync (either way; a re-anchored lag not counted)."""

    frames: int = 0
    steps: int = 0
    sim_time: float = 0.0
    restarts: int = 0
    fall: str = ""
    worst_gap: float = 0.0


def use_model_camera(cam: Any, m: Any, name: str = CAMERA) -> None:
    """Point the viewer's camera ``cam`` (``mjvCamera``) through the model's camera ``name``."""
    import mujoco

    cam_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, name)
    if cam_id < 0:
        raise ValueError(f"the model has no camera {name!r}")
    cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
    cam.fixedcamid = cam_id


def run_paced(
    loop: Any,
    viewer: ViewerHandle,
    controls: Controls | None = None,
    seed: int | None = 0,
    speed: float = 1.0,
    clock: Callable[[], float] = time.perf_counter,
    sleep: Callable[[float], None] = time.sleep,
    frame_dt: float = FRAME_DT,
    max_lag: float = MAX_LAG,
) -> PacedRun:
    """Step ``loop`` (a started ``ClosedLoop``: ``step()``, ``fell``, ``reason``, ``d``, ``m``,
    ``start(seed)``) in time with ``clock`` (s) and sync ``viewer`` every ``frame_dt`` s of
    wall time, until the viewer closes.

    At each frame the physics is stepped while ``d.time`` is more than half a step behind
    ``t_0 + speed (clock() - c_0)``, so after each sync the simulated time is within half a
    step of the scaled wall time; a lag over ``max_lag`` s of wall time (a stalled window)
    re-anchors the clock instead of racing to catch up. Pausing, restarting and a fall
    re-anchor it too. Returns what happened (``PacedRun``).
    """
    if not speed > 0:
        raise ValueError(f"speed {speed!r} is not allowed; allowed: > 0")
    controls = controls or Controls()
    d, dt = loop.d, float(loop.m.opt.timestep)
    out = PacedRun()
    anchor_wall, anchor_sim = clock(), float(d.time)
    next_frame = anchor_wall
    while viewer.is_running():
        now = clock()
        with viewer.lock():
            if controls.restart:
                controls.restart = False
                loop.start(seed)
                out.restarts += 1
                out.fall = ""
                anchor_wall, anchor_sim = now, float(d.time)
            if controls.paused or loop.fell:
                anchor_wall, anchor_sim = now, float(d.time)
            else:
                target = anchor_sim + speed * (now - anchor_wall)
                if target - d.time > speed * max_lag:
                    anchor_wall, anchor_sim = now, float(d.time)  # drop the lag
                    target = anchor_sim
                start_time = float(d.time)
                while d.time < target - 0.5 * dt and loop.step():
                    out.steps += 1
                out.sim_time += float(d.time) - start_time
                if loop.fell:
                    out.fall = out.fall or loop.reason
                else:
                    out.worst_gap = max(out.worst_gap, abs(float(d.time) - target))
            overlay = _overlay(loop, controls, out)
        viewer.set_texts(overlay)  # locks internally, as sync does: outside ``lock()``
        viewer.sync()
        out.frames += 1
        next_frame += frame_dt
        wait = next_frame - clock()
        if wait > 0:
            sleep(wait)
        else:
            next_frame = clock()  # a slow frame: no burst of catch-up frames
    return out


def _overlay(loop: Any, controls: Controls, run: PacedRun) -> Any:
    """The viewer's text overlay: time, stride, and the state of the run."""
    import mujoco

    stride = int(loop.last["stride"]) if run.steps else 0
    state = (f"fell: {run.fall}" if run.fall else "paused" if controls.paused else "running")
    left = "robot\ntime\nstride\nstate\nkeys"
    right = (f"{loop.robot}\n{loop.d.time:.2f} s\n{stride}\n{state}\n"
             "space pause, backspace restart")
    return (mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_TOPLEFT, left, right)


def view_closed_loop(robot: str, gait: str = TRACKED_GAIT, seed: int | None = 0,
                     speed: float = 1.0) -> PacedRun:
    """Open MuJoCo's viewer on the closed loop of ``robot`` ("I" or "II") on ``gait`` (a built-in
    name or a gait file), perturbed by ``seed``, in real time (``speed`` times), until the window
    is closed. ``ViewerUnavailable`` where there is no display (checked first, before any
    loading); a MuJoCo instability raises ``SimulationError``."""
    check_display()
    import mujoco.viewer

    from biped_mj.sim.rollout import ClosedLoop

    loop = ClosedLoop(robot, gait)
    if not jit.cache_is_fresh():
        print(COMPILING, file=sys.stderr, flush=True)
    loop.start(seed)
    loop.step()  # compile (or load) the kernels now, not in the first frame
    loop.start(seed)
    controls = Controls()
    try:
        handle = mujoco.viewer.launch_passive(loop.m, loop.d, key_callback=controls.on_key)
    except Exception as e:  # e.g. macOS outside mjpython, or a display without OpenGL
        raise RuntimeError(f"the interactive viewer could not open: {e}") from e
    with handle:
        with handle.lock():
            use_model_camera(handle.cam, loop.m)
        return run_paced(loop, handle, controls, seed=seed, speed=speed)
