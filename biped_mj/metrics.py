"""Headline numbers of a closed-loop run, from MuJoCo's own sensors and the analytic model.

Energy per stride (DESIGN.md section 2), from actuator power P_j = actuator_force_j *
actuator_velocity_j (joint rate for hinges, slide rate for Robot II's knees):
E_abs = int sum_j |P_j| dt, E_pos = int sum_j max(P_j, 0) dt, E_net = int sum_j P_j dt.
A stride runs from one touchdown to the next. "Steady" strides skip the first
``SETTLE_STRIDES`` after the start.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from biped_mj.model import Biped
from biped_mj.params import PARAMS

Array = NDArray[np.float64]

SETTLE_STRIDES = 3  # strides after the start that are not counted as steady
CONTACT_FORCE_MIN = 1.0  # N: a toe with less normal force than this is not in contact
STANCE_LOAD_MIN = 0.05  # of the body weight: below, a loaded toe is landing or leaving


def body_weight() -> float:
    """N, the weight M g of the nine links (Table 1)."""
    return sum(PARAMS.body.link(i).m for i in range(1, 10)) * PARAMS.g


def stride_bounds(stride: NDArray[np.int_]) -> list[tuple[int, int]]:
    """[start, end) sample ranges of the complete strides in a log's ``stride`` column."""
    edges = np.flatnonzero(np.diff(stride) != 0) + 1
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def stride_speeds(arrays: dict[str, Array]) -> Array:
    """Mean forward speed (m/s) of each complete stride of a log, (n_strides,)."""
    a = arrays
    return np.array([(a["qpos"][s1, 0] - a["qpos"][s0, 0]) / (a["t"][s1] - a["t"][s0])
                     for s0, s1 in stride_bounds(a["stride"])])


def energies(power: Array, dt: float) -> dict[str, float]:
    """E_abs, E_pos, E_net (J) of a power log (n, n_act) sampled every ``dt``."""
    return {
        "abs": float(np.abs(power).sum() * dt),
        "pos": float(np.maximum(power, 0.0).sum() * dt),
        "net": float(power.sum() * dt),
    }


def analytic_on_trajectory(
    robot: str, arrays: dict[str, Array], pinned_stance: bool = True
) -> dict[str, Array]:
    """The analytic model's ground force and joint power along the simulated trajectory.

    Uses the paper-frame state of the log (``q_paper``, ``qd_paper``, ``qdd_paper``). With
    ``pinned_stance`` the paper's phase models: in stance the toe's own small motion in the
    soft contact is dropped (toe fixed), in flight it is kept. Without, the floating-base
    (flight) equations on every sample, the ground force being the generalized force on the
    toe's coordinates: nothing is dropped, so the result must equal MuJoCo's sensors to
    round-off. Returns ``F`` (n, 2) = [F_t, F_n], ``power`` (n,) W.
    """
    model = Biped(robot)
    q, qd, qdd = arrays["q_paper"], arrays["qd_paper"], arrays["qdd_paper"]
    stance = (arrays["phase"] == 0) if pinned_stance else np.zeros(len(q), dtype=bool)
    gf = np.empty_like(q)
    for ph, mask in (("stance", stance), ("flight", ~stance)):
        if mask.any():
            gf[mask] = model.generalized_forces(q[mask], qd[mask], qdd[mask], ph)
    tau, _ = model.joint_torques(gf[:, 2:])
    power = np.einsum("nj,nj->n", tau, model.joint_angles(qd))  # sum_j tau_j thetadot_j
    return {"F": gf[:, :2], "power": power}


def single_stance_mask(arrays: dict[str, Array], settle: float = 0.01) -> Array:
    """Samples of established single stance in the steady strides (``SETTLE_STRIDES`` on):
    the tracker in stance, the support toe carrying at least ``STANCE_LOAD_MIN`` of the body
    weight, at least ``settle`` s after the toe took the load in this stance (the landing
    transient of the soft contact; a touchdown may be sensed before the load arrives) and not
    the last step before lift-off. Below that load the toe is on its way off the floor (it
    rises at ~20 m/s^2 in the last 1-2 ms of contact), which the toe-fixed model does not
    describe."""
    t, phase = arrays["t"], arrays["phase"]
    stance = (phase == 0) & (arrays["stride"] >= SETTLE_STRIDES)
    fn = arrays["grf"][np.arange(len(t)), arrays["support"], 2]
    loaded = fn > CONTACT_FORCE_MIN
    weight = body_weight()
    since = np.full_like(t, -np.inf)
    start = None  # time the support toe took the load in the current stance
    for i in range(len(t)):
        if not stance[i]:
            start = None
            continue
        if start is None and loaded[i]:
            start = t[i]
        if start is not None:
            since[i] = t[i] - start
    last = np.r_[np.diff(phase) != 0, True]
    return stance & (fn > STANCE_LOAD_MIN * weight) & (since >= settle) & ~last


def cross_check(robot: str, arrays: dict[str, Array]) -> dict[str, float]:
    """Analytic inverse dynamics on the simulated trajectory against MuJoCo's sensors.

    The paper's stance model (toe fixed), in established single stance: RMS error of F_n over
    the peak F_n, RMS error of the joint power over the RMS power. The floating-base model
    (``analytic_on_trajectory(pinned_stance=False)``), on every sample whose ground force acts
    at the labelled support toe (the model's base; all but the one step per stride at which the
    landing toe is loaded before the legs are relabelled): the same two, and the tangential
    force's RMS error over the peak F_n.
    """
    rms = lambda x: float(np.sqrt(np.mean(x**2)))  # noqa: E731
    fn = arrays["grf"][:, :, 2].sum(axis=1)
    ft = arrays["grf"][:, :, 0].sum(axis=1)
    p_meas = (arrays["actuator_force"] * arrays["actuator_velocity"]).sum(axis=1)
    an = analytic_on_trajectory(robot, arrays)
    sel = single_stance_mask(arrays)
    free = analytic_on_trajectory(robot, arrays, pinned_stance=False)
    n = np.arange(len(fn))
    at_base = arrays["grf"][n, 1 - arrays["support"].astype(int), 2] == 0.0
    peak = float(np.abs(fn).max())
    return {
        "fn_rms_error_over_peak": rms(an["F"][sel, 1] - fn[sel]) / float(np.abs(fn[sel]).max()),
        "power_rms_error_over_rms": rms(an["power"][sel] - p_meas[sel]) / rms(p_meas[sel]),
        "samples": int(sel.sum()),
        "floating_fn_rms_error_over_peak": rms(free["F"][at_base, 1] - fn[at_base]) / peak,
        "floating_ft_rms_error_over_peak": rms(free["F"][at_base, 0] - ft[at_base]) / peak,
        "floating_power_rms_error_over_rms": (
            rms(free["power"][at_base] - p_meas[at_base]) / rms(p_meas[at_base])
        ),
        "floating_samples": int(at_base.sum()),
    }


def rollout_summary(ro: Any) -> dict[str, Any]:
    """Summary numbers of a ``rollout.Rollout`` (units in the key names)."""
    a = ro.arrays
    dt = float(a["t"][1] - a["t"][0]) if len(a["t"]) > 1 else PARAMS.contact.timestep
    out: dict[str, Any] = {}
    bounds = stride_bounds(a["stride"])
    steady = [b for b in bounds if a["stride"][b[0]] >= SETTLE_STRIDES]
    settled = bool(steady)
    steady = steady or bounds  # a short run: report its complete strides, flagged
    if not steady:
        return {"steady_strides": 0, "settled": False}
    weight = body_weight()
    power = a["actuator_force"] * a["actuator_velocity"]
    per = {"abs": [], "pos": [], "net": []}
    dur, stance, speed, imp_z, imp_x, peaks = [], [], [], [], [], []
    for s0, s1 in steady:
        e = energies(power[s0:s1], dt)
        for k in per:
            per[k].append(e[k])
        t_len = (s1 - s0) * dt
        dur.append(t_len)
        stance.append(a["contact"][s0:s1].any(axis=1).sum() * dt)
        speed.append((a["qpos"][s1, 0] - a["qpos"][s0, 0]) / t_len)
        grf = a["grf"][s0:s1].sum(axis=1)  # (n, 3) both toes
        imp_z.append(grf[:, 2].sum() * dt / (weight * t_len))
        imp_x.append(grf[:, 0].sum() * dt)
        peaks.append(grf[:, 2].max())
    out.update(
        steady_strides=len(steady),
        settled=settled,
        speed_mps=float(np.mean(speed)),
        speed_std_mps=float(np.std(speed)),
        stride_s=float(np.mean(dur)),
        stance_s=float(np.mean(stance)),
        flight_s=float(np.mean(dur) - np.mean(stance)),
        energy_abs_J_per_stride=float(np.mean(per["abs"])),
        energy_pos_J_per_stride=float(np.mean(per["pos"])),
        energy_net_J_per_stride=float(np.mean(per["net"])),
        ngrf_peak_N=float(np.mean(peaks)),
        ngrf_peak_body_weights=float(np.mean(peaks) / weight),
        vertical_impulse_over_MgT=float(np.mean(imp_z)),
        fore_aft_impulse_Ns_per_stride=float(np.mean(imp_x)),
    )
    if "ref_joint" in a:
        err = a["ref_joint"] - a["qpos"][:, 3:]
        sel = np.concatenate([np.arange(s0, s1) for s0, s1 in steady])
        knee_unit = "m" if ro.robot == "II" else "rad"  # Robot II's knees are slides
        out["tracking_rms"] = {
            f"{name}_{knee_unit if name.startswith('knee') else 'rad'}": float(
                np.sqrt(np.mean(err[sel, i] ** 2))
            )
            for i, name in enumerate(
                ("hip_l", "knee_l", "ankle_l", "hip_r", "knee_r", "ankle_r",
                 "shoulder_l", "shoulder_r")
            )
        }
    return out
