"""The shipped consistent gaits are physically possible, checked independently of the optimiser.

The check reads the gait file through the common spline + inverse-kinematics pipeline
(``biped_mj.gait.spec``) and evaluates the dynamics with the independent sympy Lagrangian of
``tests/paper_reference.py``, on a dense grid (0.25 ms, four times finer than the file's
breakpoints), so nothing of the optimiser's residual bookkeeping is reused.

Tolerances are the issue's acceptance bounds: toe moment <= 1 N m, flight force <= 1 N and
moment <= 1 N m (the optimiser's own targets are half of these; what remains is the cubic
re-interpolation of 1 ms breakpoints), F_n >= -1e-4 body weight (the same re-interpolation
where F_n -> 0 at the stride's ends: measured -3.7e-5), |F_t| <= 0.8 F_n wherever F_n is above
1 % of body weight (at touchdown and lift-off both forces go to zero together and their ratio
is 0/0), periodicity with the legs swapped to 1e-3.
"""

from __future__ import annotations

import numpy as np
import paper_reference as ref
import pytest

from biped_mj.gait.optimize import GaitProblem, optimize_gait, starting_knots
from biped_mj.gait.trajectory import load_trajectory
from biped_mj.params import PARAMS
from biped_mj.robot.model import Biped, col

ROBOTS = ("I", "II")


@pytest.fixture(scope="module", params=ROBOTS)
def dense(request):
    robot = request.param
    traj = load_trajectory("consistent", robot)
    t = np.arange(0.0, traj.cycle_s, 2.5e-4)
    s = traj.sample(t)
    gf = np.vstack(
        [ref.generalized_forces(robot, s.q[i:i + 500], s.qd[i:i + 500], s.qdd[i:i + 500],
                                s.phase[i:i + 500])
         for i in range(0, len(t), 500)]
    )
    tj, toe = ref.joint_torques(robot, gf[:, 2:])
    return robot, traj, s, gf, tj, toe


def test_timing_and_speed(dense):
    robot, traj, s, *_ = dense
    spec = traj.spec
    assert spec.robot == robot
    assert spec.speed_mps == pytest.approx(PARAMS.run.speed)
    assert spec.stance_s == pytest.approx(0.267)
    assert spec.flight_s == pytest.approx(0.2)
    # the support toe advances one stride length per stride: 2 m/s
    t0 = np.array([0.0, traj.stride_s])
    s0 = traj.sample(t0 + 1e-4)
    assert s0.q[1, 0] - s0.q[0, 0] == pytest.approx(PARAMS.run.speed * traj.stride_s, abs=1e-3)


def test_zero_toe_moment_in_stance(dense):
    _, _, s, _, _, toe = dense
    assert np.abs(toe[s.phase == 0]).max() <= 1.0


def test_ballistic_flight(dense):
    _, _, s, gf, _, toe = dense
    fl = s.phase == 1
    assert np.abs(gf[fl, :2]).max() <= 1.0  # N, force from nowhere
    # moment about the COM: the base-point moment plus (b - c) x F, F ~ 0
    assert np.abs(toe[fl]).max() <= 1.0 + 1.5 * np.abs(gf[fl, :2]).max()


def test_ground_force_in_cone(dense):
    robot, _, s, gf, _, _ = dense
    st = s.phase == 0
    fn, ft = gf[st, 1], gf[st, 0]
    weight = Biped(robot).total_mass * PARAMS.g
    assert fn.min() >= -1e-4 * weight  # re-interpolation noise where F_n -> 0 at the ends
    loaded = fn > 0.01 * weight
    assert np.all(np.abs(ft[loaded]) <= 0.8 * fn[loaded])


def test_periodic_with_legs_swapped(dense):
    robot, traj, *_ = dense
    model = Biped(robot)
    t = np.linspace(0.0, traj.stride_s, 7, endpoint=False) + 1e-3
    a, b = traj.sample(t), traj.sample(t + traj.stride_s)
    # joint shape of the next stride equals this stride's (labels already swapped by sample)
    np.testing.assert_allclose(model.joint_angles(b.q), model.joint_angles(a.q), atol=1e-3)
    np.testing.assert_allclose(b.q[:, col(1):], a.q[:, col(1):], atol=1e-3)
    np.testing.assert_allclose(b.qd[:, col(1):], a.qd[:, col(1):], atol=1e-2)


def test_swing_toe_clears_and_lands_softly(dense):
    robot, traj, s, *_ = dense
    model = Biped(robot)
    toe_w, v_toe_w, _ = model.point("toe_w", s.q, s.qd)
    mid = (s.t % traj.stride_s > 0.1) & (s.t % traj.stride_s < 0.3)
    assert toe_w[mid, 1].min() >= 0.03
    end = np.array([traj.stride_s - 1e-6])
    e = traj.sample(end)
    _, v, _ = model.point("toe_w", e.q, e.qd)
    assert np.abs(v).max() <= 0.05


def test_short_optimisation_is_deterministic():
    x0 = starting_knots("II", "paper")
    a = optimize_gait("II", x0, max_iter=3, progress=False)
    b = optimize_gait("II", x0, max_iter=3, progress=False)
    np.testing.assert_array_equal(a.x, b.x)
    pb = GaitProblem("II", x_ref=x0)
    # the optimiser moved towards feasibility
    assert np.sum(pb.residuals(a.x) ** 2) < np.sum(pb.residuals(x0) ** 2)
