"""Every model (both free MJCF robots, both toe-pinned variants) steps 1 s under seeded random
control, with contacts and joint limits on, without a MuJoCo warning and without NaN.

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
from biped_mj.robot.mjcf import mjcf_path
from biped_mj.robot.pinned import pinned_model

DURATION = 1.0  # s
HOLD = 0.01  # s, control redrawn this often


def _free(robot: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(mjcf_path(robot)))


MODELS: dict[str, Callable[[str], mujoco.MjModel]] = {"free": _free, "pinned": pinned_model}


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
    warnings = {
        mujoco.mjtWarning(i).name: int(d.warning[i].number) for i in range(len(d.warning))
    }
    assert not any(warnings.values()), warnings
    assert np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()
    assert np.isfinite(d.qacc).all() and np.isfinite(d.sensordata).all()
    assert d.time == pytest.approx(DURATION)
    if kind == "free":
        assert contacts > 0  # it did touch the floor
