"""Single-sample versions of the per-step controller maths, for a closed loop at 1 ms steps.

The vectorised model (``model.Biped``), bridge (``bridge.Bridge``), phase variable
(``reference.hip_angle``), table look-ups (``reference.StrideTable``) and underactuated computed
torque (``underactuated.computed_torque``) are written for N samples at once. Called on one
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
   (s = [1, slides]): X_top = L v with L (216 x 36 for Robot I, 216 x 45 for II) built once.
2. Append the 9 constant rows sqrt(I_i) d(omega_i)/dw to get X (27 x 12); then

       [M_w | h_w] = X_J^T X        (M_w = T^T M T, h_w = T^T (V + G))

   since M = sum m (J_x^T J_x + J_y^T J_y) + sum I (d omega/dq)^2 and V + G = sum J^T m
   (a_0 + g y) (a_0: the COM accelerations at qdd = 0; rotational inertia adds no bias in
   the plane). Per step this is two trig calls, one matrix-vector and one matrix product.
3. The passive rows p of M_w wdd + h_w are zero (stance p = {theta_toe}, with the base fixed:
   wdd_base = 0; flight p = {x_b, y_b, theta_toe}); the joint part of wdd is commanded. Stance
   is one scalar division; in flight the base block of M_w is m_total I_2, so the 3x3 system is
   eliminated by hand to one scalar division as well.
4. The joint torques are the actuated rows, M_w[3:] wdd + h_w[3:] (virtual work: the
   generalized forces conjugate to w are [F_x, F_y, toe moment, joint torques], the same
   ``A^-T T_l`` split as ``Biped.joint_torques``), the base force the first two rows.

This is the computation of ``underactuated.computed_torque`` (E^T (M (E z + qdd_act) + h) = 0 in
paper coordinates) written in coordinates where the passive directions are unit vectors.

Why not MuJoCo's own M and qfrc_bias
------------------------------------
After ``mj_step1`` MuJoCo holds its mass matrix (``mj_fullM``) and ``qfrc_bias`` for the current
state, and in MuJoCo's coordinates [x_hip, z_hip, pitch, 8 joints] the joint coordinates are the
actuated ones. The same computed torque follows from M qacc + bias = [0; tau] (+ Jc^T lambda
with the toe Jacobian Jc and Jc qacc + Jc_dot qvel = 0 in stance). The two are the same equations
(same rigid bodies, no armature, damping or springs in the MJCF; the bias does not depend on the
toe's translational rate, by Galilean invariance, so the tracker's zeroing of the stance toe
rate changes nothing). ``mj_fullM``, ``mj_jac`` and ``mj_jacDot`` of the toe take ~0.5 us each,
against ~8 us for steps 1-2 here, so that route would save ~6 us per step; but it needs the
MjData after ``mj_step1``, which the controller interface (``control(t, qpos, qvel, ...)``) does
not pass, so the analytic path is the one implementation.

Decimation (an option, not the default)
---------------------------------------
The closed loop calls the controller at every 1 ms physics step. Holding each command for k
steps (compute the control, ``mj_step1``/``mj_step2`` as now, then ``mujoco.mj_step(m, d,
nstep=k - 1)`` with the same ``ctrl``) divides the Python cost per physics step by k; MuJoCo's
own stepping is unchanged. The PD loop then runs at 1/k kHz with a zero-order hold, which
changes the closed-loop dynamics (a hold of k steps is a delay of about k/2 steps: a phase lag
of 0.06 rad at ``omega`` = 30 rad/s and k = 4 ms), and the per-step log holds every k-th
step unless the run logs inside the hold. The project keeps k = 1, the 1 kHz controller the
tests check.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from biped_mj.bridge import Bridge, joint_permutation
from biped_mj.model import N_COORD, Biped, _TermSet
from biped_mj.reference import StrideTable

Array = NDArray[np.float64]

_N_JOINT_W = 3  # first joint column of w = [x_b, y_b, theta_toe, theta_1..8]


class FastPath:
    """Per-sample paper state, phase variable, joint state and computed torque of ``model``.

    Arrays have no sample axis: q, qd (11,) paper coordinates ``[x_b, y_b, q1..q9]``, qpos,
    qvel (11,) MuJoCo coordinates (``bridge`` module), joint vectors (8,). ``support`` is 0
    (left leg is links 1-3) or 1 (right). Inputs are not validated beyond that: this is the
    per-step path, fed by the closed loop's own state.
    """

    def __init__(self, model: Biped) -> None:
        self.model = model
        bridge = Bridge(model)
        self._b_inv = {s: np.ascontiguousarray(bridge._b_inv[s]) for s in (0, 1)}
        self._perm = {s: joint_permutation(s) for s in (0, 1)}
        self._a_joint = np.ascontiguousarray(model.joint_matrix[1:])  # (8, 9): theta = A q[2:]
        # hip relative to the support toe: sum over terms (c0 + c1 q_s) u(q_k), as Python floats
        pts = model._points
        i_hip = model.point_names.index("hip")
        self._hip_terms = _point_terms(pts, i_hip)
        # COM term set (P = 9 links): COM - base = C(q) @ u, C = C0 + slides scattered on the
        # columns of their angles (Robot I has no slides)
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
        self._t = t
        # unit vectors e_j = exp(i q_k) (j < A: the angles; then one per slide term, at the
        # angle it multiplies) and the rate products rho_j of the bias column
        self._col_e = np.concatenate([angle, angle[ka]])
        self._col_r = np.concatenate([angle, ks])
        n_e = len(self._col_e)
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
        self._keep = np.flatnonzero(np.abs(lin).max(axis=0) > 0.0)
        self._lin = np.ascontiguousarray(lin[:, self._keep])  # (216, kept v)
        self._ks = ks.copy()
        self._has_slides = len(ks) > 0
        self._s_ext = np.ones(len(c_a))  # [1, slides]
        self._one = np.ones(1)
        # X (27, 12) real: rows 0-17 the mass-scaled COM Jacobians in w (x rows, y rows) with
        # the mass-scaled COM accelerations at wdd = 0 plus gravity in the last column; rows
        # 18-26 sqrt(I_i) d(omega_i)/dw (constant)
        self._x = np.zeros((3 * n_p, N_COORD + 1))
        self._x[2 * n_p :, :N_COORD] = np.sqrt(model.inertias)[:, None] * (model._rot @ t)
        self._x_top = self._x[: 2 * n_p].reshape(-1)
        if not np.shares_memory(self._x_top, self._x):
            raise RuntimeError("X buffer view expected")
        self._x_w = self._x[:, :N_COORD]
        self._cf = np.ascontiguousarray(t[2:, 2:])  # q[2:] = C [theta_toe, theta]
        self._w_ext = np.ones(N_COORD + 1)  # [wdd, 1]
        self._outputs: dict[bytes, tuple[Array, Array, Array]] = {}
        self._output_joint: dict[bytes, Array] = {}

    # ------------------------------------------------------------------- state
    def _hip_rel(self, q: list[float], qd: list[float] | None) -> tuple[float, ...]:
        """Hip minus support toe (dx, dy) in m and its rate (dvx, dvy) in m/s (0 if no qd)."""
        dx = dy = dvx = dvy = 0.0
        for k, c0, s, c1 in self._hip_terms:
            c = c0 + c1 * q[s] if s >= 0 else c0
            sn, cs = math.sin(q[k]), math.cos(q[k])
            dx -= c * sn
            dy += c * cs
            if qd is not None:
                w = qd[k]
                dvx -= c * cs * w
                dvy -= c * sn * w
                if s >= 0:
                    v = c1 * qd[s]
                    dvx -= v * sn
                    dvy += v * cs
        return dx, dy, dvx, dvy

    def paper_state(
        self, qpos: Array, qvel: Array, support: int, stance: bool
    ) -> tuple[Array, Array]:
        """Paper q, qd (11,) from MuJoCo qpos, qvel (11,) with leg ``support`` (0 left, 1 right)
        as links 1-3: ``Bridge.from_mujoco``; ``stance`` zeroes the toe rates qd[:2]."""
        try:
            b_inv = self._b_inv[support]
        except KeyError:
            raise ValueError(f"support must be 0 (left) or 1 (right), got {support!r}") from None
        q = np.empty(N_COORD)
        qd = np.empty(N_COORD)
        q[2:] = b_inv @ qpos[2:]
        qd[2:] = b_inv @ qvel[2:]
        dx, dy, dvx, dvy = self._hip_rel(q.tolist(), None if stance else qd.tolist())
        q[0] = qpos[0] - dx
        q[1] = qpos[1] - dy
        if stance:
            qd[0] = qd[1] = 0.0
        else:
            qd[0] = qvel[0] - dvx
            qd[1] = qvel[1] - dvy
        return q, qd

    def hip_angle(self, q: Array, qd: Array) -> tuple[float, float]:
        """psi (rad) and psi rate (rad/s) of the toe -> hip line: ``reference.hip_angle``."""
        dx, dy, dvx, dvy = self._hip_rel(q.tolist(), qd.tolist())
        return math.atan2(-dx, dy), (-dvx * dy + dx * dvy) / (dx * dx + dy * dy)

    def joint_state(self, q: Array, qd: Array) -> tuple[Array, Array]:
        """Joint coordinates theta and rates (8,) each, ``JOINT_NAMES`` order:
        ``Biped.joint_angles`` and its rate."""
        a = self._a_joint
        return a @ q[2:], a @ qd[2:]

    def joints_to_mujoco(self, t_joint: Array, support: int) -> Array:
        """Paper joint order (..., 8) -> MuJoCo joint order: ``Bridge.joints_to_mujoco``."""
        try:
            perm = self._perm[support]
        except KeyError:
            raise ValueError(f"support must be 0 (left) or 1 (right), got {support!r}") from None
        return t_joint[..., perm]

    # ---------------------------------------------------------------- dynamics
    def _dynamics(self, q: Array, qd: Array) -> Array:
        """[M_w | h_w] (11, 12) at (q, qd); see ``dynamics_w``."""
        th = q[self._col_e]
        cs, sn = np.cos(th), np.sin(th)
        rho = qd[self._col_e] * qd[self._col_r]
        v = np.concatenate([cs, sn, cs * rho, sn * rho, self._one])
        if self._has_slides:
            s_ext = self._s_ext
            s_ext[1:] = q[self._ks]
            v = (s_ext[:, None] * v).ravel()[self._keep]
        np.matmul(self._lin, v, out=self._x_top)
        return self._x_w.T @ self._x

    def dynamics_w(self, q: Array, qd: Array) -> tuple[Array, Array]:
        """M_w (11, 11) and bias h_w (11,) in w = [x_b, y_b, theta_toe, theta_1..8]:
        T^T M(q) T and T^T (V + G), with M and V + G those of ``Biped`` in flight.

        One product X_J^T X of the mass-scaled Jacobian and bias rows (module docstring).
        """
        r = self._dynamics(q, qd)
        return r[:, :N_COORD], r[:, N_COORD]

    def _output_basis(self, outputs: Array) -> tuple[Array, Array, Array]:
        """For outputs y = H q[2:] (H (8, 9)), cached per H: P (9, 8) and n (9,) such that
        every w[2:] with y_dd = G w[2:] (G = H C) is P y_dd + z n (a right inverse and the
        null vector of G), and a work array [[0, 0, P y_dd, 1], [0, 0, n, 0]]^T (12, 2)."""
        key = outputs.tobytes()
        got = self._outputs.get(key)
        if got is None:
            h = np.asarray(outputs, dtype=float)
            if h.shape != (8, 9):
                raise ValueError(f"outputs must be an (8, 9) matrix of q1..q9, got {h.shape}")
            u, sv, vt = np.linalg.svd(h @ self._cf)
            if sv[-1] <= 1e-9 * sv[0]:
                raise ValueError("outputs must be 8 independent combinations of q1..q9")
            pair = np.zeros((N_COORD + 1, 2))
            pair[N_COORD, 0] = 1.0
            pair[2:N_COORD, 1] = vt[8]
            got = (np.ascontiguousarray((vt[:8].T / sv) @ u.T), np.ascontiguousarray(vt[8]), pair)
            self._outputs[key] = got
        return got

    def _solve(
        self, q: Array, qd: Array, outputs: Array, ydd: Array, flight: bool
    ) -> tuple[Array, Array]:
        """wdd (11,) giving the outputs the accelerations ``ydd`` with the passive rows
        satisfied (stance: base fixed), and the generalized forces M_w wdd + h_w (11,)."""
        p_mat, n_vec, pair = self._output_basis(outputs)
        rm = self._dynamics(q, qd)
        u0 = p_mat @ ydd
        pair[2:N_COORD, 0] = u0
        # the passive rows at base acc 0 and z = 0 (r), and per unit z (s)
        (r0, s0), (r1, s1), (r2, s2) = (rm[:_N_JOINT_W] @ pair).tolist()
        w = self._w_ext
        if flight:
            # rows 0, 1: M_w is the total mass on the base, 0 across (m01), and by symmetry
            # b = M_w[2, :2]; so base = -(r + s z) / m and row 2 gives z
            (m00, _, b0), (_, m11, b1) = rm[:2, :3].tolist()
            z = (-r2 + b0 * r0 / m00 + b1 * r1 / m11) / (s2 - b0 * s0 / m00 - b1 * s1 / m11)
            w[0] = -(r0 + s0 * z) / m00
            w[1] = -(r1 + s1 * z) / m11
        else:
            z = -r2 / s2
            w[0] = w[1] = 0.0
        w[2:N_COORD] = u0 + z * n_vec
        return w[:N_COORD].copy(), rm @ w

    def output_computed_torque(
        self, q: Array, qd: Array, outputs: Array, ydd: Array, flight: bool
    ) -> tuple[Array, Array]:
        """Joint torques (8,) that give the outputs y = ``outputs`` @ q[2:] (8, 9) the
        accelerations ``ydd`` (8,), and the resulting paper qdd (11,):
        ``underactuated.output_computed_torque``."""
        wdd, gf = self._solve(q, qd, outputs, ydd, flight)
        return gf[_N_JOINT_W:], self._t @ wdd

    def output_to_joint(self, outputs: Array, dy: Array) -> Array:
        """Joint change (8,) that changes the outputs by ``dy`` (8,) with the toe rotation
        held: ``A[1:] [A[0]; H]^-1 [0; dy]`` with the matrix precomputed per H."""
        key = outputs.tobytes()
        k = self._output_joint.get(key)
        if k is None:
            a = self.model.joint_matrix
            k = a[1:] @ np.linalg.inv(np.vstack([a[:1], outputs]))[:, 1:]
            self._output_joint[key] = k
        return k @ dy


def _point_terms(terms: _TermSet, i: int) -> tuple[tuple[int, float, int, float], ...]:
    """Point ``i`` of a ``model._TermSet`` as terms (angle column, c0, slide column or -1, c1):
    point - base = sum (c0 + c1 q_slide) u(q_angle)."""
    angle, coef = terms.angle, terms.coef
    n_a = len(angle)
    out = []
    for j, k in enumerate(angle):
        c0 = float(coef[i, j])
        slide, c1 = -1, 0.0
        for z, (s, ka) in enumerate(zip(terms.pair_slide, terms.pair_angle, strict=True)):
            if ka == j and coef[i, n_a + z] != 0.0:
                slide, c1 = int(s), float(coef[i, n_a + z])
        if c0 != 0.0 or c1 != 0.0:
            out.append((int(k), c0, slide, c1))
    return tuple(out)


class FastTable:
    """``reference.StrideTable``'s per-step look-ups on precomputed arrays, same arithmetic."""

    def __init__(self, table: StrideTable) -> None:
        self.table = table
        self.dtau, self.stance, self.stride = table.dtau, table.stance, table.stride
        k = int(round(table.stance / table.dtau)) + 1
        self._neg_psi = np.ascontiguousarray(-table.psi[:k])  # increasing in stance
        self._tau_grid = np.linspace(0.0, (k - 1) * table.dtau, k)
        self._k_slope = k - 2  # last interval of dpsi_dtau
        self._psi = table.psi.tolist()

    def tau_of_psi(self, psi: float) -> float:
        """Stance time of the reference hip angle ``psi``: ``StrideTable.tau_of_psi``."""
        return float(np.interp(-psi, self._neg_psi, self._tau_grid))

    def dpsi_dtau(self, tau: float) -> float:
        """Slope of the reference hip angle in stance (rad/s): ``StrideTable.dpsi_dtau``."""
        i = min(max(int(tau / self.dtau), 0), self._k_slope)
        return (self._psi[i + 1] - self._psi[i]) / self.dtau
