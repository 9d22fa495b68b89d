"""A running gait as an exact hybrid periodic orbit of the analytic model.

The collocated stride (``collocation.Stride``) meets the equations of motion at its collocation
points only; between them its accelerations are the Hermite-Simpson interpolant's, not the
dynamics' (toe moments of about 1 N m on a fine grid, docs/design.md, section 4). Here the
stride is made a true solution:

- the input is the six leg-joint torques ``tau(t)`` (``model.JOINT_NAMES[:6]``; N m, N for
  Robot II's knee slides), per phase a not-a-knot cubic spline in time through knots
  (``OrbitData``; from the collocation: the torques at its collocation points);
- the motion is the integral of the analytic model (``casadi_model.CasadiBiped``, the
  project's equations of motion) in the reduced coordinates ``q_r = [x_b, y_b, q1..q7]``
  (arms slaved to the thighs, Eqs 13, 14: the shoulder torques are whatever keeps them so):
  stance [0, T_s] with the toe pinned at the origin (the ground force [F_t, F_n] is what the
  pin takes), flight [T_s, T] free (no external force). Per phase, with q = Z q_r and the
  unknowns u the free accelerations a, the two shoulder torques and, in stance, F::

      M(q) Z a + h(q, qd) = B_leg tau + B_sh tau_sh + E F          (11 rows, square)

  (h = Coriolis, centripetal and gravity, B = the joint torques' generalized forces A^T);
- lift-off at T_s (the stance end state is the flight's first, base at rest), touchdown at
  T = T_s + T_f, the rigid impact (``collocation.impact_map``) and the leg swap
  (``casadi_model.swap_matrix``).

``polish`` solves, by multiple shooting, for the states at every torque knot (7 + 7 in
stance, 9 + 9 in flight) and a correction of the torques, per joint one cubic polynomial over
the stride (added to the knots: a not-a-knot spline reproduces a cubic exactly, so the spline
of the corrected knots is the spline plus the cubic), by Gauss-Newton with minimum-norm steps
(scaled ``POLISH_SCALES``): the flow from each knot meets the next knot's state, the flight
starts from the stance's end with the base at rest, and the 20 conditions

- periodicity through impact and swap: the post-impact angles and rates of the next stride,
  S q(T), S v+(T) (angles rows), equal the initial state (14);
- the landing toe at (v T, 0) with velocity (0, -U) at touchdown (4);
- the ground force zero at lift-off, [F_t, F_n](T_s) = 0 (2; the friction cone closes to a
  point as F_n reaches zero, so F_t must too)

hold. The flow is the 8th-order Dormand-Prince formula with a fixed step (``STORE_SUBDIV``
steps per knot interval, about 1 ms), its sensitivities by CasADi's automatic
differentiation. Why multiple shooting: the stance flow amplifies a perturbation of its
initial state about 6e5 times (the passive toe joint with a light foot is a fast unstable
mode), so one integration over the stride carries the integrator's round-off to 1e-8 in the
conditions; from knot to knot it stays near round-off. Why a fixed step: an adaptive step's
changes make the flow a noisy function of its inputs (CVODES at 1e-13 stalled Newton at
1e-8). The linear systems are solved by Householder QR written out (CasADi's symbolic QR
lost 1e-11 of the accelerations). The stored motion (``OrbitData``) is the knots' states and
the flow's after each step; ``OrbitSampler`` interpolates them with quintic Hermite
polynomials (accelerations from the dynamics at the stored states) and takes every
acceleration it returns from the dynamics at the interpolated state and the spline torque,
so the model's residual is round-off.

Frames and units: the paper frame of ``biped_mj.robot.model`` (x forward, y up, m, rad, s),
the stance toe at the origin.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from biped_mj.gait.orbit_sampler import N_LEG, N_RED, OrbitDynamics, OrbitSampler
from biped_mj.gait.spec import OrbitData
from biped_mj.params import PARAMS
from biped_mj.robot.model import N_COORD, col

if TYPE_CHECKING:  # annotations only (CasADi and the collocation are imported when polishing)
    from biped_mj.gait.collocation import Stride
    from biped_mj.gait.spec import GaitSpec

Array = NDArray[np.float64]

STORE_SUBDIV = 5  # stored states per torque-knot interval (knots ~4.8 ms apart: ~1 ms)
# max |defect or condition| (m, m/s, rad, rad/s; forces per body weight) to stop: about 100
# times the round-off of the knot-to-knot flow (reached in 2 steps from the collocation:
# 2.0e-3 -> 3.2e-8 -> 6.5e-13, Robot I; 1.2e-3 -> 1.1e-8 -> 9.7e-13, Robot II)
NEWTON_TOL = 1e-11
NEWTON_MAX = 20
# Gauss-Newton step scales (the minimum-norm step is taken in units of these): knot angles
# (m for the flight base) 1e-2, knot rates 1e-1, torque-correction coefficients 1 N m (10 N
# for Robot II's knees): the states move freely, the torques as little as they can
POLISH_SCALES = (1e-2, 1e-1, 1.0)


# ------------------------------------------------------------------ CasADi: flow and events
def _householder_solve(a, b):
    """x with a x = b for a square CasADi SX ``a`` (n, n) and ``b`` (n,), by Householder QR
    written out (stable without pivoting; ``casadi.solve``'s symbolic QR lost 1e-11 of the
    accelerations here, against 1e-14 for this)."""
    import casadi as ca

    n = a.shape[0]
    r = [[a[i, j] for j in range(n)] for i in range(n)]
    y = [b[i] for i in range(n)]
    for k in range(n - 1):
        col_k = ca.vertcat(*[r[i][k] for i in range(k, n)])
        norm = ca.norm_2(col_k)
        alpha = -ca.sign(r[k][k]) * norm
        v = [r[k][k] - alpha] + [r[i][k] for i in range(k + 1, n)]
        vv = sum(vi * vi for vi in v)
        for j in range(k, n):
            f = 2.0 * sum(v[i - k] * r[i][j] for i in range(k, n)) / vv
            for i in range(k, n):
                r[i][j] = r[i][j] - f * v[i - k]
        f = 2.0 * sum(v[i - k] * y[i] for i in range(k, n)) / vv
        for i in range(k, n):
            y[i] = y[i] - f * v[i - k]
    x = [None] * n
    for i in reversed(range(n)):
        acc = y[i]
        for j in range(i + 1, n):
            acc = acc - r[i][j] * x[j]
        x[i] = acc / r[i][i]
    return ca.vertcat(*x)


def _casadi_parts(robot: str) -> dict[str, Any]:
    """CasADi functions of the orbit: per phase the ODE right-hand side with the torques a
    cubic in local time (coefficients p (6, 4), tau = sum_k p[:, k] t^k, row-major in p),
    the stance ground force, and the touchdown conditions with the impact and the swap."""
    import casadi as ca

    from biped_mj.gait.casadi_model import CasadiBiped

    cm = CasadiBiped(robot)
    dyn = OrbitDynamics(robot)
    z = ca.DM(cm.Z)
    b = ca.DM(dyn.B)
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", N_LEG * 4)
    pm = ca.reshape(p, 4, N_LEG).T  # (6, 4)
    tau = pm @ ca.vertcat(1.0, t, t**2, t**3)
    out: dict[str, Any] = {"cm": cm}

    # W: the rows that the shoulder torques and the ground force do not enter (the torso's
    # row plus both arms' rows, the others as they are), so the accelerations solve a 7 x 7
    # (stance) or 9 x 9 (flight) system of consistent units, then the shoulder torques from
    # the arms' rows and the ground force from the base rows
    w = np.zeros((N_COORD, N_RED))
    w[:N_RED, :N_RED] = np.eye(N_RED)
    w[col(8), col(7)] = w[col(9), col(7)] = 1.0
    wd = ca.DM(w)

    def accel(q_r, v_r, tau_leg, stance: bool):
        q, v = z @ q_r, z @ v_r
        mm = cm.mass_matrix(q)
        h = cm.inverse_dynamics(q, v, ca.SX.zeros(N_COORD))
        rhs = b[:, :N_LEG] @ tau_leg - h
        if stance:
            a = ca.vertcat(0.0, 0.0, _householder_solve(wd[:, 2:].T @ mm @ z[:, 2:],
                                                            wd[:, 2:].T @ rhs))
        else:
            a = _householder_solve(wd.T @ mm @ z, wd.T @ rhs)
        gen = mm @ (z @ a) - rhs  # = B_sh tau_sh + E F
        return a, -gen[col(8):col(9) + 1], gen[:2]

    # stance: x = [angles (7), rates (7)]
    xs = ca.SX.sym("xs", 14)
    q_r = ca.vertcat(0.0, 0.0, xs[:7])
    v_r = ca.vertcat(0.0, 0.0, xs[7:])
    a, _, _ = accel(q_r, v_r, tau, True)
    out["stance_dae"] = {"x": xs, "p": p, "t": t, "ode": ca.vertcat(xs[7:], a[2:])}
    tau_in = ca.SX.sym("tau", N_LEG)
    _, _, force = accel(q_r, v_r, tau_in, True)
    out["stance_force"] = ca.Function("stance_force", [xs, tau_in], [force])
    # flight: x = [q_r (9), v_r (9)]
    xf = ca.SX.sym("xf", 18)
    a, _, _ = accel(xf[:9], xf[9:], tau, False)
    out["flight_dae"] = {"x": xf, "p": p, "t": t, "ode": ca.vertcat(xf[9:], a)}
    # touchdown: toe position and velocity, post-impact rates after the swap
    qf, vf = z @ xf[:9], z @ xf[9:]
    jw = cm.toe_w_jacobian(qf)
    toe = cm.points(qf)[:, cm.point_index["toe_w"]]
    mr = z.T @ cm.mass_matrix(qf) @ z
    jr = jw @ z
    kkt = ca.vertcat(ca.horzcat(mr, -jr.T), ca.horzcat(jr, ca.SX.zeros(2, 2)))
    sol = _householder_solve(kkt, ca.vertcat(mr @ xf[9:], 0.0, 0.0))
    s = ca.DM(cm.S)
    out["touchdown"] = ca.Function(
        "touchdown", [xf], [toe, jw @ vf, (s @ xf[:9])[2:], (s @ sol[:N_RED])[2:],
                            sol[N_RED:]])
    return out


def _rk_step(dae: dict[str, Any], h: float):
    """One step of length ``h`` (s) of the explicit 8th-order Runge-Kutta of Dormand and
    Prince, fixed step: ``step(x, p, t0) -> x(t0 + h)``."""
    import casadi as ca
    from scipy.integrate import DOP853

    f = ca.Function("rhs", [dae["x"], dae["p"], dae["t"]], [dae["ode"]])
    x = ca.SX.sym("x", dae["x"].shape[0])
    p = ca.SX.sym("p", dae["p"].shape[0])
    t0 = ca.SX.sym("t0")
    # DOP853's 12-stage 8th-order formula (Hairer, Norsett and Wanner, "Solving Ordinary
    # Differential Equations I", 2nd ed., Springer 1993, DOP853): the Butcher tableau as the
    # public class attributes of ``scipy.integrate.DOP853`` carry it, A (12, 12), B (12,),
    # C (12,); the error estimator and dense-output stages are not used
    a, b, c = DOP853.A, DOP853.B, DOP853.C
    n_stages = DOP853.n_stages
    ks: list[Any] = []
    for i in range(n_stages):
        xi = x
        for j in range(i):
            if a[i, j] != 0.0:
                xi = xi + h * float(a[i, j]) * ks[j]
        ks.append(f(xi, p, t0 + float(c[i]) * h))
    x1 = x
    for i in range(n_stages):
        if b[i] != 0.0:
            x1 = x1 + h * float(b[i]) * ks[i]
    return ca.Function("step", [x, p, t0], [x1])


class _Segment:
    """The flow over one knot interval of length ``h`` (s) in ``subdiv`` fixed steps of
    ``_rk_step`` (a fixed step makes the flow a smooth function of the state and the torques,
    so Newton converges to round-off; an adaptive step's changes put a noise floor on the
    conditions). ``run(x0, p, jac)`` -> the states after each step (subdiv, nx) and, with
    ``jac``, the end state's derivatives by x0 (nx, nx) and by p (nx, 24)."""

    def __init__(self, dae: dict[str, Any], h: float, subdiv: int) -> None:
        import casadi as ca

        self.hs = h / subdiv
        self.subdiv = subdiv
        self.step = _rk_step(dae, self.hs)
        x = ca.SX.sym("x", dae["x"].shape[0])
        p = ca.SX.sym("p", dae["p"].shape[0])
        t0 = ca.SX.sym("t0")
        y = self.step(x, p, t0)
        self.step_jac = ca.Function("step_jac", [x, p, t0],
                                    [y, ca.jacobian(y, x), ca.jacobian(y, p)])

    def run(self, x0: Array, p: Array, jac: bool = False
            ) -> tuple[Array, Array | None, Array | None]:
        x = np.asarray(x0, dtype=float)
        states = []
        jx = np.eye(len(x)) if jac else None
        jp = np.zeros((len(x), len(p))) if jac else None
        for k in range(self.subdiv):
            if jac:
                y, ax, ap = (np.asarray(o) for o in self.step_jac(x, p, k * self.hs))
                jx = ax @ jx
                jp = ax @ jp + ap
                x = y.ravel()
            else:
                x = np.asarray(self.step(x, p, k * self.hs)).ravel()
            states.append(x)
        return np.array(states), jx, jp


@dataclass
class PolishResult:
    """A polished orbit and how it was found."""

    orbit: OrbitData
    residual: Array  # (20,) the conditions at the solution (module docstring; forces / weight)
    # max |defect or condition| at each Gauss-Newton iterate, the start first
    history: list[float] = field(default_factory=list)
    seconds: float = 0.0
    correction: Array = field(default_factory=lambda: np.zeros(0))  # (6, 4) N m, the cubic


def _correction_basis(t: Array, stride: float) -> Array:
    """(n, 4): the correction cubic's basis, Legendre P_0..P_3 of 2 t / T - 1."""
    x = 2.0 * np.asarray(t) / stride - 1.0
    return np.stack([np.ones_like(x), x, 0.5 * (3 * x**2 - 1), 0.5 * (5 * x**3 - 3 * x)], 1)


def _local_coeffs(knot_t: Array, knot_tau: Array) -> Array:
    """(m, 24): per knot interval the spline's cubic in local time, ``_casadi_parts``'s p."""
    c = CubicSpline(knot_t, knot_tau).c  # (4, m, 6), c[0] the cubic's coefficient
    return np.transpose(c[::-1], (1, 0, 2)).reshape(len(knot_t) - 1, 4 * N_LEG, order="F")


def stride_knots(stride: Stride) -> tuple[Array, Array, Array, Array]:
    """The collocation's leg torques as knots per phase: stance times (n_s,), torques
    (n_s, 6), flight times (n_f,) from lift-off to touchdown, torques (n_f, 6)."""
    st = stride.phase == 0
    i_lift = int(np.flatnonzero(st)[-1])
    ts, taus = stride.t[st], stride.tau[st, :N_LEG]
    tf = np.r_[stride.t[i_lift], stride.t[~st]]
    tauf = np.vstack([stride.tau[i_lift, :N_LEG], stride.tau[~st, :N_LEG]])
    return ts, taus, tf, tauf


def _min_norm_step(a: Array, b: Array) -> Array:
    """The minimum-norm solution of the underdetermined a x = b (a (m, n), m < n, full row
    rank): x = a^T y with (a a^T) y = b by Cholesky, refined twice against the residual (the
    normal equations square a's condition; the refinement recovers the digits a Newton step
    needs). 15 times faster than an SVD (``numpy.linalg.lstsq``) at the stride's 1542 x 1560
    and the same steps; falls back to it where a a^T is not positive definite."""
    from scipy.linalg import cho_factor, cho_solve

    try:
        c = cho_factor(a @ a.T)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(a, b, rcond=None)[0]
    x = a.T @ cho_solve(c, b)
    for _ in range(2):
        x = x + a.T @ cho_solve(c, b - a @ x)
    return x


def polish(stride: Stride, subdiv: int = STORE_SUBDIV, verbose: bool = False) -> PolishResult:
    """The exact periodic orbit nearest the collocated ``stride`` (module docstring), by
    multiple shooting: the states at every torque knot (the collocation points) and the
    torque correction are the unknowns, the flow from knot to knot must meet the next knot's
    state, and the 20 conditions hold; Gauss-Newton with minimum-norm steps (scaled
    ``POLISH_SCALES``) from the collocation's own states and torques. (Single shooting over
    the stride cannot reach round-off: the stance flow alone amplifies a perturbation of the
    initial state about 6e5 times, so the integrator's round-off sets a 1e-8 floor.)
    Raises ``ValueError`` when it does not reach ``NEWTON_TOL`` in ``NEWTON_MAX`` steps."""
    t_start = time.perf_counter()
    if isinstance(subdiv, bool) or not isinstance(subdiv, int | np.integer) or subdiv < 1:
        raise ValueError(f"subdiv = {subdiv!r}; allowed: an integer >= 1")
    if stride.settings.springs is not None:
        raise ValueError(f"springs = {stride.settings.springs!r}; allowed: a stride without "
                         "knee springs (None)")
    robot = stride.robot
    parts = _casadi_parts(robot)
    ts_k, taus_k, tf_k, tauf_k = stride_knots(stride)
    t_s, t_f = stride.stance, stride.flight
    period = t_s + t_f
    length = stride.speed * period
    u_td = stride.settings.touchdown_speed
    weight = parts["cm"].model.total_mass * PARAMS.g
    hs, hf = np.diff(ts_k), np.diff(tf_k)
    if np.ptp(hs) > 1e-12 * t_s or np.ptp(hf) > 1e-12 * t_f:
        raise ValueError("collocation points unevenly spaced; allowed: a Stride's own points")
    seg_s = _Segment(parts["stance_dae"], float(hs.mean()), subdiv)
    seg_f = _Segment(parts["flight_dae"], float(hf.mean()), subdiv)
    n_s, n_f = len(ts_k) - 1, len(tf_k) - 1
    # d(local coefficients)/d(correction) per phase: the spline of the basis at the knots
    basis = {}
    for name, kt in (("stance", ts_k), ("flight", tf_k)):
        phi = _correction_basis(kt, period)  # (n, 4)
        d = np.zeros((len(kt) - 1, 4 * N_LEG, N_LEG * 4))
        for j in range(N_LEG):
            for m in range(4):
                y = np.zeros((len(kt), N_LEG))
                y[:, j] = phi[:, m]
                d[:, :, 4 * j + m] = _local_coeffs(kt, y)
        basis[name] = d
    # unknowns: stance knots (n_s + 1, 14), flight knots (n_f + 1, 18), correction (24)
    i_f = (n_s + 1) * 14
    i_c = i_f + (n_f + 1) * 18
    n_var = i_c + 24
    scale_tau = np.ones(N_LEG)
    if robot == "II":
        scale_tau[[1, 4]] = 10.0
    sc = np.r_[np.tile(np.r_[np.full(7, POLISH_SCALES[0]), np.full(7, POLISH_SCALES[1])],
                       n_s + 1),
               np.tile(np.r_[np.full(9, POLISH_SCALES[0]), np.full(9, POLISH_SCALES[1])],
                       n_f + 1),
               np.repeat(scale_tau, 4) * POLISH_SCALES[2]]
    n_eq = n_s * 14 + 18 + n_f * 18 + 20
    lift = np.zeros((18, 14))  # flight's first state from the stance's last
    lift[2:9, :7] = lift[11:18, 7:] = np.eye(7)

    def knots(corr: Array) -> tuple[Array, Array]:
        return (taus_k + _correction_basis(ts_k, period) @ corr.T,
                tauf_k + _correction_basis(tf_k, period) @ corr.T)

    def evaluate(z: Array) -> tuple[Array, Array]:
        xs = z[:i_f].reshape(n_s + 1, 14)
        xf = z[i_f:i_c].reshape(n_f + 1, 18)
        corr = z[i_c:].reshape(N_LEG, 4)
        ks, kf = knots(corr)
        ps, pf = _local_coeffs(ts_k, ks), _local_coeffs(tf_k, kf)
        res = np.zeros(n_eq)
        jac = np.zeros((n_eq, n_var))
        row = 0
        for i in range(n_s):
            out, jx, jp = seg_s.run(xs[i], ps[i], jac=True)
            res[row:row + 14] = xs[i + 1] - out[-1]
            jac[row:row + 14, (i + 1) * 14:(i + 2) * 14] = np.eye(14)
            jac[row:row + 14, i * 14:(i + 1) * 14] = -jx
            jac[row:row + 14, i_c:] = -jp @ basis["stance"][i]
            row += 14
        res[row:row + 18] = xf[0] - lift @ xs[-1]
        jac[row:row + 18, i_f:i_f + 18] = np.eye(18)
        jac[row:row + 18, n_s * 14:(n_s + 1) * 14] = -lift
        row += 18
        for j in range(n_f):
            out, jx, jp = seg_f.run(xf[j], pf[j], jac=True)
            c0 = i_f + j * 18
            res[row:row + 18] = xf[j + 1] - out[-1]
            jac[row:row + 18, c0 + 18:c0 + 36] = np.eye(18)
            jac[row:row + 18, c0:c0 + 18] = -jx
            jac[row:row + 18, i_c:] = -jp @ basis["flight"][j]
            row += 18
        td = parts["touchdown"]
        x_td = xf[-1]
        outs = td(x_td)
        toe, vel, q_next, v_next, _ = (np.asarray(o).ravel() for o in outs)
        d_toe, d_vel, d_q, d_v = (np.asarray(o) for o in td.jacobian()(x_td, *outs)[:4])
        c_td = i_f + n_f * 18
        res[row:row + 7] = xs[0, :7] - q_next
        jac[row:row + 7, :7] = np.eye(7)
        jac[row:row + 7, c_td:c_td + 18] = -d_q
        row += 7
        res[row:row + 7] = xs[0, 7:] - v_next
        jac[row:row + 7, 7:14] = np.eye(7)
        jac[row:row + 7, c_td:c_td + 18] = -d_v
        row += 7
        res[row:row + 2] = toe - [length, 0.0]
        jac[row:row + 2, c_td:c_td + 18] = d_toe
        row += 2
        res[row:row + 2] = vel - [0.0, -u_td]
        jac[row:row + 2, c_td:c_td + 18] = d_vel
        row += 2
        fs = parts["stance_force"]
        force = np.asarray(fs(xs[-1], ks[-1])).ravel()
        dfx, dft = (np.asarray(o) for o in fs.jacobian()(xs[-1], ks[-1], force)[:2])
        res[row:row + 2] = force / weight
        jac[row:row + 2, n_s * 14:(n_s + 1) * 14] = dfx / weight
        jac[row:row + 2, i_c:] = dft @ np.kron(np.eye(N_LEG), _correction_basis(
            ts_k[-1:], period)) / weight
        return res, jac

    st = stride.phase == 0
    i_lift = int(np.flatnonzero(st)[-1])
    z = np.r_[np.hstack([stride.q[st, 2:], stride.v[st, 2:]]).ravel(),
              np.hstack([stride.q[i_lift:], stride.v[i_lift:]]).ravel(), np.zeros(24)]
    z[i_f:i_f + 18] = lift @ z[n_s * 14:(n_s + 1) * 14]  # the lift-off state, base at rest
    history = []
    for it in range(NEWTON_MAX + 1):
        res, jac = evaluate(z)
        err = float(np.abs(res).max())
        history.append(err)
        if verbose:
            print(f"  iteration {it}: max |defect or condition| {err:.3e} "
                  f"({time.perf_counter() - t_start:.0f} s)", flush=True)
        if err <= NEWTON_TOL:
            break
        if it == NEWTON_MAX:  # no step that would be thrown away
            raise ValueError(f"Robot {robot}: orbit polish stopped at max |condition| "
                             f"{err:.3g} after {NEWTON_MAX} steps; allowed: <= {NEWTON_TOL:g}")
        z = z + _min_norm_step(jac * sc, -res) * sc
    corr = z[i_c:].reshape(N_LEG, 4)
    ks, kf = knots(corr)
    orbit = _store(seg_s, seg_f, z[:i_f].reshape(n_s + 1, 14),
                   z[i_f:i_c].reshape(n_f + 1, 18), ts_k, ks, tf_k, kf, stride)
    orbit.newton_iterations = len(history) - 1
    orbit.conditions_max = err
    return PolishResult(orbit=orbit, residual=res[-20:], history=history,
                        seconds=time.perf_counter() - t_start, correction=corr)


def _store(seg_s: _Segment, seg_f: _Segment, xs: Array, xf: Array, ts_k: Array, ks: Array,
           tf_k: Array, kf: Array, stride: Stride) -> OrbitData:
    """The stored states: every knot's state and the flow's after each step from it."""
    from biped_mj.gait.spec import OrbitPhase

    phases = []
    for seg, x, kt, kk in ((seg_s, xs, ts_k, ks), (seg_f, xf, tf_k, kf)):
        p = _local_coeffs(kt, kk)
        rows, times = [x[0]], [kt[0]]
        for i in range(len(kt) - 1):
            out, _, _ = seg.run(x[i], p[i])
            rows += list(out[:-1]) + [x[i + 1]]  # the knot's own state ends the interval
            times += list(kt[i] + (kt[i + 1] - kt[i]) * np.arange(1, seg.subdiv + 1)
                          / seg.subdiv)
        rows_a = np.array(rows)
        n = rows_a.shape[1] // 2
        q = np.zeros((len(rows_a), N_RED))
        v = np.zeros((len(rows_a), N_RED))
        q[:, N_RED - n:], v[:, N_RED - n:] = rows_a[:, :n], rows_a[:, n:]
        t = np.array(times)
        t[-1] = kt[-1]
        phases.append(OrbitPhase(knot_t=kt.copy(), knot_tau=kk, t=t, q=q, v=v))
    return OrbitData(stance_s=stride.stance, flight_s=stride.flight, speed_mps=stride.speed,
                     touchdown_speed=stride.settings.touchdown_speed, stance=phases[0],
                     flight=phases[1])


def orbit_gait_spec(stride: Stride, result: PolishResult, name: str = "collocated") -> GaitSpec:
    """The polished orbit as a gait file: ``collocation.to_gait_spec``'s fields (version 2),
    its channels re-sampled from the orbit at the stored times (~1 ms, both strides of the
    cycle), the touchdown's impulse and post-impact velocities and the peak normal force the
    orbit's, and the orbit itself in the ``orbit`` block (``spec.OrbitData``), which
    ``trajectory.GaitTrajectory.sample`` uses when present."""
    from biped_mj.gait.casadi_model import CasadiBiped
    from biped_mj.gait.collocation import impact_map, to_gait_spec
    from biped_mj.gait.spec import cycle_channels

    orbit = result.orbit
    spec = to_gait_spec(stride, name=name)
    sampler = OrbitSampler(orbit, stride.robot)
    cm = CasadiBiped(stride.robot)
    t = np.r_[orbit.stance.t[:-1], orbit.flight.t[:-1]]
    q_r, v_r, _, _, f = sampler.state(t)
    qf = q_r @ cm.Z.T
    model = cm.model
    spec.channels = cycle_channels(model.points(qf), qf, t, stride.length, stride.stride)
    q_t, v_t, *_ = sampler.state(np.array([stride.stride]))
    v_plus, impulse = impact_map(cm, q_t[0], v_t[0])
    bw = model.total_mass * PARAMS.g
    spec.extra["touchdown"]["impulse_Ns"] = [float(x) for x in impulse]
    spec.extra["touchdown"]["v_plus"] = [float(x) for x in v_plus]
    spec.extra["cost"]["peak_Fn_bw"] = float(f[:, 1].max() / bw)
    spec.description += (
        " Polished to an exact periodic orbit of the model (biped_mj.gait.orbit: the torques "
        "splined, the motion integrated, periodic through the impact to "
        f"{orbit.conditions_max:.1e}); the orbit block is the motion that sampling returns.")
    spec.extra["orbit"] = orbit.to_json()
    return spec
