"""The built-in ``paper`` gait (``builtin/paper.json``), written by ``design_paper_gait``.

The paper's breakpoints came from photographs that are not published, so the project designs its
own human-like toe-running breakpoints; the numbers and their sources are below.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline, make_interp_spline

from biped_mj.gait.spec import GAIT_DIR, GaitSpec, save_gait
from biped_mj.params import PARAMS, Params

Array = NDArray[np.float64]


# ------------------------------------------------------------------- the built-in paper gait
PAPER_SOURCES = [  # "citation. Used for: what"
    "T. F. Novacheck, 'The biomechanics of running', Gait & Posture 7 (1998) 77-95. "
    "Used for: sagittal joint angles over the running cycle (knee flexion about 20 deg at "
    "initial contact, about 40-45 deg at mid-stance, about 90 deg or more in swing; slight "
    "forward trunk lean), stance/swing timing, centre-of-mass excursion decreasing with speed.",
    "P. R. Cavanagh and M. A. Lafortune, 'Ground reaction forces in distance running', "
    "J. Biomech. 13 (1980) 397-406. Used for: vertical ground reaction force of runners "
    "(peak about 2.8 body weights at 4.5 m/s) and its smooth single-hump shape.",
    "C. F. Munro, D. I. Miller and A. J. Fuglevand, 'Ground reaction forces in running: a "
    "reexamination', J. Biomech. 20 (1987) 147-155. Used for: peak vertical force about 2.5 "
    "body weights at 3 m/s rising to about 2.8 at 5 m/s; braking-then-propulsive horizontal "
    "force.",
    "D. E. Lieberman et al., 'Foot strike patterns and collision forces in habitually barefoot "
    "versus shod runners', Nature 463 (2010) 531-535. Used for: forefoot strike with a "
    "plantarflexed foot, the heel lowering after contact, no impact transient.",
    "D. A. Winter, 'Biomechanics and Motor Control of Human Movement', 4th ed., Wiley (2009). "
    "Used for: segment kinematics conventions and reference data.",
    "R. Blickhan, 'The spring-mass model for running and hopping', J. Biomech. 22 (1989) "
    "1217-1227. Used for: the whole-body centre of mass moves like a mass on a leg spring, "
    "ballistic in flight.",
]


# Design numbers of the paper gait (``design_paper_gait`` gives their sources).
HIP_HEIGHT_AT_TOUCHDOWN = 0.95  # m, hip above the ground at touchdown and at toe-off
HIP_LAG_AT_MIDSTANCE = 0.004  # m, hip behind speed t at mid-stance (braking, then propulsion)
TOE_AHEAD_AT_TOUCHDOWN = 0.31  # m, support toe ahead of the hip at touchdown
# (fraction of stance, foot angle deg): forefoot touchdown, heel lowering a little, push-off
STANCE_FOOT_DEG = ((0.0, 60.0), (0.35, 64.0), (0.7, 56.0))
# (fraction of swing, foot angle deg): toe-off, foot hanging below the ankle, reaching forward
SWING_FOOT_DEG = (
    (0.0, 38.0), (0.1, 25.0), (0.25, 20.0), (0.4, 28.0), (0.55, 45.0), (0.7, 60.0),
    (0.85, 64.0),
)
# (fraction of swing, toe height (m)): the toe rising as the heel kicks up behind the body,
# clearing the ground through mid-swing and descending to land
SWING_TOE_HEIGHT = (
    (0.1, 0.035), (0.2, 0.11), (0.3, 0.15), (0.4, 0.15), (0.5, 0.14), (0.6, 0.13),
    (0.7, 0.12), (0.8, 0.09), (0.9, 0.05),
)
SWING_TOE_RISE = 0.2  # fraction of swing over which the toe's forward speed builds up
SWING_TOE_STOP = 0.08  # fraction of swing over which it stops before touchdown
TORSO_RAD = (-0.10, -0.12, -0.11, -0.095)  # rad, q7 at touchdown, mid-stance, toe-off, apex
BREAKPOINT_DT = 1.0 / 60.0  # s, about one video frame at 60 Hz


def _swing_progress(sig: Array) -> Array:
    """Fraction 0 -> 1 of the swing toe's forward travel at swing fractions ``sig``.

    The toe's speed over the ground is (1 - exp(-(s / rise)^2)) (1 - exp(-((1 - s) / stop)^2)),
    normalised: zero speed and acceleration at toe-off and touchdown, a quick rise to a cruise
    and a short stop (a long stop would leave the foot far ahead of the hip before landing).
    """
    s = np.linspace(0.0, 1.0, 4001)
    speed = (1.0 - np.exp(-((s / SWING_TOE_RISE) ** 2))) * (
        1.0 - np.exp(-(((1.0 - s) / SWING_TOE_STOP) ** 2))
    )
    progress = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(s))])
    return np.interp(sig, s, progress / progress[-1])


def design_paper_gait(params: Params = PARAMS) -> GaitSpec:
    """The project's ``paper`` gait: human-like forefoot (toe) running at the paper's timing.

    The paper's breakpoints came from photographs of a person running on the toes at 2 m/s,
    which are not published. This design follows human data and the physics of the paper's
    timing (2 m/s, stance 0.267 s, flight 0.2 s); breakpoints are spaced about one 60 Hz video
    frame apart (16 per stance, 12 per flight), like points digitised from film:

    - Hip height: spring-mass running (Blickhan 1989). In flight the hip follows the ballistic
      parabola of a 0.2 s flight (rise g Tf^2 / 8 = 4.9 cm); in stance it follows the centre of
      mass under a single-hump (half-sine) vertical force whose impulse balances gravity over the
      stride: peak (pi/2)(T_stride / T_stance) = 2.75 body weights, the human range
      (Cavanagh & Lafortune 1980; Munro et al. 1987). The stance dip is then 10.7 cm and the
      whole excursion 15.6 cm, more than a human's 5-10 cm at 2 m/s (Novacheck 1998): the
      paper's 0.2 s flight is about twice a human's at this speed, and a hip path with a human
      excursion would need a much larger force peak with this timing. Hip height 0.95 m at
      touchdown and toe-off (leg 0.884 m plus a raised ankle).
    - Hip forward motion: speed t with a 4 mm lag at mid-stance (braking then propulsion,
      Munro et al. 1987; sin^4 profile, smooth at touchdown and toe-off).
    - Support toe fixed through the stance, 0.31 m ahead of the hip at touchdown (0.224 m behind
      at toe-off). Foot angle q (toe to ankle, from the vertical) 60 deg at a forefoot
      touchdown, the heel lowering a little under load (64 deg), push-off to 38 deg at toe-off
      (running on the toes: the heel never reaches the ground; Lieberman et al. 2010). The ankle
      breakpoints are toe + l1 u(q), so the spline toe stays nearly still.
    - Swing: the toe leaves and lands with zero velocity and acceleration (``_swing_progress``
      for its travel of two stride lengths; height a quintic spline through keys, peaking at
      0.15 m), the heel
      kicking up behind the body early in swing and the knee folding to about 100 deg
      (Novacheck 1998), the leg reaching forward and the toe retracting before touchdown.
    - Torso: forward lean 5-7 deg (q7 about -0.1 rad), leaning most at mid-stance
      (Novacheck 1998).

    Breakpoints are rounded to 1 um, 1 urad and 1 us (coarser rounding shows up as
    noise in the accelerations); ``gaits/paper.json`` is this
    function's output (``python -m biped_mj.gait.spec`` rewrites it).
    """
    run, g = params.run, params.g
    v, ts, tf = run.speed, run.stance, run.flight
    stride, cycle = ts + tf, 2.0 * (ts + tf)
    length = v * stride  # m per stride
    l1 = params.body.foot.l
    n_st, n_fl = round(ts / BREAKPOINT_DT), round(tf / BREAKPOINT_DT)
    n_sw = n_fl + n_st + n_fl  # the swing of one leg: flight, the other leg's stance, flight
    # ---- hip over one stride: stance from the half-sine force model, flight ballistic
    y0 = HIP_HEIGHT_AT_TOUCHDOWN
    v_td = -g * tf / 2.0  # m/s, vertical velocity at touchdown of a ballistic flight
    a_pk = (2.0 * (-v_td) + g * ts) * math.pi / (2.0 * ts)  # m/s^2, peak vertical force / M
    w = math.pi / ts
    t_st = np.arange(n_st) / n_st * ts
    t_fl = ts + np.arange(n_fl) / n_fl * tf
    y_st = y0 + v_td * t_st - g * t_st**2 / 2 + a_pk / w * (t_st - np.sin(w * t_st) / w)
    y_fl = y0 - v_td * (t_fl - ts) - g * (t_fl - ts) ** 2 / 2
    x_st = -HIP_LAG_AT_MIDSTANCE * np.sin(w * t_st) ** 4  # x - v t
    hip_t1 = np.concatenate([t_st, t_fl])
    hip_t = np.concatenate([hip_t1, hip_t1 + stride])
    hip_x = np.tile(np.concatenate([x_st, np.zeros_like(t_fl)]), 2) + v * hip_t
    hip_y = np.tile(np.concatenate([y_st, y_fl]), 2)
    # ---- torso (period one stride)
    q7_t1 = np.array([0.0, 0.5 * ts, ts, ts + 0.5 * tf])
    q7_t = np.concatenate([q7_t1, q7_t1 + stride])
    q7 = np.tile(np.array(TORSO_RAD), 2)
    # ---- leg A over the cycle: foot angle (periodic spline through the keys) and toe path
    t_sw = cycle - ts  # s, swing duration
    key_t = np.array([f * ts for f, _ in STANCE_FOOT_DEG] + [ts + f * t_sw for f, _ in
                                                            SWING_FOOT_DEG])
    key_q = np.radians([q for _, q in STANCE_FOOT_DEG] + [q for _, q in SWING_FOOT_DEG])
    foot = CubicSpline(np.append(key_t, cycle), np.append(key_q, key_q[0]), bc_type="periodic")
    leg_t = np.concatenate([t_st, ts + np.arange(n_sw) / n_sw * t_sw])
    leg_q = foot(leg_t)
    x0 = TOE_AHEAD_AT_TOUCHDOWN  # m, toe x in stance (hip x = 0 at t = 0)
    sig_k = np.array([0.0] + [k[0] for k in SWING_TOE_HEIGHT] + [1.0])
    toe_y_k = np.array([0.0] + [k[1] for k in SWING_TOE_HEIGHT] + [0.0])
    rest = ([(1, 0.0), (2, 0.0)], [(1, 0.0), (2, 0.0)])  # no velocity or acceleration at ends
    sig = np.clip((leg_t - ts) / t_sw, 0.0, 1.0)
    in_swing = sig > 0
    toe_x = x0 + 2.0 * length * _swing_progress(sig)
    toe_y = np.where(in_swing, make_interp_spline(sig_k, toe_y_k, k=5, bc_type=rest)(sig), 0.0)
    ank_x = toe_x - l1 * np.sin(leg_q)
    ank_y = toe_y + l1 * np.cos(leg_q)
    # ---- leg B: one stride later, one stride length ahead, wrapped into [0, cycle)
    tb = leg_t + stride
    wrap = tb >= cycle
    tb = np.where(wrap, tb - cycle, tb)
    xb = ank_x + length - np.where(wrap, 2.0 * length, 0.0)
    order = np.argsort(tb)

    def r(x: Array, digits: int = 6) -> Array:
        return np.round(x, digits)

    channels = {
        "hip": {"t_s": r(hip_t), "x_m": r(hip_x), "y_m": r(hip_y)},
        "ankle_1": {"t_s": r(leg_t), "x_m": r(ank_x), "y_m": r(ank_y)},
        "ankle_6": {"t_s": r(tb[order]), "x_m": r(xb[order]), "y_m": r(ank_y[order])},
        "foot_1": {"t_s": r(leg_t), "q_rad": r(leg_q)},
        "foot_6": {"t_s": r(tb[order]), "q_rad": r(leg_q[order])},
        "torso": {"t_s": r(q7_t), "q_rad": r(q7)},
    }
    return GaitSpec(
        name="paper",
        description=(
            "The project's human-like forefoot (toe) running gait at the paper's timing "
            "(2 m/s, stance 0.267 s, flight 0.2 s); the paper's own breakpoints came from "
            "unpublished photographs. Written by biped_mj.gait.design_paper_gait, whose "
            "docstring gives every design number and its source."
        ),
        sources=list(PAPER_SOURCES), robot=None, speed_mps=v, stance_s=ts, flight_s=tf,
        channels=channels,
    )


if __name__ == "__main__":  # rewrite the built-in paper gait
    print(f"wrote {save_gait(design_paper_gait(), GAIT_DIR / 'paper.json')}")
