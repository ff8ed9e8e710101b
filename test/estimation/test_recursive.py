"""RLS / RIV: agreement with the batch solutions, rejections that leave the state untouched."""
import numpy as np
import pytest

from robust_control_ros.errors import CommandError
from robust_control_ros.estimation.recursive import DEGENERATE, OUTLIER, UPDATED, RecursiveEstimator
from robust_control_ros.estimation.regression import instrumental_variables, least_squares


def _data(n=3000, seed=0, noise=0.05):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 3))
    theta = np.array([0.7, -1.3, 0.4])
    return X, X @ theta + noise * rng.normal(size=n), theta


@pytest.mark.parametrize('backend', ['numba', 'python'])
def test_rls_without_forgetting_reproduces_batch_least_squares(backend):
    X, Y, _ = _data(400 if backend == 'python' else 3000)
    rec = RecursiveEstimator(np.zeros(3), 1e6, trace_max=1e9, backend=backend)
    for x, y in zip(X, Y):
        assert rec.update(y, x) == UPDATED
    ls = least_squares(X, Y)
    assert np.allclose(rec.theta, ls.theta, rtol=1e-6, atol=1e-8)
    # σ̂² is the running mean of the a-posteriori error (λ = 1), close to the batch residual variance
    assert rec.sigma2 == pytest.approx(ls.sigma2, rel=0.1)


def test_riv_reproduces_batch_iv_with_noisy_regressor():
    # errors in variables: x1 measured with noise, instrument = a clean correlated signal
    rng = np.random.default_rng(1)
    n = 20000
    s = np.cumsum(rng.normal(size=n)) * 0.05
    s -= s.mean()
    u = rng.normal(size=n)
    y = 0.8 * s + 1.5 * u + 0.01 * rng.normal(size=n)
    X = np.column_stack([s + 0.5 * np.std(s) * rng.normal(size=n), u])
    Z = np.column_stack([s, u])
    rec = RecursiveEstimator(np.zeros(2), 1e6, trace_max=1e9, instrumental=True)
    for x, z, yy in zip(X, Z, y):
        rec.update(yy, x, z)
    iv = instrumental_variables(X, Z, y)
    assert np.allclose(rec.theta, iv.theta, rtol=1e-4)
    assert abs(rec.theta[0] - 0.8) < 0.02 and abs(least_squares(X, y).theta[0] - 0.8) > 0.02  # LS biased
    assert np.all(np.linalg.eigvalsh(rec.covariance()) > 0)


def test_outlier_and_bad_rows_leave_theta_and_p_untouched():
    X, Y, _ = _data(500)
    rec = RecursiveEstimator(np.zeros(3), 1e3, outlier_sigma=6.0)
    for x, y in zip(X, Y):
        rec.update(y, x)
    rec.outlier_test = True
    theta, P, s2 = rec.theta.copy(), rec.P.copy(), rec.sigma2
    assert rec.update(Y[0] + 100.0, X[0]) == OUTLIER
    with pytest.raises(CommandError):
        rec.update(float('nan'), X[0])
    with pytest.raises(CommandError):
        rec.update(1.0, np.array([1.0, np.inf, 0.0]))
    with pytest.raises(CommandError):
        rec.update(1.0, np.ones(2))
    assert np.array_equal(rec.theta, theta) and np.array_equal(rec.P, P) and rec.sigma2 == s2
    rec.outlier_test = False
    q = float(np.ones(3) @ P @ np.ones(3))
    assert rec.update(1.0, np.ones(3), forgetting=-q) == DEGENERATE          # zero gain denominator
    assert np.array_equal(rec.theta, theta) and np.array_equal(rec.P, P)


def test_active_mask_holds_a_coefficient_and_its_covariance_rows():
    X, Y, theta = _data(2000)
    rec = RecursiveEstimator([0.0, 0.0, 0.4], 1e3, trace_max=1e9)
    hold = np.array([1.0, 1.0, 0.0])
    for x, y in zip(X, Y):
        rec.update(y, x, active=hold)
    assert rec.theta[2] == 0.4                                   # held (the coupling gate of the PMSM estimator)
    assert rec.P[2, 2] == 1e3 and rec.P[0, 2] == 0.0 and rec.P[2, 1] == 0.0
    assert np.allclose(rec.theta[:2], theta[:2], atol=0.01)      # the others use y − θ_held·x_held


def test_forgetting_tracks_a_change_and_trace_is_bounded():
    rng = np.random.default_rng(3)
    rec = RecursiveEstimator(np.zeros(2), 1.0, forgetting=0.99, trace_max=10.0)
    for k in range(3000):
        x = rng.normal(size=2)
        a = 1.0 if k < 1500 else 2.0
        rec.update(a * x[0] - x[1], x)
        assert np.trace(rec.P) <= 10.0 + 1e-9
    assert rec.theta[0] == pytest.approx(2.0, abs=1e-3)
    # with λe = 1 (conditional forgetting while unexcited) an unexciting row does not inflate P
    P = rec.P.copy()
    for _ in range(200):
        rec.update(0.0, np.array([0.0, 0.0]), forgetting=1.0)
    assert np.allclose(rec.P, P)
