"""Parallel knee springs (``params.KneeSprings``) in the MJCF, the analytic model and CasADi.

- Stiffness zero is today's robot bit for bit: the generated MJCF is the committed file and the
  analytic model's forces are the same doubles.
- The spring's generalized force and potential energy are two closed forms of the same
  quadratic, in MuJoCo (``qfrc_spring``, the energy flag's potential) and in ``model.Biped``,
  mapped through the exact bridge: they agree to round-off (1e-12 relative; measured ~1e-16),
  while a wrong sign, rest or joint shows at order 1.
- mj_inverse with springs gives what the motors and the ground supply (MuJoCo subtracts
  qfrc_passive): the analytic total minus the spring share, to the inverse-dynamics tolerance
  of tests/test_mujoco.py (1e-9 relative; measured ~1e-15).
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from conftest import derivative, random_states, rel_err

from biped_mj.gait.casadi_model import CasadiBiped
from biped_mj.params import PARAMS, SPRING_PRESETS, KneeSprings, with_springs
from biped_mj.robot.bridge import Bridge
from biped_mj.robot.mjcf import mjcf_path, robot_xml, scene_model, scene_path, scene_xml
from biped_mj.robot.model import JOINT_NAMES, Biped

TOL = 1e-12  # round-off of a few products (measured ~1e-16 relative)
ID_TOL = 1e-9  # inverse dynamics, as tests/test_mujoco.py
# Springs of the order the co-design finds (a test value, not a design): Robot I 300 N m/rad
# relaxed at 0.4 rad of flexion, Robot II 20 kN/m relaxed at 5 cm of slide.
SPRINGS = {"I": KneeSprings.of("I", 300.0, 0.4), "II": KneeSprings.of("II", 2.0e4, 0.05)}
N = 60


def _sprung(robot: str):
    return with_springs(SPRINGS[robot])


def test_zero_stiffness_is_todays_robot(robot: str) -> None:
    """No spring: the generator writes the committed files; the analytic forces are the same
    doubles and the spring terms exactly zero."""
    for params in (PARAMS, with_springs("none"), dataclasses.replace(PARAMS,
                   springs=KneeSprings(knee_rest=0.7, slide_rest=0.1))):
        assert robot_xml(robot, params) == mjcf_path(robot).read_text()
        assert scene_xml(robot, params) == scene_path(robot).read_text()
    assert "stiffness" not in robot_xml(robot) and "springref" not in robot_xml(robot)
    q, qd, qdd = random_states(robot, 20, seed=3)
    plain, rested = Biped(robot), Biped(robot, dataclasses.replace(
        PARAMS, springs=KneeSprings(knee_rest=0.7, slide_rest=0.1)))
    assert np.array_equal(plain.generalized_forces(q, qd, qdd),
                          rested.generalized_forces(q, qd, qdd))
    assert not rested.spring_forces(q).any() and not rested.spring_energy(q).any()
    assert np.array_equal(plain.potential_energy(q), rested.potential_energy(q))


def test_mjcf_carries_the_spring(robot: str) -> None:
    """Both knees, and only they, get the stiffness and rest; the rest is in qpos units."""
    m = scene_model(robot, _sprung(robot))
    k, r = SPRINGS[robot].for_robot(robot)
    for j in range(m.njnt):
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        adr = m.jnt_qposadr[j]
        if name.startswith("knee_"):
            assert m.jnt_stiffness[j] == k and m.qpos_spring[adr] == r
            assert m.qpos0[adr] == 0.0  # the knees' ref
        else:
            assert m.jnt_stiffness[j] == 0.0


@pytest.mark.parametrize("support", (0, 1))
def test_spring_force_and_energy_match_mujoco(robot: str, support: int) -> None:
    """qfrc_spring (= qfrc_passive: no damping) mapped to paper coordinates is
    ``Biped.spring_forces``; MuJoCo's potential energy (gravity and springs, energy flag) is
    ``Biped.potential_energy``; the spring part alone is ``spring_energy``."""
    params = _sprung(robot)
    biped, bare = Biped(robot, params), Biped(robot)
    bridge = Bridge(biped)
    m = scene_model(robot, params)
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    d = mujoco.MjData(m)
    q, qd, _ = random_states(robot, N, seed=70 + support)
    qpos, qvel, _ = bridge.to_mujoco(q, qd, support=support)
    spring = np.empty_like(qpos)
    passive = np.empty_like(qpos)
    energy = np.empty(N)
    for i in range(N):
        d.qpos[:], d.qvel[:] = qpos[i], qvel[i]
        mujoco.mj_forward(m, d)
        spring[i], passive[i], energy[i] = d.qfrc_spring, d.qfrc_passive, d.energy[0]
    analytic = biped.spring_forces(q)
    assert np.abs(analytic).max() > 10.0  # the states load the springs
    assert rel_err(bridge.force_to_paper(spring, q, support), analytic) <= TOL
    assert np.array_equal(spring, passive)
    assert rel_err(energy[:, None], biped.potential_energy(q)[:, None]) <= TOL
    gap = biped.potential_energy(q) - bare.potential_energy(q)
    scale = np.abs(biped.potential_energy(q)).max()
    np.testing.assert_allclose(gap, biped.spring_energy(q), rtol=0, atol=TOL * scale)


def test_spring_force_is_minus_the_energy_gradient(robot: str) -> None:
    """Q_s = -dV_s/dq (5-point differences at h = 1e-4: truncation 0 for a quadratic, round-off
    ~1e-16 V / h ~ 1e-10 relative, so 1e-8), and the joint torque is -k (theta - rest) on the
    knees only."""
    biped = Biped(robot, _sprung(robot))
    q, _, _ = random_states(robot, 10, seed=80)
    h = 1e-4
    grad = np.column_stack([
        derivative(lambda t, e=e: biped.spring_energy(q + t * e), h) for e in np.eye(11)
    ])
    assert rel_err(-grad, biped.spring_forces(q)) <= 1e-8
    k, r = SPRINGS[robot].for_robot(robot)
    tau = biped.spring_joint_torques(q)
    theta = biped.joint_angles(q)
    knees = [JOINT_NAMES.index("knee_s"), JOINT_NAMES.index("knee_w")]
    np.testing.assert_array_equal(tau[:, knees], -k * (theta[:, knees] - r))
    assert not np.delete(tau, knees, axis=1).any()


@pytest.mark.parametrize("support", (0, 1))
def test_mj_inverse_with_springs_is_total_minus_spring(robot: str, support: int) -> None:
    """With springs, MuJoCo's qfrc_inverse (constraints off) is what the motors and outside
    forces supply: the analytic M qdd + V + G minus Q_s."""
    params = _sprung(robot)
    biped = Biped(robot, params)
    bridge = Bridge(biped)
    m = scene_model(robot, params)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    d = mujoco.MjData(m)
    q, qd, qdd = random_states(robot, N, seed=90 + support)
    qpos, qvel, qacc = bridge.to_mujoco(q, qd, qdd, support)
    qfrc = np.empty_like(qpos)
    for i in range(N):
        d.qpos[:], d.qvel[:], d.qacc[:] = qpos[i], qvel[i], qacc[i]
        mujoco.mj_inverse(m, d)
        qfrc[i] = d.qfrc_inverse
    motors = biped.generalized_forces(q, qd, qdd, "flight") - biped.spring_forces(q)
    assert rel_err(bridge.force_to_paper(qfrc, q, support), motors) <= ID_TOL


def test_casadi_springs_match_the_model(robot: str) -> None:
    """CasADi's knee spring (stiffness and rest as arguments) and the model's own passive
    force equal ``Biped``'s to round-off."""
    params = _sprung(robot)
    biped, cm = Biped(robot, params), CasadiBiped(robot, params)
    q, _, _ = random_states(robot, 20, seed=95)
    k, r = SPRINGS[robot].for_robot(robot)
    tau = np.stack([np.asarray(cm.knee_spring(qi, k, r)[0]).ravel() for qi in q])
    energy = np.array([float(cm.knee_spring(qi, k, r)[1]) for qi in q])
    q_s = np.stack([np.asarray(cm.spring_forces(qi)).ravel() for qi in q])
    assert rel_err(tau, biped.spring_joint_torques(q)) <= TOL
    assert rel_err(q_s, biped.spring_forces(q)) <= TOL
    assert rel_err(energy[:, None], biped.spring_energy(q)[:, None]) <= TOL
    bare = CasadiBiped(robot)
    assert not np.asarray(bare.spring_forces(q[0])).any()


def test_spring_model_selection_and_bad_input() -> None:
    """A preset by name or a KneeSprings; a negative stiffness or an unknown preset is
    refused with a one-line error naming it."""
    assert with_springs("none").springs == KneeSprings() == PARAMS.springs
    assert set(SPRING_PRESETS) >= {"none"}
    s = KneeSprings.of("II", 1.5e4, 0.02)
    assert KneeSprings.from_json("II", s.to_json("II")) == s
    assert s.active("II") and not s.active("I")
    with pytest.raises(ValueError, match="slide_stiffness"):
        KneeSprings(slide_stiffness=-1.0)
    with pytest.raises(ValueError, match="unknown spring model 'soft'"):
        with_springs("soft")
    with pytest.raises(ValueError, match="knee spring"):
        KneeSprings.from_json("I", {"stiffness": 1.0})
    for bad in (None, True, "1e3", float("nan")):
        with pytest.raises(ValueError, match="knee spring stiffness"):
            KneeSprings.from_json("I", {"stiffness": bad, "rest": 0.5})


@pytest.mark.parametrize("flight", (False, True))
def test_computed_torque_with_springs_is_the_motors(robot: str, flight: bool) -> None:
    """``underactuated.output_computed_torque`` with springs: its torques plus the springs'
    drive the model (forward dynamics, a solve with M's condition ~1e4: 1e-10 relative) to the
    same qdd, and equal the unsprung robot's torques minus the spring torque (the springs act
    on the joints only; the passive rows do not change)."""
    from biped_mj.robot.underactuated import output_computed_torque

    biped, bare = Biped(robot, _sprung(robot)), Biped(robot)
    q, qd, _ = random_states(robot, 5, seed=97, phase="flight" if flight else "stance")
    ydd = np.random.default_rng(98).normal(0.0, 20.0, (5, 8))
    outputs = biped.joint_matrix[1:]
    for i in range(5):
        tau, qdd = output_computed_torque(biped, q[i], qd[i], outputs, ydd[i], flight)
        tau0, qdd0 = output_computed_torque(bare, q[i], qd[i], outputs, ydd[i], flight)
        np.testing.assert_array_equal(qdd, qdd0)
        spring = biped.spring_joint_torques(q[i])[0]
        np.testing.assert_allclose(tau, tau0 - spring, rtol=0, atol=1e-12 * np.abs(tau0).max())
        if flight:
            gen = biped.spring_forces(q[i])[0]
            gen[2:] += biped.link_torques(tau)[0]
            back = biped.forward_dynamics(q[i], qd[i], gen[None], "flight")[0]
            assert rel_err(back[None], qdd[None]) <= 1e-10


def test_codesigned_preset_is_what_the_shipped_spring_gaits_record(robot: str) -> None:
    """The "codesigned" preset and the built-in springs_<r>.json gaits carry the same spring
    (the gait file selects the spring model it was designed with); the MJCF of the preset
    carries it too."""
    from biped_mj.gait.spec import GAIT_DIR
    from biped_mj.gait.springs import gait_params
    from biped_mj.gait.trajectory import load_gait

    spec = load_gait(str(GAIT_DIR / f"springs_{robot.lower()}.json"), robot)
    preset = SPRING_PRESETS["codesigned"]
    assert gait_params(spec, robot).springs.for_robot(robot) == preset.for_robot(robot)
    m = scene_model(robot, with_springs("codesigned"))
    k, r = preset.for_robot(robot)
    knee = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "knee_l")
    assert m.jnt_stiffness[knee] == pytest.approx(k, rel=1e-9)  # 10 digits in the MJCF
    assert m.qpos_spring[m.jnt_qposadr[knee]] == pytest.approx(r, rel=1e-9)


@pytest.mark.parametrize("gait", ["springs", "collocated"])
def test_closed_loop_has_the_gaits_spring(robot: str, gait: str) -> None:
    """``--gait springs`` is springs_<r>.json, and a closed loop on it gets the spring the gait
    records in both its plant (the knee joints' stiffness and springref) and its controller's
    model; the collocated gait, none. The MJCF writes 10 digits: rel 1e-9."""
    from biped_mj.gait.spec import GAIT_DIR, gait_path
    from biped_mj.sim.rollout import ClosedLoop

    if gait == "springs":
        assert gait_path(gait, robot) == GAIT_DIR / f"springs_{robot.lower()}.json"
    made: list[Biped] = []

    def factory(model: Biped, table: object, limits: np.ndarray) -> object:
        made.append(model)
        return object()  # not run: only the loop's construction is checked

    loop = ClosedLoop(robot, gait, factory, compiled=False)
    k, r = SPRING_PRESETS["codesigned" if gait == "springs" else "none"].for_robot(robot)
    assert made[0] is loop.model and loop.model.spring_stiffness == pytest.approx(k, rel=1e-12)
    assert loop.model.spring_rest == pytest.approx(r, rel=1e-12)
    for name in ("knee_l", "knee_r"):
        j = mujoco.mj_name2id(loop.m, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert loop.m.jnt_stiffness[j] == pytest.approx(k, rel=1e-9)
        assert loop.m.qpos_spring[loop.m.jnt_qposadr[j]] == pytest.approx(r, rel=1e-9, abs=0.0)


def test_recorded_study_reprices_the_builtin_gaits_as_recorded(tmp_path) -> None:
    """The main job's cheap spring study: the record's co-design and sweep, and the breakdown
    of the built-in springs gaits computed again gives the motors' E_abs the record holds for
    the gait file it wrote (the same file, the same quadrature: rel 1e-9, round-off only)."""
    from biped_mj.analysis.spring_study import RECORD, recorded_study
    from biped_mj.io import read_json

    rec = read_json(RECORD, "record")
    out = recorded_study(tmp_path)
    assert {p.name for p in tmp_path.iterdir()} == {"springs.json", "breakdown.md",
                                                    "springs_sweep.png"}
    for r in ("I", "II"):
        got, want = out["robots"][r]["optimum"], rec["robots"][r]["optimum"]
        assert got["e_abs_gait_file_J_per_stride"] == pytest.approx(
            want["e_abs_gait_file_J_per_stride"], rel=1e-9)
        assert out["robots"][r]["sweep"] == rec["robots"][r]["sweep"]
        assert got["stiffness"] == want["stiffness"] == SPRING_PRESETS["codesigned"].for_robot(r)[0]


def test_measured_split_of_a_synthetic_log() -> None:
    """``spring_closed_loop.measured_split`` on a log of constant actuator power: every
    actuator 2 W (force 4 N at -0.5 m/s: |P| counts), 1 ms steps, strides of 400 steps; the
    steady strides (after the first 3) each hold 8 x 2 W x 0.4 s = 6.4 J, the knees' first
    0.1 s 2 x 2 W x 0.1 s = 0.4 J. Exact up to round-off (1e-12 J)."""
    from biped_mj.analysis.spring_closed_loop import MUJOCO_KNEES, measured_split
    from biped_mj.sim.summary import SETTLE_STRIDES

    names = ["hip_l", *MUJOCO_KNEES[:1], "ankle_l", "hip_r", *MUJOCO_KNEES[1:], "ankle_r",
             "shoulder_l", "shoulder_r"]
    n_strides, per = SETTLE_STRIDES + 4, 400
    stride = np.repeat(np.arange(n_strides), per)
    arrays = {"stride": stride, "actuator_force": np.full((stride.size, 8), 4.0),
              "actuator_velocity": np.full((stride.size, 8), -0.5)}
    got = measured_split(arrays, names, 1e-3)
    assert got["e_abs"] == pytest.approx(6.4, abs=1e-12)
    assert got["knees_touchdown"] == pytest.approx(0.4, abs=1e-12)
    assert got["rest"] == pytest.approx(6.0, abs=1e-12)
    with pytest.raises(ValueError, match="no complete stride"):
        measured_split({k: v[: 2 * per] for k, v in arrays.items()}, names, 1e-3)


def test_analysis_split_is_the_breakdowns_e_abs(robot: str) -> None:
    """``spring_closed_loop.analysis_split`` of the springs gait: its parts sum to its E_abs,
    which is ``energy_breakdown``'s (the same integrand on a finer grid: the midpoint rule
    converges to ~1e-5 relative at 1000 samples per stride, ``inverse_dynamics``; measured
    1.1e-5, so within 1e-4)."""
    from biped_mj.analysis.energy_breakdown import energy_breakdown
    from biped_mj.analysis.spring_closed_loop import analysis_split
    from biped_mj.gait.trajectory import load_trajectory

    traj = load_trajectory("springs", robot)
    got = analysis_split(robot, traj)
    assert got["knees_touchdown"] + got["rest"] == pytest.approx(got["e_abs"], rel=1e-12)
    assert got["e_abs"] == pytest.approx(energy_breakdown(robot, traj).e_abs, rel=1e-4)


def test_malformed_spring_record_is_refused_at_load(tmp_path) -> None:
    """A gait file whose knee-spring record is malformed is refused when the gait is loaded
    (one line naming the value), not when a closed loop is built from it."""
    import json

    from biped_mj.gait.spec import gait_path
    from biped_mj.gait.trajectory import load_gait

    data = json.loads(gait_path("springs", "I").read_text())
    data["springs"]["stiffness"] = None
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="knee spring stiffness None") as e:
        load_gait(str(bad), "I")
    assert "\n" not in str(e.value)
