"""``biped-mj bench``: throughput of the project's code against MuJoCo, as ratios in one run.

Each benchmark is a function ``(quick: bool) -> list[BenchRow]`` listed in ``BENCHMARKS``;
``run_benchmarks`` runs them in order and prints one table. Timings are wall-clock on this
machine in this process, so only the ratio within a row means anything across machines.

Inverse dynamics: the analytic model (``model.Biped.generalized_forces``, vectorised over N
samples in one call) against a Python loop of ``mj_inverse`` on the same N states (set qpos,
qvel, qacc; call ``mj_inverse``; copy ``qfrc_inverse`` out), constraints disabled so both
compute the same rigid-body dynamics. Flight uses the free MJCF robot, stance the toe-pinned
variant (``pinned``). The coordinate maps (``bridge``, ``pinned.PinnedMap``) run before the
timing, and each row checks that both answers agree (largest relative error).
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
class BenchRow:
    """One measured comparison: ``ours`` and ``mujoco`` in ``unit`` (higher is faster)."""

    name: str
    ours: float
    mujoco: float
    unit: str
    note: str = ""
    max_rel_diff: float = float("nan")  # largest relative difference of the two answers

    @property
    def ratio(self) -> float:
        """How many times faster ours is than MuJoCo's (per sample or per step)."""
        return self.ours / self.mujoco


def _best_time(fn: Callable[[], object], repeats: int) -> float:
    """s, the fastest of ``repeats`` calls of ``fn`` (after one warm-up call)."""
    fn()
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return float(best)


def random_states(
    robot: str, n: int, seed: int, phase: str
) -> tuple[Array, Array, Array]:
    """Seeded q, qd, qdd (each (n, 11)): angles within +-1.2 rad, slides over their travel,
    rates N(0, 3 rad/s), accelerations N(0, 30 rad/s^2); stance zeroes the base rates."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-1.2, 1.2, (n, N_COORD))
    qd = rng.normal(0.0, 3.0, (n, N_COORD))
    qdd = rng.normal(0.0, 30.0, (n, N_COORD))
    if robot == "II":
        lo, hi = PARAMS.ranges.knee_slide
        for c in (col(3), col(5)):
            q[:, c] = rng.uniform(lo, hi, n)
            qd[:, c] = rng.normal(0.0, 1.0, n)
    if phase == "stance":
        qd[:, :2] = 0.0
        qdd[:, :2] = 0.0
    return q, qd, qdd


def mj_inverse_loop(
    m: mujoco.MjModel, qpos: Array, qvel: Array, qacc: Array
) -> Array:
    """qfrc_inverse (N, nv) of each state, one ``mj_inverse`` call per sample."""
    d = mujoco.MjData(m)
    out = np.empty((len(qpos), m.nv))
    for i in range(len(qpos)):
        d.qpos[:] = qpos[i]
        d.qvel[:] = qvel[i]
        d.qacc[:] = qacc[i]
        mujoco.mj_inverse(m, d)
        out[i] = d.qfrc_inverse
    return out


def bench_inverse_dynamics_case(robot: str, phase: str, n: int, repeats: int) -> BenchRow:
    """Analytic vs ``mj_inverse`` on ``n`` random states of ``robot`` in ``phase``."""
    biped = Biped(robot)
    q, qd, qdd = random_states(robot, n, seed=0, phase=phase)
    if phase == "flight":
        m = mujoco.MjModel.from_xml_string(robot_xml(robot))
        bridge = Bridge(biped)
        qpos, qvel, qacc = bridge.to_mujoco(q, qd, qdd, support=0)

        def to_paper(qfrc: Array) -> Array:
            return bridge.force_to_paper(qfrc, q, 0)

        cols = slice(0, N_COORD)
    else:
        m = pinned_model(robot)
        pmap = PinnedMap(robot)
        qpos, qvel, qacc = pmap.to_mujoco(q, qd, qdd)
        to_paper = pmap.force_to_paper
        cols = slice(2, N_COORD)
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT

    analytic = biped.generalized_forces(q, qd, qdd, phase)
    reference = to_paper(mj_inverse_loop(m, qpos, qvel, qacc))
    err = np.abs(analytic[:, cols] - reference).max(axis=1)
    rel = float((err / np.abs(reference).max(axis=1)).max())

    t_ours = _best_time(lambda: biped.generalized_forces(q, qd, qdd, phase), repeats)
    t_mj = _best_time(lambda: mj_inverse_loop(m, qpos, qvel, qacc), repeats)
    return BenchRow(
        name=f"inverse dynamics, robot {robot}, {phase}",
        ours=n / t_ours, mujoco=n / t_mj, unit="samples/s",
        note=f"N={n}, max rel. difference {rel:.1e}", max_rel_diff=rel,
    )


def bench_inverse_dynamics(quick: bool) -> list[BenchRow]:
    """Analytic inverse dynamics against ``mj_inverse``, both robots and phases."""
    n, repeats = (2_000, 3) if quick else (10_000, 7)
    return [
        bench_inverse_dynamics_case(robot, phase, n, repeats)
        for robot in ROBOTS
        for phase in ("stance", "flight")
    ]


# Every benchmark: (quick) -> rows. Add new ones (e.g. closed-loop stepping against a bare
# mj_step loop) as functions above and list them here; run_benchmarks prints them all.
BENCHMARKS: list[Callable[[bool], list[BenchRow]]] = [
    bench_inverse_dynamics,
]


def format_rows(rows: list[BenchRow]) -> str:
    """The rows as an aligned text table."""
    header = ("benchmark", "ours", "MuJoCo", "unit", "ratio", "note")
    lines = [
        (r.name, f"{r.ours:,.0f}", f"{r.mujoco:,.0f}", r.unit, f"{r.ratio:.1f}x", r.note)
        for r in rows
    ]
    width = [max(len(x[k]) for x in (header, *lines)) for k in range(len(header))]
    out = []
    for x in (header, tuple("-" * w for w in width), *lines):
        out.append("  ".join(c.ljust(w) for c, w in zip(x, width, strict=True)).rstrip())
    return "\n".join(out)


def run_benchmarks(quick: bool = False) -> list[BenchRow]:
    """Run every benchmark in ``BENCHMARKS``, print the table, and return the rows."""
    rows: list[BenchRow] = []
    for bench in BENCHMARKS:
        rows += bench(quick)
    print(format_rows(rows))
    print("ratio = ours / MuJoCo per sample, measured in this run (higher: ours is faster)")
    return rows
