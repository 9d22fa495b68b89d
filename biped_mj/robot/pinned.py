"""Toe-pinned variants of both robots: the paper's single-support model (Eqs 1, 2, 4) in MuJoCo.

The free MJCF robots (``mjcf`` module) stand on a soft contact. Here the support toe is a hinge
to the world instead, so the model is exactly the paper's stance model: 9 degrees of freedom,
q1..q9, and no contact. The kinematic tree is

    world -(toe hinge)- foot_s -(ankle_s)- shank_s -(knee_s)- thigh_s -(hip_s)- torso
    torso -(hip_w)- thigh_w -(knee_w)- shank_w -(ankle_w)- foot_w
    torso -(shoulder_8)- arm_8,  torso -(shoulder_9)- arm_9

with the toe at the world origin. Robot II's knees are slides along the leg: the support thigh
slides down the support shank by q3 (m), the swing shank up the swing thigh by q5, positive
shortening the leg (docs/design.md, section 2).

Frames: world x forward, z up (paper y = world z). Every body's +z points from its link's lower
end to its upper end (the paper's u_i), so the support chain is built upwards from the toe and
the swing chain downwards from the hip. The joints are oriented so that each MuJoCo joint value
IS the paper's joint coordinate of ``model.JOINT_NAMES`` (with the passive toe rotation
theta_toe = -q1 first): the toe hinge turns about +y, the support-leg hinges about -y (their
child is the upper link), the swing-leg and shoulder hinges about +y. Hence

    qpos = P @ [q1..q9],    qvel = P qd,    qacc = P qdd,    T_l = P^T qfrc

with P (9x9) built here from the tree (``PinnedMap.matrix``); a test checks it equals the
analytic model's ``joint_matrix`` (virtual work), so ``qfrc_inverse`` of this model is
[toe moment, T_j] directly. Inertias on the out-of-plane axes follow ``mjcf`` (I, I, I/10).

Eight motors (gear 1, the limits of ``params.Actuation``) drive the eight joints in
``JOINT_NAMES`` order; joint ranges are those of the free MJCF (``params.JointRanges``), the toe
is unlimited. ``mj_inverse`` cross-checks should disable constraints so that a random state
beyond a joint range adds no limit force.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from biped_mj.params import PARAMS, Params, check_robot
from biped_mj.robot.model import JOINT_NAMES, N_COORD, col

Array = NDArray[np.float64]

PINNED_BODIES = (
    "foot_s", "shank_s", "thigh_s", "thigh_w", "shank_w", "foot_w", "torso", "arm_8", "arm_9"
)  # body of paper link 1..9
PINNED_JOINTS = ("toe", *JOINT_NAMES)  # MuJoCo joint (and dof) order of the pinned model


@dataclass(frozen=True)
class _Joint:
    """One joint of the pinned tree: ``kind`` is "hinge" or "slide"."""

    name: str
    kind: str
    axis: tuple[float, float, float]
    parent_link: int  # paper link of the parent body (0: world)
    child_link: int  # paper link of the child body
    slide: int = 0  # paper coordinate a slide equals (3 or 5, Robot II)


def _joints(robot: str) -> tuple[_Joint, ...]:
    """The 9 joints in tree (and qpos) order; the support-leg hinges turn about -y."""
    up, down = (0.0, -1.0, 0.0), (0.0, 1.0, 0.0)
    if robot == "I":
        knee_s = _Joint("knee_s", "hinge", up, 2, 3)
        knee_w = _Joint("knee_w", "hinge", down, 4, 5)
    else:
        knee_s = _Joint("knee_s", "slide", (0.0, 0.0, -1.0), 2, 3, slide=3)
        knee_w = _Joint("knee_w", "slide", (0.0, 0.0, 1.0), 4, 5, slide=5)
    return (
        _Joint("toe", "hinge", (0.0, 1.0, 0.0), 0, 1),
        _Joint("ankle_s", "hinge", up, 1, 2),
        knee_s,
        _Joint("hip_s", "hinge", up, 3, 7),
        _Joint("hip_w", "hinge", down, 7, 4),
        knee_w,
        _Joint("ankle_w", "hinge", down, 5, 6),
        _Joint("shoulder_8", "hinge", down, 7, 8),
        _Joint("shoulder_9", "hinge", down, 7, 9),
    )


def _link_angle(robot: str, link: int) -> int:
    """Paper coordinate giving link ``link``'s angle (Robot II: thigh and shank share the leg)."""
    if robot == "II" and link in (3, 5):
        return {3: 2, 5: 4}[link]
    return link


def pinned_matrix(robot: str) -> Array:
    """P (9, 9) with qpos = P @ [q1..q9], derived from the joint axes of the tree.

    A hinge about +y adds its angle to the body's rotation about +y, which is minus the paper
    angle: about +y, theta = q_parent - q_child; about -y, theta = q_child - q_parent (the
    world's angle is 0). A slide equals its paper coordinate (its axis points so that positive
    shortens the leg).
    """
    check_robot(robot)
    p = np.zeros((9, 9))
    for r, j in enumerate(_joints(robot)):
        if j.kind == "slide":
            p[r, j.slide - 1] = 1.0
            continue
        sign = -j.axis[1]  # +1 for an axis along -y
        p[r, _link_angle(robot, j.child_link) - 1] += sign
        if j.parent_link:
            p[r, _link_angle(robot, j.parent_link) - 1] -= sign
    return p


def _f(x: float) -> str:
    return f"{x:.10g}"


def _vec(v: tuple[float, float, float]) -> str:
    return " ".join(_f(x) for x in v)


def pinned_xml(robot: str, params: Params = PARAMS) -> str:
    """The MJCF document of the toe-pinned ``robot`` ("I" or "II") as a string."""
    check_robot(robot)
    b, rng, act, con = params.body, params.ranges, params.actuation, params.contact
    f, s, t, tor, arm = b.foot, b.shank, b.thigh, b.torso, b.arm
    jt = {j.name: j for j in _joints(robot)}
    ranges = {
        "ankle_s": rng.ankle, "hip_s": rng.hip, "hip_w": rng.hip, "ankle_w": rng.ankle,
        "shoulder_8": rng.shoulder, "shoulder_9": rng.shoulder,
        "knee_s": rng.knee if robot == "I" else rng.knee_slide,
        "knee_w": rng.knee if robot == "I" else rng.knee_slide,
    }

    def joint(name: str) -> str:
        j = jt[name]
        lim = (
            f'range="{_f(ranges[name][0])} {_f(ranges[name][1])}"' if name in ranges
            else 'limited="false"'
        )
        return f'<joint name="{name}" type="{j.kind}" axis="{_vec(j.axis)}" {lim}/>'

    def inertial(z: float, link: int) -> str:
        k = b.link(link)
        return (
            f'<inertial pos="0 0 {_f(z)}" mass="{_f(k.m)}" '
            f'diaginertia="{_f(k.inertia)} {_f(k.inertia)} {_f(k.inertia / 10)}"/>'
        )

    def limb(z0: float, z1: float, size: float) -> str:
        return f'<geom type="capsule" size="{_f(size)}" fromto="0 0 {_f(z0)} 0 0 {_f(z1)}"/>'

    actuated = (
        ("ankle_s", act.ankle), ("knee_s", act.knee if robot == "I" else act.knee_force),
        ("hip_s", act.hip), ("hip_w", act.hip),
        ("knee_w", act.knee if robot == "I" else act.knee_force), ("ankle_w", act.ankle),
        ("shoulder_8", act.shoulder), ("shoulder_9", act.shoulder),
    )
    motors = "\n".join(
        f'    <motor name="{n}" joint="{n}" gear="1" ctrlrange="{_f(-lim)} {_f(lim)}"/>'
        for n, lim in actuated
    )
    return f"""<!-- biped_mj robot {robot}, toe pinned to the world (single support).
     Generated by biped_mj.robot.pinned from biped_mj/params.py (paper Table 1).
     Units: m, kg, s, rad, N.
     Each joint value is the paper joint coordinate of the same name (biped_mj.robot.model). -->
<mujoco model="biped_mj robot {robot} pinned">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(con.timestep)}" gravity="0 0 {_f(-params.g)}" integrator="implicitfast"/>
  <default>
    <joint damping="0" armature="0"/>
    <geom contype="0" conaffinity="0" rgba="0.2 0.45 0.8 1"/>
  </default>
  <worldbody>
    <body name="foot_s" pos="0 0 0">
      {joint("toe")}
      {inertial(f.a, 1)}
      {limb(0.0, f.l, 0.015)}
      <site name="toe" pos="0 0 0" size="0.01"/>
      <body name="shank_s" pos="0 0 {_f(f.l)}">
        {joint("ankle_s")}
        {inertial(s.a, 2)}
        {limb(0.0, s.l, 0.045)}
        <body name="thigh_s" pos="0 0 {_f(s.l)}">
          {joint("knee_s")}
          {inertial(t.a, 3)}
          {limb(0.0, t.l, 0.06)}
          <body name="torso" pos="0 0 {_f(t.l)}">
            {joint("hip_s")}
            {inertial(tor.a, 7)}
            {limb(0.05, tor.l, 0.12)}
            <site name="hip" pos="0 0 0" size="0.02"/>
            <body name="thigh_w" pos="0 0 0">
              {joint("hip_w")}
              {inertial(-(t.l - t.a), 4)}
              {limb(0.0, -t.l, 0.06)}
              <body name="shank_w" pos="0 0 {_f(-t.l)}">
                {joint("knee_w")}
                {inertial(-(s.l - s.a), 5)}
                {limb(0.0, -s.l, 0.045)}
                <body name="foot_w" pos="0 0 {_f(-s.l)}">
                  {joint("ankle_w")}
                  {inertial(-(f.l - f.a), 6)}
                  {limb(0.0, -f.l, 0.015)}
                  <site name="toe_w" pos="0 0 {_f(-f.l)}" size="0.01"/>
                </body>
              </body>
            </body>
            <body name="arm_8" pos="0 0 {_f(tor.l)}">
              {joint("shoulder_8")}
              {inertial(-(arm.l - arm.a), 8)}
              {limb(0.0, -arm.l, 0.035)}
            </body>
            <body name="arm_9" pos="0 0 {_f(tor.l)}">
              {joint("shoulder_9")}
              {inertial(-(arm.l - arm.a), 9)}
              {limb(0.0, -arm.l, 0.035)}
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
{motors}
  </actuator>
</mujoco>
"""


def pinned_model(robot: str, params: Params = PARAMS) -> mujoco.MjModel:
    """The compiled toe-pinned model of ``robot``."""
    return mujoco.MjModel.from_xml_string(pinned_xml(robot, params))


class PinnedMap:
    """Paper coordinates <-> the pinned model's qpos/qvel/qacc/qfrc (each (N, 9)).

    Paper arrays are the model's 11-vectors [x_b, y_b, q1..q9]; the pinned toe is the world
    origin, so the base columns are ignored going in and are zero coming out (in stance the
    base rates are zero anyway).
    """

    def __init__(self, robot: str) -> None:
        self.robot = check_robot(robot)
        self.matrix = pinned_matrix(robot)  # (9, 9): qpos = P @ q[2:]
        self._inv = np.linalg.inv(self.matrix)

    def to_mujoco(
        self, q: Array, qd: Array | None = None, qdd: Array | None = None
    ) -> tuple[Array, Array | None, Array | None]:
        """qpos, qvel, qacc (each (N, 9)) from paper q, qd, qdd (each (N, 11))."""

        def f(x: Array | None) -> Array | None:
            return None if x is None else _cols(x) @ self.matrix.T

        return f(q), f(qd), f(qdd)  # type: ignore[return-value]

    def from_mujoco(
        self, qpos: Array, qvel: Array | None = None, qacc: Array | None = None
    ) -> tuple[Array, Array | None, Array | None]:
        """Paper q, qd, qdd (each (N, 11), base columns zero) from qpos, qvel, qacc (N, 9)."""

        def f(x: Array | None) -> Array | None:
            if x is None:
                return None
            x = np.atleast_2d(np.asarray(x, dtype=float))
            if x.shape[1] != 9:
                raise ValueError(f"pinned qpos/qvel/qacc must have 9 columns, got {x.shape}")
            out = np.zeros((len(x), N_COORD))
            out[:, 2:] = x @ self._inv.T
            return out

        return f(qpos), f(qvel), f(qacc)  # type: ignore[return-value]

    def force_to_paper(self, qfrc: Array) -> Array:
        """Link torques T_l (N, 9) = P^T qfrc from pinned generalized forces (N, 9)."""
        return np.atleast_2d(np.asarray(qfrc, dtype=float)) @ self.matrix

    def force_to_mujoco(self, t_link: Array) -> Array:
        """Pinned generalized forces (N, 9) = P^-T T_l from link torques T_l (N, 9)."""
        return np.atleast_2d(np.asarray(t_link, dtype=float)) @ self._inv


def _cols(x: Array) -> Array:
    """q1..q9 of paper arrays (N, 11) or (11,), as (N, 9)."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    if x.shape[1] != N_COORD:
        raise ValueError(f"paper arrays must have {N_COORD} columns, got {x.shape}")
    return x[:, col(1):]


def ground_force(model: mujoco.MjModel, data: mujoco.MjData) -> Array:
    """[F_t, F_n] (2,), N: the force the world applies to the pinned support foot.

    Runs ``mj_rnePostConstraint`` (so call it after ``mj_forward`` or ``mj_inverse`` on the
    state of interest): ``cfrc_int`` of a body is the force its parent exerts on it, a spatial
    vector [torque, force] with world-aligned axes, and the force part does not depend on the
    reference point. World x is the paper's x, world z its y.
    """
    mujoco.mj_rnePostConstraint(model, data)
    foot = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, PINNED_BODIES[0])
    force = data.cfrc_int[foot, 3:]
    return np.array([force[0], force[2]])


def link_body_ids(model: mujoco.MjModel) -> NDArray[np.int_]:
    """Body ids of paper links 1..9 in a pinned model, (9,)."""
    return np.array(
        [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in PINNED_BODIES]
    )

