"""The compiled stepping loop (``rollout._run_loop``) against the Python one
(``ClosedLoop.step``), and the floor-contact rule both use against MuJoCo's contact list.

The two loops call the same control kernel and the same MuJoCo functions in the same order,
so their logs must agree. Not bit for bit in principle: numba compiles the kernel once inlined
into the loop and once behind the Python wrapper, and LLVM may contract multiply-adds
differently (round-off, ~1e-16 relative); a logic difference would show up as an O(1)
difference, or as different events. The tolerance is 1e-9 (absolute on angles in rad, rates,
and forces in N): round-off amplified over a few strides of a stable loop stays far below it.
"""

from __future__ import annotations

import re
from typing import Any

import mujoco
import numpy as np
import pytest

from biped_mj.gait.trajectory import load_trajectory
from biped_mj.sim.eventgains import event_gains
from biped_mj.sim.loop import has_compiled_loop
from biped_mj.sim.rollout import ClosedLoop, simulate
from biped_mj.sim.rules import Push, SimulationError
from controllers.gains import TrackerGains
from controllers.kernels import new_state
from controllers.tracker import RunningTracker

TOL = 1e-9


@pytest.mark.parametrize("robot", ["I", "II"])
def test_compiled_loop_equals_python_loop(robot: str) -> None:
    push = Push(stride=1, impulse_x=2.0)  # the push path too
    holder: list[RunningTracker] = []

    def factory(model: Any, table: Any, limits: Any) -> RunningTracker:
        holder.append(RunningTracker(model, table, limits))
        return holder[-1]

    a = simulate(robot, strides=3, push=push, seed=4, progress=False, compiled=True,
                 controller_factory=factory)
    assert has_compiled_loop(holder[0])  # else both runs would take the Python loop
    b = simulate(robot, strides=3, push=push, seed=4, progress=False, compiled=False,
                 controller_factory=factory)
    assert a.summary["sim_steps"] == b.summary["sim_steps"] > 1000
    assert a.summary["events"] == b.summary["events"]
    assert len(a.summary["events"]) == 1 + 2 * 3  # start, then a lift-off and touchdown each
    for key, x in a.arrays.items():
        y = b.arrays[key]
        if x.dtype.kind in "biu":
            np.testing.assert_array_equal(x, y, err_msg=key)
        else:
            assert np.abs(x - y).max() <= TOL, key


class _SmallLog(RunningTracker):
    """The tracker with an event log of 4 slots to begin with (``control`` is the tracker's
    own, so ``simulate`` still runs the compiled loop)."""

    def reset(self, support: int = 0, t: float = 0.0) -> None:
        self.state = new_state(support, t, capacity=4)


def test_event_log_grows_past_its_capacity() -> None:
    """The tracker's event log is a fixed array the loop refills between chunks: a run that
    starts with 4 slots logs every lift-off and touchdown of 12 strides, in time order."""
    holder: list[RunningTracker] = []
    gains = event_gains("II", load_trajectory("collocated", "II"), ClosedLoop)  # simulate's

    def factory(model: Any, table: Any, limits: Any) -> RunningTracker:
        holder.append(_SmallLog(model, table, limits, gains))
        return holder[-1]

    ro = simulate("II", strides=12, seed=0, progress=False, controller_factory=factory)
    assert has_compiled_loop(holder[0])
    events = ro.summary["events"]
    assert [e[0] for e in events] == ["start"] + ["liftoff", "touchdown"] * 12
    times = [e[1] for e in events]
    assert times == sorted(times)
    assert holder[0].state.ev_kind.size >= len(events) > 4


class _Limp:
    """No torque at all: the robot collapses onto the floor."""

    phase, stride, support = 0, 0, 0
    events: list[tuple[str, float]] = []
    reference_mj = np.zeros(8)

    def reset(self, support: int = 0, t: float = 0.0) -> None:
        pass

    def control(self, t: float, qpos: Any, qvel: Any, toe_force: Any) -> np.ndarray:
        return np.zeros(8)


def _mujoco_limb_contacts(loop: ClosedLoop) -> set[int]:
    """Robot geoms other than the toes in contact with a world geom, from ``d.contact``."""
    m, d = loop.m, loop.d
    toes = {m.geom("toe_l").id, m.geom("toe_r").id}
    found = set()
    for i in range(d.ncon):
        g1, g2 = int(d.contact[i].geom1), int(d.contact[i].geom2)
        for a, b in ((g1, g2), (g2, g1)):
            if m.geom_bodyid[b] == 0 and m.geom_bodyid[a] != 0 and a not in toes:
                found.add(a)
    return found


@pytest.mark.parametrize("controller", ["tracker", "limp"])
def test_fall_sensors_equal_mujoco_contacts(controller: str) -> None:
    """After every step the fall sensors (``plant.fall_geoms``, contact sensors against the
    world body) report exactly the limb contacts in MuJoCo's contact list of that step: none
    on a run, the limbs of a robot that collapses."""
    factory = None if controller == "tracker" else (lambda model, table, limits: _Limp())
    loop = ClosedLoop("II", "collocated", factory)
    loop.start(0)
    m, d = loop.m, loop.d
    seen = 0
    for _ in range(1200):
        toe_force = d.sensordata[loop.grf_adr + 2].copy()  # last step's, as the loops hand it over
        mujoco.mj_step1(m, d)
        d.ctrl[:] = loop.ctl.control(d.time, d.qpos.copy(), d.qvel.copy(), toe_force)
        mujoco.mj_step2(m, d)  # contacts of this step's positions; sensors at its acc stage
        sensed = {int(g) for g, a in zip(loop.fall_geom, loop.fall_adr, strict=True)
                  if d.sensordata[a] > 0}
        assert sensed == _mujoco_limb_contacts(loop)
        seen += bool(sensed)
    assert (seen == 0) if controller == "tracker" else (seen > 0)


def test_compiled_loop_reports_instability(
    capfd: pytest.CaptureFixture[str], tmp_path: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A NaN torque from the tracker kernel (a NaN gain put into its constants, past the
    gains' own check) is MuJoCo's bad-control warning: the compiled loop stops at once and
    raises with the time and the state."""

    def factory(model: Any, table: Any, limits: Any) -> RunningTracker:
        ctl = RunningTracker(model, table, limits)
        ctl.consts = ctl.consts._replace(kp=float("nan"))
        return ctl

    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warnings to ./MUJOCO_LOG.TXT
    with pytest.raises(SimulationError) as info:
        simulate("II", strides=1, controller_factory=factory, progress=False)
    msg = str(info.value)
    assert re.search(r"t = 0\.0000 s \(warnings: mjWARN_BADCTRL\)", msg), msg
    assert "qpos = [" in msg
    capfd.readouterr()  # MuJoCo's own printed warning


@pytest.mark.parametrize(
    ("field", "value"),
    [("omega", 0.0), ("omega", float("nan")), ("blend_time", -0.1), ("f_off", 50.0),
     ("mu", -0.5)],
)
def test_bad_gains_are_a_value_error(field: str, value: float) -> None:
    """Gains the kernel cannot use (no error dynamics, an inverted contact hysteresis, no
    friction cone) are refused when made, with the bad value named, not met mid-run."""
    with pytest.raises(ValueError, match=field):
        TrackerGains(**{"omega": 30.0, field: value})
