"""Robustness sweeps: a base scenario and axes, every combination run closed loop, in parallel.

A sweep (JSON)::

    {"name": "pushes",
     "base": {...a scenario (biped_mj.sim.scenario)...},
     "axes": {"pushes.0.impulse_Ns": [[-20, 0], [-10, 0], [10, 0], [20, 0]],
              "pushes.0.at,pushes.0.offset_s": [["apex", 0.0], ["liftoff", 0.02]],
              "seed": [0, 1, 2]},
     "strides": 30}

Each axis is a dotted path into the scenario and its values; a key of several comma-separated
paths is one *linked* axis whose every value is a list of one value per path (a push event and
its offset, or the angle and rate noise, change together). The runs are the product of the
axes, in a fixed order (the first axis varies slowest). ``name`` (letters, digits, ``_``, ``-``)
names the sweep in the results and the figures' file names, ``description`` is free text.

A sweep file holds one sweep, or a *suite* of several, each with its own axes (a product of
axes cannot express "pushes, or else noise, or else a step"): ``{"description": ...,
"sweeps": [sweep, sweep, ...], "strides": 30}`` (``strides`` there is the default of the sweeps
that give none; names must differ). ``load_sweeps`` reads either kind; the built-in files
(``BUILTIN_DIR``: ``baseline`` is the tracker's baseline, ``baseline_sweeps``) may be named
without their path or ``.json``.

A run *survives* when it completes its strides without a fall or an instability. Runs are
independent, so they go to a backend:

- ``serial``: one after another in this process (``workers`` 1);
- ``process`` (default): a local process pool (``concurrent.futures``, spawned workers), each
  worker loading the compiled kernels from numba's on-disk cache once (compiled in this process
  first when the cache is not fresh, so workers never compile or race to write it);
- ``dask``: a Dask distributed cluster (``pip install 'biped_mj[dask]'``): the one at
  ``scheduler`` (``tcp://host:8786``; its workers need the same biped_mj installed, and a gait
  given as a file must exist at the same path there), or a local one of ``workers`` processes
  started for the sweep. Dask is pure Python, starts a local cluster in seconds, and the same
  client code runs on SSH, Kubernetes or batch-queue clusters (dask-jobqueue), which is why it
  is the engine here rather than Ray, whose runtime is far heavier for runs of a second each.

Every run is deterministic given its scenario, and results are collected by run index, so
``robustness.json``'s runs are the same whatever the backend and the number of workers (only
the ``wall_time_s`` fields differ).

Gain scales: ``run_sweep(..., gain_scale={"omega": 1.3})`` runs every point with the tracker's
gains (``controllers.gains.TrackerGains``, the gait's own from ``biped_mj.sim.eventgains``)
multiplied field by field (``GAIN_SCALE_NAMES``; ``u_bounds`` scales both event input bounds
``u_min`` and ``u_max``, ``k_event`` the whole event gain matrix). Each field is scaled alone:
``f_min`` is its own field (``derive_gains`` sets it equal to ``f_on``), so scaling ``f_on``
leaves it. Workers receive the scale (a dict) and build the scaled tracker themselves, so every
backend runs the same gains; the result records the scale (``gain_scale``) and the gains the
runs used (``gains``), enough to run it again. A scale of 1.0 runs exactly the unscaled gains
(x * 1.0 == x), so its runs equal the unscaled ones bit for bit.
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import itertools
import json
import math
import multiprocessing
import os
import re
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from tqdm import tqdm

from biped_mj.gait.spec import TRACKED_GAIT
from biped_mj.gait.trajectory import GaitTrajectory
from biped_mj.io import read_json
from biped_mj.params import check_robot
from biped_mj.sim.rules import SimulationError
from biped_mj.sim.scenario import Scenario

if TYPE_CHECKING:
    from controllers.gains import TrackerGains

BACKENDS = ("serial", "process", "dask")
DEFAULT_STRIDES = 30  # strides per run: a push at stride 10 has 20 strides to recover
SPEED_STRIDES = 5  # the speed of a run is the mean of its last this many complete strides
MAX_RUNS = 100_000  # a sweep larger than this is refused (a typo in an axis, most likely)
REPLICATE_AXIS = "seed"  # the axis of repetitions: not a case, not a curve
BUILTIN_DIR = Path(__file__).resolve().parents[1] / "scenarios"  # built-in sweep files
BASELINE = "baseline"  # the tracker's baseline suite (BUILTIN_DIR / "baseline.json")
RESULT_FORMAT = "biped_mj-robustness"
# the TrackerGains fields a gain scale may multiply (the procedure's gains; not the operating
# point x_ref, u_ff, v_target), and U_BOUNDS: u_min and u_max together
U_BOUNDS = "u_bounds"
GAIN_SCALE_NAMES = ("omega", "zeta", "blend_time", "f_on", "f_off", "min_flight", "mu", "f_min",
                    "k_event", "u_min", "u_max", U_BOUNDS, "ramp_strides")
_TUPLE_GAINS = ("u_min", "u_max")  # tuple fields that TrackerGains.scaled does not scale
GAIN_SCALE_MAX = 10.0  # the largest factor allowed: beyond 10x is a typo more likely than a test
_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def axis_paths(axis: str) -> list[str]:
    """The scenario paths of an axis key (several for a linked axis ``"a,b"``)."""
    return [p.strip() for p in axis.split(",")]


@dataclass(frozen=True)
class Sweep:
    """A named base scenario and its axes (module docstring)."""

    base: Scenario
    axes: tuple[tuple[str, tuple[Any, ...]], ...]
    strides: int = DEFAULT_STRIDES
    name: str = "sweep"
    description: str = ""

    @classmethod
    def from_json(cls, data: Any, where: str = "sweep", name: str = "sweep",
                  strides: int = DEFAULT_STRIDES) -> Sweep:
        """Parse and check a sweep object: every axis path and value is tried on the base.
        ``name`` and ``strides`` are the defaults of an object that gives none."""
        if not isinstance(data, dict):
            raise ValueError(f"{where}: expected a JSON object, got {type(data).__name__}")
        allowed = ("name", "description", "base", "axes", "strides")
        unknown = sorted(set(data) - set(allowed))
        if unknown:
            raise ValueError(f"{where}: unknown key {unknown[0]!r}; allowed: "
                             + ", ".join(allowed))
        name = data.get("name", name)
        if not isinstance(name, str) or not _NAME.match(name):
            raise ValueError(f"{where}: name = {name!r}; allowed: 1-64 letters, digits, _ or -")
        description = data.get("description", "")
        if not isinstance(description, str):
            raise ValueError(f"{where}: description = {description!r}; allowed: a string")
        try:
            base = Scenario.from_json(data.get("base", {}))
        except ValueError as e:
            raise ValueError(f"{where}: base {e}") from None
        raw = data.get("axes", {})
        if not isinstance(raw, dict) or not all(isinstance(v, list) and v for v in raw.values()):
            raise ValueError(f"{where}: axes must be an object of path: [values...] (non-empty)")
        strides = data.get("strides", strides)
        if isinstance(strides, bool) or not isinstance(strides, int) or not 1 <= strides <= 1000:
            raise ValueError(f"{where}: strides = {strides!r}; allowed: an integer in [1, 1000]")
        axes = tuple((str(k), tuple(v)) for k, v in raw.items())
        n = math.prod(len(v) for _, v in axes)
        if n > MAX_RUNS:
            raise ValueError(f"{where}: {n} runs; allowed: at most {MAX_RUNS}")
        seen: set[str] = set()
        for key, values in axes:  # every value valid on its own: fail before any run
            paths = axis_paths(key)
            if len(set(paths)) != len(paths) or seen & set(paths) or not all(paths):
                raise ValueError(f"{where}: axis {key!r}: each path may appear in one axis once")
            seen |= set(paths)
            for v in values:
                if len(paths) > 1 and not (isinstance(v, list) and len(v) == len(paths)):
                    raise ValueError(f"{where}: linked axis {key!r} value {v!r}; allowed: a "
                                     f"list of {len(paths)} values, one per path")
                try:
                    _apply(base, key, v)
                except ValueError as e:
                    raise ValueError(f"{where}: axis {key!r} value {v!r}: {e}") from None
        return cls(base, axes, strides, name, description)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"name": self.name}
        if self.description:
            out["description"] = self.description
        out.update(base=self.base.to_json(), axes={k: list(v) for k, v in self.axes},
                   strides=self.strides)
        return out

    @property
    def n_runs(self) -> int:
        return math.prod(len(v) for _, v in self.axes)

    def points(self) -> list[dict[str, Any]]:
        """The axis values of each run, in run order."""
        names = [k for k, _ in self.axes]
        return [dict(zip(names, combo, strict=True))
                for combo in itertools.product(*(v for _, v in self.axes))]

    def scenarios(self) -> list[Scenario]:
        """The scenario of each run, in run order (``ValueError`` naming the sweep and the
        point for a combination that is invalid although each value is valid alone)."""
        out = []
        for point in self.points():
            s = self.base
            try:
                for key, v in point.items():
                    s = _apply(s, key, v)
            except ValueError as e:
                raise ValueError(f"sweep {self.name!r} point {point}: {e}") from None
            out.append(s)
        return out

    def with_axis(self, key: str, values: Sequence[Any]) -> Sweep:
        """A copy with axis ``key``'s values replaced (or the axis added at the end)."""
        axes = dict(self.axes)
        axes[key] = tuple(values)
        return replace(self, axes=tuple(axes.items()))


def _apply(s: Scenario, key: str, value: Any) -> Scenario:
    paths = axis_paths(key)
    if len(paths) == 1:
        return s.replace(paths[0], value)
    for p, v in zip(paths, value, strict=True):
        s = s.replace(p, v)
    return s


# ------------------------------------------------------------------------------ sweep files
def sweep_file(path: str | os.PathLike[str]) -> Path:
    """The file of ``path``: itself, or a built-in sweep file named without path or .json."""
    p = Path(path)
    if not p.exists() and p.parent == Path(".") and (BUILTIN_DIR / f"{p.name}.json").is_file():
        return BUILTIN_DIR / f"{p.name}.json"
    return p


def parse_sweeps(data: Any, where: str = "sweep", name: str = "sweep") -> list[Sweep]:
    """A sweep or a suite object (module docstring) as a list of sweeps."""
    if isinstance(data, dict) and "sweeps" in data:
        allowed = ("description", "sweeps", "strides")
        unknown = sorted(set(data) - set(allowed))
        if unknown:
            raise ValueError(f"{where}: unknown key {unknown[0]!r} in a suite; allowed: "
                             + ", ".join(allowed))
        items, strides = data["sweeps"], data.get("strides", DEFAULT_STRIDES)
        if not isinstance(items, list) or not items:
            raise ValueError(f"{where}: sweeps must be a non-empty list of sweep objects")
        sweeps = [Sweep.from_json(x, f"{where} sweeps.{i}", name=f"{name}{i}", strides=strides)
                  for i, x in enumerate(items)]
        names = [s.name for s in sweeps]
        dup = next((n for n in names if names.count(n) > 1), None)
        if dup is not None:
            raise ValueError(f"{where}: sweep name {dup!r} repeats; allowed: distinct names")
        total = sum(s.n_runs for s in sweeps)
        if total > MAX_RUNS:
            raise ValueError(f"{where}: {total} runs; allowed: at most {MAX_RUNS}")
        return sweeps
    return [Sweep.from_json(data, where, name=name)]


def load_sweeps(path: str | os.PathLike[str]) -> list[Sweep]:
    """Read a sweep or suite file (or a built-in one by name); one-line ``ValueError`` for a
    missing or invalid one. A single sweep without a name is named after the file."""
    p = sweep_file(path)
    where = f"sweep file {os.fspath(path)!r}"
    if not p.is_file():
        builtin = ", ".join(sorted(f.stem for f in BUILTIN_DIR.glob("*.json")))
        raise ValueError(f"{where}: no such file; allowed: a sweep JSON file or a built-in "
                         f"one ({builtin})")
    data = read_json(p, where)
    stem = re.sub(r"[^A-Za-z0-9_-]", "_", p.stem)[:64] or "sweep"
    return parse_sweeps(data, where, name=stem)


def load_sweep(path: str | os.PathLike[str]) -> Sweep:
    """Read a file of one sweep (``load_sweeps`` for suites too)."""
    sweeps = load_sweeps(path)
    if len(sweeps) != 1:
        raise ValueError(f"sweep file {os.fspath(path)!r} holds {len(sweeps)} sweeps; "
                         "allowed here: one (load_sweeps reads suites)")
    return sweeps[0]


def check_bodies(robot: str, scenarios: Iterable[Scenario]) -> None:
    """One-line ``ValueError`` if a scenario names a body ``robot`` does not have (pushes,
    ``plant.body_mass_scale``): before any run, not in a worker half-way through."""
    from biped_mj.robot.mjcf import scene_model

    named: dict[str, str] = {}
    for s in scenarios:
        for p in s.pushes:
            named.setdefault(p.body, "pushes.body")
        for b in s.plant.body_mass_scale:
            named.setdefault(b, "plant.body_mass_scale")
    if not named:
        return
    m = scene_model(robot)
    bodies = {m.body(i).name for i in range(1, m.nbody)}
    for name, where in named.items():
        if name not in bodies:
            raise ValueError(f"scenario: {where} names body {name!r}, which robot {robot} does "
                             f"not have; allowed: {', '.join(sorted(bodies))}")


# ------------------------------------------------------------------------------ gain scales
def check_gain_scale(scale: Mapping[str, Any] | None) -> dict[str, float]:
    """A gain scale (TrackerGains field -> factor; None: none) checked: each name one of
    ``GAIN_SCALE_NAMES``, each factor a number in (0, ``GAIN_SCALE_MAX``], ``u_bounds`` not
    together with ``u_min`` or ``u_max``. A copy in ``GAIN_SCALE_NAMES`` order; one-line
    ``ValueError`` otherwise."""
    if scale is None:
        return {}
    if not isinstance(scale, Mapping):
        raise ValueError(f"gain scale {scale!r}; allowed: a mapping of gain name to factor")
    for name, f in scale.items():
        if name not in GAIN_SCALE_NAMES:
            raise ValueError(f"gain scale: unknown gain {name!r}; allowed: "
                             + ", ".join(GAIN_SCALE_NAMES))
        if (isinstance(f, bool) or not isinstance(f, int | float) or not math.isfinite(f)
                or not 0.0 < f <= GAIN_SCALE_MAX):
            raise ValueError(f"gain scale: {name} = {f!r}; allowed: a factor in "
                             f"(0, {GAIN_SCALE_MAX:g}]")
    if U_BOUNDS in scale and set(_TUPLE_GAINS) & set(scale):
        raise ValueError(f"gain scale: {U_BOUNDS} scales u_min and u_max; allowed: it or them, "
                         "not both")
    return {n: float(scale[n]) for n in GAIN_SCALE_NAMES if n in scale}


def parse_gain_scale(text: str) -> dict[str, float]:
    """``NAME=F[,NAME=F...]`` (``omega=1.3,zeta=0.7``) as a checked gain scale
    (``check_gain_scale``); a name given twice is refused."""
    scale: dict[str, Any] = {}
    for part in text.split(","):
        name, eq, value = part.strip().partition("=")
        name = name.strip()
        try:
            f = float(value)
        except ValueError:
            f = None
        if not eq or not name or f is None:
            raise ValueError(f"gain scale {part.strip()!r}; allowed: NAME=FACTOR[,NAME=FACTOR"
                             f"...], NAME one of {', '.join(GAIN_SCALE_NAMES)}")
        if name in scale:
            raise ValueError(f"gain scale: {name!r} given twice; allowed: each gain once")
        scale[name] = f
    return check_gain_scale(scale)


def gain_scale_text(scale: Mapping[str, float]) -> str:
    """A gain scale as ``parse_gain_scale`` reads it ('' for none)."""
    return ",".join(f"{n}={f:g}" for n, f in scale.items())


def scaled_gains(gains: TrackerGains, scale: Mapping[str, Any] | None) -> TrackerGains:
    """``gains`` with the fields of ``scale`` multiplied (``check_gain_scale``): the scalars
    and ``k_event`` by ``TrackerGains.scaled``, ``u_min``/``u_max`` (``u_bounds``: both)
    element by element. TrackerGains' own check of the result (f_off < f_on, ...) as a one-line
    ``ValueError`` naming the scale."""
    scale = check_gain_scale(scale)
    if not scale:
        return gains
    factors = dict(scale)
    if U_BOUNDS in factors:
        f = factors.pop(U_BOUNDS)
        factors.update({n: f for n in _TUPLE_GAINS})
    tuples = {n: tuple(f * x for x in getattr(gains, n))
              for n in _TUPLE_GAINS if (f := factors.pop(n, None)) is not None}
    try:
        return replace(gains.scaled(**factors), **tuples)
    except ValueError as e:
        raise ValueError(f"gain scale {gain_scale_text(scale)}: {e}") from None


def tracker_gains(robot: str, gait: str | GaitTrajectory,
                  scale: Mapping[str, Any] | None = None) -> TrackerGains:
    """The gains the closed loop runs ``gait`` on ``robot`` with (the gait's event gains,
    ``biped_mj.sim.eventgains.event_gains``, cached on disk), scaled by ``scale``."""
    from biped_mj.gait.trajectory import load_trajectory
    from biped_mj.sim.eventgains import event_gains
    from biped_mj.sim.rollout import ClosedLoop

    traj = gait if isinstance(gait, GaitTrajectory) else load_trajectory(gait, robot)
    return scaled_gains(event_gains(robot, traj, ClosedLoop), scale)


def gains_json(gains: TrackerGains) -> dict[str, Any]:
    """``gains`` as JSON (tuples as lists): ``TrackerGains(**gains_json(g))`` rebuilds it
    once the lists are tuples again."""
    return json.loads(json.dumps(asdict(gains)))


def gain_factory(robot: str, gait: str, scale: Mapping[str, Any] | None
                 ) -> Callable[..., Any] | None:
    """A ``controller_factory`` of ``simulate``: the tracker with ``tracker_gains(robot,
    gait, scale)`` (None for no scale: ``simulate``'s own tracker)."""
    scale = check_gain_scale(scale)
    if not scale:
        return None
    gains = _scaled_gains_cached(robot, gait, tuple(scale.items()))
    from controllers.tracker import RunningTracker

    def factory(model: Any, table: Any, limits: Any) -> RunningTracker:
        return RunningTracker(model, table, limits, gains)

    return factory


@functools.lru_cache(maxsize=8)
def _scaled_gains_cached(robot: str, gait: str, items: tuple[tuple[str, float], ...]
                         ) -> TrackerGains:
    return tracker_gains(robot, gait, dict(items))  # once per worker, not once per run


# ------------------------------------------------------------------------------------- runs
def run_one(robot: str, gait: str, strides: int, scenario_json: dict[str, Any],
            gain_scale: Mapping[str, float] | None = None) -> dict[str, Any]:
    """One run of a sweep (a top-level function, so any backend can ship it): its record.
    ``gain_scale``: the tracker's gains scaled (``gain_factory``; None or empty: unscaled)."""
    from biped_mj.sim.rollout import simulate
    from biped_mj.sim.summary import stride_speeds

    scenario = Scenario.from_json(scenario_json)
    record: dict[str, Any] = {"scenario": scenario.to_json()}
    factory = gain_factory(robot, gait, gain_scale)
    t0 = time.perf_counter()
    try:
        ro = simulate(robot, gait, strides, scenario=scenario, progress=False,
                      controller_factory=factory)
    except SimulationError as e:
        record.update(survived=False, strides_completed=None, speed_last5_mps=None,
                      fall_reason=f"unstable: {str(e).split(';')[0]}",
                      wall_time_s=time.perf_counter() - t0)
        return record
    s = ro.summary
    v = stride_speeds(ro.arrays)
    done = int(s["strides_completed"])
    reason = s["fall_reason"] if s["fell"] else (
        "" if done >= strides else f"stopped at the time limit ({s['max_time_s']:.2f} s)")
    record.update(
        survived=not s["fell"] and done >= strides,
        strides_completed=done,
        speed_last5_mps=float(v[-SPEED_STRIDES:].mean()) if len(v) >= SPEED_STRIDES else None,
        fall_reason=reason,
        wall_time_s=time.perf_counter() - t0,
    )
    return record


def _run_batch(args: Sequence[tuple[Any, ...]]) -> list[dict[str, Any]]:
    return [run_one(*a) for a in args]


def probe_worker(robot: str = "II") -> dict[str, Any]:
    """Where a worker's biped_mj comes from and whether it loads the compiled kernels from the
    cache: one 1-stride run, then numba's own counts of the loop kernel's cache hits and misses
    (a miss: it compiled). A top-level function, to send to a pool or cluster worker."""
    import biped_mj
    from biped_mj import jit
    from biped_mj.sim import loop
    from biped_mj.sim.rollout import simulate

    fresh = jit.cache_is_fresh()
    simulate(robot, TRACKED_GAIT, 1, progress=False)
    stats = loop.run_compiled.stats
    return {"biped_mj": biped_mj.__file__, "pid": os.getpid(), "cache_fresh": fresh,
            "cache_hits": int(sum(stats.cache_hits.values())),
            "cache_misses": int(sum(stats.cache_misses.values()))}


def default_workers(n_runs: int) -> int:
    """``os.cpu_count()``, at most ``n_runs`` (at least 1)."""
    return max(1, min(os.cpu_count() or 1, n_runs))


def _ensure_kernels(robot: str, gait: str, progress: bool) -> None:
    """Compile (and cache) the loop's kernels here when the cache is not fresh, so spawned
    workers only load them: none compiles, none races another to write the cache."""
    from biped_mj import jit
    from biped_mj.sim.rollout import simulate

    if not jit.cache_is_fresh():
        simulate(robot, gait, 1, progress=progress)


def run_sweep(
    robot: str, gait: str, sweep: Sweep | Sequence[Sweep], workers: int | None = 1,
    backend: str = "process", scheduler: str | None = None, progress: bool = True,
    gain_scale: Mapping[str, float] | None = None,
) -> dict[str, Any]:
    """Run every point of ``sweep`` (one, or a suite: all their runs in one pool) on
    ``backend``; the ``robustness.json`` object. ``workers`` None: ``default_workers``.
    ``gain_scale``: the tracker's gains scaled (module docstring; None: unscaled).

    The result: ``robot``, ``gait``, ``sweeps`` (each sweep's JSON), ``runs`` (in order, each
    with its ``sweep`` name, ``point`` (axis values), ``scenario``, ``survived``,
    ``strides_completed``, ``speed_last5_mps`` (mean speed of the last ``SPEED_STRIDES``
    complete strides; None with fewer), ``fall_reason`` ('' for a survivor) and
    ``wall_time_s``), ``survived``, ``n_runs``, ``wall_time_s``, ``backend``, ``workers``,
    ``gain_scale`` (the factors, {} for none) and ``gains`` (``gains_json`` of the gains the
    runs used). Every input (robot, gait, backend, workers, bodies named, gain scale and the
    scaled gains) is checked before any run."""
    from biped_mj.gait.trajectory import load_trajectory

    check_robot(robot)
    scale = check_gain_scale(gain_scale)
    sweeps = [sweep] if isinstance(sweep, Sweep) else list(sweep)
    if not sweeps:
        raise ValueError("run_sweep: no sweep given")
    if backend not in BACKENDS:
        raise ValueError(f"backend {backend!r}; allowed: {', '.join(BACKENDS)}")
    if scheduler is not None and backend != "dask":
        raise ValueError(f"scheduler {scheduler!r} needs backend 'dask', not {backend!r}")
    owners, scenarios, points = [], [], []
    for sw in sweeps:
        for point, s in zip(sw.points(), sw.scenarios(), strict=True):
            owners.append(sw)
            scenarios.append(s)
            points.append(point)
    if workers is None:
        workers = default_workers(len(scenarios))
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers = {workers!r}; allowed: an integer >= 1")
    if backend == "serial" and workers != 1:
        raise ValueError(f"workers = {workers}; allowed with backend 'serial': 1")
    traj = load_trajectory(gait, robot)  # a bad gait fails here, not in every worker
    check_bodies(robot, scenarios)
    # the gains the runs use (computed and cached here once, not raced for by the workers; a
    # scale that breaks TrackerGains' own checks fails here)
    gains = tracker_gains(robot, traj, scale)
    jobs = [(robot, gait, sw.strides, s.to_json(), scale)
            for sw, s in zip(owners, scenarios, strict=True)]
    t0 = time.perf_counter()
    if backend == "process" and workers > 1 or backend == "dask" and scheduler is None:
        _ensure_kernels(robot, gait, progress)
    bar = tqdm(total=len(jobs), desc=f"sweep robot {robot}", unit="run", disable=not progress)
    if backend == "serial" or (backend == "process" and workers == 1):
        records = []
        for j in jobs:
            records.append(run_one(*j))
            bar.update()
    elif backend == "process":
        records = _in_pool(jobs, workers, bar.update)
    else:
        records = _in_dask(jobs, workers, scheduler, bar.update)
    bar.close()
    wall = time.perf_counter() - t0
    runs = [{"sweep": sw.name, "point": point, **rec}
            for sw, point, rec in zip(owners, points, records, strict=True)]
    return {
        "format": RESULT_FORMAT, "version": 1,
        "robot": robot, "gait": gait, "sweeps": [sw.to_json() for sw in sweeps], "runs": runs,
        "survived": int(sum(r["survived"] for r in runs)), "n_runs": len(runs),
        "wall_time_s": wall, "backend": backend, "workers": workers,
        "gain_scale": scale, "gains": gains_json(gains),
    }


def _batches(n: int, workers: int) -> list[range]:
    """Contiguous index ranges, a few per worker (so a slow batch does not idle the others)."""
    size = max(1, n // (4 * workers))
    return [range(i, min(i + size, n)) for i in range(0, n, size)]


def _in_pool(jobs: list[tuple], workers: int, tick: Callable[[int], Any]) -> list[dict]:
    records: list[dict | None] = [None] * len(jobs)
    ctx = multiprocessing.get_context("spawn")  # no state (MuJoCo, numba) forked into workers
    try:
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = {pool.submit(_run_batch, [jobs[i] for i in b]): b
                       for b in _batches(len(jobs), workers)}
            for f in cf.as_completed(futures):
                for i, rec in zip(futures[f], f.result(), strict=True):
                    records[i] = rec
                tick(len(futures[f]))
    except cf.process.BrokenProcessPool:
        raise RuntimeError(
            "a worker of the process pool died before its runs were done (out of memory? or a "
            "script that runs a sweep without `if __name__ == \"__main__\":` around it, which "
            "spawned workers re-run on import)") from None
    return records  # type: ignore[return-value]


def _in_dask(jobs: list[tuple], workers: int, scheduler: str | None,
             tick: Callable[[int], Any]) -> list[dict]:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ValueError("backend 'dask' needs dask.distributed: pip install "
                         "'biped_mj[dask]'") from None
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
    try:
        client = Client(scheduler or cluster)
    except OSError as e:  # no scheduler there (distributed raises OSError after its timeout)
        if cluster is not None:
            cluster.close()
        raise ValueError(f"scheduler {scheduler!r}: cannot connect ({e})") from None
    try:
        records: list[dict | None] = [None] * len(jobs)
        n = len(client.scheduler_info().get("workers", {})) or workers
        batches = _batches(len(jobs), n)
        futures = [client.submit(_run_batch, [jobs[i] for i in b], pure=False) for b in batches]
        index = {f.key: b for f, b in zip(futures, batches, strict=True)}
        for f in as_completed(futures):
            for i, rec in zip(index[f.key], f.result(), strict=True):
                records[i] = rec
            tick(len(index[f.key]))
        return records  # type: ignore[return-value]
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ----------------------------------------------------------------------------- tabulation
def _key(v: Any) -> str:
    return json.dumps(v, sort_keys=True)


def sweep_runs(result: dict[str, Any], sweep: str | None = None) -> list[dict[str, Any]]:
    """The runs of sweep ``sweep`` (None: every run)."""
    return [r for r in result["runs"] if sweep is None or r["sweep"] == sweep]


def axis_values(runs: Sequence[dict[str, Any]], axis: str) -> list[Any]:
    """The distinct values of ``axis`` over ``runs``, in run order."""
    return [json.loads(k) for k in dict.fromkeys(_key(r["point"][axis]) for r in runs)]


def survival_table(result: dict[str, Any], axis: str,
                   sweep: str | None = None) -> list[tuple[Any, int, int]]:
    """(value, survived, runs) per value of ``axis`` (over all other axes) in sweep ``sweep``
    (None: every sweep that has the axis)."""
    runs = [r for r in sweep_runs(result, sweep) if axis in r["point"]]
    values: dict[str, list[bool]] = {}
    for r in runs:
        values.setdefault(_key(r["point"][axis]), []).append(bool(r["survived"]))
    return [(json.loads(k), sum(v), len(v)) for k, v in values.items()]


def survival_grid(result: dict[str, Any], x_axis: str, y_axis: str,
                  sweep: str | None = None) -> tuple[list, list, Any]:
    """Survival fraction over two axes (over all others): x values, y values, (ny, nx)."""
    runs = [r for r in sweep_runs(result, sweep) if x_axis in r["point"] and y_axis in r["point"]]
    xs, ys = axis_values(runs, x_axis), axis_values(runs, y_axis)
    xi = {_key(v): j for j, v in enumerate(xs)}
    yi = {_key(v): i for i, v in enumerate(ys)}
    tot = np.zeros((len(ys), len(xs)))
    ok = np.zeros((len(ys), len(xs)))
    for r in runs:
        i, j = yi[_key(r["point"][y_axis])], xi[_key(r["point"][x_axis])]
        tot[i, j] += 1
        ok[i, j] += bool(r["survived"])
    return xs, ys, np.where(tot > 0, ok / np.maximum(tot, 1), np.nan)


def _num(v: Any) -> str:
    return f"{v:g}" if isinstance(v, int | float) and not isinstance(v, bool) else str(v)


def value_label(axis: str, value: Any) -> str:
    """A short human label of one axis value (``-20, 0 N s``, ``liftoff + 20 ms``, ``0.9``)."""
    paths = axis_paths(axis)
    vals = value if len(paths) > 1 else [value]
    parts = dict(zip(paths, vals, strict=True))
    out = []
    for p, v in parts.items():
        leaf = p.split(".")[-1]
        if leaf == "offset_s" and any(q.endswith(".at") for q in parts):
            continue  # shown with its event
        if leaf == "at":
            off = next((parts[q] for q in parts if q.endswith(".offset_s")), 0.0)
            out.append(f"{v} + {1e3 * off:g} ms" if off else str(v))
        elif leaf == "mass_scale" or p.startswith("plant.body_mass_scale."):
            out.append(f"{100 * (v - 1):+g} %" if isinstance(v, int | float) else str(v))
        elif leaf == "limit_scale":
            out.append(f"{100 * v:g} %" if isinstance(v, int | float) else str(v))
        elif isinstance(v, list):
            unit = " N s" if "impulse_Ns" in p else ""
            out.append("(" + ", ".join(_num(x) for x in v) + ")" + unit)
        else:
            out.append(_num(v))
    return ", ".join(out)


_AXIS_NAMES = (  # (path pattern, human name) for axis_label; anything else: the path itself
    (r"pushes\.\d+\.impulse_Ns", "push (x, z)"),
    (r"pushes\.\d+\.impulse_Ns\.0", "push x (N s)"),
    (r"pushes\.\d+\.impulse_Ns\.1", "push z (N s)"),
    (r"pushes\.\d+\.at", "push event"),
    (r"pushes\.\d+\.offset_s", "push offset (s)"),
    (r"pushes\.\d+\.stride", "push stride"),
    (r"pushes\.\d+\.duration_s", "push duration (s)"),
    (r"sensing\.angle_noise_rad", "angle noise (rad)"),
    (r"sensing\.position_noise_m", "position noise (m)"),
    (r"sensing\.rate_noise", "rate noise (rad/s, m/s)"),
    (r"sensing\.force_noise_N", "toe force noise (N)"),
    (r"sensing\.encoder_counts_per_rev", "encoder counts per rev"),
    (r"sensing\.delay_steps", "sensing delay (steps)"),
    (r"plant\.mass_scale", "mass scale, every link"),
    (r"terrain\.steps\.\d+\.height_m", "step height (m)"),
    (r"terrain\.steps\.\d+\.at_m", "step at (m)"),
    (r"terrain\.slope_deg", "slope (deg)"),
    (r"terrain\.friction", "floor friction"),
    (r"terrain\.roughness_m", "roughness (m)"),
    (r"actuation\.limit_scale", "torque limit scale"),
    (r"actuation\.lag_s", "actuator lag (s)"),
    (r"seed", "seed"),
)


def axis_label(axis: str) -> str:
    """A short human name of an axis (``push (x, z)``, ``push event``, ``slope (deg)``)."""
    paths = axis_paths(axis)
    names = []
    for p in paths:
        if p.endswith(".offset_s") and any(q.endswith(".at") for q in paths):
            continue  # an event's offset is shown with the event
        m = re.fullmatch(r"plant\.body_mass_scale\.(.+)", p)
        name = f"mass scale, {m.group(1)}" if m else next(
            (n for pat, n in _AXIS_NAMES if re.fullmatch(pat, p)), p)
        names.append(name)
    return ", ".join(names)


class Case(NamedTuple):
    """One case of a sweep (a point of its axes other than ``REPLICATE_AXIS``) over seeds."""

    sweep: str
    case: str
    survived: int
    runs: int


def cases(result: dict[str, Any]) -> list[Case]:
    """Every case of every sweep of a result, in run order: survivors over runs."""
    out: dict[tuple[str, str], list[bool]] = {}
    labels: dict[tuple[str, str], str] = {}
    for r in result["runs"]:
        point = {k: v for k, v in r["point"].items() if k != REPLICATE_AXIS}
        key = (r["sweep"], _key(point))
        out.setdefault(key, []).append(bool(r["survived"]))
        labels[key] = "; ".join(f"{axis_label(k)} = {value_label(k, v)}"
                                for k, v in point.items()) or "nominal"
    return [Case(s, labels[(s, k)], sum(v), len(v)) for (s, k), v in out.items()]


def cases_markdown(tables: Mapping[str, Sequence[Case]]) -> str:
    """A Markdown table of cases, one column per robot (``tables``: robot -> ``cases``; the
    robots' cases must be the same, in the same order), with a total row."""
    robots = list(tables)
    if not robots:
        raise ValueError("cases_markdown: no table given")
    first = [(c.sweep, c.case) for c in tables[robots[0]]]
    for r in robots[1:]:
        if [(c.sweep, c.case) for c in tables[r]] != first:
            raise ValueError(f"cases_markdown: robot {r}'s cases differ from robot "
                             f"{robots[0]}'s")
    head = ["family", "case", *(f"Robot {r} survived" for r in robots)]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for i, (sweep, case) in enumerate(first):
        cells = [f"{tables[r][i].survived} / {tables[r][i].runs}" for r in robots]
        lines.append("| " + " | ".join([sweep, case.replace("|", "/"), *cells]) + " |")
    totals = [f"{sum(c.survived for c in tables[r])} / {sum(c.runs for c in tables[r])}"
              for r in robots]
    lines.append("| " + " | ".join(["**all**", "", *totals]) + " |")
    return "\n".join(lines) + "\n"


def write_cases_markdown(tables: Mapping[str, Sequence[Case]], path: str | os.PathLike[str],
                         title: str | None = None) -> Path:
    """``cases_markdown`` written atomically to ``path`` (with a ``# title`` line if given)."""
    from biped_mj.io import atomic_write_text

    text = (f"# {title}\n\n" if title else "") + cases_markdown(tables)
    return atomic_write_text(Path(path), text)


# ------------------------------------------------------------------------------- baseline
def baseline_sweeps(seeds: Sequence[int] | None = None,
                    strides: int | None = None) -> list[Sweep]:
    """The tracker's baseline suite (built-in ``baseline.json``: pushes, sensing, plant,
    terrain and actuation families, seeds 0-4, 30 strides), with its ``seed`` axes replaced by
    ``seeds`` and its strides by ``strides`` when given (a quick variant: seeds 0-2)."""
    sweeps = load_sweeps(BUILTIN_DIR / f"{BASELINE}.json")
    if seeds is not None:
        seeds = [int(s) for s in seeds]
        if not seeds:
            raise ValueError("baseline: seeds must not be empty")
        sweeps = [s.with_axis(REPLICATE_AXIS, seeds) for s in sweeps]
    if strides is not None:
        sweeps = [replace(s, strides=int(strides)) for s in sweeps]
    return sweeps


def baseline(robot: str, workers: int | None = None, seeds: Sequence[int] | None = None,
             strides: int | None = None, backend: str = "process", gait: str = TRACKED_GAIT,
             progress: bool = False) -> list[Case]:
    """Run the baseline suite (``baseline_sweeps``) for ``robot`` on ``gait`` and return its
    table: one ``Case`` (sweep, case, survived, runs) per case, over the seeds."""
    sweeps = baseline_sweeps(seeds, strides)
    result = run_sweep(robot, gait, sweeps, workers=workers, backend=backend, progress=progress)
    return cases(result)

