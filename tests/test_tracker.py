"""The tracker's stride-to-stride laws on their own: the foot-placement shift."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.kernels import placement_shift


@pytest.mark.parametrize("band", [0.0, 0.03])
def test_placement_shift_slopes(band: float) -> None:
    """Zero shift at zero error; slope k_slow far below zero, k_fast far above (central
    differences, h = 1e-6 m/s: the hyperbola's slope is within |k_fast - k_slow| / 2 x
    (band / dv)^2 / 2 of its asymptote, 1.1e-4 at dv = 1 m/s for band 0.03, so the bound is
    1e-3 rad per m/s)."""
    k_fast, k_slow, h = 0.2, 0.7, 1e-6
    assert placement_shift(k_fast, k_slow, band, 0.0, 0.0, 0.0) == 0.0
    for dv, k in ((-1.0, k_slow), (1.0, k_fast)):
        slope = (placement_shift(k_fast, k_slow, band, 0.0, 0.0, dv + h)
                 - placement_shift(k_fast, k_slow, band, 0.0, 0.0, dv - h)) / (2 * h)
        assert abs(slope - k) < 1e-3


def test_placement_shift_smooth_across_the_band() -> None:
    """With a band the slope runs monotonically from k_slow to k_fast with no jump (a step of
    h = 1e-4 m/s changes it by at most |k_fast - k_slow| h / (2 band) = 8.3e-4 rad per m/s,
    bound 1e-3); without one it jumps at zero error by k_slow - k_fast."""
    k_fast, k_slow, band = 0.2, 0.7, 0.03
    dv = np.linspace(-0.2, 0.2, 4001)
    f = np.array([placement_shift(k_fast, k_slow, band, 0.0, 0.0, x) for x in dv])
    slope = np.diff(f) / np.diff(dv)
    assert np.all(np.diff(slope) <= 1e-12)  # k_fast < k_slow: decreasing
    assert np.abs(np.diff(slope)).max() < 1e-3
    g = np.array([placement_shift(k_fast, k_slow, 0.0, 0.0, 0.0, x) for x in dv])
    assert np.abs(np.diff(np.diff(g) / np.diff(dv))).max() == pytest.approx(k_slow - k_fast)


def test_placement_shift_near_gain() -> None:
    """The near-zero gain adds k_near of slope at zero error and saturates: beyond 20 bands
    its slope is below 1e-15 (sech^2(20) = 1.7e-17 times k_near) and its shift is k_near *
    near_band, so big errors step no further than without it."""
    k_fast, k_slow, band, k_near, nb, h = 0.4, 0.25, 0.0, 0.05, 0.05, 1e-7
    f = lambda dv, kn: placement_shift(k_fast, k_slow, band, kn, nb, dv)  # noqa: E731
    slope0 = (f(h, k_near) - f(-h, k_near)) / (2 * h)
    assert slope0 == pytest.approx(0.5 * (k_fast + k_slow) + k_near, abs=1e-6)
    for dv in (-1.0, 1.0):
        assert f(dv, k_near) - f(dv, 0.0) == pytest.approx(np.sign(dv) * k_near * nb, abs=1e-15)
