"""The figure of a speed-profile run (``sim.profile``): commanded, tracked-gait and measured
stride speed against the stride."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from biped_mj.io import atomic_write  # noqa: E402


def profile_figure(summary: dict[str, Any], path: Path) -> Path:
    """Per-stride speeds (m/s) of ``simulate_profile``'s ``summary`` against the stride, the
    gait switches marked; written atomically to ``path`` (png)."""
    c = np.asarray(summary["commanded_speed_mps"], dtype=float)
    g = np.asarray(summary["gait_speed_mps"], dtype=float)
    m = np.asarray(summary["measured_speed_mps"], dtype=float)
    k = np.arange(c.size)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(k, c, "k--", lw=1.2, label="commanded (profile)")
    ax.step(k, g, "C1", where="mid", lw=1.2, label="family gait tracked")
    if "target_speed_mps" in summary:
        t = np.asarray(summary["target_speed_mps"], dtype=float)
        ax.plot(k, t, "C2", lw=1.0, label="its speed target")
    ax.plot(k, m, "C0.-", ms=3, lw=1.0, label="measured (hip, per stride)")
    for w in summary.get("switches", []):
        ax.axvline(w["stride"], color="0.8", lw=0.8, zorder=0)
    if summary.get("fell"):
        ax.axvline(summary["strides_completed"], color="C3", lw=1.5, label="fall")
    ax.set_xlabel("stride")
    ax.set_ylabel("forward speed (m/s)")
    ax.set_title(f"Robot {summary['robot']}: speed profile {summary['speed_profile']}")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"), suffix=".png")
    plt.close(fig)
    return path
