"""Levant's robust exact differentiator: scenario S7 (chapter (20); docs/scenarios.md)."""
import math

import numpy as np
import pytest
import yaml

from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.pmsm.differentiator import LEVANT_2005, LevantDifferentiator, lambdas_from_L
from robust_control_ros.pmsm.unit_scenarios import evaluate, load_unit_scenario, unit_scenario_from_mapping
from robust_control_ros.resources import config_path

TAU = 1e-4
S7 = load_unit_scenario('pmsm_s7')
ACCURACY_CASES = [f"n{c['n']}-{c['discretization']}" for c in S7.settings['accuracy']['cases']]


@pytest.fixture(scope='module')
def s7_verdicts():
    return evaluate(S7)


@pytest.mark.parametrize('case', ACCURACY_CASES)
def test_S7_accuracy_within_2x_of_table_and_convergence_before_1_5_s(s7_verdicts, case):
    """config/scenarios/pmsm_s7.yaml: every z_i within 2x of the package's accuracy table, settled before 1.5 s."""
    mine = [v for v in s7_verdicts if v.case == case]
    n = int(case[1])
    assert len(mine) == n + 2                     # n + 1 table entries and the settling time
    assert all(v.passed for v in mine), [v for v in mine if not v.passed]


def test_S7_noise_bound(s7_verdicts):
    """max|z_i − f^(i)| ≤ 6·L^(i/(n+1))·ε^((n+1−i)/(n+1)) with uniform noise |η| ≤ ε, fixed seed (package rule),
    for n = 1, 2, 3, both discretisations, ε = 1e-4 and 1e-3."""
    noisy = [v for v in s7_verdicts if '-eps' in v.case]
    assert len(noisy) == 24                       # the bound, and that the noise did reach z_0 (> 0.1 eps)
    assert all(v.passed for v in noisy), [v for v in noisy if not v.passed]


def test_S7_a_table_ten_times_too_small_fails_its_criterion(tmp_path):
    """The scenario's table is what is checked: scaled by 1/10, the z_0 criterion of that case fails."""
    raw = yaml.safe_load(config_path('scenarios', 'pmsm_s7.yaml').read_text())
    raw['accuracy']['cases'] = [dict(raw['accuracy']['cases'][0])]
    raw['accuracy']['cases'][0]['table'] = [v / 10.0 for v in raw['accuracy']['cases'][0]['table']]
    raw['noise'].update(n=[1], discretization=['euler'], eps=[1e-3])
    verdicts = evaluate(unit_scenario_from_mapping(raw))
    assert [v.passed for v in verdicts if v.criterion.startswith('z') and '-eps' not in v.case] == [False, False]
    assert [v.passed for v in verdicts if v.criterion.startswith('settling') or '-eps' in v.case] == [True] * 3


@pytest.mark.parametrize('edit, field', [
    (lambda raw: raw['accuracy']['cases'][0].update(table=[1e-6]), 'pmsm_s7.accuracy.cases[0].table'),
    (lambda raw: raw['accuracy']['cases'][1].update(discretization='rk4'), 'pmsm_s7.accuracy.cases[1].discretization'),
    (lambda raw: raw['noise'].update(eps=[0.0]), 'pmsm_s7.noise.eps[0]'),
    (lambda raw: raw['accuracy'].update(window=[5.0, 12.0]), 'pmsm_s7.accuracy.window'),
    (lambda raw: raw.update(tau='nan'), 'pmsm_s7.tau'),
    (lambda raw: raw.update(kind='observer'), 'pmsm_s7.kind'),
])
def test_S7_malformed_scenario_names_the_field(edit, field):
    raw = yaml.safe_load(config_path('scenarios', 'pmsm_s7.yaml').read_text())
    edit(raw)
    with pytest.raises(ConfigError) as info:
        unit_scenario_from_mapping(raw, where='pmsm_s7')
    assert info.value.field == field


def test_lambdas_from_L_values():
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


def test_euler_and_taylor_first_step():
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
