"""The single-sample fast path equals the vectorised model, bridge, phase variable, table and
underactuated computed torque it replaces, at random states of both robots.

Tolerance 1e-10 relative (to the sample's largest entry, ``rel_err``): both sides evaluate the
same expressions in a different order (sums of ~10-30 terms, a matrix product instead of a
term-by-term sum, the passive system eliminated by hand instead of LU), so they differ by some
hundreds of ulps where the passive solve amplifies round-off (measured up to ~6e-13); any wrong
term would be an O(1) difference. The table look-ups do the same arithmetic and agree to 1e-15.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_states, rel_err

from biped_mj.app.bench import bench_gait, closed_loop_timing
from biped_mj.gait.table import StrideTable, hip_angle
from biped_mj.gait.trajectory import load_trajectory
from biped_mj.params import KneeSprings, with_springs
from biped_mj.robot.bridge import Bridge
from biped_mj.robot.model import JOINT_NAMES, N_COORD, Biped
from biped_mj.robot.underactuated import output_computed_torque
from controllers.fastpath import FastPath, FastTable

N = 60
TOL = 1e-10
SUPPORTS = (0, 1)
PHASES = ("stance", "flight")


@pytest.fixture
def fast(biped: Biped) -> FastPath:
    return FastPath(biped)


@pytest.mark.parametrize("phase", PHASES)
@pytest.mark.parametrize("support", SUPPORTS)
def test_paper_state_equals_bridge(fast: FastPath, support: int, phase: str) -> None:
    bridge = Bridge(fast.model)
    q, qd, _ = random_states(fast.model.robot, N, seed=60 + support, phase="flight")
    qpos, qvel, _ = bridge.to_mujoco(q, qd, None, support)
    stance = phase == "stance"
    ref_q, ref_qd, _ = bridge.from_mujoco(qpos, qvel, None, support)
    if stance:
        ref_qd[:, :2] = 0.0  # the tracker's pinned toe
    got = [fast.paper_state(qpos[i], qvel[i], support, stance) for i in range(N)]
    assert rel_err(np.array([g[0] for g in got]), ref_q) <= TOL
    assert rel_err(np.array([g[1] for g in got]), ref_qd) <= TOL


def test_hip_angle_equals_reference(fast: FastPath) -> None:
    q, qd, _ = random_states(fast.model.robot, N, seed=62)
    psi, psid = hip_angle(fast.model, q, qd)
    got = np.array([fast.hip_angle(q[i], qd[i]) for i in range(N)])
    assert rel_err(got[:, :1], psi[:, None]) <= TOL
    assert rel_err(got[:, 1:], psid[:, None]) <= TOL


def test_joint_state_equals_model(fast: FastPath) -> None:
    model = fast.model
    q, qd, _ = random_states(model.robot, N, seed=63)
    got = [fast.joint_state(q[i], qd[i]) for i in range(N)]
    assert rel_err(np.array([g[0] for g in got]), model.joint_angles(q)) <= TOL
    rates = qd[:, 2:] @ model.joint_matrix[1:].T
    assert rel_err(np.array([g[1] for g in got]), rates) <= TOL


@pytest.mark.parametrize("support", SUPPORTS)
def test_joints_to_mujoco_equals_bridge(fast: FastPath, support: int) -> None:
    t = np.random.default_rng(64).normal(0.0, 100.0, (N, 8))
    ref = Bridge(fast.model).joints_to_mujoco(t, support)
    assert np.array_equal(fast.joints_to_mujoco(t, support), ref)  # a permutation: exact
    assert np.array_equal(fast.joints_to_mujoco(t[0], support), ref[0])


def test_bad_support_is_a_value_error(fast: FastPath) -> None:
    x = np.zeros(N_COORD)
    with pytest.raises(ValueError, match="support must be 0"):
        fast.paper_state(x, x, 2, True)
    with pytest.raises(ValueError, match="support must be 0"):
        fast.joints_to_mujoco(np.zeros(8), -1)


def test_mass_matrix_and_bias_in_joint_coordinates(fast: FastPath) -> None:
    model = fast.model
    q, qd, _ = random_states(model.robot, N, seed=65)
    t = np.zeros((N_COORD, N_COORD))  # q = T w, w = [x_b, y_b, toe, joints]
    t[:2, :2] = np.eye(2)
    t[2:, 2:] = np.linalg.inv(model.joint_matrix)
    m_ref = t.T @ model.mass_matrix(q, "flight") @ t
    h_ref = model.generalized_forces(q, qd, np.zeros_like(q), "flight") @ t
    got = [fast.dynamics_w(q[i], qd[i]) for i in range(N)]
    assert rel_err(np.array([g[0] for g in got]), m_ref) <= TOL
    assert rel_err(np.array([g[1] for g in got]), h_ref) <= TOL


def _output_sets(model: Biped) -> list[np.ndarray]:
    """Output matrices H (8, 9) of y = H q[2:]: the joints; the joints with one row replaced
    by an absolute angle (torso -q7 for the support hip, swing leg -q4 for the swing hip, as
    a tracker may hold them); and a random full-rank set."""
    a = model.joint_matrix[1:]
    torso, leg = a.copy(), a.copy()
    torso[2] = 0.0
    torso[2, 6] = -1.0
    leg[3] = 0.0
    leg[3, 3] = -1.0
    rand = a + np.random.default_rng(69).normal(0.0, 0.3, a.shape)
    return [a, torso, leg, rand]


@pytest.mark.parametrize("phase", PHASES)
def test_output_computed_torque_equals_underactuated(fast: FastPath, phase: str) -> None:
    model = fast.model
    q, qd, _ = random_states(model.robot, N, seed=70, phase=phase)
    ydd = np.random.default_rng(71).normal(0.0, 30.0, (N, 8))
    flight = phase == "flight"
    for h in _output_sets(model):
        ref = [output_computed_torque(model, q[i], qd[i], h, ydd[i], flight) for i in range(N)]
        got = [fast.output_computed_torque(q[i], qd[i], h, ydd[i], flight) for i in range(N)]
        for k in (0, 1):  # torques, then qdd
            assert rel_err(np.array([g[k] for g in got]), np.array([r[k] for r in ref])) <= TOL


@pytest.mark.parametrize("phase", PHASES)
def test_sprung_computed_torque_is_the_motors_share(biped: Biped, phase: str) -> None:
    """With the co-designed knee springs the fast path's torques are the motors':
    ``underactuated.output_computed_torque`` of the sprung model to TOL (the same arithmetic as
    without springs plus one product per knee), the unsprung torques less the springs' torques
    -k (theta - rest) on the two knee rows to TOL, and qdd unchanged (the springs act on the
    joints only)."""
    sprung = Biped(biped.robot, with_springs("codesigned"))
    fast, bare = FastPath(sprung), FastPath(biped)
    q, qd, _ = random_states(biped.robot, N, seed=73, phase=phase)
    ydd = np.random.default_rng(74).normal(0.0, 30.0, (N, 8))
    flight = phase == "flight"
    knees = [JOINT_NAMES.index("knee_s"), JOINT_NAMES.index("knee_w")]
    tau_s = sprung.spring_joint_torques(q)
    assert np.all(np.abs(tau_s[:, knees]) > 0.0)  # the springs do load the knees here
    for h in _output_sets(biped):
        ref = [output_computed_torque(sprung, q[i], qd[i], h, ydd[i], flight) for i in range(N)]
        got = [fast.output_computed_torque(q[i], qd[i], h, ydd[i], flight) for i in range(N)]
        total = [bare.output_computed_torque(q[i], qd[i], h, ydd[i], flight) for i in range(N)]
        for k in (0, 1):  # torques, then qdd
            assert rel_err(np.array([g[k] for g in got]), np.array([r[k] for r in ref])) <= TOL
        motors, totals = np.array([g[0] for g in got]), np.array([t[0] for t in total])
        assert rel_err(motors, totals - tau_s) <= TOL
        assert rel_err(np.array([g[1] for g in got]), np.array([t[1] for t in total])) <= TOL


def test_zero_stiffness_is_bit_identical(biped: Biped) -> None:
    """A spring of stiffness 0 (whatever its rest) is no spring: the fast path's torques and
    qdd equal the unsprung robot's bit for bit (the spring step is skipped, not added as 0)."""
    zero = Biped(biped.robot, with_springs(KneeSprings(knee_rest=0.9, slide_rest=0.05)))
    fast, bare = FastPath(zero), FastPath(biped)
    q, qd, _ = random_states(biped.robot, N, seed=75, phase="stance")
    ydd = np.random.default_rng(76).normal(0.0, 30.0, (N, 8))
    h = biped.joint_matrix[1:]
    for flight in (False, True):
        for i in range(N):
            got = fast.output_computed_torque(q[i], qd[i], h, ydd[i], flight)
            ref = bare.output_computed_torque(q[i], qd[i], h, ydd[i], flight)
            assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])


def test_output_to_joint_equals_solve(fast: FastPath) -> None:
    a = fast.model.joint_matrix
    dy = np.random.default_rng(72).normal(0.0, 0.1, (N, 8))
    for h in _output_sets(fast.model):
        ref = np.array([a[1:] @ np.linalg.solve(np.vstack([a[:1], h]), np.r_[0.0, d]) for d in dy])
        assert rel_err(np.array([fast.output_to_joint(h, d) for d in dy]), ref) <= TOL


def test_dependent_outputs_are_a_value_error(fast: FastPath) -> None:
    h = fast.model.joint_matrix[1:].copy()
    h[1] = h[0]
    x = np.zeros(N_COORD)
    with pytest.raises(ValueError, match="independent"):
        fast.output_computed_torque(x, x, h, np.zeros(8), True)
    with pytest.raises(ValueError, match=r"\(8, 9\)"):
        fast.output_computed_torque(x, x, h[:7], np.zeros(8), True)


def test_phase_lookups_equal_stride_table(robot: str) -> None:
    table = StrideTable.from_trajectory(load_trajectory("paper", robot), Biped(robot))
    fast = FastTable(table)
    rng = np.random.default_rng(68)
    for tau in np.concatenate([rng.uniform(-0.05, table.stride + 0.05, 50), [0.0, table.stride]]):
        assert fast.dpsi_dtau(float(tau)) == pytest.approx(table.dpsi_dtau(float(tau)), 1e-15)
    k = int(round(table.stance / table.dtau))
    lo, hi = table.psi[k], table.psi[0]  # psi decreases through stance
    for psi in np.concatenate([rng.uniform(lo - 0.05, hi + 0.05, 50), [lo, hi]]):
        assert fast.tau_of_psi(float(psi)) == pytest.approx(table.tau_of_psi(float(psi)), 1e-15)


def test_closed_loop_benchmark_replays_the_same_trajectory(robot: str) -> None:
    """The bare-physics side of ``bench_closed_loop`` steps the closed loop's own trajectory:
    the open-loop replay of the logged controls from the same initial state and warm start
    does the same floating-point work as the closed loop's mj_step1/mj_step2 (implicitfast),
    so the states agree to round-off (measured: exactly). Timings are not asserted."""
    tm = closed_loop_timing(robot, strides=1, repeats=1, gait=bench_gait(robot))
    assert tm.steps > 0
    assert tm.replay_max_qpos_diff <= 1e-12  # m or rad


def test_com_state_equals_whole_body(fast: FastPath) -> None:
    """The lift-off correction's COM and COM velocity: ``Biped.whole_body``."""
    q, qd, _ = random_states(fast.model.robot, N, seed=66, phase="flight")
    c, cv, _ = fast.model.whole_body(q, qd)
    got = [fast.com_state(q[i], qd[i]) for i in range(N)]
    assert rel_err(np.array([g[0] for g in got]), c) <= TOL
    assert rel_err(np.array([g[1] for g in got]), cv) <= TOL
