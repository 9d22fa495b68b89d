"""Stride-to-stride (event) gains of the tracker from the gait's own linearised return map.

Event-based control of running in the manner of hybrid-zero-dynamics running (Chevallereau,
Westervelt and Grizzle, "Asymptotically stable running for a five-link, four-actuator, planar
bipedal robot", IJRR 24 (2005); Westervelt, Grizzle, Chevallereau, Choi and Morris, "Feedback
Control of Dynamic Bipedal Robot Locomotion", CRC Press 2007, ch. 9-10: the within-stride
outputs are driven to their references and a few parameters are updated once per stride from
the Poincare section) with Raibert's inputs (foot placement, leg thrust: "Legged robots that
balance", MIT Press 1986):

- Section: the flight apex (the COM's vertical velocity turning down). Event state x = [forward
  COM speed (m/s), COM height above the last support toe (m)]; the vertical velocity there is
  zero by definition.
- Inputs u = [swing-leg touchdown angle offset (rad, + forward), push-off extension of the next
  stance leg (m of toe-to-hip length at lift-off)] (``controllers.kernels``).
- The closed loop's apex-to-apex map P(x, u) is finite-differenced (central differences, one
  stride each, from a snapshot of the whole closed loop at an apex) at the operating point:
  A = dP/dx, B = dP/du. With the speed integral z_{k+1} = z_k + (v_{k+1} - v*) the augmented
  map is [[A, 0], [C A, 1]], [[B], [C B]] (C picks the speed), and K solves the discrete LQR
  (``scipy.linalg.solve_discrete_are``) with Bryson's weights: Q = diag(1 / x_max^2), R =
  diag(1 / u_max^2) from the stated acceptable excursions (``SPEED_TOL`` etc.).
- The inputs are clipped: the placement at its physical bounds (``placement_bounds``: the
  landing leg turned forward to the friction cone's edge, back to the vertical), the push-off
  at ``U_BOUND_FACTOR`` acceptable excursions.
- Operating point: first linearised at the first apex of a run from the reference's
  mid-stance; then the closed loop with that K is run to a steady cycle, whose apex state and
  inputs become ``x_ref`` (height) and ``u_ff``, and the map is linearised again there. The
  swing toe's reach in that cycle (the predicted COM height excess at the nominal touchdown,
  ``controllers.kernels._flight_update``), less one acceptable height excursion
  (``HEIGHT_TOL_M``), becomes its lower bound ``reach_min``: the reach follows the height
  errors the stride controller counts as small, and a body lower than that lands early
  rather than on a leg drawn up further.

The result depends only on the gait (and the code): it is cached as JSON in the user cache
directory (``$BIPED_MJ_CACHE``, else ``$XDG_CACHE_HOME/biped_mj``, else ``~/.cache/biped_mj``)
keyed on the gait's SHA-256 and the code (``cache_path``).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from biped_mj import io
from biped_mj.gait.spec import gait_sha256
from biped_mj.gait.trajectory import GaitTrajectory
from controllers.gains import FRICTION_MU, TrackerGains, derive_gains
from controllers.kernels import _REACH, N_U, N_X
from controllers.tracker import RunningTracker

Array = NDArray[np.float64]
LoopClass = Callable[..., Any]  # ``rollout.ClosedLoop`` (robot, gait, controller_factory)

SPEED_TOL = 0.1  # acceptable forward speed excursion, fraction of the gait's speed
HEIGHT_TOL_M = 0.01  # m, acceptable apex height excursion
INTEGRAL_STRIDES = 4.0  # the speed integral's excursion: SPEED_TOL over this many strides
# acceptable inputs (Bryson), derived per gait (``input_scales``): the placement that moves
# Raibert's neutral point (v T_s / 2 ahead of the hip) as a ``NEUTRAL_SPEED_CHANGE`` change of
# speed would, as an angle of the landing leg; the push-off as ``PUSH_FRACTION`` of the stance
# leg's own length excursion
NEUTRAL_SPEED_CHANGE = 0.1  # fraction of the gait's speed
PUSH_FRACTION = 0.2  # of the stance leg's (toe to hip) length excursion over the stance
# the inputs' bounds: the placement's are physical (``placement_bounds``: forward to the
# friction cone, back to the vertical leg); the push-off's at this many acceptable
# excursions. (The placement's at 2 excursions, 0.055 rad on Robot I, were met after stance
# pushes: +20 N s, the speed ran away with the placement at its bound, 0 of 15 runs; -20 N s,
# the placement at its backward bound and the next stance stalled, 0 of 15. At the physical
# bounds 15 and 15 of 15; Robot II, whose 2-excursion bounds held all 30, then fails -20 N s
# 20 ms after touchdown on 5 of 5: the larger backward placement the LQR asks, 0.11 rad,
# saturates the next stance.)
U_BOUND_FACTOR = 2.0  # the push-off input's bounds, in acceptable excursions
FD_STEP_X = (0.02, 0.003)  # central-difference steps of the apex state: m/s, m
FD_STEP_U = (0.01, 0.002)  # of the inputs: rad, m
SETTLE_STRIDES = 20  # strides of the closed loop to reach its steady cycle (operating point)
AVERAGE_STRIDES = 6  # the last apexes averaged for the operating point
MAX_STEPS_PER_APEX = 3000  # physics steps without an apex that make the procedure give up
# the packages whose sources key the cache: the procedure's closed loop runs through the
# plant, the rules, the model, the gait's table and the tracker, so any of them may change it
_PACKAGES = ("biped_mj", "controllers")
CACHE_VERSION = 2


def cache_dir() -> Path:
    """The directory of cached event gains."""
    env = os.environ.get("BIPED_MJ_CACHE")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "biped_mj"


@functools.lru_cache(maxsize=1)
def _code_digest() -> str:
    """16 hex digits of every Python source of ``_PACKAGES`` (paths and bytes) and the MuJoCo
    and numpy versions (conservative: an edit anywhere recomputes the gains, 2-4 s a gait)."""
    root = Path(__file__).resolve().parents[2]
    h = hashlib.sha256()
    for pkg in _PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            h.update(path.relative_to(root).as_posix().encode())
            h.update(path.read_bytes())
    h.update(f"mujoco {mujoco.__version__} numpy {np.__version__}".encode())
    return h.hexdigest()[:16]


def cache_path(robot: str, traj: GaitTrajectory, loop_class: LoopClass) -> Path:
    """The cache file of ``traj``'s event gains on ``robot`` run by ``loop_class``: keyed on
    the gait's SHA-256, the code (``_code_digest``) and the loop class's name."""
    loop = hashlib.sha256(f"{loop_class.__module__}.{loop_class.__qualname__}".encode())
    key = (f"{robot}-{gait_sha256(traj.spec)[:32]}-{_code_digest()}-{loop.hexdigest()[:8]}"
           f"-v{CACHE_VERSION}")
    return cache_dir() / "event_gains" / f"{key}.json"


class _Probe:
    """A closed loop that can be snapshotted at an apex and stepped to the next one."""

    def __init__(self, robot: str, traj: GaitTrajectory, gains: TrackerGains,
                 loop_class: LoopClass) -> None:
        def factory(model: Any, table: Any, limits: Array) -> RunningTracker:
            return RunningTracker(model, table, limits, gains)

        self.loop = loop_class(robot, traj, factory)
        self.loop.start(None)
        self.spec = mujoco.mjtState.mjSTATE_INTEGRATION

    def to_apex(self) -> bool:
        """Step to the next apex; False on a fall or no apex in ``MAX_STEPS_PER_APEX``."""
        ctl = self.loop.ctl
        n0 = ctl.apexes
        for _ in range(MAX_STEPS_PER_APEX):
            if not self.loop.step():
                return False
            if ctl.apexes > n0:
                return True
        return False

    def snapshot(self) -> tuple[Any, ...]:
        lp = self.loop
        size = mujoco.mj_stateSize(lp.m, self.spec)
        phys = np.empty(size)
        mujoco.mj_getState(lp.m, lp.d, phys, self.spec)
        return (phys, [a.copy() for a in lp.ctl.state], lp.vi.copy(), lp.vf.copy(),
                [a.copy() for a in lp.sn])

    def restore(self, snap: tuple[Any, ...]) -> None:
        lp = self.loop
        phys, st, vi, vf, sn = snap
        mujoco.mj_setState(lp.m, lp.d, phys, self.spec)
        mujoco.mj_forward(lp.m, lp.d)
        for a, b in zip(lp.ctl.state, st, strict=True):
            a[...] = b
        lp.vi[:], lp.vf[:] = vi, vf
        for a, b in zip(lp.sn, sn, strict=True):
            a[...] = b

    def apex_map(self, snap: tuple[Any, ...], dx: Array, u: Array) -> Array | None:
        """The next apex state from the snapshot's apex shifted by ``dx`` (N_X,: m/s of
        forward speed, m of height, applied to the whole robot) with this stride's inputs
        held at ``u`` (N_U,; the event feedback off for the stride); None on a fall."""
        self.restore(snap)
        d = self.loop.d
        d.qvel[0] += dx[0]
        d.qpos[1] += dx[1]
        mujoco.mj_forward(self.loop.m, d)
        c = self.loop.ctl.consts
        k_event, u_ff = c.k_event.copy(), c.u_ff.copy()
        c.k_event[:] = 0.0
        c.u_ff[:] = u
        self.loop.ctl.state.u[:] = u
        try:
            if not self.to_apex():
                return None
            return self.loop.ctl.apex_state
        finally:
            c.k_event[:], c.u_ff[:] = k_event, u_ff


def linearise(probe: _Probe) -> tuple[Array, Array, Array, Array]:
    """A (N_X, N_X), B (N_X, N_U) of the apex map at the probe's current apex (snapshot) and
    inputs, and that apex's state and inputs."""
    snap = probe.snapshot()
    x0, u0 = probe.loop.ctl.apex_state, probe.loop.ctl.event_inputs
    a, b = np.zeros((N_X, N_X)), np.zeros((N_X, N_U))
    for j in range(N_X):
        e = np.zeros(N_X)
        e[j] = FD_STEP_X[j]
        hi, lo = probe.apex_map(snap, e, u0), probe.apex_map(snap, -e, u0)
        if hi is None or lo is None:
            raise RuntimeError(f"event gains: a fall while differencing apex state {j}")
        a[:, j] = (hi - lo) / (2 * FD_STEP_X[j])
    for j in range(N_U):
        e = np.zeros(N_U)
        e[j] = FD_STEP_U[j]
        hi, lo = probe.apex_map(snap, np.zeros(N_X), u0 + e), probe.apex_map(
            snap, np.zeros(N_X), u0 - e)
        if hi is None or lo is None:
            raise RuntimeError(f"event gains: a fall while differencing input {j}")
        b[:, j] = (hi - lo) / (2 * FD_STEP_U[j])
    probe.restore(snap)
    return a, b, x0, u0


def input_scales(table: Any, model: Any, speed: float) -> tuple[float, float]:
    """Acceptable event inputs (rad of landing-leg angle, m of push-off) of a gait: the
    module's ``NEUTRAL_SPEED_CHANGE`` and ``PUSH_FRACTION`` rules on the reference stride."""
    k_lo = int(round(table.stance / table.dtau))
    hip, _, _ = model.point("hip", table.q)
    toe_w, _, _ = model.point("toe_w", table.q[-2:-1])
    leg_td = float(np.hypot(*(toe_w[0] - hip[-2])))
    place = NEUTRAL_SPEED_CHANGE * speed * table.stance / (2.0 * leg_td)
    length = np.hypot(*(hip[: k_lo + 1] - table.q[: k_lo + 1, :2]).T)
    return place, PUSH_FRACTION * float(length.max() - length.min())


def placement_bounds(table: Any, model: Any, mu: float = FRICTION_MU) -> tuple[float, float]:
    """The placement's physical bounds (rad, the input's unit: the landing toe moved forward
    by this many landing-leg lengths L at the landing toe's height, ``controllers.kernels``
    ``place_dir``), (backward, forward): with the landing leg theta from the vertical at the
    reference touchdown (hip to toe) and the toe at (L sin theta + L u, -L cos theta) from the
    hip, the leg may turn forward until a ground force along it reaches the friction cone's
    edge, tan = mu: u = mu cos(theta) - sin(theta) (beyond, the landing leg's braking force
    slips); and back until it is vertical: u = -sin(theta) (beyond, the toe lands behind the
    hip and the stance has no braking part left to shorten)."""
    hip, _, _ = model.point("hip", table.q[-2:-1])
    toe_w, _, _ = model.point("toe_w", table.q[-2:-1])
    d = toe_w[0] - hip[0]
    theta = float(np.arctan2(d[0], -d[1]))
    return -math.sin(theta), mu * math.cos(theta) - math.sin(theta)


def lqr_gain(a: Array, b: Array, speed: float, u_scale: tuple[float, float]) -> Array:
    """K (N_U, N_X + 1) on [x - x*, z] from the apex map (A, B) with the speed integral, by the
    discrete algebraic Riccati equation with Bryson's weights."""
    n = a.shape[0]
    c = np.zeros((1, n))
    c[0, 0] = 1.0
    aa = np.block([[a, np.zeros((n, 1))], [c @ a, np.ones((1, 1))]])
    ba = np.vstack([b, c @ b])
    v_tol = SPEED_TOL * speed
    q = np.diag(1.0 / np.array([v_tol, HEIGHT_TOL_M, v_tol * INTEGRAL_STRIDES]) ** 2)
    r = np.diag(1.0 / np.array(u_scale) ** 2)
    p = scipy.linalg.solve_discrete_are(aa, ba, q, r)
    return np.linalg.solve(r + ba.T @ p @ ba, ba.T @ p @ aa)


def compute_event_gains(robot: str, traj: GaitTrajectory, loop_class: LoopClass
                        ) -> dict[str, Any]:
    """The event gains of ``traj`` on ``robot`` (the procedure of the module docstring, on
    closed loops of ``loop_class``: ``biped_mj.sim.rollout.ClosedLoop``) as a
    JSON-able record: ``k_event``, ``x_ref``, ``u_ff``, ``u_max``, the maps and the closed
    loop's eigenvalues at each pass."""
    from biped_mj.gait.table import StrideTable
    from biped_mj.robot.model import Biped

    model = Biped(robot)
    table = StrideTable.from_trajectory(traj, model)
    k_lo = int(round(table.stance / table.dtau))
    _, cv, _ = model.whole_body(table.q[k_lo], table.qd[k_lo])
    speed = float(cv[0, 0])
    base = derive_gains(table.stance, table.stride - table.stance,
                        model.total_mass * model.params.g, speed)
    u_scale = input_scales(table, model, speed)
    back, forward = placement_bounds(table, model)
    u_max = (forward, U_BOUND_FACTOR * u_scale[1])
    u_min = (back, -U_BOUND_FACTOR * u_scale[1])
    record: dict[str, Any] = {"passes": []}
    reach_min = -math.inf
    # pass 1: at the first apex, no event feedback
    gains = TrackerGains(**{**base.__dict__, "u_min": u_min, "u_max": u_max})
    probe = _Probe(robot, traj, gains, loop_class)
    if not probe.to_apex():
        raise RuntimeError("event gains: no first apex")
    a, b, x0, u0 = linearise(probe)
    k = lqr_gain(a, b, base.v_target, u_scale)
    record["passes"].append(_pass_record(a, b, k, x0, u0))
    x_ref, u_ff = np.array([base.v_target, x0[1]]), u0
    # pass 2: the closed loop with that gain to its steady cycle, linearised there
    for _ in range(2):
        gains = TrackerGains(**{**base.__dict__, "u_min": u_min, "u_max": u_max, "k_event": _tup(k),
                                "x_ref": tuple(x_ref), "u_ff": tuple(u_ff),
                                "reach_min": reach_min})
        probe = _Probe(robot, traj, gains, loop_class)
        xs, us, reach = [], [], []
        for _ in range(SETTLE_STRIDES):
            if not probe.to_apex():
                raise RuntimeError("event gains: the closed loop fell while settling")
            xs.append(probe.loop.ctl.apex_state)
            us.append(probe.loop.ctl.event_inputs)
            reach.append(float(probe.loop.ctl.state.sf[_REACH]))
        x_op = np.mean(xs[-AVERAGE_STRIDES:], axis=0)
        u_op = np.mean(us[-AVERAGE_STRIDES:], axis=0)
        reach_min = float(np.mean(reach[-AVERAGE_STRIDES:])) - HEIGHT_TOL_M
        # linearise at the steady apex with the inputs held at their steady values
        probe.loop.ctl.state.u[:] = u_op
        a, b, _, _ = linearise(probe)
        k = lqr_gain(a, b, base.v_target, u_scale)
        x_ref, u_ff = np.array([base.v_target, x_op[1]]), u_op
        record["passes"].append(_pass_record(a, b, k, x_op, u_op))
    record.update(u_scale=list(u_scale), k_event=_tup(k), x_ref=list(map(float, x_ref)),
                  u_ff=list(map(float, u_ff)), u_min=list(u_min), u_max=list(u_max),
                  reach_min=reach_min,
                  speed_ref_liftoff=speed)
    return record


def _liftoff_speed(robot: str, traj: GaitTrajectory) -> float:
    """m/s: the reference's forward COM speed at lift-off (the flight's speed)."""
    from biped_mj.gait.table import StrideTable
    from biped_mj.robot.model import Biped

    model = Biped(robot)
    table = StrideTable.from_trajectory(traj, model)
    k_lo = int(round(table.stance / table.dtau))
    _, cv, _ = model.whole_body(table.q[k_lo], table.qd[k_lo])
    return float(cv[0, 0])


def event_gains_note(robot: str, traj: GaitTrajectory, loop_class: LoopClass) -> str:
    """Why ``event_gains`` gave ``traj`` no event feedback ('' when it did or is not cached)."""
    try:
        return str(json.loads(cache_path(robot, traj, loop_class).read_text()).get("failed", ""))
    except (OSError, ValueError):
        return ""


def _tup(k: Array) -> tuple[tuple[float, ...], ...]:
    return tuple(tuple(float(x) for x in row) for row in k)


def _pass_record(a: Array, b: Array, k: Array, x: Array, u: Array) -> dict[str, Any]:
    n = a.shape[0]
    c = np.zeros((1, n))
    c[0, 0] = 1.0
    aa = np.block([[a, np.zeros((n, 1))], [c @ a, np.ones((1, 1))]])
    ba = np.vstack([b, c @ b])
    eig_open = np.linalg.eigvals(a)
    eig_closed = np.linalg.eigvals(aa - ba @ k)
    return {"A": a.tolist(), "B": b.tolist(), "K": k.tolist(), "x": x.tolist(),
            "u": u.tolist(), "eig_open_abs": sorted(np.abs(eig_open).tolist()),
            "eig_closed_abs": sorted(np.abs(eig_closed).tolist())}


def event_gains(robot: str, traj: GaitTrajectory, loop_class: LoopClass,
                use_cache: bool = True) -> TrackerGains:
    """The tracker's gains for ``traj`` on ``robot``: ``derive_gains`` plus the event gains of
    ``compute_event_gains``, from the cache when it holds this gait and code. A gait whose
    closed loop falls during the procedure (a gait with a tangential landing, such as
    ``paper``) gets no event feedback; ``event_gains_note`` says why."""
    return gains_from_record(robot, traj, gains_record(robot, traj, loop_class, use_cache))


def gains_record(robot: str, traj: GaitTrajectory, loop_class: LoopClass,
                 use_cache: bool = True) -> dict[str, Any]:
    """The record of the event-gain procedure for ``traj`` (``compute_event_gains``'s, or
    ``{"failed": why, ...}`` with zero gains for a gait the closed loop cannot hold), read
    from the cache (``cache_path``) when it holds it, else computed and stored."""
    path = cache_path(robot, traj, loop_class)
    rec = None
    if use_cache and path.is_file():
        try:
            rec = json.loads(path.read_text())
        except (OSError, ValueError):
            rec = None
    if rec is None:
        try:
            rec = compute_event_gains(robot, traj, loop_class)
        except RuntimeError as err:  # a gait the closed loop cannot hold: no event feedback
            rec = {"failed": str(err), "k_event": np.zeros((N_U, N_X + 1)).tolist(),
                   "x_ref": [0.0] * N_X, "u_ff": [0.0] * N_U,
                   "u_min": [0.0, 0.0], "u_max": [0.0, 0.0],
                   "speed_ref_liftoff": _liftoff_speed(robot, traj)}
        if use_cache:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                io.write_json(path, rec)
            except OSError:
                pass  # a read-only cache: computed again next time
    return rec


def gains_from_record(robot: str, traj: GaitTrajectory, rec: dict[str, Any]) -> TrackerGains:
    """The tracker's gains: ``derive_gains`` for ``traj`` plus the event gains of ``rec``."""
    from biped_mj.gait.table import StrideTable
    from biped_mj.robot.model import Biped

    model = Biped(robot)
    table = StrideTable.from_trajectory(traj, model)
    base = derive_gains(table.stance, table.stride - table.stance,
                        model.total_mass * model.params.g, float(rec["speed_ref_liftoff"]))
    return TrackerGains(**{**base.__dict__, "k_event": _tup(np.asarray(rec["k_event"])),
                           "x_ref": tuple(rec["x_ref"]), "u_ff": tuple(rec["u_ff"]),
                           "u_min": tuple(rec["u_min"]), "u_max": tuple(rec["u_max"]),
                           "reach_min": float(rec.get("reach_min", -math.inf))})
