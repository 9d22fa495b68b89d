"""The return map's linear fit (``biped_mj.analysis.stability.fit_linear_map``) and its interval."""

from __future__ import annotations

import numpy as np

from biped_mj.analysis.stability import bootstrap_interval, fit_linear_map, transitions


def test_fit_recovers_a_linear_map_exactly():
    """Noise-free transitions of a known map: recovered to round-off (1e-12 on entries of
    order 0.3)."""
    rng = np.random.default_rng(0)
    a = 0.3 * rng.normal(size=(6, 6))
    x = rng.normal(size=(60, 6))
    assert np.abs(fit_linear_map(x, x @ a.T) - a).max() < 1e-12


def _noisy_paths(seed: int, noise: float = 0.1) -> tuple[np.ndarray, list[np.ndarray]]:
    """Deviation paths of a known decaying map with process noise (each stride's state change
    perturbed, as a touchdown one step early or late does)."""
    rng = np.random.default_rng(seed)
    a = np.diag([0.9, 0.5, 0.3, -0.2])
    paths = []
    for _ in range(100):
        path = [rng.normal(size=4)]
        for _ in range(4):
            path.append(a @ path[-1] + noise * rng.normal(size=4))
        paths.append(np.array(path))
    return a, paths


def test_fit_is_consistent_under_process_noise():
    """With the state changes perturbed stride by stride (10 % of the deviations, 400
    transitions), the leading fitted multiplier stays within 0.03 of the true 0.9."""
    _, paths = _noisy_paths(1)
    x, y = transitions(paths)
    assert abs(np.abs(np.linalg.eigvals(fit_linear_map(x, y))).max() - 0.9) < 0.03


def test_multipliers_do_not_depend_on_units():
    """Rates in other units (the last half of the coordinates scaled by 0.1 or 10): the same
    multipliers to round-off (1e-10), and the same bootstrap interval."""
    _, paths = _noisy_paths(2)
    ref = np.sort_complex(np.linalg.eigvals(fit_linear_map(*transitions(paths))))
    ci = bootstrap_interval(paths, samples=50)
    for k in (0.1, 10.0):
        s = np.diag([1.0, 1.0, k, k])
        scaled = [p @ s for p in paths]
        got = np.sort_complex(np.linalg.eigvals(fit_linear_map(*transitions(scaled))))
        np.testing.assert_allclose(got, ref, atol=1e-10)
        np.testing.assert_allclose(bootstrap_interval(scaled, samples=50), ci, atol=1e-10)


def test_bootstrap_interval_covers_the_true_multiplier():
    _, paths = _noisy_paths(3)
    lo, hi = bootstrap_interval(paths, samples=200)
    assert lo < 0.9 < hi and hi - lo < 0.1
