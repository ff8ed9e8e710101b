"""The loop benchmark runs a loop in a fresh process and reports its statistics."""
import pytest

from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.loop_bench import format_table, measure_loop

DOMAIN_ID = 63


def test_measure_loop_fixed_reports_every_deadline_of_the_measured_second(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    result = measure_loop('fixed', 200.0, 1.0, domain_id=DOMAIN_ID)
    assert result['kind'] == 'fixed'
    # one second of 200 Hz deadlines: each ran or was counted missed (+-1 at the window edges)
    assert abs(result['ticks'] + result['missed_deadlines'] - 200) <= 1
    assert result['ticks'] >= 150
    assert result['rate_hz'] == pytest.approx(200.0, rel=0.25)
    assert result['messages_received'] > 0          # the executor serviced the subscription
    assert 0.0 < result['cpu_percent'] <= 200.0     # two cores at most
    assert result['sched_fifo'] in (0, 1)
    for key in ('period_error_mean_us', 'period_error_p99_us', 'period_error_max_us'):
        assert result[key] >= 0.0
    table = format_table([result])
    assert '| fixed | 200 |' in table


@pytest.mark.parametrize('args, field', [(('spin', 100.0, 1.0), 'kind'),
                                         (('fixed', 0.0, 1.0), 'rate_hz'),
                                         (('timer', 100.0, -1.0), 'duration_s')])
def test_measure_loop_refuses_bad_arguments(args, field):
    with pytest.raises(ConfigError) as info:
        measure_loop(*args)
    assert info.value.field == field
