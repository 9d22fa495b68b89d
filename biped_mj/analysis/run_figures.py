"""Figures of a closed-loop run: tracking, and MuJoCo's measurements against the analytic model."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from biped_mj.analysis.metrics import analytic_on_trajectory
from biped_mj.io import atomic_write  # noqa: E402
from biped_mj.sim.summary import stride_bounds, stride_speeds

JOINTS = ("hip_l", "knee_l", "ankle_l", "hip_r", "knee_r", "ankle_r", "shoulder_l", "shoulder_r")


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"), suffix=".png")
    plt.close(fig)
    return path


def tracking_figure(ro, path: Path, strides: int = 4) -> Path:
    """Left-leg joint references and measured angles over the last ``strides`` strides."""
    a = ro.arrays
    bounds = stride_bounds(a["stride"])
    s0 = bounds[-strides][0] if len(bounds) >= strides else 0
    t = a["t"][s0:]
    fig, axes = plt.subplots(3, 1, figsize=(8, 6.5), sharex=True)
    for ax, j in zip(axes, (0, 1, 2), strict=True):
        unit = "m" if (ro.robot == "II" and j == 1) else "rad"
        ax.plot(t, a["ref_joint"][s0:, j], "k--", lw=1.2, label="reference")
        ax.plot(t, a["qpos"][s0:, 3 + j], "C0", lw=1.2, label="MuJoCo")
        ax.set_ylabel(f"{JOINTS[j]} ({unit})")
        ax.grid(alpha=0.3)
        for k in np.flatnonzero(np.diff(a["phase"][s0:]) != 0):
            ax.axvline(t[k], color="0.85", lw=0.8, zorder=0)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"Robot {ro.robot}: joint tracking (left leg), closed loop in MuJoCo")
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def measured_vs_analytic_figure(ro, path: Path, strides: int = 3) -> Path:
    """Contact-sensor F_n against the analytic model on the simulated trajectory; actuator
    power against the analytic joint power; cumulative energy per stride."""
    a = ro.arrays
    an = analytic_on_trajectory(ro.robot, a)
    free = analytic_on_trajectory(ro.robot, a, pinned_stance=False)
    bounds = stride_bounds(a["stride"])
    s0 = bounds[-strides][0] if len(bounds) >= strides else 0
    t = a["t"][s0:]
    fn_meas = a["grf"][s0:, :, 2].sum(axis=1)
    stance = a["phase"][s0:] == 0
    fn_an = np.where(stance, an["F"][s0:, 1], 0.0)
    p_meas = (a["actuator_force"] * a["actuator_velocity"])[s0:].sum(axis=1)
    p_an = an["power"][s0:]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=False)
    axes[0].plot(t, fn_meas, "C0", lw=1.5, label="MuJoCo contact sensors")
    axes[0].plot(t, fn_an, "k--", lw=1.0, label="analytic, stance model (toe fixed)")
    axes[0].plot(t, free["F"][s0:, 1], "C3:", lw=1.0,
                 label="analytic, floating base (on the sensors' line)")
    # the stance model's spikes at touchdown (toe not yet fixed) would set the scale
    axes[0].set_ylim(-0.15 * fn_meas.max(), 1.3 * fn_meas.max())
    axes[1].set_ylim(1.3 * p_meas.min(), 1.3 * p_meas.max())
    axes[0].set_ylabel("normal GRF (N)")
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"Robot {ro.robot}: measured vs analytic")
    axes[1].plot(t, p_meas, "C1", lw=1.5, label="MuJoCo actuator power")
    axes[1].plot(t, p_an, "k--", lw=1.0, label="analytic joint power, stance model")
    axes[1].set_ylabel("power (W)")
    axes[1].legend(fontsize=8)
    for ax in axes[:2]:
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    dt = float(a["t"][1] - a["t"][0])
    p_all = a["actuator_force"] * a["actuator_velocity"]
    for b0, b1 in bounds[-strides:]:
        tt = a["t"][b0:b1] - a["t"][b0]
        axes[2].plot(tt, np.cumsum(np.abs(p_all[b0:b1]).sum(axis=1)) * dt, "C2", lw=1)
        axes[2].plot(tt, np.cumsum(p_all[b0:b1].sum(axis=1)) * dt, "C3", lw=1)
    axes[2].plot([], [], "C2", label="E_abs = int sum |P| dt")
    axes[2].plot([], [], "C3", label="E_net = int sum P dt")
    axes[2].set_xlabel("time in stride (s)")
    axes[2].set_ylabel("cumulative energy (J)")
    axes[2].legend(fontsize=8)
    axes[2].grid(alpha=0.3)
    return _save(fig, path)


def push_recovery_figure(runs: dict[str, dict[float, object]], path: Path,
                         push_stride: int) -> Path:
    """Per-stride speed after torso pushes, one panel per robot: ``runs[robot][impulse]`` is a
    run with that push (N s) at the apex of stride ``push_stride``'s flight. The issue's band
    2.0 +/- 0.06 m/s is shaded; a run that fell ends with a cross."""
    fig, axes = plt.subplots(1, len(runs), figsize=(5 * len(runs), 3.8), sharey=True,
                             squeeze=False)
    for ax, (robot, by_push) in zip(axes[0], runs.items(), strict=True):
        ax.axhspan(1.94, 2.06, color="0.9", zorder=0, label="2.0 +/- 0.06 m/s")
        ax.axvline(push_stride, color="0.6", lw=0.8, ls=":")
        cmap = plt.get_cmap("coolwarm")
        pushes = sorted(by_push)
        for k, p in enumerate(pushes):
            ro = by_push[p]
            v = stride_speeds(ro.arrays)
            c = cmap(k / max(len(pushes) - 1, 1))
            ax.plot(np.arange(len(v)), v, "-o", ms=2.5, lw=1.2, color=c, label=f"{p:+g} N s")
            if ro.summary["fell"] and len(v):
                ax.plot(len(v) - 1, v[-1], "x", ms=9, mew=2, color=c)
        ax.set_title(f"Robot {robot}: push at stride {push_stride}")
        ax.set_xlabel("stride")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("stride speed (m/s)")
    axes[0, -1].legend(fontsize=7, loc="lower right")
    return _save(fig, path)
