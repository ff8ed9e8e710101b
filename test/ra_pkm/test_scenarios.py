"""RA-PKM scenarios S1–S10 (docs/scenarios.md): files, strict loader, closed-loop outcomes."""
import copy

import numpy as np
import pytest
import yaml

from robust_control_ros.errors import ConfigError
from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm import metrics, simulate
from robust_control_ros.ra_pkm.scenarios import (SCENARIO_NAMES, describe, load_ra_pkm_scenario,
                                                 ra_pkm_scenario_from_mapping)

# The package's acceptance bounds of the scenarios (S3, S8 with the null torque at the true plant q and the
# 3-step estimator): the files must carry them.
# (scenario, case, metric, against, op) -> limit
SPEC_BOUNDS = {
    ('ra_pkm_s1', 'pd', 'rest_torque_norm', None, 'le'): 1e-9,
    ('ra_pkm_s1', 'pd', 'null_torque_fraction', None, 'le'): 0.10,
    ('ra_pkm_s2', 'pd', 'rest_torque', None, 'approx'): (-0.03217, -0.03899, 0.00878),
    ('ra_pkm_s3', 'af', 'rest_torque_norm', None, 'le'): 1e-6,
    ('ra_pkm_s3', 'af', 'max_null_torque', None, 'le'): 2e-4,
    ('ra_pkm_s3', 'af', 'max_null_torque_est', None, 'le'): 1e-12,
    ('ra_pkm_s3', 'af', 'ee_difference', 'pd', 'le'): 2e-5,
    ('ra_pkm_s3', 'af', 'copper_energy_ratio', 'pd', 'lt'): 1.0,
    ('ra_pkm_s3', 'af_command', 'torque_difference', 'af', 'le'): 1e-12,
    ('ra_pkm_s3', 'af_clean', 'ee_difference', 'pd_clean', 'le'): 1e-6,
    ('ra_pkm_s4', 'ctc', 'max_ee_error', None, 'le'): 1e-5,
    ('ra_pkm_s4', 'ctc', 'max_torque_jump', None, 'le'): 1e-4,
    ('ra_pkm_s4', 'ctc', 'pair_switches', None, 'approx'): 9,
    ('ra_pkm_s5', 'ctc', 'rest_torque_norm', None, 'le'): 1e-6,
    ('ra_pkm_s6', 'minimal', 'max_torque_ratio', 'redundant', 'ge'): 10.0,
    ('ra_pkm_s6', 'minimal_offset', 'max_demand_norm', None, 'gt'): 100.0,
    ('ra_pkm_s7', 'apd', 'max_ee_error', None, 'le'): 2e-6,
    ('ra_pkm_s7', 'apd_offset', 'rest_torque_norm', None, 'le'): 1e-6,
    ('ra_pkm_s8', 'af', 'ee_difference', 'pd', 'le'): 5e-6,
    ('ra_pkm_s8', 'af', 'null_ratio_start_est', None, 'le'): 1e-12,
    ('ra_pkm_s10', 'pd', 'rest_torque_prediction_error', None, 'le'): 0.03,
}


def _bounds(sc):
    out = {}
    for c in sc.criteria:
        cases = c.cases or [k.name for k in sc.cases]
        for case in cases:
            out[(sc.name, case, c.metric, c.arg('against'), c.op)] = c.limit
    return out


@pytest.mark.parametrize('name', SCENARIO_NAMES)
def test_scenario_file_loads_and_carries_its_bounds(name):
    sc = load_ra_pkm_scenario(name)
    assert sc.name == name and sc.path.stem == name
    assert (sc.expect == 'failure') == (name == 'ra_pkm_s6')
    have = _bounds(sc)
    for key, limit in SPEC_BOUNDS.items():
        if key[0] == name:
            assert key in have, key
            assert have[key] == pytest.approx(limit), key
    raw = yaml.safe_load(sc.path.read_text())
    assert raw['system'] == 'ra_pkm'


def test_triangle_scenarios_share_timing_and_offsets():
    for name in SCENARIO_NAMES:
        sc = load_ra_pkm_scenario(name)
        if name == 'ra_pkm_s8':
            assert sc.reference == {'kind': 'setpoint', 'x': (0.05, 0.0)} and sc.initial == (0.0, 0.0)
            assert sc.duration == 0.5
            continue
        assert sc.reference == {'kind': 'triangle', 'radius': 0.14, 't_start': 1.0, 'motion_time': 5.0}
        assert sc.duration == 8.0
        for case in sc.cases:
            assert case.plant['offset'] in ((0.0, 0.0, 0.0), (4e-3, 3e-3, -2e-3))


def _raw(name):
    return yaml.safe_load(load_ra_pkm_scenario(name).path.read_text())


@pytest.mark.parametrize('mutate, field', [
    (lambda r: r.update(system='pmsm'), 'system'),
    (lambda r: r.update(typo=1), 'typo'),
    (lambda r: r.update(duration=-1), 'duration'),
    (lambda r: r['reference'].update(kind='circle'), 'reference.kind'),
    (lambda r: r.update(plant={'offset': [1, 2]}), 'plant.offset'),
    (lambda r: r['cases'][0].update(controller={'mode': 'lqr'}), 'cases[0].controller.mode'),
    (lambda r: r['cases'][0].update(controller={'gains': {'pd': {'k_p': -1}}}), 'cases[0].controller.gains.pd.k_p'),
    (lambda r: r['cases'][0].update(switches=[{'t': 1.0, 'mode': 'x'}]), 'cases[0].switches[0].mode'),
    (lambda r: r['criteria'].append({'metric': 'wobble', 'le': 1}), 'criteria[11].metric'),
    (lambda r: r['criteria'].append({'metric': 'max_torque', 'le': 1, 'gt': 0}), 'criteria[11]'),
    (lambda r: r['criteria'].append({'metric': 'rest_torque', 'le': 1}), 'criteria[11].le'),
    (lambda r: r['criteria'].append({'metric': 'max_torque', 'approx': 1}), 'criteria[11]'),
    (lambda r: r['criteria'].append({'metric': 'ee_difference', 'le': 1}), 'criteria[11].against'),
    (lambda r: r['criteria'].append({'metric': 'ee_difference', 'le': 1, 'case': 'pd', 'against': 'x'}),
     'criteria[11].against'),
    (lambda r: r['criteria'].append({'metric': 'max_torque', 'le': 1, 'case': 'nope'}), 'criteria[11].case'),
    (lambda r: r['criteria'].append({'metric': 'max_torque', 'le': 1, 'window': [2, 1]}), 'criteria[11].window'),
])
def test_loader_is_strict_and_names_the_field(mutate, field):
    raw = copy.deepcopy(_raw('ra_pkm_s2'))
    mutate(raw)
    with pytest.raises(ConfigError) as exc:
        ra_pkm_scenario_from_mapping(raw, where='s')
    assert exc.value.field == f's.{field}'


def test_criterion_semantics():
    from robust_control_ros.criteria import Criterion
    c = Criterion('rest_torque', 'approx', (1.0, -2.0, 0.1), rtol=0.03, atol=1e-3)
    assert c.check(np.array([1.02, -2.05, 0.1005]), False)
    assert not c.check(np.array([1.04, -2.0, 0.1]), False)
    assert not c.check(np.array([np.nan, -2.0, 0.1]), False)
    assert not c.check(np.array([1.0, -2.0]), False)
    assert not c.check(np.array([1.0, -2.0, 0.1]), True)
    assert Criterion('max_torque', 'gt', 100.0, passes_on_failure=True).check(np.nan, True)
    below = Criterion('max_torque', 'lt', 1.0)
    assert below.check(0.99, False) and not below.check(1.0, False)


@pytest.fixture(scope='module')
def outcomes():
    return {name: simulate.check(name) for name in SCENARIO_NAMES}


@pytest.mark.slow
@pytest.mark.parametrize('name', SCENARIO_NAMES)
def test_scenario_meets_its_criteria(outcomes, name):
    logs, results = outcomes[name]
    assert results and all(r.passed for r in results), describe(results)


@pytest.mark.slow
def test_s4_pair_switch_times(outcomes):
    log = outcomes['ra_pkm_s4'][0]['ctc']
    switches = log.t[1:][np.diff(log.pair) != 0]
    np.testing.assert_allclose(switches, [1.392, 1.937, 2.162, 3.058, 3.604, 3.829, 4.725, 5.270, 5.495], atol=2e-3)
    order = [int(log.pair[0])] + [int(v) for v in log.pair[1:][np.diff(log.pair) != 0]]
    # pairs (1,3),(2,3),(1,3),(1,2),(1,3),(1,2),(2,3),(1,2),(2,3),(1,3) = signal codes 2,3,2,1,2,1,3,1,3,2
    assert order == [2, 3, 2, 1, 2, 1, 3, 1, 3, 2]


@pytest.mark.slow
def test_s6_breakdowns(outcomes):
    logs, _ = outcomes['ra_pkm_s6']
    minimal = logs['minimal']
    assert not minimal.failed
    assert metrics.metric_value(minimal, 'time_of_max_torque') == pytest.approx(1.515, abs=0.005)
    broken = logs['minimal_offset']
    assert broken.failed and broken.t[-1] < 1.5
    norms = np.linalg.norm(broken.c, axis=1)
    assert 1.3 < broken.t[np.argmax(norms > 30)] < 1.4


def _pd_null_parts(log, p):
    """η̂(q)ᵀ of the P and the D part of the PD torque along a run (K_P = 10, K_D = 0.4)."""
    parts = []
    for q, qd, r, qm in zip(log.q, log.qd, log.ref, log.q_meas):
        qdes = kin.inverse_kinematics(p, r[:2])
        F, _ = kin.ee_maps(p, qdes)
        eta = kin.null_direction(p, q)
        e = (qm[:3] - qdes[:3] + np.pi) % (2 * np.pi) - np.pi
        parts.append((eta @ (-10.0 * e), eta @ (-0.4 * (qm[3:] - (F @ r[2:4])[:3]))))
    return np.abs(np.array(parts))


@pytest.mark.slow
def test_synchronisation_antagonism_is_first_order_in_tracking(outcomes, p):
    """The synchronisation antagonism is first order in the tracking error, not second: during tracking the D term
    −K_D η̂ᵀ(A(q) − A(q^d))ẋ^d dominates (peak 7.4e-4 N·m vs 8.7e-6 for the P term in S1); for a setpoint step only
    the P part exists."""
    s1 = _pd_null_parts(outcomes['ra_pkm_s1'][0]['pd'], p)
    assert np.max(s1[:, 1]) == pytest.approx(7.40e-4, rel=0.03)
    assert np.max(s1[:, 0]) == pytest.approx(8.7e-6, rel=0.05)
    s8 = _pd_null_parts(outcomes['ra_pkm_s8'][0]['pd'], p)
    assert np.max(s8[:, 1]) < 1e-14 and np.max(s8[:, 0]) > 0.1


@pytest.mark.slow
def test_energy_drops_for_every_motor_with_the_filter(outcomes):
    """Table 1 qualitatively: E_cu of every motor drops; S2 motors 1 and 2 do opposite work (antagonism)."""
    logs, _ = outcomes['ra_pkm_s3']
    e_pd = metrics.metric_value(logs['pd'], 'copper_energy')
    e_af = metrics.metric_value(logs['af'], 'copper_energy')
    assert np.all(e_af < e_pd)
    w = metrics.metric_value(logs['pd'], 'mechanical_work')
    assert w[0] < -0.01 and w[1] > 0.01
