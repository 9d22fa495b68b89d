"""One running stride of a shape-driven biped, integrated from physics (the zero dynamics).

A stride is stance [0, T_s] on the toe of leg 1-3 followed by flight [T_s, T]. The *shape* is
the 8 actuated joint coordinates theta (``model.JOINT_NAMES``): the six leg joints are a
periodic quintic spline over the cycle whose second stride is the first with the legs swapped, so
theta(t + T) = P theta(t) by construction; the arms follow the thighs (Eqs 13-14), i.e.
shoulder_8 = hip_w and shoulder_9 = hip_s. What the actuators cannot set is integrated:

- stance: the rotation theta_toe = -q1 about the fixed toe, from the toe row of the equations of
  motion (zero moment at a point contact);
- flight: the base (x_b, y_b) and theta_toe together, from the three unactuated rows (no
  external force or moment: the COM is ballistic and the angular momentum constant).

So the toe moment in stance and the force and moment "from nowhere" in flight are zero by
construction, to the integrator's accuracy (RK4). What remains for an optimiser is to make the
stride periodic and the swing toe land at the right place with zero velocity.

Everything is vectorised over a batch B of parameter vectors (for finite-difference Jacobians).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import make_interp_spline

from biped_mj.params import PARAMS, Params
from biped_mj.robot.model import N_COORD, Biped
from biped_mj.robot.underactuated import passive_accelerations

Array = NDArray[np.float64]

N_LEG_JOINTS = 6  # ankle_s, knee_s, hip_s, hip_w, knee_w, ankle_w
SWAP = np.array([5, 4, 3, 2, 1, 0])  # leg joints of the next stride (support <-> swing)


def _periodic_basis(n_knots: int, period: float, times: Array) -> tuple[Array, Array, Array]:
    """Cardinal periodic quintic-spline basis: value, 1st and 2nd derivative, (n_t, n_knots).

    Quintic, not cubic: the shape's third derivative is then continuous, so the integrated
    motion is smooth enough for the gait file's cubic splines through dense breakpoints to
    reproduce its accelerations (a cubic shape's jumps in the third derivative at the knots
    leave toe-moment residuals of tens of N m near each knot after re-interpolation).
    """
    tk = np.arange(n_knots + 1) * period / n_knots
    eye = np.vstack([np.eye(n_knots), np.eye(n_knots)[:1]])
    sp = make_interp_spline(tk, eye, k=5, bc_type="periodic")
    tt = np.mod(times, period)
    return sp(tt), sp(tt, 1), sp(tt, 2)


@dataclass
class StrideResult:
    """A batch of integrated strides on the grid ``t`` (n_t,); arrays (B, n_t, ...)."""

    t: Array  # s, (n_t,)
    phase: Array  # (n_t,) 0 stance, 1 flight
    q: Array  # (B, n_t, 11) paper coordinates, labels of this stride
    qd: Array
    qdd: Array


class StrideShooter:
    """Integrates a stride of ``robot`` from shape knots and the initial toe rotation.

    Parameter vector x (n_param,) = [knots (n_knots, 6) row-major, theta_toe(0), dtheta_toe(0)]:
    the six leg-joint values at t_k = k T / n_knots, k < n_knots, over the first stride of the
    cycle, and the passive state at touchdown.
    """

    def __init__(
        self, robot: str, n_knots: int = 8, dt: float = 0.002, params: Params = PARAMS
    ) -> None:
        self.model = Biped(robot, params)
        self.robot = robot
        run = params.run
        self.stance, self.flight, self.stride = run.stance, run.flight, run.stride
        self.speed = run.speed
        self.n_knots = n_knots
        self.n_param = n_knots * N_LEG_JOINTS + 2
        # integration grid: n_s steps in stance, n_f in flight, both of (nearly) dt
        self.n_s = int(np.ceil(self.stance / dt))
        self.n_f = int(np.ceil(self.flight / dt))
        self.h_s, self.h_f = self.stance / self.n_s, self.flight / self.n_f
        half_s = np.arange(2 * self.n_s + 1) * self.h_s / 2
        half_f = self.stance + np.arange(2 * self.n_f + 1) * self.h_f / 2
        self.t_half = np.concatenate([half_s, half_f])  # RK4 stage times, stance then flight
        self.t = np.concatenate([half_s[::2], half_f[2::2]])  # grid, n_s + n_f + 1 points
        self.phase = np.r_[np.zeros(self.n_s), np.ones(self.n_f + 1)].astype(int)
        self.phase[self.n_s] = 0  # lift-off instant belongs to stance's end
        # shape basis on the two-stride cycle: knots 0..2K-1, second half is the swap
        basis = _periodic_basis(2 * n_knots, 2 * self.stride, self.t_half)
        self._shape = [self._shape_operator(b) for b in basis]  # (n_half, 8, n_knots*6)
        # absolute angles from [theta_toe, theta_joints]
        self.c_full = np.linalg.inv(self.model.joint_matrix)  # q[2:] = C @ [toe, joints]
        self.r_toe = self.c_full[:, 0]

    def _shape_operator(self, b: Array) -> Array:
        """Linear map from the knot vector (K*6,) to the 8 joint values at each time."""
        k = self.n_knots
        op = np.zeros((len(b), 8, k, N_LEG_JOINTS))
        for c in range(N_LEG_JOINTS):
            op[:, c, :, c] += b[:, :k]  # first stride: the knots themselves
            op[:, c, :, SWAP[c]] += b[:, k:]  # second stride: the swapped knots
        op[:, 6] = op[:, 3]  # shoulder_8 = hip_w (Eq 13/14: q8 = q4)
        op[:, 7] = op[:, 2]  # shoulder_9 = hip_s (Robot I q9 = q3; Robot II q9 = q2)
        return op.reshape(len(b), 8, k * N_LEG_JOINTS)

    def shape(self, x: Array, deriv: int = 0) -> Array:
        """Joint values (deriv 0), rates (1) or accelerations (2) at the RK4 stage times,
        (B, n_half, 8)."""
        knots = np.atleast_2d(x)[:, : self.n_knots * N_LEG_JOINTS]
        return np.einsum("tjk,bk->btj", self._shape[deriv], knots)

    # -------------------------------------------------------------------- dynamics
    def _assemble(self, base: Array, toe: Array, joints: Array) -> Array:
        """Paper 11-vectors from base (B, 2), theta_toe (B,), joints (B, 8)."""
        out = np.empty((len(toe), N_COORD))
        out[:, :2] = base
        out[:, 2:] = np.column_stack([toe, joints]) @ self.c_full.T
        return out

    def _passive_acc(self, q: Array, qd: Array, qdd_act: Array, flight: bool) -> Array:
        return passive_accelerations(self.model, q, qd, qdd_act, flight)

    def integrate(self, x: Array) -> StrideResult:
        """Integrate the batch of parameter vectors ``x`` (B, n_param) over one stride."""
        x = np.atleast_2d(x)
        bsz = len(x)
        th, thd, thdd = (self.shape(x, d) for d in range(3))
        n_grid = len(self.t)
        q = np.zeros((bsz, n_grid, N_COORD))
        qd = np.zeros_like(q)
        qdd = np.zeros_like(q)
        # stance state: s = [theta_toe, dtheta_toe]; flight: [x_b, y_b, toe, rates...]
        toe, toe_d = x[:, -2].copy(), x[:, -1].copy()
        zeros2 = np.zeros((bsz, 2))

        def stance_f(i: int, toe: Array, toe_d: Array) -> tuple[Array, Array]:
            qq = self._assemble(zeros2, toe, th[:, i])
            qqd = self._assemble(zeros2, toe_d, thd[:, i])
            qact = self._assemble(zeros2, np.zeros(bsz), thdd[:, i])
            return toe_d, self._passive_acc(qq, qqd, qact, flight=False)[:, 0]

        def record(g: int, i: int, base, toe, base_d, toe_d, base_dd, toe_dd) -> None:
            q[:, g] = self._assemble(base, toe, th[:, i])
            qd[:, g] = self._assemble(base_d, toe_d, thd[:, i])
            qdd[:, g] = self._assemble(base_dd, toe_dd, thdd[:, i])

        h = self.h_s
        for k in range(self.n_s):
            i = 2 * k
            k1v, k1a = stance_f(i, toe, toe_d)
            record(k, i, zeros2, toe, zeros2, toe_d, zeros2, k1a)
            k2v, k2a = stance_f(i + 1, toe + h / 2 * k1v, toe_d + h / 2 * k1a)
            k3v, k3a = stance_f(i + 1, toe + h / 2 * k2v, toe_d + h / 2 * k2a)
            k4v, k4a = stance_f(i + 2, toe + h * k3v, toe_d + h * k3a)
            toe = toe + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            toe_d = toe_d + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
        i0 = 2 * self.n_s  # lift-off: stage index of t = T_s in the stance block
        _, acc = stance_f(i0, toe, toe_d)
        record(self.n_s, i0, zeros2, toe, zeros2, toe_d, zeros2, acc)

        # flight: state y = [x_b, y_b, toe], yd
        y = np.column_stack([zeros2, toe])
        yd = np.column_stack([zeros2, toe_d])
        off = 2 * self.n_s + 1  # stage index of t = T_s in the flight block

        def flight_f(j: int, y: Array, yd: Array) -> tuple[Array, Array]:
            qq = self._assemble(y[:, :2], y[:, 2], th[:, j])
            qqd = self._assemble(yd[:, :2], yd[:, 2], thd[:, j])
            qact = self._assemble(zeros2, np.zeros(bsz), thdd[:, j])
            return yd, self._passive_acc(qq, qqd, qact, flight=True)

        h = self.h_f
        for k in range(self.n_f):
            j, jm, je = off + 2 * k, off + 2 * k + 1, off + 2 * k + 2
            k1v, k1a = flight_f(j, y, yd)
            if k:
                record(self.n_s + k, j, y[:, :2], y[:, 2], yd[:, :2], yd[:, 2],
                       k1a[:, :2], k1a[:, 2])
            k2v, k2a = flight_f(jm, y + h / 2 * k1v, yd + h / 2 * k1a)
            k3v, k3a = flight_f(jm, y + h / 2 * k2v, yd + h / 2 * k2a)
            k4v, k4a = flight_f(je, y + h * k3v, yd + h * k3a)
            y = y + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            yd = yd + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
        jl = off + 2 * self.n_f
        _, acc = flight_f(jl, y, yd)
        record(n_grid - 1, jl, y[:, :2], y[:, 2], yd[:, :2], yd[:, 2], acc[:, :2], acc[:, 2])
        return StrideResult(self.t, self.phase, q, qd, qdd)
