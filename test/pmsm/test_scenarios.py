"""PMSM reference scenarios S1–S6c (docs/scenarios.md): files, loader, closed-loop runs."""
import copy

import numpy as np
import pytest
import yaml

from robust_control_ros.errors import ConfigError
from robust_control_ros.pmsm import metrics, simulate
from robust_control_ros.pmsm.scenarios import SCENARIO_NAMES, load_pmsm_scenario, pmsm_scenario_from_mapping

# The package's pass criteria, (metric, op) -> limit: the files must carry exactly these (never looser).
SPEC_CRITERIA = {
    'pmsm_s1': {('emax', 'le'): 1e-2, ('erms', 'le'): 3e-3, ('id_max', 'le'): 5e-3},
    'pmsm_s1b': {('emax', 'le'): 1e-2},
    'pmsm_s2': {('emax', 'le'): 2e-2},
    'pmsm_s3a': {('emax', 'le'): 0.1, ('tl_bias', 'le'): 0.02, ('tl_err_max', 'le'): 0.15},
    'pmsm_s3b': {('emax', 'le'): 0.1, ('tl_bias', 'le'): 0.02, ('tl_err_max', 'le'): 0.15},
    'pmsm_s3c': {('emax', 'le'): 0.2},
    'pmsm_s4': {('emax', 'le'): 1e-2, ('iq_max', 'le'): 6.0},
    'pmsm_s5': {('emax', 'gt'): 0.5},
    'pmsm_s6': {('emax', 'le'): 1e-3, ('speed_err', 'le'): 1e-3, ('id_err', 'le'): 5e-4, ('iq_err', 'le'): 5e-3},
    'pmsm_s6c': {('emax', 'gt'): 0.5},
}


@pytest.mark.parametrize('name', SCENARIO_NAMES)
def test_scenario_file_carries_its_pass_criteria(name):
    sc = load_pmsm_scenario(name)
    assert sc.name == name
    assert {(c.metric, c.op): c.limit for c in sc.criteria} == pytest.approx(SPEC_CRITERIA[name])
    assert sc.tau == pytest.approx(1.25e-4) and sc.n_sub == 4 and sc.duration == pytest.approx(4.0)
    assert (sc.expect == 'failure') == (name in ('pmsm_s5', 'pmsm_s6c'))
    assert all(c.passes_on_failure == (sc.expect == 'failure') for c in sc.criteria)


def test_s1b_window_and_s3_trapezoid_load():
    assert load_pmsm_scenario('pmsm_s1b').criteria[0].window == (1.0, 4.0)
    assert load_pmsm_scenario('pmsm_s1b').x0[0] == pytest.approx(0.05)
    for name in ('pmsm_s3a', 'pmsm_s3b'):
        sc = load_pmsm_scenario(name)
        assert sc.load == {'kind': 'trapezoid', 'T_L': 2.0, 't_on': 1.0, 't_off': 3.0, 't_r': 0.5}
        assert sc.controller['tl_comp'] == (name == 'pmsm_s3b')
        assert [c.window for c in sc.criteria if c.metric.startswith('tl_')] == [(1.75, 3.0)] * 2


def test_s2_and_s4_cover_the_listed_sign_corners():
    s2 = load_pmsm_scenario('pmsm_s2')
    corners = {(c.dR, c.dLd, c.dLq, c.dB) for c in s2.cases}
    assert corners == {(0, .25, .25, .2), (0, -.25, -.25, -.2), (0, .25, -.25, .2), (0, -.25, .25, -.2)}
    s4 = load_pmsm_scenario('pmsm_s4')
    patterns = {(c.dR, c.dLd, c.dLq, c.dB) for c in s4.cases}
    assert len(s4.cases) == 9 and (0, 0, 0, 0) in patterns
    signs = {tuple(int(np.sign(v)) for v in p) for p in patterns if p != (0, 0, 0, 0)}
    assert signs == {(1, 1, 1, 1), (-1, -1, -1, -1), (1, -1, 1, -1), (-1, 1, -1, 1), (1, 1, -1, -1),
                     (-1, -1, 1, 1), (1, -1, -1, 1), (-1, 1, 1, -1)}
    assert all(abs(p[0]) == 0.5 and abs(p[1]) == 0.25 and abs(p[2]) == 0.25 and abs(p[3]) == 0.2
               for p in patterns if p != (0, 0, 0, 0))


def _raw(name):
    with open(load_pmsm_scenario(name).path) as fh:
        return yaml.safe_load(fh)


@pytest.mark.parametrize('mutate, field', [
    (lambda r: r.update(system='barrier'), 'system'),
    (lambda r: r.update(typo=1), 'typo'),
    (lambda r: r['controller'].update(gains='scheme_b_recommended'), 'controller.gains'),
    (lambda r: r['controller'].update(observer_in_loop=True), 'controller.observer_in_loop'),
    (lambda r: r['criteria'].append({'metric': 'emax', 'le': 1, 'gt': 0}), 'criteria[3]'),
    (lambda r: r['criteria'].append({'metric': 'id_max', 'le': 1, 'window': [0, 1]}), 'criteria[3].window'),
    (lambda r: r['criteria'].append({'metric': 'wobble', 'le': 1}), 'criteria[3].metric'),
    (lambda r: r.update(tau=-1), 'tau'),
    (lambda r: r.update(cases=[{'name': 'x', 'delta': {'R': 'abc'}}]), 'cases[0].delta.R'),
    (lambda r: r.update(load={'kind': 'step', 'T_L': 0.5, 't_r': 0.1}), 'load.t_r'),
])
def test_loader_is_strict_and_names_the_field(mutate, field):
    raw = copy.deepcopy(_raw('pmsm_s1'))
    mutate(raw)
    with pytest.raises(ConfigError) as exc:
        pmsm_scenario_from_mapping(raw, where='pmsm_s1')
    assert exc.value.field == f'pmsm_s1.{field}'


def test_unknown_scenario_name_is_a_config_error():
    with pytest.raises(ConfigError):
        load_pmsm_scenario('pmsm_s99')


# ------------------------------------------------------------------------------ closed-loop runs
def _cases(*names):
    return [pytest.param(n, c.name, id=f'{n}-{c.name}') for n in names for c in load_pmsm_scenario(n).cases]


def _check(name, case):
    sc = load_pmsm_scenario(name)
    log, results = simulate.check(sc, case)
    failed = [str(r) for r in results if not r.passed]
    assert not failed, f'{name}/{case}: {failed}; {log.stop_reason}'
    return sc, log


@pytest.mark.slow
def test_S1_scheme_A_chapter_gains_nominal():
    sc, log = _check('pmsm_s1', 'nominal')
    assert not log.diverged and log.t.size == int(round(sc.duration / sc.tau))
    # two independent implementations give 2.8e-3 rad / 9.4e-4 rad; ±15 % implementation spread → a factor-2 band
    assert 1.4e-3 <= metrics.metric_value(log, 'emax') <= 5.6e-3


@pytest.mark.slow
def test_S1b_finite_time_convergence_from_offset():
    sc, log = _check('pmsm_s1b', 'offset_0.05')
    assert abs(log.theta[0] - log.theta_ref[0]) == pytest.approx(0.05)


@pytest.mark.slow
@pytest.mark.parametrize('name, case', _cases('pmsm_s2'))
def test_S2_inductance_friction_corners(name, case):
    _check(name, case)


@pytest.mark.slow
@pytest.mark.parametrize('name', ['pmsm_s3a', 'pmsm_s3b', 'pmsm_s3c'])
def test_S3_load_rejection_and_torque_estimate(name):
    sc, log = _check(name, 'nominal')
    assert np.max(log.T_l) == pytest.approx(sc.load['T_L'])


@pytest.mark.slow
def test_S3b_feed_forward_reduces_plateau_bias():
    _, log_a = _check('pmsm_s3a', 'nominal')
    _, log_b = _check('pmsm_s3b', 'nominal')
    assert metrics.metric_value(log_b, 'tl_bias') < metrics.metric_value(log_a, 'tl_bias')


@pytest.mark.slow
@pytest.mark.parametrize('name, case', _cases('pmsm_s4'))
def test_S4_robust_set_all_sign_patterns(name, case):
    _check(name, case)


@pytest.mark.slow
@pytest.mark.parametrize('name, case', _cases('pmsm_s5'))
def test_S5_expected_failure_under_resistance_error(name, case):
    _, log = _check(name, case)
    assert log.diverged or metrics.metric_value(log, 'emax') > 0.5


@pytest.mark.slow
@pytest.mark.parametrize('name, case', _cases('pmsm_s6'))
def test_S6_scheme_B_recommended_with_observer(name, case):
    _, log = _check(name, case)
    assert not log.diverged


@pytest.mark.slow
def test_S6c_expected_failure_scheme_B_chapter_gains():
    _, log = _check('pmsm_s6c', 'observer_in_loop')
    assert log.diverged or metrics.metric_value(log, 'emax') > 0.5
