"""``biped-mj``: a thin command line over the library.

Each subcommand parses its arguments here and calls one library function. Bad input raises
``UsageError`` (or ``ValueError`` from the library's validation); ``main`` prints it as one line
and exits with status 2, with no traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence


class UsageError(Exception):
    """A bad value given on the command line: printed as one line, exit status 2."""


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"invalid value {text!r}: expected a positive integer"
        ) from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"invalid value {text!r}: expected a positive integer")
    return value


class _Parser(argparse.ArgumentParser):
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
    from biped_mj.analysis.report import write_report

    print(f"wrote {write_report(args.out)}")


def _cmd_gait(args: argparse.Namespace) -> None:
    from biped_mj.app.commands import optimize_cmd

    optimize_cmd(robot=args.robot, start=args.start, out=args.out, quick=args.quick)


def _cmd_run(args: argparse.Namespace) -> None:
    from biped_mj.app.commands import run_cmd

    run_cmd(
        robot=args.robot, gait=args.gait, strides=args.strides, out=args.out, push=args.push,
        seed=args.seed, video=args.video,
    )


def _cmd_stability(args: argparse.Namespace) -> None:
    from biped_mj.app.commands import stability_cmd

    stability_cmd(robot=args.robot, gait=args.gait, out=args.out)


def _cmd_all(args: argparse.Namespace) -> None:
    from biped_mj.app.mainjob import main_job

    main_job(out=args.out, strides=args.strides)


def build_parser() -> argparse.ArgumentParser:
    """The ``biped-mj`` argument parser."""
    p = _Parser(prog="biped-mj", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", parser_class=_Parser)

    def add(name: str, handler: Handler, help_text: str) -> argparse.ArgumentParser:
        sp = sub.add_parser(name, help=help_text, description=help_text)
        sp.set_defaults(handler=handler)
        return sp

    def robot_arg(sp: argparse.ArgumentParser) -> None:
        sp.add_argument("--robot", required=True, choices=("I", "II"), help="robot I or II")

    add("models", _cmd_models, "print each model's links, masses, joints and actuators")
    add("mjcf", _cmd_mjcf, "regenerate mjcf/robot_i.xml and mjcf/robot_ii.xml from the table")
    sp = add("bench", _cmd_bench, "benchmarks, as ratios against MuJoCo in the same run")
    sp.add_argument("--quick", action="store_true", help="fewer samples and steps")

    sp = add("analyze", _cmd_analyze, "inverse dynamics along a gait: reference.npz, summary")
    robot_arg(sp)
    sp.add_argument("--gait", default="paper", help="paper, consistent, or a gait JSON file")
    sp.add_argument("--out", required=True, help="output directory")
    sp.add_argument("--figures", action="store_true", help="also write the figures into --out")

    sp = add("report", _cmd_report, "regenerate REPRODUCTION.md")
    sp.add_argument("--out", default="REPRODUCTION.md", help="report path")

    sp = add("gait", _cmd_gait, "gait tools: `gait optimize` regenerates a consistent gait")
    sp.add_argument("action", choices=("optimize",))
    robot_arg(sp)
    sp.add_argument("--from", dest="start", default="paper", help="paper or a gait JSON file")
    sp.add_argument("--out", default=None, help="gait file to write (default: the built-in)")
    sp.add_argument("--quick", action="store_true", help="few iterations (for tests)")

    sp = add("run", _cmd_run, "closed-loop run in MuJoCo: rollout.npz, summary.json")
    robot_arg(sp)
    sp.add_argument("--gait", default="consistent", help="consistent, paper or a gait JSON file")
    sp.add_argument("--strides", type=_positive_int, default=20, help="strides to run")
    sp.add_argument("--out", required=True, help="output directory")
    sp.add_argument("--push", default=None, help="stride=K,impulse_x=P[,impulse_z=P] (N s)")
    sp.add_argument("--seed", type=int, default=0, help="seed of the initial perturbation")
    sp.add_argument("--video", default=None, help="also render an mp4 to this path")

    sp = add("stability", _cmd_stability, "Floquet multipliers of the stride return map")
    robot_arg(sp)
    sp.add_argument("--gait", default="consistent", help="consistent or a gait JSON file")
    sp.add_argument("--out", required=True, help="output directory")

    sp = add("all", _cmd_all, "the main job: both robots, gaits, runs, figures, videos, report")
    sp.add_argument("--out", default="renders", help="directory for figures and videos")
    sp.add_argument("--strides", type=_positive_int, default=20, help="strides per run")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``biped-mj``; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            args = parser.parse_args(["all", *(argv or [])])
        args.handler(args)
    except (UsageError, ValueError, FileNotFoundError, PermissionError, IsADirectoryError) as e:
        print(f"biped-mj: error: {e}", file=sys.stderr)
        return 2
    except RuntimeError as e:  # a MuJoCo instability (rollout.SimulationError) and the like
        print(f"biped-mj: error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("biped-mj: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
