"""LoopStats arithmetic, FixedRateLoop deadline logic, and both loops in a real node.

No timing bound is asserted (the machine is shared): tests check the loop's bookkeeping, which
holds however late the scheduler wakes us.
"""
import gc
import threading
import time

import numpy as np
import pytest

from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.timing import FixedRateLoop, LoopStats, RunHistogram, TimerLoop, monotonic_ns, wait_policy

DOMAIN_ID = 60
T_NS = 1_000_000          # 1 ms


class _Flag:
    def __init__(self):
        self._set = False

    def set(self):
        self._set = True

    def is_set(self):
        return self._set


def _feed(stats, rows):
    for deadline, wake, done in rows:
        stats.record(deadline, wake, done)


# --- LoopStats --------------------------------------------------------------------------------

def test_loop_stats_period_error_lateness_work_and_rate_on_synthetic_ticks():
    stats = LoopStats(1e-3)
    # wake alternately on time and 100 us late; work 30 us
    rows = [(k * T_NS, k * T_NS + (100_000 if k % 2 else 0), k * T_NS + (100_000 if k % 2 else 0) + 30_000)
            for k in range(11)]
    _feed(stats, rows)
    snap = stats.snapshot()
    assert snap['ticks'] == 11
    assert snap['period_error_mean_us'] == pytest.approx(100.0)     # every period is 1.1 or 0.9 ms
    assert snap['period_error_max_us'] == pytest.approx(100.0)
    assert snap['period_error_p99_us'] == pytest.approx(100.0)
    assert snap['lateness_mean_us'] == pytest.approx(500.0 / 11)   # 5 late ticks of 11
    assert snap['lateness_max_us'] == pytest.approx(100.0)
    assert snap['work_mean_us'] == pytest.approx(30.0)
    assert snap['work_max_us'] == pytest.approx(30.0)
    # 11 ticks from wake 0 to wake 10 ms: 10 periods in 10 ms
    assert snap['rate_hz'] == pytest.approx(1000.0)
    assert snap['overruns'] == 0 and snap['total_overruns'] == 0 and snap['missed_deadlines'] == 0


def test_loop_stats_overrun_when_work_ends_after_next_deadline_and_rephase_counts_missed_deadline():
    stats = LoopStats(1e-3)
    overran = [stats.record(0, 0, 50_000),
               stats.record(T_NS, T_NS, T_NS + 1_200_000),          # ends 0.2 ms after the next deadline
               stats.record(3 * T_NS, 3 * T_NS, 3 * T_NS + 50_000)]  # loop re-phased: deadline 2 skipped
    assert overran == [False, True, False]
    snap = stats.snapshot()
    assert snap['total_overruns'] == 1          # the skip is the consequence, not a second overrun
    assert snap['overruns'] == 1
    assert snap['missed_deadlines'] == 1
    # tick 3 came 2 periods after tick 1, exactly on time: no period error for it
    assert snap['period_error_max_us'] == pytest.approx(0.0)


def test_loop_stats_stall_between_ticks_is_one_overrun_with_missed_deadlines():
    stats = LoopStats(1e-3)
    stats.record(0, 0, 10_000)
    assert stats.record(4 * T_NS, 4 * T_NS + 20_000, 4 * T_NS + 30_000)   # deadlines 1..3 never ran
    assert stats.missed_deadlines == 3
    assert stats.total_overruns == 1
    assert stats.snapshot()['period_error_max_us'] == pytest.approx(20.0)   # measured against 4*T


def test_loop_stats_deadlines_missed_before_the_first_tick_count():
    stats = LoopStats(1e-3)
    stats.start(0)
    assert stats.record(3 * T_NS, 3 * T_NS, 3 * T_NS + 10_000)
    assert stats.missed_deadlines == 3
    assert stats.total_overruns == 1


def test_loop_stats_late_wake_beyond_next_deadline_is_an_overrun():
    stats = LoopStats(1e-3)
    stats.record(0, 0, 10_000)
    assert stats.record(T_NS, 2 * T_NS + 100_000, 2 * T_NS + 110_000)
    assert stats.snapshot()['lateness_max_us'] == pytest.approx(1100.0)


def test_loop_stats_window_rolls_but_counters_are_cumulative():
    stats = LoopStats(1e-3, window=10)
    rows = [(k * T_NS, k * T_NS, k * T_NS + (2 * T_NS if k < 3 else 10_000)) for k in range(30)]
    _feed(stats, rows)
    snap = stats.snapshot()
    assert snap['ticks'] == 30
    assert snap['total_overruns'] == 3
    assert snap['overruns'] == 0                # none in the last 10 ticks
    assert snap['work_max_us'] == pytest.approx(10.0)


def test_loop_stats_p99_matches_numpy_percentile():
    rng = np.random.default_rng(3)
    jitter = rng.integers(0, 300_000, size=501)
    wakes = np.arange(501) * T_NS + jitter
    stats = LoopStats(1e-3, window=1000)
    for k, wake in enumerate(wakes):
        stats.record(k * T_NS, int(wake), int(wake) + 5_000)
    expected = np.abs(np.diff(wakes) - T_NS) / 1e3
    snap = stats.snapshot()
    assert snap['period_error_p99_us'] == pytest.approx(np.percentile(expected, 99))
    assert snap['period_error_mean_us'] == pytest.approx(expected.mean())
    assert snap['lateness_p99_us'] == pytest.approx(np.percentile(jitter / 1e3, 99))


def test_loop_stats_empty_snapshot_is_zero_and_reset_clears():
    stats = LoopStats(0.01)
    assert stats.snapshot()['ticks'] == 0 and stats.snapshot()['rate_hz'] == 0.0
    stats.record(0, 0, 1)
    stats.set_info('sched_fifo', True)
    stats.reset()
    snap = stats.snapshot()
    assert snap['ticks'] == 0 and snap['sched_fifo'] == 1.0
    assert all(isinstance(v, float) for v in snap.values())


@pytest.mark.parametrize('period', [0.0, -1e-3, float('nan'), 11.0, 'fast'])
def test_invalid_period_is_a_config_error(period):
    with pytest.raises(ConfigError) as info:
        LoopStats(period)
    assert info.value.field == 'period_s'


def test_margin_larger_than_half_a_period_is_a_config_error():
    with pytest.raises(ConfigError, match='busy_wait_s'):
        FixedRateLoop(1e-3, lambda k, d: None, executor=None, stop=_Flag(), busy_wait_s=0.6e-3)


# --- FixedRateLoop logic without ROS ----------------------------------------------------------

def test_fixed_rate_loop_deadlines_are_absolute_multiples_of_the_period():
    period_ns = 5_000_000
    start = monotonic_ns() + period_ns
    stop = _Flag()
    seen = []

    def on_tick(k, deadline_ns):
        seen.append((k, deadline_ns))
        if len(seen) == 10:
            stop.set()

    FixedRateLoop(period_ns / 1e9, on_tick, executor=None, stop=stop, start_ns=start,
                  realtime=False).run()
    assert len(seen) == 10
    for k, deadline in seen:
        assert deadline == start + k * period_ns
    assert [k for k, _ in seen] == sorted({k for k, _ in seen})


def test_fixed_rate_loop_rephases_after_overrun_instead_of_bursting():
    period_ns = 10_000_000
    stop = _Flag()
    ticks = []

    def on_tick(k, deadline_ns):
        ticks.append((k, deadline_ns))
        if k == 3:
            time.sleep(0.025)               # 2.5 periods of work
            ticks.append(('done', monotonic_ns()))
        if len(ticks) >= 8:
            stop.set()

    loop = FixedRateLoop(period_ns / 1e9, on_tick, executor=None, stop=stop, realtime=False)
    loop.run()
    i = [entry[0] for entry in ticks].index('done')
    done_ns = ticks[i][1]
    k_next, deadline_next = ticks[i + 1]
    assert k_next >= 6                       # deadlines 4 and 5 had passed when tick 3 ended
    assert deadline_next > done_ns           # the next tick is at a future deadline, not a catch-up
    assert loop.stats.missed_deadlines >= k_next - 4
    assert loop.stats.total_overruns >= 1


def test_fixed_rate_loop_restores_garbage_collector_state():
    was_enabled = gc.isenabled()
    stop = _Flag()
    FixedRateLoop(2e-3, lambda k, d: stop.set() if k >= 2 else None, executor=None, stop=stop,
                  realtime=False).run()
    assert gc.isenabled() == was_enabled
    assert gc.get_freeze_count() == 0


def test_fixed_rate_loop_propagates_tick_exception():
    def on_tick(k, deadline_ns):
        raise RuntimeError('controller failed')

    with pytest.raises(RuntimeError, match='controller failed'):
        FixedRateLoop(2e-3, on_tick, executor=None, stop=_Flag(), realtime=False).run()


# --- wait policies below a millisecond, and the whole run's figures ------------------------------

def test_the_wait_policy_depends_on_the_period():
    assert wait_policy(125e-6) == ('spin', 125e-6)
    assert wait_policy(1e-3) == ('sleep+spin', 150e-6)
    name, busy = wait_policy(400e-6)
    assert name == 'spin' and busy == 400e-6
    assert wait_policy(10e-3) == ('sleep+spin', 150e-6)


def test_an_8_khz_loop_runs_without_sched_fifo_and_says_how_it_waited():
    stop = _Flag()
    ticks = []

    def on_tick(k, deadline_ns):
        ticks.append(k)
        if len(ticks) >= 400:
            stop.set()

    loop = FixedRateLoop(125e-6, on_tick, executor=None, stop=stop)
    loop.run()
    snap = loop.stats.snapshot()
    assert snap['wait_policy'] == 'spin' and snap['sched_fifo'] == 0.0 and snap['busy_wait_us'] == 125.0
    assert len(ticks) == 400 and ticks == sorted(set(ticks))
    assert loop.stats.ticks == 400


def test_a_loop_pinned_to_a_cpu_gives_the_affinity_back():
    import os
    before = os.sched_getaffinity(0)
    stop = _Flag()
    seen = []
    loop = FixedRateLoop(2e-3, lambda k, d: (seen.append(os.sched_getaffinity(0)), stop.set()), executor=None,
                         stop=stop, realtime=False)
    loop.run()
    assert os.sched_getaffinity(0) == before
    if len(before) > 1:
        assert seen[0] == {max(before)} and loop.stats.snapshot()['cpu'] == float(max(before))
    else:
        assert loop.stats.snapshot()['cpu'] == -1.0


def test_the_run_summary_counts_every_tick_and_every_missed_deadline():
    stats = LoopStats(1e-3, window=10)
    t0 = 10**12
    stats.start(t0)
    k = 0
    for i in range(100):
        if i == 50:
            k += 5                                   # five deadlines without a tick
        deadline = t0 + k * 1_000_000
        stats.record(deadline, deadline + 20_000, deadline + 20_000 + (900_000 if i == 10 else 40_000))
        k += 1
    run = stats.run_summary()
    assert run['ticks'] == 100 and run['missed_deadlines'] == 5
    assert run['realtime_factor'] == pytest.approx(100 / 105)
    assert run['wake_p99_us'] == 21.0                # every tick started 20 us late: the 1 us bin above
    assert run['work_p99_us'] == 41.0                # one long tick in 100 is above the 99th percentile
    assert stats.snapshot()['run_realtime_factor'] == pytest.approx(100 / 105)


def test_the_run_histogram_resolves_each_range_to_its_bin():
    h = RunHistogram()
    assert h.percentile(99.0) == 0.0
    for value in (-3.0, 0.5, 999.5, 1005.0, 55_555.0, 5e6):
        h.add(value)
    assert h.count == 6
    assert h.percentile(1.0) == 1.0 and h.percentile(50.0) == 1000.0
    assert h.percentile(66.0) == 1010.0 and h.percentile(83.0) == 56_000.0
    assert h.percentile(100.0) == 1_001_000.0        # beyond 1 s: the last bin


# --- with rclpy -------------------------------------------------------------------------------

@pytest.fixture
def ros_node(ros_context):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    context = ros_context
    node = rclpy.create_node('timing_test', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    yield node, executor
    executor.shutdown()
    node.destroy_node()


def test_fixed_rate_loop_runs_one_second_at_200_hz_and_services_callbacks_in_its_thread(ros_node):
    from std_msgs.msg import Float64
    node, executor = ros_node
    loop_thread = threading.get_ident()
    received, timer_calls, callback_threads = [], [], set()

    def on_message(msg):
        received.append(msg.data)
        callback_threads.add(threading.get_ident())

    def on_timer():
        timer_calls.append(monotonic_ns())
        callback_threads.add(threading.get_ident())

    publisher = node.create_publisher(Float64, 'timing_test/ticks', 10)
    node.create_subscription(Float64, 'timing_test/ticks', on_message, 10)
    node.create_timer(0.1, on_timer)
    stop = _Flag()
    period_ns = 5_000_000
    last = {}

    def on_tick(k, deadline_ns):
        publisher.publish(Float64(data=float(k)))
        last['k'] = k
        if k >= 199:                                     # deadline 199: one second of deadlines
            stop.set()

    # the first deadline is the loop's own (after its start-up gc.collect, which in the suite's big heap can
    # take longer than many periods: a start fixed before it counted 56 deadlines missed on a fresh clone)
    loop = FixedRateLoop(period_ns / 1e9, on_tick, executor=executor, stop=stop)
    loop.run()
    snap = loop.stats.snapshot()
    # every deadline from 0 to the last one either ran or was counted missed
    assert snap['ticks'] + snap['missed_deadlines'] == last['k'] + 1
    assert last['k'] >= 199
    # never more ticks than deadlines; most deadlines ran (the rate itself is measured by robust-control bench)
    assert 120 <= snap['ticks'] <= 200
    assert snap['sched_fifo'] in (0.0, 1.0)
    assert received, 'subscription callbacks were never serviced between ticks'
    assert len(timer_calls) >= 3                         # ~9 calls of the 10 Hz timer in 1 s: serviced throughout
    assert callback_threads == {loop_thread}


def test_fixed_rate_loop_returns_when_stop_is_set_from_a_callback(ros_node):
    node, executor = ros_node
    stop = _Flag()

    def on_tick(k, deadline_ns):
        if k == 0:  # armed at the first tick: the loop's start-up (gc freeze) takes longer in a big heap
            node.create_timer(0.05, stop.set)

    loop = FixedRateLoop(0.01, on_tick, executor=executor, stop=stop)
    loop.run()
    assert stop.is_set()
    assert 1 <= loop.stats.ticks <= 20


def test_timer_loop_feeds_the_same_stats(ros_node):
    node, executor = ros_node
    stop = _Flag()
    ks = []

    def on_tick(k, deadline_ns):
        ks.append(k)
        if len(ks) >= 50:
            stop.set()

    loop = TimerLoop(0.01, on_tick, node=node, executor=executor, stop=stop)
    loop.run()
    snap = loop.stats.snapshot()
    assert snap['ticks'] == 50
    assert ks[0] == 0
    assert snap['ticks'] + snap['missed_deadlines'] == ks[-1] + 1
    assert snap['rate_hz'] == pytest.approx(100.0, rel=0.25)
    assert list(node.timers) == []                         # the loop's timer was removed
