"""Physically possible running gaits: shooting on the shape knots of ``stride.StrideShooter``.

The toe moment (stance) and the force and moment from nowhere (flight) are zero by
construction: the passive coordinates are integrated from physics. The optimiser makes the
stride possible and human-like, with a Jacobian from batched forward differences (one batched
integration per Jacobian), deterministically. ``GaitProblem.terms`` gives, each scaled to a unit
(``Weights``):

equalities (10, must reach ~0)
    the swing toe lands at x = v T, y = 0 (per 1 mm) with zero velocity (per 1 cm/s); the toe
    rotation at touchdown, relabelled, equals the initial one and so do its rates (periodic with
    the legs swapped; per 1 mrad, 0.01 rad/s); the ground force is zero at touchdown and at
    lift-off (per 1 % of body weight), so no impact occurs and every coordinate is C2 across the
    phase changes.
inequality slacks (>= 0, on the whole integration grid; ``Bounds``)
    F_n >= 0 and |F_t| <= mu F_n; swing toe clearance in mid-swing and never below ground; stance
    and swing ankle heights; knees, ankles, hips and torso lean within range; joint torques
    within a fraction of the actuator limits; optionally swing-leg retraction before touchdown.
cost
    distance of the knots from the starting gait's, joint effort, and the distance of F_n from
    a half-sine that carries the weight.

Two solvers: ``optimize_gait_slsqp`` (the constrained problem, SLSQP) and ``optimize_gait``
(trust-region least squares on equalities, hinge penalties and cost). Either is followed by a
Gauss-Newton refinement of the equalities at a 1 ms step (``finalize``), and the result is
exported as a gait file in ``biped_mj.gait.spec``'s format with a breakpoint every 1 ms, so the
common spline + inverse-kinematics pipeline reproduces it.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares, minimize
from tqdm import tqdm

from biped_mj.gait.spec import GaitSpec, cycle_channels
from biped_mj.gait.stride import N_LEG_JOINTS, StrideResult, StrideShooter
from biped_mj.params import PARAMS, check_robot
from biped_mj.robot.model import col

Array = NDArray[np.float64]



@dataclass(frozen=True)
class Bounds:
    """Human-like bounds of a consistent gait (rad, m). Documented in the README."""

    mu: float = 0.5  # friction used by the optimiser (the checks use 0.7 and 0.8)
    clearance: float = 0.03  # m, swing toe height in mid-swing
    # m, stance ankle above ground: no lower than a flat foot's ankle, 0.039 H (Winter,
    # "Biomechanics and Motor Control of Human Movement", 4th ed. 2009, Fig. 4.1)
    ankle_height: float = 0.039 * PARAMS.body.height
    knee_flexion: tuple[float, float] = (0.05, 2.3)  # rad, Robot I
    slide: tuple[float, float] = (0.01, 0.30)  # m, Robot II (travel 0..0.35 in the MJCF)
    ankle: tuple[float, float] = (-2.0, 1.0)  # rad, ankle joint (q_shank - q_foot)
    hip: tuple[float, float] = (-1.0, 1.9)  # rad, hip joint (q7 - q_thigh)
    torso: tuple[float, float] = (-0.35, 0.10)  # rad, q7 (negative leans forward)
    ankle_below_hip: float = 0.3  # m, swing ankle at least this far below the hip
    torque_fraction: float = 0.8  # joint torques within this fraction of the actuator limits
    # swing-leg retraction (ground-speed matching): in the last ``retraction_window`` before
    # touchdown the swing toe's speed relative to the ground stays below
    # v0 + slope (T - t), so an early or late touchdown lands softly too (Seyfarth, Geyer and
    # Herr, "Swing-leg retraction: a simple control model for stable running", J Exp Biol
    # 206, 2003)
    retraction_window: float = 0.06  # s
    retraction_v0: float = 0.03  # m/s
    retraction_slope: float = 6.0  # m/s per s before touchdown


# The shipped gaits' bounds: Robot I with swing-leg retraction (landing speed below
# 0.03 + 30 (T - t) m/s in the last 60 ms), Robot II without (its swing toe lands steeply).
ROBOT_BOUNDS = {"I": Bounds(retraction_slope=30.0), "II": Bounds(retraction_window=0.0)}
# and their solvers: SLSQP converges from the paper gait for Robot I; Robot II's shipped gait
# came from least-squares continuation (its SLSQP optimum meets every bound too but lands too
# flat for the tracker in MuJoCo)
ROBOT_METHOD = {"I": "slsqp", "II": "least_squares"}


@dataclass(frozen=True)
class Weights:
    """Scales of the residuals (one unit of residual per ...)."""

    pos: float = 1e-3  # m
    vel: float = 1e-2  # m/s
    ang: float = 1e-3  # rad
    rate: float = 1e-2  # rad/s
    force: float = 1e-2  # body weights
    ineq: float = 1e-3  # m, rad or body weight of violation
    dev: float = 1.0  # rad (or m for slides) of knot deviation, times 1/sqrt(n)
    torque: float = 150.0  # N m per unit effort residual
    force_knee: float = 1500.0  # N per unit effort residual (Robot II knees)
    effort: float = 0.1  # overall factor on the effort residuals
    grf_profile: float = 0.1  # body weights of F_n deviation from a half-sine, per unit (RMS)


@dataclass
class GaitProblem:
    """The residual function of a consistent gait of ``robot``."""

    robot: str
    x_ref: Array  # starting knots (for the deviation cost)
    n_knots: int = 12
    dt: float = 0.004
    bounds: Bounds = field(default_factory=Bounds)
    weights: Weights = field(default_factory=Weights)

    def __post_init__(self) -> None:
        check_robot(self.robot)
        self.shooter = StrideShooter(self.robot, self.n_knots, self.dt)
        self.model = self.shooter.model
        self.bw = self.model.total_mass * PARAMS.g  # N, body weight
        self.length = PARAMS.run.stride_length  # m
        t = self.shooter.t
        self.stance = self.shooter.phase == 0
        self.mid_swing = (t > 0.2 * t[-1]) & (t < 0.75 * t[-1])
        self.effort_idx = np.arange(0, len(t), 4)
        late = t > t[-1] - self.bounds.retraction_window
        self.late = late
        bd = self.bounds
        self.v_toe_max = bd.retraction_v0 + bd.retraction_slope * (t[-1] - t[late])
        scale = np.full(8, self.weights.torque)
        if self.robot == "II":
            scale[[1, 4]] = self.weights.force_knee
        self.effort_scale = scale
        act = PARAMS.actuation
        knee = act.knee if self.robot == "I" else act.knee_force
        self.torque_limit = self.bounds.torque_fraction * np.array(
            [act.ankle, knee, act.hip, act.hip, knee, act.ankle, act.shoulder, act.shoulder]
        )
        # human-like vertical force: a half sine whose impulse carries the weight over a stride
        ts = t[self.stance]
        amp = 0.5 * np.pi * self.shooter.stride / self.shooter.stance
        self.fn_profile = amp * np.sin(np.pi * ts / self.shooter.stance)  # body weights

    # ------------------------------------------------------------------ residuals
    def residuals(self, x: Array) -> Array:
        """Residual vectors of a batch ``x`` (B, n_param) -> (B, n_res)."""
        x = np.atleast_2d(x)
        r = self.shooter.integrate(x)
        return self.residuals_of(x, r)

    def terms(self, x: Array, r: StrideResult) -> tuple[Array, Array, Array]:
        """Equalities (B, 10), inequality slacks (B, m) that must be >= 0, and cost residuals
        (B, k), each scaled to its unit (``Weights``)."""
        m, w, bd = self.model, self.weights, self.bounds
        bsz, n_t, _ = r.q.shape
        q = r.q.reshape(-1, 11)
        qd = r.qd.reshape(-1, 11)
        qdd = r.qdd.reshape(-1, 11)
        gf = m.generalized_forces(q, qd, qdd, "flight").reshape(bsz, n_t, 11)
        qT, qdT = r.q[:, -1], r.qd[:, -1]
        toe_p, toe_v, _ = m.point("toe_w", qT, qdT)
        eq = np.column_stack([
            (toe_p[:, 0] - self.length) / w.pos,
            toe_p[:, 1] / w.pos,
            toe_v[:, 0] / w.vel,
            toe_v[:, 1] / w.vel,
            (qT[:, col(6)] + x[:, -2]) / w.ang,  # q6(T) = q1(0) = -theta_toe(0)
            (qdT[:, col(6)] + x[:, -1]) / w.rate,
            gf[:, 0, 0] / self.bw / w.force,
            gf[:, 0, 1] / self.bw / w.force,
            gf[:, self.shooter.n_s, 0] / self.bw / w.force,
            gf[:, self.shooter.n_s, 1] / self.bw / w.force,
        ])
        st = self.stance
        fn, ft = gf[:, st, 1] / self.bw, gf[:, st, 0] / self.bw
        pts = m.points(q)
        toe_w = pts["toe_w"][:, 1].reshape(bsz, n_t)
        toe_s = pts["toe_s"][:, 1].reshape(bsz, n_t)
        ankle_s = pts["ankle_s"][:, 1].reshape(bsz, n_t)
        ankle_w = pts["ankle_w"][:, 1].reshape(bsz, n_t)
        hip = pts["hip"][:, 1].reshape(bsz, n_t)
        joints = m.joint_angles(q).reshape(bsz, n_t, 8)
        _, v_toe, _ = m.point("toe_w", q, qd)
        v_toe = v_toe.reshape(bsz, n_t, 2)[:, self.late]
        torso = r.q[..., col(7)]
        slack = [
            fn,
            10.0 * (bd.mu * fn - ft),  # weighted: matters where F_n is small
            10.0 * (bd.mu * fn + ft),
            toe_w[:, self.mid_swing] - bd.clearance,
            toe_w[:, :-1],
            toe_s[:, ~st],
            self.v_toe_max - v_toe[..., 0],
            self.v_toe_max + v_toe[..., 0],
            self.v_toe_max - v_toe[..., 1],
            self.v_toe_max + v_toe[..., 1],
            ankle_s[:, st] - bd.ankle_height,
            ankle_w - bd.ankle_height,
            hip - ankle_w - bd.ankle_below_hip,
            torso - bd.torso[0],
            bd.torso[1] - torso,
        ]
        knee = bd.knee_flexion if self.robot == "I" else bd.slide
        for j, (lo, hi) in ((0, bd.ankle), (5, bd.ankle), (2, bd.hip), (3, bd.hip),
                            (1, knee), (4, knee)):
            slack += [joints[..., j] - lo, hi - joints[..., j]]
        tj_all, _ = m.joint_torques(gf[..., 2:].reshape(-1, 9))
        tj_all = tj_all.reshape(bsz, n_t, 8)
        slack += [(self.torque_limit - tj_all) / self.effort_scale,
                  (self.torque_limit + tj_all) / self.effort_scale]
        n_k = self.n_knots * N_LEG_JOINTS
        dev = (x[:, :n_k] - self.x_ref[:n_k]) / w.dev / np.sqrt(n_k)
        tj = tj_all[:, self.effort_idx]
        eff = np.sqrt(w.effort / len(self.effort_idx)) * (tj / self.effort_scale)
        prof = (fn - self.fn_profile) / w.grf_profile / np.sqrt(len(self.fn_profile))
        slacks = np.concatenate([z.reshape(bsz, -1) for z in slack], axis=1) / w.ineq
        return eq, slacks, np.concatenate([dev, eff.reshape(bsz, -1), prof], axis=1)

    def residuals_of(self, x: Array, r: StrideResult) -> Array:
        """Least-squares residuals: equalities, inequality violations, cost."""
        eq, slack, cost = self.terms(np.atleast_2d(x), r)
        return np.concatenate([eq, np.maximum(-slack, 0.0), cost], axis=1)

    def fun_and_jac(self, x: Array, step: float = 1e-6) -> tuple[Array, Array]:
        """Residuals (n_res,) and their forward-difference Jacobian (n_res, n_param), batched."""
        n = len(x)
        xs = np.vstack([x, x + step * np.eye(n)])
        res = self.residuals(xs)
        return res[0], (res[1:] - res[0]).T / step


def knots_from_trajectory(shooter: StrideShooter, sample_fn) -> Array:
    """Starting parameter vector from a gait: joint values at the knot times and the toe
    rotation at touchdown. ``sample_fn(t) -> (q, qd)`` gives paper coordinates (N, 11)."""
    tk = np.arange(shooter.n_knots) * shooter.stride / shooter.n_knots
    q, qd = sample_fn(np.r_[tk, 0.0])
    joints = shooter.model.joint_angles(q[:-1])[:, :N_LEG_JOINTS]
    toe = -q[-1, col(1)]
    toe_d = -qd[-1, col(1)]
    return np.r_[joints.ravel(), toe, toe_d]


@dataclass
class OptimizeResult:
    robot: str
    x: Array
    x0: Array
    cost: float
    seconds: float
    iterations: int
    problem: GaitProblem

    def report(self) -> dict[str, float]:
        """Headline numbers of the optimised stride."""
        pb = self.problem
        x = np.atleast_2d(self.x)
        eq, slack, _ = pb.terms(x, pb.shooter.integrate(x))
        n_k = pb.n_knots * N_LEG_JOINTS
        return {
            "equality_residual_max": float(np.abs(eq).max()),
            "inequality_violation_max": float(np.maximum(-slack, 0.0).max()),
            "knot_change_rms_rad": float(np.sqrt(np.mean((self.x - self.x0)[:n_k] ** 2))),
            "cost": self.cost,
            "seconds": self.seconds,
            "iterations": self.iterations,
        }


def optimize_gait(
    robot: str, x0: Array, max_iter: int = 200, progress: bool = True, **problem_kw
) -> OptimizeResult:
    """Optimise the consistent gait of ``robot`` from knots ``x0``; deterministic."""
    pb = GaitProblem(robot, x_ref=np.asarray(x0, dtype=float).copy(), **problem_kw)
    cache: dict[bytes, tuple[Array, Array]] = {}

    def evaluate(x: Array) -> tuple[Array, Array]:
        key = x.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = pb.fun_and_jac(x)
        return cache[key]

    bar = tqdm(total=max_iter, desc=f"gait robot {robot}", disable=not progress, leave=False)

    def fun(x: Array) -> Array:
        bar.update(1)
        return evaluate(x)[0]

    def jac(x: Array) -> Array:
        return evaluate(x)[1]

    t0 = time.perf_counter()
    sol = least_squares(
        fun, np.asarray(x0, dtype=float), jac=jac, method="trf", max_nfev=max_iter,
        x_scale="jac", xtol=1e-10, ftol=1e-10, gtol=1e-10,
    )
    bar.close()
    x = refine_equalities(pb, sol.x)
    cost = 0.5 * float(np.sum(pb.residuals(x)[0] ** 2))
    return OptimizeResult(robot, x, pb.x_ref, cost, time.perf_counter() - t0, int(sol.nfev), pb)


def optimize_gait_slsqp(
    robot: str, x0: Array, max_iter: int = 100, progress: bool = True, step: float = 1e-6,
    **problem_kw,
) -> OptimizeResult:
    """Same problem, solved as a constrained one (SLSQP): minimise the cost subject to the
    equalities and the inequality slacks >= 0 on the whole grid. Derivatives by batched
    forward differences; deterministic."""
    pb = GaitProblem(robot, x_ref=np.asarray(x0, dtype=float).copy(), **problem_kw)
    vals: dict[bytes, tuple[Array, Array, Array]] = {}
    jacs: dict[bytes, tuple[Array, Array, Array]] = {}

    def values(x: Array) -> tuple[Array, Array, Array]:
        key = x.tobytes()
        if key not in vals:
            vals.clear()
            xx = np.atleast_2d(x)
            eq, sl, c = pb.terms(xx, pb.shooter.integrate(xx))
            vals[key] = (eq[0], sl[0], c[0])
        return vals[key]

    def jacobians(x: Array) -> tuple[Array, Array, Array]:
        key = x.tobytes()
        if key not in jacs:
            jacs.clear()
            xs = np.vstack([x, x + step * np.eye(len(x))])
            parts = pb.terms(xs, pb.shooter.integrate(xs))
            jacs[key] = tuple((a[1:] - a[0]).T / step for a in parts)  # type: ignore[assignment]
            vals.clear()
            vals[key] = tuple(a[0] for a in parts)  # type: ignore[assignment]
        return jacs[key]

    bar = tqdm(total=max_iter, desc=f"gait robot {robot}", disable=not progress, leave=False)

    def cost(x: Array) -> float:
        return 0.5 * float(np.sum(values(x)[2] ** 2))

    def grad(x: Array) -> Array:
        bar.update(1)
        return jacobians(x)[2].T @ values(x)[2]

    cons = [
        {"type": "eq", "fun": lambda x: values(x)[0], "jac": lambda x: jacobians(x)[0]},
        {"type": "ineq", "fun": lambda x: values(x)[1], "jac": lambda x: jacobians(x)[1]},
    ]
    t0 = time.perf_counter()
    sol = minimize(cost, np.asarray(x0, dtype=float), jac=grad, constraints=cons,
                   method="SLSQP", options={"maxiter": max_iter, "ftol": 1e-9})
    bar.close()
    x = refine_equalities(pb, sol.x)
    return OptimizeResult(robot, x, pb.x_ref, cost(x), time.perf_counter() - t0, int(sol.nit), pb)


N_EQ = 10  # number of equality residuals at the head of the residual vector


def refine_equalities(pb: GaitProblem, x: Array, iters: int = 10, tol: float = 1e-6) -> Array:
    """Gauss-Newton on the equality residuals alone (minimum-norm steps), so periodicity and
    the landing hold to ``tol`` residual units (1e-9 m, 1e-8 m/s) whatever the penalties."""
    x = np.asarray(x, dtype=float).copy()
    for _ in range(iters):
        r, jac = pb.fun_and_jac(x)
        if np.abs(r[:N_EQ]).max() < tol:
            break
        x -= np.linalg.lstsq(jac[:N_EQ], r[:N_EQ], rcond=None)[0]
    return x


def finalize(res: OptimizeResult, dt: float = 0.001) -> OptimizeResult:
    """Re-integrate at a finer step ``dt`` and restore the equalities there (a few
    Gauss-Newton steps), so the exported breakpoints are dense and exact."""
    pb = res.problem
    fine = GaitProblem(pb.robot, pb.x_ref, pb.n_knots, dt, pb.bounds, pb.weights)
    x = refine_equalities(fine, res.x)
    cost = 0.5 * float(np.sum(fine.residuals(x)[0] ** 2))
    return OptimizeResult(res.robot, x, res.x0, cost, res.seconds, res.iterations, fine)


def to_gait_spec(res: OptimizeResult, name: str = "consistent") -> GaitSpec:
    """The optimised stride as a gait file: a breakpoint at every integration step of both
    strides of the cycle (the second is the first with the legs swapped, one stride ahead)."""
    pb = res.problem
    sh, m = pb.shooter, pb.model
    r = sh.integrate(res.x)
    q = r.q[0, :-1]  # the last grid point is the next stride's first
    t = sh.t[:-1]
    channels = cycle_channels(m.points(q), q, t, pb.length, sh.stride)
    rep = res.report()
    return GaitSpec(
        name=name,
        speed_mps=sh.speed,
        stance_s=sh.stance,
        flight_s=sh.flight,
        channels=channels,
        robot=res.robot,
        description=(
            f"Physically consistent running gait of Robot {res.robot}, generated by "
            f"`biped-mj gait optimize --robot {res.robot}`: zero toe moment in stance, "
            f"ballistic flight, periodic with the legs swapped; breakpoints every "
            f"{1e3 * sh.h_s:.2f} ms. Knot change from the start: "
            f"{rep['knot_change_rms_rad']:.3f} rad RMS."
        ),
        sources=[
            "biped_mj.gait.optimize (shooting on the shape knots of biped_mj.gait.stride)",
            "ankle height: Winter, Biomechanics and Motor Control of Human Movement, 2009",
            "swing-leg retraction: Seyfarth, Geyer and Herr, J Exp Biol 206, 2003",
        ],
        extra={
            "cost": {"total": res.cost, **{k: float(v) for k, v in rep.items()}},
            "bounds": asdict(pb.bounds),
            "weights": asdict(pb.weights),
            "n_knots": pb.n_knots,
            "knots": [float(v) for v in res.x],
        },
    )


def starting_knots(robot: str, start: str, n_knots: int = 12) -> Array:
    """Knots of gait ``start`` ("paper" or a gait file) sampled for the shooter."""
    from biped_mj.gait.trajectory import load_trajectory

    traj = load_trajectory(start, robot)
    knots = traj.spec.extra.get("knots")
    if knots is not None and traj.spec.extra.get("n_knots") == n_knots:
        return np.asarray(knots, dtype=float)  # a gait of this optimiser: its own knots
    shooter = StrideShooter(robot, n_knots, 0.004)

    def sample(t: Array) -> tuple[Array, Array]:
        s = traj.sample(t)
        return s.q, s.qd

    return knots_from_trajectory(shooter, sample)
