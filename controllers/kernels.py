"""The running tracker's per-step control law as ``numba`` kernels.

``control_k`` is the whole law, on the constant arrays of ``TrackerConsts`` and the mutable
``TrackerState`` (phase, support, stride, contact, blend, event inputs, event log).
``RunningTracker`` (``controllers.tracker``) builds both and wraps the kernel for Python
callers; ``biped_mj.sim.loop`` calls it from the compiled stepping loop. What the law does and
why: ``controllers.tracker``.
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
    solve_torque_k,
    tau_of_psi_k,
)

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

KNEE_S, HIP_S, HIP_W, KNEE_W, ANKLE_W = 1, 2, 3, 4, 5  # rows of model.JOINT_NAMES
N_X = 2  # event state at the apex: forward COM speed (m/s), COM height above the last toe (m)
N_U = 2  # event inputs: swing-leg touchdown angle (rad), stance-leg push-off extension (m)
U_PLACE, U_PUSH = 0, 1
LATE_SECANT_S = 2e-3  # s, the table's landing rates: secant over its last this long
PUSH_FROM = 0.5  # fraction of the stance where the push-off extension starts (mid-stance)
EVENT_NAMES = ("start", "liftoff", "touchdown")  # TrackerState.ev_kind codes
# the torque-limit projection (``_limit_project``): 8 joints x 2 signs, then the 3 cone rows
N_SAT_CON = 19
# Its stopping test: a sweep that leaves no constraint violated by more than SAT_TOL of its
# bound's scale (the actuator limit; f_min for the cone rows) and moves no constraint value by
# more than that. The actuator clips what is left: 1e-3 of a 400 N m limit is 0.4 N m, below
# the torque a 1 rad/s^2 output error asks of the lightest link (the model's own scale).
SAT_TOL = 1e-3
# Sweeps of the dual coordinate ascent before it gives up (then the torques are clipped as
# without it): a cost bound on the rare saturated step (19 rows x 8 x 3 flops a sweep, about
# 0.2 ms at the cap), about 3x the most one re-solve took in the runs that survive the baseline
# sweep's fore-aft pushes (69, Robot II +20 N s at the apex); the cases that hit it are stance
# pushes where the limits and the cone cannot all be met (they fall with or without it).
SAT_SWEEPS = 200
# TrackerState.si slots
(_PHASE, _SUPPORT, _STRIDE, _KEY, _BLEND_PENDING, _BLEND_ON, _N_EVENTS, _LOADED, _APEX_DONE,
 _N_APEX, _CONE, _SEEN, _SAT, _SAT_FAIL, _SAT_SWEEPS) = range(15)
# TrackerState.sf slots
(_T_LIFTOFF, _T_BLEND, _TAU, _TAU_RATE, _T_TOUCHDOWN, _BLEND_T, _Z_SPEED, _T_APEX,
 _F_T, _F_N, _Y_TOE_LO, _REACH) = range(12)


class TrackerConsts(NamedTuple):
    """Everything constant the kernel reads: model and table arrays, references, gains."""

    dyn: DynamicsData
    tab: TableData
    outputs: Array  # (2, 8, 9): output matrices H of STANCE, FLIGHT (y = H q[2:])
    basis_p: Array  # (2, 9, 8): right inverse of each H (``FastPath.output_basis``)
    basis_n: Array  # (2, 9): null vector of each H
    out_joint: Array  # (2, 8, 8): output change -> joint change (``output_to_joint_matrix``)
    y_ref: Array  # (2, 3, n, 8): per output set, the reference and its two tau-derivatives
    y_late: Array  # (2, 8): per output set, the landing rates with the swing leg's length
    #                held (flight; ``RunningTracker._late_rates``, ``LATE_SECANT_S`` secant)
    y_land: Array  # (2, 8): per output set, the table's landing rates (the same secant)
    reach_dir: Array  # (8,): flight output change lowering the swing toe by 1 m (landing pose)
    place_dir: Array  # (8,): flight output change moving the swing toe forward by one leg
    #                   length (landing pose, toe height held): the placement per rad
    push_dir: Array  # (8,): stance output change lengthening the support leg by 1 m
    limits: Array  # (8,): N m or N, MuJoCo actuator order
    h_ref_touchdown: float  # m, reference COM height above the lift-off toe at touchdown
    reach_min: float  # m, least reach of the swing toe (-inf: none)
    g: float  # m/s^2
    stance: float  # s
    stride: float  # s
    kp: float  # 1/s^2
    kd: float  # 1/s
    blend_time: float  # s
    leg_grad: Array  # (8,): m of support-leg length (toe to hip) per unit stance output, at
    #                  the reference's touchdown pose (the toe angle held)
    fn_ref: Array  # (k,): N, the reference's ground normal force at each stance sample
    #                (total mass times g plus the COM's vertical acceleration)
    mass: float  # kg, the robot's total mass
    f_on: float  # N, toe force above which a toe is loaded (touchdown)
    f_off: float  # N, toe force below which a loaded toe is unloaded (hysteresis)
    min_flight: float  # s, flight time before a touchdown is looked for
    mu: float  # friction coefficient the stance torques keep the predicted force inside
    f_min: float  # N, least predicted normal force in stance
    cone_weight: Array  # (8,): 1 / priority of each stance output (cone projection)
    x_ref: Array  # (N_X,): event state the stride controller regulates to
    u_ff: Array  # (N_U,): event inputs at the operating point
    u_ramp: Array  # (N_U,): the gains' own u_ff, entered over the first ``ramp_strides``
    #                strides of a run (a copy: one who sets ``u_ff`` for a stride is not ramped)
    ramp_strides: float  # strides since the run's start over which ``u_ramp`` enters
    k_event: Array  # (N_U, N_X + 1): event gain on [x - x_ref, speed integral]
    u_min: Array  # (N_U,): lower bound of each event input
    u_max: Array  # (N_U,): upper bound of each event input
    v_target: float  # m/s, the forward speed the integral drives to


class TrackerState(NamedTuple):
    """The tracker's mutable state (``_PHASE``.. and ``_T_LIFTOFF``.. name the slots)."""

    si: IntArray  # (15,): phase, support, stride, output set, blend pending, blend on,
    #               events, support toe loaded, apex passed, apexes, cone projections, the
    #               support toe's load seen by its sensor in this stance, torque-limit
    #               projections, torque-limit projections that did not converge, the most
    #               sweeps one took
    sf: Array  # (12,): t lift-off, t blend start (s), tau (s), tau rate, t touchdown (s),
    #            blend duration (s), speed integral (m/s), t apex (s), predicted GRF (N, 2),
    #            height of the toe that left the ground (m), predicted COM height excess at
    #            the nominal touchdown (m, the swing toe's reach before its bound)
    correction: Array  # (8,): flight correction of the outputs (ballistic height)
    u: Array  # (N_U,): event inputs of this stride
    x_apex: Array  # (N_X,): event state at the last apex
    blend_e0: Array  # (8,): output error at the blend start
    blend_e1: Array  # (8,): output rate error at the blend start
    reference_mj: Array  # (8,): last joint reference, MuJoCo joint order
    ev_kind: IntArray  # (capacity,): event codes (``EVENT_NAMES``)
    ev_t: Array  # (capacity,): event times, s
    q: Array  # scratch (11,)
    qd_free: Array  # scratch (11,)
    qd_pinned: Array  # scratch (11,)
    work: Array  # scratch (12, 11): y, y_d, ref, ref_d, ref_dd, cmd, joint reference, forces,
    #              cone scratch and F0, the ground-force map G (2 rows), a row scratch
    sat: Array  # scratch (14, 11): the torque-limit projection's map of the generalized forces
    #             per unit output acceleration (rows 0-10, columns 0-7), their offset (row
    #             11), the projected accelerations (row 12), a force scratch (row 13)
    lam: Array  # scratch (N_SAT_CON,): the torque-limit projection's multipliers
    qp: Array  # scratch (N_SAT_CON, 11): the projection's constraint rows (columns 0-7), their
    #            bounds (8), scales (9) and weighted squared norms (10)


def new_state(support: int, t: float, capacity: int = 256) -> TrackerState:
    """A tracker state in loaded stance on leg ``support`` at time ``t`` with a 'start'
    event."""
    st = TrackerState(
        si=np.zeros(15, dtype=np.int64), sf=np.zeros(12), correction=np.zeros(8),
        u=np.zeros(N_U), x_apex=np.zeros(N_X), blend_e0=np.zeros(8), blend_e1=np.zeros(8),
        reference_mj=np.zeros(8), ev_kind=np.zeros(capacity, dtype=np.int64),
        ev_t=np.zeros(capacity), q=np.zeros(11), qd_free=np.zeros(11), qd_pinned=np.zeros(11),
        work=np.zeros((12, 11)), sat=np.zeros((14, 11)), lam=np.zeros(N_SAT_CON),
        qp=np.zeros((N_SAT_CON, 11)),
    )
    st.si[_SUPPORT] = support
    st.si[_KEY] = STANCE
    st.si[_LOADED] = 1
    st.sf[_T_LIFTOFF] = st.sf[_T_BLEND] = st.sf[_T_TOUCHDOWN] = st.sf[_T_APEX] = t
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
def event_inputs(c: TrackerConsts, x: Array, z: float, stride: int, u: Array) -> None:
    """Event inputs (N_U,) into ``u`` from the apex state ``x`` (N_X,), the speed integral
    ``z`` (m/s, summed per stride) and the strides since the run's start ``stride``:
    u_ff - (1 - r) u_ramp - K [x - x_ref; z], each clipped to [u_min, u_max], with
    r = min(stride / ramp_strides, 1): the steady feed-forward enters linearly from none in the
    first stride (the reference's own landing) to all of it after ``ramp_strides`` strides (a
    placement stepped in full at the first landings halves a stance and falls)."""
    r = 1.0 if stride >= c.ramp_strides else stride / c.ramp_strides
    for i in range(N_U):
        a = c.u_ff[i] - (1.0 - r) * c.u_ramp[i] - c.k_event[i, N_X] * z
        for j in range(N_X):
            a -= c.k_event[i, j] * (x[j] - c.x_ref[j])
        u[i] = min(max(a, c.u_min[i]), c.u_max[i])


@kernel(inline="always")
def _stance_tau(c: TrackerConsts, st: TrackerState, q: Array, qd: Array) -> tuple[float, float]:
    """Stance time tau (s) of the measured hip angle and its rate."""
    psi, psid = hip_angle_k(c.dyn, q, qd)
    tau = tau_of_psi_k(c.tab, psi)
    return tau, psid / dpsi_dtau_k(c.tab, tau)


@kernel(inline="always")
def _liftoff(c: TrackerConsts, st: TrackerState, t: float) -> None:
    """Enter flight."""
    st.si[_PHASE] = FLIGHT
    st.si[_APEX_DONE] = st.si[_SEEN] = 0
    st.sf[_T_LIFTOFF] = st.sf[_T_APEX] = t
    _event(st, 1, t)


@kernel(inline="always")
def _flight_update(c: TrackerConsts, st: TrackerState, t: float, q: Array, qd: Array) -> None:
    """In flight, from the ballistic COM (its invariants along the flight, so a disturbance
    in flight is seen at once and an undisturbed flight gives the same values every step):
    the swing toe reaches further down by the predicted excess of the COM height at the
    nominal touchdown over the reference's (the model's prediction, no gain), but is drawn
    up no further than an acceptable height excursion below the closed loop's own steady
    cycle (``reach_min``: a body lower than that meets the floor early, on a longer leg;
    drawn up to keep the nominal landing time, Robot II's leg after a -20 N s stance push
    landed 4.4 cm lower, falling at 1.26 instead of 1.03 m/s, loaded the toe to 4 kN and
    fell); after the apex
    the event inputs follow the apex state x = [v_x, h + v_y^2 / (2 g)] (the speed integral
    is updated only at the apex itself)."""
    _, dy_com, dvx, dvy = point_rel(c.dyn.com_terms, q, qd, True)
    vy = qd[1] + dvy
    h = q[1] + dy_com - st.sf[_Y_TOE_LO]  # above the toe that left the ground
    if st.si[_APEX_DONE] == 0 and vy <= 0.0:
        _apex(c, st, t, qd[0] + dvx, h + vy * vy / (2.0 * c.g))
    left = c.stride - c.stance - (t - st.sf[_T_LIFTOFF])
    if left > 0.0:
        dy = h + vy * left - 0.5 * c.g * left * left - c.h_ref_touchdown
        st.sf[_REACH] = dy
        dy = max(dy, c.reach_min)
        for i in range(8):
            st.correction[i] = dy * c.reach_dir[i]
    if st.si[_APEX_DONE] == 1:
        st.x_apex[0] = qd[0] + dvx
        st.x_apex[1] = h + vy * vy / (2.0 * c.g)
        event_inputs(c, st.x_apex, st.sf[_Z_SPEED], st.si[_STRIDE], st.u)


@kernel(inline="always")
def _apex(c: TrackerConsts, st: TrackerState, t: float, vx: float, h: float) -> None:
    """The apex of the flight (COM vertical velocity turning down; forward COM speed ``vx``
    m/s, COM apex height ``h`` m above the toe that left): measure the event state, integrate the
    speed error, set the event inputs of this stride (the landing leg's placement now, the
    push-off in the coming stance)."""
    st.x_apex[0] = vx
    st.x_apex[1] = h
    st.sf[_Z_SPEED] += vx - c.v_target
    event_inputs(c, st.x_apex, st.sf[_Z_SPEED], st.si[_STRIDE], st.u)
    st.si[_APEX_DONE] = 1
    st.si[_N_APEX] += 1
    st.sf[_T_APEX] = t


@kernel(inline="always")
def _touchdown(st: TrackerState, t: float) -> None:
    st.si[_PHASE] = STANCE
    st.si[_SUPPORT] = 1 - st.si[_SUPPORT]
    st.si[_STRIDE] += 1
    st.si[_LOADED] = st.si[_SEEN] = 1
    st.correction[:] = 0.0
    st.sf[_T_BLEND] = st.sf[_T_TOUCHDOWN] = t
    st.si[_BLEND_PENDING] = 1
    _event(st, 2, t)


@kernel(inline="always")
def _reference(
    c: TrackerConsts, st: TrackerState, t: float, ref: Array, ref_d: Array, ref_dd: Array
) -> None:
    """Output reference of the current phase and its first two time derivatives (8,) each:
    the table, past the nominal touchdown carried on at the landing rates (the designed
    landing's downward toe speed goes on until the floor is met), plus the event inputs and
    the touchdown blend."""
    key = st.si[_KEY]
    y_all = c.y_ref[key]
    y, y1, y2 = y_all[0], y_all[1], y_all[2]
    tau, rate = st.sf[_TAU], st.sf[_TAU_RATE]
    dtau = c.tab.dtau
    x = min(max(tau, 0.0), c.stride) / dtau
    i = min(int(x), y.shape[0] - 2)
    f = x - i
    late = tau - c.stride
    omega = math.sqrt(c.kp) if late > 0.0 else 0.0  # only past the nominal touchdown
    flight = st.si[_PHASE] == FLIGHT
    tf_flight = c.stride - c.stance
    s0, s1, s2 = _smooth((tau - c.stance) / tf_flight)
    # placement: faded in from the apex to the nominal touchdown
    t_fade = max(c.stride - (st.sf[_T_APEX] - st.sf[_T_LIFTOFF] + c.stance), 1e-3)
    p0, p1, p2 = _smooth((tau - c.stance - (st.sf[_T_APEX] - st.sf[_T_LIFTOFF])) / t_fade)
    if st.si[_APEX_DONE] == 0:
        p0 = p1 = p2 = 0.0
    # push-off: (x - x0)^2 / (1 - x0)^2 of the stance fraction x past PUSH_FROM
    xs = (tau / c.stance - PUSH_FROM) / (1.0 - PUSH_FROM)
    w_s = c.stance * (1.0 - PUSH_FROM)
    if xs > 0.0 and not flight:
        xs = min(xs, 1.0)
        q0, q1, q2 = xs * xs, 2.0 * xs * rate / w_s, 2.0 * rate**2 / w_s**2
    else:
        q0 = q1 = q2 = 0.0
    for j in range(8):
        r = y[i, j] + f * (y[i + 1, j] - y[i, j])
        r1 = (y1[i, j] + f * (y1[i + 1, j] - y1[i, j])) * rate
        r2 = (y2[i, j] + f * (y2[i + 1, j] - y2[i, j])) * rate**2
        if late > 0.0:  # touchdown is late: on from the table's landing rates (secant of
            # its last LATE_SECANT_S: its last sample is the end of a spline segment) to the
            # held ones at the outputs' own rate omega = sqrt(kp): no step of the rates at
            # the nominal touchdown (the designed leg retraction stopped at once was a step
            # the PD answered with the toe driven down: it landed at 0.66, not 0.42 m/s)
            held, dv = c.y_late[key, j], c.y_land[key, j] - c.y_late[key, j]
            decay = math.exp(-omega * late)
            r = r + held * late + dv * (1.0 - decay) / omega
            r1 = held + dv * decay
            r2 = -dv * omega * decay
        if flight:
            cj = st.correction[j]
            r = r + cj * s0
            r1 = r1 + cj * s1 / tf_flight
            r2 = r2 + cj * s2 / tf_flight**2
            u = st.u[U_PLACE] * c.place_dir[j]  # + : the foot further forward
            r += u * p0
            r1 += u * p1 / t_fade
            r2 += u * p2 / t_fade**2
        else:
            d = st.u[U_PUSH] * c.push_dir[j]
            r += d * q0
            r1 += d * q1
            r2 += d * q2
        ref[j], ref_d[j], ref_dd[j] = r, r1, r2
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


BLEND_SAMPLES = 16  # points of the blend at which its unloading is checked (resolution)
BLEND_GROWTH = 1.02  # the blend's duration grows by this factor until the check holds (2 %
#                      resolution of the bound, not a gain)


@kernel(inline="always")
def _blend_unloading_bound(c: TrackerConsts, st: TrackerState, tb: float, tau0: float
                           ) -> float:
    """The touchdown blend's duration (s): at least ``tb``, and long enough that the blend
    never pulls in a support leg that landed longer than the reference (a lower floor met on
    a reaching leg) faster than the floor lets the body fall. The blend's Hermite term takes
    the leg-length error e_L (m, ``leg_grad`` . e0) to zero with the leg-length acceleration
    -6 e_L (1 - 2 x) / tb^2 at blend fraction x (a leg that landed short is lengthened and
    then braked: a shortening acceleration in the second half). A shortening acceleration a
    unloads the toe once the whole mass (moving with the hip: conservative, the legs move
    less) would need more than the reference's normal force gives; the bound
    a <= (F_n,ref(tau0 + x tb) - f_on) / m keeps the toe above the touchdown threshold.
    Without it, on the 2 degree ramp down Robot I's leg landed 4.4 cm long at its second
    touchdown (the swing toe reaching for the lower floor), the blend pulled it in within the
    settling time (71 ms: up to 52 m/s^2, against the 8 m/s^2 its reference leaves at
    tau = 0.086 s) and the toe let go 20 ms after the touchdown. The error's rate is left
    out: at the first stance step the joint rates are the impact's, not the stance's
    (counted in, the bound lengthened the blends after backward pushes and Robot I fell
    after most of them)."""
    el0 = 0.0
    for j in range(8):
        el0 += c.leg_grad[j] * st.blend_e0[j]
    dtau = c.tab.dtau
    n = c.fn_ref.size
    while tb < c.stance:
        ok = True
        for k in range(BLEND_SAMPLES + 1):
            x = k / BLEND_SAMPLES
            short = 6.0 * el0 * (1.0 - 2.0 * x) / (tb * tb)
            i = min(int((tau0 + x * tb) / dtau), n - 1)
            if short > (c.fn_ref[i] - c.f_on) / c.mass:
                ok = False
                break
        if ok:
            return tb
        tb *= BLEND_GROWTH
    return min(tb, c.stance)


@kernel(inline="always")
def _sync_state(c: TrackerConsts, st: TrackerState, qpos: Array, qvel: Array) -> None:
    """Paper state of the current labelling into the scratch q, qd_free, qd_pinned: the base
    is the measured support toe, wherever it is."""
    paper_state_k(c.dyn, qpos, qvel, st.si[_SUPPORT], False, st.q, st.qd_free)
    st.qd_pinned[:] = st.qd_free
    st.qd_pinned[0] = st.qd_pinned[1] = 0.0


@kernel(inline="always")
def _cone_project(c: TrackerConsts, st: TrackerState, cmd: Array, f0: Array, g: Array) -> int:
    """Keep the predicted ground force F = f0 + g cmd ((2,), (2, 8); N, x forward, y up) in
    the friction cone |F_x| <= mu F_y with F_y >= f_min: the least change of the commanded
    output accelerations ``cmd`` (8,), weighted by 1 / ``cone_weight`` (the low-priority
    outputs give way first), onto the violated constraints (one, else the cone's vertex).
    Returns how many constraints were active (0: feasible as commanded)."""
    fx, fy = f0[0], f0[1]
    for j in range(8):
        fx += g[0, j] * cmd[j]
        fy += g[1, j] * cmd[j]
    # constraints a . F <= b: -F_y <= -f_min, F_x - mu F_y <= 0, -F_x - mu F_y <= 0
    viol = 0
    for k in range(3):
        ax, ay, b = (0.0, -1.0, -c.f_min) if k == 0 else (
            (1.0, -c.mu, 0.0) if k == 1 else (-1.0, -c.mu, 0.0))
        if ax * fx + ay * fy > b + 1e-9:
            viol += 1 << k
    if viol == 0:
        return 0
    # single constraint projections, then the vertex (F_y = f_min, F_x = +-mu f_min)
    wv = st.work[8]
    for k in (0, 1, 2, 3):
        if k < 3 and not (viol >> k) & 1:
            continue
        if k < 3:
            ax, ay, b = (0.0, -1.0, -c.f_min) if k == 0 else (
                (1.0, -c.mu, 0.0) if k == 1 else (-1.0, -c.mu, 0.0))
            # row a^T g, residual
            den, res = 0.0, ax * fx + ay * fy - b
            for j in range(8):
                aj = ax * g[0, j] + ay * g[1, j]
                wv[j] = aj
                den += aj * aj * c.cone_weight[j]
            if den <= 0.0:
                continue
            nfx, nfy = fx, fy
            for j in range(8):
                dj = -c.cone_weight[j] * wv[j] * res / den
                nfx += g[0, j] * dj
                nfy += g[1, j] * dj
            ok = (-nfy <= -c.f_min + 1e-6 and nfx - c.mu * nfy <= 1e-6
                  and -nfx - c.mu * nfy <= 1e-6)
            if ok:
                for j in range(8):
                    cmd[j] -= c.cone_weight[j] * wv[j] * res / den
                return 1
        else:
            # vertex: both components of F fixed, F = (sgn mu f_min, f_min)
            sgn = 1.0 if fx > 0.0 else -1.0
            r0, r1 = fx - sgn * c.mu * c.f_min, fy - c.f_min
            g00 = g01 = g11 = 0.0
            for j in range(8):
                wj = c.cone_weight[j]
                g00 += g[0, j] * g[0, j] * wj
                g01 += g[0, j] * g[1, j] * wj
                g11 += g[1, j] * g[1, j] * wj
            det = g00 * g11 - g01 * g01
            if det <= 0.0:
                return 3
            l0 = (g11 * r0 - g01 * r1) / det
            l1 = (-g01 * r0 + g00 * r1) / det
            for j in range(8):
                cmd[j] -= c.cone_weight[j] * (g[0, j] * l0 + g[1, j] * l1)
            return 2
    return 0


@kernel(inline="always")
def _force_map(c: TrackerConsts, st: TrackerState, key: int) -> None:
    """The pinned stance's generalized forces (11,: base force, toe moment, joint torques, as
    ``computed_torque_k`` gives them) as affine in the commanded output accelerations: st.sat[:11,
    :8] the map, st.sat[11] the offset, by unit solves on the same [M_w | h_w] (``dyn.rm``;
    ``solve_torque_k`` is affine in its accelerations, so this is exact)."""
    sat = st.sat
    e, g1 = sat[12, :8], sat[13]
    e[:] = 0.0
    solve_torque_k(c.dyn, c.basis_p[key], c.basis_n[key], e, False, g1)
    for i in range(11):
        sat[11, i] = g1[i]
    for k in range(8):
        e[k] = 1.0
        solve_torque_k(c.dyn, c.basis_p[key], c.basis_n[key], e, False, g1)
        e[k] = 0.0
        for i in range(11):
            sat[i, k] = g1[i] - sat[11, i]


@kernel(inline="always")
def _con_row(c: TrackerConsts, st: TrackerState, k: int, perm: IntArray, row: Array
             ) -> tuple[float, float]:
    """Constraint k of the torque-limit projection as row . ydd <= b: ``row`` (8,) filled,
    returns (b, the bound's scale). k < 16: joint perm[k // 2] (MuJoCo actuator k // 2) at
    +limit (k even) or -limit; k = 16, 17, 18: F_y >= f_min, F_x <= mu F_y, -F_x <= mu F_y."""
    sat = st.sat
    if k < 16:
        i = k // 2
        r = 3 + perm[i]
        sg = 1.0 if k % 2 == 0 else -1.0
        for j in range(8):
            row[j] = sg * sat[r, j]
        return c.limits[i] - sg * sat[11, r], c.limits[i]
    if k == 16:
        for j in range(8):
            row[j] = -sat[1, j]
        return sat[11, 1] - c.f_min, c.f_min
    sg = 1.0 if k == 17 else -1.0
    for j in range(8):
        row[j] = sg * sat[0, j] - c.mu * sat[1, j]
    return -sg * sat[11, 0] + c.mu * sat[11, 1], c.f_min


@kernel(inline="always")
def _limit_project(c: TrackerConsts, st: TrackerState, cmd: Array, perm: IntArray) -> int:
    """Saturation-aware computed torque: the least change of the commanded output
    accelerations ``cmd`` (8,), in the norm weighted by 1 / ``cone_weight`` (the priorities
    of the cone projection: arms, then swing leg, then stance leg give way before the torso),
    that brings every joint torque within its actuator limit and the predicted
    ground force into the friction cone with F_y >= f_min (the map in st.sat, ``_force_map``).
    A small QP: min sum d_j^2 / w_j s.t. a_k . (cmd + d) <= b_k, solved by dual coordinate
    ascent (Hildreth's method: each multiplier in turn set to its optimum given the others,
    kept >= 0; exact for any set of active constraints, redundant ones included). Returns the
    sweeps it took with ``cmd`` replaced, or 0 with ``cmd`` unchanged when it did not converge
    within ``SAT_SWEEPS`` (the limits and the cone cannot all be met: then clipping decides)."""
    w = c.cone_weight
    x = st.sat[12, :8]
    lam, qp = st.lam, st.qp
    for j in range(8):
        x[j] = cmd[j]
    for k in range(N_SAT_CON):  # the constraints once: they do not change between sweeps
        lam[k] = 0.0
        row = qp[k, :8]
        qp[k, 8], qp[k, 9] = _con_row(c, st, k, perm, row)
        hk = 0.0
        for j in range(8):
            hk += row[j] * row[j] * w[j]
        qp[k, 10] = hk
    for sweep in range(SAT_SWEEPS):
        worst = 0.0
        for k in range(N_SAT_CON):
            row, b, scale, hk = qp[k, :8], qp[k, 8], qp[k, 9], qp[k, 10]
            v = -b
            for j in range(8):
                v += row[j] * x[j]
            if hk <= 0.0:
                continue
            new = max(0.0, lam[k] + v / hk)
            dl = new - lam[k]
            if dl != 0.0:
                lam[k] = new
                for j in range(8):
                    x[j] -= w[j] * row[j] * dl
            worst = max(worst, max(v, abs(dl) * hk) / scale)
        if worst <= SAT_TOL:
            for j in range(8):
                cmd[j] = x[j]
            return sweep + 1
    return 0


@kernel
def control_k(
    c: TrackerConsts, st: TrackerState, t: float, qpos: Array, qvel: Array, toe_force: Array,
    ctrl: Array,
) -> None:
    """Actuator commands (8,) into ``ctrl`` (MuJoCo actuator order) for the state at time
    ``t``; ``toe_force`` (2,): normal force of the floor on the left and right toe (N), as the
    contact sensors read it (one physics step old). Contact is what the sensors say (with
    hysteresis), never a test of the state against an assumed floor."""
    si, sf = st.si, st.sf
    _sync_state(c, st, qpos, qvel)
    q = st.q
    if si[_PHASE] == STANCE:
        # hysteresis: loaded above f_on, unloaded below f_off once a load has been sensed in
        # this stance (a run starts in stance before the sensor's first reading)
        f_s = toe_force[si[_SUPPORT]]
        if f_s > c.f_on:
            si[_LOADED] = si[_SEEN] = 1
        elif f_s < c.f_off and si[_SEEN] == 1:
            si[_LOADED] = 0
        sf[_TAU], sf[_TAU_RATE] = _stance_tau(c, st, q, st.qd_pinned)
        # lift-off at the end of the stance reference, or once the toe has unloaded past
        # mid-stance, in the reference's phase and in the time spent in this stance (a run
        # starts at mid-stance: the phase test alone is met at once, and the toe force
        # bouncing in the first physics steps would read as a lift-off while standing); the
        # COM velocity counts the toe's own rates
        early = sf[_TAU] > 0.5 * c.stance and t - sf[_T_TOUCHDOWN] > 0.5 * c.stance
        if sf[_TAU] >= c.stance or (si[_LOADED] == 0 and early):
            _liftoff(c, st, t)
            sf[_Y_TOE_LO] = q[1]
    if si[_PHASE] == FLIGHT:
        sf[_TAU], sf[_TAU_RATE] = c.stance + (t - sf[_T_LIFTOFF]), 1.0
        _flight_update(c, st, t, q, st.qd_free)
        if t - sf[_T_LIFTOFF] > c.min_flight and toe_force[1 - si[_SUPPORT]] > c.f_on:
            _touchdown(st, t)  # the legs are relabelled: the state anew
            _sync_state(c, st, qpos, qvel)
            sf[_TAU], sf[_TAU_RATE] = _stance_tau(c, st, q, st.qd_pinned)
    # the stance model is pinned at the measured toe while the toe is loaded
    pinned = si[_PHASE] == STANCE and si[_LOADED] == 1
    qd = st.qd_pinned if pinned else st.qd_free
    key = si[_PHASE]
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
        if si[_PHASE] == STANCE:  # a touchdown past the designed angle: also over the skipped
            sf[_BLEND_T] += max(sf[_TAU], 0.0)  # part of the stance reference
            sf[_BLEND_T] = _blend_unloading_bound(c, st, sf[_BLEND_T], max(sf[_TAU], 0.0))
    _reference(c, st, t, ref, ref_d, ref_dd)
    for i in range(8):
        cmd[i] = ref_dd[i] + c.kd * (ref_d[i] - y_d[i]) + c.kp * (ref[i] - y[i])
    if pinned:
        # the ground force is affine in the commanded accelerations: F = f0 + G cmd
        computed_torque_k(c.dyn, q, qd, c.basis_p[key], c.basis_n[key], cmd, False, gf)
        if gf[1] < c.f_min or abs(gf[0]) > c.mu * gf[1]:  # outside: project (rare)
            gmat, f0 = w[9:11, :8], w[8, 8:10]
            _ground_force_map(c, key, gmat, w[11, :9])
            f0[0], f0[1] = gf[0], gf[1]
            for j in range(8):
                f0[0] -= gmat[0, j] * cmd[j]
                f0[1] -= gmat[1, j] * cmd[j]
            if _cone_project(c, st, cmd, f0, gmat):
                si[_CONE] += 1
                solve_torque_k(c.dyn, c.basis_p[key], c.basis_n[key], cmd, False, gf)
    else:
        computed_torque_k(c.dyn, q, qd, c.basis_p[key], c.basis_n[key], cmd, True, gf)
    perm = c.dyn.perm[si[_SUPPORT]]
    if pinned:  # stance only (the saturations it answers; not measured in flight)
        over = False
        for i in range(8):
            over = over or abs(gf[3 + perm[i]]) > c.limits[i]
        if over:  # saturated (rare): re-solve the accelerations within the limits
            _force_map(c, st, key)
            n_sweeps = _limit_project(c, st, cmd, perm)
            if n_sweeps > 0:
                si[_SAT] += 1
                si[_SAT_SWEEPS] = max(si[_SAT_SWEEPS], n_sweeps)
                solve_torque_k(c.dyn, c.basis_p[key], c.basis_n[key], cmd, not pinned, gf)
            else:
                si[_SAT_FAIL] += 1
    if pinned:
        sf[_F_T], sf[_F_N] = gf[0], gf[1]
    else:
        sf[_F_T] = sf[_F_N] = 0.0
    # the joint reference for logging: the output error mapped back to joints
    aj, kj = c.dyn.a_joint, c.out_joint[key]
    for i in range(8):
        a = 0.0
        for j in range(9):
            a += aj[i, j] * q[2 + j]
        for j in range(8):
            a += kj[i, j] * (ref[j] - y[j])
        joints_ref[i] = a
    for i in range(8):
        lim = c.limits[i]
        ctrl[i] = min(max(gf[3 + perm[i]], -lim), lim)
        st.reference_mj[i] = joints_ref[perm[i]]


@kernel(inline="always")
def _ground_force_map(c: TrackerConsts, key: int, gmat: Array, row: Array) -> None:
    """G (2, 8): the pinned stance's ground force per unit commanded output acceleration, from
    the [M_w | h_w] of the last ``computed_torque_k`` (``dyn.rm``): F = M_w[:2, 2:] w[2:] +
    h_w[:2] with w[2:] = (I - n m2 / s2) P ydd + const (the toe-moment row m2 = M_w[2, 2:]
    eliminated, s2 = m2 . n)."""
    rm = c.dyn.rm
    p_mat, n_vec = c.basis_p[key], c.basis_n[key]
    s2 = 0.0
    for j in range(9):
        s2 += rm[2, 2 + j] * n_vec[j]
    for r in range(2):
        an = 0.0
        for j in range(9):
            an += rm[r, 2 + j] * n_vec[j]
        for j in range(9):
            row[j] = rm[r, 2 + j] - an * rm[2, 2 + j] / s2
        for k in range(8):
            acc = 0.0
            for j in range(9):
                acc += row[j] * p_mat[j, k]
            gmat[r, k] = acc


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
