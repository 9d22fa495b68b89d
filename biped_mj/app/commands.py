"""One function per ``biped-mj`` subcommand: validate the arguments, call the library, write
the outputs atomically, print one line. ``biped_mj.app.cli`` parses the command line into
these calls; a notebook can call them (or, better, the library functions they call) directly.

Every argument is checked before any work starts (and before the slow imports), so bad input
costs nothing and leaves nothing behind. An output directory is replaced whole
(``biped_mj.io.atomic_dir``: new, empty, or an earlier output of the same command only).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from biped_mj.gait.spec import TRACKED_GAIT
from biped_mj.io import (
    atomic_dir,
    atomic_write_text,
    check_output_dir,
    check_writable_file,
    inside,
    no_mujoco_log_file,
    read_json,
    write_json,
    write_npz,
)
from biped_mj.params import check_robot
from biped_mj.sim.rules import START_RATE_NOISE, Push
from biped_mj.sim.scenario import Scenario

STRIDES_MAX = 10_000  # strides of one run: about 80 min simulated, minutes of wall time
SEED_MAX = 2**32 - 1  # seeds allowed: 0..SEED_MAX (numpy's default_rng takes more; 32 bits
# are plenty, and a range that every tool can store keeps a summary's seed reproducible)
SEED_HELP = (
    f"seed of the start's joint-rate perturbation (N(0, {START_RATE_NOISE:g} rad/s) per joint; "
    "see sim.rules.START_RATE_NOISE)"
)

no_mujoco_log_file()  # MuJoCo's warnings go to the console and into SimulationError only


def check_strides(strides: object, what: str = "--strides", least: int = 1) -> int:
    """``strides`` if it is an integer in ``least``..``STRIDES_MAX``, else a one-line
    ValueError."""
    if isinstance(strides, bool) or not isinstance(strides, int | np.integer) or not (
        least <= strides <= STRIDES_MAX
    ):
        raise ValueError(f"{what} {strides!r} is not allowed; allowed: an integer in "
                         f"{least}..{STRIDES_MAX}")
    return int(strides)


def check_seed(seed: object) -> int:
    """``seed`` if it is an integer in 0..``SEED_MAX``, else a one-line ValueError."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not (
        0 <= seed <= SEED_MAX
    ):
        raise ValueError(f"--seed {seed!r} is not allowed; allowed: an integer in 0..{SEED_MAX}"
                         " (2**32 - 1)")
    return int(seed)


def parse_push(text: str | None, strides: int | None = None) -> Push | None:
    """Parse ``stride=K,impulse_x=P[,impulse_z=P]``; one-line ValueError when malformed, when a
    key repeats, or when K is not a stride of the run (0..``strides`` - 1, when given)."""
    if text is None:
        return None
    allowed = "stride=K,impulse_x=P[,impulse_z=P] with K a non-negative integer, P in N s"
    fields: dict[str, str] = {}
    for part in text.split(","):
        key, sep, value = part.partition("=")
        if not sep or key.strip() not in ("stride", "impulse_x", "impulse_z"):
            raise ValueError(f"malformed --push {text!r}: expected {allowed}")
        if key.strip() in fields:
            raise ValueError(f"malformed --push {text!r}: {key.strip()} given twice; expected "
                             f"{allowed}, each key once")
        fields[key.strip()] = value.strip()
    if "stride" not in fields or "impulse_x" not in fields:
        raise ValueError(f"malformed --push {text!r}: expected {allowed}")
    try:
        stride = int(fields["stride"])
        ix = float(fields["impulse_x"])
        iz = float(fields.get("impulse_z", "0"))
    except ValueError:
        raise ValueError(f"malformed --push {text!r}: expected {allowed}") from None
    if stride < 0 or not np.isfinite([ix, iz]).all():
        raise ValueError(f"malformed --push {text!r}: expected {allowed}")
    if strides is not None and stride >= strides:
        raise ValueError(f"--push {text!r}: stride {stride} is never reached in a run of "
                         f"{strides} strides; allowed: stride=0..{strides - 1}")
    return Push(stride, ix, iz)


def check_video(video: str | os.PathLike[str] | None,
                out: str | os.PathLike[str]) -> Path | None:
    """Check ``--video`` before any work: a file name ending in .mp4, either inside ``out``
    (returned relative to it: it is written into the new ``out`` before that is put in place)
    or in an existing writable directory elsewhere (returns None)."""
    from biped_mj.analysis.render import check_video_path

    if video is None:
        return None
    text = os.fspath(video)
    p = Path(text)
    if not text.strip() or p.suffix.lower() != ".mp4":
        raise ValueError(f"--video {text!r} is not allowed; allowed: a file name ending in "
                         ".mp4 (e.g. run.mp4)")
    if os.path.realpath(p) == os.path.realpath(out) or inside(out, p) is not None:
        raise ValueError(f"--video {text!r} is --out or above it; allowed: a file inside "
                         "--out or elsewhere")
    rel = inside(p, out)
    if rel is None:
        check_video_path(p)
    return rel


def analyze_cmd(robot: str, gait: str, out: str | os.PathLike[str], figures: bool) -> Path:
    """``biped-mj analyze``: write ``reference.npz`` and ``summary.json`` (and, with
    ``figures``, the robot's figures) into ``out`` (replacing an earlier ``analyze`` output
    there); nothing changes there on failure."""
    check_robot(robot)
    check_output_dir(out, "analyze")
    from biped_mj.analysis.inverse_dynamics import analyze
    from biped_mj.analysis.paper_figures import robot_figures

    ref, summary = analyze(robot, gait)
    with atomic_dir(out, "analyze") as tmp:
        write_npz(tmp / "reference.npz", **ref)
        write_json(tmp / "summary.json", summary)
        if figures:
            robot_figures(ref, summary, tmp)
    print(
        f"Robot {robot}, gait {summary['gait']}: E_abs {summary['energy_abs_J_per_stride']:.1f} "
        f"J/stride, E_pos {summary['energy_pos_J_per_stride']:.1f}, "
        f"E_net {summary['energy_net_J_per_stride']:.1f}; NGRF peak "
        f"{summary['ngrf_peak_N']:.0f} N ({summary['ngrf_peak_body_weights']:.2f} body weights); "
        f"toe moment max {summary['toe_moment_max_Nm']:.1f} N m -> {out}"
    )
    return Path(out)


def report_cmd(out: str | os.PathLike[str] = "REPRODUCTION.md") -> Path:
    """``biped-mj report``: write the report to the file ``out``, the only file written
    (checked before the analyses run)."""
    path = check_writable_file(out, "--out")
    from biped_mj.analysis.report import write_report

    written = write_report(path)
    print(f"wrote {written}")
    return written


def optimize_cmd(
    robot: str, start: str, out: str | os.PathLike[str], quick: bool = False,
    overwrite_builtin: bool = False, method: str = "collocation", speed: float | None = None,
    stance: float | None = None, flight: float | None = None, free_timing: bool = False,
    touchdown_speed: float | None = None, springs: bool = False, cost: str | None = None,
) -> Path:
    """``biped-mj gait optimize``: write a physically consistent gait of ``robot`` to the
    .json file ``out`` (atomically). ``method``: "collocation" (default; ``cost`` "energy",
    the default, or "tracking": ``collocation.COSTS``) or "shooting" (the older shape-knot
    optimiser, ``gait.optimize``). ``springs`` (collocation, energy cost): the knee spring's
    stiffness and rest co-designed with the stride (``gait.codesign``); the file records the
    spring. ``quick`` (tests): shooting, 3 iterations; collocation, ``QUICK_INTERVALS``.

    The package's built-in gaits (``gait.spec.GAIT_DIR``) are data that every run uses: an
    ``out`` inside that directory is refused unless ``overwrite_builtin`` (the maintainers'
    way to regenerate the shipped gait)."""
    from biped_mj.gait.spec import GAIT_DIR

    check_robot(robot)
    if out is None:
        raise ValueError("--out is required: the .json gait file to write")
    path = check_writable_file(out, "--out", suffix=".json")
    if inside(path, GAIT_DIR) is not None and not overwrite_builtin:
        raise ValueError(
            f"--out {os.fspath(out)!r} is inside the package's built-in gait directory "
            f"{str(GAIT_DIR)!r}; allowed: a path elsewhere, or --overwrite-builtin to "
            "regenerate the shipped gait"
        )
    from biped_mj.gait import optimize as opt
    from biped_mj.gait.spec import save_gait

    if method not in ("collocation", "shooting"):
        raise ValueError(f"--method {method!r}; allowed: collocation, shooting")
    if method == "collocation":
        return _collocation_cmd(robot, start, path, speed, stance, flight, free_timing,
                                touchdown_speed, springs, cost or "energy", quick)
    if any(x is not None for x in (speed, stance, flight, touchdown_speed, cost)) or (
        free_timing or springs
    ):
        raise ValueError("--speed, --stance, --flight, --free-timing, --touchdown-speed, "
                         "--springs and --cost need --method collocation")
    x0 = opt.starting_knots(robot, start)
    if opt.ROBOT_METHOD[robot] == "slsqp":
        res = opt.optimize_gait_slsqp(
            robot, x0, max_iter=3 if quick else 80, bounds=opt.ROBOT_BOUNDS[robot]
        )
    else:
        res = opt.optimize_gait(robot, x0, max_iter=3 if quick else 200,
                                bounds=opt.ROBOT_BOUNDS[robot])
    fine = opt.finalize(res)
    rep = fine.report()
    spec = opt.to_gait_spec(fine)
    spec.extra["method"] = (
        f"{opt.ROBOT_METHOD[robot]} from {start!r} (`biped-mj gait optimize --robot {robot} "
        f"--method shooting --from {start}`)"
    )
    save_gait(spec, path)
    print(
        f"robot {robot}: consistent gait -> {path} in {res.seconds:.1f} s "
        f"({res.iterations} evaluations); knots moved {rep['knot_change_rms_rad']:.3f} rad RMS "
        f"from {start!r}"
    )
    return path


QUICK_INTERVALS = (8, 6)  # collocation intervals (stance, flight) of `gait optimize --quick`


def _collocation_cmd(
    robot: str, start: str, path: Path, speed: float | None, stance: float | None,
    flight: float | None, free_timing: bool, touchdown_speed: float | None,
    springs: bool = False, cost: str = "energy", quick: bool = False,
) -> Path:
    """``biped-mj gait optimize [--method collocation] [--cost energy|tracking] [--springs]``:
    solve and write the gait file (with ``springs``, the knee spring co-designed and recorded
    in the file; with the tracking cost, the stride nearest ``start`` at a fixed timing)."""
    from dataclasses import replace

    from biped_mj.gait import collocation as col
    from biped_mj.gait.spec import save_gait

    if cost not in col.COSTS:
        raise ValueError(f"--cost {cost!r}; allowed: {', '.join(col.COSTS)}")
    if cost == "tracking" and (free_timing or springs):
        raise ValueError("--free-timing and --springs need --cost energy (the tracking cost "
                         "fits the --from gait at a fixed timing, without a spring)")
    given = {"speed": speed, "stance": stance, "flight": flight,
             "touchdown_speed": touchdown_speed}
    for key, v in given.items():
        if v is not None and not (np.isfinite(v) and v > 0):
            raise ValueError(f"--{key.replace('_', '-')} {v!r} must be a number > 0")
    settings = replace(col.Settings(), free_timing=free_timing,
                       **{k: v for k, v in given.items() if v is not None})
    if quick:
        settings = replace(settings, n_stance=QUICK_INTERVALS[0],
                           n_flight=QUICK_INTERVALS[1])
    spring_res = None
    if springs:
        from biped_mj.gait.codesign import optimize_springs

        spring_res = optimize_springs(robot, start, settings)
        res = spring_res.stride
    else:
        res = col.optimize_collocation(robot, start, settings, cost=cost)
    if not res.success:
        raise ValueError(f"robot {robot}: collocation did not converge ({res.status}, "
                         f"{res.iterations} iterations, constraint violation "
                         f"{res.constraint_violation:.2g}); nothing written")
    if spring_res is not None:
        from biped_mj.gait.codesign import spring_gait_spec

        spec = spring_gait_spec(spring_res)
    else:
        spec = col.to_gait_spec(res, name="consistent" if cost == "tracking" else "collocated")
    spec.extra["method"] = (
        f"collocation from {start!r} (`biped-mj gait optimize --robot {robot} --method "
        f"collocation --from {start}{' --springs' if springs else ''}"
        f"{' --cost tracking' if cost == 'tracking' else ''}`)"
    )
    save_gait(spec, path)
    what = "consistent gait (tracking cost)" if cost == "tracking" else "collocated gait"
    print(
        f"robot {robot}: {what} -> {path} in {res.seconds:.1f} s ({res.iterations} "
        f"iterations); E_abs {res.e_abs:.1f} J per stride, stance {res.stance:.3f} s, flight "
        f"{res.flight:.3f} s, {res.speed:.2f} m/s, touchdown {settings.touchdown_speed:g} m/s"
        + ("" if spring_res is None else
           f"; knee spring {spring_res.stiffness:.4g} {'N m/rad' if robot == 'I' else 'N/m'}, "
           f"rest {spring_res.rest:.4g} {'rad' if robot == 'I' else 'm'} (E_abs: the motors')")
    )
    return path


def springs_cmd(robot: str, out: str | os.PathLike[str]) -> dict:
    """``biped-mj gait springs``: the knee-spring study of ``robot`` at 2 m/s
    (``analysis.spring_study``: the co-designed spring and gait, the sweep of E_abs against
    stiffness, the energy breakdowns) into the directory ``out`` (replacing an earlier
    ``gait springs`` output there)."""
    check_robot(robot)
    check_output_dir(out, "gait springs")
    from biped_mj.analysis.spring_study import spring_study

    with atomic_dir(out, "gait springs") as tmp:
        result = spring_study(tmp, [robot], progress=lambda m: print(m, flush=True))
    opt = result["robots"][robot]["optimum"]
    print(f"robot {robot}: knee spring {opt['stiffness']:.4g} {opt['units'][0]}, rest "
          f"{opt['rest']:.4g} {opt['units'][1]}: the motors' E_abs {opt['e_abs_J_per_stride']:.1f}"
          f" J per stride -> {out}")
    return result


FAMILY_STEP_S = 3e-3  # s, the largest breakpoint spacing of the family's gait files
FAMILY_DECIMALS = 9  # their channels rounded to 1e-9 (m, rad, s; measured on the earlier files
# with breakpoints graded towards touchdown, 1e-7 put spline noise of 1e-7 m / (70 us)^2 into
# the accelerations at the finest breakpoints: +10 % E_abs)


def family_file(speed: float) -> str:
    """The family's gait file of ``speed`` (m/s), e.g. ``gait_2.00.json``."""
    return f"gait_{speed:.2f}.json"


def family_cmd(robot: str, speeds: str, out: str | os.PathLike[str], start: str = "paper",
               touchdown_speed: float | None = None,
               install_builtin: bool = False) -> list[dict]:
    """``biped-mj gait family``: the collocated gaits of ``robot`` over ``speeds``
    (``gait.family.parse_speeds``) by continuation, free timing, into the directory ``out``
    (replacing an earlier ``gait family`` output there): one gait file per converged speed
    (``family_file``), family.json (the records of ``gait.family.FamilyRecord`` and the
    settings) and family.png. ``install_builtin`` (``--overwrite-builtin``): the gait files
    also become the built-in ``collocated@V`` gaits (``spec.family_file``; a speed that did not
    converge loses its built-in file), for speeds of the built-in grid ``spec.FAMILY_SPEEDS``
    only. Every argument is checked before the solves."""
    check_robot(robot)
    from biped_mj.gait.family import parse_speeds
    from biped_mj.gait.spec import FAMILY_SPEEDS, GAIT_DIR
    from biped_mj.gait.spec import family_file as builtin_file

    grid = parse_speeds(speeds)
    if install_builtin:
        off = [v for v in grid if min(abs(v - s) for s in FAMILY_SPEEDS) > 1e-9]
        if off:
            raise ValueError(f"--overwrite-builtin with --speeds {speeds!r}: {off[0]:g} m/s is "
                             "not a built-in family speed; allowed: speeds of 1.5:4.5:0.25")
    if touchdown_speed is not None and not (np.isfinite(touchdown_speed) and touchdown_speed > 0):
        raise ValueError(f"--touchdown-speed {touchdown_speed!r} must be a number > 0")
    check_output_dir(out, "gait family")
    from dataclasses import replace

    from biped_mj.gait import collocation as col
    from biped_mj.gait.family import solve_family

    settings = replace(col.Settings(), free_timing=True)
    if touchdown_speed is not None:
        settings = replace(settings, touchdown_speed=touchdown_speed)

    def progress(rec) -> None:  # noqa: ANN001
        state = "ok" if rec.success else f"FAILED ({rec.status}; worst: {rec.worst_constraint})"
        print(f"robot {robot} {rec.speed_mps:.2f} m/s: {state}, E_abs "
              f"{rec.e_abs_J_per_stride:.1f} J/stride, CoT {rec.cost_of_transport:.3f}, stance "
              f"{rec.stance_s:.3f} s, flight {rec.flight_s:.3f} s, {rec.solve_s:.1f} s", flush=True)

    records, strides = solve_family(robot, grid, start, settings, progress=progress)
    with atomic_dir(out, "gait family") as tmp:
        rows = write_family(tmp, robot, speeds, start, settings, records, strides)
    n_ok = sum(r["success"] for r in rows)
    print(f"robot {robot}: {n_ok} of {len(rows)} speeds converged -> {out}")
    if install_builtin:
        failed = [f"{row['speed_mps']:.2f}" for row in rows if row["file"] is None]
        if failed:  # the built-in family names every FAMILY_SPEEDS gait: all or none
            raise ValueError(
                f"built-in family of Robot {robot} not replaced: {', '.join(failed)} m/s did "
                f"not converge (the family is in {out}); allowed: a family whose every speed "
                "converges"
            )
        for row in rows:
            target = GAIT_DIR / builtin_file(robot, row["speed_mps"])
            atomic_write_text(target, (Path(out) / row["file"]).read_text())
        print(f"robot {robot}: {n_ok} built-in collocated@V gaits -> {GAIT_DIR}")
    return rows


def write_family(
    out_dir: Path, robot: str, speeds: str, start: str, settings: object, records: list,
    strides: dict | None, timings: bool = True,
) -> list[dict]:
    """A speed family's files in ``out_dir``: family.json (the records and the settings),
    family.png and, when ``strides`` are given, one gait file per converged speed; returns the
    records as JSON rows. ``timings`` False leaves out the solve times (wall clock), so that a
    committed output is the same from run to run."""
    from dataclasses import asdict

    from biped_mj.analysis.family_figures import family_figure
    from biped_mj.gait import collocation as col
    from biped_mj.gait.spec import save_gait

    rows = [r.to_json() for r in records]
    for row in rows:
        row["file"] = (family_file(row["speed_mps"]) if row["success"] and strides is not None
                       else None)
        if not timings:
            row.pop("solve_s", None)
    for v, stride in (strides or {}).items():
        spec = col.to_gait_spec(stride, name=f"collocated {v:.2f} m/s",
                                step=FAMILY_STEP_S, decimals=FAMILY_DECIMALS)
        spec.extra["method"] = (
            f"collocation, speed family from {start!r} (`biped-mj gait family --robot "
            f"{robot} --speeds {speeds}`)")
        save_gait(spec, out_dir / family_file(v))
    # the timing bounds are each speed's own (``gait.family.timing_bounds``, in the records'
    # stance_range_s / flight_range_s), not the settings' fixed ranges
    settings_json = {k: v for k, v in asdict(settings).items()
                     if k not in ("speed", "stance_range", "flight_range")}
    write_json(out_dir / "family.json", {
        "robot": robot, "start": start, "speeds": speeds,
        "timing_bounds": "the human stance and flight times at each speed (1 -+ band), "
                         "gait.family.timing_bounds; each record's stance_range_s, "
                         "flight_range_s",
        "cost": "E_abs + regularisers, per metre (free timing); speed fixed per gait",
        "cost_of_transport": "E_abs / (M g d), d = speed x (stance + flight), one stride",
        "settings": settings_json, "records": rows})
    family_figure({robot: rows}, out_dir / "family.png",
                  bounds={"stance": settings.stance_range, "flight": settings.flight_range})
    return rows


def load_scenario(path: str | os.PathLike[str], strides: int | None = None) -> Scenario:
    """Read a scenario file (``Scenario.from_json``); a one-line ValueError naming the file for
    a missing, unreadable or invalid one, or one with a push in a stride a run of ``strides``
    strides never reaches (when given)."""
    p = Path(path)
    where = f"--scenario {os.fspath(path)!r}"
    if not p.is_file():
        raise ValueError(f"{where}: no such file; allowed: a scenario JSON file")
    data = read_json(p, where)
    try:
        scenario = Scenario.from_json(data)
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from None
    for push in scenario.pushes:
        if strides is not None and push.stride >= strides:
            raise ValueError(f"{where}: a push in stride {push.stride} is never reached in a "
                             f"run of {strides} strides; allowed: stride 0..{strides - 1}")
    return scenario


def run_cmd(
    robot: str, gait: str, strides: int, out: str, push: str | None, seed: int | None,
    video: str | None, scenario: str | os.PathLike[str] | Scenario | None = None,
) -> dict:
    """``biped-mj run``: validate everything first, then simulate, then write atomically.

    ``scenario`` (a file, ``load_scenario``, or a ``Scenario``; None: the nominal one) sets the
    run's conditions; ``push`` is added to its pushes and ``seed`` (None: the scenario's)
    replaces its seed. ``summary.json`` records the combined scenario, so ``rollout.rerun``
    repeats the run from it alone.

    ``out`` (``rollout.npz``, ``summary.json``) replaces an earlier ``run`` output there;
    ``video`` may lie inside ``out`` (it is rendered into the new directory before that is put
    in place) or in an existing directory elsewhere."""
    check_robot(robot)
    check_strides(strides)
    if seed is not None:
        check_seed(seed)
    p = parse_push(push, strides)
    scn = (scenario if isinstance(scenario, Scenario) or scenario is None
           else load_scenario(scenario, strides))
    check_output_dir(out, "run")
    video_in_out = check_video(video, out)
    from biped_mj.analysis.render import render_rollout
    from biped_mj.gait.trajectory import load_trajectory
    from biped_mj.sim.rollout import simulate

    traj = load_trajectory(gait, robot)  # validated once, here
    ro = simulate(robot, traj, strides, p, 0 if seed is None and scn is None else seed,
                  scenario=scn)
    ro.summary["gait"] = gait
    with atomic_dir(out, "run") as tmp:
        write_npz(tmp / "rollout.npz", **ro.arrays, robot=np.array(robot))
        write_json(tmp / "summary.json", ro.summary)
        if video is not None:
            target = tmp / video_in_out if video_in_out is not None else Path(video)
            target.parent.mkdir(parents=True, exist_ok=True)
            render_rollout(ro, target)
    print(run_line(ro.summary, out))
    return ro.summary


def profile_run_cmd(robot: str, profile: str, strides: int, out: str,
                    seed: int | None = None) -> dict:
    """``biped-mj run --speed-profile V1:V2:...``: the run through the family gaits of
    ``sim.profile`` (validated first: the profile, the strides, the seed, ``out``), then
    written atomically: ``rollout.npz``, ``summary.json`` (the profile, the per-stride
    commanded, tracked-gait and measured speeds, the switches) and ``speed_profile.png``."""
    check_robot(robot)
    check_strides(strides)
    if seed is not None:
        check_seed(seed)
    from biped_mj.sim.profile import parse_profile

    speeds = parse_profile(profile)
    check_output_dir(out, "run")
    from biped_mj.analysis.profile_figures import profile_figure
    from biped_mj.sim.profile import simulate_profile

    ro = simulate_profile(robot, speeds, strides, 0 if seed is None else seed)
    with atomic_dir(out, "run") as tmp:
        write_npz(tmp / "rollout.npz", **ro.arrays, robot=np.array(robot))
        write_json(tmp / "summary.json", ro.summary)
        profile_figure(ro.summary, tmp / "speed_profile.png")
    s = ro.summary
    m = np.asarray(s["measured_speed_mps"], dtype=float)
    done = np.flatnonzero(np.isfinite(m))
    last = (f", last stride {m[done[-1]]:.3f} m/s against {s['commanded_speed_mps'][done[-1]]:.2f}"
            " commanded" if done.size else "")
    print(run_line(s, out).split(", speed ")[0] + f", {len(s['switches'])} gait switches"
          + last + f" -> {os.fspath(out)}")
    return s


def run_line(s: dict, out: str | os.PathLike[str]) -> str:
    """The line ``biped-mj run`` prints; a fall says FELL, at which stride (counted from 0, as
    ``--push`` counts them) and why."""
    robot, done, asked = s["robot"], s["strides_completed"], s["strides_requested"]
    v = s.get("speed_mps")
    speed = (f"speed {v:.3f} m/s" if isinstance(v, float | int) and np.isfinite(v)
             else "no steady speed")
    if s.get("metrics_before_fall") and s.get("metrics_strides") and "speed " in speed:
        covered = s["metrics_strides"]
        speed += f" over strides {covered[0]}-{covered[-1]}, before the fall"
    if s["fell"]:
        head = (f"robot {robot}: FELL at stride {done} ({s['fall_reason']}); {done} of {asked} "
                "strides completed")
    elif done < asked:
        head = f"robot {robot}: STOPPED at the time limit; {done} of {asked} strides completed"
    else:
        head = f"robot {robot}: {done} of {asked} strides completed"
    return f"{head}, {speed} -> {os.fspath(out)}"


def stability_cmd(robot: str, gait: str, out: str) -> dict:
    """``biped-mj stability``: write stability.json into ``out`` (replacing an earlier
    ``stability`` output there); every argument is checked before the slow import."""
    check_robot(robot)
    check_output_dir(out, "stability")
    from biped_mj.analysis.stability import floquet

    result = floquet(robot, gait)
    with atomic_dir(out, "stability") as tmp:
        write_json(Path(tmp) / "stability.json", result)
    print(
        f"robot {robot}: largest |Floquet multiplier| = {result['max_abs_multiplier']:.3f} "
        f"({'stable' if result['stable'] else 'UNSTABLE'}) -> {out}/stability.json"
    )
    return result


def view_cmd(robot: str, gait: str = TRACKED_GAIT, seed: int = 0) -> None:
    """``biped-mj view``: the closed loop of ``robot`` on ``gait`` in MuJoCo's interactive
    viewer, in real time, until the window is closed (``analysis.viewer``). Where no display
    exists it refuses (``ViewerUnavailable``, a ValueError: one line, exit status 2) before
    anything is loaded."""
    from biped_mj.analysis.viewer import check_display, view_closed_loop

    check_robot(robot)
    check_display()
    run = view_closed_loop(robot, gait, seed=seed)
    fell = f", fell: {run.fall}" if run.fall else ""
    print(f"robot {robot}: viewed {run.sim_time:.1f} s of the closed loop{fell}")


def robustness_cmd(
    robot: str, gait: str, sweep: str | os.PathLike[str], out: str | os.PathLike[str],
    workers: int | None = None, backend: str = "process", scheduler: str | None = None,
    progress: bool = True, gain_scale: str | dict[str, float] | None = None,
    gain_sweep: str | list[float] | None = None, gain_names: str | list[str] | None = None,
) -> dict:
    """``biped-mj robustness``: every run of the sweep file ``sweep`` (one sweep or a suite;
    a built-in one by name, e.g. ``baseline``) on ``backend``; writes ``robustness.json``
    (``analysis.robustness.run_sweep``'s object), ``cases.md`` (survivors per case) and the
    figures (``analysis.robustness_figures``) into ``out``, replacing an earlier
    ``robustness`` output there. ``workers`` None: ``os.cpu_count()``, at most the number of
    runs. The sweep, gait, backend, workers and scheduler are checked before any run.

    ``gain_scale`` (``"omega=1.3,zeta=0.7"`` or a dict): the tracker's gains scaled
    (``analysis.robustness.parse_gain_scale``). ``gain_sweep`` (``"0.7,1.3"`` or a list of
    factors): a gain sweep instead (``analysis.gain_sweep.run_gain_sweep``) over
    ``gain_names`` (``"omega,zeta"`` or a list; None: ``gain_sweep.GAINS``), which also writes
    ``gain_sweep.json``, ``gain_sweep.md`` and ``gain_sweep.png``; ``robustness.json``,
    ``cases.md`` and the figures are then the unscaled reference's."""
    from biped_mj.analysis import gain_sweep as gs
    from biped_mj.analysis import robustness as rb

    check_robot(robot)
    scale = (rb.parse_gain_scale(gain_scale) if isinstance(gain_scale, str)
             else rb.check_gain_scale(gain_scale))
    factors = names = None
    if gain_sweep is not None:
        if scale:
            raise ValueError("--gain-scale and --gain-sweep together are not allowed; allowed: "
                             "one of them (a gain sweep scales one gain at a time)")
        factors = (gs.parse_factors(gain_sweep) if isinstance(gain_sweep, str)
                   else gs.check_factors(gain_sweep))
        names = gs.check_gains(gs.GAINS if gain_names is None else (
            [n.strip() for n in gain_names.split(",")] if isinstance(gain_names, str)
            else gain_names))
    elif gain_names is not None:
        raise ValueError(f"--gain-names {gain_names!r} needs --gain-sweep")
    sweeps = rb.load_sweeps(sweep)
    n_runs = sum(s.n_runs for s in sweeps)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ValueError(f"--workers {workers!r} is not allowed; allowed: an integer >= 1")
    if backend not in rb.BACKENDS:
        raise ValueError(f"--backend {backend!r} is not allowed; allowed: "
                         + ", ".join(rb.BACKENDS))
    if scheduler is not None:
        if backend != "dask":
            raise ValueError(f"--scheduler {scheduler!r} needs --backend dask")
        if "://" not in scheduler:
            raise ValueError(f"--scheduler {scheduler!r} is not allowed; allowed: a Dask "
                             "scheduler address such as tcp://host:8786")
    if backend == "dask":
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            raise ValueError("--backend dask needs dask.distributed: pip install "
                             "'biped_mj[dask]'") from None
    workers = rb.default_workers(n_runs) if workers is None else workers
    if backend == "serial":
        workers = 1
    check_output_dir(out, "robustness")
    from biped_mj.analysis.robustness_figures import write_figures

    if factors is not None:
        sweep_result = gs.run_gain_sweep(robot, gait, sweeps, factors, names, workers=workers,
                                         backend=backend, scheduler=scheduler,
                                         progress=progress)
        result = sweep_result["reference_result"]
    else:
        result = rb.run_sweep(robot, gait, sweeps, workers=workers, backend=backend,
                              scheduler=scheduler, progress=progress, gain_scale=scale)
    with atomic_dir(out, "robustness") as tmp:
        write_json(tmp / "robustness.json", result)
        (tmp / "cases.md").write_text(rb.cases_markdown({robot: rb.cases(result)}))
        figures = write_figures(result, tmp)
        if factors is not None:
            gs.write_gain_sweep(sweep_result, tmp)
    scaled = f", gains scaled {rb.gain_scale_text(scale)}" if scale else ""
    if factors is not None:
        low = min(sweep_result["entries"], key=lambda e: e["survived"])
        print(f"robot {robot}: gain sweep of {len(names)} gain{'s' if len(names) != 1 else ''}"
              f" x {len(factors)} factor{'s' if len(factors) != 1 else ''}: unscaled "
              f"{result['survived']} of {result['n_runs']} runs survived, scaled fewest "
              f"{low['survived']} ({low['gain']} x {low['factor']:g}) "
              f"({sweep_result['wall_time_s']:.1f} s); gain_sweep.json, gain_sweep.md, "
              f"gain_sweep.png, robustness.json (unscaled) -> {os.fspath(out)}")
        return sweep_result
    print(f"robot {robot}: {result['survived']} of {result['n_runs']} runs survived "
          f"({len(sweeps)} sweep{'s' if len(sweeps) != 1 else ''}, {backend}, {workers} "
          f"worker{'s' if workers != 1 else ''}, {result['wall_time_s']:.1f} s{scaled}); "
          f"robustness.json, cases.md, {len(figures)} figure{'s' if len(figures) != 1 else ''} "
          f"-> {os.fspath(out)}")
    return result


def collocated_builtin_cmd(robots: tuple[str, ...] = ("I", "II"),
                           cost: str = "energy") -> list[Path]:
    """Regenerate the built-in ``collocated`` gaits (``make collocated-gaits``; ``cost``
    "energy") or ``consistent`` gaits (``make consistent-gaits``; ``cost`` "tracking"): per
    robot the stride from ``paper`` at 2 m/s with the paper's timing on the default intervals
    (``biped-mj gait optimize [--cost tracking]``'s solve), refined to
    ``collocation.REFINED_INTERVALS`` (``collocation.refine``, for the same cost), written to
    ``biped_mj/gait/builtin/collocated_<r>.json`` or ``consistent_<r>.json``, polished to
    an exact periodic orbit of the model (``orbit.polish``: the file's ``orbit`` block, which
    sampling uses). Deterministic (IPOPT, MUMPS, fixed options; Gauss-Newton); nothing is
    written for a robot whose solve or polish does not converge."""
    from biped_mj.gait import collocation as col
    from biped_mj.gait import orbit
    from biped_mj.gait.spec import GAIT_DIR, save_gait

    for r in robots:
        check_robot(r)
    if cost not in col.COSTS:
        raise ValueError(f"cost {cost!r}; allowed: {', '.join(col.COSTS)}")
    name = "consistent" if cost == "tracking" else "collocated"
    paths = []
    for r in robots:
        coarse = col.optimize_collocation(r, "paper", col.Settings(), cost=cost)
        res = col.refine(coarse, *col.REFINED_INTERVALS) if coarse.success else coarse
        if not res.success:
            raise ValueError(f"robot {r}: collocation did not converge ({res.status}, "
                             f"{res.iterations} iterations); nothing written")
        polished = orbit.polish(res)  # an exact periodic orbit: the file's orbit block
        spec = orbit.orbit_gait_spec(res, polished, name=name)
        n_s, n_f = col.REFINED_INTERVALS
        if cost == "tracking":
            spec.extra["method"] = (
                f"collocation from 'paper', tracking cost, refined to {n_s} + {n_f} intervals "
                "and polished to an exact periodic orbit (`make consistent-gaits`: `biped-mj "
                "gait optimize --robot R --cost tracking --from paper`'s solve, then "
                "biped_mj.gait.collocation.refine and biped_mj.gait.orbit.polish, "
                f"{polished.orbit.newton_iterations} Gauss-Newton steps to "
                f"{polished.orbit.conditions_max:.1e})")
        else:
            spec.extra["method"] = (
                f"collocation from 'paper', refined to {n_s} + {n_f} intervals and polished "
                "to an exact periodic orbit (`make collocated-gaits`: `biped-mj gait optimize "
                "--robot R --method collocation`'s solve, then "
                "biped_mj.gait.collocation.refine and biped_mj.gait.orbit.polish, "
                f"{polished.orbit.newton_iterations} Gauss-Newton steps to "
                f"{polished.orbit.conditions_max:.1e})")
        paths.append(save_gait(spec, GAIT_DIR / f"{name}_{r.lower()}.json"))
        print(f"robot {r}: {name} gait ({n_s} + {n_f} intervals) -> {paths[-1]} in "
              f"{coarse.seconds + res.seconds:.1f} s; E_abs {res.e_abs:.1f} J per stride")
    return paths
