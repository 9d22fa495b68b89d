"""The rules of a closed-loop run, written once for every controller and both stepping modes.

- The plant: each robot's scene (robot on the floor plane) compiled from the MJCF generator's
  strings (``load_model``; no file is read, so an installed wheel works the same).
- The start: mid-stance of the reference on the left toe (``initial_state``), with a seeded
  perturbation of the joint rates.
- Pushes (``Push``): a force on the torso for ``duration`` s from the apex (centre-of-mass
  vertical velocity turning negative) of a chosen stride's flight.
- A fall ends a run as a result, not a crash: a floor contact by any geom but a toe
  (``floor_touch``, MuJoCo's own plane-sphere and plane-capsule test), or the hip below
  ``FALL_HIP_HEIGHT``.
- An instability (a non-finite state, or any MuJoCo warning) raises ``SimulationError`` with the
  time and the state; it is never written out as data.
- A toe is "in contact" in the log when its sensor's normal force exceeds ``CONTACT_FORCE_MIN``.

``biped_mj.sim.loop`` applies these rules step by step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import mujoco
import numpy as np
from numpy.typing import NDArray

from biped_mj.jit import kernel
from biped_mj.params import check_robot
from biped_mj.robot.mjcf import HOME_KEY, scene_model

if TYPE_CHECKING:  # annotations only: kept out of the kernels' import closure (biped_mj.jit)
    from biped_mj.gait.table import StrideTable
    from biped_mj.robot.bridge import Bridge

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

FALL_HIP_HEIGHT = 0.5  # m: a hip this low is a fall (standing hip height is ~1.11 m)
CONTACT_FORCE_MIN = 1.0  # N: a toe with less normal force than this is not in contact
START_FRACTION = 0.5  # a run starts this far into the reference stance (the toe loaded)
START_RATE_NOISE = 0.02  # rad/s (m/s for slides): std of the seeded joint-rate perturbation


class SimulationError(RuntimeError):
    """MuJoCo became unstable (NaN or a warning)."""


@dataclass(frozen=True)
class Push:
    """An impulse on the torso at the apex of stride ``stride``'s flight."""

    stride: int
    impulse_x: float = 0.0  # N s
    impulse_z: float = 0.0  # N s
    duration: float = 0.01  # s, spread over this long (force = impulse / duration)

    def __post_init__(self) -> None:
        if isinstance(self.stride, bool) or not isinstance(self.stride, int | np.integer) or (
            self.stride < 0
        ):
            raise ValueError(f"push stride {self.stride!r}: allowed: an integer >= 0")
        if not np.isfinite([self.impulse_x, self.impulse_z]).all():
            raise ValueError(
                f"push impulse ({self.impulse_x!r}, {self.impulse_z!r}) N s: allowed: finite"
            )
        if not (np.isfinite(self.duration) and self.duration > 0.0):
            raise ValueError(f"push duration {self.duration!r} s: allowed: > 0")

    @property
    def force(self) -> Array:
        """(2,): N, the force on the torso (x, z) while the push lasts."""
        return np.array([self.impulse_x, self.impulse_z]) / self.duration


def load_model(robot: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The scene of ``robot`` (``mjcf.scene_model``: the robot, the floor plane, light) compiled,
    with data reset to the ``home`` keyframe (= qpos0: standing straight, toes on the floor, at
    rest, time 0; kinematics not yet computed)."""
    m = scene_model(check_robot(robot))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key(HOME_KEY).id)
    return m, d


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


def fall_reason(m: mujoco.MjModel, code: int, geom: int) -> str:
    """The one-line reason of a fall: ``code`` 1 a floor contact by ``geom``, 2 the hip."""
    if code == 1:
        return "floor contact by " + str(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, geom))
    return f"hip below {FALL_HIP_HEIGHT} m"


def instability(d: mujoco.MjData, t: float, qpos: Array, qvel: Array) -> SimulationError:
    """The ``SimulationError`` of an unstable step from state ``qpos``, ``qvel`` at ``t``."""
    warn = [mujoco.mjtWarning(i).name for i, w in enumerate(d.warning) if w.number]
    return SimulationError(
        f"MuJoCo became unstable at t = {t:.4f} s (warnings: {', '.join(warn) or 'none'}); "
        f"state before the step: qpos = {np.array2string(qpos, precision=4)}, qvel = "
        f"{np.array2string(qvel, precision=4)}"
    )


def initial_state(
    bridge: Bridge, table: StrideTable, toe_radius: float, rng: np.random.Generator | None
) -> tuple[Array, Array]:
    """qpos, qvel at mid-stance of the reference on the left toe (sphere resting on the
    floor), with a seeded perturbation of the joint rates (``START_RATE_NOISE``) when ``rng``
    is given.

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
        qvel[3:] += rng.normal(0.0, START_RATE_NOISE, size=qvel[3:].shape)
    return qpos, qvel
