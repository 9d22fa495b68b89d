"""Gain sweeps: a robustness sweep run again with each tracker gain scaled, one at a time.

The tracker's requirement that each gain of its procedure may move by +-30 % with the
robustness results still met (no knife edges; docs/design.md) is measured here: for each gain
of ``GAINS`` and each factor of ``factors`` (default ``DEFAULT_FACTORS``) the whole sweep (or
suite, e.g. the built-in ``baseline``) runs with that one gain scaled
(``biped_mj.analysis.robustness.run_sweep``'s ``gain_scale``); the unscaled sweep runs once
and is the reference of every cell (and the cell of a factor 1.0).

The result (``gain_sweep.json``): ``reference`` (survived / runs overall and per case, the
unscaled gains) and ``entries``, one per gain x factor in order (gain slowest): ``gain``,
``factor``, ``gain_scale``, the scaled field values (``value``), ``survived``, ``n_runs``,
``cases`` (per case, as the reference's) and ``changed`` (the cases whose survivors differ
from the reference's). ``gain_sweep_markdown`` tabulates it (gain x factor -> survived / runs,
then the changed cases), ``robustness_figures.gain_sweep_map`` draws it.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from biped_mj.analysis.robustness import (
    GAIN_SCALE_MAX,
    GAIN_SCALE_NAMES,
    U_BOUNDS,
    Sweep,
    cases,
    check_gain_scale,
    gains_json,
    run_sweep,
    scaled_gains,
    tracker_gains,
)

# the gains of the tracker's procedure that the sweep scales, one at a time: the output error
# dynamics, the touchdown blend, the contact thresholds and flight guard, the stance force
# bounds, the event gain matrix, and the event input bounds (u_min and u_max together)
GAINS = ("omega", "zeta", "blend_time", "f_on", "f_off", "min_flight", "mu", "f_min",
         "k_event", U_BOUNDS)
DEFAULT_FACTORS = (0.7, 1.3)  # the requirement's +-30 %
GAIN_SWEEP_FORMAT = "biped_mj-gain-sweep"
_FIELDS = {U_BOUNDS: ("u_min", "u_max")}  # the TrackerGains fields a gain name scales


def check_factors(factors: Sequence[Any]) -> tuple[float, ...]:
    """Factors of a gain sweep: a non-empty list of distinct numbers in (0, ``GAIN_SCALE_MAX``];
    one-line ``ValueError`` otherwise."""
    out: list[float] = []
    for f in factors:
        if (isinstance(f, bool) or not isinstance(f, int | float) or not math.isfinite(f)
                or not 0.0 < f <= GAIN_SCALE_MAX):
            raise ValueError(f"gain sweep factor {f!r}; allowed: a number in "
                             f"(0, {GAIN_SCALE_MAX:g}]")
        if float(f) in out:
            raise ValueError(f"gain sweep factor {f!r} repeats; allowed: distinct factors")
        out.append(float(f))
    if not out:
        raise ValueError("gain sweep: no factor given; allowed: e.g. 0.7,1.3")
    return tuple(out)


def parse_factors(text: str) -> tuple[float, ...]:
    """``F1,F2,...`` (``0.7,1.3``) as checked factors (``check_factors``)."""
    values: list[Any] = []
    for part in text.split(","):
        try:
            values.append(float(part))
        except ValueError:
            raise ValueError(f"gain sweep factor {part.strip()!r}; allowed: numbers in "
                             f"(0, {GAIN_SCALE_MAX:g}] separated by commas, e.g. 0.7,1.3"
                             ) from None
    return check_factors(values)


def check_gains(gains: Sequence[str]) -> tuple[str, ...]:
    """Gain names of a gain sweep: a non-empty list of distinct ``GAIN_SCALE_NAMES``."""
    names = tuple(gains)
    if not names:
        raise ValueError("gain sweep: no gain given; allowed: " + ", ".join(GAIN_SCALE_NAMES))
    for n in names:
        check_gain_scale({n: 1.0})
        if names.count(n) > 1:
            raise ValueError(f"gain sweep: gain {n!r} repeats; allowed: distinct gains")
    return names


def _case_rows(result: dict[str, Any]) -> list[dict[str, Any]]:
    return [c._asdict() for c in cases(result)]


def _value(gains: Any, name: str) -> Any:
    fields = _FIELDS.get(name, (name,))
    vals = [gains_json(gains)[f] for f in fields]
    return vals[0] if len(vals) == 1 else dict(zip(fields, vals, strict=True))


def run_gain_sweep(
    robot: str, gait: str, sweep: Sweep | Sequence[Sweep],
    factors: Sequence[float] = DEFAULT_FACTORS, gains: Sequence[str] = GAINS,
    workers: int | None = None, backend: str = "process", scheduler: str | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run ``sweep`` unscaled once, then once per gain of ``gains`` x factor of ``factors``
    with that gain scaled (module docstring); the ``gain_sweep.json`` object, and the
    reference's ``robustness.json`` object under ``reference_result``. Every gain and factor
    (and TrackerGains' check of each scaled set, e.g. f_off < f_on) is checked before any
    run; a tqdm bar counts the sweeps."""
    factors = check_factors(factors)
    gains = check_gains(gains)
    sweeps = [sweep] if isinstance(sweep, Sweep) else list(sweep)
    base = tracker_gains(robot, gait)  # a bad robot or gait fails here
    for g in gains:
        for f in factors:
            scaled_gains(base, {g: f})  # TrackerGains' own error, before any run
    cells = [(g, f) for g in gains for f in factors]
    n_scaled = sum(f != 1.0 for _, f in cells)
    bar = tqdm(total=1 + n_scaled, desc=f"gain sweep robot {robot}", unit="sweep",
               disable=not progress)
    t0 = time.perf_counter()
    kw: dict[str, Any] = dict(workers=workers, backend=backend, scheduler=scheduler,
                              progress=False)
    ref = run_sweep(robot, gait, sweeps, **kw)
    bar.update()
    ref_cases = _case_rows(ref)
    entries = []
    for g, f in cells:
        res = ref if f == 1.0 else run_sweep(robot, gait, sweeps, gain_scale={g: f}, **kw)
        rows = _case_rows(res)
        changed = [{"sweep": c["sweep"], "case": c["case"], "runs": c["runs"],
                    "reference": r["survived"], "survived": c["survived"]}
                   for c, r in zip(rows, ref_cases, strict=True)
                   if c["survived"] != r["survived"]]
        entries.append({
            "gain": g, "factor": f, "gain_scale": {g: f},
            "value": _value(scaled_gains(base, {g: f}), g),
            "survived": res["survived"], "n_runs": res["n_runs"], "cases": rows,
            "changed": changed, "wall_time_s": res["wall_time_s"] if f != 1.0 else 0.0,
        })
        if f != 1.0:
            bar.update()
    bar.close()
    return {
        "format": GAIN_SWEEP_FORMAT, "version": 1, "robot": robot, "gait": gait,
        "sweeps": ref["sweeps"], "gains": list(gains), "factors": list(factors),
        "reference": {"survived": ref["survived"], "n_runs": ref["n_runs"],
                      "cases": ref_cases, "gains": ref["gains"],
                      "wall_time_s": ref["wall_time_s"]},
        "entries": entries, "wall_time_s": time.perf_counter() - t0,
        "backend": ref["backend"], "workers": ref["workers"],
        "reference_result": ref,
    }


def gain_sweep_markdown(result: Mapping[str, Any]) -> str:
    """Markdown of a gain sweep: a table gain x factor -> survived / runs (the unscaled
    reference in its own column), then, per cell, the cases whose survivors changed."""
    factors = result["factors"]
    ref = result["reference"]
    cell = {(e["gain"], e["factor"]): e for e in result["entries"]}
    lines = [f"Robot {result['robot']}, gait {result['gait']}: survived / runs of the whole "
             f"sweep ({', '.join(s['name'] for s in result['sweeps'])}) with one gain scaled; "
             f"unscaled: {ref['survived']} / {ref['n_runs']}.", ""]
    head = ["gain", *(f"x {f:g}" for f in factors), "unscaled"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for g in result["gains"]:
        cells = [f"{cell[g, f]['survived']} / {cell[g, f]['n_runs']}" for f in factors]
        lines.append("| " + " | ".join([g, *cells, f"{ref['survived']} / {ref['n_runs']}"])
                     + " |")
    lines += ["", "Cases that changed against the unscaled run (survived: unscaled -> scaled):",
              ""]
    any_changed = False
    for e in result["entries"]:
        for c in e["changed"]:
            any_changed = True
            lines.append(f"- {e['gain']} x {e['factor']:g}: {c['sweep']} / "
                         f"{c['case']}: {c['reference']} -> {c['survived']} of {c['runs']}")
    if not any_changed:
        lines.append("- none")
    return "\n".join(lines) + "\n"


def write_gain_sweep(result: dict[str, Any], out: str | os.PathLike[str]) -> list[Path]:
    """``gain_sweep.json`` (without ``reference_result``), ``gain_sweep.md`` and
    ``gain_sweep.png`` (``robustness_figures.gain_sweep_map``) into the directory ``out``,
    each atomically; their paths."""
    from biped_mj.analysis.robustness_figures import gain_sweep_map
    from biped_mj.io import atomic_write_text, write_json

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    data = {k: v for k, v in result.items() if k != "reference_result"}
    return [write_json(out / "gain_sweep.json", data),
            atomic_write_text(out / "gain_sweep.md",
                              "# Gain sweep\n\n" + gain_sweep_markdown(result)),
            gain_sweep_map(result, out / "gain_sweep.png")]
