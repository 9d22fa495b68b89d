"""PD plus computed torque tracking of a running gait, with hybrid-zero-dynamics phasing.

Model: the paper's analytic model (``biped_mj.model``), not MuJoCo's mass matrix. It equals
MuJoCo's rigid-body dynamics to round-off (tests), and in its paper coordinates what no actuator
can do (turn the body about the toe in stance; move the COM or change the angular momentum in
flight) is a row of the equations: ``biped_mj.underactuated.output_computed_torque`` solves for
the joint torques that give the commanded output accelerations while the passive coordinates
follow physics. With MuJoCo's own mass matrix the contact's constraint Jacobian and force would
have to be carried as well.

Method:
- Outputs (8 linear combinations of q1..q9) differ by phase, in the manner of RABBIT and MABEL:
  in stance the relative joints except the stance hip, whose place is taken by the torso's
  absolute angle q7 (so the torso is held upright and the stance leg's rotation about the toe
  is the passive coordinate); in flight the swing hip is replaced by the swing thigh's (Robot
  II: leg's) absolute angle q4, so the landing leg is placed in the world frame whatever the
  body's pitch, and the trailing hip by the torso's absolute angle, so the trailing leg (free
  until the next flight) absorbs an error of the conserved angular momentum.
- Commanded output acceleration: y_dd_ref + Kd (y_d_ref - y_d) + Kp (y_ref - y), a critically
  damped error with natural frequency ``omega``.
- In stance the reference is indexed not by the clock but by the phase variable psi, the angle
  of the toe -> hip line (hybrid zero dynamics: Westervelt, Grizzle and Koditschek, IEEE TAC
  2003; for running Chevallereau, Westervelt and Grizzle, IJRR 2005), so the controller never
  fights the passive rotation about the toe. In flight it runs on the clock from lift-off.
- Events: lift-off when psi reaches the end of stance; touchdown, once a quarter of the flight
  has passed, when the swing toe touches the floor and its contact sensor carries
  ``touchdown_force`` (contact sensing, not the clock). Legs are relabelled at
  each touchdown, and the stance reference is entered through a cubic blend from the measured
  output error (no step in the commanded motion). With ``blend_slope`` the blend lasts longer
  the further into the stance reference the touchdown falls (a foot placed back lands past
  the designed touchdown angle, with the leg less compressed than the reference there):
  Robot II's 60 ms blend then demanded so fast a compression that its ankle saturated at
  400 N m and the leg sank, so it could not step back firmly; with 0.5 s per s it recovers
  from -7 to -9 N s pushes in 20 strides, which it did not.
- Stride-to-stride stabilisation in the spirit of Raibert's foot placement (Raibert, "Legged
  robots that balance", MIT Press 1986): during each flight the swing leg's touchdown angle is
  shifted in proportion to the forward COM velocity error at lift-off, with one gain when too
  fast (``k_speed``) and another when too slow (``k_speed_slow``), joined smoothly across
  +-``speed_band`` (a step at zero error, ``speed_band`` 0, makes the return map kink at the
  operating point: Robot I then cycles through an early landing every 3-4 strides). Robot II
  steps back gently (a big step back skips the start of the next stance and with it part of
  the push-off), with more gain for small errors (``k_speed_near`` within about
  +-``near_band``, a saturating tanh): the tail of its recovery then speeds up (from 1.941 to
  1.974 m/s 20 strides after -10 N s) while a big error steps back no further. Robot I steps
  back firmly: made to land where the design puts the foot (by an earlier landing or a toe
  pinned sooner) it settles at 1.70 m/s, so it runs with the foot about 0.03 rad further
  back, held by a steady speed error of 0.03 rad / k_speed_slow. It steps forward gently: a
  foot far forward lands on a nearly straight knee, where the toe servo's reach direction
  (fixed at the designed landing pose) no longer lowers the toe as it should.
- The designed landing is tangential (toe at rest on arrival), so millimetres of height error
  move touchdown by tens of ms. At lift-off the ballistic prediction of the COM height at the
  nominal touchdown shifts the swing toe's target height; a touchdown later than nominal
  continues at the landing rates while the toe reaches down at ``late_reach_speed``.
- Swing-toe height servo (``toe_servo``): from ``servo_from`` of the flight on, the outputs'
  references are shifted along the reach direction so that the measured toe height, corrected
  for the outputs' own tracking errors, follows the reference toe height (to first order): a
  task-space feedback on the one quantity that times the touchdown (in the manner of
  operational-space control: Khatib, IEEE J. Robotics and Automation 3(1), 1987, here to
  first order through a fixed reach direction). The toe then lands within
  a few ms of the nominal time at about 0.1 m/s instead of 20 ms late at 0.6 m/s (Robot II).
  ``servo_omega`` gives the toe-height error its own, higher bandwidth (an extra PD term along
  the reach direction in the commanded acceleration): at the outputs' 30 rad/s Robot I's toe
  stalls 2.5 mm up for the last 30 ms of the flight (the error dynamics are too slow for the
  reference's deceleration onto the floor); at 120 rad/s it follows to 0.5 mm (Robot I runs
  on its designed cycle for 100-140 rad/s; see the README for the window).
- Press (``press``): early in a stance whose toe touches but carries no load yet (a
  tangential landing is sensed by a 1 ms tap, and the toe can hover a millimetre up for 25 ms
  while the body falls), the support leg's relative joints are shifted so that the toe goes on
  down at ``late_reach_speed`` from the touchdown, with the toe servo's stiffness, until the
  floor takes the load. Robot I's load then arrives within 1-6 ms of the touchdown; a +2 N s
  push fells Robot II on 1 seed of 6 instead of 5 (by a tap, a hover and a toe that slid
  forward as the load arrived).
- Past the nominal touchdown any force on the swing toe's sensor is a touchdown
  (``tap_touchdown``), even if the toe has bounced off since: a toe that arrives tangentially
  can skim the floor in 1 ms taps below the 30 N threshold while the body falls onto a leg
  that the flight model does not load.

Contact sensing is the sensors' normal force one physics step old (what ``biped_mj.rollout``
hands over) and the toe's contact with the floor as the state puts it (the sphere on the plane,
MuJoCo's own test). The toe counts as pinned only in stance and while it touches the floor with
its sensor carrying ``pinned_force``; otherwise the computed torque uses the flight model (no
ground force). Torques are clipped to the actuator limits (the MJCF's ctrlrange, from
``biped_mj.params.Actuation``).

Implementation: the whole per-step law is one ``numba`` kernel, ``control_k``, on the constant
arrays of ``TrackerConsts`` and the mutable ``TrackerState`` (phase, support, stride, blend,
corrections, event log); ``RunningTracker`` builds both and wraps the kernel for Python callers,
and ``biped_mj.rollout`` calls the kernel from its compiled stepping loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from biped_mj.fastpath import (
    DynamicsData,
    FastPath,
    FastTable,
    TableData,
    computed_torque_k,
    dpsi_dtau_k,
    hip_angle_k,
    paper_state_k,
    point_rel,
    tau_of_psi_k,
)
from biped_mj.jit import kernel
from biped_mj.model import Biped
from biped_mj.params import PARAMS
from biped_mj.reference import StrideTable

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

STANCE, FLIGHT = 0, 1
JOINTS = 2  # output set of relative joints only (a stance toe that carries no load)
HIP_S, HIP_W, KNEE_W, ANKLE_W = 2, 3, 4, 5  # rows of model.JOINT_NAMES
TOUCH_SLACK = 1e-9  # m: a toe centre this close above one radius still touches (round-off)
EVENT_NAMES = ("start", "liftoff", "touchdown")  # TrackerState.ev_kind codes
# TrackerState.si slots
_PHASE, _SUPPORT, _STRIDE, _KEY, _BLEND_PENDING, _BLEND_ON, _N_EVENTS = range(7)
# TrackerState.sf slots
_T_LIFTOFF, _T_BLEND, _TAU, _TAU_RATE, _TOE_H, _TOE_HD, _T_TOUCHDOWN, _BLEND_T = range(8)


@dataclass(frozen=True)
class TrackerGains:
    """Gains of the tracker."""

    omega: float = 30.0  # rad/s, natural frequency of the output error dynamics
    zeta: float = 1.0  # damping ratio
    k_speed: float = 0.4  # rad of swing-leg touchdown angle per m/s of forward speed error
    k_speed_slow: float | None = None  # k_speed for a negative error (too slow); None: k_speed
    speed_band: float = 0.0  # m/s, k_speed_slow to k_speed smoothly across +-speed_band (0: a step)
    k_speed_near: float = 0.0  # rad per m/s, more gain for errors within about +-near_band
    near_band: float = 0.0  # m/s (0: none)
    k_flight_height: float = 1.0  # swing toe lowered per m of predicted COM height excess
    blend_time: float = 0.06  # s, touchdown blend from the measured output error to zero
    blend_slope: float = 0.0  # s of blend per s of stance reference skipped at touchdown
    late_reach_speed: float = 0.6  # m/s, the swing toe's descent after the nominal touchdown
    reach_leg: bool = False  # reach with the whole swing leg (toe straight down), not the knee
    early_extrapolate: bool = False  # stance time below 0 for an early touchdown
    late_fade: float = 0.0  # s, fade of the landing accelerations after a late touchdown (0: step)
    touchdown_force: float = 30.0  # N, normal force on the swing toe that marks touchdown
    pinned_force: float = 5.0  # N, normal force below which the support toe counts as free
    tap_touchdown: bool = False  # past the nominal touchdown, any swing-toe force is touchdown
    toe_servo: bool = False  # in flight, servo the swing toe's height to the reference's
    servo_from: float = 0.3  # fraction of the flight where the servo starts to fade in
    servo_to: float = 0.6  # fraction of the flight where it is fully in
    press: bool = False  # early in stance, press an unloaded support toe onto the floor
    servo_omega: float | None = None  # rad/s, the toe height's error bandwidth; None: omega

    def __post_init__(self) -> None:
        if not 0.0 <= self.servo_from < self.servo_to <= 1.0:
            raise ValueError(
                f"servo_from, servo_to = {self.servo_from}, {self.servo_to}: need "
                "0 <= servo_from < servo_to <= 1 (fractions of the flight)"
            )
        for name in ("speed_band", "near_band", "k_speed_near"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} = {getattr(self, name)}: need {name} >= 0")
        if self.servo_omega is not None and self.servo_omega < self.omega:
            raise ValueError(
                f"servo_omega = {self.servo_omega}: need None or >= omega = {self.omega}"
            )
        if self.omega <= 0.0 or self.blend_time <= 0.0 or self.late_fade < 0.0:
            raise ValueError(
                f"omega = {self.omega}, blend_time = {self.blend_time}, late_fade = "
                f"{self.late_fade}: need omega > 0, blend_time > 0, late_fade >= 0"
            )


# Per-robot defaults. Both servo the landing toe's height in flight, count any contact past
# the nominal touchdown as touchdown and press an unloaded landing toe onto the floor. Robot II
# steps back less when too slow than it steps forward when too fast, and blends into the
# stance reference for longer after a touchdown past the designed angle (blend_slope 0.5: at
# 0.25 and 0.4, 3 and 1 failed pushes in 120; at 0.75 and 1.0 a steady run in 12 falls; it
# does not help Robot I, which then fails 10 pushes in 120) and has a little more gain near
# zero error (0.03-0.06 work; at 0.08, -10 N s pushes fall). Robot I's landing leg
# moves fast at touchdown and its knee barely moves the toe vertically there, so it reaches
# with the whole leg, servoes the toe height at 120 rad/s, fades the landing accelerations
# after a late touchdown and extrapolates the reference before an early one; it steps back
# firmly when too slow and forward gently when too fast (from a grid over k_speed 0.2-0.3,
# k_speed_slow 0.6-0.8 and speed_band 0.02-0.05 m/s: the chosen point has the cleanest steady
# cycle with a speed margin, and one failed push in 120).
ROBOT_GAINS = {
    "I": TrackerGains(reach_leg=True, late_fade=0.02, early_extrapolate=True, toe_servo=True,
                      late_reach_speed=0.3, tap_touchdown=True, servo_omega=120.0, press=True,
                      k_speed=0.2, k_speed_slow=0.7, speed_band=0.03),
    "II": TrackerGains(toe_servo=True, servo_from=0.2, late_reach_speed=0.3, tap_touchdown=True,
                       k_speed_slow=0.25, k_speed_near=0.05, near_band=0.05, press=True,
                       blend_slope=0.5),
}


class TrackerConsts(NamedTuple):
    """Everything constant the kernel reads: model and table arrays, references, gains."""

    dyn: DynamicsData
    tab: TableData
    outputs: Array  # (3, 8, 9): output matrices H of STANCE, FLIGHT, JOINTS (y = H q[2:])
    basis_p: Array  # (3, 9, 8): right inverse of each H (``FastPath.output_basis``)
    basis_n: Array  # (3, 9): null vector of each H
    out_joint: Array  # (3, 8, 8): output change -> joint change (``output_to_joint_matrix``)
    y_ref: Array  # (3, 3, n, 8): per output set, the reference and its two tau-derivatives
    reach_dir: Array  # (8,): output change lowering the swing toe by 1 m at the landing pose
    limits: Array  # (8,): N m or N, MuJoCo actuator order
    v_ref_liftoff: Array  # (2,): reference COM velocity at lift-off, m/s
    h_ref_liftoff: float  # m, reference COM height above the toe at lift-off
    stance: float  # s
    stride: float  # s
    psi0: float  # rad, reference psi at touchdown
    kp: float  # 1/s^2
    kd: float  # 1/s
    k_speed: float
    k_speed_slow: float
    speed_band: float
    k_speed_near: float
    near_band: float
    k_flight_height: float
    blend_time: float
    blend_slope: float
    late_reach_speed: float
    late_fade: float
    touchdown_force: float
    pinned_force: float
    early_extrapolate: bool
    h_ref: Array  # (n,): reference swing-toe (sphere centre) height above the floor, m
    hd_ref: Array  # (n,): its rate, m/s
    toe_jac: Array  # (8,): swing-toe height per unit output change (swing-leg outputs), m
    press_dir: Array  # (8,): relative-joint change lowering the support toe by 1 m (landing)
    press_jac: Array  # (8,): support-toe height per unit relative-joint change, m
    press: bool
    toe_servo: bool
    tap_touchdown: bool
    toe_radius: float  # m
    servo_from: float
    servo_to: float
    kp_toe: float  # 1/s^2, toe-height gains on top of kp, kd (servo_omega over omega)
    kd_toe: float  # 1/s


class TrackerState(NamedTuple):
    """The tracker's mutable state (``_PHASE``.. and ``_T_LIFTOFF``.. name the slots)."""

    si: IntArray  # (7,): phase, support, stride, output set, blend pending, blend on, events
    sf: Array  # (8,): t lift-off, t the blend started (s), tau (s), tau rate, swing toe
    #              height (m) and its rate (m/s), t touchdown (s), blend duration (s)
    correction: Array  # (8,): flight correction of the outputs
    blend_e0: Array  # (8,): output error at the blend start
    blend_e1: Array  # (8,): output rate error at the blend start
    reference_mj: Array  # (8,): last joint reference, MuJoCo joint order
    ev_kind: IntArray  # (capacity,): event codes (``EVENT_NAMES``)
    ev_t: Array  # (capacity,): event times, s
    q: Array  # scratch (11,)
    qd_free: Array  # scratch (11,)
    qd_pinned: Array  # scratch (11,)
    work: Array  # scratch (8, 11): y, y_d, ref, ref_d, ref_dd, cmd, joint reference, forces


def new_state(support: int, t: float, capacity: int = 256) -> TrackerState:
    """A tracker state in stance on leg ``support`` at time ``t`` with a 'start' event."""
    st = TrackerState(
        si=np.zeros(7, dtype=np.int64), sf=np.zeros(8), correction=np.zeros(8),
        blend_e0=np.zeros(8), blend_e1=np.zeros(8),
        reference_mj=np.zeros(8), ev_kind=np.zeros(capacity, dtype=np.int64),
        ev_t=np.zeros(capacity), q=np.zeros(11), qd_free=np.zeros(11), qd_pinned=np.zeros(11),
        work=np.zeros((8, 11)),
    )
    st.si[_SUPPORT] = support
    st.si[_KEY] = STANCE
    st.sf[_T_LIFTOFF] = st.sf[_T_BLEND] = st.sf[_T_TOUCHDOWN] = t
    st.sf[_TAU_RATE] = 1.0
    st.si[_N_EVENTS] = 1
    st.ev_t[0] = t
    return st


# --------------------------------------------------------------------------- kernels
@kernel(inline="always")
def stride_phase_support(st: TrackerState) -> tuple[int, int, int]:
    """Stride counter, phase (STANCE, FLIGHT) and support leg (0 left, 1 right)."""
    return st.si[_STRIDE], st.si[_PHASE], st.si[_SUPPORT]


@kernel(inline="always")
def event_room(st: TrackerState) -> int:
    """Free slots in the event log."""
    return st.ev_kind.size - st.si[_N_EVENTS]


@kernel(inline="always")
def _event(st: TrackerState, kind: int, t: float) -> None:
    n = st.si[_N_EVENTS]
    if n < st.ev_kind.size:  # callers keep room (RunningTracker.ensure_event_room)
        st.ev_kind[n] = kind
        st.ev_t[n] = t
        st.si[_N_EVENTS] = n + 1


@kernel(inline="always")
def _smooth(x: float) -> tuple[float, float, float]:
    """Smoothstep 3x^2 - 2x^3 on [0, 1] (clamped) and its first two derivatives."""
    if x <= 0.0:
        return 0.0, 0.0, 0.0
    if x >= 1.0:
        return 1.0, 0.0, 0.0
    return 3 * x**2 - 2 * x**3, 6 * x - 6 * x**2, 6 - 12 * x


@kernel(inline="always")
def placement_shift(
    k_fast: float, k_slow: float, band: float, k_near: float, near_band: float, dv: float
) -> float:
    """Foot-placement shift (rad) for a forward velocity error ``dv`` (m/s): slope ``k_slow``
    well below zero error and ``k_fast`` well above, joined smoothly across +-``band`` (a
    hyperbola; ``band`` 0: the two lines meeting at zero), plus ``k_near`` more slope near zero
    error that saturates beyond +-``near_band`` (a tanh of height ``k_near * near_band``)."""
    if band > 0.0:
        k_mid, k_half = 0.5 * (k_fast + k_slow), 0.5 * (k_fast - k_slow)
        shift = k_mid * dv + k_half * (math.sqrt(dv**2 + band**2) - band)
    else:
        shift = (k_fast if dv >= 0.0 else k_slow) * dv
    if near_band > 0.0:
        shift += k_near * near_band * math.tanh(dv / near_band)
    return shift


@kernel(inline="always")
def _stance_tau(c: TrackerConsts, q: Array, qd: Array) -> tuple[float, float]:
    """Stance time tau (s) of the measured hip angle and its rate."""
    psi, psid = hip_angle_k(c.dyn, q, qd)
    tau = tau_of_psi_k(c.tab, psi)
    slope = dpsi_dtau_k(c.tab, tau)
    if c.early_extrapolate and tau <= 0.0:
        # before the designed touchdown angle (an early touchdown): negative stance time
        # along the touchdown slope, so the landing motion goes on instead of freezing
        tau = (psi - c.psi0) / slope
    return tau, psid / slope


@kernel(inline="always")
def _liftoff(c: TrackerConsts, st: TrackerState, t: float, q: Array, qd: Array) -> None:
    """Enter flight and set the touchdown corrections from the state at lift-off. The flight
    is ballistic: the COM's height at the nominal touchdown exceeds the design by dy, so the
    swing toe reaches dy further down; a forward velocity error shifts the swing leg's
    touchdown angle (foot placement)."""
    st.si[_PHASE] = FLIGHT
    st.sf[_T_LIFTOFF] = t
    _, dy_com, dvx, dvy = point_rel(c.dyn.com_terms, q, qd, True)
    dv0 = qd[0] + dvx - c.v_ref_liftoff[0]
    dv1 = qd[1] + dvy - c.v_ref_liftoff[1]
    dy = dy_com - c.h_ref_liftoff + dv1 * (c.stride - c.stance)
    for i in range(8):
        st.correction[i] = c.k_flight_height * dy * c.reach_dir[i]
    # -q4: too fast, foot further forward
    st.correction[HIP_W] -= placement_shift(c.k_speed, c.k_speed_slow, c.speed_band,
                                            c.k_speed_near, c.near_band, dv0)
    _event(st, 1, t)


@kernel(inline="always")
def _touchdown(st: TrackerState, t: float) -> None:
    st.si[_PHASE] = STANCE
    st.si[_SUPPORT] = 1 - st.si[_SUPPORT]
    st.si[_STRIDE] += 1
    st.correction[:] = 0.0
    st.sf[_T_BLEND] = st.sf[_T_TOUCHDOWN] = t
    st.si[_BLEND_PENDING] = 1
    _event(st, 2, t)


@kernel(inline="always")
def _height_servo(
    c: TrackerConsts, st: TrackerState, ref: Array, ref_d: Array, ref_dd: Array, dh: float,
    dhd: float, jac: Array, direction: Array, weight: float,
) -> None:
    """Shift the output reference (8,) and its rates along ``direction`` (output change that
    lowers a toe by 1 m) so that the toe's height follows its target: ``dh``, ``dhd`` the
    measured height and rate above the target's (m, m/s), ``jac`` (8,) the toe's height per
    unit output change, which accounts for the outputs' own tracking errors (first order);
    ``weight`` in [0, 1] fades the servo in. The toe-height error gets its own, stiffer PD
    (``kp_toe``, ``kd_toe``) on top of the outputs'. Needs y, y_d in ``st.work[0:2]``."""
    extra = weight * (c.kp_toe * dh + c.kd_toe * dhd)
    w = st.work
    for j in range(8):
        dh += jac[j] * (ref[j] - w[0, j])
        dhd += jac[j] * (ref_d[j] - w[1, j])
    for j in range(8):
        ref[j] += weight * dh * direction[j]
        ref_d[j] += weight * dhd * direction[j]
        ref_dd[j] += extra * direction[j]


@kernel(inline="always")
def _reference(
    c: TrackerConsts, st: TrackerState, t: float, ref: Array, ref_d: Array, ref_dd: Array
) -> None:
    """Output reference of the current phase and its first two time derivatives (8,) each.

    Needs the measured outputs y, y_d in ``st.work[0:2]`` and the swing toe's height and rate
    in ``st.sf`` (``control_k`` puts them there)."""
    y_all = c.y_ref[st.si[_KEY]]
    y, y1, y2 = y_all[0], y_all[1], y_all[2]
    tau, rate = st.sf[_TAU], st.sf[_TAU_RATE]
    dtau = c.tab.dtau
    x = min(max(tau, 0.0), c.stride) / dtau
    i = min(int(x), y.shape[0] - 2)
    f = x - i
    late = tau - c.stride
    flight = st.si[_PHASE] == FLIGHT
    tf_flight = c.stride - c.stance
    s0, s1, s2 = _smooth((tau - c.stance) / tf_flight)
    for j in range(8):
        r = y[i, j] + f * (y[i + 1, j] - y[i, j])
        r1 = (y1[i, j] + f * (y1[i + 1, j] - y1[i, j])) * rate
        r2 = (y2[i, j] + f * (y2[i + 1, j] - y2[i, j])) * rate**2
        if tau < 0.0:  # early touchdown (early_extrapolate): second-order extrapolation
            e = tau
            r = y[0, j] + y1[0, j] * e + 0.5 * y2[0, j] * e**2
            r1 = (y1[0, j] + y2[0, j] * e) * rate
        if late > 0.0 and c.late_fade > 0.0:
            # touchdown is late: carry on from the landing rates, the landing accelerations
            # fading out over ``late_fade`` (no step in the commanded acceleration) while the
            # toe's reach-down speed fades in over the same time
            tf = c.late_fade
            e = math.exp(-late / tf)
            reach = c.late_reach_speed * c.reach_dir[j]
            r = r + r1 * late + r2 * tf * (late - tf * (1 - e)) + reach * (late - tf * (1 - e))
            r1 = r1 + r2 * tf * (1 - e) + reach * (1 - e)
            r2 = r2 * e + reach * e / tf
        elif late > 0.0:  # touchdown is late: carry on at the landing rates, reaching down
            r = r + r1 * late + c.late_reach_speed * late * c.reach_dir[j]
            r1 = r1 + c.late_reach_speed * c.reach_dir[j]
            r2 = 0.0
        if flight:
            cj = st.correction[j]
            r = r + cj * s0
            r1 = r1 + cj * s1 / tf_flight
            r2 = r2 + cj * s2 / tf_flight**2
        ref[j], ref_d[j], ref_dd[j] = r, r1, r2
    if flight and c.toe_servo:
        servo = _smooth(((tau - c.stance) / tf_flight - c.servo_from)
                        / (c.servo_to - c.servo_from))[0]
        if servo > 0.0:
            # the swing toe's height if the outputs were at their references, against the
            # reference height; the reach direction closes the difference (first order)
            if late > 0.0:  # past the nominal touchdown: on down at the reach speed
                h_r, hd_r = c.h_ref[-1] - c.late_reach_speed * late, -c.late_reach_speed
            else:
                h_r = c.h_ref[i] + f * (c.h_ref[i + 1] - c.h_ref[i])
                hd_r = (c.hd_ref[i] + f * (c.hd_ref[i + 1] - c.hd_ref[i])) * rate
            _height_servo(c, st, ref, ref_d, ref_dd, st.sf[_TOE_H] - h_r,
                          st.sf[_TOE_HD] - hd_r, c.toe_jac, c.reach_dir, servo)
    if (c.press and st.si[_KEY] == JOINTS and tau < 0.5 * c.stance
            and st.si[_STRIDE] > 0):
        # a landing toe that carries no load yet: on down at the reach speed from the
        # touchdown on, with the toe servo's stiffness, until the floor takes the load
        v = c.late_reach_speed
        h_r = c.toe_radius - v * (t - st.sf[_T_TOUCHDOWN])
        _height_servo(c, st, ref, ref_d, ref_dd, st.q[1] - h_r, st.qd_free[1] + v,
                      c.press_jac, c.press_dir, 1.0)
    if st.si[_BLEND_ON] == 1:
        tb = st.sf[_BLEND_T]
        xb = (t - st.sf[_T_BLEND]) / tb
        if xb >= 1.0:
            st.si[_BLEND_ON] = 0
        else:
            # cubic Hermite from the measured output error at touchdown to zero
            for j in range(8):
                e0, e1 = st.blend_e0[j], st.blend_e1[j]
                ref[j] += e0 * (1 - 3 * xb**2 + 2 * xb**3) + e1 * tb * (xb - 2 * xb**2 + xb**3)
                ref_d[j] += (e0 * (-6 * xb + 6 * xb**2) + e1 * tb * (1 - 4 * xb + 3 * xb**2)) / tb
                ref_dd[j] += (e0 * (-6 + 12 * xb) + e1 * tb * (-4 + 6 * xb)) / tb**2


@kernel(inline="always")
def _sync_state(c: TrackerConsts, st: TrackerState, qpos: Array, qvel: Array) -> None:
    """Paper state of the current labelling into the scratch q, qd_free, qd_pinned."""
    paper_state_k(c.dyn, qpos, qvel, st.si[_SUPPORT], False, st.q, st.qd_free)
    st.qd_pinned[:] = st.qd_free
    st.qd_pinned[0] = st.qd_pinned[1] = 0.0


@kernel
def control_k(
    c: TrackerConsts, st: TrackerState, t: float, qpos: Array, qvel: Array, toe_force: Array,
    ctrl: Array,
) -> None:
    """Actuator commands (8,) into ``ctrl`` (MuJoCo actuator order) for the state at time
    ``t``; ``toe_force`` (2,): normal force of the floor on the left and right toe (N), as the
    contact sensors read it (one physics step old); a toe counts as touching the floor only
    where the state puts it there (the sphere on the floor plane, MuJoCo's own test)."""
    si, sf = st.si, st.sf
    _sync_state(c, st, qpos, qvel)
    q = st.q
    if si[_PHASE] == STANCE:
        sf[_TAU], sf[_TAU_RATE] = _stance_tau(c, q, st.qd_pinned)
        if sf[_TAU] >= c.stance:  # the toe's own rates count for the COM velocity
            _liftoff(c, st, t, q, st.qd_free)
    if si[_PHASE] == FLIGHT:
        sf[_TAU], sf[_TAU_RATE] = max(c.stance + (t - sf[_T_LIFTOFF]), c.stance), 1.0
        late_enough = t - sf[_T_LIFTOFF] > 0.25 * (c.stride - c.stance)
        # the swing toe's (sphere centre's) height above the floor and its rate: the touch
        # test here, the toe-height servo in the reference
        _, dy, _, dvy = point_rel(c.dyn.toe_w_terms, q, st.qd_free, True)
        sf[_TOE_H], sf[_TOE_HD] = q[1] + dy, st.qd_free[1] + dvy
        f_w = toe_force[1 - si[_SUPPORT]]
        landed = f_w > c.touchdown_force and sf[_TOE_H] <= c.toe_radius + TOUCH_SLACK
        if c.tap_touchdown and sf[_TAU] > c.stride:
            landed = landed or f_w > 0.0  # past the nominal touchdown any sensed force lands
        if late_enough and landed:
            _touchdown(st, t)  # the legs are relabelled: the state anew
            _sync_state(c, st, qpos, qvel)
            sf[_TAU], sf[_TAU_RATE] = _stance_tau(c, q, st.qd_pinned)
    # the support toe is pinned while it touches the floor and its sensor carries the load
    pinned = (si[_PHASE] == STANCE and toe_force[si[_SUPPORT]] > c.pinned_force
              and q[1] <= c.toe_radius + TOUCH_SLACK)
    qd = st.qd_pinned if pinned else st.qd_free
    # an unloaded stance toe: no ground to turn the torso against, so relative joints only
    key = si[_PHASE] if pinned or si[_PHASE] == FLIGHT else JOINTS
    if key != si[_KEY]:  # entering another output set: blend from where it is
        si[_KEY] = key
        si[_BLEND_PENDING] = 1
    h = c.outputs[key]
    w = st.work
    y, y_d, ref, ref_d, ref_dd, cmd = w[0, :8], w[1, :8], w[2, :8], w[3, :8], w[4, :8], w[5, :8]
    joints_ref, gf = w[6, :8], w[7]
    for i in range(8):
        a = b = 0.0
        for j in range(9):
            a += h[i, j] * q[2 + j]
            b += h[i, j] * qd[2 + j]
        y[i], y_d[i] = a, b
    if si[_BLEND_PENDING] == 1:
        si[_BLEND_PENDING] = 0
        si[_BLEND_ON] = 0
        _reference(c, st, t, ref, ref_d, ref_dd)
        for i in range(8):
            st.blend_e0[i] = y[i] - ref[i]
            st.blend_e1[i] = y_d[i] - ref_d[i]
        si[_BLEND_ON] = 1
        sf[_T_BLEND] = t
        sf[_BLEND_T] = c.blend_time
        if si[_PHASE] == STANCE:  # a touchdown further into the stance reference: longer
            sf[_BLEND_T] += c.blend_slope * max(sf[_TAU], 0.0)
    _reference(c, st, t, ref, ref_d, ref_dd)
    for i in range(8):
        cmd[i] = ref_dd[i] + c.kd * (ref_d[i] - y_d[i]) + c.kp * (ref[i] - y[i])
    computed_torque_k(c.dyn, q, qd, c.basis_p[key], c.basis_n[key], cmd, not pinned, gf)
    # the joint reference for logging: the output error mapped back to joints
    aj, kj = c.dyn.a_joint, c.out_joint[key]
    for i in range(8):
        a = 0.0
        for j in range(9):
            a += aj[i, j] * q[2 + j]
        for j in range(8):
            a += kj[i, j] * (ref[j] - y[j])
        joints_ref[i] = a
    perm = c.dyn.perm[si[_SUPPORT]]
    for i in range(8):
        lim = c.limits[i]
        ctrl[i] = min(max(gf[3 + perm[i]], -lim), lim)
        st.reference_mj[i] = joints_ref[perm[i]]


@kernel
def control_sequence_k(
    c: TrackerConsts, st: TrackerState, t: Array, qpos: Array, qvel: Array, toe_force: Array,
    ctrl: Array,
) -> None:
    """``control_k`` along a logged sequence (n,) of times, states and toe forces, commands
    into ``ctrl`` (n, 8): the controller's own cost, without physics (``biped-mj bench``)."""
    for i in range(t.size):
        if event_room(st) < 4:
            break
        control_k(c, st, t[i], qpos[i], qvel[i], toe_force[i], ctrl[i])


# ----------------------------------------------------------------------------- wrapper
class RunningTracker:
    """Tracks ``table`` on the MuJoCo robot; call ``control`` once per physics step."""

    def __init__(
        self, model: Biped, table: StrideTable, limits: Array, gains: TrackerGains | None = None
    ) -> None:
        self.model = model
        self.table = table
        self.fast = FastPath(model)
        self.gains = gains or ROBOT_GAINS[model.robot]
        g = self.gains
        w_toe = g.omega if g.servo_omega is None else g.servo_omega
        a = model.joint_matrix[1:]  # (8, 9) joint angles from q1..q9
        self.outputs = {STANCE: a.copy(), FLIGHT: a.copy()}
        swaps = [(STANCE, HIP_S, 6), (FLIGHT, HIP_W, 3), (FLIGHT, HIP_S, 6)]
        for phase, row, col_q in swaps:
            # an absolute angle in place of a hip joint: -q7 (torso) or -q4 (swing leg), in
            # MuJoCo's pitch sign; in flight the trailing hip absorbs the angular momentum
            self.outputs[phase][row] = 0.0
            self.outputs[phase][row, col_q] = -1.0
        self.outputs[JOINTS] = a
        keys = (STANCE, FLIGHT, JOINTS)
        hs = [self.outputs[k] for k in keys]
        bases = [self.fast.output_basis(h) for h in hs]
        k_lo = int(round(table.stance / table.dtau))
        c, cv, _ = model.whole_body(table.q[k_lo], table.qd[k_lo])
        reach_dir, toe_jac = self._reach_direction()
        press_dir, press_jac = self._press_direction()
        h_ref, hd_ref = np.zeros(len(table.q)), np.zeros(len(table.q))
        r_toe = PARAMS.contact.toe_radius  # the paper's toe point is the sphere's centre
        for i in range(len(table.q)):  # swing toe above the floor (the support toe's level)
            _, dy, _, dvy = point_rel(self.fast.data.toe_w_terms, table.q[i], table.qd[i], True)
            h_ref[i], hd_ref[i] = r_toe + table.q[i, 1] + dy, table.qd[i, 1] + dvy
        self.consts = TrackerConsts(
            dyn=self.fast.data,
            tab=FastTable(table).data,
            outputs=np.ascontiguousarray(np.stack(hs)),
            basis_p=np.ascontiguousarray(np.stack([b[0] for b in bases])),
            basis_n=np.ascontiguousarray(np.stack([b[1] for b in bases])),
            out_joint=np.ascontiguousarray(
                np.stack([self.fast.output_to_joint_matrix(h) for h in hs])
            ),
            y_ref=np.ascontiguousarray(np.stack([
                np.stack([x[:, 2:] @ h.T for x in (table.q, table.qd, table.qdd)]) for h in hs
            ])),
            reach_dir=reach_dir,
            press_dir=press_dir, press_jac=press_jac, press=g.press,
            limits=np.asarray(limits, dtype=float).copy(),
            v_ref_liftoff=np.ascontiguousarray(cv[0]),
            h_ref_liftoff=float(c[0, 1] - table.q[k_lo, 1]),
            stance=float(table.stance), stride=float(table.stride), psi0=float(table.psi[0]),
            kp=g.omega**2, kd=2.0 * g.zeta * g.omega,
            k_speed=g.k_speed,
            k_speed_slow=g.k_speed if g.k_speed_slow is None else g.k_speed_slow,
            speed_band=g.speed_band, k_speed_near=g.k_speed_near, near_band=g.near_band,
            k_flight_height=g.k_flight_height, blend_time=g.blend_time,
            blend_slope=g.blend_slope,
            late_reach_speed=g.late_reach_speed, late_fade=g.late_fade,
            touchdown_force=g.touchdown_force, pinned_force=g.pinned_force,
            early_extrapolate=g.early_extrapolate,
            h_ref=h_ref, hd_ref=hd_ref, toe_jac=toe_jac,
            toe_servo=g.toe_servo, tap_touchdown=g.tap_touchdown, toe_radius=r_toe,
            servo_from=g.servo_from, servo_to=g.servo_to,
            kp_toe=w_toe**2 - g.omega**2, kd_toe=2.0 * g.zeta * (w_toe - g.omega),
        )
        self.reset()

    def _reach_direction(self) -> tuple[Array, Array]:
        """Output change (8,) that lowers the swing toe by 1 m at the landing pose (first
        order), and the swing toe's height per unit change of each output (8,).

        The reach is through the swing knee alone (Robot I knee angle, Robot II slide), or with
        ``reach_leg`` the least-norm change of the swing leg's flight outputs (absolute leg
        angle, knee, ankle) that keeps the toe where it is horizontally."""
        q = self.table.q[-1:]
        m9 = np.vstack([self.model.joint_matrix[:1], self.outputs[FLIGHT]])  # q[2:] -> [toe, y]
        jac = self.model.point_jacobian("toe_w", q)[0, :, 2:] @ np.linalg.inv(m9)[:, 1:]
        return self._lowering(jac, [HIP_W, KNEE_W, ANKLE_W], KNEE_W)

    def _lowering(self, jac: Array, cols: list[int], knee: int) -> tuple[Array, Array]:
        """From a toe's (x, y) Jacobian (2, 8) in some output set: the output change (8,)
        that lowers the toe by 1 m through the knee row ``knee`` alone, or with ``reach_leg``
        the least-norm change of the rows ``cols`` that keeps the toe where it is
        horizontally; and the toe's height per unit change of the rows ``cols`` (8,)."""
        height = np.zeros(8)
        height[cols] = jac[1, cols]
        out = np.zeros(8)
        if not self.gains.reach_leg:
            out[knee] = -1.0 / height[knee]
        else:
            out[cols] = np.linalg.pinv(jac[:, cols]) @ np.array([0.0, -1.0])
        return out, height

    def _press_direction(self) -> tuple[Array, Array]:
        """Relative-joint change (8,) that lowers the support toe by 1 m below the hip at the
        touchdown pose (first order, torso angle held), and the toe's height per unit change of
        each relative joint (8,). The change is the support knee's alone (Robot II's slide) or,
        with ``reach_leg``, the least-norm change of ankle, knee and hip that keeps the toe
        where it is horizontally, as for the swing leg's reach."""
        q = self.table.q[:1]
        m9 = np.vstack([self.outputs[STANCE][HIP_S], self.outputs[JOINTS]])  # torso, joints
        jac = -self.model.point_jacobian("hip", q)[0, :, 2:] @ np.linalg.inv(m9)[:, 1:]
        return self._lowering(jac, [0, 1, HIP_S], 1)  # ankle_s, knee_s, hip_s

    def reset(self, support: int = 0, t: float = 0.0) -> None:
        """Start in stance on leg ``support`` (0 left, 1 right) at time ``t``."""
        self.state = new_state(support, t)

    def ensure_event_room(self, room: int = 16) -> None:
        """Grow the event log so that ``room`` more events fit."""
        st = self.state
        n = int(st.si[_N_EVENTS])
        if n + room > st.ev_kind.size:
            cap = 2 * (n + room)
            kind, ev_t = np.zeros(cap, dtype=np.int64), np.zeros(cap)
            kind[:n], ev_t[:n] = st.ev_kind[:n], st.ev_t[:n]
            self.state = st._replace(ev_kind=kind, ev_t=ev_t)

    # ------------------------------------------------------------------ state queries
    @property
    def phase(self) -> int:
        """STANCE (0) or FLIGHT (1)."""
        return int(self.state.si[_PHASE])

    @property
    def support(self) -> int:
        """Support leg: 0 left, 1 right."""
        return int(self.state.si[_SUPPORT])

    @property
    def stride(self) -> int:
        """Touchdowns since the start."""
        return int(self.state.si[_STRIDE])

    @stride.setter
    def stride(self, value: int) -> None:
        self.state.si[_STRIDE] = value

    @property
    def tau(self) -> float:
        """s, reference time within the stride."""
        return float(self.state.sf[_TAU])

    @property
    def correction(self) -> Array:
        """(8,) the current flight correction of the outputs."""
        return self.state.correction.copy()

    @property
    def reference_mj(self) -> Array:
        """(8,) rad or m, last joint reference in MuJoCo joint order."""
        return self.state.reference_mj.copy()

    @property
    def events(self) -> list[tuple[str, float]]:
        """[(name, t)]: start, lift-offs and touchdowns in order."""
        st = self.state
        n = int(st.si[_N_EVENTS])
        return [(EVENT_NAMES[int(k)], float(t)) for k, t in zip(st.ev_kind[:n], st.ev_t[:n],
                                                                 strict=True)]

    # -------------------------------------------------------------------- control
    def control(self, t: float, qpos: Array, qvel: Array, toe_force: Array) -> Array:
        """Actuator commands (8,) in MuJoCo actuator order for the state at time ``t``.

        ``toe_force`` (2,): normal force of the floor on the left and right toe (N), from the
        contact sensors.
        """
        self.ensure_event_room()
        ctrl = np.empty(8)
        control_k(self.consts, self.state, float(t), np.asarray(qpos, dtype=float),
                  np.asarray(qvel, dtype=float), np.asarray(toe_force, dtype=float), ctrl)
        return ctrl
