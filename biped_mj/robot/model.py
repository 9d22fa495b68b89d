"""The paper's analytic model of both robots: kinematics (Eqs 1, 2, 7) and Lagrangian dynamics.

Paper frame (docs/design.md, section 2): planar, x forward, y up; the angle q_i of link i is
measured from the vertical, positive counter-clockwise, with unit vector u(q) = (-sin q, cos q)
from the link's lower end to its upper end. Link 1 is the support foot, 2 and 3 the support
shank and thigh, 4 and 5 the swing thigh and shank, 6 the swing foot, 7 the torso, 8 and 9 the
arms.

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

Knee springs (``params.KneeSprings``, none by default) are a passive generalized force
Q_s = -dV_s/dq (``spring_forces``) with potential V_s (``spring_energy``, included in
``potential_energy``); T above stays the total generalized force, of which the springs supply
Q_s and the motors the rest (joint torques: tau_motor = T_joint - ``spring_joint_torques``).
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


TermTuple = tuple[tuple[int, float, int, float], ...]  # (angle_col, c0, slide_col, c1) terms


def geometry_terms(
    robot: str, params: Params = PARAMS
) -> tuple[dict[str, TermTuple], list[TermTuple]]:
    """The model's geometry as plain data, for other implementations of the same equations
    (``biped_mj.gait.casadi_model``): the named points (``POINT_NAMES``) and the 9 link COMs,
    each a tuple of terms ``(angle_col, c0, slide_col, c1)`` meaning (c0 + c1 q[slide_col])
    u(q[angle_col]) added to the base (x_b, y_b); columns index the 11-vector, c0 in m, c1 in
    m per m (slide_col unused, 0, where c1 == 0)."""
    points, coms = _geometry(check_robot(robot), params)

    def plain(p: _Point) -> TermTuple:
        return tuple((t.angle, t.c0, t.slide, t.c1) for t in p)

    return {k: plain(v) for k, v in points.items()}, [plain(c) for c in coms]


_BLOCK = 2048  # samples per pass: keeps the work arrays in cache and each matrix product small


def _blocks(n: int) -> list[slice]:
    """Consecutive slices of at most ``_BLOCK`` samples covering range(n)."""
    return [slice(i, min(i + _BLOCK, n)) for i in range(0, n, _BLOCK)] or [slice(0, 0)]


class _TermSet:
    """A list of P points, each base + sum_k C_pk(q) u(q_k), evaluated in one vectorised pass.

    The coefficients are affine in the slides, C_pk(q) = C0_pk + sum_s C1_spk q_s, so every
    point is a fixed linear combination of A unit vectors u(q_k) (the angle columns used) and
    Z products z = q_s u(q_k) (the slide-angle pairs with C1_spk != 0; Robot I has none):

        p = base + C0 @ u + C1 @ z          C0 (P, A), C1 (P, Z) constant

    Internally samples run along the last axis with the x components of all N samples before
    the y components, so u is one (A, 2N) array, derivatives of u and z are elementwise, and
    positions, velocities, accelerations and the Jacobian-transpose projection are each one
    (P, A + Z) x (A + Z, 2N) matrix product.
    """

    def __init__(self, points: list[_Point]) -> None:
        angles = sorted({t.angle for p in points for t in p})
        pairs = sorted({(t.slide, t.angle) for p in points for t in p if t.c1 != 0.0})
        self.angle = np.array(angles, dtype=int)  # columns of the angles used, (A,)
        self.pair_slide = np.array([s for s, _ in pairs], dtype=int)  # slide column, (Z,)
        self.pair_angle = np.array([angles.index(k) for _, k in pairs], dtype=int)  # index in A
        self.n_points = len(points)
        n_a = len(angles)
        coef = np.zeros((len(points), n_a + len(pairs)))  # [C0 | C1], m and m per m
        for i, p in enumerate(points):
            for t in p:
                coef[i, angles.index(t.angle)] += t.c0
                if t.c1 != 0.0:
                    coef[i, n_a + pairs.index((t.slide, t.angle))] += t.c1
        self.coef = coef
        self._coef_t = np.ascontiguousarray(coef.T)

    # ------------------------------------------------ sample-last layout, (K, 2N) = [x | y]
    @staticmethod
    def _rows(x: Array, cols: NDArray[np.int_]) -> Array:
        """Columns ``cols`` of x (N, 11) as rows, each twice: (K, 2N)."""
        r = x[:, cols].T
        return np.concatenate([r, r], axis=1)

    def _units(self, q: Array) -> tuple[Array, Array]:
        """u and du/dq of every angle, (A, 2N) each, x half then y half."""
        th = np.ascontiguousarray(q[:, self.angle].T)
        sn, cs = np.sin(th), np.cos(th)
        return np.concatenate([-sn, cs], axis=1), np.concatenate([-cs, -sn], axis=1)

    def _combine(self, u_like: Array, z_like: Array | None) -> Array:
        """[C0 | C1] @ [u_like; z_like], (P, 2N)."""
        if z_like is None:
            return self.coef @ u_like
        return self.coef @ np.concatenate([u_like, z_like])

    def _kinematics(
        self, q: Array, qd: Array | None, qdd: Array | None, positions: bool = True
    ) -> tuple[tuple[Array, Array], Array | None, Array | None, Array | None]:
        """(u, du), then positions, velocities, accelerations relative to the base, (P, 2N).

        With ``positions`` False the positions and velocities are skipped (None)."""
        u, du = self._units(q)
        has_z = len(self.pair_slide) > 0
        if has_z:
            s = self._rows(q, self.pair_slide)
            u_z = u[self.pair_angle]
        pos = vel = acc = None
        if positions:
            pos = self._combine(u, s * u_z if has_z else None)
        if qd is None:
            return (u, du), pos, None, None
        thd = self._rows(qd, self.angle)
        ud = du * thd  # du/dt
        if has_z:
            sd = self._rows(qd, self.pair_slide)
            ud_z = ud[self.pair_angle]
        if positions:
            vel = self._combine(ud, sd * u_z + s * ud_z if has_z else None)
        if qdd is None:
            return (u, du), pos, vel, None
        udd = du * self._rows(qdd, self.angle) - u * thd**2  # d^2u/dt^2
        z_dd = None
        if has_z:
            sdd = self._rows(qdd, self.pair_slide)
            z_dd = sdd * u_z + 2.0 * sd * ud_z + s * udd[self.pair_angle]
        acc = self._combine(udd, z_dd)
        return (u, du), pos, vel, acc

    @staticmethod
    def _to_points(x: Array, base: Array) -> Array:
        """(P, 2N) stacked rows plus base (N, 2) -> (N, P, 2)."""
        p = x.shape[0]
        out = x.reshape(p, 2, -1).transpose(2, 0, 1) + base[:, None, :]
        return np.ascontiguousarray(out)

    def _project(self, q: Array, units: tuple[Array, Array], f: Array) -> Array:
        """sum_p J_p^T f_p as rows (11, N), for point forces f as stacked rows (P, 2N).

        With g = [C0 | C1]^T f: the angle k gets du_k . (g_k + sum over its pairs q_s g_z),
        the slide s gets sum over its pairs u_k . g_z, the base the sum of the forces."""
        u, du = units
        n = f.shape[1] // 2
        n_a = len(self.angle)
        g = self._coef_t @ f  # (A + Z, 2N)
        g_u = g[:n_a]
        out = np.zeros((N_COORD, n))
        for j, (s, k) in enumerate(zip(self.pair_slide, self.pair_angle, strict=True)):
            g_z = g[n_a + j]
            g_u[k] += np.concatenate([q[:, s], q[:, s]]) * g_z
            uf = u[k] * g_z
            out[s] += uf[:n] + uf[n:]
        t_angle = du * g_u
        out[self.angle] += t_angle[:, :n] + t_angle[:, n:]
        fsum = f.sum(axis=0)
        out[0] += fsum[:n]
        out[1] += fsum[n:]
        return out

    # ------------------------------------------------------- public layout, samples first
    def evaluate(
        self, q: Array, qd: Array | None = None, qdd: Array | None = None
    ) -> tuple[Array, Array | None, Array | None]:
        """Positions, velocities, accelerations of the points, each (N, P, 2), paper frame."""
        shape = (len(q), self.n_points, 2)
        pos = np.empty(shape)
        vel = None if qd is None else np.empty(shape)
        acc = None if qdd is None or qd is None else np.empty(shape)
        for b in _blocks(len(q)):
            _, p, v, a = self._kinematics(
                q[b], None if qd is None else qd[b], None if qdd is None else qdd[b]
            )
            pos[b] = self._to_points(p, q[b, :2])
            if vel is not None:
                vel[b] = self._to_points(v, qd[b, :2])
            if acc is not None:
                acc[b] = self._to_points(a, qdd[b, :2])
        return pos, vel, acc

    def jacobian(self, q: Array) -> Array:
        """d(point)/dq, shape (N, P, 2, 11)."""
        n, n_a = len(q), len(self.angle)
        th = q[:, self.angle]
        sn, cs = np.sin(th), np.cos(th)
        c = np.broadcast_to(self.coef[:, :n_a], (n, self.n_points, n_a)).copy()  # C(q)
        jac = np.zeros((n, self.n_points, 2, N_COORD))
        for j, (s, k) in enumerate(zip(self.pair_slide, self.pair_angle, strict=True)):
            c1 = self.coef[:, n_a + j]  # (P,)
            c[:, :, k] += q[:, s, None] * c1
            jac[:, :, 0, s] += -sn[:, k, None] * c1
            jac[:, :, 1, s] += cs[:, k, None] * c1
        jac[:, :, 0, self.angle] += c * -cs[:, None, :]
        jac[:, :, 1, self.angle] += c * -sn[:, None, :]
        jac[:, :, 0, 0] += 1.0
        jac[:, :, 1, 1] += 1.0
        return jac

    def project(self, q: Array, force: Array) -> Array:
        """Generalized force of point forces ``force`` (N, P, 2): sum_p J_p^T f_p, (N, 11)."""
        f = np.concatenate([force[..., 0].T, force[..., 1].T], axis=1)  # (P, 2N)
        return np.ascontiguousarray(self._project(q, self._units(q), f).T)

    def weighted_acceleration_forces(
        self, q: Array, qd: Array, qdd: Array, weights: Array, g: float
    ) -> Array:
        """sum_p J_p^T w_p (a_p + g y), (N, 11): ``project`` of ``evaluate``'s accelerations
        plus gravity, weighted per point, in one pass that shares the trigonometry."""
        out = np.empty((len(q), N_COORD))
        for b in _blocks(len(q)):
            units, _, _, acc = self._kinematics(q[b], qd[b], qdd[b], positions=False)
            n = acc.shape[1] // 2
            acc[:, :n] += qdd[b, 0]
            acc[:, n:] += qdd[b, 1] + g
            acc *= weights[:, None]
            out[b] = self._project(q[b], units, acc).T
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
        # parallel knee springs (params.KneeSprings): N m/rad and rad (Robot I) or N/m and m
        self.spring_stiffness, self.spring_rest = params.springs.for_robot(robot)
        self.has_springs = self.spring_stiffness > 0.0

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
        if name not in self.point_names:
            raise ValueError(f"unknown point {name!r}; allowed: {', '.join(self.point_names)}")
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

    def potential_energy(self, q: Array, springs: bool = True) -> Array:
        """J, (N,): Eq 3, sum m_i g y_ci, plus the knee springs' ``spring_energy`` (unless
        ``springs`` is False; zero without springs)."""
        p, _, _ = self.com(q)
        out = self.params.g * p[..., 1] @ self.masses
        if springs and self.has_springs:
            out = out + self.spring_energy(q)
        return out

    # ------------------------------------------------------------------ knee springs
    def spring_joint_torques(self, q: Array) -> Array:
        """The knee springs' joint torques (N, 8), ``JOINT_NAMES`` order and MuJoCo's sign:
        tau_s = -k (theta - theta_rest) on both knees (N m, or N for Robot II's slides), zero
        elsewhere. The motors supply the rest of a joint torque: tau_motor = T_joint - tau_s."""
        theta = self.joint_angles(q)
        out = np.zeros_like(theta)
        if self.has_springs:
            knees = [JOINT_NAMES.index("knee_s"), JOINT_NAMES.index("knee_w")]
            out[:, knees] = -self.spring_stiffness * (theta[:, knees] - self.spring_rest)
        return out

    def spring_forces(self, q: Array) -> Array:
        """The springs' passive generalized force Q_s (N, 11) = [0, 0, A^T [0, tau_s]]
        (``spring_joint_torques`` by virtual work; base columns zero): the equations of motion
        with springs are M qdd + V + G = Q_s + A^T [toe, tau_motor] (+ the ground force), so
        ``generalized_forces`` stays the total and Q_s is the springs' share of it."""
        tau = self.spring_joint_torques(q)
        out = np.zeros((len(tau), N_COORD))
        out[:, 2:] = self.link_torques(tau)
        return out

    def spring_energy(self, q: Array) -> Array:
        """J, (N,): the knee springs' potential energy, sum over both knees of
        k (theta - theta_rest)^2 / 2 (Q_s = -dV_s/dq)."""
        theta = self.joint_angles(q)
        if not self.has_springs:
            return np.zeros(len(theta))
        knees = [JOINT_NAMES.index("knee_s"), JOINT_NAMES.index("knee_w")]
        return 0.5 * self.spring_stiffness * ((theta[:, knees] - self.spring_rest) ** 2).sum(1)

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
        g = self.params.g if gravity else 0.0
        out = self._coms.weighted_acceleration_forces(q, qd, qdd, self.masses, g)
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
        """qdd (N, 11) from generalized forces ``tau`` (N, 11) (stance: base columns ignored).

        ``tau`` is the total, as ``generalized_forces`` returns it: with knee springs, add
        ``spring_forces(q)`` to the motors' generalized force."""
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
