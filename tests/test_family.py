"""The speed family's timing: the human curve and its band (``biped_mj.gait.family``), the
built-in family files inside it and continuous in speed, and the figure that draws them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from biped_mj.params import ROBOTS

# The largest relative change of stance or flight time allowed between neighbouring built-in
# family speeds (0.25 m/s apart). The human curve itself moves by at most 7.5 % per step
# (1.50 -> 1.75 m/s: (1.75 / 1.5)^-0.505), and a gait on a bound follows it; a gait that
# crosses the band (HUMAN_TIMING_BAND, +-20 %) from one bound to the other between two speeds
# moves up to 1.2 / 0.8 x 1.075 - 1 = 61 %: the branch switch this test is there to catch.
# 20 % is below the switch the fixed bounds allowed (Robot I 2.50 -> 2.75 m/s: stance -40 %,
# flight +65 %), which made a speed-profile run fall at that switch; measured on the
# shipped family: 16.1 % at most.
MAX_NEIGHBOUR_JUMP = 0.20


def test_human_timing_reproduces_the_sources():
    """At both ends of the measured range the curve is the two feet's mean contact time
    (Kong & de Heer 2008), and flight / stance is the stance-averaged force less one body
    weight (Weyand & Davis 2005): both to round-off (rel 1e-12)."""
    from biped_mj.gait.family import HUMAN_CONTACT_S, HUMAN_SUPPORT_FORCE, human_timing

    for v, right, left in HUMAN_CONTACT_S:
        stance, flight = human_timing(v)
        assert float(stance) == pytest.approx((right + left) / 2, rel=1e-12)
        a, b = HUMAN_SUPPORT_FORCE
        assert float(flight / stance) == pytest.approx(a + b * v - 1.0, rel=1e-12)
    v = np.linspace(1.5, 4.5, 13)
    stance, flight = human_timing(v)
    assert np.all(np.diff(stance) < 0)  # contact time falls with speed
    # the curve's largest step on the family grid, the figure MAX_NEIGHBOUR_JUMP cites
    assert np.max(np.abs(np.diff(stance) / stance[:-1])) == pytest.approx(0.075, abs=0.001)


def test_timing_bounds_are_the_band_and_refuse_bad_input():
    from biped_mj.gait.family import HUMAN_TIMING_BAND, human_timing, timing_bounds

    (s_lo, s_hi), (f_lo, f_hi) = timing_bounds(2.0)
    stance, flight = (float(x) for x in human_timing(2.0))
    assert (s_lo, s_hi) == pytest.approx((stance * (1 - HUMAN_TIMING_BAND),
                                          stance * (1 + HUMAN_TIMING_BAND)), rel=1e-12)
    assert (f_lo, f_hi) == pytest.approx((flight * (1 - HUMAN_TIMING_BAND),
                                          flight * (1 + HUMAN_TIMING_BAND)), rel=1e-12)
    for bad in (0.0, 1.0, float("nan")):
        with pytest.raises(ValueError, match="allowed: a fraction in"):
            timing_bounds(2.0, band=bad)
    for bad in (0.0, -1.0, float("inf")):
        with pytest.raises(ValueError, match="allowed: finite speeds > 0"):
            human_timing(bad)


class _Started(Exception):
    """Raised in place of the first solve, carrying the settings it was given."""


def test_family_ranges_come_from_bounds_or_settings_never_both(monkeypatch):
    """``solve_family``'s timing ranges: ``bounds(v)`` (the default, the human band) with the
    settings' ranges left at their defaults; the settings' own with ``bounds=None``; and a
    caller's own ranges together with ``bounds`` (which would replace them) a one-line
    ``ValueError`` naming the range, before any solve. The first solve is stubbed to stop the
    run with the settings it gets (no IPOPT)."""
    from dataclasses import replace

    from biped_mj.gait import family
    from biped_mj.gait.collocation import Settings

    def started(robot, start, settings):  # noqa: ANN001, ANN202
        raise _Started(settings)

    monkeypatch.setattr(family, "optimize_collocation", started)

    def first_settings(**kw) -> Settings:  # noqa: ANN003
        with pytest.raises(_Started) as e:
            family.solve_family("I", [2.0, 2.25], **kw)
        return e.value.args[0]

    st = first_settings()
    assert (st.stance_range, st.flight_range) == family.timing_bounds(2.0)
    own = replace(Settings(), stance_range=(0.2, 0.3), flight_range=(0.1, 0.2))
    st = first_settings(settings=own, bounds=None)
    assert (st.stance_range, st.flight_range) == ((0.2, 0.3), (0.1, 0.2))
    for name, value in (("stance_range", (0.2, 0.3)), ("flight_range", (0.1, 0.2))):
        for kw in ({}, {"bounds": family.timing_bounds}):
            with pytest.raises(ValueError, match=f"settings.{name} = ") as e:
                family.solve_family("I", [2.0], settings=replace(Settings(), **{name: value}),
                                    **kw)
            assert "\n" not in str(e.value) and "bounds=None" in str(e.value)


def _builtin_timing(robot: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from biped_mj.gait.spec import FAMILY_SPEEDS, family_name, gait_path

    rows = [json.loads(gait_path(family_name(v), robot).read_text()) for v in FAMILY_SPEEDS]
    return (np.array([r["speed_mps"] for r in rows]), np.array([r["stance_s"] for r in rows]),
            np.array([r["flight_s"] for r in rows]))


@pytest.mark.parametrize("robot", ROBOTS)
def test_builtin_family_timing_in_its_band_and_continuous(robot):
    """Every built-in family gait's stance and flight lie in that speed's human band (1e-6 s:
    IPOPT's bound relaxation), and no neighbour changes either by more than
    ``MAX_NEIGHBOUR_JUMP`` (no branch switch)."""
    from biped_mj.gait.family import timing_bounds

    v, stance, flight = _builtin_timing(robot)
    for vi, s, f in zip(v, stance, flight, strict=True):
        (s_lo, s_hi), (f_lo, f_hi) = timing_bounds(vi)
        assert s_lo - 1e-6 <= s <= s_hi + 1e-6, (vi, s)
        assert f_lo - 1e-6 <= f <= f_hi + 1e-6, (vi, f)
    for name, x in (("stance", stance), ("flight", flight)):
        jump = np.abs(np.diff(x)) / x[:-1]
        k = int(np.argmax(jump))
        assert jump[k] <= MAX_NEIGHBOUR_JUMP, (name, v[k], v[k + 1], jump[k])


def test_family_figure_draws_the_human_curve_and_each_speeds_bounds(tmp_path, monkeypatch):
    """The timing panel has the human contact and aerial curves and one band per phase from
    the records' own bounds (not the one range passed as ``bounds``)."""
    from biped_mj.analysis import family_figures
    from biped_mj.gait.family import timing_bounds

    kept = []
    monkeypatch.setattr(family_figures.plt, "close", kept.append)
    recs = []
    for v, s, f in zip(*_builtin_timing("I"), strict=True):
        (s_lo, s_hi), (f_lo, f_hi) = timing_bounds(v)
        recs.append({"speed_mps": v, "success": True, "stance_s": s, "flight_s": f,
                     "e_abs_J_per_stride": 100.0, "cost_of_transport": 0.2, "peak_fn_bw": 2.5,
                     "stance_range_s": [s_lo, s_hi], "flight_range_s": [f_lo, f_hi]})
    path = family_figures.family_figure({"I": recs}, tmp_path / "family.png",
                                        bounds={"stance": (0.15, 0.35), "flight": (0.05, 0.25)})
    assert path.stat().st_size > 10_000
    ax_t = kept[0].axes[3]
    labels = [ln.get_label() for ln in ax_t.get_lines()]
    assert any(lab.startswith("human contact time") for lab in labels)
    assert any(lab.startswith("human aerial time") for lab in labels)
    assert "stance bounds" not in labels  # the fixed range is not drawn over the band
    bands = [c for c in ax_t.collections if "bounds (human" in c.get_label()]
    assert len(bands) == 2
    lo = bands[0].get_paths()[0].vertices[:, 1].min()
    assert lo == pytest.approx(min(r["stance_range_s"][0] for r in recs), rel=1e-9)
