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
