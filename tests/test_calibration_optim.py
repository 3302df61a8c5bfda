"""The float model, the vectorised objective, the lsq and DE optimisers."""

from __future__ import annotations

import numpy as np
import pytest

from theodolite.bearing import model, optimize

pytestmark = pytest.mark.host

ETA = np.array([1.0, 0.6, 0.3, 0.5, 1.4])
LAM = np.array([1.0, 0.8, 1.1, 1.2, 0.9])


def synthetic(eta=ETA, lam=None, n=300, seed=0):
    """Intensities and the bearings Eq. 3 gives for them: a dataset the model fits exactly."""
    s = np.random.default_rng(seed).uniform(0, 800, size=(n, 8))
    return model.bearing_deg(s, eta, lam), s


def test_eq_1_on_symmetric_readings():
    s = np.zeros((2, 8))
    s[0, [0, 1]] = 100  # IR1 and IR2 equal: half way, 22.5 deg
    s[1, [0, 7]] = 100  # IR1 and IR8: -22.5 deg
    np.testing.assert_allclose(model.bearing_deg(s), [22.5, -22.5])


def test_objective_matches_the_plain_model_for_a_population():
    angles, s = synthetic()
    params = np.random.default_rng(1).uniform(0, 2, size=(7, 10))
    for mode, k in (("eta", 5), ("eta-lambda", 10)):
        obj64 = model.Objective(angles, s, mode, dtype=np.float64)
        obj32 = model.Objective(angles, s, mode)
        eta, lam = model.split_params(params[:, :k], mode)
        ref = [model.fitness_j(angles, s, eta[i], lam[i]) for i in range(7)]
        np.testing.assert_allclose(obj64(params[:, :k]), ref, rtol=1e-12)
        np.testing.assert_allclose(obj32(params[:, :k]), ref, rtol=1e-5)


def test_dark_samples_count_as_an_estimate_of_zero():
    s = np.zeros((1, 8))
    obj = model.Objective([30.0], s, "eta", dtype=np.float64)
    assert obj(np.ones((1, 5)))[0] == pytest.approx(900.0)
    assert model.fitness_j([30.0], s) == pytest.approx(900.0)


def test_error_is_wrapped():
    s = np.zeros((1, 8))
    s[0, 0] = 100  # estimate 0
    assert model.errors_deg([359.0], s)[0] == pytest.approx(-1.0)


def test_linear_solve_recovers_eta_up_to_scale_in_one_step():
    angles, s = synthetic()
    eta = optimize.linear_eta(angles, s)
    np.testing.assert_allclose(eta, ETA / ETA.max(), atol=1e-6)


def test_lsq_eta_fits_exact_data_exactly():
    angles, s = synthetic()
    fit = optimize.fit_lsq(angles, s, "eta")
    assert fit.j < 1e-10
    np.testing.assert_allclose(fit.params, ETA / ETA.max(), atol=1e-5)


def test_lsq_eta_lambda_multistart_finds_the_generating_weights():
    angles, s = synthetic(lam=LAM)
    fit = optimize.fit_lsq(angles, s, "eta-lambda", seed=0, starts=4)
    assert fit.j < 1e-8
    assert fit.params[5] == 1.0  # lambda_1 multiplies psi_1 = 0 and is held at 1
    np.testing.assert_allclose(fit.params[6:], LAM[1:], atol=1e-4)
    again = optimize.fit_lsq(angles, s, "eta-lambda", seed=0, starts=4)
    assert np.array_equal(fit.params, again.params)


def test_de_agrees_with_lsq_and_is_reproducible():
    rng = np.random.default_rng(4)
    angles, s = synthetic(n=200)
    noisy = angles + rng.normal(0, 2.0, size=angles.shape)
    lsq = optimize.fit_lsq(noisy, s, "eta")
    de = optimize.fit_de(noisy, s, "eta", seed=1)
    assert de.j == pytest.approx(lsq.j, rel=1e-4)
    assert np.array_equal(de.params, optimize.fit_de(noisy, s, "eta", seed=1).params)


def test_results_stay_in_bounds():
    rng = np.random.default_rng(5)
    s = rng.uniform(0, 500, size=(100, 8))
    angles = rng.uniform(-40, 40, size=100)  # no weights explain these
    for mode in ("eta", "eta-lambda"):
        fit = optimize.fit_lsq(angles, s, mode, starts=2)
        assert np.all((fit.params >= 0) & (fit.params <= 2))
