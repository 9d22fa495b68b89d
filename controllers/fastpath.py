"""Single-sample versions of the per-step controller maths, for a closed loop at 1 ms steps.

The vectorised model (``model.Biped``), bridge (``bridge.Bridge``), phase variable
(``reference.hip_angle``), table look-ups (``reference.StrideTable``) and underactuated computed
torque (``underactuated.output_computed_torque``) are written for N samples at once. Called on one
sample per physics step they cost ~500 us, while one ``mj_step`` of these robots costs ~6 us
(``biped-mj bench``): almost all of it is the overhead of many small numpy calls. ``FastPath``
and ``FastTable`` do the same maths on one sample (no batch axis) with everything constant
precomputed at construction, and equal the vectorised versions to round-off
(``tests/test_fastpath.py``: 1e-10 relative at random states, both robots, both supports and
phases; measured at most ~6e-13).

Computed torque, as done here
-----------------------------
Let w = [x_b, y_b, theta_toe, theta_1..theta_8] be the base, the toe rotation and the 8 joint
coordinates (``model.JOINT_NAMES`` order). It is a constant linear change of the paper
coordinates: q = T w with T = blockdiag(I_2, A^-1), A = ``Biped.joint_matrix``. Per sample:

1. Write each link's COM Jacobian row and its velocity-product acceleration in complex form,
   x + i y, scaled by sqrt(m_i): a unit vector u(q_k) = (-sin q_k, cos q_k) is i e_k with
   e_k = exp(i q_k), du/dq_k = -e_k, so with C(q) the model's COM term coefficients
   (``model._TermSet``; Robot II's depend linearly on the knee slides s)

       X_J = C(q) diag(e) Q0 T_rows,    X_a = C(q) diag(e) (b * rho) + i g sqrt(m),

   rho_j = qd_k^2 for an angle term (b = -i) and sd qd_k for a slide term (b = -2). Every real
   entry of X_top = [X_J | X_a] (18 x 12: x and y parts of the 9 links) is therefore a fixed
   linear combination of v = s_a * [cos q_j, sin q_j, cos q_j rho_j, sin q_j rho_j, 1]
   (s = [1, slides]): X_top = L v with L (216 rows, ~300 nonzeros) built once, kept sparse.
2. Append the 9 constant rows sqrt(I_i) d(omega_i)/dw to get X (27 x 12); then

       [M_w | h_w] = X_J^T X        (M_w = T^T M T, h_w = T^T (V + G))

   since M = sum m (J_x^T J_x + J_y^T J_y) + sum I (d omega/dq)^2 and V + G = sum J^T m
   (a_0 + g y) (a_0: the COM accelerations at qdd = 0; rotational inertia adds no bias in
   the plane). Per step: a sine and cosine per angle, a sparse product and one matrix product.
3. The passive rows p of M_w wdd + h_w are zero (stance p = {theta_toe}, with the base fixed:
   wdd_base = 0; flight p = {x_b, y_b, theta_toe}); the joint part of wdd is commanded. Stance
   is one scalar division; in flight the base block of M_w is m_total I_2, so the 3x3 system is
   eliminated by hand to one scalar division as well.
4. The joint torques are the actuated rows, M_w[3:] wdd + h_w[3:] (virtual work: the
   generalized forces conjugate to w are [F_x, F_y, toe moment, joint torques], the same
   ``A^-T T_l`` split as ``Biped.joint_torques``), the base force the first two rows.

5. With knee springs (``params.KneeSprings``, ``Biped.spring_joint_torques``) the joint rows
   are the motors' share: gf[3 + j] - tau_s[j], tau_s = -k (theta - theta_rest) on the knee
   rows j of ``JOINT_NAMES`` (knee_s, knee_w), theta = A[1:] q[2:]. The springs act on the
   joints only, so the passive rows, wdd and the base force do not change. With stiffness 0
   this step is skipped: the torques are bit-identical to the robot without springs.

This is the computation of ``underactuated.output_computed_torque`` (E^T (M (E z + qdd_act)
+ h) = 0 in paper coordinates) written in coordinates where the passive directions are unit
vectors.

Compiled
--------
The per-sample maths are ``numba`` kernels (``biped_mj.jit.kernel``) on the constant arrays
gathered in ``DynamicsData``; ``FastPath``'s methods are thin wrappers around them, and the
tracker's own kernel (``controllers.tracker``) calls them directly, so the closed loop runs one
physics step with no Python in it (``biped_mj.sim.rollout``). The kernels are cached on disk: the
first run compiles them (some seconds), later runs load them.

Why not MuJoCo's own M and qfrc_bias
------------------------------------
After ``mj_step1`` MuJoCo holds its mass matrix and ``qfrc_bias`` for the current state, and the
same computed torque follows from M qacc + bias = [0; tau] (+ Jc^T lambda with the toe Jacobian
in stance). The two are the same equations (same rigid bodies, no armature or damping in the
MJCF; a knee spring is the knee joint's ``stiffness``/``springref``, MuJoCo's qfrc_spring, the
same tau_s as step 5). The analytic path is kept because it works in the paper's coordinates,
where the passive directions (toe rotation, base) are unit vectors, and is the model the tests
check against the paper.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from biped_mj.gait.table import StrideTable
from biped_mj.jit import kernel
from biped_mj.robot.bridge import Bridge, joint_permutation
from biped_mj.robot.model import JOINT_NAMES, N_COORD, Biped, _TermSet

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

_N_JOINT_W = 3  # first joint column of w = [x_b, y_b, theta_toe, theta_1..8]
_N_ROWS = 18  # rows of X_top: x and y parts of the 9 link COMs


class DynamicsData(NamedTuple):
    """Constant arrays (and scratch buffers) of the per-sample kernels of one robot."""

    b_inv: Array  # (2, 9, 9): paper q[2:] = b_inv[support] @ qpos[2:]
    perm: IntArray  # (2, 8): MuJoCo joint order of the paper joints, per support
    a_joint: Array  # (8, 9): joint angles theta = a_joint @ q[2:]
    hip_terms: Array  # (n, 4): hip - toe as terms (angle column, c0, slide column or -1, c1)
    com_terms: Array  # (n, 4): whole-body COM - toe, same form
    toe_w_terms: Array  # (n, 4): swing toe - support toe, same form
    lin_ptr: IntArray  # (217,): X_top = L @ v(q, qd), L sparse by rows (CSR): row pointers
    lin_col: IntArray  # column (index into v) of each nonzero of L
    lin_val: Array  # value of each nonzero of L
    col_e: IntArray  # angle column of each unit-vector term
    col_src: IntArray  # first term with the same angle column (its sin and cos are reused)
    col_r: IntArray  # rate column of each bias term
    ks: IntArray  # slide columns (Robot I: none)
    m_rot: Array  # (11, 12): the constant rotational part of [M_w | h_w]
    t: Array  # (11, 11): q = t @ w
    knees: IntArray  # (2,): the knee rows of theta (``JOINT_NAMES``: knee_s, knee_w)
    spring_k: float  # knee spring stiffness (N m/rad, Robot II N/m); 0: no spring
    spring_rest: float  # knee spring rest (rad, Robot II m)
    tau_s: Array  # scratch (2,): the knee springs' torques at the last ``dynamics_k`` state
    v_full: Array  # scratch (len(s_ext) * V0,)
    x_top: Array  # scratch (18, 12)
    rm: Array  # scratch (11, 12)
    w_ext: Array  # scratch (12,): [wdd, 1]
    u0: Array  # scratch (9,)
    rs: Array  # scratch (2, 3)


# --------------------------------------------------------------------------- kernels
@kernel(inline="always")
def point_rel(terms: Array, q: Array, qd: Array, rates: bool) -> tuple[float, float, float, float]:
    """Point minus support toe (dx, dy) in m and its rate (dvx, dvy) in m/s (0 unless
    ``rates``): sum of (c0 + c1 q_s) u(q_k), u = (-sin, cos)."""
    dx = dy = dvx = dvy = 0.0
    for r in range(terms.shape[0]):
        k, c0, s, c1 = int(terms[r, 0]), terms[r, 1], int(terms[r, 2]), terms[r, 3]
        c = c0 + c1 * q[s] if s >= 0 else c0
        sn, cs = math.sin(q[k]), math.cos(q[k])
        dx -= c * sn
        dy += c * cs
        if rates:
            w = qd[k]
            dvx -= c * cs * w
            dvy -= c * sn * w
            if s >= 0:
                v = c1 * qd[s]
                dvx -= v * sn
                dvy += v * cs
    return dx, dy, dvx, dvy


@kernel(inline="always")
def paper_state_k(
    dd: DynamicsData, qpos: Array, qvel: Array, support: int, stance: bool, q: Array, qd: Array
) -> None:
    """Paper q, qd (11,) into ``q``, ``qd`` from MuJoCo qpos, qvel; ``stance`` zeroes the toe
    rates qd[:2]."""
    b = dd.b_inv[support]
    for i in range(9):
        a = 0.0
        av = 0.0
        for j in range(9):
            a += b[i, j] * qpos[2 + j]
            av += b[i, j] * qvel[2 + j]
        q[2 + i] = a
        qd[2 + i] = av
    dx, dy, dvx, dvy = point_rel(dd.hip_terms, q, qd, not stance)
    q[0] = qpos[0] - dx
    q[1] = qpos[1] - dy
    if stance:
        qd[0] = qd[1] = 0.0
    else:
        qd[0] = qvel[0] - dvx
        qd[1] = qvel[1] - dvy


@kernel(inline="always")
def hip_angle_k(dd: DynamicsData, q: Array, qd: Array) -> tuple[float, float]:
    """psi (rad) and psi rate (rad/s) of the toe -> hip line."""
    dx, dy, dvx, dvy = point_rel(dd.hip_terms, q, qd, True)
    return math.atan2(-dx, dy), (-dvx * dy + dx * dvy) / (dx * dx + dy * dy)


@kernel(inline="always")
def dynamics_k(dd: DynamicsData, q: Array, qd: Array) -> Array:
    """[M_w | h_w] (11, 12) at (q, qd) into the scratch ``dd.rm`` (module docstring), and the
    knee springs' torques at q into ``dd.tau_s`` (2,) when there are springs."""
    col_e, col_r, ks = dd.col_e, dd.col_r, dd.ks
    n_e = col_e.size
    n_v0 = 4 * n_e + 1
    v = dd.v_full
    src = dd.col_src
    for j in range(n_e):
        if src[j] == j:
            th = q[col_e[j]]
            cs, sn = math.cos(th), math.sin(th)
        else:
            cs, sn = v[src[j]], v[n_e + src[j]]
        rho = qd[col_e[j]] * qd[col_r[j]]
        v[j] = cs
        v[n_e + j] = sn
        v[2 * n_e + j] = cs * rho
        v[3 * n_e + j] = sn * rho
    v[4 * n_e] = 1.0
    for a in range(ks.size):  # slide-scaled copies: s_ext = [1, slides]
        sa = q[ks[a]]
        for j in range(n_v0):
            v[(a + 1) * n_v0 + j] = sa * v[j]
    ptr, col, val = dd.lin_ptr, dd.lin_col, dd.lin_val
    xt = dd.x_top.reshape(-1)
    for r in range(ptr.size - 1):
        acc = 0.0
        for k in range(ptr[r], ptr[r + 1]):
            acc += val[k] * v[col[k]]
        xt[r] = acc
    x, rm = dd.x_top, dd.rm
    for i in range(N_COORD):  # M_w is symmetric: the upper triangle and the bias column
        for j in range(i, N_COORD + 1):
            acc = dd.m_rot[i, j]
            for k in range(_N_ROWS):
                acc += x[k, i] * x[k, j]
            rm[i, j] = acc
        for j in range(i):
            rm[i, j] = rm[j, i]
    if dd.spring_k != 0.0:  # tau_s = -k (theta - rest) on the knees, theta = A[1:] q[2:]
        for a in range(2):
            row = dd.a_joint[dd.knees[a]]
            th = 0.0
            for j in range(9):
                th += row[j] * q[2 + j]
            dd.tau_s[a] = -dd.spring_k * (th - dd.spring_rest)
    return rm


@kernel(inline="always")
def computed_torque_k(
    dd: DynamicsData, q: Array, qd: Array, p_mat: Array, n_vec: Array, ydd: Array,
    flight: bool, gf: Array,
) -> Array:
    """wdd (11,) that gives the outputs the accelerations ``ydd`` (8,) with the passive rows
    satisfied (stance: base fixed), and the generalized forces M_w wdd + h_w into ``gf``
    (11,), its joint rows gf[3:] the motors' torques (the knee springs' share subtracted,
    module docstring step 5); the outputs' right inverse ``p_mat`` (9, 8) and null vector
    ``n_vec`` (9,). In stance gf[:2] is the force the floor must put on the pinned toe (N, x
    forward, y up)."""
    dynamics_k(dd, q, qd)
    return solve_torque_k(dd, p_mat, n_vec, ydd, flight, gf)


@kernel(inline="always")
def solve_torque_k(
    dd: DynamicsData, p_mat: Array, n_vec: Array, ydd: Array, flight: bool, gf: Array
) -> Array:
    """``computed_torque_k`` on the [M_w | h_w] already in ``dd.rm`` (the same state): for a
    second set of output accelerations at no second cost of the dynamics."""
    rm = dd.rm
    u0 = dd.u0
    for i in range(9):
        a = 0.0
        for j in range(8):
            a += p_mat[i, j] * ydd[j]
        u0[i] = a
    # the passive rows at base acc 0 and z = 0 (r), and per unit z (s)
    r, s = dd.rs[0], dd.rs[1]
    for i in range(3):
        a = rm[i, N_COORD]
        b = 0.0
        for j in range(9):
            a += rm[i, 2 + j] * u0[j]
            b += rm[i, 2 + j] * n_vec[j]
        r[i] = a
        s[i] = b
    w = dd.w_ext
    if flight:
        # rows 0, 1: M_w is the total mass on the base, 0 across, and by symmetry
        # b = M_w[2, :2]; so base = -(r + s z) / m and row 2 gives z
        m00, b0, m11, b1 = rm[0, 0], rm[0, 2], rm[1, 1], rm[1, 2]
        z = (-r[2] + b0 * r[0] / m00 + b1 * r[1] / m11) / (s[2] - b0 * s[0] / m00 - b1 * s[1] / m11)
        w[0] = -(r[0] + s[0] * z) / m00
        w[1] = -(r[1] + s[1] * z) / m11
    else:
        z = -r[2] / s[2]
        w[0] = w[1] = 0.0
    for j in range(9):
        w[2 + j] = u0[j] + z * n_vec[j]
    w[N_COORD] = 1.0
    for i in range(N_COORD):
        a = 0.0
        for j in range(N_COORD + 1):
            a += rm[i, j] * w[j]
        gf[i] = a
    if dd.spring_k != 0.0:  # the motors supply the total less the knee springs' share
        for a in range(2):
            gf[_N_JOINT_W + dd.knees[a]] -= dd.tau_s[a]
    return w[:N_COORD]


# ---------------------------------------------------------------------------- FastPath
class FastPath:
    """Per-sample paper state, phase variable, joint state and computed torque of ``model``.

    Arrays have no sample axis: q, qd (11,) paper coordinates ``[x_b, y_b, q1..q9]``, qpos,
    qvel (11,) MuJoCo coordinates (``bridge`` module), joint vectors (8,). ``support`` is 0
    (left leg is links 1-3) or 1 (right). Inputs are not validated beyond that: this is the
    per-step path, fed by the closed loop's own state. ``data`` holds the kernels' arrays.
    """

    def __init__(self, model: Biped) -> None:
        self.model = model
        bridge = Bridge(model)
        i_hip = model.point_names.index("hip")
        coms = model._coms
        angle, n_a = coms.angle, len(coms.angle)
        ka, ks = coms.pair_angle, coms.pair_slide
        n_p = len(model.masses)
        sm = np.sqrt(model.masses)  # sqrt(kg): rows scaled so that M = X^T X
        c0s = sm[:, None] * coms.coef[:, :n_a]  # (9, A)
        c1s = sm[:, None] * coms.coef[:, n_a:]  # (9, Z)
        # T: q = T w, w = [x_b, y_b, theta_toe, theta]
        t = np.zeros((N_COORD, N_COORD))
        t[0, 0] = t[1, 1] = 1.0
        t[2:, 2:] = np.linalg.inv(model.joint_matrix)
        # unit vectors e_j = exp(i q_k) (j < A: the angles; then one per slide term, at the
        # angle it multiplies) and the rate products rho_j of the bias column
        col_e = np.concatenate([angle, angle[ka]])
        col_r = np.concatenate([angle, ks])
        n_e = len(col_e)
        # X_top = sum_a s_a C_a diag(e) [Q0 | b rho] + X_const, complex x + i y per link row,
        # s = [1, slides]: C_0 = [C0 | C1] (all terms), C_a = C1's column a at its angle
        q0 = np.zeros((n_e, N_COORD), dtype=complex)
        q0[:n_a] = -t[angle]  # an angle moves its terms along du/dq = -e
        q0[n_a:] = 1j * t[ks]  # a slide moves along u = i e
        b = np.concatenate([np.full(n_a, -1j), np.full(len(ks), -2.0 + 0j)])  # bias factors
        c_a = [np.hstack([c0s, c1s])]
        for z in range(len(ks)):
            cz = np.zeros((n_p, n_e))
            cz[:, ka[z]] = c1s[:, z]
            c_a.append(cz)
        x_const = np.zeros((n_p, N_COORD + 1), dtype=complex)
        x_const[:, 0] = sm  # base x
        x_const[:, 1] = 1j * sm  # base y
        x_const[:, N_COORD] = 1j * sm * model.params.g  # gravity, sqrt(kg) m/s^2
        # v = s_a * [cos e_j, sin e_j, cos e_j rho_j, sin e_j rho_j, 1]: X_top is linear in v
        n_v = 4 * n_e + 1
        lin = np.zeros((2, n_p, N_COORD + 1, len(c_a), n_v))
        for a, ca in enumerate(c_a):
            for j in range(n_e):
                for kind, unit in enumerate((1.0, 1j)):  # cos e_j, then sin e_j
                    x = np.zeros((n_p, N_COORD + 1), dtype=complex)
                    x[:, :N_COORD] = np.outer(ca[:, j], unit * q0[j])
                    lin[0, :, :, a, kind * n_e + j] = x.real
                    lin[1, :, :, a, kind * n_e + j] = x.imag
                    xb = ca[:, j] * unit * b[j]
                    lin[0, :, N_COORD, a, (2 + kind) * n_e + j] = xb.real
                    lin[1, :, N_COORD, a, (2 + kind) * n_e + j] = xb.imag
        lin[0, :, :, 0, -1] = x_const.real
        lin[1, :, :, 0, -1] = x_const.imag
        lin = lin.reshape(2 * n_p * (N_COORD + 1), len(c_a) * n_v)
        rows, cols = np.nonzero(lin)  # row-major order: CSR
        # rows sqrt(I_i) d(omega_i)/dw are constant: their share of [M_w | h_w] once
        x_rot = np.zeros((n_p, N_COORD + 1))
        x_rot[:, :N_COORD] = np.sqrt(model.inertias)[:, None] * (model._rot @ t)
        # whole-body COM - toe: the mass-weighted mean of the link COM terms
        mean = (model.masses @ coms.coef) / model.masses.sum()
        points = model._points
        self.data = DynamicsData(
            b_inv=np.ascontiguousarray(np.stack([bridge._b_inv[s] for s in (0, 1)])),
            perm=np.stack([joint_permutation(s) for s in (0, 1)]).astype(np.int64),
            a_joint=np.ascontiguousarray(model.joint_matrix[1:]),
            hip_terms=_point_terms(points, points.coef[i_hip]),
            com_terms=_point_terms(coms, mean),
            toe_w_terms=_point_terms(points, points.coef[model.point_names.index("toe_w")]),
            lin_ptr=np.searchsorted(rows, np.arange(lin.shape[0] + 1)).astype(np.int64),
            lin_col=cols.astype(np.int64),
            lin_val=lin[rows, cols],
            col_e=col_e.astype(np.int64),
            col_src=np.array([list(col_e).index(k) for k in col_e], dtype=np.int64),
            col_r=col_r.astype(np.int64),
            ks=np.asarray(ks, dtype=np.int64),
            m_rot=np.ascontiguousarray(x_rot[:, :N_COORD].T @ x_rot),
            t=t,
            knees=np.array([JOINT_NAMES.index("knee_s"), JOINT_NAMES.index("knee_w")],
                           dtype=np.int64),
            spring_k=float(model.spring_stiffness),
            spring_rest=float(model.spring_rest),
            tau_s=np.zeros(2),
            v_full=np.zeros(len(c_a) * n_v),
            x_top=np.zeros((_N_ROWS, N_COORD + 1)),
            rm=np.zeros((N_COORD, N_COORD + 1)),
            w_ext=np.ones(N_COORD + 1),
            u0=np.zeros(9),
            rs=np.zeros((2, 3)),
        )
        self._cf = np.ascontiguousarray(t[2:, 2:])  # q[2:] = C [theta_toe, theta]
        self._outputs: dict[bytes, tuple[Array, Array]] = {}
        self._output_joint: dict[bytes, Array] = {}

    # ------------------------------------------------------------------- state
    @staticmethod
    def _check_support(support: int) -> int:
        if support not in (0, 1):
            raise ValueError(f"support must be 0 (left) or 1 (right), got {support!r}")
        return int(support)

    def paper_state(
        self, qpos: Array, qvel: Array, support: int, stance: bool
    ) -> tuple[Array, Array]:
        """Paper q, qd (11,) from MuJoCo qpos, qvel (11,) with leg ``support`` (0 left, 1 right)
        as links 1-3: ``Bridge.from_mujoco``; ``stance`` zeroes the toe rates qd[:2]."""
        q, qd = np.empty(N_COORD), np.empty(N_COORD)
        paper_state_k(self.data, np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float),
                      self._check_support(support), bool(stance), q, qd)
        return q, qd

    def hip_angle(self, q: Array, qd: Array) -> tuple[float, float]:
        """psi (rad) and psi rate (rad/s) of the toe -> hip line: ``reference.hip_angle``."""
        return hip_angle_k(self.data, np.asarray(q, dtype=float), np.asarray(qd, dtype=float))

    def com_state(self, q: Array, qd: Array) -> tuple[Array, Array]:
        """Whole-body COM (2,) in m and its velocity (2,) in m/s, paper frame:
        ``Biped.whole_body``."""
        dx, dy, dvx, dvy = point_rel(self.data.com_terms, np.asarray(q, dtype=float),
                                     np.asarray(qd, dtype=float), True)
        return np.array([q[0] + dx, q[1] + dy]), np.array([qd[0] + dvx, qd[1] + dvy])

    def joint_state(self, q: Array, qd: Array) -> tuple[Array, Array]:
        """Joint coordinates theta and rates (8,) each, ``JOINT_NAMES`` order:
        ``Biped.joint_angles`` and its rate."""
        a = self.data.a_joint
        return a @ q[2:], a @ qd[2:]

    def joints_to_mujoco(self, t_joint: Array, support: int) -> Array:
        """Paper joint order (..., 8) -> MuJoCo joint order: ``Bridge.joints_to_mujoco``."""
        return t_joint[..., self.data.perm[self._check_support(support)]]

    # ---------------------------------------------------------------- dynamics
    def dynamics_w(self, q: Array, qd: Array) -> tuple[Array, Array]:
        """M_w (11, 11) and bias h_w (11,) in w = [x_b, y_b, theta_toe, theta_1..8]:
        T^T M(q) T and T^T (V + G), with M and V + G those of ``Biped`` in flight.

        One product X_J^T X of the mass-scaled Jacobian and bias rows (module docstring).
        """
        r = dynamics_k(self.data, np.asarray(q, dtype=float), np.asarray(qd, dtype=float)).copy()
        return r[:, :N_COORD], r[:, N_COORD]

    def output_basis(self, outputs: Array) -> tuple[Array, Array]:
        """For outputs y = H q[2:] (H (8, 9)), cached per H: P (9, 8) and n (9,) such that
        every w[2:] with y_dd = G w[2:] (G = H C) is P y_dd + z n (a right inverse and the
        null vector of G)."""
        key = np.ascontiguousarray(outputs, dtype=float).tobytes()
        got = self._outputs.get(key)
        if got is None:
            h = np.asarray(outputs, dtype=float)
            if h.shape != (8, 9):
                raise ValueError(f"outputs must be an (8, 9) matrix of q1..q9, got {h.shape}")
            u, sv, vt = np.linalg.svd(h @ self._cf)
            if sv[-1] <= 1e-9 * sv[0]:
                raise ValueError("outputs must be 8 independent combinations of q1..q9")
            got = (np.ascontiguousarray((vt[:8].T / sv) @ u.T), np.ascontiguousarray(vt[8]))
            self._outputs[key] = got
        return got

    def output_computed_torque(
        self, q: Array, qd: Array, outputs: Array, ydd: Array, flight: bool
    ) -> tuple[Array, Array]:
        """Joint torques (8,) that give the outputs y = ``outputs`` @ q[2:] (8, 9) the
        accelerations ``ydd`` (8,), and the resulting paper qdd (11,):
        ``underactuated.output_computed_torque`` (with knee springs, the motors' torques)."""
        p_mat, n_vec = self.output_basis(outputs)
        gf = np.empty(N_COORD)
        wdd = computed_torque_k(self.data, np.asarray(q, dtype=float),
                                np.asarray(qd, dtype=float), p_mat, n_vec,
                                np.asarray(ydd, dtype=float), bool(flight), gf)
        return gf[_N_JOINT_W:], self.data.t @ wdd  # a new array, not the scratch

    def output_to_joint_matrix(self, outputs: Array) -> Array:
        """K (8, 8): the joint change K dy that changes the outputs by dy with the toe rotation
        held, ``A[1:] [A[0]; H]^-1 [0; dy]``, cached per H."""
        key = np.ascontiguousarray(outputs, dtype=float).tobytes()
        k = self._output_joint.get(key)
        if k is None:
            a = self.model.joint_matrix
            k = np.ascontiguousarray(a[1:] @ np.linalg.inv(np.vstack([a[:1], outputs]))[:, 1:])
            self._output_joint[key] = k
        return k

    def output_to_joint(self, outputs: Array, dy: Array) -> Array:
        """Joint change (8,) that changes the outputs by ``dy`` (8,): ``output_to_joint_matrix``."""
        return self.output_to_joint_matrix(outputs) @ dy


def _point_terms(terms: _TermSet, row: Array) -> Array:
    """A point given by its coefficient ``row`` (A + Z,) on a ``model._TermSet``'s columns, as
    rows (angle column, c0, slide column or -1, c1) (n, 4): point - base = sum (c0 + c1 q_slide)
    u(q_angle)."""
    angle = terms.angle
    n_a = len(angle)
    out = []
    for j, k in enumerate(angle):
        c0 = float(row[j])
        slide, c1 = -1, 0.0
        for z, (s, ka) in enumerate(zip(terms.pair_slide, terms.pair_angle, strict=True)):
            if ka == j and row[n_a + z] != 0.0:
                if slide >= 0:
                    raise ValueError(f"angle column {k} is paired with two slides")
                slide, c1 = int(s), float(row[n_a + z])
        if c0 != 0.0 or c1 != 0.0:
            out.append((float(k), c0, float(slide), c1))
    return np.array(out, dtype=float).reshape(-1, 4)


class TableData(NamedTuple):
    """``StrideTable``'s arrays for the per-step look-ups."""

    neg_psi: Array  # (k,): -psi over stance, increasing
    tau_grid: Array  # (k,): stance time of each sample, s
    psi: Array  # (n,): psi over the stride, rad
    dtau: float  # s


@kernel(inline="always")
def tau_of_psi_k(td: TableData, psi: float) -> float:
    """Stance time of the reference hip angle ``psi``: ``StrideTable.tau_of_psi`` (linear
    interpolation of tau over -psi, clamped at the ends, as ``np.interp``; by bisection)."""
    x, xp, fp = -psi, td.neg_psi, td.tau_grid
    n = xp.size
    if x <= xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    return fp[lo] + (x - xp[lo]) * (fp[hi] - fp[lo]) / (xp[hi] - xp[lo])


@kernel(inline="always")
def dpsi_dtau_k(td: TableData, tau: float) -> float:
    """Slope of the reference hip angle in stance (rad/s): ``StrideTable.dpsi_dtau``."""
    i = min(max(int(tau / td.dtau), 0), td.neg_psi.size - 2)
    return (td.psi[i + 1] - td.psi[i]) / td.dtau


class FastTable:
    """``reference.StrideTable``'s per-step look-ups on precomputed arrays, same arithmetic."""

    def __init__(self, table: StrideTable) -> None:
        self.table = table
        self.dtau, self.stance, self.stride = table.dtau, table.stance, table.stride
        k = int(round(table.stance / table.dtau)) + 1
        self.data = TableData(
            neg_psi=np.ascontiguousarray(-table.psi[:k]),
            tau_grid=np.linspace(0.0, (k - 1) * table.dtau, k),
            psi=np.ascontiguousarray(table.psi, dtype=float),
            dtau=float(table.dtau),
        )

    def tau_of_psi(self, psi: float) -> float:
        """Stance time of the reference hip angle ``psi``: ``StrideTable.tau_of_psi``."""
        return float(tau_of_psi_k(self.data, float(psi)))

    def dpsi_dtau(self, tau: float) -> float:
        """Slope of the reference hip angle in stance (rad/s): ``StrideTable.dpsi_dtau``."""
        return float(dpsi_dtau_k(self.data, float(tau)))
