"""The shipped collocated gaits as exact hybrid periodic orbits (``biped_mj.gait.orbit``).

Checked independently of the code that made them: the dynamics by the sympy Lagrangian of
tests/paper_reference.py, the velocities by finite differences of the positions, the
periodicity through the rigid impact (``collocation.impact_map``) and the leg swap, the
touchdown and lift-off events, the gait's bounds, and the file format of the orbit block.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from biped_mj.params import PARAMS
from biped_mj.robot.model import Biped, col

ROBOTS = ("I", "II")
GAIT = "collocated"  # the gait under test (a name or path)

# N m and N: the dynamics' residual on the orbit. The accelerations come from a solve of the
# equations of motion (condition number about 6e3 for both robots, measured at mid-flight)
# and the sympy model evaluates M qdd + h again, both in double precision on torques up to
# 253 / 267 N m and ground forces up to 4.1 body weights (2.9 kN): round-off is ~1e-12
# (measured 1.9e-12 / 1.8e-12 N m, 1.9e-12 / 2.8e-12 N, Robot I / II); 1e-8 is far below any
# modelling effect (the collocation's own motion had 1.1 / 0.74 N m) and far above round-off
RESIDUAL_NM = 1e-8
RESIDUAL_N = 1e-8
# rad/s (m/s): qd against the fourth-order central difference of q with step FD_STEP: its
# truncation error is FD_STEP^4 |q^(5)| / 30 (< 1e-13 here) and its round-off about
# eps |q| / FD_STEP (1e-11); the stored states are 1 ms apart and the quintic Hermite
# interpolation's own error (h^5-order in the rates) is the rest
FD_STEP = 1e-5  # s
QD_TOL = 1e-8
# rad/s^2: qdd (the dynamics at the interpolated state) against the difference of qd: the
# interpolant's second derivative error, measured below 1e-6 rad/s^2 on accelerations up to
# 190 rad/s^2
QDD_TOL = 1e-5
# the polish stops at 1e-11 on every condition (``orbit.NEWTON_TOL``); the stored end states
# are the shooting nodes themselves (no interpolation), so the conditions are met to that
EVENT_TOL = 1e-10  # m, m/s, rad, rad/s
CLEARANCE_SLACK = 1e-5  # m, the polish's change of the swing toe at the clearance bound
FORCE_TOL = 1e-8  # N at lift-off (1e-11 of the body weight, the polish's tolerance, is 7e-9 N)


@pytest.fixture(scope="module", params=ROBOTS)
def gait(request):
    from biped_mj.gait.trajectory import load_trajectory

    robot = request.param
    traj = load_trajectory(GAIT, robot)
    assert traj._orbit is not None, "the gait has no orbit block"
    return robot, traj


def test_sympy_residuals_round_off(gait):
    """Zero toe moment in stance, no external force or moment in flight, on a 0.25 ms grid
    over the whole cycle (both strides), by the sympy model."""
    import paper_reference as ref

    robot, traj = gait
    t = np.arange(0.0, traj.cycle_s, 2.5e-4) + 1.25e-4
    s, gf, toe = ref.gait_residuals(robot, traj, t)
    st, fl = s.phase == 0, s.phase == 1
    assert np.abs(toe[st]).max() <= RESIDUAL_NM
    assert np.abs(gf[fl, :2]).max() <= RESIDUAL_N
    assert np.abs(toe[fl]).max() <= RESIDUAL_NM
    # the toe moment by Newton-Euler about the toe, the sympy model's second route
    ne = ref.toe_moment_newton_euler(robot, s.q[st], s.qd[st], s.qdd[st])
    assert np.abs(ne).max() <= RESIDUAL_NM
    # the arms follow the thighs (Eqs 13, 14) and the stance toe stays at its place
    np.testing.assert_array_equal(s.q[:, col(8)], s.q[:, col(4)])
    np.testing.assert_array_equal(s.q[:, col(9)], s.q[:, col(3) if robot == "I" else col(2)])
    x0 = s.stride[st] * traj.spec.speed_mps * traj.stride_s
    np.testing.assert_array_equal(s.q[st, 0], x0)
    np.testing.assert_array_equal(s.q[st, 1], 0.0)
    np.testing.assert_array_equal(s.qd[st, :2], 0.0)


def test_velocities_are_the_derivative_of_positions(gait):
    """qd = dq/dt and qdd = dqd/dt (central differences, fourth order), in both phases; times
    off the phase ends by more than the stencil."""
    _, traj = gait
    t_s, big_t = traj.spec.stance_s, traj.stride_s
    t = np.linspace(2.5e-3, big_t - 2.5e-3, 301)
    t = t[np.abs(t - t_s) > 3 * FD_STEP]
    h = FD_STEP
    s = [traj.sample(t + k * h) for k in (-2, -1, 0, 1, 2)]

    def diff(x: list[np.ndarray]) -> np.ndarray:
        return (x[0] - 8 * x[1] + 8 * x[3] - x[4]) / (12 * h)

    qd = diff([si.q for si in s])
    qdd = diff([si.qd for si in s])
    fl = s[2].phase == 1
    np.testing.assert_allclose(qd[:, 2:], s[2].qd[:, 2:], rtol=0, atol=QD_TOL)
    np.testing.assert_allclose(qd[fl, :2], s[2].qd[fl, :2], rtol=0, atol=QD_TOL)
    np.testing.assert_allclose(qdd, s[2].qdd, rtol=0, atol=QDD_TOL)


def test_periodic_through_the_impact_with_the_legs_swapped(gait):
    """The next stride's post-impact state, S q(T), S v+(T), is this stride's first."""
    from biped_mj.gait.casadi_model import CasadiBiped, swap_matrix
    from biped_mj.gait.collocation import impact_map

    robot, traj = gait
    cm, z = CasadiBiped(robot), swap_matrix(robot)
    big_t = traj.stride_s
    before = traj.sample(np.array([big_t]), before=True)
    after = traj.sample(np.array([big_t]))
    q_red = before.q[0, :9]
    v_plus, impulse = impact_map(cm, q_red, before.qd[0, :9])
    np.testing.assert_allclose((z @ q_red)[2:], after.q[0, 2:9], rtol=0, atol=EVENT_TOL)
    np.testing.assert_allclose((z @ v_plus)[2:], after.qd[0, 2:9], rtol=0, atol=EVENT_TOL)
    # the file records this impact
    np.testing.assert_allclose(traj.spec.extra["touchdown"]["impulse_Ns"], impulse, atol=1e-9)
    assert impulse[1] > 0 and abs(impulse[0]) <= 0.5 * impulse[1]
    # stride 0 of the cycle and stride 1 (legs swapped) are the same orbit
    tt = np.linspace(0.0, big_t - 1e-3, 7)
    a, b = traj.sample(tt), traj.sample(tt + big_t)
    np.testing.assert_array_equal(b.support, 1 - a.support)
    np.testing.assert_allclose(b.q[:, 2:], a.q[:, 2:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.qd, a.qd, rtol=0, atol=1e-12)


def test_touchdown_and_lift_off_as_designed(gait):
    """The landing toe at (v T, 0) with the designed velocity (0, -U) just before the impact;
    the ground force zero at lift-off."""
    import paper_reference as ref

    robot, traj = gait
    spec, model = traj.spec, Biped(robot)
    u = spec.extra["collocation"]["touchdown_speed"]
    assert spec.orbit().touchdown_speed == u
    for td in (spec.stride_s, spec.cycle_s):
        before = traj.sample(np.array([td]), before=True)
        p, v, _ = model.point("toe_w", before.q, before.qd)
        length = spec.speed_mps * td
        np.testing.assert_allclose(p[0], [length, 0.0], rtol=0, atol=EVENT_TOL)
        np.testing.assert_allclose(v[0], [0.0, -u], rtol=0, atol=EVENT_TOL)
    q, v, a, _, f = traj._orbit.state(np.array([spec.stance_s]), stance=np.array([True]))
    assert np.abs(f).max() <= FORCE_TOL
    z = traj._orbit.dyn.Z
    gf = ref.generalized_forces(robot, q @ z.T, v @ z.T, a @ z.T, np.array([0]))
    assert np.abs(gf[0, :2]).max() <= FORCE_TOL


def test_gait_bounds_still_hold(gait):
    """The collocation's bounds (``collocation.COLLOCATION_BOUNDS``) on the orbit: friction
    cone and unilateral contact in stance, torques within 80 % of the limits, the lifted toe
    >= 1 cm up from 30 ms after lift-off and the swing toe >= 3 cm in mid-swing."""
    robot, traj = gait
    spec, model = traj.spec, Biped(robot)
    bounds = spec.extra["bounds"]
    orbit = traj._orbit
    t = np.linspace(0.0, spec.stride_s, 4001)
    q, _, _, shoulder, f = orbit.state(t)
    weight = model.total_mass * PARAMS.g
    st = t < spec.stance_s
    fn, ft = f[st, 1], f[st, 0]
    assert fn.min() >= 0.0
    loaded = fn > 1e-6 * weight
    assert np.all(np.abs(ft[loaded]) <= bounds["mu"] * fn[loaded])
    act = PARAMS.actuation
    knee = act.knee if robot == "I" else act.knee_force
    limit = bounds["torque_fraction"] * np.array([act.ankle, knee, act.hip, act.hip, knee,
                                                  act.ankle])
    assert np.all(np.abs(orbit.torque(t)) <= limit)
    assert np.all(np.abs(shoulder) <= bounds["torque_fraction"] * act.shoulder)
    col_c = spec.extra["collocation"]
    late = t >= spec.stance_s + col_c["lift_time"]
    assert q[late, 1].min() >= col_c["lift_height"] - 1e-9
    assert q[~st, 1].min() >= 0.0  # the lifted toe above the ground
    qf = q @ orbit.dyn.Z.T
    toe_w, _, _ = model.point("toe_w", qf)
    # the collocation imposes the clearance at its collocation points (the torque knots) in
    # 20-75 % of the stride; the polish moves the motion by up to 4e-5 m (rad) and leaves
    # Robot II's swing toe 3.1e-6 m under it at one knot (CLEARANCE_SLACK). Between the points
    # the collocation's own motion dipped to 0.02992 m (Robot II, at 20 % of the stride)
    knots = np.r_[orbit.orbit.stance.knot_t, orbit.orbit.flight.knot_t]
    window = (t >= 0.2 * spec.stride_s) & (t <= 0.75 * spec.stride_s)
    qk, _, _, _, _ = orbit.state(knots[(knots >= 0.2 * spec.stride_s)
                                       & (knots <= 0.75 * spec.stride_s)])
    toe_k, _, _ = model.point("toe_w", qk @ orbit.dyn.Z.T)
    assert toe_k[:, 1].min() >= bounds["clearance"] - CLEARANCE_SLACK
    assert toe_w[window, 1].min() >= bounds["clearance"] - 1e-4
    assert toe_w[:-1, 1].min() >= 0.0


def test_channels_follow_the_orbit(gait):
    """The version 2 channels (for the tracker, validation and breakpoints) are the orbit
    re-sampled: the spline pipeline without the orbit block is within the 1 ms cubic
    splines' error of it."""
    from dataclasses import replace

    from biped_mj.gait.trajectory import GaitTrajectory

    robot, traj = gait
    spec = traj.spec
    extra = {k: v for k, v in spec.extra.items() if k != "orbit"}
    splines = GaitTrajectory(replace(spec, extra=extra), robot)
    assert splines._orbit is None
    t = np.arange(0.0, traj.cycle_s, 1e-3) + 3.1e-4
    a, b = traj.sample(t), splines.sample(t)
    assert np.abs(a.q[:, 2:] - b.q[:, 2:]).max() <= 1e-6  # rad (m)


def test_orbit_block_is_checked():
    """A bad orbit block is a one-line ValueError naming the field."""
    from biped_mj.gait.spec import gait_path, spec_from_json
    from biped_mj.gait.trajectory import load_trajectory

    data = json.loads(gait_path(GAIT, "II").read_text())
    assert spec_from_json(data).orbit() is not None
    # a file without the block samples its splines, as before
    assert load_trajectory("collocated@2.00", "II")._orbit is None
    for edit, message in (
        (lambda o: o["stance"].pop("q_r"), "missing field 'q_r'"),
        (lambda o: o["flight"]["v_r"].pop(), "one row per t_s"),
        (lambda o: o.update(stance_s=o["stance_s"] + 1e-6), "stance_s"),
        (lambda o: o["stance"]["knot_tau"][3].append(1.0), "knot_tau"),
        (lambda o: o["flight"]["t_s"].reverse(), "strictly increasing"),
    ):
        bad = json.loads(json.dumps(data))
        edit(bad["orbit"])
        with pytest.raises(ValueError, match=message) as e:
            spec_from_json(bad)
        assert "\n" not in str(e.value)


@pytest.mark.parametrize("robot", ROBOTS)
def test_casadi_flow_matches_numpy_dynamics(robot):
    """The polish's equations of motion (CasADi, the Householder solve) against the
    sampler's (numpy, LU), at states of the shipped orbit: the same accelerations to
    round-off (1e-11 of their size)."""
    import casadi as ca

    from biped_mj.gait import orbit as ob
    from biped_mj.gait.trajectory import load_trajectory

    traj = load_trajectory(GAIT, robot)
    orbit = traj._orbit
    parts = ob._casadi_parts(robot)
    t = np.linspace(0.0, traj.stride_s, 25)[1:-1]
    q, v, a, _, _ = orbit.state(t)
    tau = orbit.torque(t)
    p = np.zeros((len(t), 24))
    p[:, 0::4] = tau
    for i in range(len(t)):
        ph = "stance" if t[i] < traj.spec.stance_s else "flight"
        dae = parts[f"{ph}_dae"]
        f = ca.Function("rhs", [dae["x"], dae["p"], dae["t"]], [dae["ode"]])
        x = np.r_[q[i, 2:], v[i, 2:]] if ph == "stance" else np.r_[q[i], v[i]]
        got = np.asarray(f(x, p[i], 0.0)).ravel()[len(x) // 2:]
        want = a[i, 2:] if ph == "stance" else a[i]
        assert np.abs(got - want).max() <= 1e-11 * np.abs(want).max()


def test_rk_step_is_the_eighth_order_formula():
    """``orbit._rk_step`` (DOP853's tableau, Hairer, Norsett and Wanner 1993): its quadrature
    integrates 8 t^7 exactly over one step from t0 = 0.5 s (a wrong node vector C or weight
    vector B breaks this), and on x' = x its one-step error falls 2^9-fold per halving of the
    step (local order 9 of an 8th-order method; a wrong A breaks this)."""
    import casadi as ca

    from biped_mj.gait import orbit as ob

    x, p, t = ca.SX.sym("x", 2), ca.SX.sym("p", 1), ca.SX.sym("t")
    dae = {"x": x, "p": p, "t": t, "ode": ca.vertcat(p * x[0], 8 * t**7)}
    t0 = 0.5  # s
    err = []
    for h in (0.4, 0.2):  # s: errors 2e-11 and 4e-14, both well above round-off (2e-16)
        y = np.asarray(ob._rk_step(dae, h)([1.0, 0.0], [1.0], t0)).ravel()
        # the quadrature's round-off only: a few ulps of the sums of 12 stages
        assert abs(y[1] - ((t0 + h) ** 8 - t0**8)) <= 1e-14
        err.append(abs(y[0] - np.exp(h)))
    # measured 579 (the h^10 term still shows at h = 0.4 s); an order lower or higher would
    # give 256 or 1024
    assert 2**8 < err[0] / err[1] < 2**10


def test_polish_finds_the_orbit_again():
    """``orbit.polish`` from the shipped orbit's knots with the initial angles moved by 1e-6
    rad, on one RK8 step per knot interval (so the test is fast; the shipped files take five):
    one Gauss-Newton step takes the conditions from 4e-6 to ``NEWTON_TOL`` (quadratic: from
    1e-4 rad it takes two, 4e-4 -> 6e-8 -> 1e-12), and the orbit it finds is the shipped one
    to the perturbation's share (measured 1.7e-8 rad, 1.9e-7 rad/s)."""
    from biped_mj.gait import orbit as ob
    from biped_mj.gait.collocation import Settings, Stride
    from biped_mj.gait.trajectory import load_trajectory

    traj = load_trajectory(GAIT, "II")
    o = traj._orbit.orbit
    t = np.r_[o.stance.knot_t, o.flight.knot_t[1:]]
    phase = np.r_[np.zeros(len(o.stance.knot_t), int), np.ones(len(o.flight.knot_t) - 1, int)]
    q, v, a, _, f = traj._orbit.state(t, stance=phase == 0)
    tau = np.zeros((len(t), 8))
    tau[:, :6] = np.r_[o.stance.knot_tau, o.flight.knot_tau[1:]]
    settings = Settings(**{k: tuple(x) if isinstance(x, list) else x
                           for k, x in traj.spec.extra["collocation"].items()})
    start = q.copy()
    start[0, 2:] += 1e-6
    stride = Stride(robot="II", settings=settings, stance=o.stance_s, flight=o.flight_s,
                    speed=o.speed_mps, t=t, phase=phase, node=np.ones(len(t), bool), q=start,
                    v=v, a=a, tau=tau, force=f, v_plus=np.zeros(9), impulse=np.zeros(2),
                    e_abs=0.0, effort=0.0, seconds=0.0, iterations=0, status="",
                    success=True, constraint_violation=0.0)
    res = ob.polish(stride, subdiv=1)
    assert len(res.history) == 2 and res.history[-1] <= ob.NEWTON_TOL
    assert np.abs(res.residual).max() <= ob.NEWTON_TOL
    st = phase == 0
    np.testing.assert_allclose(res.orbit.stance.q, q[st], rtol=0, atol=1e-6)
    np.testing.assert_allclose(res.orbit.stance.v, v[st], rtol=0, atol=1e-5)
    assert np.abs(res.correction).max() <= 1e-3  # N m (N): the torques barely move
