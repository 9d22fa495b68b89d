"""``BipedRunEnv``: a Gymnasium environment of one running biped, on the project's closed loop.

The plant is stepped through ``biped_mj.sim.rollout.ClosedLoop`` with a controller
(``_ActionController``) whose ``control`` returns the environment's current action, so the
rules of a run are the project's own, written once (``biped_mj.sim.rules``): the start at
mid-stance of the reference with a seeded perturbation, the fall rules (a contact with the
ground by any geom but a toe, or the hip below 0.5 m) as termination, and a MuJoCo
instability (NaN or a warning) raised as ``SimulationError`` with the time and the state.

Spaces (all float64):

- observation (23,): MuJoCo ``qpos[1:]`` (10: hip height z, torso pitch, then hip, knee, ankle
  of the left and of the right leg, left and right shoulder; the root x is left out: it grows
  without bound and the dynamics do not depend on it; it is ``info["x"]``), ``qvel`` (11: hip
  x and z rates, pitch rate, joint rates) and the normal force of the floor on the left and
  right toe (2, N) from the contact sensors, one physics step old: exactly what a controller
  of the project receives at the next step (``controllers.base.Controller.control``).
  Units: m, rad, m/s, rad/s; Robot II's knee entries are slides (m, m/s).
- action (8,) in [-1, 1]: joint torques as fractions of the actuator limits (MuJoCo actuator
  order hip, knee, ankle left; hip, knee, ankle right; shoulders; ``params.Actuation``: 400 N m,
  Robot II's knee slides 4000 N, shoulders 100 N m). Values outside [-1, 1] are clipped (as the
  drives saturate); a non-finite action is refused with ``ValueError``.

Reward per environment step (``frame_skip`` physics steps of 1 ms):
``v - energy_weight * P / (M g)``, with ``v`` the hip's mean forward speed over the step (m/s),
``P`` the mean absolute joint power ``sum_j |tau_j omega_j|`` over the step (W; the integrand
of the project's E_abs, no regeneration) and ``M g`` the body weight (N), so both terms are in
m/s. ``energy_weight`` defaults to ``ENERGY_WEIGHT`` = 0.05: the tracker running at its ~2 m/s
spends ~1 kW of absolute joint power (E_abs ~ 460 J per 0.467 s stride), P / (M g) ~ 1.5 m/s,
so its energy term is ~0.08 m/s, a few per cent of its speed term: energy only ranks gaits of
about the same speed, and standing still (reward 0) never beats running.

Episodes end by termination on a fall (``ClosedLoop.fell``; ``info["fall_reason"]``) or by
truncation after ``max_steps`` environment steps. ``render_mode="rgb_array"`` renders the
model's tracking side camera offscreen (EGL where ``biped_mj`` chose it).

``TrackerPolicy`` is a baseline: the project's ``RunningTracker`` run on the environment's
MuJoCo state, returning its torques as actions (at ``frame_skip=1`` the environment then
reproduces ``biped_mj.sim.rollout.simulate`` with the tracker).
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from biped_mj.gait.spec import TRACKED_GAIT
from biped_mj.params import check_robot
from biped_mj.sim.eventgains import event_gains
from biped_mj.sim.rollout import ClosedLoop
from controllers.base import FLIGHT, STANCE
from controllers.tracker import RunningTracker

Array = NDArray[np.float64]

ENERGY_WEIGHT = 0.05  # dimensionless: weight of P / (M g) against the forward speed (m/s)
TOUCHDOWN_FORCE = 30.0  # N: the swing toe this loaded has touched down (the tracker's value)
LIFTOFF_FORCE = 1.0  # N: a toe with less is off the ground (``rules.CONTACT_FORCE_MIN``)
CAMERA = "side"  # the MJCF's tracking side camera
N_OBS = 10 + 11 + 2  # qpos[1:], qvel, toe normal forces


class _ActionController:
    """The ``controllers.base.Controller`` that plays the environment's action: ``control``
    returns the stored torques; ``stride``, ``phase``, ``support`` follow the toe forces.

    A touchdown (a stride) is the *other* toe than the support's carrying ``TOUCHDOWN_FORCE``;
    it becomes the support leg. Alternation is the whole debounce: a landing toe and a
    lifting toe chatter on and off the floor for a few 1 ms steps, at up to a few hundred N
    (measured on the tracker's runs), which a per-toe on/off threshold would count as extra
    strides. A hop on the support leg is not a stride. ``phase`` is ``STANCE`` while either toe
    carries more than ``LIFTOFF_FORCE``, else ``FLIGHT`` (a label only; the chatter shows).
    """

    def __init__(self, model: Any, table: Any, limits: Array) -> None:
        self.limits = np.asarray(limits, dtype=float).copy()
        self.ctrl = np.zeros(len(self.limits))
        self.reset()

    def reset(self, support: int = 0, t: float = 0.0) -> None:
        self.stride, self.phase, self.support = 0, STANCE, support
        self.events: list[tuple[str, float]] = [("start", t)]
        self.ctrl[:] = 0.0

    def control(self, t: float, qpos: Array, qvel: Array, toe_force: Array) -> Array:
        if toe_force[1 - self.support] >= TOUCHDOWN_FORCE:
            self.stride, self.support = self.stride + 1, 1 - self.support
            self.events.append(("touchdown", t))
        self.phase = STANCE if max(toe_force[0], toe_force[1]) > LIFTOFF_FORCE else FLIGHT
        return self.ctrl.copy()


class BipedRunEnv(gym.Env[Array, Array]):
    """Robot ``robot`` ("I" rotary knees, "II" prismatic knees) running on gait ``gait`` (its
    reference sets the start; a built-in name or a gait file), ``frame_skip`` physics steps
    of 1 ms per action, at most ``max_steps`` actions per episode (default 5 s, about 10
    strides). Module docstring: spaces, reward, episode ends.

    ``frame_skip`` defaults to 1, the rate the project's tracker is designed for: holding its
    torques for 4 or 5 ms, ``TrackerPolicy`` falls within 2-16 strides (measured, seeds 0-3,
    both robots; at 2 ms it ran the 8 strides tried). A learner may well choose more."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        robot: str = "I",
        gait: str = TRACKED_GAIT,
        frame_skip: int = 1,
        max_steps: int = 5000,
        render_mode: str | None = None,
        energy_weight: float = ENERGY_WEIGHT,
        width: int = 640,
        height: int = 480,
    ) -> None:
        check_robot(robot)
        for name, v in (("frame_skip", frame_skip), ("max_steps", max_steps)):
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                raise ValueError(f"{name} {v!r} is not allowed; allowed: an integer >= 1")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not allowed; allowed: None, "
                             + ", ".join(map(repr, self.metadata["render_modes"])))
        if not np.isfinite(energy_weight) or energy_weight < 0:
            raise ValueError(f"energy_weight {energy_weight!r} is not allowed; allowed: >= 0")
        self.robot, self.frame_skip, self.max_steps = robot, int(frame_skip), int(max_steps)
        self.render_mode, self.energy_weight = render_mode, float(energy_weight)
        self.loop = ClosedLoop(robot, gait, _ActionController)
        self.ctl: _ActionController = self.loop.ctl
        m = self.loop.m
        self.limits = m.actuator_ctrlrange[:, 1].copy()
        self.dt = self.frame_skip * float(m.opt.timestep)  # s per environment step
        self.body_weight = float(m.body_subtreemass[0] * -m.opt.gravity[2])  # N
        self.metadata = {**self.metadata, "render_fps": 1.0 / self.dt}
        self.action_space = spaces.Box(-1.0, 1.0, shape=(m.nu,), dtype=np.float64)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(N_OBS,), dtype=np.float64)
        self.episode = 0  # resets so far (``TrackerPolicy`` follows it)
        self._steps = 0
        self._started = False
        self._size = (int(height), int(width))
        self._renderer: mujoco.Renderer | None = None
        self._render_data: mujoco.MjData | None = None

    # ------------------------------------------------------------------ state
    @property
    def toe_force(self) -> Array:
        """(2,) N: the toe normal forces the controller receives at the next step."""
        return self.loop.d.sensordata[self.loop.grf_adr + 2].copy()

    def _obs(self) -> Array:
        d = self.loop.d
        return np.concatenate([d.qpos[1:], d.qvel, self.toe_force]).astype(np.float64)

    def _info(self, speed: float = 0.0, power: float = 0.0) -> dict[str, Any]:
        d, ctl = self.loop.d, self.ctl
        return {
            "t": float(d.time), "x": float(d.qpos[0]), "stride": int(ctl.stride),
            "phase": int(ctl.phase), "support": int(ctl.support),
            "forward_speed": speed, "power_abs": power, "fall_reason": self.loop.reason,
        }

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Array, dict[str, Any]]:
        """The project's start (``ClosedLoop.start``): mid-stance of the reference on the left
        toe, joint rates perturbed by a generator seeded with ``seed`` (the same start as
        ``simulate(..., seed=seed)``); without a seed, one drawn from ``np_random``."""
        super().reset(seed=seed)
        start_seed = seed if seed is not None else int(self.np_random.integers(2**31))
        self.loop.start(start_seed)
        self._steps, self._started = 0, True
        self.episode += 1
        return self._obs(), self._info()

    def step(self, action: Array) -> tuple[Array, float, bool, bool, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != self.action_space.shape or not np.isfinite(a).all():
            raise ValueError(f"action {action!r}: allowed: {self.action_space.shape[0]} finite "
                             "numbers (clipped to [-1, 1])")
        self.ctl.ctrl[:] = np.clip(a, -1.0, 1.0) * self.limits
        x0 = float(self.loop.d.qpos[0])
        energy = 0.0  # J
        h = float(self.loop.m.opt.timestep)
        for _ in range(self.frame_skip):
            if not self.loop.step():  # fallen: nothing stepped
                break
            last = self.loop.last
            energy += float(np.abs(last["actuator_force"] * last["actuator_velocity"]).sum()) * h
        self._steps += 1
        speed = (float(self.loop.d.qpos[0]) - x0) / self.dt
        power = energy / self.dt
        reward = speed - self.energy_weight * power / self.body_weight
        terminated = self.loop.fell
        truncated = self._steps >= self.max_steps and not terminated
        return self._obs(), float(reward), terminated, truncated, self._info(speed, power)

    def render(self) -> NDArray[np.uint8] | None:
        """(height, width, 3) uint8 RGB of the current state from the tracking side camera
        when ``render_mode == "rgb_array"``; None otherwise."""
        if self.render_mode != "rgb_array":
            return None
        m = self.loop.m
        if self._renderer is None:
            self._render_data = mujoco.MjData(m)
            self._renderer = mujoco.Renderer(m, *self._size)
        rd = self._render_data
        rd.qpos[:] = self.loop.d.qpos
        mujoco.mj_kinematics(m, rd)
        mujoco.mj_comPos(m, rd)  # subtree COM, which the trackcom camera follows
        mujoco.mj_camlight(m, rd)
        self._renderer.update_scene(rd, camera=CAMERA)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class TrackerPolicy:
    """The project's tracker as a policy for ``env``: ``policy(obs)`` runs
    ``RunningTracker.control`` on the environment's MuJoCo state (time, full qpos, qvel, the
    toe forces of the observation) and returns its torques as an action in [-1, 1].

    The tracker keeps its own state (phase, stride, corrections), restarted whenever the
    environment has been reset since the last call. It is meant to be called once per
    physics step (``frame_skip=1``, where ``env`` reproduces ``simulate``'s run); with a
    larger ``frame_skip`` it holds each torque for the whole environment step."""

    def __init__(self, env: gym.Env[Array, Array]) -> None:
        self.env: BipedRunEnv = env.unwrapped  # type: ignore[assignment]
        loop = self.env.loop
        gains = event_gains(self.env.robot, loop.traj, ClosedLoop)  # simulate's own gains
        self.tracker = RunningTracker(loop.model, loop.table, self.env.limits, gains)
        self._episode = -1

    def __call__(self, obs: Array | None = None) -> Array:
        env = self.env
        d = env.loop.d
        if env.episode != self._episode:
            self.tracker.reset(support=0, t=float(d.time))
            self._episode = env.episode
        ctrl = self.tracker.control(float(d.time), d.qpos.copy(), d.qvel.copy(), env.toe_force)
        return np.clip(ctrl / env.limits, -1.0, 1.0)
