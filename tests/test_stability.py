"""The return map's linear fit (``biped_mj.stability.fit_linear_map``)."""

from __future__ import annotations

import numpy as np

from biped_mj.analysis.stability import fit_linear_map


def test_fit_recovers_a_linear_map_exactly():
    """Noise-free transitions of a known map: recovered to round-off (1e-12 on entries of
    order 0.3)."""
    rng = np.random.default_rng(0)
    a = 0.3 * rng.normal(size=(6, 6))
    x = rng.normal(size=(60, 6))
    assert np.abs(fit_linear_map(x, x @ a.T) - a).max() < 1e-12


def test_fit_is_not_shrunk_by_noise_in_both_sides():
    """Transitions along a decaying sequence with the same noise on every state (the event
    timing's jumps): the fitted leading multiplier stays within 0.05 of the true 0.9, and
    ordinary least squares on the same data comes out below it (measured over seeds 1-7: total
    least squares 0.895-0.903, ordinary 0.883-0.890). The bound is set by the noise (10 % of
    the deviations) and the 400 transitions."""
    rng = np.random.default_rng(1)
    a = np.diag([0.9, 0.5, 0.3, -0.2])
    before, after = [], []
    for _ in range(100):
        z = rng.normal(size=4)
        path = [z]
        for _ in range(4):
            path.append(a @ path[-1])
        noisy = [p + 0.1 * rng.normal(size=4) for p in path]
        before += noisy[:-1]
        after += noisy[1:]
    x, y = np.array(before), np.array(after)
    tls = np.abs(np.linalg.eigvals(fit_linear_map(x, y))).max()
    ols = np.abs(np.linalg.eigvals(np.linalg.lstsq(x, y, rcond=None)[0].T)).max()
    assert abs(tls - 0.9) < 0.05
    assert ols < tls
