"""Both robots run in MuJoCo on their collocated gait (a designed landing: the toe arrives at
0.4 m/s downward): stride stability, contact, pushes, determinism, and the tracker on the
analytic model itself.

Fast settings (20 strides; 100 strides once per robot; the pushes run 30); the main job runs
longer. Tolerances:
- speed within 3 % of the gait's 2.0 m/s over the steady strides;
- stance and flight within 5 % of the gait's 0.267 s and 0.2 s;
- the section state (mid-stance, ``biped_mj.analysis.stability``) converging: its
  stride-to-stride change over the last strides below 1e-3 (rad, rad/s), a hundredth of the
  first strides' change;
- the analytic plant tracks to 5e-3 rad (measured 2.5-2.8 mrad): the error is the test
  plant's own, first order in its semi-implicit Euler step with the torque held over each
  step (halving the 0.25 ms step halves it, to 1.2-1.4 mrad); the stance feedforward's
  neglected tau_dd term accounts for 0.2-0.4 mrad.
"""

from __future__ import annotations

import numpy as np
import pytest

from biped_mj.gait.table import StrideTable
from biped_mj.gait.trajectory import load_trajectory
from biped_mj.params import PARAMS
from biped_mj.robot.bridge import Bridge
from biped_mj.robot.model import Biped
from biped_mj.sim.rollout import simulate
from biped_mj.sim.rules import Push
from controllers.tracker import RunningTracker

ROBOTS = ("I", "II")


@pytest.fixture(scope="module", params=ROBOTS)
def run20(request):
    ro = simulate(request.param, "collocated", strides=20, seed=0, progress=False)
    return ro


SPEED, STANCE, FLIGHT = 2.0, 0.267, 0.2  # the collocated gaits' design (gait files)


def test_twenty_strides_without_a_fall(run20):
    s = run20.summary
    assert not s["fell"], s["fall_reason"]
    assert s["strides_completed"] == 20
    for k in ("qpos", "qvel", "actuator_force", "grf"):
        assert np.isfinite(run20.arrays[k]).all()


def test_speed_and_timing_of_the_designed_cycle(run20):
    s = run20.summary
    assert abs(s["speed_mps"] - SPEED) <= 0.03 * SPEED
    assert abs(s["stance_s"] - STANCE) <= 0.05 * STANCE
    assert abs(s["flight_s"] - FLIGHT) <= 0.05 * FLIGHT


@pytest.mark.parametrize("robot", ROBOTS)
def test_hundred_strides_in_the_bands(robot):
    """100 strides without a fall, speed within 3 % and stance and flight within 5 % of the
    gait's design (measured on seed 0: Robot I 1.998 m/s, 0.270 / 0.201 s; Robot II
    1.997 m/s, 0.272 / 0.201 s)."""
    s = simulate(robot, "collocated", strides=100, seed=1, progress=False).summary
    assert not s["fell"], s["fall_reason"]
    assert abs(s["speed_mps"] - SPEED) <= 0.03 * SPEED
    assert abs(s["stance_s"] - STANCE) <= 0.05 * STANCE
    assert abs(s["flight_s"] - FLIGHT) <= 0.05 * FLIGHT


def _since(t, times):
    """Time since the last of ``times`` at or before each sample (inf before the first)."""
    out = np.full(len(t), np.inf)
    for x in times:
        out = np.where(t >= x, np.minimum(out, t - x), out)
    return out


def test_no_recontact_after_liftoff_and_no_bounce(run20):
    """Contact is the sensors' and the designed landing is rigid: from 2 ms after each
    lift-off (the force decays over the step in which the lift-off is sensed) the toe that
    left carries no force for the whole flight; and from 2 ms after a touchdown to 2 ms
    before the lift-off the support toe never lets go (its force stays above 10 % of body
    weight: no bounce; measured minimum 235-304 N, a third of body weight and more)."""
    from biped_mj.sim.summary import body_weight

    own, flight, inner = _support_toe(run20)
    assert flight.sum() > 3000
    assert own[flight].max() == 0.0
    assert inner.sum() > 3000
    assert own[inner].min() > 0.1 * body_weight()


def _support_toe(ro):
    """The support-labelled toe's normal force (N) per step, and the masks of the flight from
    2 ms after each lift-off and of the stance from 2 ms after each touchdown to 2 ms before
    its lift-off."""
    a, ev = ro.arrays, ro.summary["events"]
    t, fn = a["t"], a["grf"][..., 2]
    own = fn[np.arange(len(t)), a["support"]]
    lift = [x for k, x in ev if k == "liftoff"]
    touch = [x for k, x in ev if k == "touchdown"]
    flight = (a["phase"] == 1) & (_since(t, lift) > 0.002)
    inner = np.zeros(len(t), dtype=bool)
    for t0 in touch:
        t1 = min((x for x in lift if x > t0), default=None)
        if t1 is not None:
            inner |= (t > t0 + 0.002) & (t < t1 - 0.002)
    return own, flight, inner


_UNLOADED_LANDING = pytest.mark.xfail(strict=True, reason=(
    "the gait's designed stance starts unloaded (-3 / -7 N just after the impact): the toe "
    "bounces off 18-19 ms after each touchdown (docs/design.md, section 5)"))


@pytest.mark.parametrize("speed", ["4.00", pytest.param("4.25", marks=_UNLOADED_LANDING),
                                   pytest.param("4.50", marks=_UNLOADED_LANDING)])
def test_fast_family_gaits_land_without_a_bounce(speed):
    """Robot II's fastest family gaits, 20 strides: the support toe stays above 10 % of body
    weight inside every stance, as on the collocated gait. 4.00 m/s holds (its designed
    stance starts at 1853 N); 4.25 and 4.50 m/s do not (their designed normal force starts at
    -3 and -7 N: the rigid impact alone catches the fall and the toe carries almost nothing
    for 15 ms after it; in MuJoCo the toe leaves the floor 18-19 ms after each touchdown, for
    23 and 30 ms, inside the tracker's stance, which lasts the reference's 0.157 and 0.153 s:
    the contact time, the summary's stance, is that much short). A known defect of those two
    gait files, kept visible here (strict: a fix must remove the mark)."""
    from biped_mj.sim.summary import body_weight

    ro = simulate("II", f"collocated@{speed}", strides=20, seed=0, progress=False)
    assert not ro.summary["fell"], ro.summary["fall_reason"]
    own, _, inner = _support_toe(ro)
    assert inner.sum() > 1500
    assert own[inner].min() > 0.1 * body_weight()


def test_landings_on_time_and_loaded(run20):
    """Each steady touchdown comes within 10 ms (5 % of the flight) of the nominal flight time
    and the new support toe carries 5 % of the body weight within 2 ms of it (the landing is
    an impact: measured 3 ms late, loaded at once)."""
    from biped_mj.sim.summary import SETTLE_STRIDES, body_weight

    a, ev = run20.arrays, run20.summary["events"]
    weight = body_weight()
    lift = [t for k, t in ev if k == "liftoff"]
    touch = [t for k, t in ev if k == "touchdown"][SETTLE_STRIDES:-1]
    assert len(touch) >= 15
    for t in touch:
        flight = t - max(x for x in lift if x < t)
        assert abs(flight - FLIGHT) <= 0.05 * FLIGHT, (t, flight)
        i = int(np.searchsorted(a["t"], t))
        support = int(a["support"][i + 1])
        loaded = np.flatnonzero(a["grf"][i:, support, 2] > 0.05 * weight)
        assert loaded.size and a["t"][i + loaded[0]] - a["t"][i] <= 0.002, t


def test_contacts_inside_the_controllers_friction_cone(run20):
    """In stance the support toe's force stays inside the cone |F_t| <= 0.5 F_n that the
    stance torques enforce on the model's prediction (the MJCF's friction is 1.0: slipping
    would need twice that; measured at most 0.27). Loaded samples only (F_n > 10 N; below
    that the elliptic cone's tangential part is noise)."""
    a = run20.arrays
    idx = np.arange(len(a["t"]))
    grf = a["grf"][idx, a["support"]]
    stance = (a["phase"] == 0) & (grf[:, 2] > 10.0)
    assert stance.sum() > 3000
    assert np.all(np.abs(grf[stance, 0]) <= 0.5 * grf[stance, 2])


def test_vertical_impulse_carries_the_weight(run20):
    s = run20.summary
    # over a periodic stride the ground must supply M g T (Newton); 2 % allows for the
    # residual speed and height drift between strides
    assert abs(s["vertical_impulse_over_MgT"] - 1.0) <= 0.02


@pytest.mark.parametrize(
    ("robot", "impulse"),
    [("I", 10.0), ("I", -10.0), ("II", 10.0), ("II", -10.0)],
)
def test_push_is_survived(robot, impulse):
    """A 10 N s push on the torso at the apex of stride 10's flight: no fall, and within 20
    strides the speed is back within 3 % of the gait's (the mean of the last 5 strides). See
    the README for the pushes each robot survives over more seeds."""
    from biped_mj.sim.summary import stride_bounds

    push = Push(stride=10, impulse_x=impulse)  # N s
    ro = simulate(robot, "collocated", strides=30, push=push, seed=0, progress=False)
    assert not ro.summary["fell"], ro.summary["fall_reason"]
    assert ro.summary["strides_completed"] == 30
    a = ro.arrays
    s0, s1 = stride_bounds(a["stride"])[-5][0], stride_bounds(a["stride"])[-1][1]
    speed = (a["qpos"][s1, 0] - a["qpos"][s0, 0]) / (a["t"][s1] - a["t"][s0])
    assert abs(speed - SPEED) <= 0.03 * SPEED


@pytest.mark.parametrize("robot", ROBOTS)
def test_backward_stance_push_lands_on_a_full_leg(robot):
    """-20 N s fore-aft on the torso 20 ms after stride 10's touchdown (a baseline scenario):
    the flight after it is lower than the steady one. The swing toe is drawn up no further
    than an acceptable height excursion (1 cm) below its steady cycle's reach
    (``TrackerGains.reach_min``), so the leg lands early on a longer leg rather than on time
    on one drawn up 4 cm (Robot II, retracted by 4 cm: it landed 4.4 cm lower, falling at
    1.26 instead of 1.03 m/s, the toe at 4 kN, and fell 4 strides later). No fall; the speed
    back within 3 % of the gait's over the last 5 of 30 strides; the hips' downward speed
    at the first landing after the push no more than that of a fall 1 cm (the bound's
    excursion) further than the steady landings before it, sqrt(v_steady^2 + 2 g 0.01)
    (measured: Robot I 1.00 against 1.13, Robot II 0.98 against 1.07 m/s; unbounded 1.36
    and 1.21, and Robot II fell)."""
    from biped_mj.sim.eventgains import HEIGHT_TOL_M
    from biped_mj.sim.scenario import PushSpec, Scenario
    from biped_mj.sim.summary import stride_bounds

    push = PushSpec(stride=10, at="touchdown", offset_s=0.02, impulse_Ns=(-20.0, 0.0))
    ro = simulate(robot, "collocated", strides=30, seed=0, progress=False,
                  scenario=Scenario(pushes=(push,)))
    assert not ro.summary["fell"], ro.summary["fall_reason"]
    a = ro.arrays
    s0, s1 = stride_bounds(a["stride"])[-5][0], stride_bounds(a["stride"])[-1][1]
    speed = (a["qpos"][s1, 0] - a["qpos"][s0, 0]) / (a["t"][s1] - a["t"][s0])
    assert abs(speed - SPEED) <= 0.03 * SPEED
    t_td = np.array([t for kind, t in ro.summary["events"] if kind == "touchdown"])
    vz = a["qvel"][np.searchsorted(a["t"], t_td), 1]  # root z (the torso frame, at the hips)
    steady, after = vz[5:10], vz[10]  # touchdowns 6-10 (the push is 20 ms after the 10th)
    limit = np.sqrt(steady.min() ** 2 + 2.0 * PARAMS.g * HEIGHT_TOL_M)
    assert -after <= limit, (after, steady)


def test_same_seed_same_arrays():
    a = simulate("II", "collocated", strides=3, seed=7, progress=False)
    b = simulate("II", "collocated", strides=3, seed=7, progress=False)
    for k in ("qpos", "qvel", "ctrl", "grf"):
        np.testing.assert_array_equal(a.arrays[k], b.arrays[k])
    c = simulate("II", "collocated", strides=3, seed=8, progress=False)
    n = min(len(a.arrays["qpos"]), len(c.arrays["qpos"]))
    assert not np.array_equal(a.arrays["qpos"][:n], c.arrays["qpos"][:n])


@pytest.mark.parametrize("robot", ROBOTS)
def test_tracker_on_the_analytic_model(robot):
    """No contact model in between: the plant is the paper's stance/flight dynamics itself,
    over one stride up to just before the touchdown (the designed landing is an impact, which
    this rigid plant, relabelled without an impact map, does not model)."""
    model = Biped(robot)
    bridge = Bridge(model)
    table = StrideTable.from_trajectory(load_trajectory("collocated", robot), model)
    limits = np.full(8, 1e9)
    ctl = RunningTracker(model, table, limits)
    ctl.reset(0, 0.0)
    q, qd = table.q[0].copy(), table.qd[0].copy()
    # the paper's toe point is the toe sphere's centre, one radius above the floor (as in the
    # MJCF, and as the tracker's touch and toe-height tests take it)
    r_toe = PARAMS.contact.toe_radius
    q[1] += r_toe
    dt, t = 2.5e-4, 0.0
    support, errs = 0, []
    for _ in range(int(table.stride / dt)):
        qpos, qvel, _ = bridge.to_mujoco(q, qd, None, support)
        toe_w, _, _ = model.point("toe_w", q)
        force = np.zeros(2)  # N: a contact "sensor" for the rigid plant, loaded or not
        force[support] = 1e3 * (ctl.phase == 0)
        force[1 - support] = 1e3 * (ctl.phase == 1 and toe_w[0, 1] <= r_toe)
        u = ctl.control(t, qpos[0], qvel[0], force)
        if ctl.support != support:  # touchdown: relabel the state
            qq, qqd, _ = bridge.from_mujoco(qpos, qvel, None, ctl.support)
            q, qd, support = qq[0], qqd[0], ctl.support
            qd[:2] = 0.0
            qpos, qvel, _ = bridge.to_mujoco(q, qd, None, support)
            u = ctl.control(t, qpos[0], qvel[0], force)
        errs.append(np.abs(ctl.reference_mj - qpos[0, 3:]).max())
        tau = bridge.joints_to_paper(u, support)
        gen = np.zeros(11)
        gen[2:] = model.link_torques(tau)[0]
        phase = "stance" if ctl.phase == 0 else "flight"
        qdd = model.forward_dynamics(q, qd, gen[None], phase)[0]
        qd = qd + dt * qdd  # semi-implicit Euler
        q = q + dt * qd
        t += dt
    errs = np.array(errs)
    n_stride = int(table.stride / dt) - 40  # up to just before the first touchdown
    # one stride with no contact model in between: the analytic plant follows the reference
    assert errs[:n_stride].max() < 5e-3


@pytest.mark.parametrize("robot", ROBOTS)
def test_floquet_multipliers_inside_unit_circle(robot):
    """The return map (mid-stance section, biped_mj.analysis.stability) is contracting: every
    Floquet
    multiplier inside the unit circle. The Jacobian is fitted (total least squares) to 34
    perturbed starts (5e-3 in rad, m, rad/s) followed over 6 strides each. With 1 ms event
    timing the leading multiplier depends on the perturbation size and the settling strides
    (measured over 5e-3 and 1e-2, 8 and 12 strides: Robot I 0.48-0.73, Robot II 0.81-0.88),
    below the bound of 1 throughout."""
    from biped_mj.analysis.stability import floquet

    res = floquet(robot, "collocated", settle=8, eps=5e-3, progress=False)
    assert np.isfinite(res["multipliers_abs"]).all()
    assert res["max_abs_multiplier"] < 1.0


def test_measured_against_analytic(run20):
    """In established single stance the paper's stance model (toe fixed) on the simulated
    trajectory and MuJoCo's sensors agree: F_n within 5 % of its peak, joint power within 10 %
    (RMS), the issue's bounds. The residual is the soft contact: the toe moves ~1 mm, which
    the stance model drops (the floating-base model keeps it and agrees to round-off)."""
    from biped_mj.analysis.metrics import cross_check

    cc = cross_check(run20.robot, run20.arrays)
    assert cc["samples"] > 1000
    assert cc["fn_rms_error_over_peak"] <= 0.05
    assert cc["power_rms_error_over_rms"] <= 0.10


def test_floating_base_model_equals_the_sensors(run20):
    """The analytic floating-base equations on the simulated motion (nothing dropped: the toe's
    motion in the soft contact kept) give MuJoCo's contact-sensor force and actuator power on
    every sample, both robots. Bound 1e-9: the Lagrangian equals MuJoCo's rigid-body dynamics
    to ~1e-14 (test_mujoco), the bridge adds round-off; a wrong frame, sign or sensor would be
    O(1)."""
    from biped_mj.analysis.metrics import cross_check

    cc = cross_check(run20.robot, run20.arrays)
    assert cc["floating_samples"] > 5000
    assert cc["floating_fn_rms_error_over_peak"] <= 1e-9
    assert cc["floating_ft_rms_error_over_peak"] <= 1e-9
    assert cc["floating_power_rms_error_over_rms"] <= 1e-9


def test_energy_is_the_integral_of_the_logged_power(run20):
    """Per-stride E_abs and E_net of the summary equal a direct sum of the logged actuator
    power over the steady strides (rectangle rule at the 1 ms step, same samples), and the
    actuator work in established single stance matches the analytic joint work on
    the simulated motion within 10 % of the absolute work there (the power cross-check's bound,
    integrated; touchdown transients are outside the toe-fixed stance model)."""
    from biped_mj.analysis.metrics import analytic_on_trajectory, single_stance_mask
    from biped_mj.sim.summary import SETTLE_STRIDES, stride_bounds

    a = run20.arrays
    bounds = [b for b in stride_bounds(a["stride"]) if a["stride"][b[0]] >= SETTLE_STRIDES]
    assert bounds
    p = a["actuator_force"] * a["actuator_velocity"]
    dt = a["t"][1] - a["t"][0]
    e_abs = np.mean([np.abs(p[s0:s1]).sum() * dt for s0, s1 in bounds])
    e_net = np.mean([p[s0:s1].sum() * dt for s0, s1 in bounds])
    assert run20.summary["energy_abs_J_per_stride"] == pytest.approx(e_abs, rel=1e-12)
    assert run20.summary["energy_net_J_per_stride"] == pytest.approx(e_net, rel=1e-12, abs=1e-9)
    sel = single_stance_mask(a)
    w_an = analytic_on_trajectory(run20.robot, a)["power"][sel].sum() * dt
    w_mj = p[sel].sum(axis=1).sum() * dt
    assert abs(w_an - w_mj) <= 0.1 * np.abs(p[sel]).sum() * dt


@pytest.mark.parametrize("robot", ROBOTS)
def test_unseen_step_up_and_ramp_up_are_run_over(robot):
    """Contact is the sensors' force, not a floor height: a 2 cm step up at 6 m (about stride 6)
    and a 2 degree ramp up, neither known to the controller, are run over for 15 strides
    (the controller built for the flat floor at z = 0 fell at the first landing on them)."""
    from biped_mj.sim.scenario import Scenario

    for terrain in ({"steps": [{"at_m": 6.0, "height_m": 0.02}]}, {"slope_deg": 2.0}):
        scenario = Scenario.from_json({"terrain": terrain})
        s = simulate(robot, "collocated", strides=15, seed=0, progress=False,
                     scenario=scenario).summary
        assert not s["fell"], (terrain, s["fall_reason"])


def test_first_liftoff_not_while_standing_at_the_start():
    """A run starts at the reference's mid-stance, where the early lift-off test's phase
    condition (tau past half the stance) already holds; on Robot II collocated@2.75 the toe
    force bounces in the first physics steps (57 -> 0 -> 437 N). The unload counts as a
    lift-off only after half a stance in this stance, so the first lift-off is not before
    the half stance the reference has left (exact: the rule itself, no tolerance)."""
    traj = load_trajectory("collocated@2.75", "II")
    table = StrideTable.from_trajectory(traj, Biped("II"))
    ro = simulate("II", traj, strides=1, seed=0, progress=False)
    liftoffs = [t for kind, t in ro.summary["events"] if kind == "liftoff"]
    assert liftoffs and liftoffs[0] > 0.5 * table.stance


def test_feedforward_ramped_in_at_the_start():
    """Robot II collocated@2.00: with the steady placement (about -0.02 rad) applied in full
    from the first landings the stance halved (0.135 vs 0.288 s) and it fell within 1-3
    strides; ramped in, it runs 20 strides with every stance within 20 % of the gait's
    (measured at most +13 %, the first one from the mid-stance start; the defect was -53 %)."""
    traj = load_trajectory("collocated@2.00", "II")
    table = StrideTable.from_trajectory(traj, Biped("II"))
    ro = simulate("II", traj, strides=20, seed=0, progress=False)
    s = ro.summary
    assert not s["fell"], s["fall_reason"]
    ev = s["events"]
    tds = [t for kind, t in ev if kind == "touchdown"]
    los = [t for kind, t in ev if kind == "liftoff"][1:]
    stances = np.array([lo - td for td, lo in zip(tds, los, strict=False)])
    assert len(stances) >= 19
    assert np.all(np.abs(stances / table.stance - 1.0) < 0.2), stances
