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
- Contact is what the toe sensors say, with hysteresis (``TrackerGains.f_on``, ``f_off``:
  from body weight and the sensor's noise, ``controllers.gains``), never a test of the state
  against an assumed floor: touchdown when the swing toe's force exceeds f_on (after a
  quarter of the flight); the stance model is pinned at the measured toe while its force has
  not fallen below f_off; lift-off at the end of the stance reference, or once the toe has
  unloaded past mid-stance. Legs are relabelled at each touchdown and the stance reference is
  entered through a cubic blend from the measured output error. Past the nominal touchdown
  the flight reference goes on at its landing rates less the swing leg's shortening (the
  leg's length held, its angle turning on: a lower floor is met at the designed leg length),
  reached from the landing rates as exp(-omega t) at the outputs' bandwidth (no step).
- Ground force: in pinned stance the computed torque gives the force the floor must supply,
  affine in the commanded output accelerations; where it leaves the friction cone 0.5 or its
  normal part falls below ``f_min``, the accelerations take the least change (weighted by
  ``gains.CONE_PRIORITY``: the arms, then the swing leg give way first, the torso last) that
  puts it back on the cone (``kernels._cone_project``).
- Torque limits: where a commanded torque passes its actuator limit, the accelerations take
  the least change in the same weighted norm that brings every torque within its limit with
  the ground force still in the cone (``kernels._limit_project``, a small QP on the exact
  affine map of the torques; only on saturated steps), so the torque there is goes to the
  torso and the stance leg first instead of each joint being clipped on its own. Torques are
  then clipped to the limits (a re-solve that does not converge, the limits and the cone
  not all attainable, leaves the clip to decide).
- Stride to stride (event-based, after Raibert, "Legged robots that balance", MIT Press 1986,
  and HZD running, Chevallereau, Westervelt and Grizzle, IJRR 2005): at the flight apex the
  state x = [forward COM speed, COM apex height] and a speed integral set two inputs, the
  landing toe's forward placement (an angle of the landing leg) and a push-off extension of
  the next stance leg, u = u_ff - K [x - x_ref; z], K from a discrete LQR on the closed
  loop's own apex return map (``biped_mj.sim.eventgains``); u_ff enters linearly over the
  first ``TrackerGains.ramp_strides`` strides of a run (``kernels.event_inputs``: stepped in
  full at the first landings it halved Robot II's stance at 2 m/s and fell). In flight x is
  updated from the ballistic invariants every step, and the swing toe reaches down by the
  predicted excess of the COM height at the nominal touchdown, drawn up by no more than an
  acceptable height excursion below the closed loop's own steady cycle
  (``TrackerGains.reach_min``, measured with the event gains).

How each number is derived and what was measured: docs/design.md, section 5. The whole
per-step law is one numba kernel (``controllers.kernels.control_k``); ``RunningTracker``
builds its constants and state and wraps it for Python callers.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from biped_mj.gait.table import StrideTable
from biped_mj.robot.model import Biped
from controllers.fastpath import FastPath, FastTable
from controllers.gains import CONE_PRIORITY, TrackerGains, derive_gains
from controllers.kernels import (
    _CONE,
    _F_N,
    _F_T,
    _N_APEX,
    _N_EVENTS,
    _PHASE,
    _SAT,
    _SAT_FAIL,
    _SAT_SWEEPS,
    _STRIDE,
    _SUPPORT,
    _TAU,
    ANKLE_W,
    EVENT_NAMES,
    FLIGHT,
    HIP_S,
    HIP_W,
    KNEE_S,
    KNEE_W,
    LATE_SECANT_S,
    PUSH_FROM,
    STANCE,
    TrackerConsts,
    control_k,
    new_state,
)

Array = NDArray[np.float64]


def _one_sided(table: StrideTable) -> tuple[Array, Array, Array]:
    """The table's q, qd, qdd (n, 11) with the end samples' rates and accelerations one-sided:
    a gait with a designed impact has its velocity jump at the stride's ends, which the
    table's spline samples there as an acceleration spike (1e5 rad/s^2 on the collocated
    gaits); the reference takes the rates of the stance's start and the flight's end from the
    neighbouring samples instead (linear extrapolation of qd, qdd held)."""
    q, qd, qdd = table.q, table.qd.copy(), table.qdd.copy()
    for end, a, b in ((0, 1, 2), (-1, -2, -3)):
        qd[end] = 2.0 * qd[a] - qd[b]
        qdd[end] = qdd[a]
    return q, qd, qdd


class RunningTracker:
    """Tracks ``table`` on the MuJoCo robot; call ``control`` once per physics step.

    ``gains`` None: ``derive_gains`` of the table's timing, without event feedback (the
    closed loop of ``biped_mj.sim`` adds the event gains of the gait's return map)."""

    def __init__(
        self, model: Biped, table: StrideTable, limits: Array, gains: TrackerGains | None = None
    ) -> None:
        self.model = model
        self.table = table
        self.fast = FastPath(model)
        k_lo = int(round(table.stance / table.dtau))
        _, cv, _ = model.whole_body(table.q[k_lo], table.qd[k_lo])
        # the reference COM at touchdown by the kernel's own arithmetic (its flight prediction)
        c_td, _ = self.fast.com_state(table.q[-2], table.qd[-2])
        self.gains = gains or derive_gains(
            table.stance, table.stride - table.stance, model.total_mass * model.params.g,
            float(cv[0, 0]))
        g = self.gains
        a = model.joint_matrix[1:]  # (8, 9) joint angles from q1..q9
        self.outputs = {STANCE: a.copy(), FLIGHT: a.copy()}
        swaps = [(STANCE, HIP_S, 6), (FLIGHT, HIP_W, 3), (FLIGHT, HIP_S, 6)]
        for phase, row, col_q in swaps:
            # an absolute angle in place of a hip joint: -q7 (torso) or -q4 (swing leg), in
            # MuJoCo's pitch sign; in flight the trailing hip absorbs the angular momentum
            self.outputs[phase][row] = 0.0
            self.outputs[phase][row, col_q] = -1.0
        keys = (STANCE, FLIGHT)
        hs = [self.outputs[k] for k in keys]
        bases = [self.fast.output_basis(h) for h in hs]
        n_sec = max(int(round(LATE_SECANT_S / table.dtau)), 1)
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
                np.stack([x[:, 2:] @ h.T for x in _one_sided(table)]) for h in hs
            ])),
            y_late=np.ascontiguousarray(np.stack([self._late_rates(h, n_sec, k == FLIGHT)
                                                  for k, h in zip(keys, hs, strict=True)])),
            y_land=np.ascontiguousarray(np.stack([self._late_rates(h, n_sec, False)
                                                  for h in hs])),
            reach_dir=self._toe_direction(0.0, -1.0),
            place_dir=self._toe_direction(self._leg_length(table.q[-2]), 0.0),
            push_dir=self._push_direction(),
            limits=np.asarray(limits, dtype=float).copy(),
            h_ref_touchdown=float(c_td[1] - table.q[k_lo, 1]), reach_min=float(g.reach_min),
            g=float(model.params.g),
            stance=float(table.stance), stride=float(table.stride),
            kp=g.omega**2, kd=2.0 * g.zeta * g.omega, blend_time=float(g.blend_time),
            leg_grad=self._leg_gradient(), fn_ref=self._normal_force_ref(),
            mass=float(model.total_mass),
            f_on=float(g.f_on), f_off=float(g.f_off), min_flight=float(g.min_flight),
            mu=float(g.mu), f_min=float(g.f_min),
            cone_weight=1.0 / np.asarray(CONE_PRIORITY, dtype=float),
            x_ref=np.asarray(g.x_ref, dtype=float), u_ff=np.asarray(g.u_ff, dtype=float),
            u_ramp=np.array(g.u_ff, dtype=float),  # a copy (the probes set u_ff in place)
            ramp_strides=float(g.ramp_strides),
            k_event=np.ascontiguousarray(np.asarray(g.k_event, dtype=float)),
            u_min=np.asarray(g.u_min, dtype=float), u_max=np.asarray(g.u_max, dtype=float),
            v_target=float(g.v_target),
        )
        self.reset()

    def _late_rates(self, h: Array, n_sec: int, hold_leg: bool) -> Array:
        """(8,) output rates past the nominal touchdown: the table's landing rates (secant of
        its last ``n_sec`` samples), with ``hold_leg`` the part that changes the swing leg's
        length (hip to toe) taken out. The designed landing retracts the leg (Robot I: -1.0
        m/s of leg length, while the leg angle turns back at 1.75 rad/s): carried on past the
        nominal touchdown, a floor that is lower than the reference assumes is met on a leg
        shortened by 1 m/s for every second late and further back. Held, the leg meets it at
        its designed landing length, the leg angle still turning at its landing rate (the
        toe's ground-speed matching), and sooner (the toe falls with the body)."""
        tab = self.table
        rates = (tab.q[-2, 2:] - tab.q[-2 - n_sec, 2:]) @ h.T / (n_sec * tab.dtau)
        if not hold_leg:
            return rates
        q = tab.q[-2]
        hip, _, _ = self.model.point("hip", q[None])
        toe, _, _ = self.model.point("toe_w", q[None])
        unit = (toe[0] - hip[0]) / np.hypot(*(toe[0] - hip[0]))
        # the leg's length rate these output rates give at the landing pose (first order)
        l_rate = float(unit @ self._toe_jacobian() @ rates)
        return rates - l_rate * self._toe_direction(float(unit[0]), float(unit[1]))

    def _toe_jacobian(self) -> Array:
        """(2, 8) m per unit flight output: the swing toe's motion against the flight outputs
        at the landing pose, the trailing toe (the paper state's base) and its angle held; only
        the swing leg's outputs (its absolute thigh angle, knee, ankle) move it relative to
        the hip."""
        q = self.table.q[-2:-1]
        m9 = np.vstack([self.model.joint_matrix[:1], self.outputs[FLIGHT]])  # q[2:] -> [toe, y]
        jac = self.model.point_jacobian("toe_w", q)[0, :, 2:] @ np.linalg.inv(m9)[:, 1:]
        out = np.zeros((2, 8))
        cols = [HIP_W, KNEE_W, ANKLE_W]
        out[:, cols] = jac[:, cols]
        return out

    def _leg_gradient(self) -> Array:
        """(8,) m per unit stance output: the support leg's length (toe to hip) against the
        stance outputs at the reference's touchdown pose, the toe angle held (central
        differences of the model's kinematics, step 1e-6)."""
        q = self.table.q[0]
        m9 = np.vstack([self.model.joint_matrix[:1], self.outputs[STANCE]])
        inv = np.linalg.inv(m9)

        def length(x: Array) -> float:
            p, _, _ = self.model.point("hip", x[None])
            return float(np.hypot(*(p[0] - x[:2])))

        h, out = 1e-6, np.zeros(8)
        for j in range(8):
            qa, qb = q.copy(), q.copy()
            qa[2:] += h * inv[:, 1 + j]
            qb[2:] -= h * inv[:, 1 + j]
            out[j] = (length(qa) - length(qb)) / (2 * h)
        return out

    def _normal_force_ref(self) -> Array:
        """(k,) N: the reference's ground normal force over the stance samples, m (g + the
        whole-body COM's vertical acceleration) from the table's q, qd, qdd."""
        tab, m = self.table, self.model
        k = int(round(tab.stance / tab.dtau)) + 1
        q, qd, qdd = _one_sided(tab)  # the end samples without the impact's spike
        _, _, acc = m.com(q[:k], qd[:k], qdd[:k])
        ay = (m.masses[None, :] * acc[:, :, 1]).sum(axis=1) / m.masses.sum()
        return np.ascontiguousarray(m.total_mass * (m.params.g + ay))

    def _leg_length(self, q: Array) -> float:
        """m, swing hip to swing toe at paper state ``q`` (11,)."""
        p, _, _ = self.model.point("hip", q[None])
        t, _, _ = self.model.point("toe_w", q[None])
        return float(np.hypot(*(t[0] - p[0])))

    def _toe_direction(self, dx: float, dy: float) -> Array:
        """Flight output change (8,) that moves the swing toe by (``dx``, ``dy``) m at the
        landing pose (first order): the least-norm change of the swing leg's flight outputs
        (absolute thigh angle, knee, ankle)."""
        cols = [HIP_W, KNEE_W, ANKLE_W]
        out = np.zeros(8)
        out[cols] = np.linalg.pinv(self._toe_jacobian()[:, cols]) @ np.array([dx, dy])
        return out

    def _push_direction(self) -> Array:
        """Stance output change (8,) that lengthens the support leg (toe to hip) by 1 m through
        the support knee alone (Robot I's angle, Robot II's slide), first order, at the middle
        of the push-off window."""
        tab = self.table
        k = int(round((0.5 * (1.0 + PUSH_FROM)) * tab.stance / tab.dtau))
        q = tab.q[k]
        m9 = np.vstack([self.model.joint_matrix[:1], self.outputs[STANCE]])
        dq = np.linalg.inv(m9)[:, 1 + KNEE_S]  # q[2:] per unit knee output, toe angle held

        def length(x: Array) -> float:
            p, _, _ = self.model.point("hip", x[None])
            return float(np.hypot(*(p[0] - x[:2])))

        h = 1e-6
        qa, qb = q.copy(), q.copy()
        qa[2:] += h * dq
        qb[2:] -= h * dq
        slope = (length(qa) - length(qb)) / (2 * h)
        out = np.zeros(8)
        out[KNEE_S] = 1.0 / slope
        return out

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
    def event_inputs(self) -> Array:
        """(N_U,) this stride's event inputs: swing-leg touchdown angle offset (rad, + forward)
        and push-off extension of the stance leg (m)."""
        return self.state.u.copy()

    @property
    def apex_state(self) -> Array:
        """(N_X,) the event state at the last apex: forward COM speed (m/s), COM height above
        the last support toe (m)."""
        return self.state.x_apex.copy()

    @property
    def apexes(self) -> int:
        """Apexes passed since the start."""
        return int(self.state.si[_N_APEX])

    @property
    def ground_force(self) -> Array:
        """(2,) N: the ground force on the support toe that this step's stance torques ask of
        the floor (x forward, y up; zero in flight or unloaded)."""
        return self.state.sf[[_F_T, _F_N]].copy()

    @property
    def cone_projections(self) -> int:
        """Steps whose commanded accelerations were projected onto the friction cone."""
        return int(self.state.si[_CONE])

    @property
    def limit_projections(self) -> tuple[int, int, int]:
        """Steps whose commanded accelerations were re-solved within the torque limits,
        saturated steps where that did not converge (the torques clipped as commanded), and
        the most sweeps one re-solve took (``kernels._limit_project``)."""
        st = self.state.si
        return int(st[_SAT]), int(st[_SAT_FAIL]), int(st[_SAT_SWEEPS])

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
