"""DiagnosticsReporter over real DDS: loop keys, fault -> WARN, stale watchdog -> WARN then ERROR."""
import time

import pytest

from robust_control_ros.ros.diagnostics import DiagnosticsReporter, format_value
from robust_control_ros.ros.timing import LoopStats
from robust_control_ros.ros.watchdog import InputWatchdog

DOMAIN_ID = 61


@pytest.fixture
def ros(ros_context):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    context = ros_context
    node = rclpy.create_node('diag_test_node', context=context)
    listener = rclpy.create_node('diag_listener', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(listener)
    yield node, listener, executor
    executor.shutdown()
    listener.destroy_node()
    node.destroy_node()


def _collect(node, listener, executor, trigger=None, count=1, timeout_s=5.0):
    """Subscribe to /diagnostics, wait for discovery, call ``trigger`` once, await ``count`` arrays."""
    from diagnostic_msgs.msg import DiagnosticArray
    received = []
    sub = listener.create_subscription(DiagnosticArray, '/diagnostics', received.append, 10)
    try:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end and not (node.count_subscribers('/diagnostics') > 0
                                               and sub.get_publisher_count() > 0):
            executor.spin_once(timeout_sec=0.02)
        if trigger is not None:
            trigger()
        while len(received) < count and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    finally:
        listener.destroy_subscription(sub)
    return received


def _values(status):
    return {kv.key: kv.value for kv in status.values}


def _stats_with_ticks():
    stats = LoopStats(0.01)
    for k in range(20):
        stats.record(k * 10_000_000, k * 10_000_000 + 1_000, k * 10_000_000 + 50_000)
    return stats


def test_subscriber_receives_loop_statistics_with_ok_level(ros):
    from diagnostic_msgs.msg import DiagnosticStatus
    node, listener, executor = ros
    reporter = DiagnosticsReporter(node, 'control loop', period_s=0.1, hardware_id='sim')
    reporter.add_loop('loop', _stats_with_ticks())
    reporter.set_value('mode', 'closed_loop')
    arrays = _collect(node, listener, executor, count=2)   # from the reporter's own timer
    assert len(arrays) >= 2
    status = arrays[-1].status[0]
    assert status.name == 'diag_test_node: control loop'
    assert status.hardware_id == 'sim'
    assert status.level == DiagnosticStatus.OK
    values = _values(status)
    for key in ('loop.rate_hz', 'loop.period_error_mean_us', 'loop.period_error_p99_us',
                'loop.period_error_max_us', 'loop.lateness_p99_us', 'loop.work_mean_us',
                'loop.work_max_us', 'loop.overruns', 'loop.ticks', 'loop.total_overruns'):
        assert key in values, key
    assert float(values['loop.rate_hz']) == pytest.approx(100.0)
    assert values['loop.ticks'] == '20'
    assert values['mode'] == 'closed_loop'
    assert values['node'] == node.get_fully_qualified_name()      # which run's node, whatever its short name


def test_fault_makes_next_status_warn_with_its_message_then_ok_again(ros):
    from diagnostic_msgs.msg import DiagnosticStatus
    node, listener, executor = ros
    reporter = DiagnosticsReporter(node, 'plant', period_s=60.0)
    reporter.fault('command_nan', 'command[0] (delta) is NaN; holding zero duty')
    reporter.fault('command_nan', 'command[1] (delta) is NaN; holding zero duty')
    arrays = _collect(node, listener, executor, reporter.publish_now)
    status = arrays[0].status[0]
    assert status.level == DiagnosticStatus.WARN
    assert status.message == 'command[1] (delta) is NaN; holding zero duty'
    assert _values(status)['fault.command_nan'] == '2'
    following = reporter.status()                  # no new fault in this period
    assert following.level == DiagnosticStatus.OK
    assert _values(following)['fault.command_nan'] == '2'   # the count is cumulative


def test_error_level_fault(ros):
    from diagnostic_msgs.msg import DiagnosticStatus
    node, _, _ = ros
    reporter = DiagnosticsReporter(node, 'drive', period_s=60.0)
    reporter.fault('can_timeout', 'drive 3 not answering', level=2)
    assert reporter.status().level == DiagnosticStatus.ERROR


def test_stale_watchdog_warns_then_errors_while_still_stale_then_recovers(ros):
    from diagnostic_msgs.msg import DiagnosticStatus
    node, _, _ = ros
    now = [100.0]
    reporter = DiagnosticsReporter(node, 'controller', period_s=60.0, now_fn=lambda: now[0])
    wd = InputWatchdog('joint_states', 0.05)
    reporter.add_watchdog(wd)
    wd.feed(100.0)
    assert reporter.status().level == DiagnosticStatus.OK
    now[0] = 101.0                                 # silent for 1 s
    first = reporter.status()
    assert first.level == DiagnosticStatus.WARN
    assert _values(first)['joint_states.stale'] == 'true'
    assert _values(first)['joint_states.trips'] == '1'
    now[0] = 102.0
    second = reporter.status()
    assert second.level == DiagnosticStatus.ERROR
    assert 'joint_states' in second.message
    wd.feed(102.0)
    now[0] = 102.01
    assert reporter.status().level == DiagnosticStatus.OK


def test_watchdog_trip_that_recovered_within_the_period_still_warns(ros):
    from diagnostic_msgs.msg import DiagnosticStatus
    node, _, _ = ros
    now = [0.0]
    reporter = DiagnosticsReporter(node, 'controller', period_s=60.0, now_fn=lambda: now[0])
    wd = InputWatchdog('joint_states', 0.05)
    reporter.add_watchdog(wd)
    wd.feed(0.0)
    reporter.status()
    wd.feed(0.5)                                   # a 0.5 s gap, over before the report
    now[0] = 0.51
    status = reporter.status()
    assert status.level == DiagnosticStatus.WARN
    assert _values(status)['joint_states.stale'] == 'false'


@pytest.mark.parametrize('value, text', [(3, '3'), (3.0, '3'), (0.125, '0.125'), (True, 'true'),
                                         (float('nan'), 'nan'), ('x', 'x')])
def test_format_value(value, text):
    assert format_value(value) == text
