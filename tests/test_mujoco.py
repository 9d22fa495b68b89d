"""MuJoCo against the parameter table and against the paper's analytic model.

- The compiled MJCF carries Table 1 exactly: the values are written with 10 significant digits
  and Table 1 has at most 4 decimals, so masses and inertias parse to the same doubles; derived
  offsets (l - a) are compared to 1e-12 m.
- Inverse dynamics: the analytic T = M qdd + V + G (model) and MuJoCo's recursive Newton-Euler
  (``mj_inverse``) are two exact algorithms for the same rigid bodies, so they agree to
  round-off (~1e-15 relative, measured); the issue's bound 1e-9 relative leaves six orders of
  margin while any modelling error (a wrong offset, sign or inertia) shows at 1e-3 or more.
  Errors are relative to each sample's largest entry (``conftest.rel_err``).
- COM positions and the other kinematic quantities: 1e-13 relative (round-off of ~10 rotations).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from conftest import free_model, pinned, random_states, rel_err

from biped_mj.app.bench import bench_inverse_dynamics_case, format_rows
from biped_mj.params import PARAMS
from biped_mj.robot.bridge import MJ_JOINT_NAMES, Bridge
from biped_mj.robot.info import LINK_BODIES, link_body_ids
from biped_mj.robot.mjcf import (
    HOME_KEY,
    mjcf_path,
    robot_xml,
    scene_model,
    scene_path,
    scene_xml,
    standing_height,
)
from biped_mj.robot.model import JOINT_NAMES, Biped
from biped_mj.robot.pinned import (
    PINNED_BODIES,
    PINNED_JOINTS,
    PinnedMap,
    ground_force,
    pinned_matrix,
)
from biped_mj.robot.pinned import (
    link_body_ids as pinned_body_ids,
)

N = 120  # random states per robot, phase and support
ID_TOL = 1e-9  # inverse dynamics, relative (the bound; measured ~1e-15)
KIN_TOL = 1e-13
SUPPORTS = (0, 1)


def _body(m: mujoco.MjModel, name: str) -> int:
    return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)


def _joint(m: mujoco.MjModel, name: str) -> int:
    return mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)


# ------------------------------------------------------------------ the MJCF carries Table 1
def _arrays(m: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Every array of a compiled model, by attribute name."""
    out = {}
    for name in dir(m):
        if not name.startswith("_"):
            value = getattr(m, name)
            if isinstance(value, np.ndarray):
                out[name] = value
    return out


def test_committed_mjcf_is_generated_output(robot: str) -> None:
    """mjcf/robot_*.xml and mjcf/scene_robot_*.xml equal the generator's strings (run
    ``biped-mj mjcf`` after changing params); the robot file loads on its own (no floor); the
    scene file, whose include MuJoCo resolves from its folder, compiles to exactly the model the
    package builds from strings (``scene_model``, in-memory include): every array equal."""
    assert mjcf_path(robot).read_text() == robot_xml(robot)
    assert scene_path(robot).read_text() == scene_xml(robot)
    alone = mujoco.MjModel.from_xml_path(str(mjcf_path(robot)))
    assert alone.nq == alone.nv == 11 and alone.nu == 8
    assert mujoco.mj_name2id(alone, mujoco.mjtObj.mjOBJ_GEOM, "floor") == -1
    from_file = _arrays(mujoco.MjModel.from_xml_path(str(scene_path(robot))))
    from_string = _arrays(scene_model(robot))
    assert from_file.keys() == from_string.keys()
    for name, value in from_file.items():
        assert np.array_equal(value, from_string[name], equal_nan=True), name
    assert mujoco.mj_name2id(scene_model(robot), mujoco.mjtObj.mjOBJ_GEOM, "floor") >= 0


def test_qpos0_stands_on_the_floor(robot: str) -> None:
    """qpos0 (what ``mj_resetData`` and a bare load give) is the ``home`` keyframe: standing
    straight, both toe spheres resting on the floor (bottom at z = 0) and the hip, qpos[1], at
    the standing height in world z. 1e-12 m: the toe height is a sum of four ~0.1-1 m lengths,
    exact but for rounding (~1e-16 m); a toe 1.1 m under the floor (the old qpos0) fails."""
    m = scene_model(robot)
    key = m.key(HOME_KEY).id
    assert np.array_equal(m.key_qpos[key], m.qpos0)
    assert np.array_equal(m.qpos0, [0.0, standing_height(), *[0.0] * 9])
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    r = PARAMS.contact.toe_radius
    for side in ("l", "r"):
        toe = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"toe_{side}")
        assert d.geom_xpos[toe, 2] - r == pytest.approx(0.0, abs=1e-12)
    assert d.xpos[_body(m, "torso"), 2] == d.qpos[1] == standing_height()
    assert standing_height() == pytest.approx(
        PARAMS.body.leg_length + PARAMS.body.foot.l + r, abs=1e-9  # 10 digits written
    )


def test_hip_height_is_qpos1_exactly(robot: str) -> None:
    """The rootz slide's ``ref`` (= the torso body's height) cancels exactly: at random hip
    heights of a run (0.6-2 m) the torso's world z equals qpos[1] bit for bit, so the
    kinematics are those of the former model whose torso sat at the origin."""
    m = scene_model(robot)
    d = mujoco.MjData(m)
    for z in np.random.default_rng(7).uniform(0.6, 2.0, 200):
        d.qpos[1] = z
        mujoco.mj_kinematics(m, d)
        assert d.xpos[_body(m, "torso"), 2] == z


def test_bodies_carry_table_1(robot: str) -> None:
    m = free_model(robot)
    b = PARAMS.body
    assert m.nbody == 10  # world + 9 links
    for support in SUPPORTS:
        for i, name in enumerate(LINK_BODIES[support]):
            link, k = b.link(i + 1), _body(m, name)
            assert m.body_mass[k] == link.m
            # I about the plane normal (MuJoCo y); x = I and z (link axis) = I/10 by design
            assert m.body_inertia[k, 1] == link.inertia
            assert m.body_inertia[k, 0] == link.inertia
            assert m.body_inertia[k, 2] == pytest.approx(link.inertia / 10, rel=1e-12)
            assert np.array_equal(m.body_iquat[k], [1, 0, 0, 0])
            assert np.array_equal(m.body_quat[k], [1, 0, 0, 0])
            # COM on the link axis: a from the lower end; the torso's origin is its lower end
            # (the hip), the other bodies' origins their upper joint
            expected = link.a if name == "torso" else -(link.l - link.a)
            assert np.abs(m.body_ipos[k] - [0.0, 0.0, expected]).max() <= 1e-12
    assert float(m.body_mass.sum()) == pytest.approx(b.mass_sum, rel=1e-14)
    assert m.opt.gravity[2] == -PARAMS.g
    # link origins: hip at the torso origin, knee l_thigh below, ankle l_shank below the knee,
    # shoulder l_7 above the hip
    for side in ("l", "r"):
        assert np.array_equal(m.body_pos[_body(m, f"thigh_{side}")], [0, 0, 0])
        assert m.body_pos[_body(m, f"shank_{side}"), 2] == -b.thigh.l
        assert m.body_pos[_body(m, f"foot_{side}"), 2] == -b.shank.l
        assert m.body_pos[_body(m, f"arm_{side}"), 2] == b.torso.l


def test_joints_and_actuators_carry_params(robot: str) -> None:
    m = free_model(robot)
    rng, act = PARAMS.ranges, PARAMS.actuation
    hinge, slide = mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    assert names == ["rootx", "rootz", "rooty", *MJ_JOINT_NAMES]
    assert list(m.jnt_type[:3]) == [slide, slide, hinge]
    assert not m.jnt_limited[:3].any()
    knee_type = hinge if robot == "I" else slide
    limits = {
        "hip": (rng.hip, act.hip),
        "knee": (rng.knee if robot == "I" else rng.knee_slide,
                 act.knee if robot == "I" else act.knee_force),
        "ankle": (rng.ankle, act.ankle),
        "shoulder": (rng.shoulder, act.shoulder),
    }
    assert m.nu == 8
    for a, name in enumerate(MJ_JOINT_NAMES):
        j = _joint(m, name)
        kind = name.split("_")[0]
        assert m.jnt_type[j] == (knee_type if kind == "knee" else hinge)
        axis = [0, 0, 1] if m.jnt_type[j] == slide else [0, 1, 0]
        assert np.array_equal(m.jnt_axis[j], axis)
        assert m.jnt_limited[j]
        assert tuple(m.jnt_range[j]) == limits[kind][0]
        assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) == name
        assert m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
        assert m.actuator_trnid[a, 0] == j
        assert m.actuator_gear[a, 0] == 1.0
        assert m.actuator_ctrllimited[a]
        assert tuple(m.actuator_ctrlrange[a]) == (-limits[kind][1], limits[kind][1])
        assert m.dof_damping[m.jnt_dofadr[j]] == 0.0 and m.dof_armature[m.jnt_dofadr[j]] == 0.0


def test_geoms_sensors_keyframe(robot: str) -> None:
    """Toe spheres, every link collides with the floor and with no other link; sensors."""
    m = free_model(robot, constraints=True)
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    robot_geoms = [g for g in range(m.ngeom) if g != floor]
    ct, ca = m.geom_contype, m.geom_conaffinity

    def collide(g1: int, g2: int) -> bool:
        return bool((ct[g1] & ca[g2]) or (ct[g2] & ca[g1]))

    assert all(collide(g, floor) for g in robot_geoms)
    assert not any(collide(g1, g2) for g1 in robot_geoms for g2 in robot_geoms)
    for side in ("l", "r"):
        toe = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"toe_{side}")
        assert m.geom_type[toe] == mujoco.mjtGeom.mjGEOM_SPHERE
        assert m.geom_size[toe, 0] == PARAMS.contact.toe_radius
        assert m.geom_bodyid[toe] == _body(m, f"foot_{side}")
        assert np.array_equal(m.geom_pos[toe], [0, 0, -PARAMS.body.foot.l])
    sensors = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SENSOR, s) for s in range(m.nsensor)}
    expected = {"grf_l", "grf_r", "com_pos", "com_vel", "angmom"}
    expected |= {f"frc_{j}" for j in MJ_JOINT_NAMES} | {f"vel_{j}" for j in MJ_JOINT_NAMES}
    assert sensors == expected
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, key)
    mujoco.mj_forward(m, d)
    toe_z = d.geom_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "toe_l"), 2]
    assert toe_z == pytest.approx(PARAMS.contact.toe_radius, abs=1e-12)  # standing on toes


# -------------------------------------------------------- flight: the free model, both legs
@pytest.mark.parametrize("support", SUPPORTS)
def test_flight_inverse_dynamics_matches_mj_inverse(biped: Biped, support: int) -> None:
    """Analytic generalized forces = J^T qfrc_inverse of the free model (constraints off)."""
    bridge = Bridge(biped)
    m = free_model(biped.robot)
    d = mujoco.MjData(m)
    q, qd, qdd = random_states(biped.robot, N, seed=40 + support)
    qpos, qvel, qacc = bridge.to_mujoco(q, qd, qdd, support)
    qfrc = np.empty_like(qpos)
    xipos = np.empty((N, 9, 2))
    ids = link_body_ids(m, support)
    for i in range(N):
        d.qpos[:], d.qvel[:], d.qacc[:] = qpos[i], qvel[i], qacc[i]
        mujoco.mj_inverse(m, d)
        qfrc[i] = d.qfrc_inverse
        xipos[i] = d.xipos[ids][:, [0, 2]]
    analytic = biped.generalized_forces(q, qd, qdd, "flight")
    assert rel_err(bridge.force_to_paper(qfrc, q, support), analytic) <= ID_TOL
    # the other way round: the analytic forces mapped into MuJoCo's coordinates
    assert rel_err(bridge.force_to_mujoco(analytic, q, support), qfrc) <= ID_TOL
    com, _, _ = biped.com(q)
    assert rel_err(xipos, com) <= KIN_TOL


@pytest.mark.parametrize("support", SUPPORTS)
def test_whole_body_matches_subtree_sensors(biped: Biped, support: int) -> None:
    """COM, COM velocity and angular momentum about the COM equal MuJoCo's subtree sensors
    (paper counter-clockwise is about world -y, x forward and z up)."""
    bridge = Bridge(biped)
    m = free_model(biped.robot)
    d = mujoco.MjData(m)
    q, qd, _ = random_states(biped.robot, 40, seed=45 + support)
    qpos, qvel, _ = bridge.to_mujoco(q, qd, support=support)
    c, cv, ang = biped.whole_body(q, qd)
    got = np.empty((len(q), 5))
    for i in range(len(q)):
        d.qpos[:], d.qvel[:] = qpos[i], qvel[i]
        mujoco.mj_forward(m, d)
        com, vel, mom = d.sensor("com_pos").data, d.sensor("com_vel").data, d.sensor("angmom").data
        got[i] = [com[0], com[2], vel[0], vel[2], -mom[1]]
    assert rel_err(got[:, :2], c) <= KIN_TOL
    assert rel_err(got[:, 2:4], cv) <= KIN_TOL
    assert rel_err(got[:, 4:], ang[:, None]) <= KIN_TOL


# -------------------------------------------------------------- stance: the toe-pinned model
def test_pinned_map_is_the_joint_matrix(biped: Biped) -> None:
    """The pinned tree's joints are the virtual-work joint coordinates [toe, JOINT_NAMES]."""
    assert np.array_equal(pinned_matrix(biped.robot), biped.joint_matrix)
    m = pinned(biped.robot)
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    assert tuple(names) == PINNED_JOINTS and m.nv == 9
    acts = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in range(m.nu)]
    assert tuple(acts) == JOINT_NAMES
    for i, name in enumerate(PINNED_BODIES):
        assert m.body_mass[_body(m, name)] == PARAMS.body.link(i + 1).m


def test_stance_inverse_dynamics_matches_pinned_model(biped: Biped) -> None:
    """Stance: analytic T_l = P^T qfrc_inverse of the pinned model; its qfrc_inverse is
    [toe moment, T_j]; the ground force [F_t, F_n] is what the world transmits to the foot,
    and both equal Newton's sum m_i (a_ci + g y); COMs equal xipos."""
    pmap = PinnedMap(biped.robot)
    m = pinned(biped.robot)
    d = mujoco.MjData(m)
    q, qd, qdd = random_states(biped.robot, N, seed=50, phase="stance")
    qpos, qvel, qacc = pmap.to_mujoco(q, qd, qdd)
    qfrc = np.empty_like(qpos)
    force = np.empty((N, 2))
    xipos = np.empty((N, 9, 2))
    ids = pinned_body_ids(m)
    for i in range(N):
        d.qpos[:], d.qvel[:], d.qacc[:] = qpos[i], qvel[i], qacc[i]
        mujoco.mj_inverse(m, d)
        qfrc[i] = d.qfrc_inverse
        force[i] = ground_force(m, d)
        xipos[i] = d.xipos[ids][:, [0, 2]]
    analytic = biped.generalized_forces(q, qd, qdd, "stance")
    assert rel_err(pmap.force_to_paper(qfrc), analytic[:, 2:]) <= ID_TOL
    t_joint, toe = biped.joint_torques(analytic[:, 2:])
    assert rel_err(qfrc, np.column_stack([toe, t_joint])) <= ID_TOL
    assert rel_err(force, analytic[:, :2]) <= ID_TOL
    _, _, acc = biped.com(q, qd, qdd)
    newton = np.einsum("i,nix->nx", biped.masses, acc + [0.0, PARAMS.g])
    assert rel_err(force, newton) <= ID_TOL
    com, _, _ = biped.com(q)
    assert rel_err(xipos, com - q[:, None, :2]) <= KIN_TOL  # the pinned toe is the origin
    # and the map back
    back = pmap.from_mujoco(qpos, qvel, qacc)
    for x, y in zip(back, (q, qd, qdd), strict=True):
        assert rel_err(x[:, 2:], y[:, 2:]) <= KIN_TOL


def test_pinned_forward_dynamics_matches_analytic(biped: Biped) -> None:
    """Forward direction: MuJoCo's qacc under random joint torques equals the analytic model's
    (a solve with M's condition number ~1e4 in between: 1e-10 relative)."""
    pmap = PinnedMap(biped.robot)
    m = pinned(biped.robot)
    d = mujoco.MjData(m)
    q, qd, _ = random_states(biped.robot, 40, seed=55, phase="stance")
    rng = np.random.default_rng(56)
    t_joint = rng.uniform(-1.0, 1.0, (len(q), 8)) * m.actuator_ctrlrange[:, 1]
    qpos, qvel, _ = pmap.to_mujoco(q, qd)
    qacc = np.empty_like(qpos)
    for i in range(len(q)):
        d.qpos[:], d.qvel[:], d.ctrl[:] = qpos[i], qvel[i], t_joint[i]
        mujoco.mj_forward(m, d)
        qacc[i] = d.qacc
    tau = np.zeros_like(q)
    tau[:, 2:] = biped.link_torques(t_joint)
    qdd = biped.forward_dynamics(q, qd, tau, "stance")
    assert rel_err(pmap.from_mujoco(qacc)[0][:, 2:], qdd[:, 2:]) <= 1e-10


@pytest.mark.parametrize("phase", ["stance", "flight"])
def test_benchmark_compares_equal_answers(robot: str, phase: str) -> None:
    """The benchmark's two timed computations agree (its timings are not asserted)."""
    row = bench_inverse_dynamics_case(robot, phase, n=50, repeats=1)
    assert row.max_rel_diff <= ID_TOL
    assert row.ours > 0 and row.mujoco > 0
    assert row.name in format_rows([row])
