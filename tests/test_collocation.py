"""Direct collocation (``biped_mj.gait.collocation``) and its CasADi model.

- The CasADi equations of motion (``gait.casadi_model``) equal ``robot.model.Biped``'s to
  round-off at random states (inverse dynamics, mass matrix, points), both robots.
- The slaving and swap matrices are the project's conventions (Eqs 13, 14; leg relabelling).
- A coarse collocation (few nodes) solves and meets its own constraints; its gait file loads
  through the spline + inverse-kinematics pipeline.
"""

from __future__ import annotations

import numpy as np
import pytest

from biped_mj.gait.casadi_model import CasadiBiped, slave_matrix, swap_matrix
from biped_mj.params import PARAMS
from biped_mj.robot.model import Biped, col

ROBOTS = ("I", "II")


def _states(robot: str, n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.2, 1.2, (n, 11))
    qd = rng.normal(0.0, 3.0, (n, 11))
    qdd = rng.normal(0.0, 30.0, (n, 11))
    if robot == "II":
        lo, hi = PARAMS.ranges.knee_slide
        for c in (col(3), col(5)):
            q[:, c] = rng.uniform(lo, hi, n)
    return q, qd, qdd


@pytest.mark.parametrize("robot", ROBOTS)
def test_casadi_model_matches_analytic_model(robot):
    cm, m = CasadiBiped(robot), Biped(robot)
    q, qd, qdd = _states(robot, 40, seed=3)
    ref = m.generalized_forces(q, qd, qdd, "flight")
    got = cm.inverse_dynamics_np(q, qd, qdd)
    assert np.abs(got - ref).max() <= 1e-12 * np.abs(ref).max()
    # stance: the same expression with the base rates zero
    qd[:, :2] = qdd[:, :2] = 0.0
    ref = m.generalized_forces(q, qd, qdd, "stance")
    got = cm.inverse_dynamics_np(q, qd, qdd)
    assert np.abs(got - ref).max() <= 1e-12 * np.abs(ref).max()
    mm = m.mass_matrix(q)
    assert np.abs(cm.mass_matrix_np(q) - mm).max() <= 1e-12 * np.abs(mm).max()
    pts = m.points(q)
    for i, qi in enumerate(q[:5]):
        p = np.asarray(cm.points(qi))
        for k, name in enumerate(m.point_names):
            np.testing.assert_allclose(p[:, k], pts[name][i], atol=1e-14)
        _, v, _ = m.point("toe_w", qi, qd[i])
        np.testing.assert_allclose(np.asarray(cm.toe_w_jacobian(qi)) @ qd[i], v[0], atol=1e-12)


@pytest.mark.parametrize("robot", ROBOTS)
def test_slaving_and_swap(robot):
    z, s = slave_matrix(robot), swap_matrix(robot)
    qr = np.arange(9.0)
    q = z @ qr
    assert q[col(8)] == q[col(4)]
    assert q[col(9)] == q[col(3) if robot == "I" else col(2)]
    # swapping twice is the identity on the angles; the arms stay slaved after a swap
    np.testing.assert_array_equal((s @ s)[2:, 2:], np.eye(7))
    qn = z @ (s @ qr)
    assert qn[col(8)] == qn[col(4)] and qn[col(9)] == qn[col(3) if robot == "I" else col(2)]


# ----------------------------------------------------------------- the shipped gaits, checked
# independently: the file through the spline + inverse-kinematics pipeline, the dynamics from
# the sympy Lagrangian of tests/paper_reference.py on a 0.25 ms grid. Tolerances (stated):
# outside +-2 ms of touchdown (the rigid impact's velocity jump, which C2 splines cannot carry;
# the graded breakpoints confine their ringing to < 2 ms) toe moment <= 10 N m, flight force
# <= 30 N and moment <= 40 N m (measured 6.0 / 4.7 N m, 17.6 / 20.3 N, 6.6 / 28.8 N m for
# I / II: the Hermite-Simpson motion between collocation points, not round-off), F_n >= -0.2 %
# body weight, |F_t| <= 0.55 F_n where F_n > 1 % body weight, periodic with the legs swapped to
# 1e-9, the landing toe's velocity extrapolated to touchdown within 0.05 m/s of (0, -U), the
# lifted toe >= 1 cm 30 ms after lift-off.
@pytest.fixture(scope="module", params=ROBOTS)
def shipped(request):
    import paper_reference as ref

    from biped_mj.gait.trajectory import load_trajectory

    robot = request.param
    traj = load_trajectory("collocated", robot)
    t = np.arange(0.0, traj.cycle_s, 2.5e-4)
    s = traj.sample(t)
    gf = np.vstack([
        ref.generalized_forces(robot, s.q[i:i + 500], s.qd[i:i + 500], s.qdd[i:i + 500],
                               s.phase[i:i + 500])
        for i in range(0, len(t), 500)
    ])
    _, toe = ref.joint_torques(robot, gf[:, 2:])
    local = np.mod(t, traj.stride_s)
    away = (local > 2e-3) & (local < traj.stride_s - 2e-3)
    return robot, traj, s, gf, toe, away


def test_shipped_collocated_gait_dynamics(shipped):
    robot, traj, s, gf, toe, away = shipped
    st, fl = (s.phase == 0) & away, (s.phase == 1) & away
    assert np.abs(toe[st]).max() <= 10.0
    assert np.abs(gf[fl, :2]).max() <= 30.0
    assert np.abs(toe[fl]).max() <= 40.0
    weight = Biped(robot).total_mass * PARAMS.g
    fn, ft = gf[st, 1], gf[st, 0]
    assert fn.min() >= -2e-3 * weight
    loaded = fn > 0.01 * weight
    assert np.all(np.abs(ft[loaded]) <= 0.55 * fn[loaded])
    assert traj.spec.extra["method"].startswith("collocation")
    lam_t, lam_n = traj.spec.extra["touchdown"]["impulse_Ns"]
    assert lam_n > 0 and abs(lam_t) <= 0.5 * lam_n + 1e-6  # on the cone edge: solver tol


def test_shipped_collocated_gait_events(shipped):
    robot, traj, *_ = shipped
    model, spec = Biped(robot), traj.spec
    big_t = traj.stride_s
    tt = np.linspace(0.01, big_t - 0.01, 7)
    a, b = traj.sample(tt), traj.sample(tt + big_t)
    np.testing.assert_allclose(b.q[:, 2:], a.q[:, 2:], atol=1e-9)
    np.testing.assert_allclose(b.qd[:, 2:], a.qd[:, 2:], atol=1e-9)
    u = spec.extra["collocation"]["touchdown_speed"]
    e = traj.sample(big_t - np.array([4e-3, 8e-3]))
    _, v, _ = model.point("toe_w", e.q, e.qd)
    np.testing.assert_allclose(2 * v[0] - v[1], [0.0, -u], atol=0.05)
    lift = traj.sample(np.array([spec.stance_s + 0.03]))
    assert lift.q[0, 1] >= 0.0099


@pytest.mark.parametrize("robot", ["II"])
def test_coarse_collocation_converges(robot):
    from biped_mj.gait.collocation import Settings, optimize_collocation, to_gait_spec
    from biped_mj.gait.trajectory import GaitTrajectory

    res = optimize_collocation(robot, "paper", Settings(n_stance=8, n_flight=6))
    assert res.success, res.status
    assert res.constraint_violation <= 1e-6
    GaitTrajectory(to_gait_spec(res), robot)  # validates through the common pipeline


# ------------------------------------------------- free timing, the speed family, file size
@pytest.fixture(scope="module")
def coarse_family():
    """A coarse two-speed family of Robot II (8 + 6 intervals; about 14 s on 2 cores)."""
    from biped_mj.gait.collocation import Settings
    from biped_mj.gait.family import solve_family

    settings = Settings(n_stance=8, n_flight=6)
    records, strides = solve_family("II", [2.0, 2.25], settings=settings)
    return settings, records, strides


def test_free_timing_is_per_metre_inside_human_bounds(coarse_family):
    settings, records, strides = coarse_family
    assert all(r.success for r in records), [r.status for r in records]
    lo_s, hi_s = settings.stance_range
    lo_f, hi_f = settings.flight_range
    assert (lo_s, hi_s, lo_f, hi_f) == (0.15, 0.35, 0.05, 0.25)
    for r in records:
        assert lo_s - 1e-6 <= r.stance_s <= hi_s + 1e-6
        assert lo_f - 1e-6 <= r.flight_s <= hi_f + 1e-6
        # per metre, not per stride: the stride is not driven to the shortest one allowed
        assert r.stance_s > lo_s + 0.05
        assert r.stride_length_m == pytest.approx(r.speed_mps * (r.stance_s + r.flight_s))
        weight = Biped("II").total_mass * PARAMS.g
        assert r.cost_of_transport == pytest.approx(
            r.e_abs_J_per_stride / (weight * r.stride_length_m))
    # the flight's lower bound binds (no elastic storage: every bounce costs work twice)
    assert any("flight at its lower bound" in b for b in records[0].on_bounds)


def test_family_continues_from_the_neighbour(coarse_family):
    _, records, strides = coarse_family
    assert [r.speed_mps for r in records] == [2.0, 2.25]
    assert records[0].warm_from is None and records[1].warm_from == 2.0
    assert records[1].how.startswith("warm")
    assert records[1].iterations < records[0].iterations
    assert set(strides) == {2.0, 2.25}
    assert strides[2.25].speed == 2.25


def test_family_gait_file_small_and_energy_reproduced(coarse_family, tmp_path):
    """A family file (3 ms breakpoints away from touchdown, values rounded to 1e-7) stays
    small, and `analyze` finds the optimiser's E_abs within 10 % (not 2 %: see below)."""
    from biped_mj.analysis.inverse_dynamics import analyze
    from biped_mj.app.commands import FAMILY_DECIMALS, FAMILY_STEP_S
    from biped_mj.gait.collocation import to_gait_spec
    from biped_mj.gait.spec import save_gait

    _, _, strides = coarse_family
    st = strides[2.0]
    path = save_gait(to_gait_spec(st, step=FAMILY_STEP_S, decimals=FAMILY_DECIMALS),
                     tmp_path / "g.json")
    assert path.stat().st_size < 150_000
    summary = analyze("II", str(path))[1]
    # measured: +7 % on this coarse grid, +3 % on the default one (14 + 10 intervals), at
    # analyze's 1000 samples a stride; the excess grows with finer sampling (the splines
    # through the touchdown's velocity jump), so it is a bound on the file, not a convergence
    assert summary["energy_abs_J_per_stride"] == pytest.approx(st.e_abs, rel=0.10)


def test_parse_speeds():
    from biped_mj.gait.family import parse_speeds

    assert parse_speeds("1.5:4.5:0.25") == [1.5 + 0.25 * k for k in range(13)]
    assert parse_speeds("3,2") == [2.0, 3.0]
    for bad in ("4:1:0.5", "1:2:0", "a:b:c", "0.1,2", ""):
        with pytest.raises(ValueError, match="--speeds"):
            parse_speeds(bad)


def test_report_compares_energy_on_the_collocated_gaits():
    from biped_mj.analysis.report import PAPER, _collocated_section

    text, found = _collocated_section()
    assert set(found) == {"I", "II"}
    ratio = found["I"]["energy_abs_J_per_stride"] / found["II"]["energy_abs_J_per_stride"]
    assert f"| {ratio:.2f} |" in text and f"{PAPER['energy_ratio']:.2f}" in text
    assert "per stride (speed and timing fixed)" in text


def test_bench_collocation_row_skipped_when_quick():
    from biped_mj.app.bench import BENCHMARKS, bench_collocation

    assert bench_collocation in BENCHMARKS
    assert bench_collocation(True) == []
