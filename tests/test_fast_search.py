"""The GA's fast search: |atan2| from multiply-adds, the block objective, the same optimum."""

from __future__ import annotations

import numpy as np
import pytest

from theodolite.bearing import dataset, fastatan, ga, model, plans
from theodolite.bearing.scene import Robot
from theodolite.bearing.search_objective import SearchObjective

pytestmark = pytest.mark.host

MAX_ERROR_RAD = 1e-6


def fast_abs_atan2(y, x) -> np.ndarray:
    y32 = np.array(y, dtype=np.float32)
    x32 = np.broadcast_to(np.asarray(x, dtype=np.float32), y32.shape).copy()
    work = (np.empty_like(y32), np.empty_like(y32))
    return fastatan.abs_atan2(y32.copy(), x32, work).astype(np.float64)


def exact_abs_atan2(y, x) -> np.ndarray:
    """numpy's arctan2 in float64 of the same float32 inputs."""
    y64 = np.asarray(y, dtype=np.float32).astype(np.float64)
    return np.abs(np.arctan2(y64, np.asarray(x, dtype=np.float32).astype(np.float64)))


def test_abs_atan2_within_1e_6_rad_on_a_dense_grid_at_every_scale():
    angle = np.linspace(-np.pi, np.pi, 400_001)
    for radius in (1.0, 1e-30, 1e-3, 1e3, 1e30):
        y, x = radius * np.sin(angle), radius * np.cos(angle)
        err = np.abs(fast_abs_atan2(y, x) - exact_abs_atan2(y, x))
        assert err.max() <= MAX_ERROR_RAD, (radius, angle[np.argmax(err)])


def test_abs_atan2_on_axes_signed_zeros_and_huge_ratios():
    big, tiny = 3e38, 1e-38
    y = [0.0, -0.0, 0.0, -0.0, 5.0, -5.0, 5.0, -5.0, big, tiny, big, -tiny, -big, tiny, 1.0]
    x = [7.0, 7.0, -7.0, -7.0, 0.0, 0.0, -0.0, -0.0, tiny, big, -tiny, -big, tiny, -big, 1e-45]
    err = np.abs(fast_abs_atan2(y, x) - exact_abs_atan2(y, x))
    assert err.max() <= MAX_ERROR_RAD
    # the exact cases: 0, pi/2 and pi on the axes
    np.testing.assert_allclose(
        fast_abs_atan2(y[:8], x[:8]), [0, 0, np.pi, np.pi] + [np.pi / 2] * 4, atol=3e-7
    )


def test_abs_atan2_of_0_over_0_is_nan_for_the_caller():
    with np.errstate(invalid="ignore"):
        assert np.isnan(fast_abs_atan2([0.0, -0.0], [0.0, 0.0])).all()


def synthetic(n=300, seed=0):
    s = np.random.default_rng(seed).uniform(0, 800, size=(n, 8))
    return model.bearing_deg(s, [1.0, 0.6, 0.3, 0.5, 1.4], [1.0, 0.8, 1.1, 1.2, 0.9]), s


@pytest.mark.parametrize("mode", ["eta", "eta-lambda"])
def test_search_objective_matches_the_float64_objective(mode):
    angles, s = synthetic()
    k = model.MODES[mode]
    params = np.random.default_rng(1).uniform(0, 2, size=(500, k))
    params[:2, :3] = 0  # eta1..3 off: some samples may see no sensor at all
    exact = model.Objective(angles, s, mode, dtype=np.float64)(params)
    one, two = (SearchObjective(angles, s, mode, threads)(params) for threads in (1, 2))
    np.testing.assert_allclose(one, exact, rtol=2e-5)
    np.testing.assert_array_equal(one, two)  # the thread count changes nothing


def test_dark_samples_fall_back_to_the_exact_objective():
    angles, s = synthetic(n=50)
    s[:5] = 0  # no sensor sees the neighbour: estimate 0 deg, whatever the weights
    params = np.random.default_rng(2).uniform(0, 2, size=(20, 5))
    params[0] = 0  # every weight 0: every sample dark
    fast = SearchObjective(angles, s, "eta")(params)
    assert np.isfinite(fast).all()
    exact = model.Objective(angles, s, "eta", dtype=np.float64)(params)
    np.testing.assert_allclose(fast, exact, rtol=2e-5)
    assert fast[0] == pytest.approx(np.mean(angles**2), rel=1e-6)


@pytest.mark.parametrize("mode", ["eta", "eta-lambda"])
def test_the_ga_finds_the_same_optimum_with_the_fast_search(mode):
    data = dataset.simulate(
        Robot.from_seed(1), plans.get_plan("paper"), 8, rng=np.random.default_rng(1)
    )
    config = ga.GAConfig(generations=25, repetitions=3)
    k = model.MODES[mode]
    fast = ga.run(SearchObjective(data.angle_deg, data.intensities, mode), k, config, seed=3)
    exact64 = model.Objective(data.angle_deg, data.intensities, mode, dtype=np.float64)
    exact = ga.run(exact64, k, config, seed=3)
    assert fast.best_j == pytest.approx(exact.best_j, rel=1e-5)
    step = (config.high - config.low) / ((1 << config.bits) - 1)
    np.testing.assert_allclose(fast.best_params, exact.best_params, atol=1.5 * step)
    assert float(exact64(fast.best_params)[0]) == pytest.approx(exact.best_j, rel=1e-5)
