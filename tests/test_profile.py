"""Speed changes within a run (``biped_mj.sim.profile``): the profile's parsing, the switch
schedule, and closed-loop runs through neighbouring family gaits without a fall."""

from __future__ import annotations

import math

import numpy as np
import pytest

from biped_mj.sim.profile import (
    SETTLE_FRACTION,
    commanded_speeds,
    parse_profile,
    settle_strides,
    simulate_profile,
)

HELD_TOL = 0.03  # the measured stride speed at the end of each hold, fraction of the gait's
# speed: the 3 % speed band of the single-gait runs (tests/test_running.py); a settled one is
# within 0.3 % (README), so 3 % is the switch's transient, not noise


def test_parse_profile_forms_and_errors() -> None:
    assert parse_profile("2:3:2") == (2.0, 3.0, 2.0)
    assert parse_profile(" 1.5 : 4.5 ") == (1.5, 4.5)
    for bad in ("", "2:", "2;3", "2:x", "abc", "2::3"):
        with pytest.raises(ValueError, match="bad syntax|not a number"):
            parse_profile(bad)
    for off in ("2:5", "1.25:2", "2:2.1"):
        with pytest.raises(ValueError, match="not a speed of the built-in family"):
            parse_profile(off)


def test_commanded_speeds_piecewise_linear() -> None:
    c = commanded_speeds((2.0, 3.0, 2.0), 21)
    assert c[0] == 2.0 and c[10] == 3.0 and c[20] == 2.0
    assert c[5] == pytest.approx(2.5)  # halfway between the knots 0 and 10
    assert np.all(commanded_speeds((2.5,), 7) == 2.5)


def test_settle_strides_from_slowest_eigenvalue() -> None:
    rec = {"passes": [{"eig_closed_abs": [0.1, 0.5]}]}
    k = settle_strides(rec)
    # 0.5^k <= 5 % first at k = 5 (0.5^4 = 6.25 %)
    assert k == 5 and 0.5**k <= SETTLE_FRACTION < 0.5 ** (k - 1)
    with pytest.raises(ValueError, match="no event feedback"):
        settle_strides({"failed": "fell", "passes": []})


@pytest.mark.parametrize(("robot", "profile", "strides"),
                         [("I", "2:2.5:2:2", 130), ("II", "3.5:4:3.5", 200)])
def test_profile_run_no_fall_and_holds(robot: str, profile: str, strides: int) -> None:
    ro = simulate_profile(robot, profile, strides)
    s = ro.summary
    assert not s["fell"], s["fall_reason"]
    assert s["strides_completed"] == strides
    assert s["compiled_loop"]
    held = np.asarray(s["gait_speed_mps"])
    meas = np.asarray(s["measured_speed_mps"])
    # the gait reaches the profile's peak and comes back, one neighbour at a time
    assert held.max() == max(parse_profile(profile)) and held[-1] == held[0]
    steps = np.abs(np.diff(held))
    assert np.all((steps == 0) | np.isclose(steps, 0.25))
    # at most one switch per K strides of the gait held (K from its settling)
    sw = s["switches"]
    ks = {float(k.split("@")[1]): v["settle_strides"] for k, v in s["gaits"].items()}
    prev = 0
    for w in sw:
        assert w["stride"] - prev >= ks[w["from_mps"]]
        prev = w["stride"]
    # no gait's target above its own speed: a step up ramps the new gait up from below, a
    # step down slows the held gait to the next one's speed before the hand-over
    target = np.asarray(s["target_speed_mps"])
    assert np.all(target <= held + 1e-12)
    assert np.all(target >= held - 0.25 - 1e-12)
    # the end of each hold: the measured stride speed within HELD_TOL of the target speed
    # (the gait's own, or the next gait's where the held gait has slowed to it)
    ends = [w["stride"] - 1 for w in sw] + [strides - 1]
    for e in ends:
        assert math.isfinite(meas[e])
        assert abs(meas[e] - target[e]) <= HELD_TOL * target[e], (e, meas[e], target[e])


def test_plan_never_steps_the_target_nor_runs_a_gait_above_its_speed() -> None:
    """The schedule alone (``plan_profile``, no simulation) of 2 -> 3 -> 2 m/s over 200
    strides with K = 7 for every gait: the speed target moves by at most 0.25 m/s / K a
    stride, including at every hand-over (no step: up, the new gait starts at the old one's
    speed; down, the held gait has already slowed to the next one's), never exceeds the speed
    of the gait held and stays within one family step below it; the gait steps by one
    neighbour at a time, at most once per K strides, reaches 3 m/s and comes back to 2."""
    from biped_mj.sim.profile import plan_profile

    k = 7
    commanded = np.interp(np.arange(200), [0, 99.5, 199], [2.0, 3.0, 2.0])
    held, target, switches, _ = plan_profile(commanded, 2.0, lambda v: k)
    assert held.max() == 3.0 and held[0] == held[-1] == 2.0
    assert np.all(np.isclose(np.abs(np.diff(held)), 0.0) | np.isclose(np.abs(np.diff(held)),
                                                                     0.25))
    assert np.all(np.abs(np.diff(target)) <= 0.25 / k + 1e-12)
    assert np.all(target <= held + 1e-12) and np.all(target >= held - 0.25 - 1e-12)
    strides = [sw[0] for sw in switches]
    assert np.all(np.diff(strides) >= k)
    for s, a, b in switches:
        assert held[s - 1] == a and held[s] == b
        assert target[s] == pytest.approx(a if b > a else b, abs=1e-12)


def test_each_gait_tracker_built_once(monkeypatch) -> None:  # noqa: ANN001
    """The first gait runs on the loop's own tracker (``ClosedLoop`` builds it); the profile
    builds one tracker per further gait only: 2 -> 2.25 m/s over 20 strides switches once
    (at stride 16, K = 16 for Robot I at 2.0 m/s), so it builds exactly one, on 2.25's table
    (told apart by its stride time: 0.354 s against 2.0's 0.379 s)."""
    from biped_mj.gait.spec import family_name
    from biped_mj.gait.trajectory import load_trajectory
    from biped_mj.sim import profile

    built = []
    real = profile.RunningTracker

    def counting(model, table, limits, gains):  # noqa: ANN001, ANN202
        built.append(table.stride)
        return real(model, table, limits, gains)

    monkeypatch.setattr(profile, "RunningTracker", counting)
    s = simulate_profile("I", "2:2.25", 20).summary
    assert [(w["from_mps"], w["to_mps"]) for w in s["switches"]] == [(2.0, 2.25)]
    assert built == [load_trajectory(family_name(2.25), "I").stride_s]
    assert not s["fell"] and s["strides_completed"] == 20


@pytest.mark.parametrize("bad", ["2:9", "2;3", "1.6:2"])
def test_cli_bad_profile_exit_2_nothing_written(bad: str, tmp_path, capsys) -> None:  # noqa: ANN001
    from biped_mj.app.cli import main

    out = tmp_path / "o"
    assert main(["run", "--robot", "I", "--speed-profile", bad, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and bad in err
    assert not out.exists()


def test_cli_profile_not_with_gait(tmp_path, capsys) -> None:  # noqa: ANN001
    from biped_mj.app.cli import main

    out = tmp_path / "o"
    assert main(["run", "--robot", "I", "--speed-profile", "2:2.25", "--gait", "paper",
                 "--out", str(out)]) == 2
    assert "--gait" in capsys.readouterr().err and not out.exists()


def test_cli_profile_run_writes_summary_and_figure(tmp_path) -> None:  # noqa: ANN001
    import json

    from biped_mj.app.cli import main

    out = tmp_path / "o"
    assert main(["run", "--robot", "I", "--speed-profile", "2:2.25", "--strides", "20",
                 "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["speed_profile"] == "2:2.25" and len(s["commanded_speed_mps"]) == 20
    assert len(s["measured_speed_mps"]) == 20 and not s["fell"]
    assert (out / "speed_profile.png").stat().st_size > 0 and (out / "rollout.npz").is_file()
