"""The paper's analytic model of both robots: kinematics (Eqs 1, 2, 7) and Lagrangian dynamics.

Paper frame (DESIGN.md section 2): planar, x forward, y up; the angle q_i of link i is measured
from the vertical, positive counter-clockwise, with unit vector u(q) = (-sin q, cos q) from the
link's lower end to its upper end. Link 1 is the support foot, 2 and 3 the support shank and
thigh, 4 and 5 the swing thigh and shank, 6 the swing foot, 7 the torso, 8 and 9 the arms.

Coordinates are always the flight set of 11 (Eq 7), in this column order::

    q = [x_b, y_b, q1, q2, ..., q9]            (column of q_i is i + 1)

with (x_b, y_b) the support toe. Robot I's q_i are all link angles; Robot II's q3 and q5 are the
knee slides (m, positive shortens the leg) and its leg angles are q2 (support) and q4 (swing).
In single support the toe is fixed: the stance model is the same equations with x_b, y_b
constant, i.e. the 9x9 block of columns 2..10 (Eq 9).

Every point is a sum of terms ``(c0 + c1 * q_s) * u(q_k)`` added to the base, so positions,
velocities, accelerations and Jacobians are all closed form and vectorised over samples: arrays
have a leading sample axis N. The equations of motion are Lagrange's (Eqs 4 and 8),

    M(q) qdd + V(q, qd) + G(q) = T            T = [F_x, F_y, T_l1..T_l9]

evaluated as the Jacobian-transpose sum over links of m_i (a_ci + g y) plus I_i times the link's
angular acceleration, which is the same expression as d/dt dL/dqd - dL/dq written out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from biped_mj.params import PARAMS, Params, check_robot

Array = NDArray[np.float64]

N_COORD = 11  # [x_b, y_b, q1..q9]
N_JOINT = 8  # actuated joints
COORD_NAMES = ("x_b", "y_b", "q1", "q2", "q3", "q4", "q5", "q6", "q7", "q8", "q9")
JOINT_NAMES = (
    "ankle_s", "knee_s", "hip_s", "hip_w", "knee_w", "ankle_w", "shoulder_8", "shoulder_9"
)
POINT_NAMES = (
    "toe_s", "ankle_s", "knee_s", "hip", "knee_w", "ankle_w", "toe_w", "shoulder",
)


def col(i: int) -> int:
    """Column of paper coordinate q_i (1..9) in the 11-vector."""
    return i + 1


@dataclass(frozen=True)
class _Term:
    angle: int  # column of the angle q_k
    c0: float  # m, constant part of the coefficient
    slide: int = 0  # column of the slide q_s the coefficient depends on (unused when c1 == 0)
    c1: float = 0.0  # coefficient per metre of slide


_Point = tuple[_Term, ...]


def _add(p: _Point, k: int, c0: float, s: int = 0, c1: float = 0.0) -> _Point:
    """Point ``p`` plus (c0 + c1 q_s) u(q_k), with k and s in paper numbering."""
    return (*p, _Term(col(k), c0, col(s) if s else 0, c1))


def _geometry(robot: str, params: Params) -> tuple[dict[str, _Point], list[_Point]]:
    """Named points and the 9 link COMs of ``robot`` as term lists (Eqs 1 and 2)."""
    b = params.body
    f, s, t, tor, arm = b.foot, b.shank, b.thigh, b.torso, b.arm
    base: _Point = ()
    ankle_s = _add(base, 1, f.l)
    knee_s = _add(ankle_s, 2, s.l)
    com1 = _add(base, 1, f.a)
    com2 = _add(ankle_s, 2, s.a)
    if robot == "I":
        hip = _add(knee_s, 3, t.l)
        com3 = _add(knee_s, 3, t.a)
        knee_w = _add(hip, 4, -t.l)
        ankle_w = _add(knee_w, 5, -s.l)
        com4 = _add(hip, 4, -(t.l - t.a))
        com5 = _add(knee_w, 5, -(s.l - s.a))
    else:  # telescopic legs: thigh slides on shank by q3 (support) and q5 (swing)
        hip = _add(ankle_s, 2, s.l + t.l, 3, -1.0)
        com3 = _add(ankle_s, 2, s.l + t.a, 3, -1.0)
        knee_w = _add(hip, 4, -t.l, 5, 1.0)  # top of the swing shank
        ankle_w = _add(hip, 4, -(t.l + s.l), 5, 1.0)
        com4 = _add(hip, 4, -(t.l - t.a))
        com5 = _add(hip, 4, -(t.l + s.l - s.a), 5, 1.0)
    toe_w = _add(ankle_w, 6, -f.l)
    com6 = _add(ankle_w, 6, -(f.l - f.a))
    shoulder = _add(hip, 7, tor.l)
    com7 = _add(hip, 7, tor.a)
    com8 = _add(shoulder, 8, -(arm.l - arm.a))
    com9 = _add(shoulder, 9, -(arm.l - arm.a))
    points = dict(
        toe_s=base, ankle_s=ankle_s, knee_s=knee_s, hip=hip, knee_w=knee_w,
        ankle_w=ankle_w, toe_w=toe_w, shoulder=shoulder,
    )
    return points, [com1, com2, com3, com4, com5, com6, com7, com8, com9]


class _TermSet:
    """A flat array of terms owned by a list of points, evaluated in one vectorised pass."""

    def __init__(self, points: list[_Point]) -> None:
        terms = [t for p in points for t in p]
        self.owner = np.array([i for i, p in enumerate(points) for _ in p], dtype=int)
        self.angle = np.array([t.angle for t in terms], dtype=int)
        self.slide = np.array([t.slide for t in terms], dtype=int)
        self.c0 = np.array([t.c0 for t in terms])
        self.c1 = np.array([t.c1 for t in terms])
        n_t, n_p = len(terms), len(points)
        self.sum = np.zeros((n_p, n_t))  # point <- term incidence
        self.sum[self.owner, np.arange(n_t)] = 1.0
        self.onehot_angle = np.zeros((n_t, N_COORD))
        self.onehot_angle[np.arange(n_t), self.angle] = 1.0
        self.onehot_slide = np.zeros((n_t, N_COORD))  # carries c1 at the slide column
        self.onehot_slide[np.arange(n_t), self.slide] = self.c1

    def _coef(self, q: Array, qd: Array | None, qdd: Array | None):
        c = self.c0 + self.c1 * q[:, self.slide]
        cd = None if qd is None else self.c1 * qd[:, self.slide]
        cdd = None if qdd is None else self.c1 * qdd[:, self.slide]
        return c, cd, cdd

    def evaluate(
        self, q: Array, qd: Array | None = None, qdd: Array | None = None
    ) -> tuple[Array, Array | None, Array | None]:
        """Positions, velocities, accelerations of the points, each (N, P, 2), paper frame."""
        th = q[:, self.angle]
        sn, cs = np.sin(th), np.cos(th)
        u = np.stack([-sn, cs], axis=-1)  # (N, T, 2)
        du = np.stack([-cs, -sn], axis=-1)  # du/dq
        c, cd, cdd = self._coef(q, qd, qdd)
        base = q[:, None, :2]
        pos = np.einsum("pt,ntx->npx", self.sum, c[..., None] * u) + base
        if qd is None:
            return pos, None, None
        thd = qd[:, self.angle]
        v_t = cd[..., None] * u + (c * thd)[..., None] * du
        vel = np.einsum("pt,ntx->npx", self.sum, v_t) + qd[:, None, :2]
        if qdd is None:
            return pos, vel, None
        thdd = qdd[:, self.angle]
        a_t = (
            cdd[..., None] * u
            + (2.0 * cd * thd)[..., None] * du
            + (c * thdd)[..., None] * du
            - (c * thd**2)[..., None] * u
        )
        acc = np.einsum("pt,ntx->npx", self.sum, a_t) + qdd[:, None, :2]
        return pos, vel, acc

    def jacobian(self, q: Array) -> Array:
        """d(point)/dq, shape (N, P, 2, 11)."""
        th = q[:, self.angle]
        sn, cs = np.sin(th), np.cos(th)
        u = np.stack([-sn, cs], axis=-1)
        du = np.stack([-cs, -sn], axis=-1)
        c, _, _ = self._coef(q, None, None)
        jac = np.einsum("pt,ntx,tj->npxj", self.sum, c[..., None] * du, self.onehot_angle)
        jac += np.einsum("pt,ntx,tj->npxj", self.sum, u, self.onehot_slide)
        jac[:, :, 0, 0] += 1.0
        jac[:, :, 1, 1] += 1.0
        return jac

    def project(self, q: Array, force: Array) -> Array:
        """Generalized force of point forces ``force`` (N, P, 2): sum_p J_p^T f_p, (N, 11)."""
        th = q[:, self.angle]
        sn, cs = np.sin(th), np.cos(th)
        f_t = force[:, self.owner, :]  # (N, T, 2)
        c, _, _ = self._coef(q, None, None)
        u_f = -sn * f_t[..., 0] + cs * f_t[..., 1]
        du_f = -cs * f_t[..., 0] - sn * f_t[..., 1]
        out = (c * du_f) @ self.onehot_angle + u_f @ self.onehot_slide
        out[:, :2] += force.sum(axis=1)
        return out


def _as2d(x: Array | None, name: str) -> Array | None:
    if x is None:
        return None
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[None]
    if x.ndim != 2 or x.shape[1] != N_COORD:
        raise ValueError(f"{name} must have shape (N, {N_COORD}) or ({N_COORD},), got {x.shape}")
    return x


class Biped:
    """Analytic model of Robot ``"I"`` (rotary knees) or ``"II"`` (prismatic knees).

    All methods take coordinate arrays of shape (N, 11) (or (11,)) in the column order of
    ``COORD_NAMES`` and return arrays with a leading axis N. ``phase`` is ``"stance"`` (toe
    fixed: the base columns of qd and qdd are ignored and treated as zero, matrices are 9x9 over
    q1..q9) or ``"flight"`` (11x11).
    """

    def __init__(self, robot: str, params: Params = PARAMS) -> None:
        self.robot = check_robot(robot)
        self.params = params
        points, coms = _geometry(robot, params)
        self.point_names = tuple(points)
        self._points = _TermSet(list(points.values()))
        self._coms = _TermSet(coms)
        body = params.body
        self.masses = np.array([body.link(i).m for i in range(1, 10)])  # kg, (9,)
        self.inertias = np.array([body.link(i).inertia for i in range(1, 10)])  # kg m^2, (9,)
        self.total_mass = float(self.masses.sum())
        # column of the angle each link rotates with (Robot II: thigh and shank share the leg)
        link_angle = [1, 2, 3, 4, 5, 6, 7, 8, 9] if robot == "I" else [1, 2, 2, 4, 4, 6, 7, 8, 9]
        self.link_angle_col = np.array([col(k) for k in link_angle])
        self._rot = np.zeros((9, N_COORD))  # omega_i = _rot[i] @ qd
        self._rot[np.arange(9), self.link_angle_col] = 1.0
        self.joint_matrix = self._joint_matrix()  # (9, 9): [toe; 8 joints] = A @ q[2:]
        self._joint_inv_t = np.linalg.inv(self.joint_matrix).T
        self.is_slide = np.zeros(N_COORD, dtype=bool)
        if robot == "II":
            self.is_slide[[col(3), col(5)]] = True

    # ----------------------------------------------------------------- kinematics
    def com(
        self, q: Array, qd: Array | None = None, qdd: Array | None = None
    ) -> tuple[Array, Array | None, Array | None]:
        """Link COM positions, velocities, accelerations, each (N, 9, 2), m, m/s, m/s^2."""
        return self._coms.evaluate(_as2d(q, "q"), _as2d(qd, "qd"), _as2d(qdd, "qdd"))

    def point(
        self, name: str, q: Array, qd: Array | None = None, qdd: Array | None = None
    ) -> tuple[Array, Array | None, Array | None]:
        """A named point (``POINT_NAMES``): position, velocity, acceleration, each (N, 2)."""
        if name not in self.point_names:
            raise ValueError(f"unknown point {name!r}; allowed: {', '.join(self.point_names)}")
        i = self.point_names.index(name)
        p, v, a = self._points.evaluate(_as2d(q, "q"), _as2d(qd, "qd"), _as2d(qdd, "qdd"))
        return p[:, i], None if v is None else v[:, i], None if a is None else a[:, i]

    def points(self, q: Array) -> dict[str, Array]:
        """Every named point's position, each (N, 2), m."""
        p, _, _ = self._points.evaluate(_as2d(q, "q"))
        return {n: p[:, i] for i, n in enumerate(self.point_names)}

    def com_jacobian(self, q: Array) -> Array:
        """d(COM_i)/dq, shape (N, 9, 2, 11)."""
        return self._coms.jacobian(_as2d(q, "q"))

    def point_jacobian(self, name: str, q: Array) -> Array:
        """d(point)/dq, shape (N, 2, 11)."""
        i = self.point_names.index(name)
        return self._points.jacobian(_as2d(q, "q"))[:, i]

    def whole_body(self, q: Array, qd: Array) -> tuple[Array, Array, Array]:
        """Whole-body COM (N, 2), COM velocity (N, 2) and angular momentum about the COM (N,),
        counter-clockwise positive, kg m^2/s."""
        p, v, _ = self.com(q, qd)
        qd = _as2d(qd, "qd")
        m = self.masses
        c = np.einsum("i,nix->nx", m, p) / self.total_mass
        cv = np.einsum("i,nix->nx", m, v) / self.total_mass
        r, w = p - c[:, None], v - cv[:, None]
        spin = qd[:, self.link_angle_col] @ self.inertias
        ang = np.einsum("i,ni->n", m, r[..., 0] * w[..., 1] - r[..., 1] * w[..., 0]) + spin
        return c, cv, ang

    def kinetic_energy(self, q: Array, qd: Array) -> Array:
        """J, (N,): sum of 1/2 m_i |v_ci|^2 + 1/2 I_i omega_i^2 (independent of M)."""
        _, v, _ = self.com(q, qd)
        qd = _as2d(qd, "qd")
        om = qd[:, self.link_angle_col]
        return 0.5 * (np.einsum("i,nix->n", self.masses, v**2) + om**2 @ self.inertias)

    def potential_energy(self, q: Array) -> Array:
        """J, (N,): Eq 3, sum m_i g y_ci."""
        p, _, _ = self.com(q)
        return self.params.g * p[..., 1] @ self.masses

    # ------------------------------------------------------------------- dynamics
    @staticmethod
    def _block(phase: str) -> slice:
        if phase == "stance":
            return slice(2, N_COORD)
        if phase == "flight":
            return slice(0, N_COORD)
        raise ValueError(f"unknown phase {phase!r}; allowed: stance, flight")

    def _stance_rates(self, x: Array | None, phase: str) -> Array | None:
        if x is None or phase == "flight":
            return x
        x = x.copy()
        x[:, :2] = 0.0
        return x

    def generalized_forces(
        self, q: Array, qd: Array, qdd: Array, phase: str = "flight", gravity: bool = True
    ) -> Array:
        """Inverse dynamics, (N, 11): T = M qdd + V + G.

        Columns 0, 1 are the external force the motion needs at the base point (x_b, y_b):
        in stance the ground reaction force [F_t, F_n] on the toe, in flight the force "from
        nowhere" a physical flight cannot have. Columns 2..10 are the link torques and forces
        T_l1..T_l9 (N m, or N for a slide), conjugate to q1..q9.
        """
        self._block(phase)
        q = _as2d(q, "q")
        qd = self._stance_rates(_as2d(qd, "qd"), phase)
        qdd = self._stance_rates(_as2d(qdd, "qdd"), phase)
        _, _, acc = self._coms.evaluate(q, qd, qdd)
        if gravity:
            acc = acc.copy()
            acc[..., 1] += self.params.g
        out = self._coms.project(q, self.masses[:, None] * acc)
        out += (qdd[:, self.link_angle_col] * self.inertias) @ self._rot
        return out

    def mass_matrix(self, q: Array, phase: str = "flight") -> Array:
        """M(q), (N, 9, 9) in stance or (N, 11, 11) in flight; symmetric positive definite."""
        blk = self._block(phase)
        jac = self.com_jacobian(q)
        mm = np.einsum("i,nixk,nixl->nkl", self.masses, jac, jac)
        mm += np.einsum("i,ik,il->kl", self.inertias, self._rot, self._rot)
        return mm[:, blk, blk]

    def coriolis(self, q: Array, qd: Array, phase: str = "flight") -> Array:
        """V(q, qd), Coriolis and centripetal terms, (N, 9) or (N, 11)."""
        q = _as2d(q, "q")
        zero = np.zeros_like(q)
        return self.generalized_forces(q, qd, zero, phase, gravity=False)[:, self._block(phase)]

    def gravity(self, q: Array, phase: str = "flight") -> Array:
        """G(q), (N, 9) or (N, 11)."""
        q = _as2d(q, "q")
        zero = np.zeros_like(q)
        return self.generalized_forces(q, zero, zero, phase)[:, self._block(phase)]

    def forward_dynamics(
        self, q: Array, qd: Array, tau: Array, phase: str = "flight"
    ) -> Array:
        """qdd (N, 11) from generalized forces ``tau`` (N, 11) (stance: base columns ignored)."""
        q = _as2d(q, "q")
        blk = self._block(phase)
        mm = self.mass_matrix(q, phase)
        bias = self.generalized_forces(q, qd, np.zeros_like(q), phase)[:, blk]
        qdd = np.zeros_like(q)
        qdd[:, blk] = np.linalg.solve(mm, (np.asarray(tau)[:, blk] - bias)[..., None])[..., 0]
        return qdd

    # ---------------------------------------------------------------- joint torques
    def _joint_matrix(self) -> Array:
        """A with [theta_toe, theta_joints] = A @ [q1..q9], rows in ``JOINT_NAMES`` order.

        Joint angles are relative and follow MuJoCo's sign (a hinge about +y turns the child
        forward, so each equals the parent's paper angle minus the child's along the tree
        rooted at the torso). Robot II's knees are the slides themselves. theta_toe = -q1 is
        the passive rotation of the support foot about the toe ("hypothetical joint 0").
        """
        a = np.zeros((9, 9))

        def row(r: int, plus: int, minus: int = 0) -> None:
            a[r, plus - 1] += 1.0
            if minus:
                a[r, minus - 1] -= 1.0

        a[0, 0] = -1.0  # toe
        if self.robot == "I":
            row(1, 2, 1)  # ankle_s = q2 - q1
            row(2, 3, 2)  # knee_s = q3 - q2 (flexion >= 0)
            row(3, 7, 3)  # hip_s = q7 - q3
            row(4, 7, 4)  # hip_w = q7 - q4
            row(5, 4, 5)  # knee_w = q4 - q5 (flexion >= 0)
            row(6, 5, 6)  # ankle_w = q5 - q6
        else:
            row(1, 2, 1)  # ankle_s = q2 - q1
            row(2, 3)  # knee_s = q3 (slide, m)
            row(3, 7, 2)  # hip_s = q7 - q2
            row(4, 7, 4)  # hip_w = q7 - q4
            row(5, 5)  # knee_w = q5 (slide, m)
            row(6, 4, 6)  # ankle_w = q4 - q6
        row(7, 7, 8)  # shoulder_8 = q7 - q8
        row(8, 7, 9)  # shoulder_9 = q7 - q9
        return a

    def joint_angles(self, q: Array) -> Array:
        """Relative joint coordinates (N, 8) in ``JOINT_NAMES`` order (rad, or m for slides)."""
        return _as2d(q, "q")[:, 2:] @ self.joint_matrix[1:].T

    def joint_torques(self, t_link: Array) -> tuple[Array, Array]:
        """Split link torques T_l (N, 9) into joint torques T_j (N, 8) and the toe moment (N,).

        From virtual work: T_l^T dq = tau^T dtheta with theta = A q, so T_l = A^T tau and
        tau = A^-T T_l. Joint torques are N m (N for a slide) in MuJoCo's joint sign; the
        toe moment is the moment about the toe the ground would have to apply (about +y in
        MuJoCo's frame, i.e. clockwise in the paper frame). A point contact gives none.
        """
        tau = np.asarray(t_link) @ self._joint_inv_t.T
        return tau[:, 1:], tau[:, 0]

    def link_torques(self, t_joint: Array, toe_moment: Array | None = None) -> Array:
        """Inverse of ``joint_torques``: T_l (N, 9) = A^T [toe_moment, T_j]."""
        t_joint = np.atleast_2d(t_joint)
        toe = np.zeros(len(t_joint)) if toe_moment is None else np.asarray(toe_moment)
        return np.column_stack([toe, t_joint]) @ self.joint_matrix
