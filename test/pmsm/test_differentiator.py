"""Levant's robust exact differentiator: scenario S7 (spec pmsm_hosm.md §4.3–§4.5, §7.2; review C5)."""
import math

import numpy as np
import pytest

from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.pmsm.differentiator import LEVANT_2005, LevantDifferentiator, lambdas_from_L

TAU = 1e-4
OMEGA = 2.0 * math.pi

# §4.5 table: max|z_i − f^(i)| over t ∈ [5, 10] s, f = sin 2πt, L = (2π)^(n+1), Levant-2003 gains, τ = 1e-4
S7_TABLE = {
    (1, 'euler'): (2.3e-6, 1.4e-2),
    (1, 'taylor'): (2.3e-6, 1.4e-2),
    (2, 'euler'): (2.1e-9, 2.0e-3, 8.8e-2),
    (2, 'taylor'): (2.4e-9, 1.8e-5, 1.0e-1),
    (3, 'euler'): (1.3e-12, 2.0e-3, 2.5e-2, 0.59),
    (3, 'taylor'): (2.4e-12, 2.5e-8, 2.0e-4, 0.89),
}


def _run(n, discretization, eps=0.0, seed=7, duration=10.0):
    """Pre-update errors |z_i(t_k) − f^(i)(t_k)| along the run (spec §4.5 convention)."""
    L = OMEGA ** (n + 1)
    diff = LevantDifferentiator(n, lambdas_from_L(n, L), discretization)
    steps = int(round(duration / TAU))
    t = np.arange(steps) * TAU
    samples = np.sin(OMEGA * t)
    if eps > 0.0:
        samples = samples + np.random.default_rng(seed).uniform(-eps, eps, steps)
    z = np.empty((steps, n + 1))
    for k, f in enumerate(samples.tolist()):
        z[k] = diff.z
        diff.update(f, TAU)
    exact = np.array([OMEGA ** i * np.sin(OMEGA * t + 0.5 * i * math.pi) for i in range(n + 1)]).T
    return t, np.abs(z - exact), L


@pytest.mark.parametrize('n, discretization', list(S7_TABLE), ids=[f'n{n}-{d}' for n, d in S7_TABLE])
def test_S7_accuracy_within_2x_of_table_and_convergence_before_1_5_s(n, discretization):
    t, err, _ = _run(n, discretization)
    final = err[t >= 5.0].max(axis=0)
    for i, (got, table) in enumerate(zip(final, S7_TABLE[n, discretization])):
        assert table / 2.0 <= got <= 2.0 * table, f'z{i}: {got:.3g} vs table {table:.3g}'
    late = np.any(err >= 10.0 * final, axis=1)
    assert t[late].max() < 1.5


@pytest.mark.parametrize('discretization', ['euler', 'taylor'])
@pytest.mark.parametrize('n', [1, 2, 3])
@pytest.mark.parametrize('eps', [1e-4, 1e-3])
def test_S7_noise_bound(n, eps, discretization):
    """max|z_i − f^(i)| ≤ 6·L^(i/(n+1))·ε^((n+1−i)/(n+1)) with uniform noise |η| ≤ ε, fixed seed (review C5)."""
    t, err, L = _run(n, discretization, eps=eps, duration=8.0)
    worst = err[t >= 5.0].max(axis=0)
    for i in range(n + 1):
        assert worst[i] <= 6.0 * L ** (i / (n + 1)) * eps ** ((n + 1 - i) / (n + 1)), f'z{i}'
    assert worst[0] > 0.1 * eps          # the noise did reach the estimate


def test_spec_4_3_lambdas_from_L_values():
    np.testing.assert_allclose(lambdas_from_L(2, 2e6), (251.98, 2121.3, 2.2e6), rtol=2e-5)
    np.testing.assert_allclose(lambdas_from_L(3, 2e6), (112.82, 251.98, 2121.3, 2.2e6), rtol=2e-5)
    np.testing.assert_allclose(lambdas_from_L(1, 10.0), (4.7434, 11.0), rtol=2e-5)
    np.testing.assert_allclose(lambdas_from_L(3, 455.0), (13.9, 15.4, 32.0, 500.0), rtol=4e-3)
    np.testing.assert_allclose(lambdas_from_L(3, 455.0, LEVANT_2005), (23.1, 23.1, 32.0, 500.0), rtol=4e-3)
    np.testing.assert_allclose(lambdas_from_L(2, 364.0), (14.3, 28.6, 400.0), rtol=4e-3)
    with pytest.raises(ConfigError):
        lambdas_from_L(2, 0.0)
    with pytest.raises(ConfigError):
        lambdas_from_L(6, 1.0)


@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_non_finite_input_raises_and_leaves_state_untouched(bad):
    diff = LevantDifferentiator(3, lambdas_from_L(3, 100.0), z0=[0.1, 0.2, 0.3, 0.4])
    diff.update(0.2, TAU)
    before = diff.z
    with pytest.raises(CommandError):
        diff.update(bad, TAU)
    assert diff.z == before
    with pytest.raises(CommandError):
        diff.update(0.0, 0.0)
    assert diff.z == before
    assert all(math.isfinite(v) for v in diff.update(0.2, TAU))


def test_update_returns_new_state_and_reset_forms():
    diff = LevantDifferentiator(2, (150.0, 160.0, 400.0))
    assert diff.z == (0.0, 0.0, 0.0)
    new = diff.update(0.05, 125e-6)
    assert new == diff.z and new != (0.0, 0.0, 0.0)
    diff.reset(0.05)
    assert diff.z == (0.05, 0.0, 0.0)
    diff.reset([1.0, 2.0, 3.0])
    assert diff.z == (1.0, 2.0, 3.0)
    diff.reset()
    assert diff.z == (0.0, 0.0, 0.0)
    with pytest.raises(ConfigError):
        diff.reset([1.0, 2.0])
    with pytest.raises(ConfigError):
        LevantDifferentiator(2, (1.0, 2.0))
    with pytest.raises(ConfigError):
        LevantDifferentiator(2, (1.0, 2.0, 3.0), discretization='rk4')


def test_spec_4_4_euler_and_taylor_first_step():
    """One step by hand: Euler z_i += τ v_i; Taylor adds τ²/2·z_{i+2} on z_0 (n = 2)."""
    lam = (3.0, 2.0, 1.5)
    z = [0.5, 1.0, -2.0]
    f, tau = 0.3, 0.01
    v0 = -lam[0] * abs(z[0] - f) ** (2 / 3) * math.copysign(1, z[0] - f) + z[1]
    v1 = -lam[1] * abs(z[1] - v0) ** 0.5 * math.copysign(1, z[1] - v0) + z[2]
    z2 = z[2] - tau * lam[2] * math.copysign(1, z[2] - v1)
    euler = LevantDifferentiator(2, lam, 'euler', z0=z).update(f, tau)
    taylor = LevantDifferentiator(2, lam, 'taylor', z0=z).update(f, tau)
    assert euler == pytest.approx((z[0] + tau * v0, z[1] + tau * v1, z2), rel=1e-14)
    assert taylor == pytest.approx((z[0] + tau * v0 + 0.5 * tau ** 2 * z[2], z[1] + tau * v1, z2), rel=1e-14)
