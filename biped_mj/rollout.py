"""Closed-loop runs in MuJoCo: the tracker on the MJCF robot, stride after stride.

``simulate`` steps MuJoCo's forward dynamics with a controller in the loop and logs, per step,
a consistent sample: the state, the control, and the actuator forces, contact sensors and qacc
that this state and control produce (``mj_step1``, controller, ``mj_step2``; everything is
recorded before the integration moves the state on). ``run_cli`` is ``biped-mj run``.

Two stepping loops do the same thing: ``ClosedLoop.step`` in Python, for any controller with
the ``control(t, qpos, qvel, toe_force)`` interface, and a compiled loop (``numba``) for the
project's tracker, whose control law is itself a kernel (``controllers.tracker.control_k``). The
compiled loop calls ``mj_step1`` and ``mj_step2`` of the MuJoCo library that the ``mujoco``
package ships (their addresses looked up with ``ctypes``, the calls made from compiled code by
a small llvmlite intrinsic on the ``MjModel`` and ``MjData`` addresses), and reads and writes
the MjData's arrays through numpy views of their buffers, so a physics step has no Python in
it; ``simulate`` runs it in chunks of ``CHUNK_STEPS`` steps to drive the progress bar. Both
loops give the same logs (``tests/test_compiled_loop.py``). The compiled loop is used where the
library's ``mj_version`` is the bindings' own and the controller is the tracker itself (not a
subclass that changes ``control``); ``simulate(..., compiled=False)`` forces the Python loop.
One difference remains: a MuJoCo *error* (``mju_error``, e.g. an exhausted arena; not the
warnings that mark an instability) inside the compiled loop ends the process, where the
bindings would raise it as a Python exception.

A run ends early, as a result and not a crash, on a fall: any floor contact by a geom other
than a toe, or the hip below ``FALL_HIP_HEIGHT``. A MuJoCo instability (NaN, a warning) raises
``SimulationError`` with the time and the state; it is never written out as data.
"""

from __future__ import annotations

import ctypes
import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import mujoco
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from numpy.typing import NDArray
from tqdm import tqdm

from biped_mj.bridge import Bridge
from biped_mj.gait import load_trajectory
from biped_mj.jit import kernel
from biped_mj.metrics import CONTACT_FORCE_MIN
from biped_mj.mjcf import mjcf_path
from biped_mj.model import Biped
from biped_mj.params import PARAMS, check_robot
from biped_mj.reference import StrideTable
from controllers.tracker import FLIGHT, control_k, event_room, stride_phase_support

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

FLIGHT_PHASE = FLIGHT  # the ``phase`` column of the logs: 0 stance, 1 flight (DESIGN.md section 5)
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


class FloorGeoms(NamedTuple):
    """The geoms that can touch the floor plane (toes first), as spheres and capsules."""

    floor: int  # geom id of the floor plane
    ids: IntArray  # (k,): geom ids, ids[0] toe_l, ids[1] toe_r
    radius: Array  # (k,): m
    half_length: Array  # (k,): m, capsule half-length (0 for a sphere)
    margin: Array  # (k,): m, contact margin of the pair


def floor_geoms(m: mujoco.MjModel) -> FloorGeoms:
    """Every geom whose contype/conaffinity lets it collide with the floor (all spheres or
    capsules in these models; anything else is refused)."""
    name = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n)  # noqa: E731
    floor, toes = name("floor"), [name("toe_l"), name("toe_r")]
    others = [
        g for g in range(m.ngeom)
        if g != floor and g not in toes and (
            (m.geom_contype[g] & m.geom_conaffinity[floor])
            or (m.geom_contype[floor] & m.geom_conaffinity[g])
        )
    ]
    ids = np.array(toes + others, dtype=np.int64)
    kinds = {int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_CAPSULE)}
    bad = [g for g in ids if int(m.geom_type[g]) not in kinds]
    if bad:
        raise ValueError(f"floor contact rule covers spheres and capsules, not geom {bad[0]}")
    is_capsule = m.geom_type[ids] == mujoco.mjtGeom.mjGEOM_CAPSULE
    return FloorGeoms(
        floor=int(floor), ids=ids, radius=m.geom_size[ids, 0].copy(),
        half_length=np.where(is_capsule, m.geom_size[ids, 1], 0.0),
        margin=np.maximum(m.geom_margin[ids], m.geom_margin[floor]),
    )


@kernel
def floor_touch(
    fg: FloorGeoms, geom_xpos: Array, geom_xmat: Array, touch: NDArray[np.bool_]
) -> int:
    """After ``mj_step1``: whether each toe touches the floor (into ``touch`` (2,)), and the
    first other geom that does (-1 if none).

    MuJoCo's own plane-sphere and plane-capsule tests: a sphere touches when its centre is at
    most radius + margin from the plane; a capsule when either end sphere does
    (``tests/test_compiled_loop.py`` checks this against MuJoCo's contact list).
    """
    f = fg.floor
    nx, ny, nz = geom_xmat[f, 2], geom_xmat[f, 5], geom_xmat[f, 8]  # plane normal: z axis
    px, py, pz = geom_xpos[f, 0], geom_xpos[f, 1], geom_xpos[f, 2]
    hit = -1
    for k in range(fg.ids.size):
        g = fg.ids[k]
        cx, cy, cz = geom_xpos[g, 0] - px, geom_xpos[g, 1] - py, geom_xpos[g, 2] - pz
        centre = nx * cx + ny * cy + nz * cz
        h = fg.half_length[k]
        if h > 0.0:  # capsule axis: the geom's z axis
            along = h * abs(nx * geom_xmat[g, 2] + ny * geom_xmat[g, 5] + nz * geom_xmat[g, 8])
            centre -= along
        on = centre - fg.radius[k] <= fg.margin[k]
        if k < 2:
            touch[k] = on
        elif on and hit < 0:
            hit = g
    return hit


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
        self.floor_geoms = floor_geoms(m)
        self._touch = np.zeros(2, dtype=bool)  # toe contacts of the last check (scratch)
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

    def _check_floor(self) -> None:
        """After ``mj_step1``: set ``fell`` on a floor contact by anything but a toe."""
        hit = floor_touch(self.floor_geoms, self.d.geom_xpos, self.d.geom_xmat, self._touch)
        if hit >= 0:
            self.fell = True
            self.reason = _contact_reason(self.m, hit)

    def step(self) -> bool:
        """One physics step; False (nothing stepped) once the robot has fallen."""
        m, d = self.m, self.d
        # contact sensors of the previous step (acceleration stage, so one step old)
        toe_force = d.sensordata[self.fn_adr]
        mujoco.mj_step1(m, d)
        self._check_floor()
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
            raise _instability(d, self.t, self.qpos, self.qvel)
        return True


def _contact_reason(m: mujoco.MjModel, geom: int) -> str:
    return "floor contact by " + str(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, geom))


def _instability(d: mujoco.MjData, t: float, qpos: Array, qvel: Array) -> SimulationError:
    warn = [mujoco.mjtWarning(i).name for i, w in enumerate(d.warning) if w.number]
    return SimulationError(
        f"MuJoCo became unstable at t = {t:.4f} s (warnings: {', '.join(warn) or 'none'}); "
        f"state before the step: qpos = {np.array2string(qpos, precision=4)}, qvel = "
        f"{np.array2string(qvel, precision=4)}"
    )


# ------------------------------------------------------------------------ compiled loop
CHUNK_STEPS = 250  # physics steps per call of the compiled loop (progress bar updates)


class _Views(NamedTuple):
    """numpy views of one MjData's buffers (valid while that MjData lives)."""

    qpos: Array
    qvel: Array
    qacc: Array
    ctrl: Array
    actuator_force: Array
    actuator_velocity: Array
    sensordata: Array
    xfrc_applied: Array
    geom_xpos: Array
    geom_xmat: Array
    subtree_linvel: Array
    warning_number: NDArray[np.int32]


class _Log(NamedTuple):
    """The per-step log arrays (``simulate``)."""

    t: Array
    qpos: Array
    qvel: Array
    qacc: Array
    ctrl: Array
    ref_joint: Array
    actuator_force: Array
    actuator_velocity: Array
    grf: Array
    contact: NDArray[np.bool_]
    phase: NDArray[np.int8]
    stride: NDArray[np.int32]
    support: NDArray[np.int8]


class _Setup(NamedTuple):
    """Constants of one compiled run."""

    step1: int  # address of mj_step1
    step2: int  # address of mj_step2
    model_address: int
    data_address: int
    floor: FloorGeoms
    grf_adr: IntArray  # (2,): first sensordata index of each toe's force sensor
    torso: int
    timestep: float  # s
    push_stride: int  # -1: no push
    push_force: Array  # (2,): N, x and z, while the push lasts
    push_duration: float  # s


# _Loop.vi slots: steps logged, waiting for the push apex, fall (0 none, 1 geom, 2 hip),
# the geom of a fall, MuJoCo unstable
_N, _APEX_WAIT, _FELL, _FALL_GEOM, _UNSTABLE = range(5)
# _Loop.vf slots: time, push window start and end
_TIME, _PUSH_T0, _PUSH_T1 = range(3)


@intrinsic
def _call_c(typingctx, fn, model, data):  # noqa: ANN001, ANN202, ARG001
    """Call the C function at address ``fn`` as ``void fn(const mjModel*, mjData*)`` with the
    two addresses (integers) from compiled code; cacheable, unlike a ctypes global."""
    sig = types.void(fn, model, data)

    def codegen(context, builder, signature, args):  # noqa: ANN001, ANN202, ARG001
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], ptr), builder.inttoptr(args[2], ptr)])
        return context.get_dummy_value()

    return sig, codegen


@functools.cache
def _mujoco_step_functions() -> tuple[int, int] | None:
    """Addresses of ``mj_step1`` and ``mj_step2`` in the MuJoCo library that the ``mujoco``
    package ships, or None where there is none whose ``mj_version`` is the bindings' own."""
    lib_dir = Path(mujoco.__file__).parent
    for path in sorted(lib_dir.glob("libmujoco.so*")) + sorted(lib_dir.glob("libmujoco*.dylib")):
        try:
            lib = ctypes.CDLL(str(path))
        except OSError:
            continue
        lib.mj_version.restype = ctypes.c_int
        if lib.mj_version() != mujoco.mj_version():
            continue
        step1, step2 = (ctypes.cast(getattr(lib, n), ctypes.c_void_p).value
                        for n in ("mj_step1", "mj_step2"))
        return int(step1), int(step2)
    return None


def has_compiled_loop(ctl: Any) -> bool:
    """Whether ``simulate`` steps ``ctl`` with the compiled loop: the tracker itself (its
    ``control`` not overridden) and a MuJoCo library to call."""
    from controllers.tracker import RunningTracker

    return (isinstance(ctl, RunningTracker) and type(ctl).control is RunningTracker.control
            and _mujoco_step_functions() is not None)


@kernel
def _run_loop(su, v, log, c, st, vi, vf, n_stop, stride_stop, room):  # noqa: ANN001, ANN202
    """Step until ``n_stop`` steps are logged, the stride counter reaches ``stride_stop``,
    the event log has fewer than ``room`` free slots, a fall, or an instability."""
    toe_force = np.zeros(2)
    touch = np.zeros(2, dtype=np.bool_)
    ctrl = np.zeros(8)
    n, t = vi[_N], vf[_TIME]
    fn0, fn1 = su.grf_adr[0] + 2, su.grf_adr[1] + 2
    while n < n_stop:
        stride, phase, _ = stride_phase_support(st)
        if stride >= stride_stop or event_room(st) < room:
            break
        # a push: at the apex (COM vertical velocity turns negative) of the chosen flight
        rising = v.subtree_linvel[su.torso, 2] > 0.0
        if vi[_APEX_WAIT] == 1 and stride == su.push_stride and phase == FLIGHT and not rising:
            vf[_PUSH_T0], vf[_PUSH_T1] = t, t + su.push_duration
            vi[_APEX_WAIT] = 0
        on = vf[_PUSH_T0] <= t < vf[_PUSH_T1]
        # contact sensors of the previous step (acceleration stage, so one step old)
        toe_force[0], toe_force[1] = v.sensordata[fn0], v.sensordata[fn1]
        _call_c(su.step1, su.model_address, su.data_address)
        hit = floor_touch(su.floor, v.geom_xpos, v.geom_xmat, touch)
        if hit >= 0:
            vi[_FELL], vi[_FALL_GEOM] = 1, hit
            break
        if v.qpos[1] < FALL_HIP_HEIGHT:
            vi[_FELL] = 2
            break
        log.t[n] = t
        log.qpos[n] = v.qpos
        log.qvel[n] = v.qvel
        control_k(c, st, t, v.qpos, v.qvel, toe_force, ctrl)
        v.ctrl[:] = ctrl
        v.xfrc_applied[su.torso, 0] = su.push_force[0] if on else 0.0
        v.xfrc_applied[su.torso, 2] = su.push_force[1] if on else 0.0
        _call_c(su.step2, su.model_address, su.data_address)
        t += su.timestep  # MuJoCo's own time update
        finite = True
        for k in range(v.qpos.size):
            finite = finite and math.isfinite(v.qpos[k])
        for k in range(v.qvel.size):
            finite = finite and math.isfinite(v.qvel[k])
        if not finite or v.warning_number.max() > 0:
            vi[_UNSTABLE] = 1
            break
        stride, phase, support = stride_phase_support(st)
        log.ctrl[n] = ctrl
        log.ref_joint[n] = st.reference_mj
        log.phase[n] = phase
        log.stride[n] = stride
        log.support[n] = support
        log.qacc[n] = v.qacc
        log.actuator_force[n] = v.actuator_force
        log.actuator_velocity[n] = v.actuator_velocity
        for k in range(2):
            a = su.grf_adr[k]
            for j in range(3):
                log.grf[n, k, j] = v.sensordata[a + j]
            log.contact[n, k] = log.grf[n, k, 2] > CONTACT_FORCE_MIN
        n += 1
    vi[_N], vf[_TIME] = n, t



def _views(d: mujoco.MjData) -> _Views:
    return _Views(
        d.qpos, d.qvel, d.qacc, d.ctrl, d.actuator_force, d.actuator_velocity, d.sensordata,
        d.xfrc_applied, d.geom_xpos, d.geom_xmat, d.subtree_linvel, d.warning.number,
    )


def _simulate_compiled(
    loop: ClosedLoop, log: _Log, n_max: int, strides: int, push: Push | None, bar: tqdm
) -> tuple[int, float]:
    """``simulate``'s stepping with the compiled loop; returns the steps logged and the wall
    time of the stepping (s; the loop's compilation, before it, not counted)."""
    m, d, ctl = loop.m, loop.d, loop.ctl
    functions = _mujoco_step_functions()
    if functions is None:
        raise RuntimeError("no MuJoCo library matching the bindings for the compiled loop")
    step1, step2 = functions
    su = _Setup(
        step1=step1, step2=step2, model_address=int(m._address), data_address=int(d._address),
        floor=loop.floor_geoms,
        grf_adr=np.array(loop.grf_adr, dtype=np.int64), torso=int(loop.torso),
        timestep=float(m.opt.timestep), push_stride=-1 if push is None else push.stride,
        push_force=np.zeros(2) if push is None else np.array(
            [push.impulse_x / push.duration, push.impulse_z / push.duration]),
        push_duration=0.0 if push is None else push.duration,
    )
    vi = np.zeros(5, dtype=np.int64)
    vi[_APEX_WAIT] = push is not None
    vf = np.array([d.time, np.inf, -np.inf])
    run, views = _run_loop, _views(d)
    d.xfrc_applied[:] = 0.0
    room = 8
    ctl.ensure_event_room(2 * room)
    run(su, views, log, ctl.consts, ctl.state, vi, vf, 0, strides, room)  # compiles; no step
    wall0 = time.perf_counter()
    while vi[_N] < n_max and ctl.stride < strides and not vi[_FELL]:
        ctl.ensure_event_room(2 * room)
        run(su, views, log, ctl.consts, ctl.state, vi, vf, min(int(vi[_N]) + CHUNK_STEPS, n_max),
            strides, room)
        if vi[_UNSTABLE]:
            n = int(vi[_N])
            raise _instability(d, float(log.t[n]), log.qpos[n], log.qvel[n])
        if ctl.stride > bar.n:
            bar.update(ctl.stride - bar.n)
    wall = time.perf_counter() - wall0
    if vi[_FELL]:
        loop.fell = True
        loop.reason = (_contact_reason(m, int(vi[_FALL_GEOM])) if vi[_FELL] == 1
                       else f"hip below {FALL_HIP_HEIGHT} m")
    return int(vi[_N]), wall


def _simulate_python(
    loop: ClosedLoop, log: dict[str, Any], n_max: int, strides: int, push: Push | None,
    bar: tqdm,
) -> tuple[int, float]:
    """``simulate``'s stepping with ``ClosedLoop.step``, for any controller object; returns
    the steps logged and the wall time of the stepping (s)."""
    d, ctl = loop.d, loop.ctl
    wall0 = time.perf_counter()
    push_window: tuple[float, float] | None = None
    apex_wait = push is not None
    n = 0
    adr = loop.grf_adr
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
    return n, time.perf_counter() - wall0


def simulate(
    robot: str,
    gait: str = "consistent",
    strides: int = 20,
    push: Push | None = None,
    seed: int | None = 0,
    controller_factory: Callable[..., Any] | None = None,
    progress: bool = True,
    max_time: float | None = None,
    compiled: bool = True,
) -> Rollout:
    """Run ``strides`` strides closed loop; returns the per-step log and the summary.

    ``compiled``: step with the compiled loop when the controller has a kernel (the tracker);
    False forces ``ClosedLoop.step`` (same results, slower)."""
    loop = ClosedLoop(robot, gait, controller_factory)
    loop.start(seed)
    m, ctl = loop.m, loop.ctl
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
    bar = tqdm(total=strides, desc=f"run robot {robot}", disable=not progress, leave=False)
    if compiled and has_compiled_loop(ctl):
        n, wall = _simulate_compiled(loop, _Log(**log), n_max, strides, push, bar)
    else:
        n, wall = _simulate_python(loop, log, n_max, strides, push, bar)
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
