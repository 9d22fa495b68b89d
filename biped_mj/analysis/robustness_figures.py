"""Figures of a robustness sweep (``biped_mj.analysis.robustness``): where the robot survives.

For each sweep of a result (``run_sweep``'s object):

- a heat map of survival (fraction of runs, with survivors / runs in each cell) over push
  impulse (x) and push event (y), when the sweep has an axis of a push's impulse
  (``pushes.N.impulse_Ns`` or one of its components) and an axis of its event
  (``pushes.N.at``, alone or linked with its ``offset_s``): ``<sweep>_survival_map.png``;
- a survival curve (survived fraction against the axis value, over every other axis) for every
  other axis but the seeds: ``<sweep>_survival_<axis>.png``. A numeric axis (numbers, or lists
  of numbers of a linked axis: plotted against the first) is drawn against its value, any other
  against its values in sweep order.

For a gain sweep (``biped_mj.analysis.gain_sweep``'s object): a heat map of the whole sweep's
survived fraction over the scaled gain (rows) and its factor (columns, the unscaled reference
as a column of its own), survivors / runs in each cell: ``gain_sweep_map``.

Every file is written atomically (``biped_mj.io.atomic_write``); matplotlib's Agg backend.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from biped_mj.analysis.robustness import (  # noqa: E402
    REPLICATE_AXIS,
    axis_label,
    axis_paths,
    axis_values,
    survival_grid,
    survival_table,
    sweep_runs,
    value_label,
)
from biped_mj.io import atomic_write  # noqa: E402

_IMPULSE = re.compile(r"pushes\.(\d+)\.impulse_Ns(\.[01])?")
_EVENT = re.compile(r"pushes\.(\d+)\.at")


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"), suffix=".png")
    plt.close(fig)
    return path


def slug(axis: str) -> str:
    """An axis key as a file-name part (``sensing.delay_steps`` -> ``sensing_delay_steps``)."""
    return re.sub(r"[^A-Za-z0-9]+", "_", axis).strip("_")[:80] or "axis"


def push_axes(axes: list[str]) -> tuple[str, str] | None:
    """(impulse axis, event axis) of the same push among ``axes``, if both are there."""
    for a in axes:
        imp = [m for p in axis_paths(a) if (m := _IMPULSE.fullmatch(p))]
        if not imp:
            continue
        for b in axes:
            ev = [m for p in axis_paths(b) if (m := _EVENT.fullmatch(p))]
            if b != a and ev and ev[0].group(1) == imp[0].group(1):
                return a, b
    return None


def figure_plan(result: dict[str, Any]) -> list[tuple[str, str, tuple[str, ...], str]]:
    """(kind 'map' or 'curve', sweep name, axes, file name) of every figure of ``result``."""
    plan = []
    for sw in result["sweeps"]:
        axes = [a for a in sw["axes"] if a != REPLICATE_AXIS]
        pair = push_axes(axes)
        if pair is not None:
            plan.append(("map", sw["name"], pair, f"{sw['name']}_survival_map.png"))
        for a in axes:
            if pair is None or a not in pair:
                plan.append(("curve", sw["name"], (a,),
                             f"{sw['name']}_survival_{slug(a)}.png"))
    return plan


def _title(result: dict[str, Any], sweep: str) -> str:
    runs = sweep_runs(result, sweep)
    strides = next(s["strides"] for s in result["sweeps"] if s["name"] == sweep)
    ok = sum(bool(r["survived"]) for r in runs)
    return (f"Robot {result['robot']}, sweep {sweep!r}: {ok} of {len(runs)} runs survive "
            f"{strides} strides")


def survival_map(result: dict[str, Any], sweep: str, x_axis: str, y_axis: str,
                 path: Path) -> Path:
    """Heat map of survival over ``x_axis`` (columns) and ``y_axis`` (rows) of ``sweep``."""
    xs, ys, frac = survival_grid(result, x_axis, y_axis, sweep)
    runs = sweep_runs(result, sweep)
    fig, ax = plt.subplots(figsize=(1.3 * len(xs) + 3.0, 0.55 * len(ys) + 2.2))
    im = ax.imshow(frac, cmap="RdYlGn", vmin=0.0, vmax=1.0, aspect="auto")
    xl = [value_label(x_axis, v) for v in xs]
    yl = [value_label(y_axis, v) for v in ys]
    for i, y in enumerate(ys):
        for j, x in enumerate(xs):
            cell = [r for r in runs if r["point"][x_axis] == x and r["point"][y_axis] == y]
            ok = sum(bool(r["survived"]) for r in cell)
            ax.text(j, i, f"{ok}/{len(cell)}", ha="center", va="center", fontsize=9)
    ax.set_xticks(range(len(xs)), xl, fontsize=8)
    ax.set_yticks(range(len(ys)), yl, fontsize=8)
    ax.set_xlabel(axis_label(x_axis))
    ax.set_ylabel(axis_label(y_axis))
    fig.colorbar(im, ax=ax, label="survived fraction")
    ax.set_title(_title(result, sweep), fontsize=9)
    return _save(fig, path)


def _numeric_x(values: list[Any]) -> list[float] | None:
    """x positions of the values of a numeric axis (a linked one's first entry); None if not."""
    xs = []
    for v in values:
        first = v[0] if isinstance(v, list) and v else v
        if isinstance(first, bool) or not isinstance(first, int | float):
            return None
        xs.append(float(first))
    return xs


def survival_curve(result: dict[str, Any], sweep: str, axis: str, path: Path) -> Path:
    """Survived fraction of ``sweep``'s runs against the values of ``axis``."""
    table = survival_table(result, axis, sweep)
    values = axis_values(sweep_runs(result, sweep), axis)
    by_key = {repr(v): (ok, n) for v, ok, n in table}
    ok_n = [by_key[repr(v)] for v in values]
    frac = np.array([ok / n for ok, n in ok_n])
    xs = _numeric_x(values)
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    if xs is not None:
        order = np.argsort(xs, kind="stable")
        x = np.asarray(xs)[order]
        ax.plot(x, frac[order], "o-", color="C0")
        first, *rest = axis_paths(axis)
        ax.set_xlabel(axis_label(first) + (f" (with {', '.join(map(axis_label, rest))})"
                                           if rest else ""))
        labels = [(x[k], ok_n[i]) for k, i in enumerate(order)]
    else:
        x = np.arange(len(values), dtype=float)
        ax.plot(x, frac, "o-", color="C0")
        ax.set_xticks(x, [value_label(axis, v) for v in values], fontsize=8)
        ax.set_xlabel(axis_label(axis))
        labels = [(x[i], ok_n[i]) for i in range(len(values))]
    for (xi, (ok, n)), f in zip(labels, frac[order] if xs is not None else frac, strict=True):
        ax.annotate(f"{ok}/{n}", (xi, f), textcoords="offset points", xytext=(0, 6),
                    ha="center", fontsize=8)
    if len(x) == 1:
        ax.set_xlim(x[0] - 1.0 if xs is None else x[0] - abs(x[0]) * 0.5 - 1e-9,
                    x[0] + 1.0 if xs is None else x[0] + abs(x[0]) * 0.5 + 1e-9)
    ax.set_ylim(-0.05, 1.12)
    ax.set_ylabel("survived fraction")
    ax.grid(alpha=0.3)
    ax.set_title(_title(result, sweep), fontsize=9)
    return _save(fig, path)


def write_figures(result: dict[str, Any], out: Path) -> list[Path]:
    """Every figure of ``figure_plan`` into the directory ``out``; their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for kind, sweep, axes, name in figure_plan(result):
        if kind == "map":
            paths.append(survival_map(result, sweep, axes[0], axes[1], out / name))
        else:
            paths.append(survival_curve(result, sweep, axes[0], out / name))
    return paths


def gain_sweep_map(result: dict[str, Any], path: Path) -> Path:
    """Heat map of a gain sweep: rows the gains, columns the factors and the unscaled run,
    colour the survived fraction of the whole sweep, survivors / runs in each cell."""
    gains, factors, ref = result["gains"], result["factors"], result["reference"]
    cell = {(e["gain"], e["factor"]): (e["survived"], e["n_runs"]) for e in result["entries"]}
    counts = [[cell[g, f] for f in factors] + [(ref["survived"], ref["n_runs"])] for g in gains]
    frac = np.array([[ok / n if n else np.nan for ok, n in row] for row in counts])
    fig, ax = plt.subplots(figsize=(1.3 * (len(factors) + 1) + 3.0, 0.45 * len(gains) + 2.2))
    im = ax.imshow(frac, cmap="RdYlGn", vmin=0.0, vmax=1.0, aspect="auto")
    for i, row in enumerate(counts):
        for j, (ok, n) in enumerate(row):
            ax.text(j, i, f"{ok}/{n}", ha="center", va="center", fontsize=9)
    ax.set_xticks(range(len(factors) + 1), [f"x {f:g}" for f in factors] + ["unscaled"],
                  fontsize=8)
    ax.set_yticks(range(len(gains)), gains, fontsize=8)
    ax.set_xlabel("gain factor")
    ax.set_ylabel("scaled gain (one at a time)")
    fig.colorbar(im, ax=ax, label="survived fraction")
    names = ", ".join(s["name"] for s in result["sweeps"])
    title = f"Robot {result['robot']}: sweep {names} with one gain scaled"
    ax.set_title(title if len(title) <= 90 else title[:87] + "...", fontsize=9)
    return _save(fig, path)
