"""A speed family of collocated running gaits, by continuation in speed.

``solve_family(robot, speeds)`` solves the stride of ``biped_mj.gait.collocation`` with free
timing (cost per metre) at every speed of ``speeds``, the stance and flight times bounded at
each speed by a band around human running's (``timing_bounds``: ``HUMAN_TIMING_BAND`` about
``human_timing(v)``, from the published numbers ``HUMAN_CONTACT_S`` and
``HUMAN_SUPPORT_FORCE``), so that the bounds, and a solution on them, move smoothly with
speed (one fixed range over 1.5-4.5 m/s, 0.15-0.35 s stance and 0.05-0.25 s flight, left the
optimum on the flight's lower bound and let it switch branch between neighbours: Robot I
stance 0.277 -> 0.166 s between 2.50 and 2.75 m/s). First at the speed nearest the start
gait's (from that gait, ``optimize_collocation``), then outwards in both directions, each
speed warm from the last speed that converged on its side (``solve_warm``: IPOPT from the
neighbour's primal-dual point; if that fails, the two-stage solve tracking the neighbour's
motion). A speed that fails in both is recorded as failed, with the constraint row its last
iterate violates most, and the next speed starts again from the last success.

Each record (``FamilyRecord``) has the speed (m/s), status, E_abs per stride (J), the cost of
transport E_abs / (M g d) (d the stride length, one stance plus one flight), the peak normal
force in body weights, stance and flight times (s; which of them sit on a bound) and their
bounds at that speed, the solve time (s, building and solving) and the iterations.

Human timing (``HUMAN_CONTACT_S``, ``HUMAN_SUPPORT_FORCE``; only numbers the sources state):

- contact time: 170-212 ms (right foot) and 177-220 ms (left foot) over 3.5-5.4 m/s, six elite
  distance runners (P. W. Kong and H. de Heer, "Anthropometric, gait and strength
  characteristics of Kenyan distance runners", J. Sports Sci. Med. 7 (2008) 499-504). Contact
  time falls with speed (the same paper; M. Brughelli, J. Cronin and A. Chaouachi, J.
  Strength Cond. Res. 25 (2011) 933-939), so the longer times are the 3.5 m/s ends. The
  human curve is the power law through the two feet's mean at both ends, t_c = 0.2160 s
  (v / 3.5 m/s)^-0.505; below 3.5 m/s (to 1.5 m/s) it is an extrapolation.
- flight from the stance-averaged vertical force: F_avg / (M g) = 1.27 + 0.105 v (v in m/s;
  athletic men, P. G. Weyand and J. A. Davis, "Running performance has a structural basis",
  J. Exp. Biol. 208 (2005) 2625-2631, Fig. 1B). In steady level running the vertical impulse
  of one step is the body weight's over the step, F_avg t_c = M g (t_c + t_f), so
  t_f = t_c (F_avg / (M g) - 1).

The band, +-20 % of the human value (``HUMAN_TIMING_BAND``), is a choice: wide enough for
the spread between runners at one speed (Kong & de Heer's two feet alone differ by 3-4 %,
elite against recreational runners more) and for the extrapolation below 3.5 m/s, narrow
enough to be human-like at each speed (at 2 m/s stance 0.229-0.344 s, flight 0.110-0.165 s,
where one range for all speeds allowed 0.15-0.35 and 0.05-0.25 s). The human curve changes
by at most 7.5 % between neighbouring family speeds (1.50 -> 1.75 m/s, the power law's
exponent), so a solution on a bound moves by that much. With +-25 % Robot I's stance fell
21 % between 2.25 and 2.50 m/s (from inside the band onto its lower bound); with +-20 % the
largest step of either robot is 16 % (README, "Gaits by direct collocation").
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace

import numpy as np

from biped_mj.gait.collocation import Settings, Stride, optimize_collocation, solve_warm
from biped_mj.params import PARAMS, check_robot
from biped_mj.robot.model import Biped

TIMING_TOL = 1e-4  # s: a duration this close to its bound counts as on it

# (speed m/s, right foot s, left foot s): contact time at both ends of 3.5-5.4 m/s, Kong & de
# Heer 2008 (module docstring)
HUMAN_CONTACT_S = ((3.5, 0.212, 0.220), (5.4, 0.170, 0.177))
# (a, b): stance-averaged vertical force / body weight = a + b v, v in m/s, athletic men,
# Weyand & Davis 2005 Fig. 1B (module docstring)
HUMAN_SUPPORT_FORCE = (1.27, 0.105)
HUMAN_TIMING_BAND = 0.20  # the bounds: (1 -+ 0.20) x the human stance and flight (docstring)


def human_timing(speed: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Human running's contact (stance) and aerial (flight) times (s) at ``speed`` (m/s,
    scalar or array): the power law through ``HUMAN_CONTACT_S`` (both feet's mean) and
    t_f = t_c (F_avg / (M g) - 1) with ``HUMAN_SUPPORT_FORCE`` (module docstring)."""
    v = np.asarray(speed, dtype=float)
    if not np.all(np.isfinite(v) & (v > 0)):
        raise ValueError(f"speed {speed!r}; allowed: finite speeds > 0 m/s")
    (v0, r0, l0), (v1, r1, l1) = HUMAN_CONTACT_S
    t0, t1 = (r0 + l0) / 2.0, (r1 + l1) / 2.0
    exponent = np.log(t1 / t0) / np.log(v1 / v0)  # -0.505
    stance = t0 * (v / v0) ** exponent
    a, b = HUMAN_SUPPORT_FORCE
    return stance, stance * (a + b * v - 1.0)


def timing_bounds(speed: float, band: float = HUMAN_TIMING_BAND
                  ) -> tuple[tuple[float, float], tuple[float, float]]:
    """((stance lo, hi), (flight lo, hi)) s at ``speed`` (m/s): (1 - band, 1 + band) times
    ``human_timing(speed)``; ``band`` in (0, 1)."""
    if not (np.isfinite(band) and 0.0 < band < 1.0):
        raise ValueError(f"band = {band!r}; allowed: a fraction in (0, 1)")
    stance, flight = (float(x) for x in human_timing(speed))
    return ((stance * (1.0 - band), stance * (1.0 + band)),
            (flight * (1.0 - band), flight * (1.0 + band)))


@dataclass
class FamilyRecord:
    """One speed of the family (see the module docstring); ``warm_from``: the speed whose
    solution started it (None: the start gait)."""

    speed_mps: float
    success: bool
    status: str
    e_abs_J_per_stride: float
    cost_of_transport: float
    peak_fn_bw: float
    stance_s: float
    flight_s: float
    stride_length_m: float
    solve_s: float
    iterations: int
    constraint_violation: float
    worst_constraint: str
    on_bounds: list[str]
    stance_range_s: list[float]  # [lo, hi], this speed's bounds
    flight_range_s: list[float]
    warm_from: float | None
    how: str  # "from the start gait", "warm (primal-dual)", "warm (two-stage)"

    def to_json(self) -> dict:
        return asdict(self)


def parse_speeds(text: str) -> list[float]:
    """``"a:b:step"`` (both ends included when they fall on the grid) or ``"v1,v2,..."`` ->
    speeds (m/s), ascending; a one-line ValueError otherwise."""
    try:
        if ":" in text:
            a, b, step = (float(x) for x in text.split(":"))
            if not (step > 0 and b >= a):
                raise ValueError
            n = int(np.floor((b - a) / step + 1e-9))
            speeds = [round(a + k * step, 6) for k in range(n + 1)]
        else:
            speeds = sorted(float(x) for x in text.split(","))
    except ValueError:
        raise ValueError(f"--speeds {text!r}; allowed: START:STOP:STEP (m/s, STEP > 0) or a "
                         "comma-separated list") from None
    if not speeds or any(not (np.isfinite(v) and 0.3 <= v <= 8.0) for v in speeds):
        raise ValueError(f"--speeds {text!r}: every speed must be in 0.3..8 m/s")
    return speeds


def _record(stride: Stride, settings: Settings, warm_from: float | None, how: str,
            seconds: float) -> FamilyRecord:
    model = Biped(stride.robot)
    weight = model.total_mass * PARAMS.g
    stance = stride.phase == 0
    on = []
    for name, value, (lo, hi) in (("stance", stride.stance, settings.stance_range),
                                  ("flight", stride.flight, settings.flight_range)):
        if value <= lo + TIMING_TOL:
            on.append(f"{name} at its lower bound {lo:g} s")
        elif value >= hi - TIMING_TOL:
            on.append(f"{name} at its upper bound {hi:g} s")
    return FamilyRecord(
        speed_mps=float(settings.speed), success=bool(stride.success), status=stride.status,
        e_abs_J_per_stride=float(stride.e_abs),
        cost_of_transport=float(stride.e_abs / (weight * stride.length)),
        peak_fn_bw=float(stride.force[stance, 1].max() / weight),
        stance_s=float(stride.stance), flight_s=float(stride.flight),
        stride_length_m=float(stride.length), solve_s=float(seconds),
        iterations=int(stride.iterations), constraint_violation=float(stride.constraint_violation),
        worst_constraint=stride.worst_constraint if not stride.success else "", on_bounds=on,
        stance_range_s=[float(x) for x in settings.stance_range],
        flight_range_s=[float(x) for x in settings.flight_range],
        warm_from=warm_from, how=how,
    )


def solve_family(
    robot: str, speeds: Sequence[float], start: str = "paper",
    settings: Settings | None = None,
    progress: Callable[[FamilyRecord], None] | None = None,
    bounds: Callable[[float], tuple[tuple[float, float], tuple[float, float]]] | None
    = timing_bounds,
) -> tuple[list[FamilyRecord], dict[float, Stride]]:
    """The family of ``robot`` over ``speeds`` (see the module docstring): the records in
    ascending speed, and the converged strides by speed. ``progress`` is called with each
    record as it is solved. ``bounds``: speed (m/s) -> ((stance lo, hi), (flight lo, hi)) s,
    each speed's timing bounds (default ``timing_bounds``, the human band); None: the
    settings' own ``stance_range`` and ``flight_range`` at every speed. The two do not mix:
    with ``bounds`` given every speed's ranges are ``bounds(v)``, so ``settings`` must leave
    ``stance_range`` and ``flight_range`` at ``Settings``' defaults (other ranges, which
    ``bounds`` would replace, are a one-line ``ValueError``: pass ``bounds=None`` to use
    them). The start gait's
    fixed-timing solve runs at the settings' timing (the paper's 0.267 / 0.2 s by default,
    whose flight lies above the human band at 2 m/s: IPOPT starts the free timing inside its
    bounds). Clipping that timing into the band first (0.267 / 0.165 s) made the fixed-timing
    solve of the coarse test family (8 + 6 intervals, Robot II) stop at its iteration
    limit."""
    check_robot(robot)
    base = replace(settings or Settings(), free_timing=True, free_speed=False)
    if bounds is not None:
        default = Settings()
        for name in ("stance_range", "flight_range"):
            given, own = tuple(getattr(base, name)), tuple(getattr(default, name))
            if given != own:
                raise ValueError(f"settings.{name} = {given!r} would be replaced by the "
                                 f"per-speed bounds; allowed: the default {own!r} with "
                                 "bounds, or bounds=None to use the settings' ranges")

    def at(v: float) -> Settings:
        if bounds is None:
            return replace(base, speed=v)
        stance_range, flight_range = bounds(v)
        return replace(base, speed=v, stance_range=tuple(stance_range),
                       flight_range=tuple(flight_range))

    speeds = sorted(float(v) for v in speeds)
    first = int(np.argmin([abs(v - base.speed) for v in speeds]))
    records: dict[float, FamilyRecord] = {}
    strides: dict[float, Stride] = {}

    def done(rec: FamilyRecord) -> None:
        records[rec.speed_mps] = rec
        if progress is not None:
            progress(rec)

    v0 = speeds[first]
    st0 = at(v0)
    res = optimize_collocation(robot, start, st0)
    done(_record(res, st0, None, "from the start gait", res.seconds))
    if not res.success:
        return [records[v] for v in speeds if v in records], strides
    strides[v0] = res
    for side in (speeds[first + 1:], speeds[:first][::-1]):
        last = res
        for v in side:
            st = at(v)
            out = solve_warm(robot, last, st, duals=True)
            seconds, how = out.seconds, "warm (primal-dual)"
            if not out.success:
                retry = solve_warm(robot, last, st, duals=False)
                seconds += retry.seconds
                if retry.success or retry.constraint_violation < out.constraint_violation:
                    out, how = retry, "warm (two-stage)"
            done(_record(out, st, last.speed, how, seconds))
            if out.success:
                strides[v] = out
                last = out
    return [records[v] for v in speeds], strides
