"""``biped-mj``: a thin command line over the library.

Each subcommand parses its arguments here and calls one library function. Bad input raises
``UsageError`` (or ``ValueError`` from the library's validation); ``main`` prints it as one line
and exits with status 2, with no traceback. Without a subcommand it prints the help.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

import biped_mj


class UsageError(Exception):
    """A bad value given on the command line: printed as one line, exit status 2."""


# the --gait names (= gait.spec.gait_names(), not imported: --help stays fast)
GAIT_NAMES = ("paper, consistent, collocated, springs (co-designed with a knee spring, which "
              "the run then has), collocated@V (the collocated speed family, "
              "V = 1.50, 1.75, ..., 4.50 m/s)")
STRIDES_MAX = 10_000  # = app.commands.STRIDES_MAX (not imported: --help stays fast)
SEED_MAX = 2**32 - 1  # = app.commands.SEED_MAX
TRACKED_GAIT = "collocated"  # = gait.spec.TRACKED_GAIT (not imported: --help stays fast)
GAIN_SCALE_NAMES = ("omega", "zeta", "blend_time", "f_on", "f_off", "min_flight", "mu", "f_min",
                    "k_event", "u_min", "u_max", "u_bounds", "ramp_strides")  # = robustness's


def _int_in(lo: int, hi: int) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or not lo <= value <= hi:
            raise argparse.ArgumentTypeError(
                f"invalid value {text!r}; allowed: an integer in {lo}..{hi}"
            )
        return value

    return parse


def _path(text: str) -> str:
    if not text.strip():
        raise argparse.ArgumentTypeError(f"invalid value {text!r}; allowed: a non-empty path")
    return text


class _HelpFormatter(argparse.HelpFormatter):
    """Each option's default at the end of its help line, where it has one worth showing."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if ("%(default)" not in text and action.option_strings and not action.required
                and action.default is not None and action.default is not False
                and action.default is not argparse.SUPPRESS):
            text += " (default: %(default)s)"
        return text


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args: object, **kwargs: object) -> None:
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]

    def error(self, message: str) -> None:  # one line, status 2
        raise UsageError(f"{self.prog}: {message}")


Handler = Callable[[argparse.Namespace], int | None]


def _cmd_models(args: argparse.Namespace) -> None:
    from biped_mj.robot.info import describe_models

    print(describe_models())


def _cmd_mjcf(args: argparse.Namespace) -> None:
    from biped_mj.robot.mjcf import write_mjcf

    for path in write_mjcf():
        print(f"wrote {path}")


def _cmd_bench(args: argparse.Namespace) -> None:
    from biped_mj.app.bench import run_benchmarks

    run_benchmarks(quick=args.quick)


def _cmd_analyze(args: argparse.Namespace) -> None:
    from biped_mj.app.commands import analyze_cmd

    analyze_cmd(robot=args.robot, gait=args.gait, out=args.out, figures=args.figures)


def _cmd_report(args: argparse.Namespace) -> None:
    from biped_mj.app.commands import report_cmd

    report_cmd(out=args.out)


def _cmd_gait(args: argparse.Namespace) -> None:
    from biped_mj.app.commands import family_cmd, optimize_cmd, springs_cmd

    if args.action == "springs":
        springs_cmd(robot=args.robot, out=args.out)
        return

    if args.action == "family":
        if args.speeds is None:
            raise UsageError("gait family needs --speeds, e.g. --speeds 1.5:4.5:0.25")
        family_cmd(robot=args.robot, speeds=args.speeds, out=args.out, start=args.start,
                   touchdown_speed=args.touchdown_speed, install_builtin=args.overwrite_builtin)
        return
    if args.speeds is not None:
        raise UsageError("--speeds is for `gait family`")

    optimize_cmd(robot=args.robot, start=args.start, out=args.out, quick=args.quick,
                 overwrite_builtin=args.overwrite_builtin, method=args.method,
                 speed=args.speed, stance=args.stance, flight=args.flight,
                 free_timing=args.free_timing, touchdown_speed=args.touchdown_speed,
                 springs=args.springs, cost=args.cost)


def _cmd_run(args: argparse.Namespace) -> None:
    from biped_mj.app.commands import profile_run_cmd, run_cmd

    if args.speed_profile is not None:
        given = [f"--{k}" for k in ("push", "scenario", "video") if getattr(args, k)]
        if args.gait != TRACKED_GAIT:
            given.insert(0, "--gait")
        if given:
            raise UsageError(f"--speed-profile runs the family gaits it names: {given[0]} is "
                             "not allowed with it; allowed: --robot, --strides, --seed, --out")
        profile_run_cmd(robot=args.robot, profile=args.speed_profile, strides=args.strides,
                        out=args.out, seed=args.seed)
        return
    run_cmd(
        robot=args.robot, gait=args.gait, strides=args.strides, out=args.out, push=args.push,
        seed=args.seed, video=args.video, scenario=args.scenario,
    )


def _cmd_stability(args: argparse.Namespace) -> None:
    from biped_mj.app.commands import stability_cmd

    stability_cmd(robot=args.robot, gait=args.gait, out=args.out)


def _cmd_view(args: argparse.Namespace) -> None:
    from biped_mj.app.commands import view_cmd

    view_cmd(robot=args.robot, gait=args.gait, seed=args.seed)


def _cmd_robustness(args: argparse.Namespace) -> None:
    from biped_mj.app.commands import robustness_cmd

    robustness_cmd(robot=args.robot, gait=args.gait, sweep=args.sweep, out=args.out,
                   workers=args.workers, backend=args.backend, scheduler=args.scheduler,
                   gain_scale=args.gain_scale, gain_sweep=args.gain_sweep,
                   gain_names=args.gain_names)


def _cmd_all(args: argparse.Namespace) -> None:
    from biped_mj.app.mainjob import main_job

    main_job(out=args.out, strides=args.strides, report=args.report)


def build_parser() -> argparse.ArgumentParser:
    """The ``biped-mj`` argument parser."""
    p = _Parser(prog="biped-mj", description=__doc__.splitlines()[0].replace("``", ""))
    p.add_argument("--version", action="version", version=f"%(prog)s {biped_mj.version()}",
                   help="print the package version and exit")
    sub = p.add_subparsers(dest="command", parser_class=_Parser)

    def add(name: str, handler: Handler, help_text: str) -> argparse.ArgumentParser:
        sp = sub.add_parser(name, help=help_text, description=help_text)
        sp.set_defaults(handler=handler)
        return sp

    def robot_arg(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--robot", required=True, choices=("I", "II"), help="robot I or II")

    out_dir_help = ("output directory (created; an earlier output of the same command there is "
                    "replaced whole; any other non-empty directory is refused)")
    strides_help = f"strides to run, 1..{STRIDES_MAX}"

    add("models", _cmd_models, "print each model's links, masses, joints and actuators")
    add("mjcf", _cmd_mjcf, "regenerate mjcf/robot_i.xml and mjcf/robot_ii.xml from the table")
    sp = add("bench", _cmd_bench, "benchmarks, as ratios against MuJoCo in the same run")
    sp.add_argument("--quick", action="store_true", help="fewer samples and steps")

    sp = add("analyze", _cmd_analyze, "inverse dynamics along a gait: reference.npz, summary")
    robot_arg(sp)
    sp.add_argument("--gait", default="paper", help=GAIT_NAMES + ", or a gait JSON file")
    sp.add_argument("--out", required=True, type=_path, help=out_dir_help)
    sp.add_argument("--figures", action="store_true", help="also write the figures into --out")

    sp = add("report", _cmd_report, "regenerate REPRODUCTION.md")
    sp.add_argument("--out", default="REPRODUCTION.md", type=_path,
                    help="the report file, the only file written")

    sp = add("gait", _cmd_gait, "gait tools: `gait optimize` solves one physically "
             "consistent gait, "
             "`gait family` solves collocated gaits over a range of speeds")
    sp.add_argument("action", choices=("optimize", "family", "springs"),
                    help="optimize: one gait file; family: collocated gaits by continuation in "
                    "speed (free timing) into the directory --out; springs: the knee-spring "
                    "study at 2 m/s (co-designed spring and gait, E_abs against stiffness, "
                    "where the energy goes) into the directory --out")
    robot_arg(sp)
    sp.add_argument("--from", dest="start", default="paper",
                    help="starting gait: paper or a gait JSON file")
    sp.add_argument("--out", required=True, type=_path,
                    help="optimize: the .json gait file to write (never the built-in one unless "
                    "--overwrite-builtin); family, springs: " + out_dir_help)
    sp.add_argument("--speeds", default=None,
                    help="family: speeds, m/s, START:STOP:STEP or v1,v2,... (e.g. 1.5:4.5:0.25)")
    sp.add_argument("--method", choices=("collocation", "shooting"), default="collocation",
                    help="collocation: direct collocation with a designed impact (IPOPT; the "
                    "shipped consistent and collocated gaits); shooting: the older shape-knot "
                    "optimiser with a tangential landing (kept for `biped-mj bench`'s "
                    "comparison)")
    sp.add_argument("--cost", choices=("energy", "tracking"), default=None,
                    help="collocation: energy, the energy-optimal stride (E_abs; the shipped "
                    "collocated gaits); tracking, the physically consistent stride nearest "
                    "the --from gait at the given timing (the shipped consistent gaits) "
                    "(default energy)")
    sp.add_argument("--speed", type=float, default=None,
                    help="collocation: running speed, m/s (default 2.0)")
    sp.add_argument("--stance", type=float, default=None,
                    help="collocation: stance duration, s (default 0.267)")
    sp.add_argument("--flight", type=float, default=None,
                    help="collocation: flight duration, s (default 0.2)")
    sp.add_argument("--free-timing", action="store_true",
                    help="collocation: stance and flight durations free (--stance, --flight "
                    "are the initial guess)")
    sp.add_argument("--touchdown-speed", type=float, default=None,
                    help="collocation: downward speed of the landing toe, m/s (default 0.4)")
    sp.add_argument("--springs", action="store_true",
                    help="collocation: co-design a parallel knee spring with the stride "
                    "(stiffness and rest free within biped_mj.gait.springs.spring_bounds; the "
                    "cost is the motors' E_abs); the gait file records the spring")
    sp.add_argument("--overwrite-builtin", action="store_true",
                    help="allow --out inside the package's built-in gait directory: the "
                    "maintainers' way to regenerate the shipped gait, e.g. --out "
                    "biped_mj/gait/builtin/consistent_i.json; family: also install the "
                    "converged gaits as the built-in collocated@V (speeds of the built-in "
                    "grid, 1.5:4.5:0.25)")
    sp.add_argument("--quick", action="store_true",
                    help="for tests: shooting, 3 iterations; collocation, a coarse grid of 8 + "
                    "6 intervals")

    sp = add("run", _cmd_run, "closed-loop run in MuJoCo: rollout.npz, summary.json")
    robot_arg(sp)
    sp.add_argument("--gait", default=TRACKED_GAIT, help=GAIT_NAMES + ", or a gait JSON file")
    sp.add_argument("--strides", type=_int_in(1, STRIDES_MAX), default=20, help=strides_help)
    sp.add_argument("--out", required=True, type=_path, help=out_dir_help)
    sp.add_argument("--push", default=None,
                    help="a torso push stride=K,impulse_x=P[,impulse_z=P]: impulses P in N s "
                    "at the flight apex of stride K (counted from 0, below --strides); with "
                    "--scenario, added to the scenario's pushes")
    sp.add_argument("--seed", type=_int_in(0, SEED_MAX), default=None,
                    help=f"seed of the start's joint-rate perturbation (N(0, 0.02 rad/s) per "
                    f"joint; see sim.rules.START_RATE_NOISE) and of a scenario's noise, "
                    f"0..{SEED_MAX}; with --scenario it overrides the scenario's seed and "
                    "defaults to it (default: 0)")
    sp.add_argument("--scenario", default=None, type=_path,
                    help="a scenario JSON file (biped_mj.sim.scenario: pushes, sensing, plant, "
                    "terrain, actuation, seed); --push adds a push to it, --seed replaces its "
                    "seed; summary.json records the combined scenario")
    sp.add_argument("--video", default=None,
                    help="also render an mp4 (a file name ending in .mp4; may be inside --out)")
    sp.add_argument("--speed-profile", default=None, metavar="V1:V2:...",
                    help="change speed during the run (biped_mj.sim.profile): the commanded "
                    "speed (m/s) goes piecewise linearly through these family speeds (1.5..4.5 "
                    "in steps of 0.25), the knots evenly spaced over --strides (repeat a value "
                    "to hold it), e.g. 2:3:2; the run steps through the collocated@V gaits one "
                    "neighbour at a time, at most once per the event loop's settling strides; "
                    "also writes speed_profile.png")

    sp = add("stability", _cmd_stability, "Floquet multipliers of the stride return map")
    robot_arg(sp)
    sp.add_argument("--gait", default=TRACKED_GAIT, help=GAIT_NAMES + ", or a gait JSON file")
    sp.add_argument("--out", required=True, type=_path, help=out_dir_help)

    sp = add("robustness", _cmd_robustness, "survival over a sweep of scenarios (pushes, "
             "noise, delay, mass, terrain, torque limits): robustness.json, cases.md, figures")
    robot_arg(sp)
    sp.add_argument("--gait", default=TRACKED_GAIT, help=GAIT_NAMES + ", or a gait JSON file")
    sp.add_argument("--sweep", required=True, type=_path,
                    help="a sweep JSON file (one sweep, or a suite of named sweeps; see "
                    "biped_mj.analysis.robustness) or a built-in one by name: baseline")
    sp.add_argument("--out", required=True, type=_path, help=out_dir_help)
    sp.add_argument("--workers", type=_int_in(1, 4096), default=None,
                    help="parallel runs (default: os.cpu_count(), at most the number of runs)")
    sp.add_argument("--backend", choices=("process", "dask", "serial"), default="process",
                    help="process: a local process pool; dask: a Dask cluster (pip install "
                    "'biped_mj[dask]'), local unless --scheduler; serial: one after another")
    sp.add_argument("--scheduler", default=None,
                    help="address of a running Dask scheduler, e.g. tcp://host:8786 (with "
                    "--backend dask; its workers need biped_mj installed)")
    sp.add_argument("--gain-scale", default=None, metavar="NAME=F[,NAME=F...]",
                    help="run with the tracker's gains scaled, e.g. omega=1.3,zeta=0.7 (NAME: "
                    f"{', '.join(GAIN_SCALE_NAMES)}; u_bounds: u_min and u_max together; F in "
                    "(0, 10]); robustness.json records the scale and the gains used")
    sp.add_argument("--gain-sweep", default=None, metavar="F1,F2,...",
                    help="a gain sweep instead: the whole sweep once unscaled, then once per "
                    "gain and factor with that gain scaled, e.g. 0.7,1.3 (the +-30 %% "
                    "requirement); also writes gain_sweep.json, gain_sweep.md, gain_sweep.png")
    sp.add_argument("--gain-names", default=None, metavar="NAME,...",
                    help="the gains of --gain-sweep (default: omega, zeta, blend_time, f_on, "
                    "f_off, min_flight, mu, f_min, k_event, u_bounds)")

    sp = add("view", _cmd_view, "the closed loop in MuJoCo's interactive viewer, in real time "
             "(needs a display)")
    robot_arg(sp)
    sp.add_argument("--gait", default=TRACKED_GAIT, help=GAIT_NAMES + ", or a gait JSON file")
    sp.add_argument("--seed", type=_int_in(0, SEED_MAX), default=0,
                    help=f"seed of the start's joint-rate perturbation, 0..{SEED_MAX}")

    sp = add("all", _cmd_all, "the main job: both robots, gaits, runs, figures, videos, report")
    sp.add_argument("--out", default="renders", type=_path,
                    help="directory of every file written: figures, videos, data/ and "
                    "REPRODUCTION.md (replaced whole; see the other commands' --out)")
    sp.add_argument("--report", default=None, type=_path,
                    help="write the report here instead of --out/REPRODUCTION.md (make run: "
                    "--out renders --report REPRODUCTION.md)")
    sp.add_argument("--strides", type=_int_in(1, STRIDES_MAX), default=20,
                    help=f"strides per run, 4..{STRIDES_MAX} (the first 3 settle)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``biped-mj``; returns the exit status."""
    from biped_mj.io import no_mujoco_log_file

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 0
        no_mujoco_log_file()
        args.handler(args)
    except SystemExit as e:  # --help, --version
        return e.code if isinstance(e.code, int) else 0 if e.code is None else 2
    except (UsageError, ValueError, FileNotFoundError, PermissionError, IsADirectoryError,
            NotADirectoryError, FileExistsError) as e:
        print(f"biped-mj: error: {e}", file=sys.stderr)
        return 2
    except (RuntimeError, OSError) as e:  # a MuJoCo instability (SimulationError), disk full...
        print(f"biped-mj: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("biped-mj: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
