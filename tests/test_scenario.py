"""Scenarios act as specified: pushes, sensing, plant mismatch, terrain, actuation.

Tolerances: momentum and torque identities hold to round-off of a few hundred steps (1e-9 in
N s, N m); the noise statistics are sample statistics of a few thousand draws (10 % on a
standard deviation); geometry is exact up to float round-off (1e-12 m).
"""

from __future__ import annotations

import json
import math
from typing import Any

import mujoco
import numpy as np
import pytest

from biped_mj.sim.plant import FLAT_START_M, HFIELD_CELL_M, build_plant
from biped_mj.sim.rollout import ClosedLoop, rerun, simulate
from biped_mj.sim.scenario import PushSpec, Scenario, Sensing
from controllers.tracker import RunningTracker


def _external_impulses(
    m: mujoco.MjModel, a: dict[str, np.ndarray], rows: np.ndarray
) -> np.ndarray:
    """(len(rows), 2): N s, the impulse from outside the robot (x, z) over each logged step.

    MuJoCo's step is M(q_k) (v_k+1 - v_k) = dt (tau_k - c(q_k, v_k)) (no damping, so the
    implicit-fast integrator is this Euler step), with c the bias (Coriolis, centrifugal,
    gravity). The root's slide x and slide z rows of tau hold no actuator and, in flight, no
    contact: only the outside force on the robot. So M(q_k) (v_k+1 - v_k) + dt c(q_k, v_k) in
    those rows is the outside impulse of step k, minus gravity's, exactly up to round-off.
    """
    d = mujoco.MjData(m)
    res = np.zeros(m.nv)
    out = []
    for i in rows:
        d.qpos[:], d.qvel[:] = a["qpos"][i], a["qvel"][i]
        mujoco.mj_forward(m, d)
        mujoco.mj_mulM(m, d, res, a["qvel"][i + 1] - a["qvel"][i])
        out.append((res + m.opt.timestep * d.qfrc_bias)[:2].copy())
    return np.array(out)


@pytest.mark.parametrize("at", ["apex", "liftoff"])
def test_a_flight_push_changes_momentum_by_its_impulse(at: str) -> None:
    """In flight only gravity and the push act on the robot from outside: the
    push's force acts on exactly its 20 steps, and the outside impulse over the flight is the
    push's, to round-off."""
    push = PushSpec(stride=2, at=at, offset_s=0.01, impulse_Ns=(6.0, 4.0), duration_s=0.02)
    ro = simulate("II", strides=4, progress=False, scenario=Scenario(pushes=(push,)))
    a, m = ro.arrays, build_plant("II")
    rows = np.flatnonzero((a["stride"] == 2) & (a["phase"] == 1) & ~a["contact"].any(axis=1))
    rows = rows[(rows > rows[0] + 2) & (rows < rows[-1] - 2)]  # clear of the contact edges
    external = _external_impulses(m, a, rows)
    pushed = np.flatnonzero(np.abs(external).max(axis=1) > 1e-9)
    assert len(pushed) == 20 and np.all(np.diff(pushed) == 1)  # 20 consecutive 1 ms steps
    np.testing.assert_allclose(external.sum(axis=0), [6.0, 4.0], atol=1e-9)
    np.testing.assert_allclose(external[pushed], np.tile([0.3, 0.2], (20, 1)), atol=1e-10)
    if at == "liftoff":  # 10 ms after the loop sees the lift-off: the step after the row
        first = np.flatnonzero((a["stride"] == 2) & (a["phase"] == 1))[0]  # that reports it
        assert rows[pushed[0]] == first + 1 + 10


def test_push_timing_follows_its_event() -> None:
    """A touchdown push with an offset starts exactly at the touchdown's step plus the offset,
    and a midstance push half a measured stance after the touchdown (within one step)."""
    pushes = (PushSpec(stride=3, at="touchdown", offset_s=0.005, impulse_Ns=(1.0, 0.0)),
              PushSpec(stride=4, at="midstance", impulse_Ns=(0.0, 1.0)))
    loop = ClosedLoop("I", scenario=Scenario(pushes=pushes))
    loop.start(0)
    on: dict[int, list[float]] = {0: [], 1: []}
    torso = loop.m.body("torso").id
    while loop.ctl.stride < 5 and loop.step():
        f = loop.d.xfrc_applied[torso]
        t = loop.last["t"]
        if f[0] != 0.0:
            on[0].append(t)
        if f[2] != 0.0:
            on[1].append(t)
    td = [t for k, t in loop.ctl.events if k == "touchdown"]
    lo = [t for k, t in loop.ctl.events if k == "liftoff"]
    dt = loop.m.opt.timestep
    assert len(on[0]) == len(on[1]) == 10  # 10 ms at 1 ms steps
    assert abs(on[0][0] - (td[2] + 0.005)) <= dt + 1e-12  # stride k starts at touchdown k - 1
    stance3 = lo[3] - td[2]
    assert abs(on[1][0] - (td[3] + 0.5 * stance3)) <= 2 * dt + 1e-12


def test_zero_noise_is_bit_identical_to_no_scenario() -> None:
    base = simulate("I", strides=3, progress=False)
    zero = simulate("I", strides=3, progress=False, scenario=Scenario(
        sensing=Sensing(angle_noise_rad=0.0, rate_noise=0.0, delay_steps=0)))
    for k, v in base.arrays.items():
        np.testing.assert_array_equal(v, zero.arrays[k], err_msg=k)


class _Recorder(RunningTracker):
    """The tracker, recording what it is shown (so the Python loop runs it)."""

    seen: list[np.ndarray]

    def control(self, t: float, qpos: Any, qvel: Any, toe_force: Any) -> np.ndarray:
        self.seen.append(np.r_[qpos, qvel, toe_force])
        return super().control(t, qpos, qvel, toe_force)


def _seen(scenario: Scenario, strides: int = 2) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    holder: list[_Recorder] = []

    def factory(model: Any, table: Any, limits: Any) -> _Recorder:
        holder.append(_Recorder(model, table, limits))
        holder[-1].seen = []
        return holder[-1]

    ro = simulate("II", strides=strides, progress=False, scenario=scenario,
                  controller_factory=factory)
    return np.array(holder[0].seen)[: len(ro.arrays["t"])], ro.arrays


def test_sensing_noise_delay_and_encoder_act_as_specified() -> None:
    nq = 11
    seen, a = _seen(Scenario(seed=3, sensing=Sensing(delay_steps=2)))
    np.testing.assert_array_equal(seen[2:, :nq], a["qpos"][:-2])  # 2 steps old, exactly
    np.testing.assert_array_equal(seen[:3, :nq], np.repeat(a["qpos"][:1], 3, axis=0))
    seen, a = _seen(Scenario(seed=3, sensing=Sensing(angle_noise_rad=1e-3, rate_noise=0.05,
                                                     position_noise_m=2e-3)))
    err_q, err_v = seen[:, :nq] - a["qpos"], seen[:, nq : 2 * nq] - a["qvel"]
    slide = [0, 1, 4, 7]  # Robot II's qpos: root x, root z, knee slides
    hinge = [i for i in range(nq) if i not in slide]
    assert np.std(err_q[:, hinge]) == pytest.approx(1e-3, rel=0.1)
    assert np.std(err_q[:, slide]) == pytest.approx(2e-3, rel=0.1)
    assert np.std(err_v) == pytest.approx(0.05, rel=0.1)
    assert abs(np.mean(err_v)) < 0.05 * 4 / math.sqrt(err_v.size)  # unbiased, 4 sigma
    seen, a = _seen(Scenario(sensing=Sensing(encoder_counts_per_rev=4096)))
    quantum = 2 * math.pi / 4096
    hinge_q = seen[:, hinge]
    np.testing.assert_allclose(hinge_q / quantum, np.round(hinge_q / quantum), atol=1e-6)
    assert np.abs(hinge_q - a["qpos"][:, hinge]).max() <= quantum / 2 + 1e-12
    np.testing.assert_array_equal(seen[:, slide], a["qpos"][:, slide])  # slides not encoded


def test_noise_is_seeded_and_independent_of_the_run_length() -> None:
    """The same seed gives the same noise whether the run is cut into calls or not; another
    seed another run."""
    scn = Scenario(seed=7, sensing=Sensing(angle_noise_rad=2e-4))
    a = simulate("I", strides=2, progress=False, scenario=scn)
    b = simulate("I", strides=3, progress=False, scenario=scn)
    n = len(a.arrays["t"])
    np.testing.assert_array_equal(a.arrays["qpos"], b.arrays["qpos"][:n])
    c = simulate("I", strides=2, progress=False,
                 scenario=Scenario(seed=8, sensing=scn.sensing))
    assert not np.array_equal(a.arrays["qpos"][-1], c.arrays["qpos"][-1])


def test_mass_scale_changes_the_plant_not_the_controller() -> None:
    nominal = ClosedLoop("II")
    scn = Scenario.from_json({"plant": {"mass_scale": 1.1, "body_mass_scale": {"torso": 1.06}}})
    heavy = ClosedLoop("II", scenario=scn)
    k = np.full(nominal.m.nbody, 1.1)
    k[nominal.m.body("torso").id] *= 1.06
    k[0] = 1.0  # the world
    np.testing.assert_allclose(heavy.m.body_mass, nominal.m.body_mass * k, rtol=1e-15)
    np.testing.assert_allclose(heavy.m.body_inertia, nominal.m.body_inertia * k[:, None],
                               rtol=1e-15)
    # the controller's model: the parameter table's masses, whatever the plant's
    np.testing.assert_array_equal(heavy.ctl.model.masses, nominal.ctl.model.masses)
    np.testing.assert_array_equal(heavy.ctl.model.inertias, nominal.ctl.model.inertias)
    np.testing.assert_array_equal(heavy.ctl.consts.limits, nominal.ctl.consts.limits)


def test_actuation_limits_and_lag() -> None:
    scn = Scenario.from_json({"actuation": {"limit_scale": 0.5, "lag_s": 0.004}})
    loop = ClosedLoop("I", scenario=scn)
    nominal = ClosedLoop("I")
    np.testing.assert_allclose(loop.m.actuator_ctrlrange, 0.5 * nominal.m.actuator_ctrlrange)
    np.testing.assert_array_equal(loop.ctl.consts.limits, nominal.ctl.consts.limits)
    ro = simulate("I", strides=1, progress=False, scenario=scn)
    dt, tau = loop.m.opt.timestep, 0.004
    lim = loop.m.actuator_ctrlrange[:, 1]
    f, u = ro.arrays["actuator_force"], np.clip(ro.arrays["ctrl"], -lim, lim)  # MuJoCo clamps
    # filterexact: act_next = act + (1 - exp(-dt/tau)) (ctrl - act); force = act (gain 1)
    pred = f[:-1] + (1.0 - math.exp(-dt / tau)) * (u[:-1] - f[:-1])
    np.testing.assert_allclose(f[1:], pred, atol=1e-9)


def _geom_top(m: mujoco.MjModel, name: str, x: float) -> float:
    """z of the top face of box ``name`` at world x (on its centre line y = 0)."""
    g = m.geom(name).id
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rot = d.geom_xmat[g].reshape(3, 3)
    normal = rot[:, 2]
    top_centre = d.geom_xpos[g] + rot[:, 2] * m.geom_size[g, 2]
    # the plane through top_centre with this normal, at world x
    return float(top_centre[2] - (normal[0] * (x - top_centre[0])) / normal[2])


def test_terrain_geometry() -> None:
    scn = Scenario.from_json({"terrain": {"steps": [{"at_m": 2.0, "height_m": 0.03},
                                                    {"at_m": 4.0, "height_m": -0.02}],
                                          "friction": 0.6}})
    m = build_plant("I", scn)
    assert _geom_top(m, "step_0", 1.0) == pytest.approx(0.0, abs=1e-12)
    assert _geom_top(m, "step_1", 3.0) == pytest.approx(0.03, abs=1e-12)
    floor = m.geom("floor").id
    assert m.geom_pos[floor, 2] == pytest.approx(-0.02, abs=1e-12)  # the lowest level
    world = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0]
    assert all(m.geom_friction[g, 0] == 0.6 for g in world)
    # a slope tilts the floor's normal by the angle, uphill forwards
    m = build_plant("I", Scenario.from_json({"terrain": {"slope_deg": 3.0}}))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    normal = d.geom_xmat[m.geom("floor").id].reshape(3, 3)[:, 2]
    assert math.degrees(math.atan2(-normal[0], normal[2])) == pytest.approx(3.0, abs=1e-9)
    # roughness: a height field of the asked standard deviation, flat at the start
    m = build_plant("I", Scenario.from_json({"terrain": {"roughness_m": 0.004}, "seed": 2}))
    h = m.hfield_data.reshape(m.hfield_nrow[0], m.hfield_ncol[0])[0] * m.hfield_size[0, 2]
    x = np.linspace(-m.hfield_size[0, 0], m.hfield_size[0, 0], len(h)) + m.geom_pos[
        m.geom("rough_floor").id, 0]
    z = h + m.geom_pos[m.geom("rough_floor").id, 2]
    # MuJoCo keeps height-field data in float32: 1e-8 m is a few ulps of the 3 cm span
    assert np.abs(z[np.abs(x) <= FLAT_START_M - HFIELD_CELL_M]).max() < 1e-8
    assert np.std(z[np.abs(x) > FLAT_START_M]) == pytest.approx(0.004, rel=0.1)


def test_a_step_carries_the_toe() -> None:
    """On a 2 cm step the landing toe's force is sensed while its centre is 2 cm + a radius
    up: the step is real ground to the sensors and the contact model."""
    scn = Scenario.from_json({"terrain": {"steps": [{"at_m": 1.5, "height_m": 0.02}]}})
    ro = simulate("II", strides=6, progress=False, scenario=scn)
    m = build_plant("II", scn)
    d = mujoco.MjData(m)
    loaded_high = False
    for i in np.flatnonzero(ro.arrays["contact"].any(axis=1))[::5]:
        d.qpos[:] = ro.arrays["qpos"][i]
        mujoco.mj_kinematics(m, d)
        for side in ("l", "r"):
            toe = m.geom(f"toe_{side}").id
            z = d.geom_xpos[toe, 2] - m.geom_size[toe, 0]  # the toe sphere's bottom
            k = 0 if side == "l" else 1
            if ro.arrays["grf"][i, k, 2] > 50.0 and abs(z - 0.02) < 2e-3:
                loaded_high = True
    assert loaded_high


def test_scenario_json_round_trip_and_errors() -> None:
    data = {"seed": 4, "pushes": [{"stride": 3, "at": "midstance", "impulse_Ns": [5, 0]}],
            "sensing": {"delay_steps": 1}, "terrain": {"slope_deg": 1.0}}
    s = Scenario.from_json(data)
    assert Scenario.from_json(json.loads(json.dumps(s.to_json()))) == s
    assert s.replace("pushes.0.impulse_Ns.0", -5).pushes[0].impulse_Ns == (-5.0, 0.0)
    for bad, words in [({"sensing": {"delay": 1}}, "unknown key 'delay'"),
                       ({"pushes": [{"at": "noon"}]}, "allowed: touchdown"),
                       ({"seed": -1}, "seed"), ({"plant": {"mass_scale": 0}}, "> 0")]:
        with pytest.raises(ValueError, match=words):
            Scenario.from_json(bad)
    with pytest.raises(ValueError, match="allowed: "):
        ClosedLoop("I", scenario=Scenario(pushes=(PushSpec(body="tail"),)))
    with pytest.raises(ValueError, match="body_mass_scale names body 'tail'"):
        build_plant("I", Scenario.from_json({"plant": {"body_mass_scale": {"tail": 2.0}}}))


def test_summary_records_the_scenario_and_reruns_it() -> None:
    scn = Scenario.from_json({"seed": 5, "sensing": {"angle_noise_rad": 1e-4},
                              "pushes": [{"stride": 1, "impulse_Ns": [3, 0]}]})
    ro = simulate("I", strides=3, progress=False, scenario=scn)
    s = json.loads(json.dumps(ro.summary))
    assert Scenario.from_json(s["scenario"]) == scn
    again = rerun(s)
    np.testing.assert_array_equal(again.arrays["qpos"], ro.arrays["qpos"])
