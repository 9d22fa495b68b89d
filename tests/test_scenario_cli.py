"""``biped-mj run --scenario FILE.json``: the file's scenario is the run's, ``--push`` adds a
push to it and ``--seed`` replaces its seed, the summary records the combination, and the run
repeats from its ``summary.json`` alone; a missing or invalid file is one line, exit status 2,
before any simulation, with nothing written.

Tolerances: none. The loop is deterministic, so a rerun's qpos equals the written one exactly.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from biped_mj.app.cli import main
from biped_mj.sim import rollout
from biped_mj.sim.rollout import rerun
from biped_mj.sim.scenario import Scenario

SCENARIO = {  # a bit of everything, mild enough for 4 strides
    "seed": 3,
    "pushes": [{"stride": 1, "at": "liftoff", "offset_s": 0.02, "impulse_Ns": [4.0, 0.0]}],
    "sensing": {"angle_noise_rad": 5e-4, "rate_noise": 0.05, "delay_steps": 1},
    "plant": {"mass_scale": 1.05},
    "actuation": {"limit_scale": 0.9},
}


@pytest.fixture
def no_simulation(monkeypatch: pytest.MonkeyPatch) -> None:
    def refuse(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("a simulation started before the bad input was reported")

    monkeypatch.setattr(rollout, "simulate", refuse)


def _write(tmp_path: Path, data: Any, name: str = "scenario.json") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def test_run_with_a_scenario_reruns_from_its_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path, SCENARIO)
    out = tmp_path / "out"
    assert main(["run", "--robot", "II", "--strides", "4", "--scenario", str(path),
                 "--out", str(out)]) == 0, capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert Scenario.from_json(summary["scenario"]) == Scenario.from_json(SCENARIO)
    assert summary["seed"] == 3  # the scenario's own seed: --seed not given
    again = rerun(summary)
    np.testing.assert_array_equal(again.arrays["qpos"], np.load(out / "rollout.npz")["qpos"])


def test_push_adds_and_seed_replaces(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, SCENARIO)
    out = tmp_path / "out"
    assert main(["run", "--robot", "I", "--strides", "3", "--scenario", str(path), "--seed", "7",
                 "--push", "stride=2,impulse_x=-3", "--out", str(out)]) == 0, (
        capsys.readouterr().err)
    summary = json.loads((out / "summary.json").read_text())
    scn = Scenario.from_json(summary["scenario"])
    assert scn.seed == 7 and summary["seed"] == 7
    assert [p.impulse_Ns for p in scn.pushes] == [(4.0, 0.0), (-3.0, 0.0)]
    assert [(p.stride, p.at) for p in scn.pushes] == [(1, "liftoff"), (2, "apex")]
    assert scn.sensing == Scenario.from_json(SCENARIO).sensing
    again = rerun(summary)
    np.testing.assert_array_equal(again.arrays["qpos"], np.load(out / "rollout.npz")["qpos"])


def test_without_a_scenario_the_seed_defaults_to_0(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert main(["run", "--robot", "II", "--strides", "1", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seed"] == 0 and Scenario.from_json(summary["scenario"]) == Scenario()


@pytest.mark.usefixtures("no_simulation")
@pytest.mark.parametrize(
    "content, detail",
    [
        (None, "no such file"),
        ("{not json", "not valid JSON"),
        ("[1, 2]", "expected an object"),
        ({"sensing": {"delay": 1}}, "unknown key 'delay'"),
        ({"pushes": [{"at": "heel strike"}]}, "'heel strike'"),
        ({"plant": {"mass_scale": -1}}, "plant.mass_scale = -1"),
        ({"pushes": [{"stride": 5, "impulse_Ns": [1, 0]}]}, "never reached"),
    ],
    ids=["missing", "corrupt", "not-an-object", "unknown-key", "bad-event", "bad-mass",
         "push-too-late"],
)
def test_bad_scenario_file(
    content: Any, detail: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "scenario.json"
    if content is not None:
        _write(tmp_path, content)
    status = main(["run", "--robot", "I", "--strides", "3", "--scenario", str(path),
                   "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert str(path) in err and detail in err, err
    assert {p.name for p in tmp_path.iterdir()} == (set() if content is None
                                                    else {"scenario.json"})


def test_help_states_the_combination_rule(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--scenario" in text
    assert "added to the scenario's pushes" in text
    assert "overrides the scenario's seed" in text
