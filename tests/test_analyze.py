"""Inverse dynamics along the paper gait, against an independent Lagrangian and physics laws."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import paper_reference as pr
import pytest

from biped_mj.analysis.inverse_dynamics import (
    REFERENCE_FIELDS,
    analyze,
    inverse_dynamics,
    sample_times,
)
from biped_mj.app.commands import analyze_cmd
from biped_mj.gait.trajectory import load_trajectory
from biped_mj.params import PARAMS, ROBOTS
from biped_mj.robot.model import JOINT_NAMES, Biped


@pytest.fixture(scope="module", params=ROBOTS, ids=lambda r: f"robot{r}")
def result(request: pytest.FixtureRequest) -> tuple[str, dict, dict]:
    ref, summary = analyze(request.param, "paper", n_per_stride=400)
    return request.param, ref, summary


def _gauss(a: float, b: float, panels: int, order: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre nodes and weights on [a, b]."""
    x, w = np.polynomial.legendre.leggauss(order)
    e = np.linspace(a, b, panels + 1)
    mid, half = (e[1:] + e[:-1]) / 2, (e[1:] - e[:-1]) / 2
    return (mid[:, None] + half[:, None] * x).ravel(), (half[:, None] * w).ravel()


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


# --------------------------------------------------------- against the paper's equations
def test_link_torques_ground_force_toe_moment_match_independent_lagrangian(result) -> None:
    # Same equations derived two ways (term sums vs sympy's Lagrange equations); 1e-5
    # relative is the acceptance bound, the two agree to round-off (~1e-14).
    robot, ref, _ = result
    gen = pr.generalized_forces(robot, ref["q"], ref["qd"], ref["qdd"], ref["phase"])
    assert _rel(ref["T_link"], gen[:, 2:]) < 1e-5
    assert _rel(ref["F"], gen[:, :2]) < 1e-5
    t_joint, toe = pr.joint_torques(robot, gen[:, 2:])
    assert _rel(ref["T_joint"], t_joint) < 1e-5
    assert _rel(ref["toe_moment"], toe) < 1e-5


def test_toe_moment_matches_newton_euler_about_the_toe(result) -> None:
    # An unrelated route: the angular momentum balance about the fixed toe. The ground's
    # counter-clockwise moment is minus the clockwise toe_moment of Biped.joint_torques.
    robot, ref, _ = result
    st = ref["phase"] == 0
    ne = pr.toe_moment_newton_euler(robot, ref["q"][st], ref["qd"][st], ref["qdd"][st])
    assert _rel(-ref["toe_moment"][st], ne) < 1e-5


def test_ground_force_is_newton_on_the_whole_body(result) -> None:
    # F = sum m_i (a_ci + g y) with the independent COM positions differentiated twice.
    robot, ref, _ = result
    st = np.flatnonzero(ref["phase"] == 0)[5:-5]
    tr = load_trajectory("paper", robot)
    h = 1e-5
    masses = Biped(robot).masses

    def com_at(t: np.ndarray) -> np.ndarray:
        s = tr.sample(t)
        q = s.q.copy()
        q[:, :2] = ref["q"][st, :2]  # the stance model's fixed toe
        return np.einsum("i,nix->nx", masses, pr.coms(robot, q))

    t = ref["t"][st]
    acc = (com_at(t + h) - 2 * com_at(t) + com_at(t - h)) / h**2
    f = acc + np.array([0.0, PARAMS.g]) * masses.sum()
    # second differences at h = 1e-5 s: round-off 1e-16 / h^2 ~ 1e-6 m/s^2 times 65 kg
    np.testing.assert_allclose(ref["F"][st], f, atol=2e-3 * np.abs(f).max())


# ------------------------------------------------------------------------ physics laws
@pytest.mark.parametrize("robot", ROBOTS)
def test_work_energy_and_momentum_per_phase(robot: str) -> None:
    # Inverse dynamics must satisfy, on each phase, int Q.qd dt = delta (T + V) and
    # int F dt = M delta v_com + M g T_phase (Gauss-Legendre, errors ~1e-9 relative).
    model = Biped(robot)
    tr = load_trajectory("paper", robot)
    ts, tf = tr.spec.stance_s, tr.spec.flight_s
    eps = 1e-10
    for a, b in ((0.0, ts), (ts, ts + tf)):
        t, w = _gauss(a + eps, b - eps, 200)
        d = inverse_dynamics(model, tr, t)
        gen = np.column_stack([d["F"], d["T_link"]])
        work = float((np.einsum("ni,ni->n", gen, d["qd"]) * w).sum())
        ends = tr.sample(np.array([a + eps, b - eps]))
        energy = model.kinetic_energy(ends.q, ends.qd) + model.potential_energy(ends.q)
        assert abs(work - (energy[1] - energy[0])) < 1e-6 * float(np.abs(energy).max())
        _, cv, _ = model.whole_body(ends.q, ends.qd)
        impulse = (d["F"] * w[:, None]).sum(axis=0)
        mass = model.total_mass
        expected = mass * (cv[1] - cv[0]) + np.array([0.0, mass * PARAMS.g * (b - a)])
        np.testing.assert_allclose(impulse, expected, atol=1e-6 * mass * PARAMS.g * (b - a))


def test_energy_equals_the_integral_of_the_power(result) -> None:
    # The summary's midpoint rule (400 samples per stride here) against composite Gauss on
    # each phase (|P| has kinks where a joint's power changes sign: 2e-4 covers the midpoint
    # rule's h^2 error at them).
    robot, _, summary = result
    model = Biped(robot)
    tr = load_trajectory("paper", robot)
    ts, tf = tr.spec.stance_s, tr.spec.flight_s
    parts = [_gauss(a, b, 1500) for a, b in ((0.0, ts), (ts, ts + tf))]
    t = np.concatenate([p[0] for p in parts])
    w = np.concatenate([p[1] for p in parts])
    p = inverse_dynamics(model, tr, t)["power"]
    e_abs = float((np.abs(p).sum(axis=1) * w).sum())
    e_pos = float((np.maximum(p, 0.0).sum(axis=1) * w).sum())
    e_net = float((p.sum(axis=1) * w).sum())
    assert abs(summary["energy_abs_J_per_stride"] - e_abs) < 2e-4 * e_abs
    assert abs(summary["energy_pos_J_per_stride"] - e_pos) < 2e-4 * e_abs
    assert abs(summary["energy_net_J_per_stride"] - e_net) < 2e-4 * e_abs
    assert e_abs >= e_pos >= max(e_net, 0.0)
    assert summary["energy_pos_J_per_stride"] - summary["energy_net_J_per_stride"] == (
        pytest.approx(summary["energy_abs_J_per_stride"] - summary["energy_pos_J_per_stride"],
                      rel=1e-9)
    )  # E_abs = E_pos + E_neg, E_net = E_pos - E_neg


def test_joint_power_plus_toe_power_is_link_power(result) -> None:
    # Virtual work: T_l . qd = tau . omega + toe_moment * d(-q1)/dt (all samples).
    robot, ref, _ = result
    model = Biped(robot)
    omega = ref["qd"][:, 2:] @ model.joint_matrix[1:].T
    lhs = np.einsum("ni,ni->n", ref["T_link"], ref["qd"][:, 2:])
    rhs = np.einsum("ni,ni->n", ref["T_joint"], omega) - ref["toe_moment"] * ref["qd"][:, 2]
    np.testing.assert_allclose(lhs, rhs, atol=1e-9 * np.abs(lhs).max())


def test_flight_residual_moment_is_the_residual_wrench_about_the_com(result) -> None:
    # In flight the residual wrench is F at the base toe plus the couple -toe_moment
    # (counter-clockwise); its moment about the COM must be the rate of angular momentum.
    robot, ref, summary = result
    model = Biped(robot)
    tr = load_trajectory("paper", robot)
    fl = ref["phase"] == 1
    d = inverse_dynamics(model, tr, ref["t"][fl])
    r = ref["q"][fl, :2] - d["com"]
    moment = -ref["toe_moment"][fl] + r[:, 0] * ref["F"][fl, 1] - r[:, 1] * ref["F"][fl, 0]
    np.testing.assert_allclose(d["com_moment"], moment, atol=1e-9 * np.abs(moment).max())
    assert summary["flight_residual_moment_about_com_max_Nm"] == pytest.approx(
        np.abs(moment).max(), rel=1e-12)


# --------------------------------------------------------------- exported data, CLI
def test_reference_fields_and_conventions(tmp_path: Path) -> None:
    out = analyze_cmd("II", "paper", tmp_path / "out", figures=False)
    data = np.load(out / "reference.npz")
    assert sorted(data.files) == sorted(REFERENCE_FIELDS)
    n = len(data["t"])
    assert str(data["robot"]) == "II"
    for k, shape in {"q": (n, 11), "qd": (n, 11), "qdd": (n, 11), "T_link": (n, 9),
                     "T_joint": (n, 8), "F": (n, 2), "toe_moment": (n,), "phase": (n,),
                     "stride": (n,)}.items():
        assert data[k].shape == shape, k
    t, phase, stride = data["t"], data["phase"], data["stride"]
    assert (np.diff(t) > 0).all() and t[0] >= 0
    np.testing.assert_array_equal(np.unique(stride), [0, 1])
    for k in (0, 1):  # each stride: stance, then flight
        ph = phase[stride == k]
        assert ph[0] == 0 and ph[-1] == 1 and (np.diff(ph) >= 0).all()
    st = phase == 0
    assert (data["qd"][st, :2] == 0).all() and (data["qdd"][st, :2] == 0).all()
    summary = json.loads((out / "summary.json").read_text())
    for key in ("energy_abs_J_per_stride", "energy_pos_J_per_stride",
                "energy_net_J_per_stride", "ngrf_peak_N", "toe_moment_max_Nm",
                "flight_residual_force_max_N", "flight_residual_moment_about_com_max_Nm",
                "toe_drift_max_m", "gait"):
        assert key in summary, key
    assert summary["joint_names"] == list(JOINT_NAMES)
    assert summary["joint_units"][1] == "N" and summary["joint_units"][0] == "N m"
    assert summary["ngrf_peak_N"] == pytest.approx(data["F"][st, 1].max())


def test_failed_analysis_leaves_nothing(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(ValueError):
        analyze_cmd("I", str(bad), tmp_path / "out", figures=False)
    assert not (tmp_path / "out").exists()
    assert list(tmp_path.iterdir()) == [bad]


def test_sample_count_validation() -> None:
    tr = load_trajectory("paper", "I")
    with pytest.raises(ValueError, match="n_per_stride"):
        sample_times(tr, 2)


def test_impulse_bound_holds_whatever_the_knees(result) -> None:
    # Over a periodic stride the vertical impulse of the ground (plus any flight residual)
    # balances gravity: mean stance F_n = M g T_stride / T_stance (1.75 body weights); the
    # small remainder is the velocity jump where the spline toe is not exactly at rest.
    _, ref, summary = result
    mean_bw = summary["ngrf_mean_stance_N"] / summary["body_weight_N"]
    bound = PARAMS.run.stride / PARAMS.run.stance
    assert bound == pytest.approx(1.749, abs=1e-3)
    remainder = summary["ngrf_impulse_bound_Ns"] - summary["ngrf_impulse_per_stride_Ns"]
    assert abs(remainder) < 0.1 * summary["ngrf_impulse_bound_Ns"]
    assert abs(mean_bw - bound) < 0.1 * bound


# ----------------------------------------------------------------- figures and report
def test_paper_figures_are_written(tmp_path: Path) -> None:
    from biped_mj.analysis.paper_figures import FIGURE_NAMES, paper_figures

    res = {r: analyze(r, "paper", n_per_stride=200) for r in ROBOTS}
    paths = paper_figures({r: v[0] for r, v in res.items()}, {r: v[1] for r, v in res.items()},
                          tmp_path)
    assert sorted(p.name for p in paths) == sorted(FIGURE_NAMES.values())
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_report_has_every_claim_and_takes_later_sections(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from biped_mj.analysis import report

    monkeypatch.setattr(report, "gait_path", lambda name, robot: tmp_path / f"none_{robot}")
    path = report.write_report(
        tmp_path / "R.md", closed_loop={"I": {"energy_abs_J_per_stride": 812.5}},
        extra_sections=[("Stability", "Floquet multipliers inside the unit circle.")],
    )
    text = path.read_text()
    for needle in ("1.108 kJ", "0.527 kJ", "nearly 4", "0.427 s", "0.467 s", "1.75 BW",
                   "human measurements", "Recovery-leg torques", "start and end of stance",
                   "consistent gait file is not generated for Robot I and II",
                   "biped-mj gait optimize --robot R", "812.500", "## Stability",
                   "Munro", "Cavanagh"):
        assert needle in text, needle
