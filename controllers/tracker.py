"""PD plus computed-torque tracking of a running gait, with hybrid-zero-dynamics phasing.

Model: the paper's analytic model (``biped_mj.robot.model``), which equals MuJoCo's rigid-body
dynamics to round-off (tests) and has its passive rows explicit: in stance the rotation about
the toe, in flight the centre of mass and the angular momentum.
``biped_mj.robot.underactuated`` solves for the joint torques that give the commanded output
accelerations while the passive coordinates follow physics.

- Outputs (8 linear combinations of q1..q9) differ by phase, in the manner of RABBIT and MABEL:
  in stance the relative joints with the torso's absolute angle in place of the stance hip; in
  flight the swing leg's absolute angle in place of the swing hip and the torso's in place of
  the trailing hip (the trailing leg absorbs an error of the conserved angular momentum).
- Commanded output acceleration: y_dd_ref + Kd (y_d_ref - y_d) + Kp (y_ref - y), a critically
  damped error of natural frequency ``TrackerGains.omega``.
- In stance the reference is indexed by the toe-to-hip angle psi (hybrid zero dynamics:
  Westervelt, Grizzle and Koditschek, IEEE TAC 2003; for running Chevallereau, Westervelt and
  Grizzle, IJRR 2005); in flight by the clock from lift-off.
- Events: lift-off at the end of the stance reference; touchdown when the swing toe's contact
  sensor carries ``touchdown_force``. Legs are relabelled at each touchdown and the stance
  reference is entered through a cubic blend from the measured output error.
- Stride to stride: the swing leg's touchdown angle shifts with the forward-velocity error at
  lift-off (after Raibert, "Legged robots that balance", MIT Press 1986), and the swing toe's
  target height with the ballistic prediction of the COM height; a swing-toe height servo and
  a press of an unloaded landing toe time the tangential landing (in the manner of
  operational-space control: Khatib, IEEE J. Robotics and Automation 3(1), 1987).

What each mechanism fixed, and the measurements behind each robot's gains: docs/design.md,
section 5. The whole per-step law is one numba kernel (``controllers.kernels.control_k``);
``RunningTracker`` builds its constants and state and wraps it for Python callers.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from biped_mj.gait.table import StrideTable
from biped_mj.params import PARAMS
from biped_mj.robot.model import Biped
from controllers.fastpath import (
    FastPath,
    FastTable,
    point_rel,
)
from controllers.gains import ROBOT_GAINS, TrackerGains
from controllers.kernels import (
    _N_EVENTS,
    _PHASE,
    _STRIDE,
    _SUPPORT,
    _TAU,
    ANKLE_W,
    EVENT_NAMES,
    FLIGHT,
    HIP_S,
    HIP_W,
    JOINTS,
    KNEE_W,
    STANCE,
    TrackerConsts,
    control_k,
    new_state,
)

Array = NDArray[np.float64]


class RunningTracker:
    """Tracks ``table`` on the MuJoCo robot; call ``control`` once per physics step."""

    def __init__(
        self, model: Biped, table: StrideTable, limits: Array, gains: TrackerGains | None = None
    ) -> None:
        self.model = model
        self.table = table
        self.fast = FastPath(model)
        self.gains = gains or ROBOT_GAINS[model.robot]
        g = self.gains
        w_toe = g.omega if g.servo_omega is None else g.servo_omega
        a = model.joint_matrix[1:]  # (8, 9) joint angles from q1..q9
        self.outputs = {STANCE: a.copy(), FLIGHT: a.copy()}
        swaps = [(STANCE, HIP_S, 6), (FLIGHT, HIP_W, 3), (FLIGHT, HIP_S, 6)]
        for phase, row, col_q in swaps:
            # an absolute angle in place of a hip joint: -q7 (torso) or -q4 (swing leg), in
            # MuJoCo's pitch sign; in flight the trailing hip absorbs the angular momentum
            self.outputs[phase][row] = 0.0
            self.outputs[phase][row, col_q] = -1.0
        self.outputs[JOINTS] = a
        keys = (STANCE, FLIGHT, JOINTS)
        hs = [self.outputs[k] for k in keys]
        bases = [self.fast.output_basis(h) for h in hs]
        k_lo = int(round(table.stance / table.dtau))
        c, cv, _ = model.whole_body(table.q[k_lo], table.qd[k_lo])
        reach_dir, toe_jac = self._reach_direction()
        press_dir, press_jac = self._press_direction()
        h_ref, hd_ref = np.zeros(len(table.q)), np.zeros(len(table.q))
        r_toe = PARAMS.contact.toe_radius  # the paper's toe point is the sphere's centre
        for i in range(len(table.q)):  # swing toe above the floor (the support toe's level)
            _, dy, _, dvy = point_rel(self.fast.data.toe_w_terms, table.q[i], table.qd[i], True)
            h_ref[i], hd_ref[i] = r_toe + table.q[i, 1] + dy, table.qd[i, 1] + dvy
        self.consts = TrackerConsts(
            dyn=self.fast.data,
            tab=FastTable(table).data,
            outputs=np.ascontiguousarray(np.stack(hs)),
            basis_p=np.ascontiguousarray(np.stack([b[0] for b in bases])),
            basis_n=np.ascontiguousarray(np.stack([b[1] for b in bases])),
            out_joint=np.ascontiguousarray(
                np.stack([self.fast.output_to_joint_matrix(h) for h in hs])
            ),
            y_ref=np.ascontiguousarray(np.stack([
                np.stack([x[:, 2:] @ h.T for x in (table.q, table.qd, table.qdd)]) for h in hs
            ])),
            reach_dir=reach_dir,
            press_dir=press_dir, press_jac=press_jac, press=g.press,
            limits=np.asarray(limits, dtype=float).copy(),
            v_ref_liftoff=np.ascontiguousarray(cv[0]),
            h_ref_liftoff=float(c[0, 1] - table.q[k_lo, 1]),
            stance=float(table.stance), stride=float(table.stride), psi0=float(table.psi[0]),
            kp=g.omega**2, kd=2.0 * g.zeta * g.omega,
            k_speed=g.k_speed,
            k_speed_slow=g.k_speed if g.k_speed_slow is None else g.k_speed_slow,
            speed_band=g.speed_band, k_speed_near=g.k_speed_near, near_band=g.near_band,
            k_flight_height=g.k_flight_height, blend_time=g.blend_time,
            blend_slope=g.blend_slope,
            late_reach_speed=g.late_reach_speed, late_fade=g.late_fade,
            touchdown_force=g.touchdown_force, touchdown_after=g.touchdown_after,
            press_window=g.press_window, pinned_force=g.pinned_force,
            early_extrapolate=g.early_extrapolate,
            h_ref=h_ref, hd_ref=hd_ref, toe_jac=toe_jac,
            toe_servo=g.toe_servo, tap_touchdown=g.tap_touchdown, toe_radius=r_toe,
            servo_from=g.servo_from, servo_to=g.servo_to,
            kp_toe=w_toe**2 - g.omega**2, kd_toe=2.0 * g.zeta * (w_toe - g.omega),
        )
        self.reset()

    def _reach_direction(self) -> tuple[Array, Array]:
        """Output change (8,) that lowers the swing toe by 1 m at the landing pose (first
        order), and the swing toe's height per unit change of each output (8,).

        The reach is through the swing knee alone (Robot I knee angle, Robot II slide), or with
        ``reach_leg`` the least-norm change of the swing leg's flight outputs (absolute leg
        angle, knee, ankle) that keeps the toe where it is horizontally."""
        q = self.table.q[-1:]
        m9 = np.vstack([self.model.joint_matrix[:1], self.outputs[FLIGHT]])  # q[2:] -> [toe, y]
        jac = self.model.point_jacobian("toe_w", q)[0, :, 2:] @ np.linalg.inv(m9)[:, 1:]
        return self._lowering(jac, [HIP_W, KNEE_W, ANKLE_W], KNEE_W)

    def _lowering(self, jac: Array, cols: list[int], knee: int) -> tuple[Array, Array]:
        """From a toe's (x, y) Jacobian (2, 8) in some output set: the output change (8,)
        that lowers the toe by 1 m through the knee row ``knee`` alone, or with ``reach_leg``
        the least-norm change of the rows ``cols`` that keeps the toe where it is
        horizontally; and the toe's height per unit change of the rows ``cols`` (8,)."""
        height = np.zeros(8)
        height[cols] = jac[1, cols]
        out = np.zeros(8)
        if not self.gains.reach_leg:
            out[knee] = -1.0 / height[knee]
        else:
            out[cols] = np.linalg.pinv(jac[:, cols]) @ np.array([0.0, -1.0])
        return out, height

    def _press_direction(self) -> tuple[Array, Array]:
        """Relative-joint change (8,) that lowers the support toe by 1 m below the hip at the
        touchdown pose (first order, torso angle held), and the toe's height per unit change of
        each relative joint (8,). The change is the support knee's alone (Robot II's slide) or,
        with ``reach_leg``, the least-norm change of ankle, knee and hip that keeps the toe
        where it is horizontally, as for the swing leg's reach."""
        q = self.table.q[:1]
        m9 = np.vstack([self.outputs[STANCE][HIP_S], self.outputs[JOINTS]])  # torso, joints
        jac = -self.model.point_jacobian("hip", q)[0, :, 2:] @ np.linalg.inv(m9)[:, 1:]
        return self._lowering(jac, [0, 1, HIP_S], 1)  # ankle_s, knee_s, hip_s

    def reset(self, support: int = 0, t: float = 0.0) -> None:
        """Start in stance on leg ``support`` (0 left, 1 right) at time ``t``."""
        self.state = new_state(support, t)

    def ensure_event_room(self, room: int = 16) -> None:
        """Grow the event log so that ``room`` more events fit."""
        st = self.state
        n = int(st.si[_N_EVENTS])
        if n + room > st.ev_kind.size:
            cap = 2 * (n + room)
            kind, ev_t = np.zeros(cap, dtype=np.int64), np.zeros(cap)
            kind[:n], ev_t[:n] = st.ev_kind[:n], st.ev_t[:n]
            self.state = st._replace(ev_kind=kind, ev_t=ev_t)

    # ------------------------------------------------------------------ state queries
    @property
    def phase(self) -> int:
        """STANCE (0) or FLIGHT (1)."""
        return int(self.state.si[_PHASE])

    @property
    def support(self) -> int:
        """Support leg: 0 left, 1 right."""
        return int(self.state.si[_SUPPORT])

    @property
    def stride(self) -> int:
        """Touchdowns since the start."""
        return int(self.state.si[_STRIDE])

    @stride.setter
    def stride(self, value: int) -> None:
        self.state.si[_STRIDE] = value

    @property
    def tau(self) -> float:
        """s, reference time within the stride."""
        return float(self.state.sf[_TAU])

    @property
    def correction(self) -> Array:
        """(8,) the current flight correction of the outputs."""
        return self.state.correction.copy()

    @property
    def reference_mj(self) -> Array:
        """(8,) rad or m, last joint reference in MuJoCo joint order."""
        return self.state.reference_mj.copy()

    @property
    def events(self) -> list[tuple[str, float]]:
        """[(name, t)]: start, lift-offs and touchdowns in order."""
        st = self.state
        n = int(st.si[_N_EVENTS])
        return [(EVENT_NAMES[int(k)], float(t)) for k, t in zip(st.ev_kind[:n], st.ev_t[:n],
                                                                 strict=True)]

    # -------------------------------------------------------------------- control
    def control(self, t: float, qpos: Array, qvel: Array, toe_force: Array) -> Array:
        """Actuator commands (8,) in MuJoCo actuator order for the state at time ``t``.

        ``toe_force`` (2,): normal force of the floor on the left and right toe (N), from the
        contact sensors.
        """
        self.ensure_event_room()
        ctrl = np.empty(8)
        control_k(self.consts, self.state, float(t), np.asarray(qpos, dtype=float),
                  np.asarray(qvel, dtype=float), np.asarray(toe_force, dtype=float), ctrl)
        return ctrl
