"""Batch LS / IV / OE and helpers (the covariances of LS, IV and OE, the PSD clip)."""
import numpy as np
import pytest
from scipy.signal import lfilter

from robust_control_ros.estimation.regression import (SingularRegression, instrumental_variables,
                                                      least_squares, nrmse, output_error, psd_clip)


def test_least_squares_covariance_matches_monte_carlo():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(200, 2))
    est = [least_squares(X, X @ [1.0, 2.0] + 0.1 * rng.normal(size=200)) for _ in range(300)]
    spread = np.std([e.theta for e in est], axis=0)
    predicted = np.sqrt(np.mean([np.diag(e.covariance) for e in est], axis=0))
    assert np.allclose(spread, predicted, rtol=0.15)


def test_rank_deficient_regressors_are_refused():
    X = np.column_stack([np.ones(100), np.zeros(100), np.arange(100.0)])
    with pytest.raises(SingularRegression):
        least_squares(X, np.ones(100))
    with pytest.raises(SingularRegression):
        instrumental_variables(X, X, np.ones(100))
    with pytest.raises(SingularRegression):
        least_squares(np.ones((2, 3)), np.ones(2))


def test_output_error_recovers_a_first_order_system_from_noisy_output():
    rng = np.random.default_rng(2)
    u = np.repeat(rng.uniform(0, 1, 40), 50)

    def sim(th):
        return lfilter([th[1]], [1.0, -th[0]], u)

    y = sim([0.95, 0.05]) + 0.01 * rng.normal(size=u.size)
    fit = output_error(sim, np.array([0.9, 0.08]), y)
    std = np.sqrt(np.diag(fit.covariance))
    assert fit.theta == pytest.approx([0.95, 0.05], rel=1e-2)
    assert np.all(np.abs(fit.theta - [0.95, 0.05]) < 4.0 * std) and np.all(std < 2e-3)


def test_nrmse_and_psd_clip():
    y = np.array([0.0, 1.0, 2.0, 3.0])
    assert nrmse(y, y) == 0.0
    assert nrmse(y, np.full(4, y.mean())) == pytest.approx(1.0)
    cov, clipped = psd_clip(np.array([[1.0, 2.0], [2.0, 1.0]]))
    assert clipped and np.linalg.eigvalsh(cov).min() >= -1e-12
    cov, clipped = psd_clip(np.eye(2))
    assert not clipped and np.array_equal(cov, np.eye(2))
