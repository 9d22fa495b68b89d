"""A speed family of collocated running gaits, by continuation in speed.

``solve_family(robot, speeds)`` solves the stride of ``biped_mj.gait.collocation`` with free
timing (cost per metre, human-like timing bounds ``Settings.stance_range``,
``Settings.flight_range``) at every speed of ``speeds``: first at the speed nearest the start
gait's (from that gait, ``optimize_collocation``), then outwards in both directions, each
speed warm from the last speed that converged on its side (``solve_warm``: IPOPT from the
neighbour's primal-dual point; if that fails, the two-stage solve tracking the neighbour's
motion). A speed that fails in both is recorded as failed, with the constraint row its last
iterate violates most, and the next speed starts again from the last success.

Each record (``FamilyRecord``) has the speed (m/s), status, E_abs per stride (J), the cost of
transport E_abs / (M g d) (d the stride length, one stance plus one flight), the peak normal
force in body weights, stance and flight times (s; which of them sit on a bound), the solve
time (s, building and solving) and the iterations.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace

import numpy as np

from biped_mj.gait.collocation import Settings, Stride, optimize_collocation, solve_warm
from biped_mj.params import PARAMS, check_robot
from biped_mj.robot.model import Biped

TIMING_TOL = 1e-4  # s: a duration this close to its bound counts as on it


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
        warm_from=warm_from, how=how,
    )


def solve_family(
    robot: str, speeds: Sequence[float], start: str = "paper",
    settings: Settings | None = None,
    progress: Callable[[FamilyRecord], None] | None = None,
) -> tuple[list[FamilyRecord], dict[float, Stride]]:
    """The family of ``robot`` over ``speeds`` (see the module docstring): the records in
    ascending speed, and the converged strides by speed. ``progress`` is called with each
    record as it is solved."""
    check_robot(robot)
    base = replace(settings or Settings(), free_timing=True, free_speed=False)
    speeds = sorted(float(v) for v in speeds)
    first = int(np.argmin([abs(v - base.speed) for v in speeds]))
    records: dict[float, FamilyRecord] = {}
    strides: dict[float, Stride] = {}

    def done(rec: FamilyRecord) -> None:
        records[rec.speed_mps] = rec
        if progress is not None:
            progress(rec)

    v0 = speeds[first]
    st0 = replace(base, speed=v0)
    res = optimize_collocation(robot, start, st0)
    done(_record(res, st0, None, "from the start gait", res.seconds))
    if not res.success:
        return [records[v] for v in speeds if v in records], strides
    strides[v0] = res
    for side in (speeds[first + 1:], speeds[:first][::-1]):
        last = res
        for v in side:
            st = replace(base, speed=v)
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
