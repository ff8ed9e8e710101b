"""Scenario files S1-S5: strict loader and the criteria in batch."""
import copy

import pytest
import yaml

from robust_control_ros.errors import ConfigError
from robust_control_ros.estimation.scenarios import (SCENARIO_NAMES, estimation_scenario_from_mapping,
                                                     load_estimation_scenario)
from robust_control_ros.estimation.simulate import build_record, check, corrupt_record
from robust_control_ros.resources import config_path


def _raw(name):
    return yaml.safe_load(config_path('scenarios', f'{name}.yaml').read_text())


def test_every_scenario_file_loads():
    files = sorted(p.stem for p in config_path('scenarios').glob('estimation_*.yaml'))
    assert tuple(files) == SCENARIO_NAMES
    for name in SCENARIO_NAMES:
        scenario = load_estimation_scenario(name)
        assert scenario.cases and scenario.criteria and scenario.expect == 'pass'


@pytest.mark.parametrize('edit, field', [
    (lambda r: r.update(colour='red'), 'estimation_s1.colour'),
    (lambda r: r['experiment'].update(delya=1e-4), 'estimation_s1.cases[0].experiment.delya'),
    (lambda r: r['experiment']['excitation'].update(kind='sine'), 'estimation_s1.cases[0].experiment.excitation.kind'),
    (lambda r: r['estimator'].update(p0=-1), 'estimation_s1.cases[0].estimator.p0'),
    (lambda r: r['criteria'][0].update(metric='accuracy'), 'estimation_s1.criteria[0].metric'),
    (lambda r: r['criteria'][0].update(run='nope'), 'estimation_s1.criteria[0].run'),
    (lambda r: r['criteria'][0].update(cases=['nope']), 'estimation_s1.criteria[0].cases'),
    (lambda r: r['criteria'][0].pop('param'), 'estimation_s1.criteria[0].param'),
    (lambda r: r['runs'][0].update(kind='magic'), 'estimation_s1.cases[0].runs[0].kind'),
    (lambda r: r.update(system='pmsm'), 'estimation_s1.system'),
])
def test_strict_loader_names_the_bad_field(edit, field):
    raw = copy.deepcopy(_raw('estimation_s1'))
    edit(raw)
    with pytest.raises(ConfigError) as info:
        estimation_scenario_from_mapping(raw, where='estimation_s1')
    assert info.value.field == field


def test_cases_from_other_scenarios_take_their_experiment():
    s5 = load_estimation_scenario('estimation_s5')
    assert s5.case('nan_s3').experiment['kind'] == 'pmsm_imposed_speed'
    assert s5.case('nan_s1').estimator['plant_model'] == 'dc_locked_rotor'
    assert s5.case('no_d_excitation').experiment['references']['i_d_levels'] == [0.0]
    s4 = load_estimation_scenario('estimation_s4')
    assert s4.case('nominal').experiment['speed']['final'] == pytest.approx(0.8 * 942.5)   # "0.8*942.5"


def test_bad_input_injection_counts():
    s1 = load_estimation_scenario('estimation_s1').case('delay_0.15ms')
    rec, truth = build_record(s1.experiment, 0)
    assert truth['R_a'] == 2.0 and truth['delay'] == 1.5e-4
    n = len(rec['t'])
    bad, injected = corrupt_record(rec, {'kind': 'drop', 'fraction': 0.01}, 'dc_locked_rotor', 0)
    assert len(bad['t']) == n - 40 and 1 <= injected['GAP'] <= 40
    bad, injected = corrupt_record(rec, {'kind': 'nan', 'fraction': 0.01, 'field': 'current'}, 'dc_locked_rotor', 0)
    assert int(sum(bad['i_mean'] != bad['i_mean'])) == injected['NONFINITE_INPUT'] == 40


def _assert_all_pass(name):
    _, results = check(name)
    failed = [str(r) for r in results if not r.passed]
    assert not failed, '\n'.join(failed)
    return results


@pytest.mark.slow
def test_s1_dc_locked_rotor():
    results = _assert_all_pass('estimation_s1')
    assert len(results) >= 30


@pytest.mark.slow
def test_s2_dc_mechanical():
    _assert_all_pass('estimation_s2')


@pytest.mark.slow
def test_s3_pmsm_mode_b_and_mode_a():
    _assert_all_pass('estimation_s3')


@pytest.mark.slow
def test_s4_salient_pmsm():
    _assert_all_pass('estimation_s4')


@pytest.mark.slow
def test_s5_negative_and_robustness():
    _assert_all_pass('estimation_s5')
