"""Closed-loop runs in MuJoCo: the tracker on the MJCF robot, stride after stride.

``simulate`` steps MuJoCo's forward dynamics with a controller in the loop and logs, per step,
a consistent sample: the state, the control, and the actuator forces, contact sensors and qacc
that this state and control produce (``mj_step1``, controller, ``mj_step2``; everything is
recorded before the integration moves the state on). ``run_cli`` is ``biped-mj run``.

A run ends early, as a result and not a crash, on a fall: any floor contact by a geom other
than a toe, or the hip below ``FALL_HIP_HEIGHT``. A MuJoCo instability (NaN, a warning) raises
``SimulationError`` with the time and the state; it is never written out as data.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray
from tqdm import tqdm

from biped_mj.bridge import Bridge
from biped_mj.gait import load_trajectory
from biped_mj.metrics import CONTACT_FORCE_MIN
from biped_mj.mjcf import mjcf_path
from biped_mj.model import Biped
from biped_mj.params import PARAMS, check_robot
from biped_mj.reference import StrideTable

Array = NDArray[np.float64]

FLIGHT_PHASE = 1  # the ``phase`` column of the logs: 0 stance, 1 flight (DESIGN.md section 5)
FALL_HIP_HEIGHT = 0.5  # m: a hip this low is a fall (standing hip height is ~1.11 m)


class SimulationError(RuntimeError):
    """MuJoCo became unstable (NaN or a warning)."""


@dataclass(frozen=True)
class Push:
    """An impulse on the torso at the apex of stride ``stride``'s flight."""

    stride: int
    impulse_x: float = 0.0  # N s
    impulse_z: float = 0.0  # N s
    duration: float = 0.01  # s, spread over this long (force = impulse / duration)


def parse_push(text: str | None) -> Push | None:
    """Parse ``stride=K,impulse_x=P[,impulse_z=P]``; one-line ValueError when malformed."""
    if text is None:
        return None
    allowed = "stride=K,impulse_x=P[,impulse_z=P] with K a non-negative integer, P in N s"
    fields: dict[str, str] = {}
    for part in text.split(","):
        key, sep, value = part.partition("=")
        if not sep or key.strip() not in ("stride", "impulse_x", "impulse_z"):
            raise ValueError(f"malformed --push {text!r}: expected {allowed}")
        fields[key.strip()] = value.strip()
    if "stride" not in fields or "impulse_x" not in fields:
        raise ValueError(f"malformed --push {text!r}: expected {allowed}")
    try:
        stride = int(fields["stride"])
        ix = float(fields["impulse_x"])
        iz = float(fields.get("impulse_z", "0"))
    except ValueError:
        raise ValueError(f"malformed --push {text!r}: expected {allowed}") from None
    if stride < 0 or not np.isfinite([ix, iz]).all():
        raise ValueError(f"malformed --push {text!r}: expected {allowed}")
    return Push(stride, ix, iz)


def load_model(robot: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The committed MJCF of ``robot`` compiled, with fresh data."""
    m = mujoco.MjModel.from_xml_path(str(mjcf_path(check_robot(robot))))
    return m, mujoco.MjData(m)


def stride_table(robot: str, gait: str, model: Biped | None = None) -> StrideTable:
    """The first stride of ``gait`` as a tracker table."""
    traj = load_trajectory(gait, robot)
    model = model or Biped(robot)

    def sample(t: Array) -> tuple[Array, Array, Array]:
        s = traj.sample(t)
        return s.q, s.qd, s.qdd

    run = traj.spec
    return StrideTable.from_samples(model, sample, run.stance_s, run.stance_s + run.flight_s)


@dataclass
class Rollout:
    """Per-step log of a closed-loop run (DESIGN.md section 5) and its headline numbers."""

    robot: str
    arrays: dict[str, Array]
    summary: dict[str, Any] = field(default_factory=dict)


def _toe_geoms(m: mujoco.MjModel) -> tuple[int, int, int]:
    return (
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor"),
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "toe_l"),
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "toe_r"),
    )


START_FRACTION = 0.5  # a run starts this far into the reference stance (the toe loaded)


def initial_state(
    bridge: Bridge, table: StrideTable, toe_radius: float, rng: np.random.Generator | None
) -> tuple[Array, Array]:
    """qpos, qvel at mid-stance of the reference on the left toe (sphere resting on the
    floor), with a small seeded perturbation of the joint rates (rad/s) when ``rng`` is given.

    Mid-stance, not touchdown: at the designed touchdown the ground force is zero, so any
    perturbation of the start could lift the toe before the first stance has begun.
    """
    k = int(round(START_FRACTION * table.stance / table.dtau))
    q, qd = table.q[k].copy(), table.qd[k].copy()
    q[:2] = 0.0  # the toe at the origin
    qpos, qvel, _ = bridge.to_mujoco(q, qd, None, 0)
    qpos, qvel = qpos[0], qvel[0]
    qpos[1] += toe_radius
    if rng is not None:
        qvel[3:] += rng.normal(0.0, 0.02, size=qvel[3:].shape)
    return qpos, qvel


class ClosedLoop:
    """MuJoCo robot + controller, one physics step at a time (the per-step path of a run).

    ``step()`` runs ``mj_step1`` (kinematics, collision), reads the toe contacts, asks the
    controller for the actuator commands, then ``mj_step2`` (forces, integration). After it,
    ``sample`` holds the state *before* the integration together with the control, actuator
    forces and velocities, contact sensors and qacc that belong to it.
    """

    def __init__(self, robot: str, gait: str, controller_factory: Callable[..., Any] | None = None):
        from controllers.tracker import RunningTracker  # the CLI wires the controller in

        check_robot(robot)
        self.robot, self.gait = robot, gait
        self.m, self.d = load_model(robot)
        self.model = Biped(robot)
        self.bridge = Bridge(self.model)
        self.table = stride_table(robot, gait, self.model)
        limits = self.m.actuator_ctrlrange[:, 1].copy()
        self.ctl = (controller_factory or RunningTracker)(self.model, self.table, limits)
        m = self.m
        self.floor, self.toe_l, self.toe_r = _toe_geoms(m)
        self.torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso")
        self.grf_adr = [
            int(m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, f"grf_{s}")])
            for s in "lr"
        ]
        self.fn_adr = np.array(self.grf_adr) + 2  # normal (z) force of each toe sensor
        self.force = np.zeros(2)  # N, extra force on the torso (x, z) during this step
        self.fell, self.reason = False, ""

    def set_state(self, qpos: Array, qvel: Array, support: int = 0, t: float = 0.0) -> None:
        """Put the robot at ``qpos``, ``qvel`` in stance on leg ``support`` at time ``t``."""
        d = self.d
        mujoco.mj_resetData(self.m, d)
        d.time = t
        d.qpos[:], d.qvel[:] = qpos, qvel
        mujoco.mj_forward(self.m, d)
        self.ctl.reset(support=support, t=t)
        self.fell, self.reason = False, ""

    def start(self, seed: int | None = 0) -> None:
        """Mid-stance of the reference on the left toe (``initial_state``), perturbed by
        ``seed`` (None: exact). The log's stride 0 is therefore a partial stride."""
        rng = None if seed is None else np.random.default_rng(seed)
        qpos, qvel = initial_state(self.bridge, self.table, PARAMS.contact.toe_radius, rng)
        self.set_state(qpos, qvel)

    def _touch(self) -> Array:
        d, touch = self.d, np.zeros(2, dtype=bool)
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if self.floor not in (g1, g2):
                continue
            other = g2 if g1 == self.floor else g1
            if other == self.toe_l:
                touch[0] = True
            elif other == self.toe_r:
                touch[1] = True
            else:
                self.fell = True
                self.reason = "floor contact by " + str(
                    mujoco.mj_id2name(self.m, mujoco.mjtObj.mjOBJ_GEOM, other)
                )
        return touch

    def step(self) -> bool:
        """One physics step; False (nothing stepped) once the robot has fallen."""
        m, d = self.m, self.d
        # contact sensors of the previous step (acceleration stage, so one step old)
        toe_force = d.sensordata[self.fn_adr]
        mujoco.mj_step1(m, d)
        touch = self._touch()
        toe_force[~touch] = 0.0
        if not self.fell and d.qpos[1] < FALL_HIP_HEIGHT:
            self.fell, self.reason = True, f"hip below {FALL_HIP_HEIGHT} m"
        if self.fell:
            return False
        self.t, self.qpos, self.qvel = d.time, d.qpos.copy(), d.qvel.copy()
        self.ctrl = self.ctl.control(d.time, d.qpos, d.qvel, toe_force)
        d.ctrl[:] = self.ctrl
        d.xfrc_applied[self.torso, 0] = self.force[0]
        d.xfrc_applied[self.torso, 2] = self.force[1]
        mujoco.mj_step2(m, d)
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()) or (
            d.warning.number.any()
        ):
            warn = [mujoco.mjtWarning(i).name for i, w in enumerate(d.warning) if w.number]
            raise SimulationError(
                f"MuJoCo became unstable at t = {self.t:.4f} s (warnings: "
                f"{', '.join(warn) or 'none'}); state before the step: qpos = "
                f"{np.array2string(self.qpos, precision=4)}, qvel = "
                f"{np.array2string(self.qvel, precision=4)}"
            )
        return True


def simulate(
    robot: str,
    gait: str = "consistent",
    strides: int = 20,
    push: Push | None = None,
    seed: int | None = 0,
    controller_factory: Callable[..., Any] | None = None,
    progress: bool = True,
    max_time: float | None = None,
) -> Rollout:
    """Run ``strides`` strides closed loop; returns the per-step log and the summary."""
    loop = ClosedLoop(robot, gait, controller_factory)
    loop.start(seed)
    m, d, ctl = loop.m, loop.d, loop.ctl
    horizon = max_time if max_time is not None else (strides + 1) * loop.table.stride * 1.5
    n_max = int(np.ceil(horizon / m.opt.timestep))
    log = {
        "t": np.zeros(n_max),
        "qpos": np.zeros((n_max, m.nq)),
        "qvel": np.zeros((n_max, m.nv)),
        "qacc": np.zeros((n_max, m.nv)),
        "ctrl": np.zeros((n_max, m.nu)),
        "ref_joint": np.zeros((n_max, m.nu)),
        "actuator_force": np.zeros((n_max, m.nu)),
        "actuator_velocity": np.zeros((n_max, m.nu)),
        "grf": np.zeros((n_max, 2, 3)),
        "contact": np.zeros((n_max, 2), dtype=bool),
        "phase": np.zeros(n_max, dtype=np.int8),
        "stride": np.zeros(n_max, dtype=np.int32),
        "support": np.zeros(n_max, dtype=np.int8),
    }
    push_window: tuple[float, float] | None = None
    apex_wait = push is not None
    bar = tqdm(total=strides, desc=f"run robot {robot}", disable=not progress, leave=False)
    n = 0
    adr = loop.grf_adr
    wall0 = time.perf_counter()
    while n < n_max and ctl.stride < strides:
        # a push: at the apex (COM vertical velocity turns negative) of the chosen flight
        rising = d.subtree_linvel[loop.torso][2] > 0.0
        if apex_wait and ctl.stride == push.stride and ctl.phase == FLIGHT_PHASE and not rising:
            push_window = (d.time, d.time + push.duration)
            apex_wait = False
        on = push_window is not None and push_window[0] <= d.time < push_window[1]
        loop.force[:] = 0.0
        if on:
            loop.force[:] = (push.impulse_x / push.duration, push.impulse_z / push.duration)
        if not loop.step():
            break
        log["t"][n] = loop.t
        log["qpos"][n] = loop.qpos
        log["qvel"][n] = loop.qvel
        log["ctrl"][n] = loop.ctrl
        log["ref_joint"][n] = ctl.reference_mj
        log["phase"][n] = ctl.phase
        log["stride"][n] = ctl.stride
        log["support"][n] = ctl.support
        log["qacc"][n] = d.qacc
        log["actuator_force"][n] = d.actuator_force
        log["actuator_velocity"][n] = d.actuator_velocity
        log["grf"][n, 0] = d.sensordata[adr[0] : adr[0] + 3]
        log["grf"][n, 1] = d.sensordata[adr[1] : adr[1] + 3]
        log["contact"][n] = log["grf"][n, :, 2] > CONTACT_FORCE_MIN
        n += 1
        if ctl.stride > bar.n:
            bar.update(ctl.stride - bar.n)
    wall = time.perf_counter() - wall0
    bar.close()
    arrays = {k: v[:n] for k, v in log.items()}
    q, qd, qdd = loop.bridge.from_mujoco(
        arrays["qpos"], arrays["qvel"], arrays["qacc"], arrays["support"]
    )
    arrays.update(q_paper=q, qd_paper=qd, qdd_paper=qdd)
    summary = {
        "robot": robot,
        "gait": gait,
        "strides_requested": strides,
        "strides_completed": int(ctl.stride),
        "fell": bool(loop.fell),
        "fall_reason": loop.reason if loop.fell else "",
        "sim_steps": int(n),
        "sim_wall_time_s": wall,
        "events": ctl.events,
    }
    return Rollout(robot, arrays, summary)


def run_cli(
    robot: str, gait: str, strides: int, out: str, push: str | None, seed: int,
    video: str | None,
) -> None:
    """``biped-mj run``: validate everything first, then simulate, then write atomically."""
    from biped_mj.io import atomic_dir, check_writable_dir, write_json, write_npz
    from biped_mj.metrics import rollout_summary

    check_robot(robot)
    p = parse_push(push)
    check_writable_dir(out)
    if video is not None:
        from biped_mj.render import check_video_path

        check_video_path(video)
    load_trajectory(gait, robot)  # validates the gait before any work
    ro = simulate(robot, gait, strides, p, seed)
    ro.summary.update(rollout_summary(ro))
    with atomic_dir(out) as tmp:
        write_npz(tmp / "rollout.npz", **ro.arrays, robot=np.array(robot))
        write_json(tmp / "summary.json", ro.summary)
    if video is not None:
        from biped_mj.render import render_rollout

        render_rollout(ro, video)
    s = ro.summary
    print(
        f"robot {robot}: {s['strides_completed']} strides, fell={s['fell']}"
        f"{' (' + s['fall_reason'] + ')' if s['fell'] else ''}, "
        f"speed {s.get('speed_mps', float('nan')):.3f} m/s -> {out}"
    )
