"""Offscreen video of a closed-loop run: the MJCF robot from its tracking side camera.

Rendering is offscreen, through the backend ``MUJOCO_GL`` names (``biped_mj/__init__.py`` picks
EGL on a headless Linux machine where the user has not chosen one; Mesa's EGL renders on the
CPU where there is no GPU). The picture is the model's own: camera ``side``
(``mode="trackcom"``: it follows the robot's centre of mass at a fixed offset, 4 m to the side,
so the robot stays in frame and the floor scrolls past), and the checker floor (material
``grid``), whose squares are 0.5 m on a side (measured from a top-down render), so at the
paper's 2 m/s four squares pass per second, about two per stride of 0.467 s. Shadows are off
and ``offsamples="0"`` in the MJCF, which keeps a frame cheap: measured on 2 CPU cores with
Mesa, about 13 ms to render a 640 x 480 frame and 20-25 ms with the h264 encoding.

Optionally the ground force on each loaded toe is drawn as an arrow from its contact point
(the bottom of the toe sphere), 1 m per ``NEWTONS_PER_METRE`` N, placed a little towards the
camera so the leg does not hide it.

Playback is real time: frame k shows the logged sample nearest t_0 + k / fps.

``render_frames`` returns frames as an array (for a notebook: ``mediapy.show_video``);
``render_rollout`` streams them into an mp4 (h264 through mediapy with imageio-ffmpeg's ffmpeg
binary), written to a temporary file beside the target and renamed, so a video is complete
or absent.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from biped_mj.io import atomic_write
from biped_mj.sim.rules import CONTACT_FORCE_MIN, load_model

Array = NDArray[np.float64]

CAMERA = "side"  # the MJCF's tracking side camera
NEWTONS_PER_METRE = 1000.0  # N of ground force per m of arrow (body weight, 638 N: 0.64 m)
ARROW_WIDTH = 0.02  # m, shaft radius of a force arrow
ARROW_TOWARDS_CAMERA = 0.2  # m, arrows drawn this far on the camera's side (-y) of the toes
ARROW_RGBA = np.array([0.15, 0.75, 0.2, 1.0], dtype=np.float32)
TOE_GEOMS = ("toe_l", "toe_r")
# h264 at a constant quantiser of 20 (mediapy's own default up to 640 x 480) with x264's
# "superfast" preset: measured here, encoding drops from ~15 to ~4 ms a 640 x 480 frame for
# about 20 % more bytes than the default "medium" preset.
VIDEO_QP = 20
VIDEO_FFMPEG_ARGS = "-preset superfast"


def frame_indices(
    t: Array, fps: float = 30.0, max_seconds: float | None = None
) -> NDArray[np.int_]:
    """Indices into the log times ``t`` (n,) (s, increasing) of real-time frames at ``fps``.

    Frame k is at t[0] + k / fps, for every such time up to t[-1] (or t[0] + ``max_seconds``),
    and shows the logged sample nearest it. Returns (n_frames,) int indices.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) == 0:
        raise ValueError(f"log times must be a non-empty 1-D array, got shape {t.shape}")
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps {fps!r} is not allowed; allowed: a positive number")
    if max_seconds is not None and not (np.isfinite(max_seconds) and max_seconds > 0):
        raise ValueError(f"max_seconds {max_seconds!r} is not allowed; allowed: > 0 or None")
    span = float(t[-1] - t[0])
    if max_seconds is not None:
        span = min(span, float(max_seconds))
    n_frames = int(np.floor(span * fps + 1e-9)) + 1
    if len(t) == 1:
        return np.zeros(n_frames, dtype=int)
    tf = t[0] + np.arange(n_frames) / fps
    right = np.clip(np.searchsorted(t, tf), 1, len(t) - 1)
    left = right - 1
    return np.where(np.abs(t[left] - tf) <= np.abs(t[right] - tf), left, right)


def _check_size(m: mujoco.MjModel, width: int, height: int) -> None:
    """Even sizes (h264 in yuv420p) within the model's offscreen buffer."""
    w_max, h_max = m.vis.global_.offwidth, m.vis.global_.offheight
    for name, v, hi in (("width", width, w_max), ("height", height, h_max)):
        if not isinstance(v, int | np.integer) or v < 2 or v % 2 or v > hi:
            raise ValueError(
                f"video {name} {v!r} is not allowed; allowed: an even number of pixels "
                f"from 2 to {hi} (the model's offscreen buffer is {w_max} x {h_max})"
            )


def _add_arrow(scene: mujoco.MjvScene, start: Array, end: Array) -> None:
    """Append an arrow from ``start`` to ``end`` (world frame, m) to ``scene``.

    MuJoCo draws an ``mjGEOM_ARROW`` of size[2] = L only L / 2 long (shaft to L / 3, head to
    L / 2: the classic renderer scales its unit cylinder and cone by L / 6), and
    ``mjv_connector`` sets L to the distance between the points; so the connector is given
    twice the length, and the arrow's tip lands on ``end``.
    """
    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        g, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(), ARROW_RGBA
    )
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, ARROW_WIDTH, start,
                         start + 2.0 * (end - start))
    g.category = mujoco.mjtCatBit.mjCAT_DECOR
    scene.ngeom += 1


def _frame_source(
    robot: str,
    qpos_frames: Array,
    grf_frames: Array | None,
    width: int,
    height: int,
    camera: str | mujoco.MjvCamera,
    newtons_per_metre: float,
) -> Iterator[NDArray[np.uint8]]:
    """Check the inputs now; return an iterator of one (height, width, 3) uint8 RGB frame per
    row of ``qpos_frames`` (n, nq), rendered as it is consumed."""
    m, d = load_model(robot)
    _check_size(m, width, height)
    qpos_frames = np.asarray(qpos_frames, dtype=float)
    if qpos_frames.ndim != 2 or qpos_frames.shape[1] != m.nq:
        raise ValueError(
            f"qpos frames have shape {qpos_frames.shape}; allowed: (n, {m.nq}) for Robot {robot}"
        )
    if grf_frames is not None:
        grf_frames = np.asarray(grf_frames, dtype=float)
        if grf_frames.shape != (len(qpos_frames), 2, 3):
            raise ValueError(
                f"ground forces have shape {grf_frames.shape}; allowed: "
                f"({len(qpos_frames)}, 2, 3) (left and right toe, world frame, N)"
            )
        if not newtons_per_metre > 0:
            raise ValueError(f"newtons_per_metre {newtons_per_metre!r} is not allowed; "
                             "allowed: > 0")
    if isinstance(camera, str) and mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
        names = [m.cam(i).name for i in range(m.ncam)]
        raise ValueError(f"unknown camera {camera!r}; allowed: {', '.join(names)}")
    toes = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in TOE_GEOMS]
    toe_bottom = np.array([[0.0, ARROW_TOWARDS_CAMERA, m.geom_size[g, 0]] for g in toes])

    def frames() -> Iterator[NDArray[np.uint8]]:
        try:
            renderer = mujoco.Renderer(m, height, width)
        except Exception as e:  # no usable GL context: say how rendering is configured
            raise RuntimeError(
                f"offscreen rendering is unavailable (MUJOCO_GL="
                f"{os.environ.get('MUJOCO_GL')!r}, which must be 'egl' before mujoco is "
                f"first imported): {e}"
            ) from e
        with renderer:
            for i, qpos in enumerate(qpos_frames):
                d.qpos[:] = qpos
                mujoco.mj_kinematics(m, d)
                mujoco.mj_comPos(m, d)  # subtree COM, which the trackcom camera follows
                mujoco.mj_camlight(m, d)
                renderer.update_scene(d, camera=camera)
                if grf_frames is not None:
                    for side, g in enumerate(toes):
                        f = grf_frames[i, side]
                        if f[2] > CONTACT_FORCE_MIN:
                            start = d.geom_xpos[g] - toe_bottom[side]
                            _add_arrow(renderer.scene, start, start + f / newtons_per_metre)
                yield renderer.render()

    return frames()


def render_frames(
    robot: str,
    qpos_frames: Array,
    grf_frames: Array | None = None,
    width: int = 640,
    height: int = 480,
    camera: str | mujoco.MjvCamera = CAMERA,
    newtons_per_metre: float = NEWTONS_PER_METRE,
) -> NDArray[np.uint8]:
    """Render MuJoCo poses of ``robot`` ("I" or "II") as frames.

    ``qpos_frames``: (n, 11) MuJoCo qpos, one per frame. ``grf_frames``: optional (n, 2, 3)
    world-frame force of the floor on the left and right toe (N), drawn as arrows from toes
    with more than ``CONTACT_FORCE_MIN`` of normal force. ``camera``: a camera name of the model
    or a ``mujoco.MjvCamera``. Returns (n, height, width, 3) uint8 RGB.
    """
    frames = list(_frame_source(robot, qpos_frames, grf_frames, width, height, camera,
                                newtons_per_metre))
    return np.stack(frames) if frames else np.zeros((0, height, width, 3), dtype=np.uint8)


def check_video_path(path: str | os.PathLike[str]) -> Path:
    """``path`` as a Path if it ends in .mp4 and its directory exists and is writable."""
    p = Path(path)
    if p.suffix.lower() != ".mp4":  # also ".mp4" alone: a hidden name with no suffix
        raise ValueError(f"video path {str(p)!r} is not allowed; allowed: a file name ending "
                         "in .mp4 (e.g. run.mp4)")
    parent = p.parent
    if not parent.is_dir():
        raise ValueError(f"video path {str(p)!r}: directory {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"video path {str(p)!r}: directory {str(parent)!r} is not writable")
    if p.is_dir():
        raise ValueError(f"video path {str(p)!r} is a directory")
    return p


def _mediapy() -> Any:
    """mediapy, pointed at imageio-ffmpeg's ffmpeg binary (there is none on PATH)."""
    import imageio_ffmpeg
    import mediapy

    mediapy.set_ffmpeg(imageio_ffmpeg.get_ffmpeg_exe())
    return mediapy


def write_video(
    frames: Iterator[NDArray[np.uint8]] | NDArray[np.uint8],
    path: str | os.PathLike[str],
    shape: tuple[int, int],
    fps: float = 30.0,
    n_frames: int | None = None,
    progress: bool = True,
) -> Path:
    """Encode (height, width, 3) uint8 frames into the mp4 ``path`` (h264), atomically.

    ``shape`` = (height, width). Frames stream through ffmpeg into a temporary file beside
    ``path`` that is renamed onto it once complete; on any error nothing is left behind.
    """
    p = check_video_path(path)
    media = _mediapy()

    def encode(tmp: str) -> None:
        with media.VideoWriter(Path(tmp), shape, fps=fps, qp=VIDEO_QP,
                               ffmpeg_args=VIDEO_FFMPEG_ARGS) as writer:
            for frame in tqdm(frames, total=n_frames, desc=f"video {p.name}", unit="frame",
                              disable=not progress, leave=False):
                writer.add_image(frame)

    atomic_write(p, encode, suffix=".mp4")
    return p


def render_rollout(
    ro: Any,
    path: str | os.PathLike[str],
    fps: float = 30.0,
    width: int = 640,
    height: int = 480,
    grf_arrow: bool = True,
    max_seconds: float | None = None,
    progress: bool = True,
) -> Path:
    """Render the closed-loop run ``ro`` (a ``biped_mj.rollout.Rollout``) to the mp4 ``path``.

    Real-time playback at ``fps`` (frame k: the logged sample nearest t_0 + k / fps), the
    first ``max_seconds`` of the run (all of it by default), ``width`` x ``height`` pixels,
    the ground force on each loaded toe as an arrow (1 m per ``NEWTONS_PER_METRE`` N) when
    ``grf_arrow``. Written through a temporary file and a rename; returns the path.
    """
    p = check_video_path(path)
    a = ro.arrays
    idx = frame_indices(a["t"], fps, max_seconds)
    grf = a["grf"][idx] if grf_arrow else None
    frames = _frame_source(ro.robot, a["qpos"][idx], grf, width, height, CAMERA,
                           NEWTONS_PER_METRE)
    return write_video(frames, p, (height, width), fps, n_frames=len(idx), progress=progress)
