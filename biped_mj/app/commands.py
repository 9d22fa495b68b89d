"""One function per ``biped-mj`` subcommand: validate the arguments, call the library, write
the outputs atomically, print one line. ``biped_mj.app.cli`` parses the command line into
these calls; a notebook can call them (or, better, the library functions they call) directly.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from biped_mj.io import atomic_dir, check_writable_dir, write_json, write_npz
from biped_mj.params import check_robot
from biped_mj.sim.rules import Push


def parse_push(text: str | None) -> Push | None:
    """Parse ``stride=K,impulse_x=P[,impulse_z=P]``; one-line ValueError when malformed."""
    if text is None:
        return None
    allowed = "stride=K,impulse_x=P[,impulse_z=P] with K a non-negative integer, P in N s"
    fields: dict[str, str] = {}
    for part in text.split(","):
        key, sep, value = part.partition("=")
        if not sep or key.strip() not in ("stride", "impulse_x", "impulse_z"):
            raise ValueError(f"malformed --push {text!r}: expected {allowed}")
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
    return Push(stride, ix, iz)


def analyze_cmd(robot: str, gait: str, out: str | os.PathLike[str], figures: bool) -> Path:
    """``biped-mj analyze``: write ``reference.npz`` and ``summary.json`` (and, with
    ``figures``, the robot's figures) into ``out``; nothing is left there on failure."""
    from biped_mj.analysis.inverse_dynamics import analyze
    from biped_mj.analysis.paper_figures import robot_figures

    check_robot(robot)
    check_writable_dir(out)
    ref, summary = analyze(robot, gait)
    with atomic_dir(out) as tmp:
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


def optimize_cmd(robot: str, start: str, out: str | None, quick: bool = False) -> Path:
    """``biped-mj gait optimize``: write the consistent gait of ``robot`` (atomically)."""
    from biped_mj.gait import optimize as opt
    from biped_mj.gait.spec import GAIT_DIR, save_gait

    check_robot(robot)
    path = Path(out) if out else GAIT_DIR / f"consistent_{robot.lower()}.json"
    if path.suffix != ".json":
        raise ValueError(f"--out {str(path)!r} must be a .json gait file")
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
        f"--from {start}`)"
    )
    save_gait(spec, path)
    print(
        f"robot {robot}: consistent gait -> {path} in {res.seconds:.1f} s "
        f"({res.iterations} evaluations); knots moved {rep['knot_change_rms_rad']:.3f} rad RMS "
        f"from {start!r}"
    )
    return path


def run_cmd(
    robot: str, gait: str, strides: int, out: str, push: str | None, seed: int,
    video: str | None,
) -> dict:
    """``biped-mj run``: validate everything first, then simulate, then write atomically."""
    from biped_mj.analysis.render import check_video_path, render_rollout
    from biped_mj.gait.trajectory import load_trajectory
    from biped_mj.sim.rollout import simulate

    check_robot(robot)
    p = parse_push(push)
    check_writable_dir(out)
    if video is not None:
        check_video_path(video)
    traj = load_trajectory(gait, robot)  # validated once, here
    ro = simulate(robot, traj, strides, p, seed)
    ro.summary["gait"] = gait
    with atomic_dir(out) as tmp:
        write_npz(tmp / "rollout.npz", **ro.arrays, robot=np.array(robot))
        write_json(tmp / "summary.json", ro.summary)
    if video is not None:
        render_rollout(ro, video)
    s = ro.summary
    print(
        f"robot {robot}: {s['strides_completed']} strides, fell={s['fell']}"
        f"{' (' + s['fall_reason'] + ')' if s['fell'] else ''}, "
        f"speed {s.get('speed_mps', float('nan')):.3f} m/s -> {out}"
    )
    return s


def stability_cmd(robot: str, gait: str, out: str) -> dict:
    """``biped-mj stability``: write stability.json into ``out``."""
    from biped_mj.analysis.stability import floquet

    check_robot(robot)
    check_writable_dir(out)
    result = floquet(robot, gait)
    with atomic_dir(out) as tmp:
        write_json(Path(tmp) / "stability.json", result)
    print(
        f"robot {robot}: largest |Floquet multiplier| = {result['max_abs_multiplier']:.3f} "
        f"({'stable' if result['stable'] else 'UNSTABLE'}) -> {out}/stability.json"
    )
    return result
