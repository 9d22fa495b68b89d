"""Gains of the running tracker: one frozen table (``TrackerGains``) and each robot's values.

Units are in the field comments. The measurements behind each robot's values are in
docs/design.md, section 5 ("Tuning history").
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TrackerGains:
    """Gains of the tracker."""

    omega: float = 30.0  # rad/s, natural frequency of the output error dynamics
    zeta: float = 1.0  # damping ratio
    k_speed: float = 0.4  # rad of swing-leg touchdown angle per m/s of forward speed error
    k_speed_slow: float | None = None  # k_speed for a negative error (too slow); None: k_speed
    speed_band: float = 0.0  # m/s, k_speed_slow to k_speed smoothly across +-speed_band (0: a step)
    k_speed_near: float = 0.0  # rad per m/s, more gain for errors within about +-near_band
    near_band: float = 0.0  # m/s (0: none)
    k_flight_height: float = 1.0  # swing toe lowered per m of predicted COM height excess
    blend_time: float = 0.06  # s, touchdown blend from the measured output error to zero
    blend_slope: float = 0.0  # s of blend per s of stance reference skipped at touchdown
    late_reach_speed: float = 0.6  # m/s, the swing toe's descent after the nominal touchdown
    reach_leg: bool = False  # reach with the whole swing leg (toe straight down), not the knee
    early_extrapolate: bool = False  # stance time below 0 for an early touchdown
    late_fade: float = 0.0  # s, fade of the landing accelerations after a late touchdown (0: step)
    touchdown_force: float = 30.0  # N, normal force on the swing toe that marks touchdown
    touchdown_after: float = 0.25  # fraction of the flight before a touchdown is looked for
    pinned_force: float = 5.0  # N, normal force below which the support toe counts as free
    tap_touchdown: bool = False  # past the nominal touchdown, any swing-toe force is touchdown
    toe_servo: bool = False  # in flight, servo the swing toe's height to the reference's
    servo_from: float = 0.3  # fraction of the flight where the servo starts to fade in
    servo_to: float = 0.6  # fraction of the flight where it is fully in
    press: bool = False  # early in stance, press an unloaded support toe onto the floor
    press_window: float = 0.5  # fraction of the stance within which the press acts
    servo_omega: float | None = None  # rad/s, the toe height's error bandwidth; None: omega

    def __post_init__(self) -> None:
        if not 0.0 <= self.servo_from < self.servo_to <= 1.0:
            raise ValueError(
                f"servo_from, servo_to = {self.servo_from}, {self.servo_to}: need "
                "0 <= servo_from < servo_to <= 1 (fractions of the flight)"
            )
        for name in ("speed_band", "near_band", "k_speed_near"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} = {getattr(self, name)}: need {name} >= 0")
        if self.servo_omega is not None and self.servo_omega < self.omega:
            raise ValueError(
                f"servo_omega = {self.servo_omega}: need None or >= omega = {self.omega}"
            )
        if self.omega <= 0.0 or self.blend_time <= 0.0 or self.late_fade < 0.0:
            raise ValueError(
                f"omega = {self.omega}, blend_time = {self.blend_time}, late_fade = "
                f"{self.late_fade}: need omega > 0, blend_time > 0, late_fade >= 0"
            )


# Per-robot values (why each differs from the defaults: docs/design.md, section 5).
ROBOT_GAINS = {
    "I": TrackerGains(reach_leg=True, late_fade=0.02, early_extrapolate=True, toe_servo=True,
                      late_reach_speed=0.3, tap_touchdown=True, servo_omega=120.0, press=True,
                      k_speed=0.2, k_speed_slow=0.7, speed_band=0.03),
    "II": TrackerGains(toe_servo=True, servo_from=0.2, late_reach_speed=0.3, tap_touchdown=True,
                       k_speed_slow=0.25, k_speed_near=0.05, near_band=0.05, press=True,
                       blend_slope=0.5),
}
