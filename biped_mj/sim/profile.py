"""Speed changes within one closed-loop run: a speed profile over the built-in family gaits.

A profile ``V1:V2:...:Vn`` (m/s, each a speed of ``gait.spec.FAMILY_SPEEDS``) is a commanded
speed per stride: piecewise linear through the values, the n knots evenly spaced over the
run's strides (knot j at stride j (N - 1) / (n - 1) of N strides; one value: held); a value
repeated holds it. The run tracks the family gait ``collocated@V`` nearest the commanded
speed, stepping to a neighbouring family speed (0.25 m/s apart) at most once per K strides
(a step down takes the K strides of its slow-down, below),
where K is the strides the held gait's event-gain closed loop takes to settle to
``SETTLE_FRACTION``: K = ceil(ln(SETTLE_FRACTION) / ln(rho)), rho the largest closed-loop
eigenvalue modulus of its stride-to-stride LQR (``sim.eventgains``, its last pass).

Each gait has its own tracker (table, references and event gains, cached per gait). A switch
happens at a touchdown: the compiled loop stops as the stride counter reaches the switch
stride (right after the touchdown step), and the next tracker takes over the very same
``TrackerState`` (phase, support leg, stride count, contact, event times, speed integral), so
the stepping goes on in the same MjData with the other tracker's constants, compiled, at the
same cost per step. Two things of the state belong to the gait and are set anew at the
switch: the touchdown blend is computed again against the new gait's stance reference (the
blend starts from the measured output error, as at any touchdown), and this stride's event
inputs are recomputed with the new gait's gains from the last apex state. (Handing over at
the apex of the flight before instead was measured no better: Robot II held 3.5-4.0 m/s within
0.1 % handing over at the touchdown, within 2.6 % at the apex, where the switch stride itself
mixes both gaits. Handing over at the lift-off, so that the new gait's own flight leads to
its own landing, holds Robot II's 4.25 -> 4.00 m/s but falls on the way up: Robot II at
4.00 -> 4.25, Robot I at 4.25 -> 4.50 m/s.)

The speed target is not stepped, and no gait runs above its own speed. A step up hands over
at once, and the new tracker's speed target and reference apex speed
(``TrackerConsts.v_target``, ``x_ref[0]``) start at the old gait's speed and move to its own
linearly over its K strides (the constants replaced between strides, the arrays' types
unchanged). A step down first moves the held gait's target down to the next gait's speed
over the held gait's K strides and hands over then, to a tracker at its own target (the
summary's ``target_speed_mps``). A gait run above its own speed traverses its stance
reference faster than designed, and the torques its accelerations need grow with the square
of the phase rate, where the gait already uses up to ``torque_fraction`` (80 %) of the
limits: Robot I's 4.25 m/s gait handed the 4.54 m/s of its 4.50 neighbour (the target
ramped from 4.50) saturated for 46-134 steps a stride and its speed ran away to 4.92 m/s and
fell within 5 strides; the 4.50 gait slowed to 4.21 m/s first (no more saturated steps than
at its own speed) hands over to the 4.25 gait, which holds (4.30 m/s, 2-3 saturated steps a
stride). With the target stepped instead of ramped, a switch down at speed fell too (Robot I
3.25 -> 3.00 and 4.50 -> 4.25 m/s, within two strides: the stepped 8 % speed error is
outside what the linear stride controller holds).

What a switch does not bridge (measured, seed 0, the family with human timing bounds): Robot
II 4.25 -> 4.00 m/s falls at the hand-over (3.5:4.25:3.5; 4.00 -> 4.25 holds), with the
4.25 gait slowed to 3.97 m/s first or not: its landing differs (its toe bounces at every
touchdown, README, "Closed loop"). (On the earlier fixed-range family Robot I 2.50 -> 2.75,
where its timing jumped, stance 0.277 -> 0.166 s, and Robot II 2.25 <-> 2.50 fell.)

A family gait whose event-gain procedure fell (``sim.eventgains``: no event feedback; none of
the shipped family gaits with the present code) cannot be part of a profile: the run is
refused with a one-line ``ValueError`` naming it before a step is taken.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from biped_mj.gait.spec import FAMILY_SPEEDS, family_name, gait_sha256
from biped_mj.gait.springs import gait_params
from biped_mj.gait.table import StrideTable
from biped_mj.gait.trajectory import load_trajectory
from biped_mj.params import check_robot
from biped_mj.sim import eventgains
from biped_mj.sim import loop as L
from biped_mj.sim.rollout import CHUNK_STEPS, LOG_ROWS, ClosedLoop, Rollout
from biped_mj.sim.summary import rollout_summary, stride_bounds, stride_speeds
from controllers.kernels import _BLEND_PENDING, _STRIDE, _Z_SPEED, event_inputs
from controllers.tracker import RunningTracker

Array = NDArray[np.float64]

SETTLE_FRACTION = 0.05  # the event closed loop's error left when a switch may follow (5 %)
FAMILY_STEP = 0.25  # m/s, neighbouring family speeds (``FAMILY_SPEEDS``)
_PROFILE_RE = re.compile(r"^\s*[0-9.]+(\s*:\s*[0-9.]+)*\s*$")
PROFILE_FORM = ("V1:V2:...:Vn, speeds in m/s of the built-in family (1.5..4.5 in steps of "
                "0.25), e.g. 2:3:2")


def parse_profile(text: str) -> tuple[float, ...]:
    """The speeds (m/s) of a profile ``V1:V2:...``; one-line ``ValueError`` naming the bad
    value for bad syntax or a speed outside the family."""
    if not isinstance(text, str) or not _PROFILE_RE.match(text):
        raise ValueError(f"--speed-profile {text!r}: bad syntax; allowed: {PROFILE_FORM}")
    speeds = []
    for part in text.split(":"):
        try:
            v = float(part)
        except ValueError:
            raise ValueError(f"--speed-profile {text!r}: {part.strip()!r} is not a number; "
                             f"allowed: {PROFILE_FORM}") from None
        match = [s for s in FAMILY_SPEEDS if abs(s - v) < 1e-9]
        if not match:
            raise ValueError(f"--speed-profile {text!r}: {part.strip()} m/s is not a speed of "
                             f"the built-in family; allowed: {PROFILE_FORM}")
        speeds.append(match[0])
    return tuple(speeds)


def commanded_speeds(profile: tuple[float, ...], strides: int) -> Array:
    """(strides,) m/s: the commanded speed of each stride (the module docstring's profile)."""
    if len(profile) == 1 or strides == 1:
        return np.full(strides, profile[0])
    knots = np.linspace(0.0, strides - 1, len(profile))
    return np.interp(np.arange(strides), knots, np.asarray(profile))


def settle_strides(record: dict[str, Any]) -> int:
    """Strides the event closed loop of a gains record takes to settle to ``SETTLE_FRACTION``
    (its slowest eigenvalue); ``ValueError`` for a gait without event feedback or an
    unstable one."""
    if record.get("failed") or not record.get("passes"):
        raise ValueError(f"the gait has no event feedback: {record.get('failed', 'no record')}")
    rho = max(record["passes"][-1]["eig_closed_abs"])
    if not 0.0 < rho < 1.0:
        raise ValueError(f"event closed loop not stable: slowest |eigenvalue| {rho:.3f}")
    return max(1, math.ceil(math.log(SETTLE_FRACTION) / math.log(rho)))


class _Gait:
    """One family gait's tracker, its settle strides K and its slowest eigenvalue.

    ``first``: the gait ``loop`` was built on (``loop.traj`` is ``family_name(speed)``): its
    trajectory and tracker are the loop's own (``loop.traj``, ``loop.ctl``, built with the same
    model, table, limits and gains), taken rather than built a second time."""

    def __init__(self, loop: ClosedLoop, speed: float, first: bool = False) -> None:
        robot = loop.robot
        self.speed = speed
        self.traj = loop.traj if first else load_trajectory(family_name(speed), robot)
        params = gait_params(self.traj.spec, robot)
        if params != loop.params:
            raise ValueError(f"{family_name(speed)}: its knee spring differs from the first "
                             "gait's; a profile needs one plant")
        rec = eventgains.gains_record(robot, self.traj, ClosedLoop)
        if first:
            self.tracker: RunningTracker = loop.ctl
        else:
            model = loop.model
            table = StrideTable.from_trajectory(self.traj, model)
            limits = loop.m.actuator_ctrlrange[:, 1] / loop.scenario.actuation.limit_scale
            gains = eventgains.gains_from_record(robot, self.traj, rec)
            self.tracker = RunningTracker(model, table, limits, gains)
        self.consts = self.tracker.consts  # its own, unramped
        try:
            self.settle = settle_strides(rec)
            self.rho = float(max(rec["passes"][-1]["eig_closed_abs"]))
        except ValueError as err:
            raise ValueError(f"speed profile: {family_name(speed)} on Robot {robot}: {err}; "
                             "allowed: family gaits with event feedback") from None


def _hand_over(old: RunningTracker, new: RunningTracker) -> None:
    """``new`` takes over ``old``'s state at a touchdown: the blend recomputed against the new
    stance reference, this stride's event inputs from the new gait's gains."""
    st = old.state
    new.state = st
    st.si[_BLEND_PENDING] = 1
    event_inputs(new.consts, st.x_apex, st.sf[_Z_SPEED], st.si[_STRIDE], st.u)


def _ramped(g: _Gait, offset: float) -> Any:
    """``g``'s constants with its speed target and reference apex speed moved by ``offset``
    m/s (arrays of the same types: the compiled loop takes them as they are)."""
    c = g.consts
    x_ref = c.x_ref.copy()
    x_ref[0] += offset
    return c._replace(x_ref=x_ref, v_target=c.v_target + offset)


Ramp = tuple[int, int, float, float, float]  # first stride, strides, gait (m/s), offsets (m/s)


def plan_profile(commanded: Array, v0: float, settle: Callable[[float], int]
                 ) -> tuple[Array, Array, list[tuple[int, float, float]], list[Ramp]]:
    """The schedule of a profile run: per stride (``commanded``, m/s) the family gait held and
    its speed target (m/s), the hand-overs (stride, from, to) and the target ramps (first
    stride, strides, gait, offset from the gait's speed at the start and at the end), from the
    first gait ``v0`` and each gait's settle strides ``settle(v)``. At most one neighbour step
    per K strides of the gait held. A step up hands over at once and ramps the new gait's
    target up from the old gait's speed over the new gait's K; a step down first ramps the held
    gait's target down to the new gait's speed over the held gait's K (its K strides are the
    slow-down itself) and hands over then: either way no gait runs above its own speed
    (module docstring)."""
    strides = len(commanded)
    held = np.empty(strides)
    target = np.empty(strides)
    switches: list[tuple[int, float, float]] = []
    ramps: list[Ramp] = []
    v, last, s = v0, 0, 0
    ramp_end = settle(v0)  # the stride from which the held gait runs at its own target
    while s < strides:
        want = _nearest(float(commanded[s]))
        down = want < v and s >= ramp_end
        if want != v and (down or (want > v and s - last >= settle(v))):
            nv = round(float(v + FAMILY_STEP * np.sign(want - v)), 2)
            ramp_end = s
            if nv < v:  # down: the held gait slows to nv first
                k = settle(v)
                ramps.append((s, k, v, 0.0, nv - v))
                for j in range(s, min(s + k, strides)):
                    held[j] = v
                    target[j] = v + _offset(ramps[-1], j)
                s += k
                if s >= strides:
                    break
                ramps.append((s, 1, nv, 0.0, 0.0))
            else:  # up: hand over now, the new gait's target from v
                ramps.append((s, settle(nv), nv, v - nv, 0.0))
                ramp_end = s + settle(nv)
            switches.append((s, v, nv))
            v, last = nv, s
        held[s] = v
        target[s] = _ramp_speed(v, s, ramps)
        s += 1
    return held, target, switches, ramps


def _offset(ramp: Ramp, stride: int) -> float:
    """m/s: a ramp's offset of its gait's target at ``stride``, linear from the start's to the
    end's over its strides, held at either end."""
    s0, n_r, _, off0, off1 = ramp
    return off0 + (off1 - off0) * min(max((stride - s0) / n_r, 0.0), 1.0)


def _ramp_speed(v: float, stride: int, ramps: list[Ramp]) -> float:
    """The target speed (m/s) of gait ``v`` at ``stride``: its speed plus the offset of the
    last ramp of ``ramps`` on it begun by then."""
    off = 0.0
    for r in ramps:
        if r[0] <= stride and r[2] == v:
            off = _offset(r, stride)
    return v + off


def _nearest(speed: float) -> float:
    return min(FAMILY_SPEEDS, key=lambda s: abs(s - speed))


def simulate_profile(robot: str, profile: tuple[float, ...] | str, strides: int,
                     seed: int | None = 0, progress: bool = False) -> Rollout:
    """Run ``strides`` strides closed loop through the speed ``profile`` (``parse_profile``'s
    form or its tuple); returns the log and a summary with ``speed_profile``, per stride
    ``commanded_speed_mps``, ``gait_speed_mps`` (the family gait tracked) and
    ``measured_speed_mps`` (the hip's mean forward speed over the stride, touchdown to
    touchdown; NaN for stride 0, which starts at mid-stance, and strides not completed),
    the ``switches`` [(stride, from, to)], each gait's ``settle_strides`` and slowest
    eigenvalue, plus
    ``sim.summary.rollout_summary``'s numbers."""
    check_robot(robot)
    prof = parse_profile(profile) if isinstance(profile, str) else tuple(profile)
    commanded = commanded_speeds(prof, strides)
    v0 = _nearest(float(commanded[0]))
    loop = ClosedLoop(robot, family_name(v0))  # builds the first gait's tracker (loop.ctl)
    gaits: dict[float, _Gait] = {v0: _Gait(loop, v0, first=True)}

    def gait(v: float) -> _Gait:
        if v not in gaits:
            gaits[v] = _Gait(loop, v)
        return gaits[v]

    loop.start(seed)
    held, target_speed, switches, ramps = plan_profile(commanded, v0,
                                                       lambda v: gait(v).settle)
    m = loop.m
    horizon = (strides + 1) * max(gait(x).tracker.table.stride for x in gaits) * 1.5
    n_max = int(np.ceil(horizon / m.opt.timestep))
    log = L.new_log(m, min(n_max, LOG_ROWS))
    pending = list(switches)
    pending_ramps = list(ramps)
    ramp: Ramp | None = None
    done: list[tuple[int, float, float]] = []
    wall0 = time.perf_counter()
    while loop.vi[L.N_STEPS] < n_max and loop.ctl.stride < strides and not loop.fell:
        ctl = loop.ctl
        if pending_ramps and ctl.stride >= pending_ramps[0][0]:
            ramp = pending_ramps.pop(0)
        if ramp is not None:  # the target, per stride (``ramps``), set before a hand-over
            gr = gaits[ramp[2]]
            gr.tracker.consts = _ramped(gr, _offset(ramp, ctl.stride))
            if ctl.stride >= ramp[0] + ramp[1] and ramp[4] == 0.0:
                ramp = None
        # the hand-over, at the switch stride's touchdown (the compiled segment stops there)
        if pending and ctl.stride >= pending[0][0]:
            sw = pending.pop(0)
            _hand_over(ctl, gaits[sw[2]].tracker)
            loop.ctl = gaits[sw[2]].tracker
            done.append(sw)
        stop = pending[0][0] if pending else strides
        if pending_ramps:
            stop = min(stop, pending_ramps[0][0])
        if ramp is not None:
            stop = min(stop, ctl.stride + 1)
        n = int(loop.vi[L.N_STEPS])
        if n + CHUNK_STEPS > len(log.t):
            log = L.grow_log(log, min(2 * len(log.t), n_max))
        loop.advance(log, min(n + CHUNK_STEPS, n_max), stop)
        if progress:
            print(f"\rrobot {robot}: stride {loop.ctl.stride}/{strides}", end="", flush=True)
    if progress:
        print()
    wall = time.perf_counter() - wall0
    n = int(loop.vi[L.N_STEPS])
    arrays = {k: a[:n] for k, a in log._asdict().items()}
    measured = np.full(strides, np.nan)
    bounds = stride_bounds(arrays["stride"])
    for (s0, _), sp in zip(bounds, stride_speeds(arrays), strict=True):
        k = int(arrays["stride"][s0])
        if k < strides:
            measured[k] = sp
    summary: dict[str, Any] = {
        "robot": robot,
        "gait": family_name(v0),
        "speed_profile": ":".join(f"{x:g}" for x in prof),
        "speed_profile_mps": list(prof),
        "strides_requested": strides,
        "seed": seed,
        "push": None,
        "timestep_s": float(m.opt.timestep),
        "compiled_loop": loop.compiled,
        "settle_fraction": SETTLE_FRACTION,
        "gaits": {family_name(x): {"settle_strides": gr.settle, "slowest_eig_abs": gr.rho,
                                   "gait_sha256": gait_sha256(gr.traj.spec)}
                  for x, gr in sorted(gaits.items())},
        "switches": [{"stride": s, "from_mps": a, "to_mps": b} for s, a, b in done],
        "commanded_speed_mps": commanded.tolist(),
        "gait_speed_mps": held.tolist(),
        "target_speed_mps": target_speed.tolist(),
        "measured_speed_mps": measured.tolist(),
        "strides_completed": int(loop.ctl.stride),
        "fell": loop.fell,
        "fall_reason": loop.reason,
        "sim_steps": n,
        "sim_wall_time_s": wall,
    }
    ro = Rollout(robot, arrays, summary)
    ro.summary.update(rollout_summary(ro))
    return ro
