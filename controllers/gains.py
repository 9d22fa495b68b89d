"""Gains of the running tracker (``TrackerGains``), each derived from a stated design
requirement and the gait being tracked (``derive_gains``), none picked per gait.

Output error dynamics (critically damped PD of natural frequency omega):

- settling: after a touchdown the output error e(t) = (1 + omega t) exp(-omega t) e0 shall fall
  to ``SETTLE_LEVEL`` within ``SETTLE_FRACTION`` of the stance, so that the landing transient
  is over before mid-stance, where the stance does its work: omega >= x_s / (f T_s) with
  (1 + x_s) exp(-x_s) = SETTLE_LEVEL (x_s = 4.74 for 5 %);
- delay: the loop's dead time tau_d (one physics step of sensing plus up to ``DELAY_MAX_S`` of
  sensing delay) adds a phase lag omega tau_d at the bandwidth; it shall stay below
  ``LAG_MAX_RAD`` so that the damping stays near the designed one: omega <= LAG_MAX / tau_d.

omega is the settling bound, capped by the delay bound. The touchdown blend (from the measured
output error to the reference) lasts the same settling time, plus the stance reference time a
late touchdown skipped (``controllers.kernels``).

Contact (the sensors' normal force, with hysteresis): a toe is loaded above ``f_on`` and
unloaded below ``f_off``: f_on = max(``TOUCH_FRACTION_BW`` m g, ``NOISE_SIGMAS_ON`` sigma_F),
f_off = max(``RELEASE_FRACTION_BW`` m g, ``NOISE_SIGMAS_OFF`` sigma_F), sigma_F the toe force
sensor's noise (``TOE_FORCE_NOISE_N``), so that noise alone crosses neither (a 6-sigma
excursion: about 1e-9 per step) and the loads that matter (a fraction of body weight) cross
both. In stance the torques keep the predicted normal force above f_on (``f_min``) and the
tangential force within ``FRICTION_MU`` of it: the hysteresis band f_on - f_off (12.7 N) is
the margin for the model's error in that prediction (at f_min = f_off the projected force sat
on the release threshold itself, where a few N of error release the toe; both robots then fell
after +10 N s at lift-off + 20 ms on every seed of the baseline sweep, and survive it at
f_on).

The stride-to-stride (event) gains ``k_event``, ``x_ref``, ``u_ff`` come from the linearised
return map of the closed loop (``biped_mj.sim.eventgains``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from biped_mj.params import PARAMS
from controllers.kernels import N_U, N_X

SETTLE_LEVEL = 0.05  # output error left after the settling time, fraction of the initial
SETTLE_FRACTION = 0.25  # settling time, fraction of the stance
LAG_MAX_RAD = 0.2  # rad, the most phase lag the loop's dead time may add at the bandwidth
STEP_S = PARAMS.contact.timestep  # s, the physics (and control) step: one step of sensing lag
DELAY_MAX_S = 2e-3  # s, the sensing delay the tracker is designed to tolerate
TOE_FORCE_NOISE_N = 2.0  # N, std of a toe force sensor's noise (a load cell's; design value)
TOUCH_FRACTION_BW = 0.03  # touchdown threshold, fraction of body weight
RELEASE_FRACTION_BW = 0.01  # release threshold, fraction of body weight
NOISE_SIGMAS_ON, NOISE_SIGMAS_OFF = 6.0, 3.0  # thresholds' margins over the force noise
# friction cone of the stance torques: the gaits' own, gait.optimize.Bounds().mu (not imported:
# the optimiser stays out of the kernels' import closure; tests/test_tracker.py holds them equal)
FRICTION_MU = 0.5
MIN_FLIGHT_FRACTION = 0.25  # fraction of the flight before a touchdown is looked for
# strides over which a run's steady event feed-forward u_ff enters from none: the stride
# controller's own time scale, the speed integral's horizon (``INTEGRAL_STRIDES`` of
# ``biped_mj.sim.eventgains``, which this layer cannot import; tests/test_tracker.py holds the
# two equal)
FF_RAMP_STRIDES = 4.0
# the cone projection's priorities (weight 1 / priority per stance output, JOINT_NAMES rows
# with the torso in place of the stance hip): the torso first, then the stance leg, then the
# swing leg, the arms last
CONE_PRIORITY = (10.0, 10.0, 100.0, 1.0, 1.0, 1.0, 0.1, 0.1)


def settle_x(level: float = SETTLE_LEVEL) -> float:
    """x with (1 + x) exp(-x) = ``level`` (Newton from 5)."""
    if not 0.0 < level < 1.0:
        raise ValueError(f"settle level {level!r}: allowed 0 < level < 1")
    x = 5.0
    for _ in range(50):
        f = (1 + x) * math.exp(-x) - level
        x -= f / (-x * math.exp(-x))
    return x


@dataclass(frozen=True)
class TrackerGains:
    """Gains of the tracker (units in the comments). ``derive_gains`` computes them."""

    omega: float  # rad/s, natural frequency of the output error dynamics
    zeta: float = 1.0  # damping ratio
    blend_time: float = 0.067  # s, touchdown blend from the measured output error to zero
    f_on: float = 19.1  # N, toe force that loads a toe
    f_off: float = 6.4  # N, toe force below which a loaded toe is unloaded
    min_flight: float = 0.05  # s, flight before a touchdown is looked for
    mu: float = FRICTION_MU
    f_min: float = 19.1  # N, least predicted normal force in stance (f_on)
    k_event: tuple[tuple[float, ...], ...] = field(
        default_factory=lambda: tuple((0.0,) * (N_X + 1) for _ in range(N_U)))
    x_ref: tuple[float, ...] = (0.0,) * N_X  # apex state regulated to (m/s, m)
    u_ff: tuple[float, ...] = (0.0,) * N_U  # event inputs at the operating point (rad, m)
    u_min: tuple[float, ...] = (-0.15, -0.03)  # rad, m: lower bounds of the event inputs
    u_max: tuple[float, ...] = (0.15, 0.03)  # rad, m: upper bounds of the event inputs
    v_target: float = 2.0  # m/s
    ramp_strides: float = FF_RAMP_STRIDES  # strides since the start over which u_ff enters
    reach_min: float = -math.inf  # m, least reach of the swing toe (predicted COM height
    #                                excess at the nominal touchdown; the event-gain procedure
    #                                sets it from the steady cycle's; -inf: no bound)

    def __post_init__(self) -> None:
        if not (self.omega > 0.0 and self.zeta > 0.0 and self.blend_time > 0.0):
            raise ValueError(
                f"omega = {self.omega}, zeta = {self.zeta}, blend_time = {self.blend_time}: "
                "need omega > 0, zeta > 0, blend_time > 0"
            )
        if not 0.0 <= self.f_off < self.f_on:
            raise ValueError(f"f_on = {self.f_on}, f_off = {self.f_off}: need 0 <= f_off < f_on")
        if not self.mu > 0.0:
            raise ValueError(f"mu = {self.mu}: need mu > 0")
        if not self.f_min > 0.0:  # the cone rows' bound and tolerance scale in the kernels
            raise ValueError(f"f_min = {self.f_min}: need f_min > 0 (N)")
        if not self.ramp_strides >= 0.0:
            raise ValueError(f"ramp_strides = {self.ramp_strides!r}: need >= 0 (0: no ramp)")
        if np.shape(self.k_event) != (N_U, N_X + 1) or len(self.x_ref) != N_X or (
                len(self.u_ff) != N_U or len(self.u_max) != N_U or len(self.u_min) != N_U):
            raise ValueError(
                f"k_event {np.shape(self.k_event)}, x_ref {len(self.x_ref)}, u_ff "
                f"{len(self.u_ff)}, u_max {len(self.u_max)}: need ({N_U}, {N_X + 1}), {N_X}, "
                f"{N_U}, {N_U}"
            )

    def scaled(self, **factors: float) -> TrackerGains:
        """These gains with some multiplied (``omega=1.3``; ``k_event=0.7`` scales the whole
        event gain matrix): for sensitivity checks."""
        kw: dict[str, object] = {}
        for name, f in factors.items():
            v = getattr(self, name)
            kw[name] = tuple(tuple(f * x for x in row) for row in v) if name == "k_event" else (
                f * v)
        return TrackerGains(**{**self.__dict__, **kw})


def derive_gains(stance: float, flight: float, body_weight: float, speed: float,
                 delay_max: float = DELAY_MAX_S) -> TrackerGains:
    """The output and contact gains of a gait of ``stance`` and ``flight`` (s) for a robot of
    ``body_weight`` (N) at ``speed`` (m/s), from the requirements above; no event feedback."""
    for name, v in (("stance", stance), ("flight", flight), ("body_weight", body_weight)):
        if not v > 0.0:
            raise ValueError(f"{name} = {v!r}: need > 0")
    x_s = settle_x()
    omega = min(x_s / (SETTLE_FRACTION * stance), LAG_MAX_RAD / (STEP_S + delay_max))
    f_on = max(TOUCH_FRACTION_BW * body_weight, NOISE_SIGMAS_ON * TOE_FORCE_NOISE_N)
    f_off = max(RELEASE_FRACTION_BW * body_weight, NOISE_SIGMAS_OFF * TOE_FORCE_NOISE_N)
    return TrackerGains(omega=omega, blend_time=x_s / omega, f_on=f_on, f_off=f_off,
                        min_flight=MIN_FLIGHT_FRACTION * flight, f_min=f_on, v_target=speed)
