"""The energy breakdown (``analysis.energy_breakdown``): it regroups E_abs exactly, and with a
knee spring the motors' work plus the springs' energy balance the motion's energy.

- Cells against the total and against ``analyze``: the same products summed in another order,
  so 1e-12 relative (round-off of ~10^4 terms is ~1e-13).
- Work-energy per phase with a spring: composite Gauss-Legendre on each phase, as
  tests/test_analyze.py's balance without springs (errors ~1e-9 relative; 1e-6 leaves margin
  while a spring power missing or of the wrong sign shows at order 1e-1).
"""

from __future__ import annotations

import numpy as np
import pytest

from biped_mj.analysis.energy_breakdown import (
    JOINTS,
    LEGS,
    PHASES,
    breakdown_of_samples,
    energy_breakdown,
    joint_powers,
)
from biped_mj.analysis.inverse_dynamics import analyze
from biped_mj.gait.trajectory import load_trajectory
from biped_mj.params import ROBOTS, KneeSprings, with_springs
from biped_mj.robot.model import Biped

SPRINGS = {"I": KneeSprings.of("I", 300.0, 0.4), "II": KneeSprings.of("II", 2.0e4, 0.05)}
N_PER_STRIDE = 200  # enough for the identities (they hold at any sample count)


def _gauss(a: float, b: float, panels: int, order: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre nodes and weights on [a, b]."""
    x, w = np.polynomial.legendre.leggauss(order)
    e = np.linspace(a, b, panels + 1)
    mid, half = (e[1:] + e[:-1]) / 2, (e[1:] - e[:-1]) / 2
    return (mid[:, None] + half[:, None] * x).ravel(), (half[:, None] * w).ravel()


@pytest.mark.parametrize("robot", ROBOTS)
def test_cells_sum_to_e_abs(robot: str) -> None:
    """Without a spring the cells sum to E_abs, which is ``analyze``'s; every cell is >= 0 and
    the table has every joint, leg and phase once."""
    b = energy_breakdown(robot, "consistent", n_per_stride=N_PER_STRIDE)
    _, summary = analyze(robot, "consistent", n_per_stride=N_PER_STRIDE)
    assert b.total() == pytest.approx(b.e_abs, rel=1e-12, abs=0)
    assert b.e_abs == pytest.approx(summary["energy_abs_J_per_stride"], rel=1e-12, abs=0)
    assert b.e_abs == pytest.approx(b.e_abs_total_torque, rel=1e-12, abs=0)
    assert sum(b.by_joint.values()) == pytest.approx(b.e_abs, rel=1e-12, abs=0)
    assert min(b.cells.values()) >= 0.0 and b.spring_abs == 0.0
    assert {(j, lg) for j, lg, _ in b.cells} == {
        (j, lg) for j in JOINTS for lg in LEGS if (j == "shoulder") == (lg == "arms")}
    assert {ph for _, _, ph in b.cells} == set(PHASES)
    text = b.table()
    assert f"{b.e_abs:.1f}" in text and "| knee | stance_leg |" in text


@pytest.mark.parametrize("robot", ROBOTS)
def test_motor_work_and_spring_energy_balance(robot: str) -> None:
    """With a knee spring, on each phase of the paper gait: int (P_motor + P_toe + F . v_base)
    dt = delta (kinetic + gravity + spring energy); the spring's work is minus its energy
    change; and the breakdown's cells still sum to the motors' E_abs."""
    model = Biped(robot, with_springs(SPRINGS[robot]))
    tr = load_trajectory("paper", robot)
    ts, tf = tr.spec.stance_s, tr.spec.flight_s
    eps = 1e-10
    for a, b in ((0.0, ts), (ts, ts + tf)):
        t, w = _gauss(a + eps, b - eps, 200)
        d = joint_powers(model, tr, t)
        base = np.einsum("ni,ni->n", d["F"], d["qd"][:, :2])
        motor = float(((d["power_motor"].sum(1) + d["toe_power"] + base) * w).sum())
        spring = float((d["power_spring"].sum(1) * w).sum())
        ends = tr.sample(np.array([a + eps, b - eps]))
        energy = model.kinetic_energy(ends.q, ends.qd) + model.potential_energy(ends.q)
        v_s = model.spring_energy(ends.q)
        scale = float(np.abs(energy).max())
        assert abs(v_s[1] - v_s[0]) > 1.0  # the spring is loaded and unloaded: a real test
        assert abs(motor - (energy[1] - energy[0])) < 1e-6 * scale
        assert abs(spring + (v_s[1] - v_s[0])) < 1e-6 * scale
        bd = breakdown_of_samples(model, d, w)
        assert bd.total() == pytest.approx(bd.e_abs, rel=1e-12, abs=0)
        assert bd.e_abs != pytest.approx(bd.e_abs_total_torque, rel=1e-3)  # the spring acts
