"""The controller supervisor in-process: stamps, gaps, the watchdog, the following-error window, restarts."""
import math

import pytest

from robust_control_ros.errors import ConfigError
from robust_control_ros.supervision import ControlSupervisor, FollowingErrorWindow, StampGate

T = 0.01        # s, period
TIMEOUT = 0.05  # s


def _running(duration=None, following=None):
    sup = ControlSupervisor(T, TIMEOUT, duration_s=duration, following=following)
    assert sup.request_start()[0]
    first = sup.measurement(100.0, 5.0)
    assert first.action == 'control' and first.engaged and first.t_ref == 0.0
    return sup


def test_manoeuvre_time_is_the_stamp_since_the_start_rounded_to_the_period():
    sup = _running(duration=0.05)
    times = [sup.measurement(100.0 + k * T + 1e-4, 5.0 + k * T).t_ref for k in range(1, 5)]
    assert times == pytest.approx([0.01, 0.02, 0.03, 0.04])
    end = sup.measurement(100.05, 5.05)
    assert end.action == 'safe' and end.finished and sup.state == 'idle'


def test_a_stall_longer_than_the_watchdog_aborts_instead_of_jumping_ahead():
    """The stalled controller's next sample is 2 s later: it must not be controlled at t_ref = 2 s."""
    sup = _running(duration=5.0)
    assert sup.measurement(100.01, 5.01).action == 'control'
    late = sup.measurement(102.01, 7.01)
    assert late.action == 'safe' and late.fault == 'measurement_gap' and 'aborted' in late.message
    # it stays safe on the fresh samples that follow, until a new start
    for k in range(1, 10):
        again = sup.measurement(102.01 + k * T, 7.01 + k * T)
        assert again.action == 'safe' and again.fault is None
    assert sup.faulted and sup.fault == 'measurement_gap' and sup.faults['measurement_gap'] == 1
    ok, text = sup.request_start()
    assert ok and 'measurement_gap' in text
    restart = sup.measurement(102.2, 7.2)
    assert restart.action == 'control' and restart.engaged and restart.t_ref == 0.0


def test_a_gap_in_arrival_alone_aborts_too():
    """Stamps consecutive but 0.2 s between arrivals: the watchdog time passed without input."""
    sup = _running()
    assert sup.measurement(100.01, 5.25).fault == 'measurement_gap'


def test_gaps_below_the_watchdog_time_do_not_fault():
    sup = _running()
    for k in range(1, 20):
        assert sup.measurement(100.0 + 4 * k * T, 5.0 + 4 * k * T + 0.003).action == 'control'
    assert not sup.faulted


def test_duplicate_old_and_future_stamps_are_refused_without_an_answer():
    sup = _running()
    assert sup.measurement(100.01, 5.01).action == 'control'
    dup = sup.measurement(100.01, 5.012)
    assert dup.action == 'refuse' and dup.fault == 'duplicate_stamp'
    old = sup.measurement(0.0, 5.013)       # stamp 0
    assert old.action == 'refuse' and old.fault == 'out_of_order_stamp'
    future = sup.measurement(1100.02, 5.02, clock_s=100.02)   # 1000 s ahead of this node's clock
    assert future.action == 'refuse' and future.fault == 'future_stamp'
    nan = sup.measurement(math.nan, 5.021)
    assert nan.action == 'refuse' and 'not newer' in nan.message
    # the stream goes on from the last admitted stamp, and the opening is not ended
    nxt = sup.measurement(100.02, 5.022, clock_s=100.023)
    assert nxt.action == 'control' and nxt.t_ref == pytest.approx(0.02)
    assert sup.gate.refused == {'duplicate_stamp': 1, 'out_of_order_stamp': 2, 'future_stamp': 1}


def test_a_flood_of_copies_gets_one_answer_per_period():
    sup = _running()
    answered = 0
    for k in range(1, 11):                  # 10 periods, 100 copies of each sample
        for j in range(100):
            answered += sup.measurement(100.0 + k * T, 5.0 + k * T + j * 1e-5).action != 'refuse'
    assert answered == 10


def test_a_lock_step_plant_slower_than_the_wall_clock_is_not_a_future_stamp():
    gate = StampGate(1e-3, 0.5)
    for k in range(1000):
        assert gate.admit(k * 1e-3, k * 4e-3) is None


def test_samples_delivered_late_then_in_a_burst_are_all_admitted():
    """A receiver that stalled takes old samples late and the next ones at once: none is from the future."""
    gate = StampGate(T, TIMEOUT)
    assert gate.admit(0.0, 0.1) is None              # delivered 100 ms late
    assert gate.admit(0.09, 0.1001) is None          # the newest of those queued meanwhile, at once
    assert all(gate.admit(k * T, k * T + 1e-3) is None for k in range(10, 30))   # and on time again


def test_stamps_may_run_ahead_of_the_receivers_clock_only_within_the_tolerance():
    gate = StampGate(T, TIMEOUT)
    assert gate.admit(0.04, 0.0) is None             # 40 ms ahead: clocks of two hosts
    assert gate.admit(0.2, 0.001) == 'future_stamp'
    assert gate.admit(0.05, 0.001) is None


def test_invalid_messages_take_their_stamp_but_do_not_feed_the_gap_rule():
    sup = _running()
    for k in range(1, 10):                   # 90 ms of unusable messages while opening
        assert sup.measurement(100.0 + k * T, 5.0 + k * T, valid=False).action == 'safe'
    assert sup.measurement(100.09, 5.095).action == 'refuse'     # a copy of an invalid sample is refused too
    back = sup.measurement(100.1, 5.1)
    assert back.fault == 'measurement_gap'


def test_the_watchdog_faults_an_active_manoeuvre_only():
    sup = ControlSupervisor(T, TIMEOUT)
    sup.measurement(1.0, 1.0)
    assert sup.check_stale(10.0) is None     # idle: nothing to abort
    sup = _running()
    assert sup.check_stale(5.04) is None
    stale = sup.check_stale(5.06)
    assert stale.fault == 'stale_measurement' and sup.faulted
    assert sup.measurement(100.01, 5.07).action == 'safe'


def test_following_error_beyond_the_window_for_its_time_faults():
    sup = _running(following=FollowingErrorWindow(0.5, 0.02))
    assert sup.check_error(0.01, 0.4) is None
    assert sup.check_error(0.02, 0.6) is None        # beyond, for 0 s
    assert sup.check_error(0.03, -0.7) is None       # for 0.01 s
    tripped = sup.check_error(0.04, 0.8)             # for 0.02 s
    assert tripped.fault == 'following_error' and sup.faulted and 'peak 0.8' in tripped.message


def test_following_error_that_returns_inside_the_window_resets_its_time():
    sup = _running(following=FollowingErrorWindow(0.5, 0.02))
    for k in range(51):
        assert sup.check_error(k * T, 0.6 if k % 2 else 0.1) is None
    assert sup.check_error(1.0, math.nan) is None and sup.check_error(1.02, math.inf) is not None


def test_a_zero_window_switches_following_error_off():
    sup = _running(following=FollowingErrorWindow(0.0, 0.0))
    assert all(sup.check_error(k * T, 1e6) is None for k in range(10))


def test_start_while_running_is_refused_and_stop_clears_a_fault():
    sup = _running()
    assert sup.request_start() == (False, 'a manoeuvre is already running')
    sup.trip('following_error', 'test')
    sup.stop()
    assert sup.state == 'idle' and sup.fault is None


@pytest.mark.parametrize('kwargs, field', [
    ({'period_s': 0.0, 'timeout_s': 0.1}, 'period_s'),
    ({'period_s': 0.01, 'timeout_s': -1.0}, 'measurement_timeout'),
    ({'period_s': 0.01, 'timeout_s': math.nan}, 'measurement_timeout'),
])
def test_bad_settings_are_refused_naming_the_field(kwargs, field):
    with pytest.raises(ConfigError, match=field):
        ControlSupervisor(**kwargs)


def test_bad_following_error_settings_are_refused():
    with pytest.raises(ConfigError, match='following_error_window'):
        FollowingErrorWindow(-1.0, 0.1)
    with pytest.raises(ConfigError, match='following_error_time'):
        FollowingErrorWindow(1.0, math.inf)
