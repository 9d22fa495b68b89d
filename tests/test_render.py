"""Video: a tiny synthetic run renders offscreen, encodes to mp4 and decodes with the expected
frames; the ground-force arrow appears on a loaded toe; bad paths and sizes are refused and an
interrupted video leaves nothing behind.

Decoding uses imageio-ffmpeg's frame reader: mediapy 1.2.7's ``read_video`` passes ffmpeg's
``-vsync`` option, which the ffmpeg 9 that imageio-ffmpeg 0.8 ships no longer accepts.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import imageio_ffmpeg
import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray

from biped_mj.analysis.render import (
    ARROW_TOWARDS_CAMERA,
    NEWTONS_PER_METRE,
    check_video_path,
    frame_indices,
    render_frames,
    render_rollout,
    write_video,
)
from biped_mj.sim.rollout import Rollout
from biped_mj.sim.rules import load_model

Array = NDArray[np.float64]

W, H = 64, 48  # px: small, even (h264 in yuv420p needs even sizes)
DT = 0.001  # s, the log interval (MuJoCo timestep of the MJCF)
SPAN = 0.3  # s of synthetic run: 0.3 s * 30 fps + the frame at t = 0 -> 10 frames
SPEED = 2.0  # m/s, the paper's running speed


@pytest.fixture(scope="module")
def egl() -> None:
    """Skip when no offscreen GL context can be made at all; fail when one could be, but
    mujoco was imported before ``MUJOCO_GL=egl`` was set (a set-up error, not a missing EGL)."""
    m, _ = load_model("I")
    try:
        mujoco.Renderer(m, 16, 16).close()
    except Exception as e:
        if mujoco.GLContext is not None and mujoco.GLContext.__module__ != "mujoco.egl":
            pytest.fail(
                f"mujoco was imported with GL backend {mujoco.GLContext.__module__} before "
                f"MUJOCO_GL=egl was set (set it before the first mujoco import): {e}"
            )
        pytest.skip(f"EGL offscreen rendering is unavailable here: {e}")


def synthetic_run(moving: bool = True, force_n: float = 0.0) -> Rollout:
    """The home keyframe for ``SPAN`` s, logged every ``DT``: moving forward at ``SPEED`` with
    the left hip swinging +-0.5 rad (or standing still), ``force_n`` N up on the left toe."""
    m, _ = load_model("I")
    t = np.arange(round(SPAN / DT) + 1) * DT
    qpos = np.tile(m.key_qpos[0], (len(t), 1))
    if moving:
        hip_l = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "hip_l")
        qpos[:, 0] += SPEED * t
        qpos[:, m.jnt_qposadr[hip_l]] += 0.5 * np.sin(2.0 * np.pi * t / SPAN)
    grf = np.zeros((len(t), 2, 3))
    grf[:, 0, 2] = force_n
    return Rollout("I", {"t": t, "qpos": qpos, "grf": grf})


def decode(path: Path) -> tuple[NDArray[np.uint8], float]:
    """(n, height, width, 3) uint8 frames and the frame rate of the video at ``path``."""
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    frames = [np.frombuffer(b, dtype=np.uint8).reshape(h, w, 3) for b in reader]
    return np.stack(frames), float(meta["fps"])


def mean_abs_diff(a: NDArray[np.uint8], b: NDArray[np.uint8]) -> float:
    return float(np.abs(a.astype(float) - b.astype(float)).mean())


def test_frame_indices_pick_nearest_sample_in_real_time() -> None:
    t = np.arange(1001) * DT  # 1 s at 1 kHz
    idx = frame_indices(t, fps=30.0)
    assert len(idx) == 31  # frames at 0, 1/30, ..., 30/30 s
    # each frame shows the sample nearest k / 30 s: within half a log interval
    assert np.abs(t[idx] - np.arange(31) / 30.0).max() <= DT / 2 + 1e-12
    assert len(frame_indices(t, fps=30.0, max_seconds=0.5)) == 16
    with pytest.raises(ValueError, match="fps"):
        frame_indices(t, fps=0.0)


@pytest.mark.usefixtures("egl")
def test_tiny_video_decodes_with_expected_frames_and_motion(tmp_path: Path) -> None:
    moving = render_rollout(synthetic_run(), tmp_path / "moving.mp4", width=W, height=H,
                            progress=False)
    still = render_rollout(synthetic_run(moving=False), tmp_path / "still.mp4", width=W,
                           height=H, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["moving.mp4", "still.mp4"]
    frames, fps = decode(moving)
    n = round(SPAN * 30) + 1
    assert frames.shape == (n, H, W, 3)
    assert fps == pytest.approx(30.0)
    still_frames, _ = decode(still)
    assert still_frames.shape == (n, H, W, 3)
    # A standing robot gives the same picture every frame up to the codec's noise; moving
    # 0.6 m (more than a 0.5 m floor square scrolls past) with a swinging leg changes the
    # picture by far more. Both measured in mean grey levels (0-255) per pixel.
    noise = max(mean_abs_diff(still_frames[0], f) for f in still_frames)
    motion = mean_abs_diff(frames[0], frames[-1])
    assert noise < 1.0
    assert motion > 5.0 * max(noise, 1.0)
    # real time: consecutive frames are different samples, 1/30 s apart, so every one changes
    steps = [mean_abs_diff(a, b) for a, b in zip(frames[:-1], frames[1:], strict=True)]
    assert min(steps) > noise


@pytest.mark.usefixtures("egl")
def test_ground_force_arrow_is_drawn_to_scale() -> None:
    """One body weight up on the left toe draws an arrow from the toe's contact point to
    0.638 m above it (1 m per 1000 N), where the side camera's own projection puts it."""
    w, h = 320, 240  # px: the arrow spans ~50 rows, its 2 cm shaft ~3 columns
    body_weight = 638.0  # N: 65 kg * 9.81 m/s^2, the MJCF's total mass
    ro = synthetic_run(moving=False, force_n=body_weight)
    qpos, grf = ro.arrays["qpos"][:1], ro.arrays["grf"][:1]

    def arrow_rows(force: Array) -> NDArray[np.int_]:
        f = render_frames("I", qpos, force, w, h)[0].astype(int)
        green = (f[..., 1] > f[..., 0] + 60) & (f[..., 1] > f[..., 2] + 60)  # only the arrow
        return np.nonzero(green.any(axis=1))[0]

    assert len(arrow_rows(0.5 * grf / body_weight)) == 0  # 0.5 N: below the contact threshold

    m, d = load_model("I")
    d.qpos[:] = qpos[0]
    mujoco.mj_forward(m, d)
    cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "side")
    eye = d.cam_xpos[cam]  # looks along +y (xyaxes "1 0 0 0 0 1"): image up is world z
    focal = (h / 2) / np.tan(np.radians(m.cam_fovy[cam]) / 2)  # px

    def row(y: float, z: float) -> float:
        return h / 2 - (z - eye[2]) / (y - eye[1]) * focal

    toe = d.geom_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "toe_l")]
    y = toe[1] - ARROW_TOWARDS_CAMERA
    base = toe[2] - m.geom_size[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "toe_l"), 0]
    rows = arrow_rows(grf)
    # 2 px at the base (rasterisation). At the tip the cone (3.5 cm base radius, 21 cm long)
    # is under a pixel wide for its last ~4 cm, ~3 px here (76 px/m), so it may end up to
    # that much short: 5 px is 7 cm, 70 N; half or twice the scale would miss by 24 px or more
    assert rows.max() == pytest.approx(row(y, base), abs=2.0)
    assert rows.min() == pytest.approx(row(y, base + body_weight / NEWTONS_PER_METRE), abs=5.0)


def test_bad_video_paths_and_sizes(tmp_path: Path) -> None:
    ro = synthetic_run()
    for bad, what in ((tmp_path / "v.avi", ".mp4"), (tmp_path / "missing" / "v.mp4", "missing")):
        with pytest.raises(ValueError, match=what):
            render_rollout(ro, bad, width=W, height=H, progress=False)
    (tmp_path / "dir.mp4").mkdir()
    with pytest.raises(ValueError, match="directory"):
        check_video_path(tmp_path / "dir.mp4")
    for w, h in ((63, 48), (64, 0), (4096, 48)):
        with pytest.raises(ValueError, match="width|height"):
            render_rollout(ro, tmp_path / "v.mp4", width=w, height=h, progress=False)
    assert [p.name for p in tmp_path.iterdir()] == ["dir.mp4"]


def test_interrupted_video_leaves_nothing(tmp_path: Path) -> None:
    def frames() -> Iterator[NDArray[np.uint8]]:
        for _ in range(3):
            yield np.zeros((H, W, 3), dtype=np.uint8)
        raise RuntimeError("renderer died")

    with pytest.raises(RuntimeError, match="renderer died"):
        write_video(frames(), tmp_path / "v.mp4", (H, W), progress=False)
    assert list(tmp_path.iterdir()) == []
