"""The paper <-> MuJoCo bridge: round trips, relabelling, power, and the joint torque map.

Round trips and power balances are exact maps composed with their inverses, so they hold to
round-off: 1e-13 relative to the sample's largest entry (angles ~1 rad, positions ~2 m,
forces ~1e3 N; a few ulps times the ~10 terms of each sum).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import derivative, random_states, rel_err

from biped_mj.robot.bridge import MJ_JOINT_NAMES, Bridge, joint_permutation
from biped_mj.robot.info import LINK_BODIES
from biped_mj.robot.model import N_COORD, Biped, col

N = 200
TOL = 1e-13
SUPPORTS = (0, 1)


@pytest.fixture
def bridge(biped: Biped) -> Bridge:
    return Bridge(biped)


@pytest.mark.parametrize("support", SUPPORTS)
def test_paper_mujoco_paper_round_trip(bridge: Bridge, support: int) -> None:
    q, qd, qdd = random_states(bridge.model.robot, N, seed=20)
    qpos, qvel, qacc = bridge.to_mujoco(q, qd, qdd, support)
    back = bridge.from_mujoco(qpos, qvel, qacc, support)
    for x, y in zip(back, (q, qd, qdd), strict=True):
        assert rel_err(x, y) <= TOL


@pytest.mark.parametrize("support", SUPPORTS)
def test_mujoco_paper_mujoco_round_trip(bridge: Bridge, support: int) -> None:
    q, qd, qdd = random_states(bridge.model.robot, N, seed=21)
    # any MuJoCo state: take one from the paper map, then perturb it in MuJoCo's coordinates
    rng = np.random.default_rng(22)
    qpos, qvel, qacc = bridge.to_mujoco(q, qd, qdd, support)
    qpos = qpos + rng.normal(0.0, 0.05, qpos.shape)
    qvel = qvel + rng.normal(0.0, 1.0, qvel.shape)
    qacc = qacc + rng.normal(0.0, 10.0, qacc.shape)
    back = bridge.to_mujoco(*bridge.from_mujoco(qpos, qvel, qacc, support), support=support)
    for x, y in zip(back, (qpos, qvel, qacc), strict=True):
        assert rel_err(x, y) <= TOL


def test_mixed_supports_per_sample(bridge: Bridge) -> None:
    """A per-sample support array gives what each support gives on its own."""
    q, qd, qdd = random_states(bridge.model.robot, N, seed=23)
    s = np.arange(N) % 2
    mixed = bridge.to_mujoco(q, qd, qdd, s)
    for side in SUPPORTS:
        alone = bridge.to_mujoco(q[s == side], qd[s == side], qdd[s == side], side)
        for x, y in zip(mixed, alone, strict=True):
            assert np.array_equal(x[s == side], y)


@pytest.mark.parametrize("support", SUPPORTS)
def test_root_is_the_hip_and_joints_are_relative_angles(bridge: Bridge, support: int) -> None:
    """qpos[:2] is the hip (world x, z), pitch = -q7, and the hinges are the model's joint
    angles, permuted to MuJoCo's left/right order."""
    b = bridge.model
    q, _, _ = random_states(b.robot, N, seed=24)
    qpos, _, _ = bridge.to_mujoco(q, support=support)
    assert rel_err(qpos[:, :2], b.point("hip", q)[0]) <= TOL
    assert np.array_equal(qpos[:, 2], -q[:, col(7)])
    mj_joints = bridge.joints_to_mujoco(b.joint_angles(q), support)
    assert rel_err(qpos[:, 3:], mj_joints) <= TOL


def _relabel(b: Biped, q: np.ndarray) -> np.ndarray:
    """The same pose with the legs' paper labels swapped (docs/design.md, section 2): the other toe
    becomes the base; Robot I 1<->6, 2<->5, 3<->4, 8<->9; Robot II 1<->6, 2<->4, 3<->5, 8<->9."""
    swap = {"I": (6, 5, 4, 3, 2, 1, 7, 9, 8), "II": (6, 4, 5, 2, 3, 1, 7, 9, 8)}[b.robot]
    out = np.empty_like(q)
    out[:, 2:] = q[:, [col(k) for k in swap]]
    out[:, :2] = b.point("toe_w", q)[0]
    return out


def test_relabelling_at_touchdown(bridge: Bridge) -> None:
    """The same MuJoCo state read with either leg as support: the labels swap, nothing moves."""
    b = bridge.model
    q, qd, qdd = random_states(b.robot, N, seed=25)
    qpos, qvel, qacc = bridge.to_mujoco(q, qd, qdd, 0)
    q1, qd1, qdd1 = bridge.from_mujoco(qpos, qvel, qacc, 1)
    assert rel_err(q1, _relabel(b, q)) <= TOL
    # the relabelled pose puts every MuJoCo body's COM where it was
    com0, _, _ = b.com(q)
    com1, _, _ = b.com(q1)
    order = [LINK_BODIES[1].index(n) for n in LINK_BODIES[0]]  # same body, other labels
    assert rel_err(com1[:, order], com0) <= TOL
    # rates and accelerations read back through the other support reproduce MuJoCo's
    back = bridge.to_mujoco(q1, qd1, qdd1, 1)
    for x, y in zip(back, (qpos, qvel, qacc), strict=True):
        assert rel_err(x, y) <= TOL


@pytest.mark.parametrize("support", SUPPORTS)
def test_jacobian_is_derivative_of_the_map(bridge: Bridge, support: int) -> None:
    """d(qpos)/dq by finite differences (5-point, h = 1e-3: error ~1e-12) equals J."""
    q, _, _ = random_states(bridge.model.robot, 50, seed=26)
    jac = bridge.jacobian(q, support)
    for c in range(N_COORD):
        e = np.zeros(N_COORD)
        e[c] = 1.0
        d = derivative(lambda t, e=e: bridge.to_mujoco(q + t * e, support=support)[0], 1e-3)
        assert np.abs(jac[:, :, c] - d).max() <= 1e-9


@pytest.mark.parametrize("support", SUPPORTS)
def test_forces_round_trip_and_preserve_power(bridge: Bridge, support: int) -> None:
    q, qd, _ = random_states(bridge.model.robot, N, seed=27)
    rng = np.random.default_rng(28)
    qfrc = rng.normal(0.0, 300.0, (N, N_COORD))
    paper = bridge.force_to_paper(qfrc, q, support)
    assert rel_err(bridge.force_to_mujoco(paper, q, support), qfrc) <= TOL
    _, qvel, _ = bridge.to_mujoco(q, qd, support=support)
    p_mj = np.einsum("ni,ni->n", qfrc, qvel)
    p_paper = np.einsum("ni,ni->n", paper, qd)
    scale = np.abs(qfrc).max(axis=1) * np.abs(qvel).max(axis=1)
    assert (np.abs(p_mj - p_paper) / scale).max() <= TOL


@pytest.mark.parametrize("support", SUPPORTS)
def test_joint_orders_round_trip(bridge: Bridge, support: int) -> None:
    rng = np.random.default_rng(29)
    t = rng.normal(size=(N, 8))
    mj = bridge.joints_to_mujoco(t, support)
    assert np.array_equal(bridge.joints_to_paper(mj, support), t)
    assert np.array_equal(mj, t[:, joint_permutation(support)])
    # names: left support puts the support joints on the left leg
    side = "l" if support == 0 else "r"
    assert MJ_JOINT_NAMES[list(joint_permutation(support)).index(0)] == f"ankle_{side}"


def test_joint_torque_map_preserves_power(biped: Biped) -> None:
    """T_l . qd = T_j . thetadot + toe_moment * thetadot_toe, thetadot = A qd (virtual work)."""
    q, qd, qdd = random_states(biped.robot, N, seed=30, phase="stance")
    t_link = biped.generalized_forces(q, qd, qdd, "stance")[:, 2:]
    t_joint, toe = biped.joint_torques(t_link)
    rates = qd[:, 2:] @ biped.joint_matrix.T  # [toe, 8 joints]
    p_link = np.einsum("ni,ni->n", t_link, qd[:, 2:])
    p_joint = np.einsum("ni,ni->n", t_joint, rates[:, 1:]) + toe * rates[:, 0]
    scale = np.abs(t_link).max(axis=1) * np.abs(qd[:, 2:]).max(axis=1)
    assert (np.abs(p_link - p_joint) / scale).max() <= TOL
    assert rel_err(biped.link_torques(t_joint, toe), t_link) <= TOL
    # the joint rates are the time derivatives of the joint angles
    d = derivative(lambda t: biped.joint_angles(q + t * qd), 1e-4)
    assert np.abs(d - rates[:, 1:]).max() <= 1e-9


def test_bad_support_is_rejected(bridge: Bridge) -> None:
    q, _, _ = random_states(bridge.model.robot, 3, seed=31)
    with pytest.raises(ValueError, match="support"):
        bridge.to_mujoco(q, support=2)
    with pytest.raises(ValueError, match="support"):
        joint_permutation(-1)


def test_accelerations_need_rates(bridge: Bridge) -> None:
    """The root's (or base's) acceleration has a centripetal part: no rates, no map."""
    q, _, qdd = random_states(bridge.model.robot, 3, seed=32)
    with pytest.raises(ValueError, match="qdd needs qd"):
        bridge.to_mujoco(q, None, qdd)
    with pytest.raises(ValueError, match="qacc needs qvel"):
        bridge.from_mujoco(q, None, qdd)
