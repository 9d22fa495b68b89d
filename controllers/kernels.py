"""The running tracker's per-step control law as ``numba`` kernels.

``control_k`` is the whole law, on the constant arrays of ``TrackerConsts`` and the mutable
``TrackerState`` (phase, support, stride, blend, corrections, event log). ``RunningTracker``
(``controllers.tracker``) builds both and wraps the kernel for Python callers;
``biped_mj.sim.loop`` calls it from the compiled stepping loop. What the law does and why:
``controllers.tracker``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from biped_mj.jit import kernel
from controllers.base import FLIGHT, STANCE
from controllers.fastpath import (
    DynamicsData,
    TableData,
    computed_torque_k,
    dpsi_dtau_k,
    hip_angle_k,
    paper_state_k,
    point_rel,
    tau_of_psi_k,
)

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

JOINTS = 2  # output set of relative joints only (a stance toe that carries no load)
HIP_S, HIP_W, KNEE_W, ANKLE_W = 2, 3, 4, 5  # rows of model.JOINT_NAMES
TOUCH_SLACK = 1e-9  # m: a toe centre this close above one radius still touches (round-off)
EVENT_NAMES = ("start", "liftoff", "touchdown")  # TrackerState.ev_kind codes
# TrackerState.si slots
_PHASE, _SUPPORT, _STRIDE, _KEY, _BLEND_PENDING, _BLEND_ON, _N_EVENTS = range(7)
# TrackerState.sf slots
_T_LIFTOFF, _T_BLEND, _TAU, _TAU_RATE, _TOE_H, _TOE_HD, _T_TOUCHDOWN, _BLEND_T = range(8)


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
    touchdown_after: float
    press_window: float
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
def reference_of(st: TrackerState) -> Array:
    """(8,): the last joint reference, MuJoCo joint order."""
    return st.reference_mj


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
    if (c.press and st.si[_KEY] == JOINTS and tau < c.press_window * c.stance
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
        late_enough = t - sf[_T_LIFTOFF] > c.touchdown_after * (c.stride - c.stance)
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
