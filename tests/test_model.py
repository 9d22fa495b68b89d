"""The analytic model against the paper's equations and against itself by independent routes.

Tolerances: quantities computed by two closed-form routes agree to round-off, so they are held
to 1e-12 relative (a few hundred ulps for sums of ~30 terms of size ~100). Finite differences
use the 5-point stencil, in a coordinate with h = 1e-3 (rad or m) and in time along a
trajectory with h = 1e-4 s (rates of up to ~10 rad/s move the angles by ~1e-3): truncation
~h^4 |f^(5)| / 30 <~ 1e-11 and round-off ~eps |f| / h ~ 1e-12 relative, so they are held to
1e-10 relative (measured: <= 5e-12), above both and far below any real error (a wrong term is
of the order of the quantity itself).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import derivative, random_states, rel_err

from biped_mj.robot.model import N_COORD, POINT_NAMES, Biped, col

N = 200  # random states per check
EXACT = 1e-12  # two closed-form routes, round-off only
FD = 1e-10  # 5-point finite differences (measured <= 5e-12)
H = 1e-3  # rad or m, step in one coordinate
H_T = 1e-4  # s, step in time along a trajectory


def test_mass_matrix_entry_1_2_is_eq5_or_eq6(biped: Biped) -> None:
    """M_s(1,2): Eq 5 for Robot I, Eq 6 for Robot II (paper section 3.1)."""
    q, _, _ = random_states(biped.robot, N, seed=1)
    b = biped.params.body
    m = biped.masses
    l1, l2, l3 = b.foot.l, b.shank.l, b.thigh.l
    a2, a3 = b.shank.a, b.thigh.a
    q1, q2, q3 = q[:, col(1)], q[:, col(2)], q[:, col(3)]
    if biped.robot == "I":  # Eq 5
        expected = (m[1] * a2 / l2 + m[2:].sum()) * l1 * l2 * np.cos(q1 - q2)
    else:  # Eq 6
        expected = (
            (m[1] * a2 + m[2] * (l2 + a3) + m[3:].sum() * (l2 + l3)) * l1
            - m[2:].sum() * l1 * q3
        ) * np.cos(q1 - q2)
    got = biped.mass_matrix(q, "stance")[:, 0, 1]
    assert np.abs(got - expected).max() <= EXACT * np.abs(expected).max()


@pytest.mark.parametrize("phase", ["stance", "flight"])
def test_mass_matrix_symmetric_positive_definite(biped: Biped, phase: str) -> None:
    q, _, _ = random_states(biped.robot, N, seed=2)
    mm = biped.mass_matrix(q, phase)
    assert mm.shape == (N, 9, 9) if phase == "stance" else (N, 11, 11)
    assert rel_err(mm, np.transpose(mm, (0, 2, 1))) <= EXACT
    # smallest eigenvalue: positive with margin (the lightest link, the foot, gives ~1e-3)
    assert np.linalg.eigvalsh(mm).min() > 1e-4


def test_flight_angle_block_is_stance_matrix(biped: Biped) -> None:
    """Eq 9: the 9x9 angle block of M_f is M_s; the base block is the total mass (Eq 7)."""
    q, _, _ = random_states(biped.robot, N, seed=3)
    mf, ms = biped.mass_matrix(q, "flight"), biped.mass_matrix(q, "stance")
    assert np.array_equal(mf[:, 2:, 2:], ms)
    total = biped.params.body.mass_sum
    assert np.abs(mf[:, :2, :2] - total * np.eye(2)).max() <= EXACT * total


@pytest.mark.parametrize("phase", ["stance", "flight"])
def test_kinetic_energy_is_quadratic_form(biped: Biped, phase: str) -> None:
    """1/2 qd^T M qd equals the sum over links of 1/2 m v^2 + 1/2 I w^2."""
    q, qd, _ = random_states(biped.robot, N, seed=4, phase=phase)
    blk = slice(2, N_COORD) if phase == "stance" else slice(0, N_COORD)
    mm = biped.mass_matrix(q, phase)
    v = qd[:, blk]
    quad = 0.5 * np.einsum("ni,nij,nj->n", v, mm, v)
    direct = biped.kinetic_energy(q, qd)
    assert np.abs(quad - direct).max() <= EXACT * direct.max()


@pytest.mark.parametrize("phase", ["stance", "flight"])
def test_coriolis_from_lagrange(biped: Biped, phase: str) -> None:
    """V = Mdot qd - 1/2 d(qd^T M qd)/dq, with both derivatives of M by finite differences."""
    q, qd, _ = random_states(biped.robot, 40, seed=5, phase=phase)
    blk = slice(2, N_COORD) if phase == "stance" else slice(0, N_COORD)
    v = qd[:, blk]

    def mm(dq: np.ndarray) -> np.ndarray:
        return biped.mass_matrix(q + dq, phase)

    mdot = derivative(lambda t: mm(t * qd), H_T)
    dtd = np.zeros_like(v)
    for j, c in enumerate(range(N_COORD)[blk]):
        e = np.zeros(N_COORD)
        e[c] = 1.0
        dm = derivative(lambda t, e=e: mm(t * e), H)
        dtd[:, j] = np.einsum("ni,nij,nj->n", v, dm, v)
    lagrange = np.einsum("nij,nj->ni", mdot, v) - 0.5 * dtd
    got = biped.coriolis(q, qd, phase)
    assert rel_err(got, lagrange) <= FD


@pytest.mark.parametrize("phase", ["stance", "flight"])
def test_gravity_is_gradient_of_potential(biped: Biped, phase: str) -> None:
    q, _, _ = random_states(biped.robot, N, seed=6)
    blk = slice(2, N_COORD) if phase == "stance" else slice(0, N_COORD)
    grad = np.zeros((N, N_COORD))
    for c in range(N_COORD):
        e = np.zeros(N_COORD)
        e[c] = 1.0
        grad[:, c] = derivative(lambda t, e=e: biped.potential_energy(q + t * e), H)
    got = biped.gravity(q, phase)
    assert rel_err(got, grad[:, blk]) <= FD
    if phase == "flight":  # the base only lifts the whole weight
        weight = biped.total_mass * biped.params.g
        assert np.abs(got[:, :2] - [0.0, weight]).max() <= EXACT * weight


@pytest.mark.parametrize("phase", ["stance", "flight"])
def test_equations_of_motion_consistent(biped: Biped, phase: str) -> None:
    """generalized_forces = M qdd + V + G, and forward_dynamics inverts it."""
    q, qd, qdd = random_states(biped.robot, N, seed=7, phase=phase)
    blk = slice(2, N_COORD) if phase == "stance" else slice(0, N_COORD)
    tau = biped.generalized_forces(q, qd, qdd, phase)
    lhs = (
        np.einsum("nij,nj->ni", biped.mass_matrix(q, phase), qdd[:, blk])
        + biped.coriolis(q, qd, phase) + biped.gravity(q, phase)
    )
    assert rel_err(tau[:, blk], lhs) <= EXACT
    back = biped.forward_dynamics(q, qd, tau, phase)
    # a solve with M's condition number (~1e4) in between: 1e-10
    assert rel_err(back[:, blk], qdd[:, blk]) <= 1e-10


def _trajectory_fd(biped: Biped, name: str | None, q, qd, qdd):
    """Position, velocity and acceleration of a point (or the COMs) by finite differences
    along q(t) = q + t qd + t^2/2 qdd, qd(t) = qd + t qdd."""

    def at(t: float, derivs: int) -> np.ndarray:
        qt, qdt = q + t * qd + 0.5 * t**2 * qdd, qd + t * qdd
        p, v, _ = biped.com(qt, qdt) if name is None else biped.point(name, qt, qdt)
        return p if derivs == 0 else v

    return derivative(lambda t: at(t, 0), H_T), derivative(lambda t: at(t, 1), H_T)


@pytest.mark.parametrize("name", [None, *POINT_NAMES])
def test_kinematic_derivatives(biped: Biped, name: str | None) -> None:
    """Velocities, accelerations and Jacobians of the COMs (None) and named points vs FD."""
    q, qd, qdd = random_states(biped.robot, N, seed=8)
    if name is None:
        p, v, a = biped.com(q, qd, qdd)
        jac = biped.com_jacobian(q)
    else:
        p, v, a = biped.point(name, q, qd, qdd)
        jac = biped.point_jacobian(name, q)
    v_fd, a_fd = _trajectory_fd(biped, name, q, qd, qdd)
    assert rel_err(v, v_fd) <= FD
    assert rel_err(a, a_fd) <= FD
    assert rel_err(np.einsum("n...j,nj->n...", jac, qd), v) <= EXACT
    for c in range(N_COORD):
        e = np.zeros(N_COORD)
        e[c] = 1.0

        def pos(t: float, e=e) -> np.ndarray:
            qt = q + t * e
            return biped.com(qt)[0] if name is None else biped.point(name, qt)[0]

        d = derivative(pos, H)
        # absolute, in metres per unit coordinate: entries range from 0 to ~2 m
        assert np.abs(jac[..., c] - d).max() <= FD


def test_points_follow_the_geometry(biped: Biped) -> None:
    """Link lengths between named points are Table 1's (Robot II: less the slides)."""
    q, _, _ = random_states(biped.robot, N, seed=9)
    pts = biped.points(q)
    b = biped.params.body

    def dist(a: str, c: str) -> np.ndarray:
        return np.linalg.norm(pts[a] - pts[c], axis=1)

    assert np.allclose(pts["toe_s"], q[:, :2], rtol=0, atol=1e-15)
    assert np.allclose(dist("toe_s", "ankle_s"), b.foot.l, rtol=0, atol=1e-13)
    assert np.allclose(dist("toe_w", "ankle_w"), b.foot.l, rtol=0, atol=1e-13)
    assert np.allclose(dist("hip", "shoulder"), b.torso.l, rtol=0, atol=1e-13)
    if biped.robot == "I":
        assert np.allclose(dist("ankle_s", "knee_s"), b.shank.l, rtol=0, atol=1e-13)
        assert np.allclose(dist("knee_s", "hip"), b.thigh.l, rtol=0, atol=1e-13)
        assert np.allclose(dist("hip", "knee_w"), b.thigh.l, rtol=0, atol=1e-13)
        assert np.allclose(dist("knee_w", "ankle_w"), b.shank.l, rtol=0, atol=1e-13)
    else:
        leg = b.shank.l + b.thigh.l
        assert np.allclose(dist("ankle_s", "hip"), leg - q[:, col(3)], rtol=0, atol=1e-13)
        assert np.allclose(dist("hip", "ankle_w"), leg - q[:, col(5)], rtol=0, atol=1e-13)


def test_bad_names_are_rejected(biped: Biped) -> None:
    q, _, _ = random_states(biped.robot, 2, seed=13)
    for call in (lambda: biped.point("heel", q), lambda: biped.point_jacobian("heel", q)):
        with pytest.raises(ValueError, match="heel"):
            call()
    with pytest.raises(ValueError, match="phase"):
        biped.mass_matrix(q, "walk")


def test_ground_force_is_newton(biped: Biped) -> None:
    """Stance [F_t, F_n] (Lagrange's base rows) = sum m_i (a_ci + g y) (Newton, Eq 12)."""
    q, qd, qdd = random_states(biped.robot, N, seed=10, phase="stance")
    _, _, acc = biped.com(q, qd, qdd)
    newton = np.einsum("i,nix->nx", biped.masses, acc + [0.0, biped.params.g])
    got = biped.generalized_forces(q, qd, qdd, "stance")[:, :2]
    assert rel_err(got, newton) <= EXACT


def test_toe_moment_is_angular_momentum_balance(biped: Biped) -> None:
    """The toe moment of ``joint_torques`` is the ground moment about the fixed toe that the
    motion needs: dH_toe/dt + gravity's moment, taken about MuJoCo's +y (clockwise here)."""
    q, qd, qdd = random_states(biped.robot, N, seed=11, phase="stance")
    p, _, a = biped.com(q, qd, qdd)
    r = p - q[:, None, :2]
    ay = a[..., 1] + biped.params.g
    omega_dot = qdd[:, biped.link_angle_col]
    ccw = np.einsum("i,ni->n", biped.masses, r[..., 0] * ay - r[..., 1] * a[..., 0])
    ccw += omega_dot @ biped.inertias
    t_link = biped.generalized_forces(q, qd, qdd, "stance")[:, 2:]
    _, toe = biped.joint_torques(t_link)
    assert np.abs(toe + ccw).max() <= EXACT * np.abs(ccw).max()


def test_whole_body_momentum(biped: Biped) -> None:
    """Whole-body COM and momenta against the flight mass matrix: its base rows are the linear
    momentum; along a rigid rotation of the whole body about the base (every angle +1, slides
    fixed) it gives the angular momentum about the base, which less M c x v_c is the
    angular momentum about the COM."""
    q, qd, _ = random_states(biped.robot, N, seed=12)
    c, cv, ang = biped.whole_body(q, qd)
    p, _, _ = biped.com(q, qd)
    m = biped.masses
    assert rel_err(c, np.einsum("i,nix->nx", m, p) / m.sum()) <= EXACT
    mf_qd = np.einsum("nij,nj->ni", biped.mass_matrix(q, "flight"), qd)
    assert rel_err(mf_qd[:, :2], m.sum() * cv) <= EXACT
    rot = np.zeros(N_COORD)
    rot[np.unique(biped.link_angle_col)] = 1.0
    h_base = mf_qd @ rot
    r = c - q[:, :2]
    h_com = h_base - m.sum() * (r[:, 0] * cv[:, 1] - r[:, 1] * cv[:, 0])
    assert np.abs(ang - h_com).max() <= EXACT * np.abs(h_base).max()
