"""Gain scales and gain sweeps: a scale of 1.0 is the unscaled run bit for bit, a scaled gain
is what the tracker's kernel constants carry (in this process and in spawned workers), bad
names and factors are refused with one line before any run, and a gain sweep's outputs hold
every gain x factor.

Tolerances: none but one. Runs are deterministic and x * 1.0 == x in IEEE arithmetic, so a
scale of 1.0 must give equal logs exactly; the kernel constants are compared exactly with the
same float operations done here (``kp = omega**2``, ``kd = 2 zeta omega``), and the ratio
kp(omega F) / kp(omega) against F**2 to 1e-12 relative (a few rounding errors of doubles,
~1e-16 each). Runs are 3-6 strides of Robot II on the consistent gait (about 0.05 s a stride)
to keep the file within ~30 s on 2 cores.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from biped_mj.analysis import gain_sweep as gs
from biped_mj.analysis import robustness as rb
from biped_mj.analysis.robustness import Sweep, run_sweep
from biped_mj.app import cli
from biped_mj.app.cli import main
from biped_mj.gait.trajectory import load_trajectory
from biped_mj.sim.eventgains import event_gains
from biped_mj.sim.rollout import ClosedLoop, simulate

ROBOT, GAIT = "II", "consistent"
# the nominal case on two seeds, long enough for a speed (SPEED_STRIDES complete strides)
NOMINAL = {"name": "nominal", "strides": 6, "axes": {"seed": [0, 1]}}


def _runs(result: dict[str, Any]) -> list[dict[str, Any]]:
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in result["runs"]]


def _base() -> Any:
    return event_gains(ROBOT, load_trajectory(GAIT, ROBOT), ClosedLoop)


# ----------------------------------------------------------------------------- the scale
def test_scale_one_is_the_unscaled_run_bit_for_bit() -> None:
    ones = {n: 1.0 for n in rb.GAIN_SCALE_NAMES if n not in ("u_min", "u_max")}
    plain = simulate(ROBOT, GAIT, 3, seed=1, progress=False)
    factory = rb.gain_factory(ROBOT, GAIT, ones)
    assert factory is not None
    scaled = simulate(ROBOT, GAIT, 3, seed=1, progress=False, controller_factory=factory)
    assert plain.summary["strides_completed"] == 3
    for k in ("qpos", "qvel", "ctrl"):
        assert np.array_equal(plain.arrays[k], scaled.arrays[k]), k
    sweep = Sweep.from_json({**NOMINAL, "strides": 3})
    a = run_sweep(ROBOT, GAIT, sweep, backend="serial", progress=False)
    b = run_sweep(ROBOT, GAIT, sweep, backend="serial", progress=False, gain_scale=ones)
    assert _runs(a) == _runs(b) and a["gains"] == b["gains"]
    assert (a["gain_scale"], b["gain_scale"]) == ({}, ones)


def test_scaled_gains_are_what_the_tracker_runs() -> None:
    base = _base()
    f = 1.3
    loop = ClosedLoop(ROBOT, GAIT, rb.gain_factory(ROBOT, GAIT, {"omega": f, "zeta": 0.7}))
    plain = ClosedLoop(ROBOT, GAIT)
    c, c0 = loop.ctl.consts, plain.ctl.consts
    assert c.kp == (f * base.omega) ** 2 and c.kd == 2.0 * (0.7 * base.zeta) * (f * base.omega)
    assert c.kp / c0.kp == pytest.approx(f**2, rel=1e-12)
    assert c.f_on == c0.f_on and c.blend_time == c0.blend_time  # the others untouched
    bounds = ClosedLoop(ROBOT, GAIT, rb.gain_factory(ROBOT, GAIT, {"u_bounds": 0.7})).ctl.consts
    assert np.array_equal(bounds.u_min, 0.7 * np.asarray(base.u_min))
    assert np.array_equal(bounds.u_max, 0.7 * np.asarray(base.u_max))
    k = ClosedLoop(ROBOT, GAIT, rb.gain_factory(ROBOT, GAIT, {"k_event": 0.7})).ctl.consts
    assert np.array_equal(k.k_event, 0.7 * np.asarray(base.k_event))
    assert np.any(k.k_event != 0.0)  # the gait has event feedback to scale


def test_scaled_sweep_runs_the_scaled_gains_on_every_backend() -> None:
    """The workers build the scaled tracker from the scale (spawned processes: no closure
    shipped): the same runs as serial, different from the unscaled ones, and the result
    records the scale and the gains used."""
    sweep = Sweep.from_json(NOMINAL)
    scale = {"omega": 0.7}
    ref = run_sweep(ROBOT, GAIT, sweep, backend="serial", progress=False)
    serial = run_sweep(ROBOT, GAIT, sweep, backend="serial", progress=False, gain_scale=scale)
    pool = run_sweep(ROBOT, GAIT, sweep, workers=2, backend="process", progress=False,
                     gain_scale=scale)
    dask = run_sweep(ROBOT, GAIT, sweep, workers=2, backend="dask", progress=False,
                     gain_scale=scale)
    assert _runs(pool) == _runs(serial) and _runs(dask) == _runs(serial)
    assert pool["gains"] == dask["gains"] == serial["gains"]
    assert [r["speed_last5_mps"] for r in serial["runs"]] != [
        r["speed_last5_mps"] for r in ref["runs"]]
    assert serial["gain_scale"] == scale
    assert serial["gains"]["omega"] == 0.7 * ref["gains"]["omega"]
    assert serial["gains"] == rb.gains_json(rb.tracker_gains(ROBOT, GAIT, scale))


@pytest.mark.parametrize(
    "scale, detail",
    [
        ({"omgea": 1.3}, "unknown gain 'omgea'; allowed: omega, zeta"),
        ({"omega": 0.0}, "omega = 0.0; allowed: a factor in (0, 10]"),
        ({"zeta": -1.0}, "zeta = -1.0; allowed"),
        ({"mu": float("nan")}, "mu = nan; allowed"),
        ({"omega": 11.0}, "omega = 11.0; allowed"),
        ({"u_bounds": 1.0, "u_max": 1.0}, "not both"),
        ({"f_on": 0.3}, "f_on = "),  # below f_off: TrackerGains' own check
    ],
)
def test_bad_gain_scales_are_refused_in_one_line(scale: dict[str, float], detail: str) -> None:
    with pytest.raises(ValueError) as e:
        run_sweep(ROBOT, GAIT, Sweep.from_json(NOMINAL), backend="serial", progress=False,
                  gain_scale=scale)
    assert detail in str(e.value) and "\n" not in str(e.value), e.value


def test_f_on_below_f_off_gives_the_trackers_own_error() -> None:
    base = _base()
    f = 0.9 * base.f_off / base.f_on
    with pytest.raises(ValueError, match=r"f_on = .*, f_off = .*: need 0 <= f_off < f_on"):
        rb.scaled_gains(base, {"f_on": f})


def test_cli_lists_the_same_gain_names() -> None:
    assert cli.GAIN_SCALE_NAMES == rb.GAIN_SCALE_NAMES
    assert set(gs.GAINS) <= set(rb.GAIN_SCALE_NAMES)


@pytest.mark.usefixtures("no_simulation")
@pytest.mark.parametrize(
    "extra, detail",
    [
        (["--gain-scale", "omega=abc"], "'omega=abc'; allowed: NAME=FACTOR"),
        (["--gain-scale", "bogus=1.3"], "unknown gain 'bogus'"),
        (["--gain-scale", "omega=-2"], "omega = -2.0; allowed: a factor in (0, 10]"),
        (["--gain-scale", "f_on=0.2"], "need 0 <= f_off < f_on"),
        (["--gain-sweep", "0.7,x"], "factor 'x'"),
        (["--gain-sweep", "0.7,0"], "factor 0.0; allowed"),
        (["--gain-sweep", "0.7", "--gain-names", "omega,nope"], "unknown gain 'nope'"),
        (["--gain-sweep", "0.7", "--gain-scale", "omega=1.3"], "together are not allowed"),
        (["--gain-names", "omega"], "needs --gain-sweep"),
    ],
)
def test_bad_gain_options_exit_with_one_line(
    extra: list[str], detail: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps(NOMINAL))
    status = main(["robustness", "--robot", ROBOT, "--gait", GAIT, "--sweep", str(path),
                   "--out", str(tmp_path / "out"), *extra])
    err = capsys.readouterr().err
    assert status == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert detail in err, err
    assert {p.name for p in tmp_path.iterdir()} == {"sweep.json"}


# ------------------------------------------------------------------------------ the sweep
def test_gain_sweep_command_writes_every_gain_and_factor(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Two gains x (0.5, 1.0, 1.5) on the nominal case (2 seeds, 3 strides): the factor 1.0
    is the reference itself, every cell is in the json, the table and the heat map."""
    path = tmp_path / "sweep.json"
    path.write_text(json.dumps({**NOMINAL, "strides": 3}))
    out = tmp_path / "out"
    assert main(["robustness", "--robot", ROBOT, "--gait", GAIT, "--sweep", str(path),
                 "--out", str(out), "--workers", "1", "--gain-sweep", "0.5,1,1.5",
                 "--gain-names", "omega,u_bounds"]) == 0
    line = capsys.readouterr().out
    assert len(line.splitlines()) == 1 and "gain sweep of 2 gains x 3 factors" in line
    res = json.loads((out / "gain_sweep.json").read_text())
    assert (res["gains"], res["factors"]) == (["omega", "u_bounds"], [0.5, 1.0, 1.5])
    cells = [(e["gain"], e["factor"]) for e in res["entries"]]
    assert cells == [(g, f) for g in ("omega", "u_bounds") for f in (0.5, 1.0, 1.5)]
    ref = res["reference"]
    assert ref["n_runs"] == 2 and ref["cases"] == [
        {"sweep": "nominal", "case": "nominal", "survived": ref["survived"], "runs": 2}]
    for e in res["entries"]:
        assert e["n_runs"] == 2 and len(e["cases"]) == 1 and e["gain_scale"] == {
            e["gain"]: e["factor"]}
        assert e["survived"] == sum(c["survived"] for c in e["cases"])
        assert e["changed"] == [] or e["survived"] != ref["survived"]
        if e["factor"] == 1.0:
            assert e["cases"] == ref["cases"] and e["changed"] == []
    omega = {e["factor"]: e["value"] for e in res["entries"] if e["gain"] == "omega"}
    assert omega[1.5] == 1.5 * ref["gains"]["omega"]
    bounds = next(e["value"] for e in res["entries"] if e["gain"] == "u_bounds"
                  and e["factor"] == 0.5)
    assert bounds == {"u_min": [0.5 * x for x in ref["gains"]["u_min"]],
                      "u_max": [0.5 * x for x in ref["gains"]["u_max"]]}
    table = (out / "gain_sweep.md").read_text()
    assert "| gain | x 0.5 | x 1 | x 1.5 | unscaled |" in table
    assert "\n| omega | " in table and "\n| u_bounds | " in table
    assert (out / "gain_sweep.png").stat().st_size > 5000
    unscaled = json.loads((out / "robustness.json").read_text())
    assert unscaled["gain_scale"] == {} and unscaled["survived"] == ref["survived"]


def test_gain_sweep_refuses_bad_factors_and_gains() -> None:
    with pytest.raises(ValueError, match="repeats"):
        gs.check_factors([0.7, 0.7])
    with pytest.raises(ValueError, match="no factor"):
        gs.check_factors([])
    with pytest.raises(ValueError, match="unknown gain 'x'"):
        gs.check_gains(["omega", "x"])
    with pytest.raises(ValueError, match="gain 'omega' repeats"):
        gs.check_gains(["omega", "omega"])
