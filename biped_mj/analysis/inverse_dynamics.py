"""Inverse dynamics along a gait (paper section 5): joint torques, ground force, energy.

For one cycle (two strides) of a gait the analytic model (``model.Biped``) gives, per sample,
the generalized forces T = M qdd + V + G of the phase's model (stance: toe fixed, 9 coordinates;
flight: 11), split into

- ``F`` (N, 2): columns 0, 1 of T. In stance the ground reaction force on the toe
  [F_t, F_n] (N); in flight the force the prescribed motion would need "from nowhere"
  (zero for a physically possible, ballistic flight).
- ``T_link`` (N, 9): the paper's link torques and forces T_l1..T_l9 (N m; N for Robot II's
  slides q3, q5).
- ``T_joint`` (N, 8) and ``toe_moment`` (N,): T_l = A^T [toe_moment, T_joint] by virtual work
  (``Biped.joint_torques``), joints in ``model.JOINT_NAMES`` order (ankle, knee, hip of the
  support leg; hip, knee, ankle of the swing leg; shoulders 8, 9), MuJoCo's joint sign. The toe
  moment is the moment the ground would have to apply at the toe in stance (a point contact
  cannot: a feasible gait has none) and, in flight, the moment part of the residual wrench.

Samples sit at the midpoints of equal sub-intervals of each stance and each flight (so no sample
is on a phase switch, where the two models disagree) and the energies per stride are the
midpoint-rule integrals of the joint power P_j = T_joint_j omega_j, omega_j the joint's relative
rate (slide rate for a prismatic knee), docs/design.md, section 2:

    E_abs = int sum_j |P_j| dt,   E_pos = int sum_j max(P_j, 0) dt,   E_net = int sum_j P_j dt

over one stance plus one flight (the summary gives the mean of the cycle's two strides).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from biped_mj.gait.spec import GaitSpec, gait_path
from biped_mj.gait.trajectory import GaitTrajectory, load_gait
from biped_mj.params import PARAMS, Params, check_robot
from biped_mj.robot.model import JOINT_NAMES, Biped

Array = NDArray[np.float64]

REFERENCE_FIELDS = (
    "t", "phase", "stride", "q", "qd", "qdd", "T_link", "T_joint", "F", "toe_moment", "robot",
)
DEFAULT_SAMPLES_PER_STRIDE = 1000  # midpoint rule: energy converged to ~1e-5 relative


def sample_times(traj: GaitTrajectory, n_per_stride: int, strides: int = 2) -> Array:
    """Midpoints of ``n_per_stride`` sub-intervals per stride, split between stance and flight
    in proportion to their durations, for ``strides`` strides from t = 0; (N,) s."""
    if isinstance(n_per_stride, bool) or not isinstance(n_per_stride, int | np.integer) or (
        n_per_stride < 4
    ):
        raise ValueError(f"n_per_stride = {n_per_stride!r}; allowed: an integer >= 4")
    spec = traj.spec
    n_st = max(2, round(n_per_stride * spec.stance_s / spec.stride_s))
    n_fl = max(2, n_per_stride - n_st)
    h_st, h_fl = spec.stance_s / n_st, spec.flight_s / n_fl
    one = np.concatenate([
        (np.arange(n_st) + 0.5) * h_st, spec.stance_s + (np.arange(n_fl) + 0.5) * h_fl,
    ])
    return np.concatenate([one + k * spec.stride_s for k in range(strides)])


def sample_weights(traj: GaitTrajectory, t: Array) -> Array:
    """Midpoint-rule weights (s) of ``sample_times`` samples: each phase's duration over its
    sample count, per stride."""
    phase, stride, _ = traj.timing(t)
    w = np.empty_like(t)
    for k in np.unique(stride):
        for ph, dur in ((0, traj.spec.stance_s), (1, traj.spec.flight_s)):
            m = (stride == k) & (phase == ph)
            w[m] = dur / max(int(m.sum()), 1)
    return w


def inverse_dynamics(model: Biped, traj: GaitTrajectory, t: Array) -> dict[str, Array]:
    """Everything the analysis needs at times ``t`` (N,), paper frame.

    Returns the ``REFERENCE_FIELDS`` arrays (without ``robot``) plus ``support`` (N,),
    ``omega`` (N, 8) joint rates (rad/s, m/s for slides), ``power`` (N, 8) joint powers (W),
    ``com`` (N, 2) whole-body COM (m), ``com_moment`` (N,) the rate of change of the angular
    momentum about the whole-body COM (N m, counter-clockwise: in flight the residual moment
    the motion needs from nowhere).
    """
    s = traj.sample(t)
    n = len(s.t)
    gen = np.empty((n, 11))
    stance = s.phase == 0
    for name, mask in (("stance", stance), ("flight", ~stance)):
        if mask.any():
            gen[mask] = model.generalized_forces(s.q[mask], s.qd[mask], s.qdd[mask], name)
    t_link = gen[:, 2:]
    t_joint, toe = model.joint_torques(t_link)
    omega = s.qd[:, 2:] @ model.joint_matrix[1:].T
    pos, _, acc = model.com(s.q, s.qd, s.qdd)
    m = model.masses
    com = np.einsum("i,nix->nx", m, pos) / model.total_mass
    com_acc = np.einsum("i,nix->nx", m, acc) / model.total_mass
    r = pos - com[:, None]
    a_rel = acc - com_acc[:, None]
    spin = s.qdd[:, model.link_angle_col] @ model.inertias
    com_moment = np.einsum("i,ni->n", m, r[..., 0] * a_rel[..., 1] - r[..., 1] * a_rel[..., 0])
    com_moment = com_moment + spin
    return {
        "t": s.t, "phase": s.phase, "stride": s.stride, "support": s.support,
        "q": s.q, "qd": s.qd, "qdd": s.qdd, "T_link": t_link, "T_joint": t_joint,
        "F": gen[:, :2], "toe_moment": toe, "omega": omega, "power": t_joint * omega,
        "com": com, "com_moment": com_moment,
    }


def _stride_energies(power: Array, w: Array, stride: NDArray[np.int_]) -> dict[str, Array]:
    """E_abs, E_pos, E_net (J) of each stride, each (n_strides,)."""
    out: dict[str, list[float]] = {"abs": [], "pos": [], "net": []}
    for k in np.unique(stride):
        m = stride == k
        p, wk = power[m], w[m][:, None]
        out["abs"].append(float((np.abs(p) * wk).sum()))
        out["pos"].append(float((np.maximum(p, 0.0) * wk).sum()))
        out["net"].append(float((p * wk).sum()))
    return {k: np.array(v) for k, v in out.items()}


def _summary(
    model: Biped, traj: GaitTrajectory, d: dict[str, Array], w: Array, source: str
) -> dict[str, Any]:
    spec, params = traj.spec, model.params
    weight = model.total_mass * params.g  # N
    stance, flight = d["phase"] == 0, d["phase"] == 1
    fn, ft = d["F"][:, 1], d["F"][:, 0]
    e = _stride_energies(d["power"], w, d["stride"])
    e_joint = {
        name: float((np.abs(d["power"][:, j]) * w).sum() / len(np.unique(d["stride"])))
        for j, name in enumerate(JOINT_NAMES)
    }
    toe_pos, _, _ = traj.support_toe(d["t"])
    drift = 0.0
    for k in np.unique(d["stride"]):
        m = stance & (d["stride"] == k)
        if m.any():
            t0 = traj.spec.stride_s * k
            ref, _, _ = traj.support_toe(np.array([t0]))
            drift = max(drift, float(np.hypot(*(toe_pos[m] - ref).T).max()))
    peak = np.abs(d["T_joint"]).max(axis=0)
    # where in stance each support-leg joint peaks, and how busy the recovery leg is
    tau_local = d["t"] - d["stride"] * spec.stride_s
    sup = d["T_joint"][:, :3]
    i_pk = np.argmax(np.where(stance[:, None], np.abs(sup), -1.0), axis=0)
    rms = np.sqrt((d["T_joint"][stance] ** 2).mean(axis=0))
    hip = model.point("hip", d["q"])[0]
    t_fl = d["t"][flight]
    com_fl = d["com"][flight]
    fl_force = np.hypot(*d["F"][flight].T) if flight.any() else np.zeros(1)
    moment_fl = np.abs(d["com_moment"][flight]) if flight.any() else np.zeros(1)
    summary: dict[str, Any] = {
        "robot": model.robot,
        "gait": spec.name,
        "gait_source": source,
        "gait_designed_for_robot": spec.robot,
        "speed_mps": spec.speed_mps,
        "stance_s": spec.stance_s,
        "flight_s": spec.flight_s,
        "stride_s": spec.stride_s,
        "samples_per_stride": int(len(d["t"]) // max(len(np.unique(d["stride"])), 1)),
        "mass_kg": model.total_mass,
        "body_weight_N": weight,
        "energy_abs_J_per_stride": float(e["abs"].mean()),
        "energy_pos_J_per_stride": float(e["pos"].mean()),
        "energy_net_J_per_stride": float(e["net"].mean()),
        "energy_abs_J_each_stride": e["abs"].tolist(),
        "energy_abs_J_per_stride_by_joint": e_joint,
        "ngrf_peak_N": float(fn[stance].max()),
        "ngrf_peak_body_weights": float(fn[stance].max() / weight),
        "ngrf_min_N": float(fn[stance].min()),
        "ngrf_mean_stance_N": float((fn * w)[stance].sum() / w[stance].sum()),
        "ngrf_impulse_per_stride_Ns": float((fn * w)[stance].sum() / len(np.unique(d["stride"]))),
        "ngrf_impulse_bound_Ns": weight * spec.stride_s,
        "tgrf_peak_abs_N": float(np.abs(ft[stance]).max()),
        "friction_ratio_max": float(
            np.max(np.abs(ft[stance & (fn > 0.05 * weight)]) / fn[stance & (fn > 0.05 * weight)])
        ) if (stance & (fn > 0.05 * weight)).any() else None,
        "toe_moment_max_Nm": float(np.abs(d["toe_moment"][stance]).max()),
        "toe_moment_rms_Nm": float(np.sqrt((d["toe_moment"][stance] ** 2).mean())),
        "toe_drift_max_m": drift,
        "flight_residual_force_max_N": float(fl_force.max()),
        "flight_residual_force_x_max_N": float(np.abs(d["F"][flight, 0]).max()),
        "flight_residual_force_y_max_N": float(np.abs(d["F"][flight, 1]).max()),
        "flight_residual_moment_about_com_max_Nm": float(moment_fl.max()),
        "flight_com_height_gain_m": float(np.ptp(com_fl[:, 1])) if len(t_fl) else 0.0,
        "joint_names": list(JOINT_NAMES),
        "joint_units": ["N" if model.robot == "II" and j in (1, 4) else "N m"
                        for j in range(len(JOINT_NAMES))],
        "joint_peak_abs": dict(zip(JOINT_NAMES, peak.tolist(), strict=True)),
        "stance_rms_abs": dict(zip(JOINT_NAMES, rms.tolist(), strict=True)),
        "support_peak_time_fraction_of_stance": dict(zip(
            JOINT_NAMES[:3], (tau_local[i_pk] / spec.stance_s).tolist(), strict=True
        )),
        "swing_over_support_rms_ratio": float(
            np.sqrt((rms[3:6] ** 2).mean()) / max(np.sqrt((rms[:3] ** 2).mean()), 1e-12)
        ),
        "hip_height_range_m": [float(hip[:, 1].min()), float(hip[:, 1].max())],
        "hip_vertical_excursion_m": float(np.ptp(hip[:, 1])),
    }
    for key in ("cost", "bounds", "weights"):
        if key in spec.extra:
            summary[f"gait_{key}"] = spec.extra[key]
    # the touchdown's impact, as the gait file records it (version 2 carries its velocity
    # jump): an impulse [tangential, normal] in N s on the landing toe, not a force, so not in
    # ngrf_peak_N (the samples are the stance's, which the impulse precedes)
    impact = spec.extra.get("touchdown", {})
    summary["touchdown_impulse_Ns"] = (impact.get("impulse_Ns")
                                       if isinstance(impact, dict) else None)
    summary["gait_format_version"] = spec.version
    return summary


def analyze(
    robot: str, gait: str | GaitSpec | GaitTrajectory = "paper",
    n_per_stride: int = DEFAULT_SAMPLES_PER_STRIDE, params: Params = PARAMS,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Inverse dynamics of ``robot`` along ``gait`` over one cycle (two strides).

    ``gait``: ``paper``, ``consistent`` or a gait file's path (loaded and validated), a
    ``GaitSpec`` in memory (validated here), or a ``GaitTrajectory`` (validated when it was
    built; it must be for ``robot``, and its own ``params`` are used).

    Returns ``(reference, summary)``: ``reference`` has exactly the ``reference.npz`` fields
    (docs/design.md, section 4; ``robot`` a string), ``summary`` the headline numbers with units in
    the key names.
    """
    check_robot(robot)
    t0 = time.perf_counter()
    if isinstance(gait, GaitTrajectory):
        if gait.robot != robot:
            raise ValueError(f"gait trajectory {gait.spec.name!r} is for Robot {gait.robot}; "
                             f"allowed: one for Robot {robot}")
        traj, params = gait, gait.params
    elif isinstance(gait, GaitSpec):
        traj = GaitTrajectory(gait, robot, params)  # validated
    else:
        traj = GaitTrajectory(load_gait(gait, robot, params), robot, params, check=False)
    if isinstance(gait, str):
        source = str(gait_path(gait, robot))
    else:
        source = getattr(traj.spec, "source", None) or f"(in memory: {traj.spec.name})"
    model = Biped(robot, params)
    t = sample_times(traj, n_per_stride)
    w = sample_weights(traj, t)
    d = inverse_dynamics(model, traj, t)
    summary = _summary(model, traj, d, w, source)
    summary["compute_s"] = time.perf_counter() - t0
    ref = {k: d[k] for k in REFERENCE_FIELDS if k != "robot"}
    ref["robot"] = np.array(robot)
    return ref, summary
