"""The Gymnasium environment (``biped_mj.envs``): registered, passes Gymnasium's own checker,
steps the project's closed loop under the project's rules, and the tracker baseline runs in it.

The strongest check is the reproduction: at ``frame_skip=1`` the environment driven by
``TrackerPolicy`` is the same computation as ``simulate`` with the tracker (same start, same
controller law, the same stepping-loop source), so its states must equal ``simulate``'s log.
Not bit for bit: the policy's action is ``ctrl / limit`` and the environment multiplies it
back (one rounding, ~1e-16 relative), and ``simulate`` runs the tracker inlined in the
compiled loop while the policy calls it through its Python wrapper (``test_compiled_loop``:
round-off). Measured: 2e-13 after 3 strides; the tolerance is 1e-9, as in ``test_compiled_loop``,
far below any logic difference (O(1), or different events).
"""

from __future__ import annotations

import subprocess
import sys
import warnings

import gymnasium
import numpy as np
import pytest
from conftest import egl_available
from gymnasium.utils.env_checker import check_env

import biped_mj.envs as E
from biped_mj.envs.run_env import ENERGY_WEIGHT, LIFTOFF_FORCE, TOUCHDOWN_FORCE
from biped_mj.sim.rollout import ClosedLoop, simulate

ROBOTS = ("I", "II")
TOL = 1e-9




def test_import_biped_mj_does_not_import_gymnasium() -> None:
    """Gymnasium is optional: the library (here up to the closed loop) loads without it; and
    ``gymnasium.make("biped_mj.envs:<id>")`` finds an environment without a prior import."""
    code = ("import sys, biped_mj, biped_mj.sim.rollout; "
            "assert 'gymnasium' not in sys.modules and 'biped_mj.envs' not in sys.modules; "
            "import gymnasium; "
            "env = gymnasium.make('biped_mj.envs:biped_mj/RobotII-v0'); "
            "assert env.unwrapped.robot == 'II'")
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("robot", ROBOTS)
def test_registered_env_passes_gymnasiums_checker(robot: str) -> None:
    """``gymnasium.make`` builds the registered environment, and ``check_env`` (spaces, seeded
    reset and step determinism, returned data not reused, each render mode, close) passes.
    Its only complaints allowed: the observation Box is unbounded (MuJoCo states and rates)."""
    env = gymnasium.make(E.ENV_IDS[robot])
    assert isinstance(env.unwrapped, E.BipedRunEnv) and env.unwrapped.robot == robot
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=not egl_available())
    other = [str(w.message) for w in seen if "infinity" not in str(w.message)]
    assert not other
    env.close()


def test_spaces_and_the_projects_start() -> None:
    """reset(seed) is ``ClosedLoop.start(seed)``; the observation is qpos without the root x,
    qvel and the two toe normal forces, all float64; actions are 8 numbers in [-1, 1]."""
    env = E.BipedRunEnv("II")
    assert env.observation_space.shape == (23,) and env.observation_space.dtype == np.float64
    assert env.action_space.shape == (8,) and env.action_space.dtype == np.float64
    assert (env.action_space.low == -1).all() and (env.action_space.high == 1).all()
    obs, info = env.reset(seed=5)
    loop = ClosedLoop("II")
    loop.start(5)
    d = loop.d
    np.testing.assert_array_equal(obs[:10], d.qpos[1:])
    np.testing.assert_array_equal(obs[10:21], d.qvel)
    np.testing.assert_array_equal(obs[21:], d.sensordata[loop.grf_adr + 2])
    assert info["x"] == d.qpos[0] and info["stride"] == 0
    np.testing.assert_array_equal(env.limits, [400.0, 4000.0, 400.0] * 2 + [100.0] * 2)
    obs2, _ = env.reset()  # unseeded: a different perturbation of the joint rates
    assert not np.array_equal(obs2[10:21], obs[10:21])


@pytest.mark.parametrize("robot", ROBOTS)
def test_tracker_baseline_reproduces_simulate(robot: str) -> None:
    """At frame_skip=1 the environment under ``TrackerPolicy`` reproduces ``simulate``'s run
    (module docstring: why 1e-9), its stride counter follows the tracker's touchdowns step
    for step, and each reward is the stated formula of the logged sample's speed and power."""
    strides = 2
    ro = simulate(robot, strides=strides, seed=3, progress=False)
    a = ro.arrays
    env = E.BipedRunEnv(robot)
    policy = E.TrackerPolicy(env)
    obs, _ = env.reset(seed=3)
    n = ro.summary["sim_steps"]
    qpos, power, reward, speed = [], [], [], []
    for _ in range(n):
        qpos.append(env.loop.d.qpos.copy())
        obs, r, terminated, truncated, info = env.step(policy(obs))
        assert not (terminated or truncated)
        assert info["stride"] == policy.tracker.stride
        power.append(info["power_abs"])
        speed.append(info["forward_speed"])
        reward.append(r)
    assert info["stride"] == strides
    assert np.abs(np.array(qpos) - a["qpos"]).max() <= TOL
    p_log = np.abs(a["actuator_force"] * a["actuator_velocity"]).sum(axis=1)  # W
    assert np.abs(np.array(power) - p_log).max() <= 1e-6 * p_log.max()
    dt = 0.001
    v_log = np.diff(np.r_[a["qpos"][:, 0], env.loop.d.qpos[0]]) / dt
    assert np.abs(np.array(speed) - v_log).max() <= 1e-6
    mg = env.body_weight
    assert mg == pytest.approx(638.0, rel=0.01)  # 65 kg (README: body weight 638 N)
    np.testing.assert_allclose(reward, v_log - ENERGY_WEIGHT * p_log / mg, atol=1e-6)


@pytest.mark.parametrize("robot", ROBOTS)
def test_tracker_baseline_runs_and_earns(robot: str) -> None:
    """Three strides without a fall at about the design speed: mean forward speed within
    0.1 m/s of 2 m/s (README: 1.956 and 1.991 m/s in steady running), the energy term a few
    per cent of it (module docstring's sizing of the weight), positive reward."""
    env = gymnasium.make(E.ENV_IDS[robot])
    policy = E.TrackerPolicy(env)
    obs, info = env.reset(seed=0)
    rewards, speeds, powers = [], [], []
    while info["stride"] < 3:
        obs, r, terminated, truncated, info = env.step(policy(obs))
        assert not (terminated or truncated), info
        rewards.append(r)
        speeds.append(info["forward_speed"])
        powers.append(info["power_abs"])
    assert 1.9 <= np.mean(speeds) <= 2.1
    energy_term = ENERGY_WEIGHT * np.mean(powers) / env.unwrapped.body_weight
    assert 0.02 <= energy_term <= 0.15  # m/s
    assert np.mean(rewards) == pytest.approx(np.mean(speeds) - energy_term, abs=1e-9)
    assert np.mean(rewards) > 1.7
    # a new episode restarts the policy's tracker too
    obs, info = env.reset(seed=1)
    for _ in range(300):
        obs, r, terminated, truncated, info = env.step(policy(obs))
        assert not terminated
    assert policy.tracker.stride == info["stride"] <= 1


def test_no_torque_falls_and_terminates() -> None:
    """Zero torque: the robot collapses, the project's fall rule ends the episode
    (terminated, with the rule's reason), and a step after the end changes nothing."""
    env = E.BipedRunEnv("I", frame_skip=10)
    env.reset(seed=0)
    steps, terminated = 0, False
    while not terminated and steps < 200:
        obs, r, terminated, truncated, info = env.step(np.zeros(8))
        steps += 1
    assert terminated and not truncated and steps <= 100  # within 1 s
    assert info["fall_reason"].startswith(("floor contact by", "hip below"))
    t = info["t"]
    obs2, r2, terminated2, _, info2 = env.step(np.zeros(8))
    assert terminated2 and info2["t"] == t and r2 == 0.0
    np.testing.assert_array_equal(obs2, obs)


def test_truncation_frame_skip_and_bad_input() -> None:
    env = E.BipedRunEnv("I", frame_skip=3, max_steps=4)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(8))
    _, info = env.reset(seed=0)
    policy = E.TrackerPolicy(env)
    for k in range(4):
        _, _, terminated, truncated, info = env.step(policy())
        assert not terminated and truncated == (k == 3)
    assert info["t"] == pytest.approx(4 * 3 * 0.001) and env.dt == pytest.approx(0.003)
    for bad in (np.full(8, np.nan), np.zeros(7), [np.inf] + [0.0] * 7):
        with pytest.raises(ValueError, match="finite"):
            env.step(bad)
    env.step(np.full(8, 5.0))  # beyond [-1, 1]: clipped, as the drives saturate
    np.testing.assert_array_equal(env.loop.last["ctrl"], env.limits)
    for kwargs, what in (({"robot": "III"}, "III"), ({"frame_skip": 0}, "frame_skip"),
                         ({"max_steps": 1.5}, "max_steps"), ({"render_mode": "human"}, "human"),
                         ({"energy_weight": -1.0}, "energy_weight")):
        with pytest.raises(ValueError, match=what):
            E.BipedRunEnv(**kwargs)


def test_touchdown_counter() -> None:
    """The environment's stride counter: the other toe at ``TOUCHDOWN_FORCE`` is a stride and
    the new support; chatter of the support toe is not; phase follows ``LIFTOFF_FORCE``."""
    env = E.BipedRunEnv("I")
    ctl = env.ctl
    ctl.reset(support=0)
    seq = [(600.0, 0.0), (0.0, 0.0), (200.0, 0.0), (0.0, 0.0), (0.0, 20.0), (0.0, 35.0),
           (0.0, 0.0), (0.0, 900.0), (40.0, 0.0)]
    out = []
    for f in seq:
        ctl.control(0.0, np.zeros(11), np.zeros(11), np.array(f))
        out.append((ctl.stride, ctl.support, ctl.phase))
    assert out == [(0, 0, 0), (0, 0, 1), (0, 0, 0), (0, 0, 1), (0, 0, 0), (1, 1, 0),
                   (1, 1, 1), (1, 1, 0), (2, 0, 0)]
    assert TOUCHDOWN_FORCE == 30.0 and LIFTOFF_FORCE == 1.0


def test_rgb_array_render() -> None:
    if not egl_available():
        pytest.skip("EGL offscreen rendering is unavailable here")
    env = E.BipedRunEnv("II", render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
    assert frame.std() > 5.0  # a picture (robot, floor, sky), not a blank buffer
    env.close()
    env.close()  # closing twice is allowed
    assert E.BipedRunEnv("II").render() is None
