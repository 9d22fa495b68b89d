"""Headline numbers of a closed-loop run from its log alone (MuJoCo's sensors and state).

Energy per stride (docs/design.md, section 2), from actuator power P_j = actuator_force_j *
actuator_velocity_j (joint rate for hinges, slide rate for Robot II's knees):
E_abs = int sum_j |P_j| dt, E_pos = int sum_j max(P_j, 0) dt, E_net = int sum_j P_j dt.
A stride runs from one touchdown to the next; only complete strides count: the log's stride 0
(the start, at mid-stance) and its last stride (cut by the end of the run or by a fall) never
do. The numbers cover the steady strides, those from ``SETTLE_STRIDES`` on (``settled``
true); a run with none reports its complete start strides instead, ``settled`` false. Every
summary says which strides its numbers cover (``metrics_strides``, ``metrics_note``); a fallen
run's cover only the complete strides before the fall (``metrics_before_fall`` true, and
``fell_in_stride``, ``fall_time_s``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from biped_mj.params import PARAMS

Array = NDArray[np.float64]

SETTLE_STRIDES = 3  # strides after the start that are not counted as steady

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


def _ranges(strides: list[int]) -> str:
    """'3-19' for consecutive strides 3..19, '1' for one, 'none' for none."""
    if not strides:
        return "none"
    return str(strides[0]) if len(strides) == 1 else f"{strides[0]}-{strides[-1]}"


def rollout_summary(ro: Any) -> dict[str, Any]:
    """Summary numbers of a ``rollout.Rollout`` (units in the key names), and which strides
    they cover. Whether the run fell is read from ``ro.summary["fell"]`` (``simulate``'s;
    a log alone does not record it)."""
    a = ro.arrays
    dt = float(a["t"][1] - a["t"][0]) if len(a["t"]) > 1 else PARAMS.contact.timestep
    meta = getattr(ro, "summary", None) or {}
    fell = bool(meta.get("fell", False))
    bounds = stride_bounds(a["stride"])
    steady = [b for b in bounds if a["stride"][b[0]] >= SETTLE_STRIDES]
    settled = bool(steady)
    steady = steady or bounds  # a short run: report its complete strides, flagged
    covered = [int(a["stride"][s0]) for s0, _ in steady]
    out: dict[str, Any] = {
        "steady_strides": len(steady) if settled else 0,
        "settled": settled,
        "metrics_strides": covered,
        "metrics_before_fall": fell,
    }
    if fell:
        last = int(a["stride"][-1]) if len(a["stride"]) else 0
        out["fell_in_stride"] = last
        out["fall_time_s"] = float(a["t"][-1]) if len(a["t"]) else 0.0
        out["metrics_note"] = (
            f"the run fell in stride {last} at t = {out['fall_time_s']:.3f} s: the numbers "
            f"cover only the complete strides before the fall ({_ranges(covered)})"
            + ("" if settled else f", start strides within the first {SETTLE_STRIDES}, "
               "not steady")
        )
    elif not settled:
        out["metrics_note"] = (
            f"no complete stride after the first {SETTLE_STRIDES} (settling): the numbers "
            f"cover the start strides ({_ranges(covered)}), not steady running"
        )
    else:
        out["metrics_note"] = (
            f"steady strides {_ranges(covered)} (the first {SETTLE_STRIDES} after the start "
            "skipped)"
        )
    push = meta.get("push")
    if isinstance(push, dict) and push.get("stride") in covered:
        out["metrics_note"] += f"; stride {push['stride']} among them carries the push"
    if not steady:
        return out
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
