"""``biped-mj bench``: throughput of the analytic model against MuJoCo, as ratios in one run.

Each benchmark is a function ``(quick) -> list[Row]`` listed in ``BENCHMARKS``; ``run_benchmarks``
runs them in order and prints one table. Both sides of a ratio run in the same process on the
same samples, one right after the other, each timed as the best of a few repeats (the best is
the least disturbed by whatever else the machine is doing), so the ratio is meaningful on any
machine even where the absolute numbers are not.

Benchmarks are not tests: nothing here asserts a time. Each benchmark also reports how far its
two results are apart, so a fast wrong answer would show.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from biped_mj.bridge import Bridge
from biped_mj.mjcf import robot_xml
from biped_mj.model import N_COORD, Biped, col
from biped_mj.params import PARAMS, ROBOTS
from biped_mj.pinned import PinnedMap, pinned_model

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Row:
    """One benchmark result: ``ours`` against ``reference`` on ``samples`` samples."""

    name: str
    samples: int
    ours_s: float  # s, best wall time of the analytic (vectorised) side
    reference_s: float  # s, best wall time of the MuJoCo side
    max_rel_diff: float  # largest per-sample difference relative to that sample's scale

    @property
    def ratio(self) -> float:
        """Speed-up per sample: reference time / our time (> 1 means ours is faster)."""
        return self.reference_s / self.ours_s


def best_time(fn: Callable[[], object], repeats: int) -> float:
    """s, the least wall time of ``repeats`` calls of ``fn`` (after one untimed warm-up call)."""
    fn()
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return float(best)


def random_states(robot: str, n: int, seed: int, phase: str) -> tuple[Array, Array, Array]:
    """Seeded random q, qd, qdd (each (n, 11)): angles within +-1.2 rad, rates of a few rad/s,
    Robot II's slides over their travel; stance zeroes the base rates."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.2, 1.2, (n, N_COORD))
    qd = rng.normal(0.0, 3.0, (n, N_COORD))  # rad/s (m/s for the base)
    qdd = rng.normal(0.0, 30.0, (n, N_COORD))  # rad/s^2
    if robot == "II":
        lo, hi = PARAMS.ranges.knee_slide
        for c in (col(3), col(5)):
            q[:, c] = rng.uniform(lo, hi, n)  # m
            qd[:, c] = rng.normal(0.0, 1.0, n)  # m/s
            qdd[:, c] = rng.normal(0.0, 10.0, n)  # m/s^2
    if phase == "stance":
        qd[:, :2] = 0.0
        qdd[:, :2] = 0.0
    return q, qd, qdd


def _mj_inverse_loop(
    model: mujoco.MjModel, qpos: Array, qvel: Array, qacc: Array
) -> Array:
    """qfrc_inverse (N, nv) of every sample: set qpos, qvel, qacc, call ``mj_inverse``."""
    data = mujoco.MjData(model)
    out = np.empty((len(qpos), model.nv))
    for i in range(len(qpos)):
        data.qpos[:] = qpos[i]
        data.qvel[:] = qvel[i]
        data.qacc[:] = qacc[i]
        mujoco.mj_inverse(model, data)
        out[i] = data.qfrc_inverse
    return out


def _rel_diff(a: Array, b: Array) -> float:
    scale = np.abs(b).max(axis=1)
    return float((np.abs(a - b).max(axis=1) / scale).max())


def bench_inverse_dynamics(robot: str, phase: str, n: int, repeats: int) -> Row:
    """Analytic ``generalized_forces`` on n samples at once against a loop of ``mj_inverse``.

    Flight uses the free MJCF robot through the bridge (left leg in support), stance the
    toe-pinned variant; constraints are disabled so MuJoCo computes the same smooth dynamics.
    Only the dynamics are timed: the coordinate maps are applied outside the timed calls.
    """
    biped = Biped(robot)
    q, qd, qdd = random_states(robot, n, seed=1000 + n, phase=phase)
    if phase == "flight":
        model = mujoco.MjModel.from_xml_string(robot_xml(robot))
        bridge = Bridge(biped)
        qpos, qvel, qacc = bridge.to_mujoco(q, qd, qdd, support=0)

        def to_paper(qfrc: Array) -> Array:
            return bridge.force_to_paper(qfrc, q, support=0)
    else:
        model = pinned_model(robot)
        pin = PinnedMap(robot)
        qpos, qvel, qacc = pin.to_mujoco(q, qd, qdd)

        def to_paper(qfrc: Array) -> Array:
            return pin.force_to_paper(qfrc)
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT

    ours = biped.generalized_forces(q, qd, qdd, phase)
    theirs = to_paper(_mj_inverse_loop(model, qpos, qvel, qacc))
    cols = slice(0, N_COORD) if phase == "flight" else slice(col(1), N_COORD)
    diff = _rel_diff(ours[:, cols], theirs)
    t_ours = best_time(lambda: biped.generalized_forces(q, qd, qdd, phase), repeats)
    t_ref = best_time(lambda: _mj_inverse_loop(model, qpos, qvel, qacc), repeats)
    return Row(f"inverse dynamics, robot {robot}, {phase}", n, t_ours, t_ref, diff)


def inverse_dynamics_benchmarks(quick: bool) -> list[Row]:
    """``bench_inverse_dynamics`` for both robots and both phases."""
    n, repeats = (2_000, 3) if quick else (10_000, 5)
    return [
        bench_inverse_dynamics(robot, phase, n, repeats)
        for robot in ROBOTS
        for phase in ("flight", "stance")
    ]


# The benchmarks ``run_benchmarks`` runs, in order. A new benchmark (for example closed-loop
# stepping: controller + mj_step per sample against a reference loop) is one more function
# ``(quick: bool) -> list[Row]`` appended here.
BENCHMARKS: list[Callable[[bool], list[Row]]] = [
    inverse_dynamics_benchmarks,
]


def format_rows(rows: list[Row]) -> str:
    """The results as a fixed-width table, one line per row."""
    head = (
        f"{'benchmark':<36} {'samples':>8} {'ours /s':>12} {'MuJoCo /s':>12} "
        f"{'ratio':>7} {'max rel diff':>13}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r.name:<36} {r.samples:>8d} {r.samples / r.ours_s:>12.4g} "
            f"{r.samples / r.reference_s:>12.4g} {r.ratio:>6.1f}x {r.max_rel_diff:>13.2e}"
        )
    return "\n".join(lines)


def run_benchmarks(quick: bool = False) -> list[Row]:
    """Run every benchmark in ``BENCHMARKS``, print the table and return the rows.

    Throughputs are samples per second; ratio is per-sample speed-up of ours over MuJoCo.
    """
    rows: list[Row] = []
    for bench in BENCHMARKS:
        rows.extend(bench(quick))
    print(format_rows(rows))
    print(
        "ours: the analytic model (biped_mj.model), vectorised over all samples at once; "
        "MuJoCo: a Python loop of mj_inverse (set qpos, qvel, qacc; constraints disabled). "
        "Best of several repeats, same process."
    )
    return rows
