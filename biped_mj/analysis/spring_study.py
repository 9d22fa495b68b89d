"""The knee-spring study at the paper's speed and timing (2 m/s, stance 0.267 s, flight 0.2 s):
for each robot the co-designed spring and stride (``gait.codesign.optimize_springs`` from the
``paper`` gait), the motors' E_abs against stiffness (``stiffness_sweep`` by continuation from
the optimum, rest free), and where the energy goes (``energy_breakdown``) on the shipped
collocated and consistent gaits and on the co-designed gait with and without its spring.

Files written into a directory (``biped-mj gait springs --out DIR``):

- ``springs.json``: per robot the optimum (stiffness, rest, E_abs by the optimiser's Simpson
  sum and by ``analyze``'s pipeline on the gait file), the co-design bounds, the sweep records
  (without wall-clock times) and the breakdowns (``EnergyBreakdown.to_json``);
- ``codesigned_i.json``, ``codesigned_ii.json``: the co-designed gait files (they record their
  spring, so loading them selects the spring model: ``gait.springs.gait_params``);
- ``springs_sweep.png`` (``spring_figures.spring_sweep_figure``), ``breakdown.md`` (the tables).

``recorded_study`` is the cheap part (seconds, against about 4 minutes per robot for the
co-design and the sweep): the co-design and the sweep as ``RECORD`` holds them (the study that
produced the built-in ``springs_<r>.json`` gaits), the breakdowns computed again on the
built-in gaits, into the same files (no ``codesigned_<r>.json``: the built-in gaits are those).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from biped_mj.analysis.energy_breakdown import energy_breakdown
from biped_mj.analysis.spring_figures import spring_sweep_figure
from biped_mj.gait.codesign import optimize_springs, spring_gait_spec, stance_knee_range
from biped_mj.gait.collocation import Settings
from biped_mj.gait.spec import GAIT_DIR, gait_path, save_gait
from biped_mj.gait.springs import spring_bounds
from biped_mj.io import atomic_write_text, read_json, write_json
from biped_mj.params import ROBOTS, check_robot, with_springs

# stiffnesses of the sweep: N m/rad (Robot I), N/m (Robot II), from none to the bound
SWEEP_STIFFNESS = {
    "I": (0.0, 100.0, 200.0, 300.0, 400.0, 600.0, 800.0, 1000.0),
    "II": (0.0, 2500.0, 5000.0, 7500.0, 10000.0, 12500.0, 15000.0, 20000.0, 30000.0, 50000.0),
}
BREAKDOWN_GAITS = ("collocated", "consistent")  # the shipped gaits, priced without springs
# the study's record (``springs.json`` of ``spring_study`` on both robots) that the built-in
# springs_<r>.json gaits come from: ``recorded_study`` reads its co-design and sweep
RECORD = GAIT_DIR / "springs_study.json"


def codesigned_file(robot: str) -> str:
    """File name of ``robot``'s co-designed gait in the study's directory."""
    return f"codesigned_{check_robot(robot).lower()}.json"


def spring_study(out_dir: Path, robots: Sequence[str] = ROBOTS, settings: Settings | None = None,
                 progress: Callable[[str], None] = print,
                 stiffnesses: dict[str, Sequence[float]] | None = None) -> dict[str, Any]:
    """Run the study for ``robots`` into the existing directory ``out_dir`` (module docstring);
    returns what ``springs.json`` holds."""
    from biped_mj.gait.codesign import stiffness_sweep

    stiffnesses = stiffnesses or SWEEP_STIFFNESS
    out_dir = Path(out_dir)
    result: dict[str, Any] = {"speed_mps": (settings or Settings()).speed, "robots": {}}
    tables: list[str] = []
    for robot in robots:
        check_robot(robot)
        opt = optimize_springs(robot, "paper", settings)
        if not opt.stride.success:
            raise ValueError(f"robot {robot}: the co-design did not converge "
                             f"({opt.stride.status}); nothing written")
        path = save_gait(spring_gait_spec(opt), out_dir / codesigned_file(robot))
        progress(f"robot {robot}: co-designed spring {opt.stiffness:.4g}, rest {opt.rest:.4g}: "
                 f"E_abs {opt.stride.e_abs:.1f} J per stride ({opt.stride.seconds:.0f} s)")
        sweep = stiffness_sweep(robot, list(stiffnesses[robot]), opt, opt.plain, settings)
        for rec in sweep:
            progress(f"robot {robot}: stiffness {rec['stiffness']:g}: E_abs "
                     f"{rec['e_abs_J_per_stride']:.1f} J ({rec['status']})")
        breakdowns = _breakdowns(robot, str(path), tables)
        (k_lo, k_hi), (r_lo, r_hi) = spring_bounds(robot)
        knee = stance_knee_range(opt)
        result["robots"][robot] = {
            "optimum": {
                "stiffness": opt.stiffness, "rest": opt.rest,
                "units": ["N m/rad", "rad"] if robot == "I" else ["N/m", "m"],
                "e_abs_J_per_stride": opt.stride.e_abs,
                "e_abs_gait_file_J_per_stride": breakdowns["codesigned"].e_abs,
                "stiffness_on_bound": bool(opt.stiffness >= k_hi * (1 - 1e-6)),
                "stance_knee_range": list(knee),
                "iterations": opt.stride.iterations, "status": opt.stride.status,
                "gait_file": path.name,
            },
            "bounds": {"stiffness": [k_lo, k_hi], "rest": [r_lo, r_hi]},
            # the records without their wall-clock times: the file repeats byte for byte
            "sweep": [{k: v for k, v in rec.items() if k != "seconds"} for rec in sweep],
            "breakdown": {k: b.to_json() for k, b in breakdowns.items()},
        }
    _write(out_dir, result, tables)
    return result


def _breakdowns(robot: str, codesigned: str, tables: list[str]) -> dict[str, Any]:
    """The breakdowns of the shipped gaits (``BREAKDOWN_GAITS``) and of the gait file
    ``codesigned`` with and without its spring; their tables appended to ``tables``."""
    breakdowns = {g: energy_breakdown(robot, g) for g in BREAKDOWN_GAITS}
    breakdowns["codesigned"] = energy_breakdown(robot, codesigned)
    breakdowns["codesigned_without_spring"] = energy_breakdown(
        robot, codesigned, params=with_springs("none"))
    for name, b in breakdowns.items():
        b.gait = name
        tables.append(b.table())
    return breakdowns


def recorded_study(out_dir: Path, record: Path = RECORD,
                   robots: Sequence[str] = ROBOTS) -> dict[str, Any]:
    """The cheap part of the study (module docstring) into the existing directory ``out_dir``:
    ``record``'s co-design and sweep, the breakdowns computed again with the built-in
    ``springs`` gait as the co-designed one; returns what ``springs.json`` holds (the same
    fields as ``spring_study``'s, the optimum's ``e_abs_gait_file_J_per_stride`` recomputed)."""
    rec = read_json(Path(record), "the spring study's record")
    result: dict[str, Any] = {"speed_mps": rec["speed_mps"], "robots": {},
                              "source": f"co-design and sweep from {Path(record).name}"}
    tables: list[str] = []
    for robot in robots:
        check_robot(robot)
        if robot not in rec["robots"]:
            raise ValueError(f"robot {robot!r} is not in {str(record)!r}; allowed: "
                             f"{', '.join(rec['robots'])}")
        r = rec["robots"][robot]
        breakdowns = _breakdowns(robot, str(gait_path("springs", robot)), tables)
        optimum = {**r["optimum"], "gait_file": gait_path("springs", robot).name,
                   "e_abs_gait_file_J_per_stride": breakdowns["codesigned"].e_abs}
        result["robots"][robot] = {
            "optimum": optimum, "bounds": r["bounds"], "sweep": r["sweep"],
            "breakdown": {k: b.to_json() for k, b in breakdowns.items()},
        }
    _write(out_dir, result, tables)
    return result


def _write(out_dir: Path, result: dict[str, Any], tables: list[str]) -> None:
    """springs.json, breakdown.md and springs_sweep.png of ``result`` into ``out_dir``."""
    write_json(out_dir / "springs.json", result)
    atomic_write_text(out_dir / "breakdown.md", "\n\n".join(tables) + "\n")
    rr = result["robots"]
    spring_sweep_figure({r: rr[r]["sweep"] for r in rr},
                        {r: rr[r]["optimum"] for r in rr}, out_dir / "springs_sweep.png",
                        speed=result["speed_mps"],
                        stiffness_max={r: rr[r]["bounds"]["stiffness"][1] for r in rr})
