"""Co-design of a knee spring and a running stride: the collocation of ``gait.collocation`` with
the spring's stiffness and rest as two more decision variables.

The spring (``params.KneeSprings``: the same parallel spring on both knees, tau_s =
-k (theta - rest) on the knee's joint coordinate, docs/design.md, section 3) enters the
equations of motion at every collocation point, and the NLP's joint torques ``tau`` are the
motors' (``Settings.springs``)::

    ID(Z q_r, Z v, Z a) = [F; A^T [0, tau + tau_s(q; k, rest)]]

so the cost E_abs = int sum_j |tau_j omega_j| dt (through the power slacks) and the torque
bounds are the motors'. Bounds on k and rest: ``springs.spring_bounds`` (stiffness from none to
the knee's actuator limit over a 0.4 rad / 8 cm stance deflection; rest over the knee range
widened to pre-loaded springs). ``Settings.springs`` = "codesign" frees both; a number fixes the
stiffness and leaves the rest free (the stiffness sweep).

A co-designed gait file records its spring (``springs.with_spring_record``: the top-level
``springs`` field), so loading it selects the robot's spring model (``springs.gait_params``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from biped_mj.gait.casadi_model import slave_matrix
from biped_mj.gait.collocation import (
    CollocationProblem,
    Settings,
    Stride,
    guess_from_stride,
    guess_from_trajectory,
    to_gait_spec,
)
from biped_mj.gait.spec import GaitSpec
from biped_mj.gait.springs import spring_bounds, with_spring_record
from biped_mj.params import KneeSprings, check_robot
from biped_mj.robot.model import JOINT_NAMES, Biped

CODESIGN = "codesign"


@dataclass
class SpringStride:
    """A solved stride and the knee spring it was solved with (``stride.tau``: the motors')."""

    stride: Stride
    springs: KneeSprings
    plain: Stride | None = None  # the stride without a spring it was started from, if any

    @property
    def stiffness(self) -> float:
        """N m/rad (Robot I) or N/m (Robot II)."""
        return self.springs.for_robot(self.stride.robot)[0]

    @property
    def rest(self) -> float:
        """rad (Robot I) or m (Robot II)."""
        return self.springs.for_robot(self.stride.robot)[1]


def stride_springs(problem: CollocationProblem, stride: Stride) -> KneeSprings:
    """The knee spring of ``stride``, solved by ``problem`` (none when it had no spring)."""
    if problem._i_spring is None:
        k, r = problem.cm.model.spring_stiffness, problem.cm.model.spring_rest
        return KneeSprings.of(problem.robot, k, r)
    sl_k, sl_r = problem._i_spring
    x = stride.x_opt * problem.scale
    return KneeSprings.of(problem.robot, float(x[sl_k][0]), float(x[sl_r][0]))


def optimize_springs(robot: str, start: str | Stride = "paper",
                     settings: Settings | None = None,
                     springs: str | float | None = CODESIGN) -> SpringStride:
    """Solve the stride of ``robot`` with a knee spring (``springs``: "codesign", a fixed
    stiffness with the rest free, or None for none) from ``start`` (a gait name or file, or a
    solved ``Stride`` of the same node counts, whose motion is then the guess and the first
    stage's tracked reference), as ``collocation.optimize_collocation`` does without one:
    fixed timing first, then (``settings.free_timing`` or ``free_speed``) warm from that
    stride with the spring still free. From a gait the stride without a spring is solved
    first and the sprung one started from it (a homotopy: spring from none)."""
    from biped_mj.gait.trajectory import load_trajectory

    check_robot(robot)
    t0 = time.perf_counter()
    plain = None
    settings = replace(settings or Settings(), springs=springs)
    fixed = replace(settings, free_timing=False, free_speed=False)
    pb = CollocationProblem(robot, fixed)
    if not isinstance(start, Stride) and springs is not None:
        # from a gait, through the stride without a spring: started from the gait itself the
        # spring's two extra directions made Robot I wander (500 iterations at tol 1e-6)
        pb_plain = CollocationProblem(robot, replace(fixed, springs=None))
        start = pb_plain.solve(guess_from_trajectory(pb_plain, load_trajectory(start, robot)))
        plain = start
    if isinstance(start, Stride):
        guess = replace(guess_from_stride(start, fixed.speed), stance=fixed.stance,
                        flight=fixed.flight)
    else:
        guess = guess_from_trajectory(pb, load_trajectory(start, robot))
    res = pb.solve(guess)
    if res.success and (settings.free_timing or settings.free_speed):
        warm_settings = settings
        if settings.free_timing:
            warm_settings = replace(settings, stance=res.stance, flight=res.flight)
        pb = CollocationProblem(robot, warm_settings)
        res = pb.solve(guess_from_stride(res, warm_settings.speed))
    res.seconds = time.perf_counter() - t0
    return SpringStride(res, stride_springs(pb, res), plain)


def spring_gait_spec(result: SpringStride, name: str = "collocated_springs") -> GaitSpec:
    """The gait file of a stride solved with a spring: ``collocation.to_gait_spec`` plus the
    spring's record (``springs``) and the motors' E_abs in ``cost``."""
    robot = result.stride.robot
    spec = to_gait_spec(result.stride, name=name)
    spec = with_spring_record(spec, robot, result.springs)
    cost = dict(spec.extra.get("cost", {}))
    cost["E_abs_J"] = result.stride.e_abs
    cost["E_abs_is"] = "the motors' (total joint torque minus the knee spring's)"
    spec.extra["cost"] = cost
    return spec


def stiffness_sweep(robot: str, stiffnesses: list[float], start: SpringStride | None = None,
                    plain: Stride | None = None,
                    settings: Settings | None = None) -> list[dict[str, Any]]:
    """E_abs of the motors against the knee spring's stiffness, the rest free, one or two
    solves per stiffness (``optimize_springs``), deterministic:

    - ``start`` (the co-designed optimum): by continuation, outward from its stiffness in
      both directions, each solve started from its converged neighbour's stride and rest;
    - ``plain`` (the stride without a spring): each solve started from it.

    With both, the lower converged E_abs is the record's (the problem has local minima: on
    Robot I at 2 m/s the continuation from the optimum's crouched gait and the start from the
    upright unsprung gait differ by up to 20 J per stride at low stiffness). Records, in
    ``stiffnesses`` order: ``stiffness``, ``rest``, ``e_abs_J_per_stride``, ``success``,
    ``status``, ``iterations``, ``seconds``, ``rest_on_bound`` (the rest at a bound of
    ``springs.spring_bounds``), ``start`` ("continuation" or "unsprung"), and
    ``e_abs_by_start`` (each start's E_abs, None where it did not converge)."""
    if start is None and plain is None:
        raise ValueError("stiffness_sweep needs a start: the co-designed stride, the unsprung "
                         "one, or both")
    (k_lo, k_hi), (r_lo, r_hi) = spring_bounds(robot)
    for k in stiffnesses:
        if not k_lo <= k <= k_hi:
            raise ValueError(f"stiffness {k!r} outside the co-design bounds [{k_lo:g}, "
                             f"{k_hi:g}] of Robot {robot}")
    settings = settings or Settings()

    def solve(k: float, begin: Stride, rest: float | None) -> SpringStride:
        st = settings if rest is None else replace(settings, spring_start=(k, rest))
        return optimize_springs(robot, begin, st, springs=float(k) if k > 0 else None)

    found: dict[float, dict[str, SpringStride]] = {k: {} for k in stiffnesses}
    if start is not None:
        k0 = start.stiffness
        for side in (sorted(k for k in stiffnesses if k >= k0),
                     sorted((k for k in stiffnesses if k < k0), reverse=True)):
            warm = start
            for k in side:
                res = solve(k, warm.stride, warm.rest)
                found[k]["continuation"] = res
                if res.stride.success:
                    warm = res
    if plain is not None:
        for k in stiffnesses:
            found[k]["unsprung"] = solve(k, plain, None)
    out = []
    for k in stiffnesses:
        runs = found[k]
        ok = {n: r for n, r in runs.items() if r.stride.success}
        name = min(ok or runs, key=lambda n: (ok or runs)[n].stride.e_abs)
        res = runs[name]
        rest = res.rest if k > 0 else float("nan")
        out.append({
            "stiffness": float(k), "rest": rest, "e_abs_J_per_stride": res.stride.e_abs,
            "success": res.stride.success, "status": res.stride.status,
            "iterations": res.stride.iterations, "seconds": res.stride.seconds,
            "rest_on_bound": bool(k > 0 and min(abs(rest - r_lo), abs(rest - r_hi)) < 1e-6),
            "start": name,
            "e_abs_by_start": {n: (r.stride.e_abs if r.stride.success else None)
                               for n, r in runs.items()},
        })
    return out


def stance_knee_range(result: SpringStride) -> tuple[float, float]:
    """The stance knee's joint coordinate over the stance points (min, max): rad or m."""
    st = result.stride
    theta = Biped(st.robot).joint_angles(st.q @ slave_matrix(st.robot).T)
    knee = theta[st.phase == 0, JOINT_NAMES.index("knee_s")]
    return float(np.min(knee)), float(np.max(knee))
