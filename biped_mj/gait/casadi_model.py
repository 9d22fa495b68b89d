"""The paper's analytic model of both robots written once for CasADi (symbolic, exact derivatives).

Frames, units and coordinates are those of ``biped_mj.robot.model`` (docs/design.md, section 2):
paper frame, x forward, y up, metres, radians (Robot II's knee slides q3, q5 in metres); the
flight coordinates ``q = [x_b, y_b, q1..q9]`` (11) with (x_b, y_b) the support toe. The geometry
is read from the model itself (``model.geometry_terms``: every point is the base plus a sum of
``(c0 + c1 q_s) u(q_k)``, u(q) = (-sin q, cos q)), so both implementations share their data
and nothing else.

Equations of motion (Eqs 4, 8), one expression for both phases::

    ID(q, qd, qdd) = M(q) qdd + V(q, qd) + G(q) = sum_i m_i J_i^T (a_ci + g y) + I_i qdd_ang(i) e_i

with J_i = d(COM_i)/dq (2 x 11), a_ci = J_i qdd + (dJ_i/dt) qd: the Jacobian-transpose form of
d/dt dL/dqd - dL/dq. Stance is the same expression with the base rates zero (the base rows are
then the ground force [F_t, F_n] on the toe); flight uses all 11 rows, whose base rows must
vanish. The link torques are T_l = A^T [toe moment, T_joint] (``Biped.joint_matrix`` A, 9 x 9).

Reduced coordinates. Gait files slave the arms to the thighs (Eqs 13, 14: q8 = q4; Robot I
q9 = q3, Robot II q9 = q2), so the collocation (``biped_mj.gait.collocation``) works in the 9
coordinates ``q_r = [x_b, y_b, q1..q7]`` with q = Z q_r (``slave_matrix`` Z, 11 x 9, constant).
The two arm rows of the full equations then give the shoulder torques that keep the arms slaved.

``CasadiBiped`` holds ``casadi.Function`` objects (SX, so calls on SX arguments inline and
IPOPT gets exact first and second derivatives):

- ``inverse_dynamics(q, qd, qdd) -> T`` (11,), full coordinates, N (base rows) and N m / N;
- ``mass_matrix(q) -> M`` (11, 11), kg, kg m, kg m^2;
- ``points(q) -> P`` (2, 8), the named points ``model.POINT_NAMES`` as columns, m;
- ``point_velocities(q, qd) -> V`` (2, 8), m/s;
- ``coms(q) -> C`` (2, 9), link COMs, m;
- ``toe_w_jacobian(q) -> J`` (2, 11), d(swing toe)/dq;
- ``knee_spring(q, k, r) -> (tau_s, V_s)``: the knee springs' joint torques (8,) (``JOINT_NAMES``
  order, -k (theta - r) on both knees, zero elsewhere) and potential energy (J) for a stiffness
  k and rest r given as arguments (the co-design makes them decision variables);
- ``spring_forces(q) -> Q_s`` (11,), the passive generalized force A^T [0, tau_s] of the
  model's own springs (``params.KneeSprings``; zero without), as ``Biped.spring_forces``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from biped_mj.params import PARAMS, Params, check_robot
from biped_mj.robot.model import (
    JOINT_NAMES,
    N_COORD,
    N_JOINT,
    POINT_NAMES,
    Biped,
    col,
    geometry_terms,
)

Array = NDArray[np.float64]

N_RED = 9  # reduced coordinates [x_b, y_b, q1..q7]


def slave_matrix(robot: str) -> Array:
    """Z (11, 9): full coordinates from the reduced ones, q = Z q_r, with the arms slaved to the
    thighs (Eqs 13, 14): q8 = q4, q9 = q3 (Robot I) or q2 (Robot II)."""
    check_robot(robot)
    z = np.zeros((N_COORD, N_RED))
    z[:N_RED, :N_RED] = np.eye(N_RED)
    z[col(8), col(4)] = 1.0
    z[col(9), col(3) if robot == "I" else col(2)] = 1.0
    return z


def swap_matrix(robot: str) -> Array:
    """S (9, 9): the reduced coordinates of the next stride from this stride's at touchdown,
    legs relabelled (docs/design.md, section 2; Robot I 1<->6, 2<->5, 3<->4; Robot II 1<->6,
    2<->4, 3<->5; torso kept). Base rows are zero: the new base is the landing toe."""
    check_robot(robot)
    perm = {1: 6, 2: 5, 3: 4, 4: 3, 5: 2, 6: 1, 7: 7} if robot == "I" else {
        1: 6, 2: 4, 3: 5, 4: 2, 5: 3, 6: 1, 7: 7}
    s = np.zeros((N_RED, N_RED))
    for new, old in perm.items():
        s[col(new), col(old)] = 1.0
    return s


def _point_expr(terms: tuple[tuple[int, float, int, float], ...], q: ca.SX) -> ca.SX:
    """(2,) position of a point given as ``model.geometry_terms`` terms, base included."""
    x, y = q[0], q[1]
    for angle, c0, slide, c1 in terms:
        c = c0 + c1 * q[slide] if c1 != 0.0 else c0
        x = x - c * ca.sin(q[angle])
        y = y + c * ca.cos(q[angle])
    return ca.vertcat(x, y)


class CasadiBiped:
    """Symbolic twin of ``model.Biped(robot)`` (see the module docstring for the functions)."""

    def __init__(self, robot: str, params: Params = PARAMS) -> None:
        self.robot = check_robot(robot)
        self.params = params
        self.model = Biped(robot, params)
        self.Z = slave_matrix(robot)
        self.S = swap_matrix(robot)
        points, coms = geometry_terms(robot, params)
        q = ca.SX.sym("q", N_COORD)
        qd = ca.SX.sym("qd", N_COORD)
        qdd = ca.SX.sym("qdd", N_COORD)
        g = params.g
        com_pos = [_point_expr(c, q) for c in coms]
        forces = ca.SX.zeros(N_COORD)
        mass = ca.SX.zeros(N_COORD, N_COORD)
        for i, p in enumerate(com_pos):
            jac = ca.jacobian(p, q)  # (2, 11)
            vel = jac @ qd
            acc = jac @ qdd + ca.jacobian(vel, q) @ qd
            m_i = float(self.model.masses[i])
            forces += m_i * jac.T @ (acc + ca.vertcat(0.0, g))
            mass += m_i * jac.T @ jac
            k = int(self.model.link_angle_col[i])
            forces[k] += float(self.model.inertias[i]) * qdd[k]
            mass[k, k] += float(self.model.inertias[i])
        self.inverse_dynamics = ca.Function("inverse_dynamics", [q, qd, qdd], [forces],
                                            ["q", "qd", "qdd"], ["T"])
        self.mass_matrix = ca.Function("mass_matrix", [q], [mass], ["q"], ["M"])
        pts = ca.horzcat(*[_point_expr(points[n], q) for n in POINT_NAMES])
        self.points = ca.Function("points", [q], [pts], ["q"], ["P"])
        self.point_velocities = ca.Function(
            "point_velocities", [q, qd], [ca.jtimes(pts, q, qd)], ["q", "qd"], ["V"])
        self.coms = ca.Function("coms", [q], [ca.horzcat(*com_pos)], ["q"], ["C"])
        toe_w = _point_expr(points["toe_w"], q)
        self.toe_w_jacobian = ca.Function("toe_w_jacobian", [q], [ca.jacobian(toe_w, q)],
                                          ["q"], ["J"])
        self.joint_matrix = self.model.joint_matrix  # (9, 9) [toe, joints] = A q[2:]
        # knee springs: stiffness and rest as arguments, and the model's own
        k_s, r_s = ca.SX.sym("k"), ca.SX.sym("r")
        theta = ca.DM(self.joint_matrix[1:]) @ q[2:]
        tau_s = ca.SX.zeros(N_JOINT)
        energy = 0.0
        for j in (JOINT_NAMES.index("knee_s"), JOINT_NAMES.index("knee_w")):
            tau_s[j] = -k_s * (theta[j] - r_s)
            energy = energy + 0.5 * k_s * (theta[j] - r_s) ** 2
        self.knee_spring = ca.Function("knee_spring", [q, k_s, r_s], [tau_s, energy],
                                       ["q", "k", "r"], ["tau_s", "V_s"])
        own = self.knee_spring(q, self.model.spring_stiffness, self.model.spring_rest)[0]
        q_s = ca.vertcat(0.0, 0.0, ca.DM(self.joint_matrix.T) @ ca.vertcat(0.0, own))
        self.spring_forces = ca.Function("spring_forces", [q], [q_s], ["q"], ["Q_s"])
        self.point_index = {n: i for i, n in enumerate(POINT_NAMES)}

    # ------------------------------------------------------------------ numeric helpers
    def inverse_dynamics_np(self, q: Array, qd: Array, qdd: Array) -> Array:
        """``inverse_dynamics`` on samples (N, 11) -> (N, 11), numerically (for tests)."""
        f = self.inverse_dynamics.map(len(q))
        return np.asarray(f(q.T, qd.T, qdd.T)).T

    def mass_matrix_np(self, q: Array) -> Array:
        """``mass_matrix`` on samples (N, 11) -> (N, 11, 11)."""
        return np.stack([np.asarray(self.mass_matrix(qi)) for qi in q])
