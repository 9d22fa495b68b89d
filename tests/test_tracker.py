"""The tracker's gains as computed from the gait: the output bandwidth from the settling and
delay requirements, the contact thresholds from body weight and sensor noise, and the event
gains from the gait's linearised apex return map (``biped_mj.sim.eventgains``)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from biped_mj.gait.optimize import Bounds
from biped_mj.gait.trajectory import load_trajectory
from biped_mj.sim import eventgains
from biped_mj.sim.rollout import ClosedLoop
from controllers import gains as G
from controllers.gains import TrackerGains, derive_gains

WEIGHT = 65.0 * 9.81  # N, both robots (the paper's 65 kg)


@pytest.mark.parametrize("stance", [0.15, 0.267, 0.35])
def test_bandwidth_meets_settling_and_delay(stance: float) -> None:
    """The critically damped output error (1 + w t) exp(-w t) has fallen to SETTLE_LEVEL at
    the settling time (a quarter of the stance) unless the delay bound caps w; the dead time
    of one step plus the design delay costs at most LAG_MAX_RAD of phase at w. Tolerance
    1e-9: the settling root is solved by Newton to round-off."""
    g = derive_gains(stance, 0.2, WEIGHT, 2.0)
    w = g.omega
    assert w * (G.STEP_S + G.DELAY_MAX_S) <= G.LAG_MAX_RAD + 1e-12
    t_s = G.SETTLE_FRACTION * stance
    left = (1 + w * t_s) * math.exp(-w * t_s)
    capped = math.isclose(w, G.LAG_MAX_RAD / (G.STEP_S + G.DELAY_MAX_S))
    assert capped or abs(left - G.SETTLE_LEVEL) < 1e-9
    assert capped or w == pytest.approx(G.settle_x() / t_s, rel=1e-12)
    # the touchdown blend lasts the settling time of the chosen bandwidth
    assert (1 + w * g.blend_time) * math.exp(-w * g.blend_time) == pytest.approx(
        G.SETTLE_LEVEL, abs=1e-9)


def test_contact_thresholds_clear_noise_and_weight() -> None:
    """The touchdown threshold lies above 6 sigma of the force sensor's noise and is a few
    per cent of body weight; the release threshold is below it (hysteresis) and above 3
    sigma; the stance torques keep the predicted normal force at least at the touchdown
    threshold, so the torques themselves never unload the toe."""
    g = derive_gains(0.267, 0.2, WEIGHT, 2.0)
    sigma = G.TOE_FORCE_NOISE_N
    assert g.f_on >= 6 * sigma and g.f_on <= 0.05 * WEIGHT
    assert 3 * sigma <= g.f_off < g.f_on
    # the stance torques keep the predicted force at the touchdown threshold: the hysteresis
    # band is the margin for the prediction's error, so the torques do not unload the toe
    assert g.f_min == g.f_on > g.f_off
    assert g.mu == G.FRICTION_MU == Bounds().mu  # the cone the gaits were optimised inside


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"omega": 0.0}, "omega"), ({"omega": 30.0, "f_on": 5.0, "f_off": 6.0}, "f_on"),
     ({"omega": 30.0, "mu": 0.0}, "mu"), ({"omega": 30.0, "k_event": ((0.0,),)}, "k_event"),
     ({"omega": 30.0, "ramp_strides": -1.0}, "ramp_strides"),
     ({"omega": 30.0, "f_min": 0.0}, "f_min"), ({"omega": 30.0, "f_min": -19.1}, "f_min"),
     ({"omega": 30.0, "f_min": float("nan")}, "f_min")],
)
def test_bad_gains_are_a_value_error(kwargs: dict, name: str) -> None:
    """Gains the kernel cannot use are refused when made, with the bad value named."""
    with pytest.raises(ValueError, match=name) as e:
        TrackerGains(**kwargs)
    assert "\n" not in str(e.value)  # one line


def test_bad_gait_timing_is_a_value_error() -> None:
    with pytest.raises(ValueError, match="stance"):
        derive_gains(0.0, 0.2, WEIGHT, 2.0)


@pytest.fixture(scope="module")
def record_i(tmp_path_factory: pytest.TempPathFactory) -> dict:
    traj = load_trajectory("collocated", "I")
    return eventgains.compute_event_gains("I", traj, ClosedLoop)


def test_event_gains_stabilise_the_apex_map(record_i: dict) -> None:
    """On the return map measured at the closed loop's own cycle, the stride feedback puts
    every eigenvalue of the augmented map (speed, height, speed integral) inside the unit
    circle, while without it the speed mode is not contracting (the open loop's largest
    eigenvalue is at least 0.99: the feedback is needed, not decorative). The margin 0.95 on
    the closed loop leaves room for the map's finite-difference error (steps of 0.02 m/s and
    3 mm; the passes' A entries differ by a few per cent)."""
    last = record_i["passes"][-1]
    assert max(last["eig_closed_abs"]) < 0.95
    assert max(last["eig_open_abs"]) >= 0.99
    # placement: a foot further forward slows the next flight (Raibert's sign)
    assert np.asarray(last["B"])[0, 0] < 0.0


def test_reach_bound_is_below_the_steady_cycles(record_i: dict) -> None:
    """The swing toe's reach bound is one acceptable height excursion (1 cm) below the closed
    loop's own steady reach (the predicted COM height excess at the nominal touchdown): run
    with the procedure's gains, the reach at the apexes of strides 15-24 stays within 2 mm
    of bound + 1 cm (measured: within 1.0 mm, the cycle's stride-to-stride scatter), so the
    steady cycle never meets the bound; the excursion it is for, after a -20 N s stance push,
    is -40 mm. The steady reach is a few mm (the reference's touchdown height and the closed
    loop's differ by the steady cycle's own offset: measured +2.2 mm)."""
    from controllers.kernels import _REACH
    from controllers.tracker import RunningTracker

    traj = load_trajectory("collocated", "I")
    gains = eventgains.gains_from_record("I", traj, record_i)
    assert gains.reach_min == record_i["reach_min"]
    steady = gains.reach_min + eventgains.HEIGHT_TOL_M
    assert abs(steady) < 0.01
    loop = ClosedLoop("I", traj, lambda m, t, lim: RunningTracker(m, t, lim, gains))
    loop.start(None)
    ctl, reach = loop.ctl, []
    while ctl.stride < 25:
        n0 = ctl.apexes
        while ctl.apexes == n0:
            assert loop.step() and not loop.fell
        if ctl.stride >= 15:
            reach.append(float(ctl.state.sf[_REACH]))
    assert np.max(np.abs(np.array(reach) - steady)) < 2e-3, reach


@pytest.mark.parametrize("robot", ["I", "II"])
@pytest.mark.parametrize("gait", ["collocated", "collocated@1.50", "collocated@4.50"])
def test_placement_bounds_are_the_cone_and_the_vertical(robot: str, gait: str) -> None:
    """The placement's bounds put the landing leg at its physical limits: moving the landing
    pose's flight outputs by ``u * place_dir`` (the kernel's placement) turns the hip-to-toe
    line from its reference angle to atan(mu) at the forward bound and to the vertical at the
    backward one. Tolerance: 10 % of each turn (the placement direction is the outputs'
    first-order map at the landing pose, and the turns are 0.08-0.39 rad: its second-order
    error moves the toe's height by up to 5 cm and the angle by up to 8 % of the turn). And
    both bounds are wider than the Bryson scale's placement (``input_scales``)."""
    from biped_mj.gait.table import StrideTable
    from biped_mj.robot.model import Biped
    from controllers.kernels import FLIGHT

    model = Biped(robot)
    table = StrideTable.from_trajectory(load_trajectory(gait, robot), model)
    ctl = _tracker_without_limits(model, table)
    back, forward = eventgains.placement_bounds(table, model, G.FRICTION_MU)
    q0 = table.q[-2]
    h = ctl.outputs[FLIGHT]
    m9 = np.vstack([model.joint_matrix[:1], h])

    def leg_angle(u: float) -> float:
        q = q0.copy()
        q[2:] = np.linalg.solve(m9, np.concatenate([[q0[2]], h @ q0[2:]
                                                    + u * ctl.consts.place_dir]))
        return _swing_leg(model, q)[1]

    theta = leg_angle(0.0)
    cone = math.atan(G.FRICTION_MU)
    assert 0.05 < theta < cone - 0.05
    assert leg_angle(forward) == pytest.approx(cone, abs=0.1 * (cone - theta))
    assert leg_angle(back) == pytest.approx(0.0, abs=0.1 * theta)
    speed = load_trajectory(gait, robot).spec.speed_mps
    scale = eventgains.input_scales(table, model, speed)[0]
    assert forward > scale and -back > scale


def test_event_gains_cached_by_gait(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The procedure runs once per gait: the second load reads the cache file keyed on the
    gait's SHA-256 and returns the same gains."""
    monkeypatch.setenv("BIPED_MJ_CACHE", str(tmp_path))
    traj = load_trajectory("collocated", "II")
    a = eventgains.event_gains("II", traj, ClosedLoop)
    files = list((tmp_path / "event_gains").glob("II-*.json"))
    assert files == [eventgains.cache_path("II", traj, ClosedLoop)]
    b = eventgains.event_gains("II", traj, ClosedLoop)
    assert a == b
    assert np.any(np.asarray(a.k_event) != 0.0)
    # the second load is the file's: a record edited on disk comes back as edited
    rec = json.loads(files[0].read_text())
    rec["k_event"] = (2.0 * np.asarray(rec["k_event"])).tolist()
    files[0].write_text(json.dumps(rec))
    c = eventgains.event_gains("II", traj, ClosedLoop)
    assert np.array_equal(np.asarray(c.k_event), 2.0 * np.asarray(a.k_event))

    # another loop class is another closed loop: another key
    class OtherLoop(ClosedLoop):
        pass

    assert eventgains.cache_path("II", traj, OtherLoop) != files[0]


def test_feedforward_ramp_is_the_stride_loops_time_scale() -> None:
    """The feed-forward's start ramp is the speed integral's horizon (one time scale of the
    stride controller, not a second one), and the procedure's probes at its settled cycle
    start past the ramp (else its input matrix B would come out scaled by the ramp)."""
    assert G.FF_RAMP_STRIDES == eventgains.INTEGRAL_STRIDES
    assert eventgains.SETTLE_STRIDES > G.FF_RAMP_STRIDES


def test_feedforward_enters_linearly_over_the_ramp() -> None:
    """At the reference apex state and a zero speed integral the event inputs are r u_ff,
    r = min(stride / ramp_strides, 1): none in the first stride, all from the ramp's end on
    (exact arithmetic: 1e-12 is rounding); a u_ff set on the constants for a stride (the
    procedure's probes) enters in full at any stride."""
    from biped_mj.gait.table import StrideTable
    from biped_mj.robot.model import Biped
    from controllers.kernels import N_U, event_inputs
    from controllers.tracker import RunningTracker

    model = Biped("I")
    table = StrideTable.from_trajectory(load_trajectory("collocated", "I"), model)
    base = derive_gains(table.stance, table.stride - table.stance, WEIGHT, 2.0)
    u_ff = (0.02, 0.004)  # rad, m: inside the default bounds
    gains = TrackerGains(**{**base.__dict__, "x_ref": (2.0, 1.0), "u_ff": u_ff})
    c = RunningTracker(model, table, np.full(8, 1e9), gains).consts
    u = np.zeros(N_U)
    n = G.FF_RAMP_STRIDES
    for stride in (0, 1, 2, int(n), int(n) + 5):
        event_inputs(c, c.x_ref.copy(), 0.0, stride, u)
        np.testing.assert_allclose(u, min(stride / n, 1.0) * np.asarray(u_ff), atol=1e-12)
    c.u_ff[:] = 0.0  # a probe's held inputs: the ramp takes the gains' own u_ff away
    event_inputs(c, c.x_ref.copy(), 0.0, int(n) + 1, u)
    np.testing.assert_allclose(u, 0.0, atol=1e-12)


def _swing_leg(model, q: np.ndarray) -> tuple[float, float]:
    """m and rad: the swing leg's length (hip to swing toe) and angle from the downward
    vertical (toe ahead positive) at paper state ``q`` (11,)."""
    hip, _, _ = model.point("hip", q[None])
    toe, _, _ = model.point("toe_w", q[None])
    d = toe[0] - hip[0]
    return float(np.hypot(*d)), float(np.arctan2(d[0], -d[1]))


@pytest.mark.parametrize("robot", ["I", "II"])
def test_late_landing_holds_the_leg_length(robot: str) -> None:
    """Past the nominal touchdown the flight outputs go on at the landing rates less the
    swing leg's shortening: the leg's length holds (the designed landing retracts it at about
    1 m/s, which a lower floor would meet on a shortened leg) while its angle turns at the
    designed landing rate. Checked by stepping the outputs 1 ms along the late rates from the
    landing pose: tolerance 1e-3 m/s on the length rate (second-order error of the 1 ms step
    on a leg turning at 1.5-1.75 rad/s: about L w^2 dt / 2 = 1.5e-3 m/s at most; the removed
    rate is about 1 m/s) and 2 % on the angle rate (the same step's curvature)."""
    from biped_mj.gait.table import StrideTable
    from biped_mj.robot.model import Biped
    from controllers.kernels import FLIGHT, LATE_SECANT_S
    from controllers.tracker import RunningTracker

    model = Biped(robot)
    table = StrideTable.from_trajectory(load_trajectory("collocated", robot), model)
    ctl = RunningTracker(model, table, np.full(8, 1e9))
    n_sec = int(round(LATE_SECANT_S / table.dtau))
    q_end, q_sec = table.q[-2], table.q[-2 - n_sec]
    l_end, a_end = _swing_leg(model, q_end)
    l_sec, a_sec = _swing_leg(model, q_sec)
    dt_sec = n_sec * table.dtau
    assert (l_end - l_sec) / dt_sec < -0.5  # the design retracts the landing leg
    m9 = np.vstack([model.joint_matrix[:1], ctl.outputs[FLIGHT]])
    dt = 1e-3
    y = ctl.outputs[FLIGHT] @ q_end[2:]
    q = q_end.copy()
    q[2:] = np.linalg.solve(m9, np.concatenate([[q_end[2]], y + dt * ctl.consts.y_late[FLIGHT]]))
    l_late, a_late = _swing_leg(model, q)
    assert abs(l_late - l_end) / dt < 1.5e-3
    assert (a_late - a_end) / dt == pytest.approx((a_end - a_sec) / dt_sec, rel=0.02)


@pytest.mark.parametrize("robot", ["I", "II"])
def test_late_reference_is_c1_and_reaches_the_held_rates(robot: str) -> None:
    """Past the nominal touchdown the flight reference's rates go from the table's landing
    rates (``y_land``, the 2 ms secant) to the held ones (``y_late``, leg length held) as
    exp(-omega late), omega = sqrt(kp) the outputs' own bandwidth: no step of the rates at
    the nominal touchdown (a step is what the PD answered with the toe driven down), the held
    rates after a few 1 / omega, and the position the integral of the rate. Evaluated with
    the kernel's own reference function. (The secant is not quite the table's end rate: it
    lags it by about 1 ms of the landing's acceleration, up to 0.4 rad/s on Robot I.)
    Tolerances: continuity 1e-9 rad/s at 1 ns past the touchdown (the decay's slope, omega
    |dv| <= 400 rad/s^2, times 1 ns); the held rates within exp(-10) of the step at 10 /
    omega; the position against the trapezoid integral of the rate on 2000 steps over 5 /
    omega, 1e-7 rad (its error, (h^2 / 12) omega^2 |dv| 5 / omega, is ~1e-8 rad)."""
    from biped_mj.gait.table import StrideTable
    from biped_mj.robot.model import Biped
    from controllers import kernels as K

    model = Biped(robot)
    table = StrideTable.from_trajectory(load_trajectory("collocated", robot), model)
    ctl = _tracker_without_limits(model, table)
    c, st = ctl.consts, ctl.state
    st.si[K._PHASE] = st.si[K._KEY] = K.FLIGHT
    st.si[K._APEX_DONE] = st.si[K._BLEND_ON] = 0
    st.sf[K._TAU_RATE] = 1.0
    omega = math.sqrt(c.kp)
    dv = c.y_land[K.FLIGHT] - c.y_late[K.FLIGHT]
    assert np.abs(dv).max() > 0.5  # the hold takes a real rate out (the leg's retraction)

    def ref_at(late: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        st.sf[K._TAU] = c.stride + late
        out = np.zeros((3, 8))
        K._reference(c, st, 0.0, out[0], out[1], out[2])
        return out[0].copy(), out[1].copy(), out[2].copy()

    _, r1_0, _ = ref_at(1e-9)
    np.testing.assert_allclose(r1_0, c.y_land[K.FLIGHT], atol=1e-9 * (1 + omega * 10))
    _, r1_far, _ = ref_at(10.0 / omega)
    np.testing.assert_allclose(r1_far, c.y_late[K.FLIGHT], atol=np.exp(-10) * np.abs(dv).max()
                               * 1.001)
    lates = np.linspace(1e-12, 5.0 / omega, 2001)
    rates = np.array([ref_at(x)[1] for x in lates])
    r_end, _, _ = ref_at(1e-12)
    integral = r_end + np.concatenate([np.zeros((1, 8)), np.cumsum(
        0.5 * (rates[1:] + rates[:-1]) * np.diff(lates)[:, None], axis=0)])
    r_last, _, _ = ref_at(lates[-1])
    np.testing.assert_allclose(r_last, integral[-1], atol=1e-7)


def _tracker_without_limits(model, table):  # noqa: ANN001, ANN202
    """The tracker of ``table`` with torque limits out of reach."""
    from controllers.tracker import RunningTracker

    return RunningTracker(model, table, np.full(8, 1e9))


@pytest.mark.parametrize("robot", ["I", "II"])
def test_reference_normal_force_carries_the_weight(robot: str) -> None:
    """The reference's stance normal force (``RunningTracker._normal_force_ref``: m (g + the
    COM's vertical acceleration)) and the designed impact's impulse (m times the COM's
    vertical velocity jump at touchdown) together carry the weight over the stride: their
    impulse is m g T. Tolerance 1 %: the sum over the table's 0.5 ms samples (rectangle rule)
    against a smooth force of 540-2800 N."""
    from biped_mj.gait.table import StrideTable
    from biped_mj.robot.model import Biped
    from controllers.tracker import RunningTracker

    model = Biped(robot)
    table = StrideTable.from_trajectory(load_trajectory("collocated", robot), model)
    fn = RunningTracker(model, table, np.full(8, 1e9))._normal_force_ref()
    _, cv, _ = model.whole_body(table.q[[0, -1]], table.qd[[0, -1]])
    m, g = model.total_mass, model.params.g
    impulse = fn[:-1].sum() * table.dtau + m * (cv[0, 1] - cv[1, 1])
    assert impulse == pytest.approx(m * g * table.stride, rel=0.01)
    # the reference never pulls on the floor: its force is zero at lift-off by design (-0.1 N
    # there on Robot I, the optimiser's tolerance), 1 N allowed for that
    assert fn.min() > -1.0


@pytest.mark.parametrize("e_leg", [0.044, 0.01, -0.03])
def test_blend_never_unloads_a_long_landing_leg(e_leg: float) -> None:
    """The touchdown blend of a support leg that landed ``e_leg`` m longer than the reference
    lasts long enough that pulling it in never asks a shortening acceleration beyond the
    reference's normal force less the touchdown threshold, per the mass, and no longer than
    that (one 2 % growth step less breaks it); a leg that landed short is braked in the
    blend's second half (a shortening acceleration too), under the same bound. Checked on a
    grid 4x finer than the kernel's: tolerance 2 % of the allowance (the acceleration is
    linear in the blend fraction, the force smooth between the kernel's 16 points)."""
    from biped_mj.gait.table import StrideTable
    from biped_mj.robot.model import Biped
    from controllers import kernels as K
    from controllers.tracker import RunningTracker

    model = Biped("I")
    table = StrideTable.from_trajectory(load_trajectory("collocated", "I"), model)
    ctl = RunningTracker(model, table, np.full(8, 1e9))
    c, st = ctl.consts, ctl.state
    grad = c.leg_grad
    st.blend_e0[:] = e_leg * grad / (grad @ grad)  # the least output error of that length
    assert c.leg_grad @ st.blend_e0 == pytest.approx(e_leg, rel=1e-12)
    tb0 = float(ctl.gains.blend_time)
    tb = K._blend_unloading_bound(c, st, tb0, 0.0)

    def worst(tb: float, n: int) -> float:
        x = np.linspace(0.0, 1.0, n)
        short = 6.0 * e_leg * (1.0 - 2.0 * x) / tb**2
        i = np.minimum((x * tb / table.dtau).astype(int), c.fn_ref.size - 1)
        allow = (c.fn_ref[i] - c.f_on) / c.mass
        return float(np.max(short / allow))

    if worst(tb0, 17) <= 1.0:
        assert tb == tb0
        return
    assert tb > tb0
    assert worst(tb, 65) <= 1.02
    assert worst(tb / K.BLEND_GROWTH, 17) > 1.0


@pytest.mark.parametrize("robot", ["I", "II"])
def test_limit_projection_is_the_weighted_least_change(robot: str) -> None:
    """Saturation-aware computed torque (``kernels._limit_project``): at mid-stance of the
    gait with accelerations that ask more than the limits (the reference's plus a 20 rad/s^2
    error on every output, against limits 30 % above the reference's own torques there plus
    30 % of their largest, so that the reference itself is feasible), the re-solved
    accelerations give torques within the limits and a ground force inside the cone with
    F_n >= f_min, and they are the optimum of the same QP solved independently (scipy's
    SLSQP on min sum d^2 / w s.t. the same affine constraints). Tolerances: the constraints
    to the kernel's stopping test (SAT_TOL of each bound's scale), the change to 1 % of its
    norm (the two solvers' stopping tests)."""
    from scipy.optimize import minimize

    from biped_mj.gait.table import StrideTable
    from biped_mj.robot.model import Biped
    from controllers import kernels as K
    from controllers.fastpath import computed_torque_k
    from controllers.kernels import STANCE
    from controllers.tracker import RunningTracker

    model = Biped(robot)
    table = StrideTable.from_trajectory(load_trajectory("collocated", robot), model)
    k = int(round(0.5 * table.stance / table.dtau))
    q, qd = table.q[k].copy(), table.qd[k].copy()
    qd[:2] = 0.0
    probe = RunningTracker(model, table, np.full(8, 1e9))
    c = probe.consts
    y_dd = c.y_ref[STANCE, 2, k]
    cmd0 = y_dd + 20.0
    gf = np.zeros(11)
    computed_torque_k(c.dyn, q, qd, c.basis_p[STANCE], c.basis_n[STANCE], y_dd, False, gf)
    perm = c.dyn.perm[0]
    tau_ref = np.abs(gf[3 + perm])
    limits = 1.3 * tau_ref + 0.3 * tau_ref.max()
    ctl = RunningTracker(model, table, limits)
    c, st = ctl.consts, ctl.state
    computed_torque_k(c.dyn, q, qd, c.basis_p[STANCE], c.basis_n[STANCE], cmd0, False, gf)
    assert np.any(np.abs(gf[3 + perm]) > limits)  # saturated as commanded
    K._force_map(c, st, STANCE)
    amap, off = st.sat[:11, :8].copy(), st.sat[11].copy()
    np.testing.assert_allclose(amap @ cmd0 + off, gf, rtol=1e-9, atol=1e-6)  # affine, exact
    cmd = cmd0.copy()
    assert K._limit_project(c, st, cmd, perm) > 0
    f = amap @ cmd + off
    tol = K.SAT_TOL
    assert np.all(np.abs(f[3 + perm]) <= limits * (1 + tol))
    assert f[1] >= c.f_min * (1 - tol) and abs(f[0]) <= c.mu * f[1] + tol * c.f_min
    w = c.cone_weight
    rows = np.vstack([amap[3 + perm], -amap[3 + perm], [-amap[1]],
                      [amap[0] - c.mu * amap[1]], [-amap[0] - c.mu * amap[1]]])
    bounds = np.concatenate([limits - off[3 + perm], limits + off[3 + perm], [off[1] - c.f_min],
                             [-off[0] + c.mu * off[1]], [off[0] + c.mu * off[1]]])
    sol = minimize(lambda d: float(np.sum(d * d / w)), np.zeros(8),
                   jac=lambda d: 2 * d / w, method="SLSQP",
                   constraints=[{"type": "ineq", "fun": lambda d: bounds - rows @ (cmd0 + d),
                                 "jac": lambda d: -rows}],
                   options={"ftol": 1e-12, "maxiter": 500})
    d_ref = sol.x
    assert np.max(rows @ (cmd0 + d_ref) - bounds) <= 1e-6  # the independent optimum is feasible
    assert np.linalg.norm((cmd - cmd0) - d_ref) <= 0.01 * np.linalg.norm(d_ref)
