# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # biped_mj quick start
#
# Load a robot, run it closed loop with the project's tracker, plot the ground force and
# render a short video. This file is a notebook in jupytext's percent format: run it as a
# script (`.venv/bin/python examples/quickstart.py`), or open it in Jupyter with jupytext
# (`jupytext --to notebook examples/quickstart.py`), where the plot and the video show inline.
#
# Settings (environment variables): `BIPED_QUICKSTART_OUT` the output folder (default: a new
# temporary folder), `BIPED_QUICKSTART_ROBOT` ("I" rotary knees, "II" prismatic knees; default
# "I"), `BIPED_QUICKSTART_STRIDES` (default 3), `BIPED_QUICKSTART_VIDEO_S` seconds of video
# (default 1; 0 for none), `BIPED_QUICKSTART_WIDTH` / `_HEIGHT` pixels (default 640 x 480).

# %%
import os
import sys
import tempfile
from pathlib import Path

import biped_mj  # noqa: F401  (first: it picks MuJoCo's offscreen GL backend on a headless Linux)


def in_notebook() -> bool:
    """Whether this runs in a Jupyter kernel (where figures and videos display inline)."""
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    return shell is not None and type(shell).__name__ == "ZMQInteractiveShell"


NOTEBOOK = in_notebook()
HEADLESS = sys.platform.startswith("linux") and not (
    os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))

import matplotlib  # noqa: E402

if not NOTEBOOK and HEADLESS:
    matplotlib.use("Agg")  # no display: draw into files only
import matplotlib.pyplot as plt  # noqa: E402

OUT = Path(os.environ.get("BIPED_QUICKSTART_OUT") or tempfile.mkdtemp(prefix="biped_mj_"))
OUT.mkdir(parents=True, exist_ok=True)
ROBOT = os.environ.get("BIPED_QUICKSTART_ROBOT", "I")
STRIDES = int(os.environ.get("BIPED_QUICKSTART_STRIDES", "3"))
VIDEO_S = float(os.environ.get("BIPED_QUICKSTART_VIDEO_S", "1.0"))
WIDTH = int(os.environ.get("BIPED_QUICKSTART_WIDTH", "640"))
HEIGHT = int(os.environ.get("BIPED_QUICKSTART_HEIGHT", "480"))
print(f"Robot {ROBOT}, {STRIDES} strides, output in {OUT}")

# %% [markdown]
# ## The model
#
# `load_model` compiles the robot's committed MJCF (`mjcf/robot_i.xml`, `mjcf/robot_ii.xml`):
# a planar root at the hip (slide x, slide z, hinge y), then hips, knees (Robot II: slides),
# ankles and shoulders, one motor each, and a toe sphere on each foot.

# %%
import mujoco  # noqa: E402

from biped_mj.sim.rules import load_model  # noqa: E402

m, d = load_model(ROBOT)
for b in range(1, m.nbody):  # body 0 is the world
    print(f"{m.body(b).name:12s} {m.body_mass[b]:6.2f} kg")
print("joints:", [m.joint(j).name for j in range(m.njnt)])
print("actuators:", [m.actuator(a).name for a in range(m.nu)],
      "limits:", m.actuator_ctrlrange[:, 1])
print(f"total mass {mujoco.mj_getTotalmass(m):.1f} kg, timestep {m.opt.timestep} s")

# %% [markdown]
# ## A closed-loop run
#
# `simulate` starts at mid-stance of the reference gait and runs the PD + computed-torque
# tracker (the default controller) until the requested strides are done or the robot falls.
# `ro.arrays` is the per-step log (`rollout.npz`'s columns), `ro.summary` its headline numbers.

# %%
from biped_mj.sim.rollout import simulate  # noqa: E402

ro = simulate(ROBOT, "collocated", strides=STRIDES, seed=0, progress=False)
s = ro.summary
print(f"fell: {s['fell']} {s['fall_reason']}; strides {s['strides_completed']}, "
      f"{s['sim_steps']} steps of 1 ms in {s['sim_wall_time_s']:.3f} s of wall time")
for key in ("speed_mps", "stance_s", "flight_s", "energy_abs_J_per_stride"):
    if key in s:
        print(f"{key}: {s[key]:.3f}")

# %% [markdown]
# ## Ground force
#
# `grf` (n, 2, 3) is the world-frame force of the floor on the left and right toe, from
# MuJoCo's contact sensors: x tangential, z normal. Over a stride the normal force carries the
# body weight on average; during stance it peaks at a few body weights.

# %%
t, grf = ro.arrays["t"], ro.arrays["grf"]
weight = mujoco.mj_getTotalmass(m) * -m.opt.gravity[2]
fig, ax = plt.subplots(figsize=(8, 3.5))
for k, side in enumerate(("left", "right")):
    ax.plot(t, grf[:, k, 2], color=f"C{k}", label=f"{side} toe, normal")
    ax.plot(t, grf[:, k, 0], "--", color=f"C{k}", lw=0.8, label=f"{side} toe, tangential")
ax.axhline(weight, color="k", lw=0.6, ls=":", label=f"body weight ({weight:.0f} N)")
ax.set(xlabel="t (s)", ylabel="force of the ground (N)", title=f"Robot {ROBOT}: ground force")
ax.legend(fontsize=7, ncol=3)
fig.tight_layout()
grf_png = OUT / "ground_force.png"
fig.savefig(grf_png, dpi=100)
print("figure:", grf_png)
if NOTEBOOK:
    plt.show()
else:
    plt.close(fig)

# %% [markdown]
# ## Video
#
# `render_frames` renders MuJoCo poses from the model's tracking side camera offscreen (EGL on
# a headless machine), with the ground force drawn as an arrow on a loaded toe; `frame_indices`
# picks the logged samples for real-time playback. The frames go into an mp4
# (`write_video`; `render_rollout` does both steps in one) and, in a notebook, inline through
# `mediapy.show_video`.

# %%
from biped_mj.analysis.render import frame_indices, render_frames, write_video  # noqa: E402

FPS = 30.0
if VIDEO_S > 0:
    idx = frame_indices(t, FPS, max_seconds=VIDEO_S)
    frames = render_frames(ROBOT, ro.arrays["qpos"][idx], grf[idx], width=WIDTH, height=HEIGHT)
    video = write_video(frames, OUT / "run.mp4", (HEIGHT, WIDTH), fps=FPS, progress=False)
    print(f"video: {video} ({len(frames)} frames)")
    if NOTEBOOK:
        import imageio_ffmpeg
        import mediapy

        mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())  # no ffmpeg needed on PATH
        mediapy.show_video(frames, fps=FPS)

# %% [markdown]
# ## Next
#
# - `examples/custom_controller.py`: your own controller in the same loop
#   (`controllers.base.Controller`).
# - `biped_mj.envs`: the same robots as Gymnasium environments (`pip install '.[gym]'`;
#   `gymnasium.make("biped_mj.envs:biped_mj/RobotI-v0")`), with the tracker as a baseline
#   policy (`biped_mj.envs.TrackerPolicy`).
