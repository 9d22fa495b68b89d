"""Every model (both scenes, both robot files alone, both toe-pinned variants) steps 1 s under
seeded random control, with contacts and joint limits on, without a MuJoCo warning and without
NaN; and each scene left alone at its home pose collapses onto the floor without exploding.

The control is uniform over each actuator's full range, redrawn every 10 ms: harsher than any
controller (the robot falls, links hit the floor and joint limits), which is what should not
make the solver diverge or overflow its contact and constraint buffers.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
import pytest

from biped_mj.params import ROBOTS
from biped_mj.robot.mjcf import HOME_KEY, mjcf_path, scene_path, standing_height
from biped_mj.robot.pinned import pinned_model

DURATION = 1.0  # s
HOLD = 0.01  # s, control redrawn this often


def _scene(robot: str) -> mujoco.MjModel:
    """The committed scene file (robot on the floor), its include resolved from mjcf/."""
    return mujoco.MjModel.from_xml_path(str(scene_path(robot)))


def _alone(robot: str) -> mujoco.MjModel:
    """The committed robot file alone: no floor, so it falls freely."""
    return mujoco.MjModel.from_xml_path(str(mjcf_path(robot)))


MODELS: dict[str, Callable[[str], mujoco.MjModel]] = {
    "scene": _scene, "alone": _alone, "pinned": pinned_model,
}


def _warnings(d: mujoco.MjData) -> dict[str, int]:
    return {mujoco.mjtWarning(i).name: int(d.warning[i].number) for i in range(len(d.warning))}


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("kind", MODELS)
def test_random_control_steps_cleanly(robot: str, kind: str) -> None:
    m = MODELS[kind](robot)
    d = mujoco.MjData(m)
    if m.nkey:
        mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    rng = np.random.default_rng(60)
    lo, hi = m.actuator_ctrlrange.T
    steps = round(DURATION / m.opt.timestep)
    hold = max(1, round(HOLD / m.opt.timestep))
    contacts = 0
    for k in range(steps):
        if k % hold == 0:
            d.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(m, d)
        contacts = max(contacts, d.ncon)
    warnings = _warnings(d)
    assert not any(warnings.values()), warnings
    assert np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()
    assert np.isfinite(d.qacc).all() and np.isfinite(d.sensordata).all()
    assert d.time == pytest.approx(DURATION)
    if kind == "scene":
        assert contacts > 0  # it did touch the floor
    if kind == "alone":
        assert contacts == 0  # nothing to touch: the robot file has no floor


ZERO_CONTROL_TIME = 2.0  # s
ROOT_Z_MAX = 1.5  # m: above the standing hip (1.112 m) by more than any rebound could carry it
PENETRATION_MAX = 0.01  # m: the stiff contact (solref 4 ms) lets a falling body sink ~3 mm
AT_REST_QVEL = 0.1  # rad/s (m/s): measured 1e-3 after 2 s; a fall peaks near 20


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("lean_rate", [0.0, 0.2], ids=["still", "leaning"])
def test_home_pose_collapses_without_exploding(robot: str, lean_rate: float) -> None:
    """The scene at its ``home`` keyframe (= qpos0) under zero control for 2 s: the robot stands
    or collapses (Robot I balances exactly on its straight legs; Robot II's knee slides sink to
    their limit; with a 0.2 rad/s backward pitch rate both fall over), but the root never rises
    above ``ROOT_Z_MAX`` (the old qpos0, toes 1.1 m under the floor, shot it to 187 m), no geom
    sinks more than ``PENETRATION_MAX`` into the floor, it ends at rest (``AT_REST_QVEL``), and
    nothing is NaN or warned about. At rest on the floor the contact sensors carry the body
    weight (floor force on the toes, +z) when the toes are all that touch it."""
    m = _scene(robot)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key(HOME_KEY).id)
    assert d.qpos[1] == standing_height()
    d.qvel[2] = lean_rate  # rooty, rad/s
    z_max, deepest = float(d.qpos[1]), 0.0
    for _ in range(round(ZERO_CONTROL_TIME / m.opt.timestep)):
        mujoco.mj_step(m, d)
        z_max = max(z_max, float(d.qpos[1]))
        if d.ncon:
            deepest = min(deepest, float(d.contact.dist[: d.ncon].min()))
    assert not any(_warnings(d).values()), _warnings(d)
    assert np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()
    assert z_max <= ROOT_Z_MAX
    assert d.qpos[1] > 0.0
    assert deepest >= -PENETRATION_MAX
    assert np.abs(d.qvel).max() <= AT_REST_QVEL
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    toes = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"toe_{s}") for s in "lr"}
    touching = {int(g) for c in d.contact[: d.ncon] for g in (c.geom1, c.geom2)} - {floor}
    if lean_rate == 0.0:  # upright: only the toes touch, and at rest they carry M g
        assert touching == toes
        fz = d.sensor("grf_l").data[2] + d.sensor("grf_r").data[2]
        weight = float(m.body_mass.sum()) * -m.opt.gravity[2]
        # measured 1e-13 relative (|qvel| <= 1e-10 after 2 s); 1e-6 leaves room for round-off
        # while a wrong sign or a missing toe would be off by 100 % or 50 %
        assert fz == pytest.approx(weight, rel=1e-6)
    else:
        assert touching - toes  # fallen: some other link lies on the floor
