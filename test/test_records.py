"""Recording checks on bag messages: periods missing from a plant_state stream, and how a run reports them."""
from types import SimpleNamespace

from robust_control_ros.records import missing_periods
from robust_control_ros.verdict import verdict_table


def _rows(times):
    return [(0, SimpleNamespace(data=[100.0 + t, t, 0.0])) for t in times]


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
