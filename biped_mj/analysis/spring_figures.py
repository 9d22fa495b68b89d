"""The knee-spring sweep's figure: the motors' E_abs per stride against the spring's stiffness
(rest free at each stiffness), one panel per robot, with the co-designed optimum (stiffness and
rest both free) marked and the optimal rest on a second axis (``gait.codesign.stiffness_sweep``,
``optimize_springs``). Units: Robot I N m/rad and rad, Robot II N/m (drawn in kN/m) and m
(drawn in cm).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from biped_mj.io import atomic_write  # noqa: E402

# robot -> (stiffness unit and factor, rest unit and factor) for the axes
_UNITS = {"I": (("N m/rad", 1.0), ("rad", 1.0)), "II": (("kN/m", 1e-3), ("cm", 100.0))}


def spring_sweep_figure(sweeps: dict[str, Sequence[dict[str, Any]]],
                        optima: dict[str, dict[str, Any]], path: Path,
                        speed: float = 2.0,
                        stiffness_max: dict[str, float] | None = None) -> Path:
    """Write the figure of ``sweeps`` (robot -> ``stiffness_sweep`` records) and ``optima``
    (robot -> {"stiffness", "rest", "e_abs_J_per_stride"}, the co-designed spring) to ``path``
    (png); failed solves are drawn as crosses on the axis, ``stiffness_max`` (robot -> the
    co-design's upper stiffness bound, same units as the records) as a dotted line."""
    robots = list(sweeps)
    fig, axes = plt.subplots(1, len(robots), figsize=(5.5 * len(robots), 5.2), squeeze=False)
    for ax, robot in zip(axes[0], robots, strict=True):
        (k_unit, k_f), (r_unit, r_f) = _UNITS.get(robot, (("", 1.0), ("", 1.0)))
        recs = sorted(sweeps[robot], key=lambda r: r["stiffness"])
        ok = [r for r in recs if r["success"]]
        bad = [r["stiffness"] * k_f for r in recs if not r["success"]]
        k = np.array([r["stiffness"] for r in ok]) * k_f
        ax.plot(k, [r["e_abs_J_per_stride"] for r in ok], "o-", color="C0",
                label="E_abs, rest free")
        if bad:
            ax.plot(bad, np.zeros(len(bad)), "x", color="C3", ms=8, clip_on=False,
                    label="not converged")
        if robot in optima:
            o = optima[robot]
            ax.plot([o["stiffness"] * k_f], [o["e_abs_J_per_stride"]], "*", color="C1", ms=16,
                    label=f"co-designed: {o['stiffness'] * k_f:.3g} {k_unit}, rest "
                          f"{o['rest'] * r_f:.3g} {r_unit}, {o['e_abs_J_per_stride']:.0f} J")
        if stiffness_max and robot in stiffness_max:
            ax.axvline(stiffness_max[robot] * k_f, color="0.4", ls=":", lw=1.2,
                       label="stiffness bound")
        ax.set_xlabel(f"knee spring stiffness ({k_unit})")
        ax.set_ylabel("motors' E_abs (J per stride)")
        ax.set_ylim(bottom=0.0)
        ax.set_title(f"Robot {robot}, {speed:g} m/s")
        ax.grid(alpha=0.3)
        rest = [(r["stiffness"] * k_f, r["rest"] * r_f) for r in ok if r["stiffness"] > 0]
        if rest:
            ax2 = ax.twinx()
            ax2.plot(*zip(*rest, strict=True), "s--", color="C2", ms=4, label="optimal rest")
            ax2.set_ylabel(f"optimal rest ({r_unit})", color="C2")
            h1, l1 = ax.get_legend_handles_labels()
            h2, l2 = ax2.get_legend_handles_labels()
            ax.legend(h1 + h2, l1 + l2, fontsize=8, loc="upper center",
                      bbox_to_anchor=(0.5, -0.16), ncol=2)
        else:
            ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    fig.suptitle("Knee springs: the motors' E_abs against stiffness (direct collocation)")
    fig.tight_layout()
    path = Path(path)
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"), suffix=".png")
    plt.close(fig)
    return path
