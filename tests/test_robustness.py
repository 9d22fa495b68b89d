"""Robustness sweeps: the sweep format (linked axes, suites, the built-in baseline), the same
runs on every backend (serial, a spawned process pool, a Dask cluster), workers that load the
compiled kernels from the cache, ``biped-mj robustness`` and its figures, bad input refused
before any run, and the tables.

Tolerances: none. Each run is deterministic given its scenario and results are collected by
run index, so the runs of every backend are equal exactly (their ``wall_time_s`` aside).
Runs are 3-4 strides of Robot II (about 0.05 s each) to keep the file within ~30 s on 2 cores;
most of that is starting spawned workers (about 2-3 s a pool, each importing MuJoCo and
loading the kernels).
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing
import os
from pathlib import Path
from typing import Any

import pytest

from biped_mj.analysis import robustness as rb
from biped_mj.analysis.robustness import Sweep, load_sweeps, parse_sweeps, run_sweep
from biped_mj.analysis.robustness_figures import figure_plan
from biped_mj.app.cli import main
from biped_mj.sim import rollout
from biped_mj.sim.scenario import Scenario

ROOT = Path(__file__).resolve().parent.parent

# a push that the tracker takes (+5 N s fore-aft) and one it cannot (+40 N s up: a hop it
# cannot land, tests/test_front_door.py), on two seeds: both outcomes in 4 runs
SMALL = {
    "name": "small", "strides": 4,
    "base": {"pushes": [{"stride": 1, "impulse_Ns": [0, 0]}]},
    "axes": {"pushes.0.impulse_Ns": [[5.0, 0.0], [0.0, 40.0]], "seed": [0, 1]},
}


def _runs(result: dict[str, Any]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in result["runs"]]


# ------------------------------------------------------------------------ the sweep format
def test_points_scenarios_and_linked_axes() -> None:
    sw = Sweep.from_json({
        "base": {"pushes": [{"impulse_Ns": [1, 0]}]},
        "axes": {"pushes.0.at,pushes.0.offset_s": [["apex", 0.0], ["touchdown", 0.21]],
                 "sensing.delay_steps": [0, 2], "seed": [4]},
    })
    assert sw.n_runs == 4
    assert [p["sensing.delay_steps"] for p in sw.points()] == [0, 2, 0, 2]  # last axis fastest
    s = sw.scenarios()
    assert [(x.pushes[0].at, x.pushes[0].offset_s) for x in s] == [
        ("apex", 0.0), ("apex", 0.0), ("touchdown", 0.21), ("touchdown", 0.21)]
    assert [x.sensing.delay_steps for x in s] == [0, 2, 0, 2] and {x.seed for x in s} == {4}
    assert s[0].pushes[0].impulse_Ns == (1.0, 0.0)  # the base's, untouched
    again = Sweep.from_json(sw.to_json())
    assert again.scenarios() == s


@pytest.mark.parametrize(
    "data, detail",
    [
        ({"axes": {"sensing.delay": [1]}}, "no key 'delay'"),
        ({"axes": {"sensing.delay_steps": [-1]}}, "delay_steps = -1"),
        ({"axes": {"seed": []}}, "non-empty"),
        ({"axes": {"pushes.0.at,pushes.0.offset_s": [["apex"]]}, "base": {"pushes": [{}]}},
         "a list of 2 values"),
        ({"axes": {"seed": [0], "seed,sensing.delay_steps": [[1, 1]]}}, "one axis once"),
        ({"strides": 0}, "strides = 0"),
        ({"name": "a b"}, "name = 'a b'"),
        ({"bogus": 1}, "unknown key 'bogus'"),
        ({"base": {"plant": {"mass_scale": 0}}}, "mass_scale = 0"),
        ({"sweeps": [{"name": "a"}, {"name": "a"}]}, "'a' repeats"),
        ({"sweeps": []}, "non-empty list"),
    ],
)
def test_bad_sweeps_are_refused(data: dict[str, Any], detail: str) -> None:
    with pytest.raises(ValueError, match="sweep") as e:
        parse_sweeps(data)
    assert detail in str(e.value) and "\n" not in str(e.value)


def test_baseline_suite_covers_the_tracker_issue() -> None:
    sweeps = {s.name: s for s in rb.baseline_sweeps()}
    assert set(sweeps) == {"nominal", "pushes", "noise", "delay", "mass", "torso_mass", "step",
                           "ramp", "torque_limits"}
    assert all(s.strides == 30 and dict(s.axes)["seed"] == (0, 1, 2, 3, 4)
               for s in sweeps.values())
    push = sweeps["pushes"]
    ax = dict(push.axes)
    assert sorted(map(tuple, ax["pushes.0.impulse_Ns"])) == [
        (-20, 0), (-10, 0), (0, -10), (0, 10), (10, 0), (20, 0)]
    assert [tuple(v) for v in ax["pushes.0.at,pushes.0.offset_s"]] == [
        ("apex", 0), ("liftoff", 0.02), ("touchdown", 0.02), ("midstance", 0),
        ("touchdown", 0.21)]
    assert {s.pushes[0].stride for s in push.scenarios()} == {10}
    one = {name: s.scenarios()[0] for name, s in sweeps.items()}
    assert (one["noise"].sensing.angle_noise_rad, one["noise"].sensing.rate_noise) == (5e-4, 0.05)
    assert dict(sweeps["delay"].axes)["sensing.delay_steps"] == (1, 2)
    assert dict(sweeps["mass"].axes)["plant.mass_scale"] == (0.9, 1.1)
    assert dict(sweeps["torso_mass"].axes)["plant.body_mass_scale.torso"] == (0.9, 1.1)
    assert one["step"].terrain.steps[0].at_m == 6.0
    assert dict(sweeps["step"].axes)["terrain.steps.0.height_m"] == (0.02, -0.02)
    assert dict(sweeps["ramp"].axes)["terrain.slope_deg"] == (2.0, -2.0)
    assert one["torque_limits"].actuation.limit_scale == 0.8
    quick = rb.baseline_sweeps(seeds=[0, 1, 2], strides=5)
    assert all(dict(s.axes)["seed"] == (0, 1, 2) and s.strides == 5 for s in quick)
    assert load_sweeps("baseline")[1].name == "pushes"  # the built-in file by name


# ------------------------------------------------------------------------------- backends
def test_serial_process_and_dask_give_the_same_runs() -> None:
    from dask.distributed import LocalCluster

    sweep = Sweep.from_json(SMALL)
    serial = run_sweep("II", "consistent", sweep, backend="serial", progress=False)
    assert [r["survived"] for r in serial["runs"]] == [True, True, False, False]
    assert serial["runs"][2]["fall_reason"] and serial["runs"][2]["strides_completed"] < 4
    assert all(r["speed_last5_mps"] is None for r in serial["runs"])  # < 5 complete strides
    process = run_sweep("II", "consistent", sweep, workers=2, backend="process",
                        progress=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        dask = run_sweep("II", "consistent", sweep, workers=2, backend="dask",
                         scheduler=cluster.scheduler_address, progress=False)
    assert _runs(process) == _runs(serial)
    assert _runs(dask) == _runs(serial)
    assert (process["workers"], dask["backend"]) == (2, "dask")


def _probe(_: int) -> dict[str, Any]:
    return rb.probe_worker("II")


def test_spawned_workers_import_the_package_and_load_the_cached_kernels() -> None:
    rollout.simulate("II", strides=1, progress=False)  # the cache is fresh (compiled here)
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
        probes = list(pool.map(rb.probe_worker, ["II", "II"]))
    for p in probes:
        assert p["pid"] != os.getpid()
        assert Path(p["biped_mj"]).resolve().is_relative_to(ROOT)  # the editable checkout
        assert p["cache_fresh"] and p["cache_misses"] == 0 and p["cache_hits"] >= 1, p


# ------------------------------------------------------------------------ the command line
def test_robustness_command_writes_json_table_and_figures(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    suite = {"strides": 3, "sweeps": [
        {"name": "pushes", "base": {"pushes": [{"stride": 1, "impulse_Ns": [0, 0]}]},
         "axes": {"pushes.0.impulse_Ns": [[5.0, 0.0], [0.0, 40.0]],
                  "pushes.0.at": ["apex", "midstance"]}},
        {"name": "delay", "axes": {"sensing.delay_steps": [0, 1]}},
    ]}
    path = tmp_path / "suite.json"
    path.write_text(json.dumps(suite))
    out = tmp_path / "out"
    assert main(["robustness", "--robot", "II", "--sweep", str(path), "--out", str(out)]) == 0
    line = capsys.readouterr().out
    assert len(line.splitlines()) == 1 and "of 6 runs survived" in line
    result = json.loads((out / "robustness.json").read_text())
    assert result["n_runs"] == 6 and [s["name"] for s in result["sweeps"]] == ["pushes", "delay"]
    assert result["workers"] == min(os.cpu_count() or 1, 6)  # the default
    for r in result["runs"]:
        assert {"sweep", "point", "scenario", "survived", "strides_completed",
                "speed_last5_mps", "fall_reason", "wall_time_s"} <= set(r)
        assert Scenario.from_json(r["scenario"]) is not None
    assert result["survived"] == sum(r["survived"] for r in result["runs"])
    names = {p.name for p in out.iterdir()}
    assert {"robustness.json", "cases.md", "pushes_survival_map.png",
            "delay_survival_sensing_delay_steps.png"} <= names
    assert all((out / n).stat().st_size > 5000 for n in names if n.endswith(".png"))
    assert "| pushes | push (x, z) = (0, 40) N s; push event = midstance |" in (
        out / "cases.md").read_text()


@pytest.mark.usefixtures("no_simulation")
@pytest.mark.parametrize(
    "content, extra, detail",
    [
        (None, [], "no such file"),
        ("{nope", [], "not valid JSON"),
        ({"axes": {"sensing.delay_steps": ["one"]}}, [], "expected an integer"),
        ({"axes": {"plant.body_mass_scale.tail": [2]}}, [], "no key 'tail'"),
        ({"base": {"pushes": [{"body": "tail"}]}}, [], "names body 'tail'"),
        ({"axes": {"seed": [0]}}, ["--gait", "nope.json"], "nope.json"),
        ({"axes": {"seed": [0]}}, ["--scheduler", "tcp://localhost:1"], "needs --backend dask"),
        ({"axes": {"seed": [0]}}, ["--workers", "0"], "'0'"),
        ({"axes": {"seed": [0]}}, ["--backend", "ray"], "'ray'"),
    ],
    ids=["missing", "corrupt", "bad-value", "bad-path", "bad-body", "bad-gait",
         "scheduler-without-dask", "no-workers", "bad-backend"],
)
def test_bad_robustness_input(
    content: Any, extra: list[str], detail: str, tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    path = tmp_path / "sweep.json"
    if content is not None:
        path.write_text(content if isinstance(content, str) else json.dumps(content))
    status = main(["robustness", "--robot", "II", "--sweep", str(path), "--out",
                   str(tmp_path / "out"), *extra])
    err = capsys.readouterr().err
    assert status == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert detail in err, err
    assert {p.name for p in tmp_path.iterdir()} == (set() if content is None else {"sweep.json"})


# ---------------------------------------------------------------------------------- tables
def _fake_result() -> dict[str, Any]:
    """A result without simulation: survival is impulse x < 15 N s, or the midstance push."""
    sweep = Sweep.from_json({
        "name": "pushes", "base": {"pushes": [{}]},
        "axes": {"pushes.0.impulse_Ns.0": [10, 20], "pushes.0.at": ["apex", "midstance"],
                 "sensing.delay_steps": [0, 1], "seed": [0, 1, 2]},
    })
    runs = [{"sweep": "pushes", "point": p, "survived": p["pushes.0.impulse_Ns.0"] < 15
             or p["pushes.0.at"] == "midstance"} for p in sweep.points()]
    return {"robot": "II", "sweeps": [sweep.to_json()], "runs": runs}


def test_survival_tables_grid_and_cases() -> None:
    res = _fake_result()
    assert rb.survival_table(res, "pushes.0.impulse_Ns.0") == [(10, 12, 12), (20, 6, 12)]
    xs, ys, frac = rb.survival_grid(res, "pushes.0.impulse_Ns.0", "pushes.0.at")
    assert (xs, ys, frac.tolist()) == ([10, 20], ["apex", "midstance"], [[1, 0], [1, 1]])
    cases = rb.cases(res)
    assert len(cases) == 8 and all(c.runs == 3 for c in cases)  # seeds pooled
    assert cases[2] == rb.Case("pushes", "push x (N s) = 10; push event = midstance; "
                               "sensing delay (steps) = 0", 3, 3)
    table = rb.cases_markdown({"I": cases, "II": cases})
    assert table.splitlines()[0] == "| family | case | Robot I survived | Robot II survived |"
    assert table.splitlines()[-1] == "| **all** |  | 18 / 24 | 18 / 24 |"
    assert figure_plan(res) == [
        ("map", "pushes", ("pushes.0.impulse_Ns.0", "pushes.0.at"), "pushes_survival_map.png"),
        ("curve", "pushes", ("sensing.delay_steps",),
         "pushes_survival_sensing_delay_steps.png")]


def test_baseline_function_runs_every_case(tmp_path: Path) -> None:
    """The baseline suite end to end on one seed and 3 strides (43 runs, a few seconds):
    one row per case, and its Markdown table."""
    table = rb.baseline("II", workers=1, seeds=[0], strides=3)
    n_cases = sum(s.n_runs for s in rb.baseline_sweeps(seeds=[0]))
    assert len(table) == n_cases == 43 and all(c.runs == 1 for c in table)
    assert table[0] == rb.Case("nominal", "nominal", 1, 1)
    path = rb.write_cases_markdown({"II": table}, tmp_path / "baseline.md", "Baseline")
    text = path.read_text()
    assert text.startswith("# Baseline\n") and text.count("\n| ") == 43 + 2


def test_sweep_benchmark_compares_the_same_runs() -> None:
    """``bench``'s sweep row, shrunk (its timings are not asserted: 2 spawned workers on 8
    short runs are slower than 1, the pool's start dominates)."""
    from biped_mj.app.bench import bench_sweep

    (row,) = bench_sweep(quick=True)
    assert row.unit == "runs/min" and row.max_rel_diff == 0.0 and "same runs: yes" in row.note
    assert row.ours > 0 and row.mujoco > 0
