"""The analytic model against MuJoCo's sensors along a simulated run (ground force, power).

Run-level numbers from the log alone (speed, energy, timing) are ``biped_mj.sim.summary``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from biped_mj.robot.model import Biped
from biped_mj.sim.rules import CONTACT_FORCE_MIN
from biped_mj.sim.summary import SETTLE_STRIDES, STANCE_LOAD_MIN, body_weight

Array = NDArray[np.float64]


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


