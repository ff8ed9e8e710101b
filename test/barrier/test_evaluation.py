"""The paper's evaluation of the boom barrier (Sec. VII; docs/evaluation.md: scenario table,
S0 checks, baseline, ±15 % tolerance).

Every cell runs the plant, controller and reference code of the nodes on the nominal design artifact
(config/barrier/designs/nominal). Whole file ≈ 15 s on two cores.
"""
import json
import math

import numpy as np
import pytest

from robust_control_ros.barrier import configure, driver
from robust_control_ros.barrier.baseline_tuning import KD_GRID, KP_GRID, tune_baseline
from robust_control_ros.barrier.evaluation import (SCENARIO_IDS, CheckResult, ErrorSignFlip, EvaluationTable,
                                                   compare_with_check_values, evaluate_scenarios, frozen_design,
                                                   impact_safety, load_check_values, paper_controllers,
                                                   s0_check_controllers)
from robust_control_ros.barrier.evaluation_command import run_evaluation_command
from robust_control_ros.barrier.control import FeedbackLinearisingPD
from robust_control_ros.barrier.metrics import IMPACT_SPEED_LIMIT
from robust_control_ros.barrier.params import BarrierParams
from robust_control_ros.barrier.plant import BarrierMeasurement
from robust_control_ros.barrier.reference import ReferenceSample
from robust_control_ros.scenario import load_scenario

CHECK_VALUES = load_check_values()
TOLERANCE = CHECK_VALUES['tolerance']
TABLE_CELLS = [(s, c) for s, row in CHECK_VALUES['table'].items() for c in row]


@pytest.fixture(scope='module')
def table():
    return evaluate_scenarios(keep_logs=False)


@pytest.fixture(scope='module')
def s0_checks():
    return evaluate_scenarios(['S0'], s0_check_controllers(), keep_logs=False)


# ------------------------------------------------------------------------------------------- scenario files
PLANT_CHANGES = {                      # docs/evaluation.md: what each scenario changes with respect to S0
    'S0avg': {'mode': 'paper_avg'},
    'S1': {'mismatch': {'J_scale': 1.2, 'fr_scale': 1.2}},
    'S2': {'mismatch': {'J_scale': 0.8, 'fr_scale': 0.8}},
    'S3': {'mismatch': {'J_scale': 0.8, 'fr_scale': 1.2}},
    'S4': {'mismatch': {'J_scale': 1.2, 'fr_scale': 0.8}},
    'S5': {'wind': {'tau_w0': 10.0, 'tau_w1': 5.0, 'f_w': 0.5}},
    'S6': {'wind': {'tau_w0': -10.0, 'tau_w1': 5.0, 'f_w': 0.5}},
    'S7': {'params_override': {'n_br': 2}},   # a plant-only change: the controller keeps n_br = 0
    'S8': {'sensing': {'speed_meas': 'enc', 'cpr': 0, 'delay': 1}},
    'S10': {'sensing': {'speed_meas': 'enc', 'cpr': 256, 'delay': 1}},
    'S9': {'mismatch': {'J_scale': 0.8, 'fr_scale': 0.8}, 'wind': {'tau_w0': -10.0, 'tau_w1': 5.0, 'f_w': 0.5},
           'sensing': {'speed_meas': 'enc', 'cpr': 0, 'delay': 1}},
}


def test_scenario_s0_is_nominal_with_design_reference_and_lmi_20_gains():
    s0 = load_scenario('barrier_S0')
    assert s0.duration == 5.0
    assert s0.sections['plant']['mode'] == 'switched' and s0.sections['plant']['n_sub'] == 1000
    assert s0.sections['plant']['sensing'] == {'speed_meas': 'ideal', 'cpr': 0, 'delay': 0}
    assert s0.sections['reference']['kind'] == 'design'
    point = s0.sections['controller']['design_point']
    assert point == {'alpha_decay': 20.0, 'theta_sector': pytest.approx(math.pi / 6)}
    law, reference, design = configure.controller_parts(BarrierParams.from_mapping(s0.sections['params']),
                                                        s0.sections, s0.duration)
    assert (law.k_p, law.k_d) == pytest.approx((6.8059, 0.3257), rel=1e-3)   # Fig. 10, (20, π/6)
    assert len(reference) == 501


@pytest.mark.parametrize('scenario', [s for s in SCENARIO_IDS if s != 'S0'])
def test_scenario_file_differs_from_s0_only_by_its_plant_change(scenario):
    s0 = load_scenario('barrier_S0').sections
    other = load_scenario(f'barrier_{scenario}').sections
    expected_plant = dict(s0['plant'], **PLANT_CHANGES[scenario])
    assert other['plant'] == expected_plant
    assert other['controller'] == s0['controller']
    assert other['params'] == s0['params']


# ------------------------------------------------------------------------------------------- scenario table
@pytest.mark.parametrize('scenario,controller', TABLE_CELLS, ids=[f'{s}-{c}' for s, c in TABLE_CELLS])
def test_table_6_5_cell_within_15_percent(table, scenario, controller):
    results = compare_with_check_values(table, {scenario: {controller: CHECK_VALUES['table'][scenario][controller]}},
                                        TOLERANCE)
    assert len(results) == len(CHECK_VALUES['table'][scenario][controller])
    for r in results:
        assert r.passed, f'{scenario}/{controller} {r.metric}: {r.measured} vs {r.expected} ({r.rel_error})'


def test_feedforward_only_slams_into_the_stop_in_every_switched_scenario(table):
    """On the real driver the bias of (14) makes the FF-only bar run ahead into the stop."""
    for scenario in table.scenarios:
        m = table.cell(scenario, 'ff')
        if scenario == 'S0avg':
            assert m['impact_ok']                     # on the model it inverts, FF alone is fine
        else:
            assert m['impact_speed_bar'] > 0.2 and m['t_stop'] < 2.24   # before the reference's t99


def test_proposed_controllers_meet_the_impact_target_in_s0_to_s10(table):
    """Safety target (docs/evaluation.md): the LMI controllers never reach the open stop faster than 0.05 rad/s."""
    assert impact_safety(table) == []
    for scenario in table.scenarios:
        for key in ('lmi_10_pi6', 'lmi_20_pi6', 'lmi_30_pi18'):
            m = table.cell(scenario, key)
            assert m['impact_speed_bar'] is None or m['impact_speed_bar'] <= IMPACT_SPEED_LIMIT
            assert m['t99'] is not None and abs(m['t99'] - 2.24) <= 0.03     # 2.23-2.25 s


def test_only_lmi_30_oscillates_and_only_under_s9(table):
    """With delays the larger alpha design oscillates; in S9 only LMI (30, π/18) does."""
    for scenario in table.scenarios:
        for c in table.controllers:
            peaks = table.cell(scenario, c.key)['speed_peaks']
            assert (peaks > 1) == (scenario == 'S9' and c.key == 'lmi_30_pi18'), (scenario, c.key, peaks)


def test_lmi_beats_the_baseline_nominally_by_3_8_to_5_1(table):
    baseline = table.cell('S0', 'baseline')['nrmse_window']
    for key in ('lmi_10_pi6', 'lmi_20_pi6', 'lmi_30_pi18'):
        assert 3.8 * 0.95 <= baseline / table.cell('S0', key)['nrmse_window'] <= 5.1 * 1.05


# ------------------------------------------------------------------------------------------- S0 checks
def test_bias_corrected_inverse_on_s0(s0_checks, table):
    for controller, values in CHECK_VALUES['s0_checks']['S0'].items():
        if controller == 'wrong_sign':
            continue
        results = compare_with_check_values(s0_checks, {'S0': {controller: values}}, TOLERANCE)
        assert results and all(r.passed for r in results), results
    # the correction removes most of the FF error (0.324 -> 0.034) and improves the PD (0.0115 -> 0.0068)
    assert s0_checks.cell('S0', 'ff_bias')['nrmse_window'] < 0.15 * table.cell('S0', 'ff')['nrmse_window']
    assert s0_checks.cell('S0', 'lmi_10_pi6_bias')['nrmse_window'] < table.cell('S0', 'lmi_10_pi6')['nrmse_window']


def test_wrong_sign_feedback_of_the_printed_eq_32_fails(s0_checks):
    """K = [−3.385, −0.2677] (b2 of the printed (32)): NRMSE 1.50 / 0.94, the bar stalls at 36°."""
    expected = {'S0': {'wrong_sign': CHECK_VALUES['s0_checks']['S0']['wrong_sign']}}
    results = compare_with_check_values(s0_checks, expected, TOLERANCE)
    assert len(results) == 3 and all(r.passed for r in results), results
    m = s0_checks.cell('S0', 'wrong_sign')
    assert m['t99'] is None and m['t_stop'] is None


def test_error_sign_flip_is_the_law_with_negated_gains():
    """The wrong-sign loop is u = u_ff − |K| e through the same inverse (19), at the measured back-EMF."""
    params = frozen_design().params
    k_p, k_d = 3.385, 0.2677
    flipped = ErrorSignFlip(FeedbackLinearisingPD(params, k_p, k_d))
    measurement = BarrierMeasurement(theta_m=120.0, omega_m=180.0)
    ref = ReferenceSample(t=0.5, theta_m=130.0, omega_m=200.0, u_ff=14.0)
    command = flipped.update(0.5, measurement, ref)
    e_theta, e_omega = ref.theta_m - measurement.theta_m, ref.omega_m - measurement.omega_m
    u = ref.u_ff - k_p * e_theta - k_d * e_omega
    delta, u_s = driver.fl_inverse(u, params.k_t * measurement.omega_m, params.V_hat)
    assert command.u == pytest.approx(u, rel=1e-12)
    assert command.u_fb == pytest.approx(-(k_p * e_theta + k_d * e_omega), rel=1e-12)
    assert (command.e_theta, command.e_omega) == pytest.approx((e_theta, e_omega))
    assert (command.delta, command.u_s) == pytest.approx((delta, u_s), rel=1e-12)


# ------------------------------------------------------------------------------------------- baseline
def test_baseline_tuning_protocol():
    tuning = tune_baseline()
    expected = CHECK_VALUES['baseline_protocol']
    assert len(tuning.trials) == len(KP_GRID) * len(KD_GRID) == expected['tried']
    assert len(tuning.accepted) == expected['accepted']
    assert [tuning.winner.k_pb, tuning.winner.k_db] in expected['winners']
    assert tuning.winner.metrics['nrmse_window'] == pytest.approx(expected['winner_nrmse_window'], rel=TOLERANCE)
    assert tuning.reference_t99 == pytest.approx(2.24, abs=0.03)          # OCP t99
    by_pair = {(t.k_pb, t.k_db): t for t in tuning.trials}
    # the grid's best tracker (0.16, 0.04) is rejected by the current criterion (iv) alone
    best = by_pair[(0.16, 0.04)]
    assert [r.split(':')[0] for r in best.rejections] == ['(iv)']
    assert best.metrics['nrmse_window'] < tuning.winner.metrics['nrmse_window']
    # low k_pb never reaches 99 % in time: the spring's residual torque needs a position error to hold
    assert all(not by_pair[(0.0, kd)].accepted for kd in KD_GRID)


# ------------------------------------------------------------------------------------------- comparison, command
def _one_cell_table(metrics):
    controllers = paper_controllers()[:1]
    return EvaluationTable(('S0',), controllers, {('S0', 'ff'): metrics})


def test_comparison_reports_relative_error_and_the_15_percent_boundary():
    table = _one_cell_table({'nrmse_window': 0.114, 'impact_speed_bar': None, 't_stop': 2.3})
    expected = {'S0': {'ff': {'nrmse_window': 0.1, 't_stop': 2.0, 'impact_speed_bar': 0.4}},
                'S9': {'ff': {'nrmse_window': 0.5}}}                        # absent cell: skipped
    results = {r.metric: r for r in compare_with_check_values(table, expected, 0.15)}
    assert set(results) == {'nrmse_window', 't_stop', 'impact_speed_bar'}
    assert results['nrmse_window'].rel_error == pytest.approx(0.14) and results['nrmse_window'].passed
    assert results['t_stop'].rel_error == pytest.approx(0.15) and results['t_stop'].passed
    assert results['impact_speed_bar'] == CheckResult('S0', 'ff', 'impact_speed_bar', 0.4, None, None, False)
    tighter = {r.metric: r for r in compare_with_check_values(table, expected, 0.1)}
    assert not tighter['nrmse_window'].passed and not tighter['t_stop'].passed


@pytest.mark.slow
def test_evaluation_command_writes_table_comparison_and_figures(tmp_path, capsys):
    status = run_evaluation_command(tmp_path, scenarios=['S0', 'S9'], progress=False)
    assert status == 0
    for name in ('table.md', 'table.csv', 'table.json', 'comparison.md', 'comparison.json', 'baseline_tuning.md',
                 'fig11_S0_lmi_20_pi6.png', 'fig12_S0.png', 'fig12_S9.png'):
        assert (tmp_path / name).stat().st_size > 0, name
    comparison = json.loads((tmp_path / 'comparison.json').read_text())
    assert comparison['passed'] and {r['scenario'] for r in comparison['results']} == {'S0', 'S9'}
    cells = json.loads((tmp_path / 'table.json').read_text())['cells']
    assert len(cells) == 2 * 5
    s0_l20 = next(c for c in cells if c['scenario'] == 'S0' and c['controller'] == 'lmi_20_pi6')
    assert s0_l20['nrmse_window'] == pytest.approx(0.0092, rel=TOLERANCE)
    assert np.isclose(float((tmp_path / 'table.csv').read_text().splitlines()[1].split(',')[2]),
                      cells[0]['nrmse_window'])
    assert 'LMI (20, π/6)' in capsys.readouterr().out
