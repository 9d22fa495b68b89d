"""PD plus computed torque tracking of a running gait, with hybrid-zero-dynamics phasing.

Model: the paper's analytic model (``biped_mj.model``), not MuJoCo's mass matrix. It equals
MuJoCo's rigid-body dynamics to round-off (tests), and in its paper coordinates the one thing
an actuator cannot do, turn the body about the toe (stance) or move the COM and the angular
momentum (flight), is a row of the equations: ``biped_mj.underactuated.computed_torque`` solves
for the joint torques that give the commanded joint accelerations while the passive coordinates
follow physics. MuJoCo's own mass matrix would need the contact's constraint Jacobian as well.

Method:
- Outputs are the 8 relative joint coordinates theta; the commanded acceleration is
  theta_dd_ref + Kd (theta_d_ref - theta_d) + Kp (theta_ref - theta), a critically damped
  second-order error with natural frequency ``omega``.
- In stance the reference is indexed not by the clock but by the phase variable psi, the angle
  of the toe -> hip line (hybrid zero dynamics: Westervelt, Grizzle and Koditschek, IEEE TAC
  2003; for running Chevallereau, Westervelt and Grizzle, IJRR 2005), so the controller never
  fights the passive rotation about the toe. In flight the reference runs on the clock from
  lift-off (the motion is ballistic whatever the joints do).
- Phases switch on events: lift-off when the stance phase variable reaches the end of stance,
  touchdown when the swing toe's contact appears (contact sensing, not the clock). Legs are
  relabelled at each touchdown.
- Stride-to-stride stabilisation, in the spirit of Raibert's foot placement (Raibert, "Legged
  robots that balance", MIT Press 1986): during each flight the swing hip's touchdown angle is
  shifted in proportion to the error of the forward COM velocity at lift-off, blended in with a
  smoothstep, and the swing knee likewise with the vertical velocity error.

Torques are clipped to the actuator limits of ``biped_mj.params.Actuation`` (the MJCF's
ctrlrange).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from biped_mj.bridge import Bridge
from biped_mj.model import Biped
from biped_mj.reference import StrideTable, hip_angle
from biped_mj.underactuated import computed_torque

Array = NDArray[np.float64]

STANCE, FLIGHT = 0, 1


@dataclass(frozen=True)
class TrackerGains:
    """Gains of the tracker (documented in the README)."""

    omega: float = 30.0  # rad/s, natural frequency of the joint error dynamics
    zeta: float = 1.0  # damping ratio
    k_speed: float = 0.15  # rad of swing-hip touchdown angle per m/s of forward speed error
    k_height: float = 0.0  # rad (or m) of swing-knee change per m/s of vertical speed error
    liftoff_margin: float = 0.0  # s, lift off this early in stance time tau


class RunningTracker:
    """Tracks ``table`` on the MuJoCo robot; call ``control`` once per physics step."""

    def __init__(
        self, model: Biped, table: StrideTable, limits: Array, gains: TrackerGains | None = None
    ) -> None:
        self.model = model
        self.bridge = Bridge(model)
        self.table = table
        self.gains = gains or TrackerGains()
        self.limits = np.asarray(limits, dtype=float)  # (8,) MuJoCo actuator order
        self.kp = self.gains.omega**2
        self.kd = 2.0 * self.gains.zeta * self.gains.omega
        _, cv, _ = model.whole_body(table.q, table.qd)
        self.v_liftoff_ref = cv[int(round(table.stance / table.dtau))]  # (2,) m/s
        self.reset()

    def reset(self, support: int = 0, t: float = 0.0) -> None:
        """Start in stance on leg ``support`` (0 left, 1 right) at time ``t``."""
        self.phase = STANCE
        self.support = support
        self.stride = 0
        self.t_liftoff = t
        self.tau = 0.0
        self.correction = np.zeros(8)
        self.reference_mj = np.zeros(8)  # last joint reference, MuJoCo joint order
        self.events: list[tuple[str, float]] = [("touchdown", t)]

    # --------------------------------------------------------------------- events
    def _update_phase(self, t: float, q: Array, qd: Array, touch: Array) -> None:
        if self.phase == STANCE:
            if self.tau >= self.table.stance - self.gains.liftoff_margin:
                self.phase = FLIGHT
                self.t_liftoff = t
                _, cv, _ = self.model.whole_body(q, qd)
                err = cv[0] - self.v_liftoff_ref
                self.correction = np.zeros(8)
                self.correction[3] = -self.gains.k_speed * err[0]  # swing hip (q7 - q4)
                self.correction[4] = self.gains.k_height * err[1]
                self.events.append(("liftoff", t))
        elif touch[1 - self.support] and t - self.t_liftoff > 0.25 * (
            self.table.stride - self.table.stance
        ):
            self.phase = STANCE
            self.support = 1 - self.support
            self.stride += 1
            self.tau = 0.0
            self.correction = np.zeros(8)
            self.events.append(("touchdown", t))

    def paper_state(self, qpos: Array, qvel: Array) -> tuple[Array, Array]:
        """Paper q, qd (11,) of the current labelling (stance: toe rates set to zero)."""
        q, qd, _ = self.bridge.from_mujoco(qpos, qvel, None, self.support)
        q, qd = q[0], qd[0]
        if self.phase == STANCE:
            qd = qd.copy()
            qd[:2] = 0.0
        return q, qd

    def control(self, t: float, qpos: Array, qvel: Array, touch: Array) -> Array:
        """Actuator commands (8,) in MuJoCo actuator order for the state at time ``t``.

        ``touch`` (2,) bool: contact of the left and right toe with the floor.
        """
        q, qd = self.paper_state(qpos, qvel)
        tab = self.table
        if self.phase == STANCE:
            psi, psid = hip_angle(self.model, q, qd)
            self.tau = tab.tau_of_psi(float(psi[0]))
            tau_rate = float(psid[0]) / tab.dpsi_dtau(self.tau)
        else:
            self.tau = tab.stance + (t - self.t_liftoff)
            tau_rate = 1.0
        self._update_phase(t, q, qd, touch)
        if self.phase == FLIGHT and self.tau < tab.stance:
            self.tau, tau_rate = tab.stance, 1.0
        q, qd = self.paper_state(qpos, qvel)
        ref, ref_d, ref_dd = tab.lookup(self.tau)
        if self.phase == FLIGHT:
            s = min(max((self.tau - tab.stance) / (tab.stride - tab.stance), 0.0), 1.0)
            ref = ref + self.correction * (3 * s**2 - 2 * s**3)
        if self.tau > tab.stride:  # late touchdown: hold the landing pose
            ref_d, ref_dd, tau_rate = np.zeros(8), np.zeros(8), 0.0
        theta = self.model.joint_angles(q)[0]
        theta_d = qd[2:] @ self.model.joint_matrix[1:].T
        cmd = (
            ref_dd * tau_rate**2
            + self.kd * (ref_d * tau_rate - theta_d)
            + self.kp * (ref - theta)
        )
        tau, _, _ = computed_torque(self.model, q, qd, cmd, self.phase == FLIGHT)
        both = self.bridge.joints_to_mujoco(np.vstack([tau[0], ref]), self.support)
        ctrl, self.reference_mj = both[0], both[1]
        return np.clip(ctrl, -self.limits, self.limits)
