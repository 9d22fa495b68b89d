"""Figures of the inverse-dynamics analysis: the paper's Figs 4-13, a comparison, a stick strip.

Every function takes the outputs of ``analyze.analyze`` (``reference`` dicts with the
``reference.npz`` fields and ``summary`` dicts), keyed by robot name where both robots are
drawn. ``build_*`` return the matplotlib Figure (Agg backend); ``fig_*`` write it as a PNG file
and return its path; ``robot_figure_set`` and ``figure_set`` build a whole set, keyed as
``FIGURE_NAMES``. Every title names the gait drawn (``summary["gait"]``, the gait file's
``name``; or the ``gait`` argument of a function that takes no summary). Time axes run
over the analysed cycle (two strides, leg A = left touching down at t = 0); grey bands mark the
stance phases. Curves are per physical leg (left/right): the paper's labels (links 1-3 = support
leg) swap at every touchdown, which the functions undo with ``support = stride mod 2``.

Joint torques are in MuJoCo's joint sign (``model.JOINT_NAMES``); Robot II's knees are forces.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from biped_mj.params import PARAMS
from biped_mj.robot.model import Biped, col

Array = NDArray[np.float64]

# Human reference for the NGRF figures: peak vertical force in running, body weights
# (Cavanagh & Lafortune 1980, 2.8 BW at 4.5 m/s; Munro, Miller & Fuglevand 1987, about 2.5 BW
# at 3 m/s to 2.8 BW at 5 m/s).
HUMAN_PEAK_BW = (2.5, 2.8)
PAPER_ENERGY_KJ = {"I": 1.108, "II": 0.527}  # paper section 5.2, kJ per stride
LEG_COLORS = {"left": "tab:blue", "right": "tab:red"}
ROBOT_COLORS = {"I": "tab:purple", "II": "tab:green"}

FIGURE_NAMES = {
    "paths": "fig04_hip_ankle_paths.png",
    "feet": "fig05_foot_angles.png",
    "links_I": "fig06_link_angles_robot_i.png",
    "links_II": "fig07_link_angles_robot_ii.png",
    "torques_I": "fig08_joint_torques_robot_i.png",
    "ngrf_I": "fig09_ngrf_robot_i.png",
    "energy_I": "fig10_energy_robot_i.png",
    "torques_II": "fig11_joint_torques_robot_ii.png",
    "ngrf_II": "fig12_ngrf_robot_ii.png",
    "energy_II": "fig13_energy_robot_ii.png",
    "compare": "robot_i_vs_ii.png",
    "strip": "stick_figures.png",
}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _robot(ref: dict[str, Any]) -> str:
    return str(np.asarray(ref["robot"]))


def _shade_stance(ax, ref: dict[str, Any]) -> None:
    t, st = ref["t"], ref["phase"] == 0
    edges = np.flatnonzero(np.diff(st.astype(int)) != 0) + 1
    for seg in np.split(np.arange(len(t)), edges):
        if st[seg[0]]:
            ax.axvspan(t[seg[0]], t[seg[-1]], color="0.92", lw=0, zorder=0)


def _per_leg(ref: dict[str, Any], support_col: int, swing_col: int, x: Array) -> dict[str, Array]:
    """Left and right leg values of a quantity with a support column and a swing column."""
    sup = np.mod(ref["stride"], 2)  # 0: left leg is links 1-3
    left = np.where(sup == 0, x[:, support_col], x[:, swing_col])
    right = np.where(sup == 0, x[:, swing_col], x[:, support_col])
    return {"left": left, "right": right}


def _points(ref: dict[str, Any]) -> dict[str, Array]:
    model = Biped(_robot(ref))
    return model.points(ref["q"])


def gait_label(gait: str | None) -> str:
    """'paper gait', 'consistent gait', ...: the gait of a title."""
    return f"{gait} gait" if gait else "unnamed gait"


def _gait_of(ref: dict[str, Any], summary: dict[str, Any] | None = None,
             gait: str | None = None) -> str | None:
    """The gait's name: ``gait`` if given, else the summary's, else the reference's."""
    if gait is not None:
        return gait
    for d in (summary or {}, ref):
        if d.get("gait") is not None:
            return str(np.asarray(d["gait"]))
    return None


def _save(fig, out_dir: Path, key: str) -> Path:
    path = out_dir / FIGURE_NAMES[key]
    fig.savefig(path, dpi=110, bbox_inches="tight")
    _plt().close(fig)
    return path


# ----------------------------------------------------------------------- Figs 4 and 5
def build_paths(ref: dict[str, Any], gait: str | None = None):
    """Fig 4: hip and ankle paths over one cycle (height against distance, and against time)."""
    plt = _plt()
    pts = _points(ref)
    ank = {
        side: np.column_stack([
            _per_leg(ref, 0, 1, np.column_stack([pts["ankle_s"][:, k], pts["ankle_w"][:, k]]))[
                side] for k in (0, 1)
        ])
        for side in ("left", "right")
    }
    fig, (a0, a1) = plt.subplots(2, 1, figsize=(9, 7))
    a0.plot(pts["hip"][:, 0], pts["hip"][:, 1], "k", label="hip")
    for side in ("left", "right"):
        a0.plot(ank[side][:, 0], ank[side][:, 1], color=LEG_COLORS[side],
                label=f"ankle, {side} leg ({'1' if side == 'left' else '6'} at t = 0)")
    a0.set_xlabel("x (m)")
    a0.set_ylabel("height y (m)")
    a0.set_title("Fig 4: hip and ankle paths over one cycle "
                 f"({gait_label(_gait_of(ref, None, gait))})")
    a0.legend(fontsize=8, loc="center right")
    a0.grid(alpha=0.3)
    _shade_stance(a1, ref)
    a1.plot(ref["t"], pts["hip"][:, 1], "k", label="hip height")
    for side in ("left", "right"):
        a1.plot(ref["t"], ank[side][:, 1], color=LEG_COLORS[side], label=f"{side} ankle height")
    a1.set_xlabel("time t (s)  (grey: stance)")
    a1.set_ylabel("height y (m)")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    return fig


def build_feet(ref: dict[str, Any], gait: str | None = None):
    """Fig 5: foot angles (toe to ankle, from the vertical) over one cycle."""
    plt = _plt()
    feet = _per_leg(ref, col(1), col(6), ref["q"])
    fig, ax = plt.subplots(figsize=(9, 4))
    _shade_stance(ax, ref)
    for side, v in feet.items():
        ax.plot(ref["t"], np.degrees(v), color=LEG_COLORS[side], label=f"{side} foot")
    ax.set_xlabel("time t (s)  (grey: stance)")
    ax.set_ylabel("foot angle from vertical (deg)")
    ax.set_title(f"Fig 5: foot angles q1 / q6 over one cycle "
                 f"({gait_label(_gait_of(ref, None, gait))})")
    ax.legend()
    ax.grid(alpha=0.3)
    return fig


# ----------------------------------------------------------------------- Figs 6 and 7
def build_links(ref: dict[str, Any], gait: str | None = None):
    """Figs 6/7: shank and thigh angles (Robot I) or leg angles and knee slides (Robot II)."""
    plt = _plt()
    robot = _robot(ref)
    q = ref["q"]
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    if robot == "I":
        series = [
            ("shank angle (deg)", _per_leg(ref, col(2), col(5), q), np.degrees),
            ("thigh angle (deg)", _per_leg(ref, col(3), col(4), q), np.degrees),
        ]
        title = "Fig 6: Robot I link angles (links 2-5) over one cycle"
    else:
        series = [
            ("leg angle (deg)", _per_leg(ref, col(2), col(4), q), np.degrees),
            ("knee slide (m, + shortens)", _per_leg(ref, col(3), col(5), q), lambda x: x),
        ]
        title = "Fig 7: Robot II leg angles and knee slides over one cycle"
    for ax, (label, legs, f) in zip(axes, series, strict=True):
        _shade_stance(ax, ref)
        for side, v in legs.items():
            ax.plot(ref["t"], f(v), color=LEG_COLORS[side], label=f"{side} leg")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].plot(ref["t"], np.degrees(q[:, col(7)]), "k--", lw=1, label="torso q7")
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time t (s)  (grey: stance)")
    axes[0].set_title(f"{title} ({gait_label(_gait_of(ref, None, gait))})")
    return fig


# ---------------------------------------------------------------------- Figs 8 and 11
def _joint_legs(ref: dict[str, Any]) -> dict[str, dict[str, Array]]:
    tj = ref["T_joint"]
    return {
        "ankle": _per_leg(ref, 0, 5, tj),
        "knee": _per_leg(ref, 1, 4, tj),
        "hip": _per_leg(ref, 2, 3, tj),
        "shoulder": _per_leg(ref, 6, 7, tj),
    }


def build_torques(ref: dict[str, Any], gait: str | None = None):
    """Figs 8/11: joint torques (and Robot II's knee forces) of both legs and arms."""
    plt = _plt()
    robot = _robot(ref)
    legs = _joint_legs(ref)
    fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True)
    for ax, (joint, v) in zip(axes, legs.items(), strict=True):
        _shade_stance(ax, ref)
        for side, y in v.items():
            ax.plot(ref["t"], y, color=LEG_COLORS[side], label=f"{side} {joint}")
        unit = "N" if robot == "II" and joint == "knee" else "N m"
        kind = "force" if unit == "N" else "torque"
        ax.set_ylabel(f"{joint} {kind} ({unit})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1].set_xlabel("time t (s)  (grey: stance of the leg touching down)")
    n = 8 if robot == "I" else 11
    axes[0].set_title(f"Fig {n}: Robot {robot} joint torques"
                      + (" and knee forces" if robot == "II" else "")
                      + f", {gait_label(_gait_of(ref, None, gait))} (MuJoCo joint sign)")
    return fig


# ---------------------------------------------------------------------- Figs 9 and 12
def build_ngrf(ref: dict[str, Any], summary: dict[str, Any]):
    """Figs 9/12: normal (and tangential) ground reaction force over one cycle, body weights
    on the right axis, the human peak range and the impulse bound."""
    plt = _plt()
    robot = _robot(ref)
    bw = summary["body_weight_N"]
    st = ref["phase"] == 0
    fn = np.where(st, ref["F"][:, 1], np.nan)
    ft = np.where(st, ref["F"][:, 0], np.nan)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    _shade_stance(ax, ref)
    ax.plot(ref["t"], fn, color=ROBOT_COLORS[robot], lw=2, label="F_n (normal)")
    ax.plot(ref["t"], ft, color=ROBOT_COLORS[robot], lw=1, ls="--", label="F_t (tangential)")
    lo, hi = HUMAN_PEAK_BW
    ax.axhspan(lo * bw, hi * bw, color="orange", alpha=0.25,
               label="human peak F_n, 2.5-2.8 BW (3-5 m/s; Munro 1987, Cavanagh 1980)")
    mean = summary["stride_s"] / summary["stance_s"] * bw
    ax.axhline(mean, color="k", lw=0.8, ls=":",
               label=f"impulse bound: mean stance F_n = Mg T_stride/T_stance = {mean:.0f} N")
    ax.set_xlabel("time t (s)  (grey: stance)")
    ax.set_ylabel("ground reaction force (N)")
    sec = ax.secondary_yaxis("right", functions=(lambda f: f / bw, lambda b: b * bw))
    sec.set_ylabel("body weights")
    n = 9 if robot == "I" else 12
    ax.set_title(f"Fig {n}: Robot {robot} ground reaction force, "
                 f"{gait_label(_gait_of(ref, summary))} "
                 f"(peak F_n {summary['ngrf_peak_N']:.0f} N = "
                 f"{summary['ngrf_peak_body_weights']:.2f} BW)")
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(alpha=0.3)
    return fig


# ---------------------------------------------------------------------- Figs 10 and 13
def cumulative_energy(ref: dict[str, Any]) -> dict[str, Array]:
    """Cumulative E_abs, E_pos, E_net (J) over the first stride of ``ref``, with its times;
    midpoint-rule weights as in ``analyze``."""
    model = Biped(_robot(ref))
    m = ref["stride"] == 0
    t, phase = ref["t"][m], ref["phase"][m]
    omega = ref["qd"][m, 2:] @ model.joint_matrix[1:].T
    p = ref["T_joint"][m] * omega
    w = np.empty(len(t))
    for ph in (0, 1):
        sel = phase == ph
        if sel.any():
            seg = t[sel]
            dur = (seg[-1] - seg[0]) * len(seg) / max(len(seg) - 1, 1)
            w[sel] = dur / len(seg)
    return {
        "t": t,
        "abs": np.cumsum(np.abs(p).sum(axis=1) * w),
        "pos": np.cumsum(np.maximum(p, 0.0).sum(axis=1) * w),
        "net": np.cumsum(p.sum(axis=1) * w),
    }


def build_energy(ref: dict[str, Any], summary: dict[str, Any]):
    """Figs 10/13: cumulative actuator energy over one stride, three definitions."""
    plt = _plt()
    robot = _robot(ref)
    e = cumulative_energy(ref)
    fig, ax = plt.subplots(figsize=(9, 4.5))
    stance_end = summary["stance_s"]
    ax.axvspan(0, stance_end, color="0.92", lw=0, zorder=0)
    ax.plot(e["t"], e["abs"], color=ROBOT_COLORS[robot], lw=2,
            label=f"E_abs = int sum|P_j| dt: {summary['energy_abs_J_per_stride']:.0f} J")
    ax.plot(e["t"], e["pos"], color=ROBOT_COLORS[robot], ls="--",
            label=f"E_pos = int sum max(P_j, 0) dt: {summary['energy_pos_J_per_stride']:.0f} J")
    ax.plot(e["t"], e["net"], color="k", lw=1,
            label=f"E_net = int sum P_j dt: {summary['energy_net_J_per_stride']:.0f} J")
    ax.axhline(PAPER_ENERGY_KJ[robot] * 1e3, color="r", ls=":",
               label=f"paper: {PAPER_ENERGY_KJ[robot]:.3f} kJ per stride")
    ax.set_xlabel("time in the stride (s)  (grey: stance)")
    ax.set_ylabel("cumulative energy (J)")
    n = 10 if robot == "I" else 13
    ax.set_title(f"Fig {n}: Robot {robot} actuator energy over one stride "
                 f"({gait_label(_gait_of(ref, summary))})")
    ax.legend(fontsize=8, loc="upper left")
    ax.grid(alpha=0.3)
    return fig


# ------------------------------------------------------------------------ comparison
def build_compare(ref_by_robot: dict[str, dict], summary_by_robot: dict[str, dict]):
    """Robot I vs Robot II: energy per stride (three definitions and the paper's numbers),
    F_n over a stride, and the peak joint efforts."""
    plt = _plt()
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(13, 4.8))
    robots = [r for r in ("I", "II") if r in summary_by_robot]
    gaits = _gaits_title(robots, ref_by_robot, summary_by_robot)
    kinds = [("energy_abs_J_per_stride", "E_abs"), ("energy_pos_J_per_stride", "E_pos"),
             ("energy_net_J_per_stride", "E_net")]
    x = np.arange(len(kinds) + 1)
    width = 0.38
    for i, r in enumerate(robots):
        vals = [summary_by_robot[r][k] for k, _ in kinds] + [PAPER_ENERGY_KJ[r] * 1e3]
        bars = a0.bar(x + (i - 0.5) * width, vals, width, color=ROBOT_COLORS[r],
                      label=f"Robot {r}")
        a0.bar_label(bars, fmt="%.0f", fontsize=7)
    a0.set_xticks(x, [lbl for _, lbl in kinds] + ["paper"])
    a0.set_ylabel("energy per stride (J)")
    if len(robots) == 2:
        ratio = (summary_by_robot["I"]["energy_abs_J_per_stride"]
                 / summary_by_robot["II"]["energy_abs_J_per_stride"])
        a0.set_title(f"Energy per stride: E_abs ratio I/II = {ratio:.2f} (paper 2.10)")
    else:
        a0.set_title("Energy per stride")
    a0.legend()
    a0.grid(alpha=0.3, axis="y")
    for r in robots:
        ref = ref_by_robot[r]
        m = (ref["stride"] == 0) & (ref["phase"] == 0)
        a1.plot(ref["t"][m], ref["F"][m, 1], color=ROBOT_COLORS[r], lw=2,
                label=f"Robot {r}: peak {summary_by_robot[r]['ngrf_peak_N']:.0f} N")
    if robots:
        bw = summary_by_robot[robots[0]]["body_weight_N"]
        a1.axhspan(HUMAN_PEAK_BW[0] * bw, HUMAN_PEAK_BW[1] * bw, color="orange", alpha=0.25,
                   label="human peak 2.5-2.8 BW")
    if len(robots) == 2:
        ratio = summary_by_robot["I"]["ngrf_peak_N"] / summary_by_robot["II"]["ngrf_peak_N"]
        a1.set_title(f"Normal ground force in stance: peak ratio I/II = {ratio:.2f} (paper ~4)")
    else:
        a1.set_title("Normal ground force in stance")
    fig.suptitle(f"Robot I vs Robot II: {gaits}")
    a1.set_xlabel("time from touchdown (s)")
    a1.set_ylabel("F_n (N)")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    return fig


# ------------------------------------------------------------------------- stick strip
def stick_lines(robot: str, q: Array) -> list[tuple[str, Array]]:
    """Line segments of a stick figure at one pose ``q`` (11,): (role, (k, 2) points)."""
    model = Biped(robot)
    p = {k: v[0] for k, v in model.points(q[None]).items()}
    body = PARAMS.body
    u = lambda a: np.array([-np.sin(a), np.cos(a)])  # noqa: E731
    head = p["hip"] + body.torso_with_head * u(q[col(7)])
    arm8 = p["shoulder"] - body.arm.l * u(q[col(8)])
    arm9 = p["shoulder"] - body.arm.l * u(q[col(9)])
    return [
        ("support", np.array([p["toe_s"], p["ankle_s"], p["knee_s"], p["hip"]])),
        ("swing", np.array([p["hip"], p["knee_w"], p["ankle_w"], p["toe_w"]])),
        ("torso", np.array([p["hip"], head])),
        ("arm", np.array([p["shoulder"], arm8])),
        ("arm", np.array([p["shoulder"], arm9])),
    ]


def build_strip(ref_by_robot: dict[str, dict], frames: int = 12,
                gaits: dict[str, str | None] | None = None):
    """Stick figures over one cycle for each robot (support leg solid, swing leg lighter);
    ``gaits`` the gait's name by robot (else the reference's)."""
    plt = _plt()
    robots = [r for r in ("I", "II") if r in ref_by_robot]
    fig, axes = plt.subplots(len(robots), 1, figsize=(14, 3.6 * len(robots)), squeeze=False)
    styles = {"support": ("tab:blue", 2.5), "swing": ("tab:red", 1.8), "torso": ("k", 3.0),
              "arm": ("0.4", 1.5)}
    for ax, r in zip(axes[:, 0], robots, strict=True):
        ref = ref_by_robot[r]
        idx = np.linspace(0, len(ref["t"]) - 1, frames).astype(int)
        spread = 0.55  # m of extra spacing per frame, so the figures do not overlap
        for j, i in enumerate(idx):
            dx = spread * j
            for role, pts in stick_lines(r, ref["q"][i]):
                color, lw = styles[role]
                ax.plot(pts[:, 0] + dx, pts[:, 1], color=color, lw=lw,
                        solid_capstyle="round")
            ax.text(ref["q"][i, 0] + dx, -0.12, f"{ref['t'][i]:.2f} s"
                    + (" st" if ref["phase"][i] == 0 else " fl"), ha="center", fontsize=7)
        ax.axhline(0.0, color="0.5", lw=1)
        ax.set_aspect("equal")
        ax.set_ylim(-0.2, 2.0)
        ax.set_xlabel(f"x (m), each frame shifted by {spread} m x frame number")
        ax.set_ylabel("y (m)")
        gait = _gait_of(ref, None, (gaits or {}).get(r))
        ax.set_title(f"Robot {r}: {gait_label(gait)} over one cycle (blue: support leg = "
                     "links 1-3, red: swing leg; st stance, fl flight)")
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------- writing the figures
def _gaits_title(robots: list[str], ref_by_robot: dict[str, dict],
                 summary_by_robot: dict[str, dict]) -> str:
    """'paper gait' when every robot's is the same, else 'Robot I consistent gait, ...'."""
    names = {r: _gait_of(ref_by_robot.get(r, {}), summary_by_robot.get(r)) for r in robots}
    if len(set(names.values())) == 1:
        return gait_label(next(iter(names.values()), None))
    return ", ".join(f"Robot {r} {gait_label(g)}" for r, g in names.items())


def fig_paths(ref: dict[str, Any], out_dir: Path, gait: str | None = None) -> Path:
    """Fig 4 as a PNG file in ``out_dir``."""
    return _save(build_paths(ref, gait), Path(out_dir), "paths")


def fig_feet(ref: dict[str, Any], out_dir: Path, gait: str | None = None) -> Path:
    """Fig 5 as a PNG file in ``out_dir``."""
    return _save(build_feet(ref, gait), Path(out_dir), "feet")


def fig_links(ref: dict[str, Any], out_dir: Path, gait: str | None = None) -> Path:
    """Fig 6 or 7 as a PNG file in ``out_dir``."""
    return _save(build_links(ref, gait), Path(out_dir), f"links_{_robot(ref)}")


def fig_torques(ref: dict[str, Any], out_dir: Path, gait: str | None = None) -> Path:
    """Fig 8 or 11 as a PNG file in ``out_dir``."""
    return _save(build_torques(ref, gait), Path(out_dir), f"torques_{_robot(ref)}")


def fig_ngrf(ref: dict[str, Any], summary: dict[str, Any], out_dir: Path) -> Path:
    """Fig 9 or 12 as a PNG file in ``out_dir``."""
    return _save(build_ngrf(ref, summary), Path(out_dir), f"ngrf_{_robot(ref)}")


def fig_energy(ref: dict[str, Any], summary: dict[str, Any], out_dir: Path) -> Path:
    """Fig 10 or 13 as a PNG file in ``out_dir``."""
    return _save(build_energy(ref, summary), Path(out_dir), f"energy_{_robot(ref)}")


def fig_compare(ref_by_robot: dict[str, dict], summary_by_robot: dict[str, dict],
                out_dir: Path) -> Path:
    """The Robot I vs Robot II comparison as a PNG file in ``out_dir``."""
    return _save(build_compare(ref_by_robot, summary_by_robot), Path(out_dir), "compare")


def fig_strip(ref_by_robot: dict[str, dict], out_dir: Path, frames: int = 12,
              gaits: dict[str, str | None] | None = None) -> Path:
    """The stick-figure strip as a PNG file in ``out_dir``."""
    return _save(build_strip(ref_by_robot, frames, gaits), Path(out_dir), "strip")


def robot_figure_set(ref: dict[str, Any], summary: dict[str, Any]) -> dict[str, Any]:
    """The Figures of one robot (Figs 4, 5, its link, torque, NGRF and energy figures), keyed
    as ``FIGURE_NAMES``; the caller saves or closes them."""
    robot, gait = _robot(ref), _gait_of(ref, summary)
    return {
        "paths": build_paths(ref, gait), "feet": build_feet(ref, gait),
        f"links_{robot}": build_links(ref, gait), f"torques_{robot}": build_torques(ref, gait),
        f"ngrf_{robot}": build_ngrf(ref, summary), f"energy_{robot}": build_energy(ref, summary),
    }


def figure_set(ref_by_robot: dict[str, dict],
               summary_by_robot: dict[str, dict]) -> dict[str, Any]:
    """All Figures for the robots given (``{"I": ref, "II": ref}``): Figs 4-13 (Figs 4 and 5
    of the first robot), the Robot I vs Robot II comparison and the stick-figure strip, keyed
    as ``FIGURE_NAMES``; the caller saves or closes them."""
    robots = [r for r in ("I", "II") if r in ref_by_robot]
    if not robots:
        raise ValueError("paper_figures needs at least one robot's analysis; allowed keys: I, II")
    figs = robot_figure_set(ref_by_robot[robots[0]], summary_by_robot[robots[0]])
    for r in robots[1:]:
        ref, summary = ref_by_robot[r], summary_by_robot[r]
        gait = _gait_of(ref, summary)
        figs.update({
            f"links_{r}": build_links(ref, gait), f"torques_{r}": build_torques(ref, gait),
            f"ngrf_{r}": build_ngrf(ref, summary), f"energy_{r}": build_energy(ref, summary),
        })
    figs["compare"] = build_compare(ref_by_robot, summary_by_robot)
    figs["strip"] = build_strip(
        ref_by_robot, gaits={r: _gait_of(ref_by_robot[r], summary_by_robot.get(r))
                             for r in robots},
    )
    return figs


def _save_all(figs: dict[str, Any], out: Path) -> list[Path]:
    paths: list[Path] = []
    try:
        for key in list(figs):
            paths.append(_save(figs.pop(key), out, key))
    finally:
        for fig in figs.values():  # left unsaved by an error: closed all the same
            _plt().close(fig)
    return paths


def robot_figures(ref: dict[str, Any], summary: dict[str, Any],
                  out_dir: str | os.PathLike[str]) -> list[Path]:
    """The figures of one robot (``robot_figure_set``) written into ``out_dir``; their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return _save_all(robot_figure_set(ref, summary), out)


def paper_figures(ref_by_robot: dict[str, dict], summary_by_robot: dict[str, dict],
                  out_dir: str | os.PathLike[str]) -> list[Path]:
    """All figures for the robots given (``figure_set``) written into ``out_dir``; returns
    the paths written, sorted."""
    out = Path(out_dir)
    if not [r for r in ("I", "II") if r in ref_by_robot]:
        raise ValueError("paper_figures needs at least one robot's analysis; allowed keys: I, II")
    out.mkdir(parents=True, exist_ok=True)
    return sorted(set(_save_all(figure_set(ref_by_robot, summary_by_robot), out)))


if __name__ == "__main__":  # python -m biped_mj.analysis.paper_figures OUT_DIR: the paper gait's
    import sys

    from biped_mj.analysis.inverse_dynamics import analyze

    results = {r: analyze(r, "paper") for r in ("I", "II")}
    written = paper_figures({r: v[0] for r, v in results.items()},
                            {r: v[1] for r, v in results.items()},
                            sys.argv[1] if len(sys.argv) > 1 else "renders")
    for p in written:
        print(f"wrote {p}")
