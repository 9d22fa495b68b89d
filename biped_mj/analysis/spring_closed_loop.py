"""What MuJoCo measures on a gait co-designed with a knee spring, against the analysis.

The closed loop (``biped-mj run --gait springs``) runs the plant with the gait's spring
(``sim.rollout.ClosedLoop``) and its summary's E_abs is the actuators' (MuJoCo's
``actuator_force * actuator_velocity``: the motors alone, the spring being the knee joint's
``stiffness``). The analysis prices the same gait's motors by the inverse dynamics
(``energy_breakdown.joint_powers``: total torque less the spring's). ``compare`` puts the two
side by side per stride, and splits both into the knees' share in the first
``TOUCHDOWN_WINDOW_S`` after touchdown (the landing transient, where the two part on the
spring gaits) and everything else, so that a mismatch says where it comes from.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from biped_mj.analysis.energy_breakdown import joint_powers, sample_times, sample_weights
from biped_mj.gait.springs import gait_params
from biped_mj.gait.trajectory import GaitTrajectory
from biped_mj.robot.model import JOINT_NAMES, Biped
from biped_mj.sim.summary import SETTLE_STRIDES, stride_bounds

Array = NDArray[np.float64]

TOUCHDOWN_WINDOW_S = 0.1  # s after touchdown: the landing transient (stance is 0.267 s)
MATCH_TOLERANCE = 0.10  # measured within 10 % of the analysis per stride: the target
SAMPLES_PER_STRIDE = 2000  # analysis samples per stride (0.23 ms at 0.467 s: finer than 1 ms)
MUJOCO_KNEES = ("knee_l", "knee_r")  # the knee actuators' names in the MJCF
ANALYSIS_KNEES = ("knee_s", "knee_w")  # the knees in ``JOINT_NAMES``


def measured_split(arrays: dict[str, Array], actuator_names: list[str], dt: float
                   ) -> dict[str, float]:
    """The actuators' E_abs per steady stride (J) of a closed-loop log (``Rollout.arrays``;
    strides as ``sim.summary.rollout_summary`` counts them: those after ``SETTLE_STRIDES``),
    split into ``knees_touchdown`` (the knee actuators within ``TOUCHDOWN_WINDOW_S`` of the
    stride's start, which is the touchdown) and ``rest``."""
    power = np.abs(arrays["actuator_force"] * arrays["actuator_velocity"])  # (n, n_act) W
    knees = [actuator_names.index(n) for n in MUJOCO_KNEES]
    bounds = [b for b in stride_bounds(arrays["stride"])
              if arrays["stride"][b[0]] >= SETTLE_STRIDES]
    if not bounds:
        raise ValueError(f"no complete stride after the first {SETTLE_STRIDES}: allowed: a log "
                         "with steady strides")
    win = int(round(TOUCHDOWN_WINDOW_S / dt))
    total = knee_td = 0.0
    for s0, s1 in bounds:
        total += power[s0:s1].sum() * dt
        knee_td += power[s0 : min(s0 + win, s1)][:, knees].sum() * dt
    n = len(bounds)
    return {"e_abs": total / n, "knees_touchdown": knee_td / n,
            "rest": (total - knee_td) / n}


def analysis_split(robot: str, traj: GaitTrajectory) -> dict[str, float]:
    """The motors' E_abs per stride (J) of ``traj`` by the inverse dynamics, with the spring
    the gait records, split as ``measured_split``."""
    model = Biped(robot, gait_params(traj.spec, robot))
    t = sample_times(traj, SAMPLES_PER_STRIDE)
    w = sample_weights(traj, t)
    d = joint_powers(model, traj, t)
    n = max(len(np.unique(d["stride"])), 1)
    e = np.abs(d["power_motor"]) * w[:, None] / n  # (N, 8) J
    knees = [JOINT_NAMES.index(k) for k in ANALYSIS_KNEES]
    window = (t % traj.spec.stride_s) < TOUCHDOWN_WINDOW_S
    knee_td = float(e[window][:, knees].sum())
    return {"e_abs": float(e.sum()), "knees_touchdown": knee_td,
            "rest": float(e.sum()) - knee_td}


def compare(robot: str, traj: GaitTrajectory, arrays: dict[str, Array],
            actuator_names: list[str], dt: float) -> dict[str, Any]:
    """Measured (``measured_split``) and analysis (``analysis_split``) E_abs per stride of the
    closed loop on ``traj``, their ratio and whether it is within ``MATCH_TOLERANCE``."""
    meas = measured_split(arrays, actuator_names, dt)
    ana = analysis_split(robot, traj)
    ratio = meas["e_abs"] / ana["e_abs"]
    return {"measured_J_per_stride": meas, "analysis_J_per_stride": ana,
            "ratio": ratio, "within_tolerance": bool(abs(ratio - 1.0) <= MATCH_TOLERANCE),
            "tolerance": MATCH_TOLERANCE, "touchdown_window_s": TOUCHDOWN_WINDOW_S}
