"""InputWatchdog: staleness, trips and age (ARCHITECTURE.md, "Safety and bad input")."""
import math

import pytest

from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.watchdog import InputWatchdog


def test_armed_watchdog_is_stale_before_first_message_without_a_trip():
    wd = InputWatchdog('joint_states', 0.05)
    assert wd.is_stale(0.0)
    assert wd.is_stale(10.0)
    assert wd.trips == 0
    assert math.isinf(wd.age(1.0))


def test_unarmed_watchdog_is_fresh_until_first_message_goes_silent():
    wd = InputWatchdog('reference', 0.05, armed=False)
    assert not wd.is_stale(100.0)
    wd.feed(100.0)
    assert not wd.is_stale(100.04)
    assert wd.is_stale(100.06)
    assert wd.trips == 1


def test_fresh_within_timeout_and_stale_after():
    wd = InputWatchdog('joint_states', 0.25)
    wd.feed(2.0)
    assert not wd.is_stale(2.0)
    assert not wd.is_stale(2.25)          # exactly the timeout is still fresh
    assert wd.age(2.125) == 0.125
    assert wd.is_stale(2.2501)


def test_trip_counted_once_per_stale_episode():
    wd = InputWatchdog('joint_states', 0.1)
    wd.feed(0.0)
    for t in (0.2, 0.3, 0.4):             # one episode observed three times
        assert wd.is_stale(t)
    assert wd.trips == 1
    wd.feed(0.5)
    assert not wd.is_stale(0.55)
    assert wd.trips == 1
    assert wd.is_stale(0.7)
    assert wd.trips == 2


def test_gap_between_messages_counts_a_trip_even_if_not_polled():
    wd = InputWatchdog('joint_states', 0.1)
    wd.feed(0.0)
    wd.feed(0.05)
    assert wd.trips == 0
    wd.feed(0.3)                          # 0.25 s of silence, nobody asked meanwhile
    assert wd.trips == 1
    assert not wd.is_stale(0.31)
    assert wd.messages == 3


def test_clock_going_back_reads_as_fresh():
    wd = InputWatchdog('joint_states', 0.1)
    wd.feed(5.0)
    assert wd.age(4.0) == 0.0
    assert not wd.is_stale(4.0)


def test_reset_makes_armed_watchdog_wait_for_a_new_first_message():
    wd = InputWatchdog('joint_states', 0.1)
    wd.feed(0.0)
    wd.reset()
    assert wd.is_stale(0.01)
    assert wd.last_feed_s is None


@pytest.mark.parametrize('timeout', [0.0, -1.0, math.nan, math.inf, 'soon'])
def test_invalid_timeout_is_a_config_error(timeout):
    with pytest.raises(ConfigError) as info:
        InputWatchdog('joint_states', timeout)
    assert info.value.field == 'timeout_s'
    assert 'joint_states' in str(info.value)
