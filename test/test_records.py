"""Recording checks on bag messages: periods missing from a plant_state stream, controller faults, and how a
run's verdict reports them."""
from types import SimpleNamespace

import pytest

from robust_control_ros.barrier import topics as barrier_topics
from robust_control_ros.barrier.params import BarrierParams
from robust_control_ros.barrier.report import opening_criteria
from robust_control_ros.records import (controller_faults, labelled_rows, latched_faults, lockstep_figures,
                                        missing_periods, multiarray_rows, realtime_block)
from robust_control_ros.resources import config_path
from robust_control_ros.scenario import load_scenario
from robust_control_ros.verdict import cases_verdict, runner_verdict, verdict_table


def _dim(label, size, stride):
    return SimpleNamespace(label=label, size=size, stride=stride)


def _rows(times):
    return [(0, SimpleNamespace(layout=SimpleNamespace(dim=[_dim('stamp,t,x', 3, 3)]), data=[100.0 + t, t, 0.0]))
            for t in times]


def _batches(times, size):
    """The same samples as composed execution sends them: ``size`` per message (the last one shorter)."""
    out = []
    for i in range(0, len(times), size):
        chunk = times[i:i + size]
        data = [v for t in chunk for v in (100.0 + t, t, 0.0)]
        layout = SimpleNamespace(dim=[_dim('samples', len(chunk), 3 * len(chunk)), _dim('stamp,t,x', 3, 3)])
        out.append((0, SimpleNamespace(layout=layout, data=data)))
    return out


def test_a_batch_reads_as_the_samples_it_carries():
    times = [0.001 * k for k in range(25)]
    single, batched = _rows(times), _batches(times, 8)
    assert len(batched) == 4
    assert labelled_rows(batched) == labelled_rows(single)
    labels, samples = multiarray_rows(batched[-1][1])
    assert labels == ['stamp', 't', 'x'] and len(samples) == 1 and samples[0][1] == pytest.approx(0.024)


def test_holes_count_the_same_in_batches():
    times = [0.0005 * k for k in range(1000) if not (100 <= k < 103 or k == 500)]
    assert missing_periods(_batches(times, 80)) == missing_periods(_rows(times))


def test_the_realtime_block_comes_from_the_loop_that_paced_the_run():
    stats = {'/pmsm/plant_simulator: plant': {'loop.period_us': 1000.0, 'loop.ticks': 10.0},
             'control_loop: loop': {'loop.period_us': 125.0, 'loop.ticks': 32000.0, 'loop.missed_deadlines': 16.0,
                                    'loop.total_overruns': 9.0, 'loop.run_realtime_factor': 0.9995,
                                    'loop.run_lateness_p99_us': 12.0, 'loop.run_work_p99_us': 61.0,
                                    'loop.wait_policy': 'spin', 'loop.sched_fifo': 0.0, 'loop.cpu': 1.0}}
    composed = realtime_block(stats, 'composed')
    assert composed == {'execution': 'composed', 'source': 'control_loop: loop', 'rate_hz': 8000.0, 'ticks': 32000,
                        'missed_deadlines': 16, 'overruns': 9, 'realtime_factor': 0.9995, 'wake_p99_us': 12.0,
                        'work_p99_us': 61.0, 'wait_policy': 'spin', 'sched_fifo': False, 'cpu': 1}
    separate = realtime_block(stats, 'separate')
    assert separate['source'] == '/pmsm/plant_simulator: plant' and separate['rate_hz'] == 1000.0
    assert realtime_block({}, 'composed') == {'execution': 'composed', 'source': None}
    # the CAN bridge reports its devices before its bus: the loop's figures are the bus status's
    can = {'can_bridge: actuator_1': {'state': 'OPERATION ENABLED'},
           'can_bridge: bus': {'loop.period_us': 4000.0, 'loop.ticks': 2000.0}}
    block = realtime_block(can, 'separate')
    assert block['source'] == 'can_bridge: bus' and block['rate_hz'] == 250.0 and block['ticks'] == 2000


def test_a_whole_stream_misses_nothing_and_a_reset_is_not_a_gap():
    times = [0.001 * k for k in range(50)] + [0.001 * k for k in range(200)]   # warm-up, reset to t = 0, run
    result = missing_periods(_rows(times))
    assert result['missing'] == 0 and result['rows'] == 250 and abs(result['period'] - 0.001) < 1e-12


def test_each_hole_counts_its_periods():
    times = [0.0005 * k for k in range(1000) if not (100 <= k < 103 or k == 500)]
    result = missing_periods(_rows(times))
    assert result['missing'] == 4 and result['rows'] == 996
    assert abs(result['period'] - 0.0005) < 1e-12


def test_no_stream_or_one_row_misses_nothing():
    assert missing_periods([]) == {'rows': 0, 'period': None, 'missing': 0}
    assert missing_periods(_rows([0.3]))['missing'] == 0


def test_the_verdict_table_fails_a_run_with_holes_in_its_bag():
    summary = {'criteria': [{'criterion': 'max_error <= 1', 'value': 0.5, 'passed': True}], 'passed': False,
               'late_commands': 0, 'recording': {'rows': 996, 'period': 0.0005, 'missing': 4}}
    table = verdict_table(summary)
    assert 'plant_state periods missing from the bag' in table and table.splitlines()[-2].endswith('FAIL')
    assert table.splitlines()[-1] == 'scenario: FAIL'


def test_only_the_experiment_counts_when_its_start_is_given():
    # two rows lost while DDS matched the recorder (t = 0.002, 0.003), none after the start at t = 0.010
    times = [0.0, 0.001] + [0.001 * k for k in range(4, 100)]
    assert missing_periods(_rows(times))['missing'] == 2
    assert missing_periods(_rows(times), t_from=0.010)['missing'] == 0
    # a lock-step run: warm-up, reset to t = 0 (the start), a hole at t = 0.050
    times = [0.001 * k for k in range(30)] + [0.001 * k for k in range(100) if k != 50]
    assert missing_periods(_rows(times), t_from=0.0) == {'rows': 99, 'period': missing_periods(
        _rows(times), t_from=0.0)['period'], 'missing': 1}


# ------------------------------------------------------------------ controller faults
def _controller_rows(faults, first_active=2, active_until=None):
    """controller_state rows with the given fault codes, idle before ``first_active`` (and from ``active_until``)."""
    active_until = len(faults) if active_until is None else active_until
    return [{'stamp': 0.01 * k, 't_ref': 0.01 * (k - first_active), 'active': float(first_active <= k < active_until),
             'fault': float(code)} for k, code in enumerate(faults)]


def test_faults_count_from_the_first_active_row_by_name():
    gap, rejected = barrier_topics.FAULT_CODES['measurement_gap'], barrier_topics.FAULT_CODES['rejected_measurement']
    rows = _controller_rows([rejected, rejected, 0, rejected, 0, gap, gap, gap, 99], active_until=5)
    assert controller_faults(rows, barrier_topics.FAULT_CODES) == {'rejected_measurement': 1, 'measurement_gap': 3,
                                                                   'code 99': 1}
    assert controller_faults(rows, barrier_topics.FAULT_CODES, names=('measurement_gap', 'no_such_fault')) == {
        'measurement_gap': 3}


def test_a_bag_without_the_fault_column_or_without_an_opening_has_no_faults():
    rows = [{'stamp': 0.01 * k, 'active': 1.0, 't_ref': 0.01 * k} for k in range(10)]
    assert controller_faults(rows, barrier_topics.FAULT_CODES) == {}
    idle = _controller_rows([barrier_topics.FAULT_CODES['measurement_gap']] * 5, first_active=5)
    assert controller_faults(idle, barrier_topics.FAULT_CODES) == {}


def test_only_latched_faults_of_the_systems_table_count():
    from robust_control_ros.ra_pkm import topics as ra_pkm_topics
    from robust_control_ros.visual_servo import topics as vs_topics
    codes = ra_pkm_topics.FAULT_CODES
    ra_pkm = _controller_rows([0, 0, 0, codes['rejected_measurement'], codes['stale_measurement'],
                               codes['stale_measurement']])
    assert latched_faults('ra_pkm', ra_pkm) == {'stale_measurement': 2}
    # a lost image feature is refused for one frame in normal visual-servo runs: not a latched fault
    lost = _controller_rows([0, 0, vs_topics.FAULT_CODES['lost_feature'], vs_topics.FAULT_CODES['stale_phi']])
    assert latched_faults('visual_servo', lost) == {}
    assert latched_faults('identification', ra_pkm) == {}      # no fault table


# ------------------------------------------------------------------ the runner's verdict
def test_an_interrupted_run_fails_and_says_how_far_it_got():
    summary = runner_verdict({'criteria': [], 'passed': True}, 4.0, interrupted=True, elapsed=1.0)
    assert summary['passed'] is False
    assert summary['verdict_reason'] == 'interrupted after 1.00 s of plant time of 4 s'
    early = runner_verdict({'passed': True}, 5.0, interrupted=True, elapsed=None)
    assert early['passed'] is False and 'before the experiment began' in early['verdict_reason']


def test_a_complete_run_keeps_the_verdict_of_its_criteria():
    assert runner_verdict({'passed': True, 'recording': {'missing': 0}}, 4.0) == {'passed': True,
                                                                                 'recording': {'missing': 0}}
    assert runner_verdict({'passed': False}, 4.0) == {'passed': False}


def test_a_failed_run_a_run_with_holes_latched_faults_or_no_verdict_fail_with_their_reasons():
    failed = runner_verdict({'error': 'node barrier_controller exited with status -9:\nlog tail'}, 5.0)
    assert failed['passed'] is False
    assert failed['verdict_reason'] == 'the run failed: node barrier_controller exited with status -9:'
    holes = runner_verdict({'passed': True, 'recording': {'missing': 3}}, 5.0)
    assert holes['passed'] is False and holes['verdict_reason'] == '3 plant periods missing from the bag'
    faulted = runner_verdict({'passed': True, 'controller_faults': {'measurement_gap': 12}}, 5.0)
    assert faulted['passed'] is False
    assert faulted['verdict_reason'] == 'latched controller faults: measurement_gap (12 rows)'
    assert runner_verdict({'metrics': {}}, 5.0)['passed'] is False


def test_an_expected_failure_may_trip_the_following_error_window_but_not_lose_its_measurements():
    runaway = {'expect': 'failure', 'passed': True, 'controller_faults': {'following_error': 40}}
    assert runner_verdict(dict(runaway), 4.0)['passed'] is True
    stalled = dict(runaway, controller_faults={'following_error': 40, 'stale_measurement': 1})
    assert runner_verdict(stalled, 4.0)['verdict_reason'] == 'latched controller faults: stale_measurement (1 rows)'
    assert runner_verdict(dict(runaway, expect='pass'), 4.0)['passed'] is False


def test_a_multi_case_run_fails_if_a_case_was_interrupted_or_did_not_run():
    first = runner_verdict({'passed': True}, 4.0, interrupted=True, elapsed=1.0)
    summary = cases_verdict({'cases': {'R+50': first}, 'interrupted': True, 'passed': True}, 2)
    assert summary['passed'] is False
    assert summary['verdict_reason'] == ('R+50: interrupted after 1.00 s of plant time of 4 s; '
                                         '1 of 2 cases ran (interrupted)')
    both = cases_verdict({'cases': {'a': {'passed': True}, 'b': {'passed': True}}, 'passed': True}, 2)
    assert both['passed'] is True and 'verdict_reason' not in both


def test_the_verdict_table_says_why_the_runner_failed_the_run():
    summary = runner_verdict({'criteria': [{'criterion': 'emax <= 0.01', 'value': 0.002, 'passed': True}],
                              'passed': True}, 4.0, interrupted=True, elapsed=1.0)
    assert verdict_table(summary).splitlines()[-1] == (
        'scenario: FAIL: interrupted after 1.00 s of plant time of 4 s')


# ------------------------------------------------------------------ the barrier's verdict
def _barrier_params():
    return BarrierParams.from_mapping(load_scenario(config_path('scenarios', 'barrier_open.yaml')).sections['params'])


def _opening_rows(last_t_ref, faults=()):
    """Active controller rows of an opening from t_ref 0 to ``last_t_ref``, then idle rows (codes ``faults``)."""
    n = int(round(last_t_ref / 0.01)) + 1
    rows = [{'stamp': 0.01 * k, 't_ref': 0.01 * k, 'active': 1.0, 'fault': 0.0} for k in range(n)]
    return rows + [{'stamp': 0.01 * (n + k), 't_ref': float('nan'), 'active': 0.0, 'fault': float(code)}
                   for k, code in enumerate(faults)]


GOOD_OPENING = {'impact_speed_bar': None, 'impact_ok': True, 'max_current_mean': 12.0}


def _failed(criteria):
    return [c['criterion'] for c in criteria if not c['passed']]


def test_a_complete_gentle_opening_within_the_rating_passes_every_criterion():
    criteria = opening_criteria(GOOD_OPENING, _opening_rows(4.99, faults=(0, 0)), _barrier_params(), 5.0)
    assert len(criteria) == 4 and not _failed(criteria)
    assert criteria[0]['value'] == 4.99 and criteria[1]['value'] == 0


def test_an_aborted_opening_fails_and_names_its_fault():
    gap = barrier_topics.FAULT_CODES['measurement_gap']
    criteria = opening_criteria(GOOD_OPENING, _opening_rows(1.2, faults=(gap,) * 30), _barrier_params(), 5.0)
    assert _failed(criteria) == ['opening completed: last active t_ref >= 4.98 s', 'no controller fault: '
                                 'measurement_gap (30)']
    assert criteria[0]['value'] == 1.2 and criteria[1]['faults'] == {'measurement_gap': 30}


def test_a_hard_stop_impact_or_a_current_above_the_rating_fails():
    rows = _opening_rows(4.99)
    hard = opening_criteria(dict(GOOD_OPENING, impact_speed_bar=0.2, impact_ok=False), rows, _barrier_params(), 5.0)
    assert _failed(hard) == ['stop impact speed <= 0.05 rad/s (bar)'] and hard[2]['value'] == 0.2
    hot = opening_criteria(dict(GOOD_OPENING, max_current_mean=20.5), rows, _barrier_params(), 5.0)
    assert _failed(hot) == ['max period-mean current <= i_aM = 20 A']


def test_the_loop_figures_come_from_the_plant_that_paced_the_run():
    separate = {'loop_statistics': {'plant_simulator: plant': {'late_commands': 3.0, 'realtime_factor': 0.71}},
                'realtime': {'realtime_factor': 0.5}}
    assert lockstep_figures(separate) == {'late_commands': 3, 'realtime_factor': 0.71}
    can = {'loop_statistics': {'can_bridge: bus': {'late_commands': 1.0, 'realtime_factor': 0.99},
                               'can_bridge: actuator_1': {'late_commands': 7.0}}}
    assert lockstep_figures(can) == {'late_commands': 1, 'realtime_factor': 0.99}
    composed = {'loop_statistics': {'plant_simulator: plant': {}}, 'realtime': {'realtime_factor': 0.9993}}
    assert lockstep_figures(composed) == {'late_commands': 0, 'realtime_factor': 0.9993}
    assert lockstep_figures({}) == {'late_commands': 0, 'realtime_factor': None}


def test_loop_statistics_of_a_namespace_leave_out_another_runs_nodes_of_the_same_name():
    from robust_control_ros.records import node_loop_statistics

    def status(name, level, values):        # as the bag reader gives them
        items = [SimpleNamespace(key=k, value=v) for k, v in values.items()]
        return SimpleNamespace(name=name, level=level, message='ok', values=items)

    def report(node, missed):
        return (0, SimpleNamespace(status=[status('plant_simulator: plant', 0,
                                                  {'loop.missed_deadlines': str(missed), 'node': node})]))

    messages = [report('/barrier/plant_simulator', 1), report('/pmsm/plant_simulator', 99)]
    assert node_loop_statistics(messages)['plant_simulator: plant']['loop.missed_deadlines'] == 99.0
    ours = node_loop_statistics(messages, '/barrier')['plant_simulator: plant']
    assert ours['loop.missed_deadlines'] == 1.0 and ours['node'] == '/barrier/plant_simulator'
    # a report without the node (an older bag) is kept
    old = (0, SimpleNamespace(status=[status('x: y', 0, {})]))
    assert 'x: y' in node_loop_statistics([old], '/barrier')
