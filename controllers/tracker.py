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
- Events: lift-off when psi reaches the end of stance; touchdown when the swing toe's contact
  sensor carries ``touchdown_force`` (contact sensing, not the clock). Legs are relabelled at
  each touchdown, and the stance reference is entered through a cubic blend from the measured
  output error (no step in the commanded motion).
- Stride-to-stride stabilisation in the spirit of Raibert's foot placement (Raibert, "Legged
  robots that balance", MIT Press 1986): during each flight the swing leg's touchdown angle is
  shifted in proportion to the forward COM velocity error at lift-off.
- The designed landing is tangential (toe at rest on arrival), so millimetres of height error
  move touchdown by tens of ms. At lift-off the ballistic prediction of the COM height at the
  nominal touchdown shifts the swing toe's target height; a touchdown later than nominal
  continues at the landing rates while the toe reaches down at ``late_reach_speed``.

The toe counts as pinned only in stance and while its contact force holds; otherwise the
computed torque uses the flight model (no ground force). Torques are clipped to the actuator
limits (the MJCF's ctrlrange, from ``biped_mj.params.Actuation``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from biped_mj.bridge import Bridge
from biped_mj.fastpath import FastPath, FastTable
from biped_mj.model import Biped
from biped_mj.reference import StrideTable

Array = NDArray[np.float64]

STANCE, FLIGHT = 0, 1
JOINTS = 2  # output set of relative joints only (a stance toe that carries no load)
HIP_S, HIP_W, KNEE_W = 2, 3, 4  # rows of model.JOINT_NAMES


@dataclass(frozen=True)
class TrackerGains:
    """Gains of the tracker."""

    omega: float = 30.0  # rad/s, natural frequency of the output error dynamics
    zeta: float = 1.0  # damping ratio
    k_speed: float = 0.4  # rad of swing-leg touchdown angle per m/s of forward speed error
    k_flight_height: float = 1.0  # swing toe lowered per m of predicted COM height excess
    blend_time: float = 0.06  # s, touchdown blend from the measured output error to zero
    late_reach_speed: float = 0.6  # m/s, the swing toe's descent after the nominal touchdown
    reach_leg: bool = False  # reach with the whole swing leg (toe straight down), not the knee
    early_extrapolate: bool = False  # stance time below 0 for an early touchdown
    late_fade: float = 0.0  # s, fade of the landing accelerations after a late touchdown (0: step)
    touchdown_force: float = 30.0  # N, normal force on the swing toe that marks touchdown
    pinned_force: float = 5.0  # N, normal force below which the support toe counts as free


# Per-robot defaults. Robot I's landing leg moves fast at touchdown and its knee barely moves
# the toe vertically there, so it reaches with the whole leg, fades the landing accelerations
# after a late touchdown and extrapolates the reference before an early one.
ROBOT_GAINS = {
    "I": TrackerGains(reach_leg=True, late_fade=0.02, early_extrapolate=True),
    "II": TrackerGains(),
}


def _smooth(x: float) -> tuple[float, float, float]:
    """Smoothstep 3x^2 - 2x^3 on [0, 1] (clamped) and its first two derivatives."""
    if x <= 0.0:
        return 0.0, 0.0, 0.0
    if x >= 1.0:
        return 1.0, 0.0, 0.0
    return 3 * x**2 - 2 * x**3, 6 * x - 6 * x**2, 6 - 12 * x


class RunningTracker:
    """Tracks ``table`` on the MuJoCo robot; call ``control`` once per physics step."""

    def __init__(
        self, model: Biped, table: StrideTable, limits: Array, gains: TrackerGains | None = None
    ) -> None:
        self.model = model
        self.bridge = Bridge(model)
        self.table = table
        # single-sample implementations of the model's maps (biped_mj.fastpath; tested equal
        # to the vectorised ones), the per-step path
        self.fast = FastPath(model)
        self.fast_table = FastTable(table)
        self.gains = gains or ROBOT_GAINS[model.robot]
        self.limits = np.asarray(limits, dtype=float)  # (8,) MuJoCo actuator order
        self.kp = self.gains.omega**2
        self.kd = 2.0 * self.gains.zeta * self.gains.omega
        a = model.joint_matrix[1:]  # (8, 9) joint angles from q1..q9
        self.outputs = {STANCE: a.copy(), FLIGHT: a.copy()}
        for phase, row, col_q in ((STANCE, HIP_S, 6), (FLIGHT, HIP_W, 3), (FLIGHT, HIP_S, 6)):
            # an absolute angle in place of a hip joint: -q7 (torso) or -q4 (swing leg), in
            # MuJoCo's pitch sign; in flight the trailing hip absorbs the angular momentum
            self.outputs[phase][row] = 0.0
            self.outputs[phase][row, col_q] = -1.0
        self.outputs[JOINTS] = a
        # reference outputs on the table's grid, and their tau-derivatives
        self.y_ref = {
            key: tuple(x[:, 2:] @ h.T for x in (table.q, table.qd, table.qdd))
            for key, h in self.outputs.items()
        }
        c, cv, _ = model.whole_body(table.q, table.qd)
        self.c_ref, self.v_ref = c, cv  # (n, 2) reference COM (paper frame) and velocity
        self.reach_dir = self._reach_direction()
        self.reset()

    def _reach_direction(self) -> Array:
        """Output change (8,) that lowers the swing toe by 1 m at the landing pose, through the
        swing knee alone (first order; Robot I knee angle, Robot II slide)."""
        q = self.table.q[-1:]
        dy_dq = self.model.point_jacobian("toe_w", q)[0, 1, 2:]  # d y_toe / d q1..q9
        dy = dy_dq @ np.linalg.inv(self.model.joint_matrix)[:, 1:]  # per joint
        out = np.zeros(8)
        if not self.gains.reach_leg:
            out[KNEE_W] = -1.0 / dy[KNEE_W]
            return out
        # the swing leg's flight outputs (absolute leg angle, knee, ankle): the least-norm
        # change that lowers the toe by 1 m and keeps it where it is horizontally
        m9 = np.vstack([self.model.joint_matrix[:1], self.outputs[FLIGHT]])  # q[2:] -> [toe, y]
        jac = self.model.point_jacobian("toe_w", q)[0, :, 2:] @ np.linalg.inv(m9)[:, 1:]
        cols = [HIP_W, KNEE_W, KNEE_W + 1]
        out[cols] = np.linalg.pinv(jac[:, cols]) @ np.array([0.0, -1.0])
        return out

    def reset(self, support: int = 0, t: float = 0.0) -> None:
        """Start in stance on leg ``support`` (0 left, 1 right) at time ``t``."""
        self.phase = STANCE
        self.support = support
        self.stride = 0
        self.t_liftoff = t
        self.t_touchdown = t
        self.tau, self.tau_rate = 0.0, 1.0
        self.correction = np.zeros(8)
        self.blend: tuple[Array, Array, float] | None = None
        self.blend_pending = False
        self.output_key = STANCE
        self.liftoff_velocity_error = np.zeros(2)
        self.reference_mj = np.zeros(8)  # last joint reference, MuJoCo joint order
        self.events: list[tuple[str, float]] = [("start", t)]

    # --------------------------------------------------------------------- events
    def _liftoff(self, t: float, q: Array, qd: Array) -> None:
        """Enter flight and set the touchdown corrections from the state at lift-off. The
        flight is ballistic: the COM's height at the nominal touchdown exceeds the design by
        dy, so the swing toe reaches dy further down (to first order, by the knee); a forward
        velocity error shifts the swing leg's touchdown angle (foot placement)."""
        tab, g = self.table, self.gains
        self.phase = FLIGHT
        self.t_liftoff = t
        k = int(round(tab.stance / tab.dtau))
        c, cv, _ = self.model.whole_body(q, qd)
        dv = cv[0] - self.v_ref[k]
        dy = (c[0, 1] - q[1]) - (self.c_ref[k, 1] - tab.q[k, 1]) + dv[1] * (tab.stride - tab.stance)
        self.correction = np.zeros(8)
        self.correction[HIP_W] = -g.k_speed * dv[0]  # -q4: too fast, foot further forward
        self.correction += g.k_flight_height * dy * self.reach_dir
        self.liftoff_velocity_error = dv
        self.events.append(("liftoff", t))

    def _touchdown(self, t: float) -> None:
        self.phase = STANCE
        self.support = 1 - self.support
        self.stride += 1
        self.correction = np.zeros(8)
        self.t_touchdown = t
        self.blend_pending = True
        self.events.append(("touchdown", t))

    def paper_state(self, qpos: Array, qvel: Array, pinned: bool) -> tuple[Array, Array]:
        """Paper q, qd (11,) of the current labelling (toe rates set to zero when pinned)."""
        return self.fast.paper_state(qpos, qvel, self.support, pinned)

    def _stance_tau(self, q: Array, qd: Array) -> tuple[float, float]:
        psi, psid = self.fast.hip_angle(q, qd)
        tau = self.fast_table.tau_of_psi(psi)
        slope = self.fast_table.dpsi_dtau(tau)
        if self.gains.early_extrapolate and tau <= 0.0:
            # before the designed touchdown angle (an early touchdown): negative stance time
            # along the touchdown slope, so the landing motion goes on instead of freezing
            tau = (psi - self.table.psi[0]) / slope
        return tau, psid / slope

    # ------------------------------------------------------------------ reference
    def _reference(self, t: float) -> tuple[Array, Array, Array]:
        """Output reference of the current phase and its first two time derivatives."""
        tab, g = self.table, self.gains
        y, y1, y2 = self.y_ref[self.output_key]
        x = min(max(self.tau, 0.0), tab.stride) / tab.dtau
        i = min(int(x), len(y) - 2)
        f = x - i
        rate = self.tau_rate
        ref = y[i] + f * (y[i + 1] - y[i])
        ref_d = (y1[i] + f * (y1[i + 1] - y1[i])) * rate
        ref_dd = (y2[i] + f * (y2[i + 1] - y2[i])) * rate**2
        if self.tau < 0.0:  # early touchdown (early_extrapolate): second-order extrapolation
            e = self.tau
            ref = y[0] + y1[0] * e + 0.5 * y2[0] * e**2
            ref_d = (y1[0] + y2[0] * e) * rate
        late = self.tau - tab.stride
        if late > 0.0 and g.late_fade > 0.0:
            # touchdown is late: carry on from the landing rates, the landing accelerations
            # fading out over ``late_fade`` (no step in the commanded acceleration) while the
            # toe's reach-down speed fades in over the same time
            tf = g.late_fade
            e = np.exp(-late / tf)
            reach = g.late_reach_speed * self.reach_dir
            ref = ref + ref_d * late + ref_dd * tf * (late - tf * (1 - e)) \
                + reach * (late - tf * (1 - e))
            ref_d = ref_d + ref_dd * tf * (1 - e) + reach * (1 - e)
            ref_dd = ref_dd * e + reach * e / tf
        elif late > 0.0:  # touchdown is late: carry on at the landing rates, reaching down
            ref = ref + ref_d * late + g.late_reach_speed * late * self.reach_dir
            ref_d = ref_d + g.late_reach_speed * self.reach_dir
            ref_dd = 0.0 * ref_dd
        if self.phase == FLIGHT:
            tf = tab.stride - tab.stance
            s0, s1, s2 = _smooth((self.tau - tab.stance) / tf)
            ref = ref + self.correction * s0
            ref_d = ref_d + self.correction * s1 / tf
            ref_dd = ref_dd + self.correction * s2 / tf**2
        if self.blend is not None:
            # cubic Hermite from the measured output error at touchdown to zero
            e0, e1, tb = self.blend
            x = (t - self.t_touchdown) / tb
            if x >= 1.0:
                self.blend = None
            else:
                ref = ref + e0 * (1 - 3 * x**2 + 2 * x**3) + e1 * tb * (x - 2 * x**2 + x**3)
                ref_d = ref_d + (e0 * (-6 * x + 6 * x**2) + e1 * tb * (1 - 4 * x + 3 * x**2)) / tb
                ref_dd = ref_dd + (e0 * (-6 + 12 * x) + e1 * tb * (-4 + 6 * x)) / tb**2
        return ref, ref_d, ref_dd

    # -------------------------------------------------------------------- control
    def control(self, t: float, qpos: Array, qvel: Array, toe_force: Array) -> Array:
        """Actuator commands (8,) in MuJoCo actuator order for the state at time ``t``.

        ``toe_force`` (2,): normal force of the floor on the left and right toe (N), from the
        contact sensors.
        """
        tab, g = self.table, self.gains
        q, qd_free = self.paper_state(qpos, qvel, False)
        qd_pinned = qd_free.copy()
        qd_pinned[:2] = 0.0
        if self.phase == STANCE:
            self.tau, self.tau_rate = self._stance_tau(q, qd_pinned)
            if self.tau >= tab.stance:  # the toe's own rates count for the COM velocity
                self._liftoff(t, q, qd_free)
        if self.phase == FLIGHT:
            self.tau, self.tau_rate = max(tab.stance + (t - self.t_liftoff), tab.stance), 1.0
            late_enough = t - self.t_liftoff > 0.25 * (tab.stride - tab.stance)
            if late_enough and toe_force[1 - self.support] > g.touchdown_force:
                self._touchdown(t)  # the legs are relabelled: the state anew
                q, qd_free = self.paper_state(qpos, qvel, False)
                qd_pinned = qd_free.copy()
                qd_pinned[:2] = 0.0
                self.tau, self.tau_rate = self._stance_tau(q, qd_pinned)
        pinned = self.phase == STANCE and toe_force[self.support] > g.pinned_force
        qd = qd_pinned if pinned else qd_free
        # an unloaded stance toe: no ground to turn the torso against, so relative joints only
        key = self.phase if pinned or self.phase == FLIGHT else JOINTS
        if key != self.output_key:  # entering another output set: blend from where it is
            self.output_key, self.blend_pending = key, True
        h = self.outputs[key]
        y, y_d = h @ q[2:], h @ qd[2:]
        if self.blend_pending:
            self.blend_pending, self.blend = False, None
            r, r1, _ = self._reference(t)
            self.blend = (y - r, y_d - r1, g.blend_time)
            self.t_touchdown = t
        ref, ref_d, ref_dd = self._reference(t)
        cmd = ref_dd + self.kd * (ref_d - y_d) + self.kp * (ref - y)
        tau, _ = self.fast.output_computed_torque(q, qd, h, cmd, flight=not pinned)
        # the joint reference for logging: the output error mapped back to joints
        theta, _ = self.fast.joint_state(q, qd)
        joints_ref = theta + self.fast.output_to_joint(h, ref - y)
        ctrl = self.fast.joints_to_mujoco(tau, self.support)
        self.reference_mj = self.fast.joints_to_mujoco(joints_ref, self.support)
        return np.clip(ctrl, -self.limits, self.limits)
