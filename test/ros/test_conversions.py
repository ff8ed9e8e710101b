"""numpy <-> message conversion: labelled command vectors, joint states, stamps."""
import math

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from robust_control_ros.errors import CommandError
from robust_control_ros.ros.conversions import (from_joint_state, from_multiarray, labels_of,
                                                ns_to_stamp, stamp_to_ns, to_joint_state,
                                                to_multiarray)


def test_multiarray_round_trip_keeps_values_and_labels():
    msg = to_multiarray(np.array([0.25, -12.5]), ['v_d', 'v_q'])
    assert msg.layout.dim[0].label == 'v_d,v_q'
    assert msg.layout.dim[0].size == 2 and msg.layout.dim[0].stride == 2
    assert labels_of(msg) == ['v_d', 'v_q']
    out = from_multiarray(msg, 2, labels='v_d,v_q')
    np.testing.assert_array_equal(out, [0.25, -12.5])
    assert out.dtype == np.float64


def test_multiarray_single_entry_label_string():
    msg = to_multiarray([0.4], 'delta')
    assert labels_of(msg) == ['delta']
    assert from_multiarray(msg, 1)[0] == 0.4


def test_multiarray_label_count_must_match():
    with pytest.raises(CommandError, match='labels'):
        to_multiarray([1.0, 2.0], ['delta'])


def test_wrong_length_command_names_the_field():
    msg = to_multiarray([1.0, 2.0, 3.0], ['a', 'b', 'c'])
    with pytest.raises(CommandError, match=r'^command: expected 2 entries \(v_d,v_q\), got 3'):
        from_multiarray(msg, 2, labels=['v_d', 'v_q'])


@pytest.mark.parametrize('bad, word', [(math.nan, 'NaN'), (math.inf, 'infinite'), (-math.inf, 'infinite')])
def test_non_finite_command_names_field_and_entry(bad, word):
    msg = Float64MultiArray()
    msg.data = [0.0, bad]
    with pytest.raises(CommandError, match=rf'^duty\[1\] \(v_q\) is {word}'):
        from_multiarray(msg, 2, field='duty', labels=['v_d', 'v_q'])


def test_mismatched_labels_are_refused():
    msg = to_multiarray([1.0, 2.0], ['tau_1', 'tau_2'])
    with pytest.raises(CommandError, match='expected v_d,v_q'):
        from_multiarray(msg, 2, labels=['v_d', 'v_q'])


def test_unlabelled_multiarray_is_accepted_when_length_fits():
    msg = Float64MultiArray()
    msg.data = [1.0, 2.0]
    np.testing.assert_array_equal(from_multiarray(msg, 2, labels=['a', 'b']), [1.0, 2.0])


def test_joint_state_round_trip_reorders_by_name():
    msg = to_joint_state(1_500_000_000, ['j2', 'j1'], [2.0, 1.0], velocity=[20.0, 10.0],
                         effort=[0.2, 0.1])
    assert stamp_to_ns(msg.header.stamp) == 1_500_000_000
    pos, vel, eff = from_joint_state(msg, ['j1', 'j2'])
    np.testing.assert_array_equal(pos, [1.0, 2.0])
    np.testing.assert_array_equal(vel, [10.0, 20.0])
    np.testing.assert_array_equal(eff, [0.1, 0.2])


def test_joint_state_without_velocity_and_effort_gives_none():
    pos, vel, eff = from_joint_state(to_joint_state(0, ['boom'], [0.3]), ['boom'])
    assert pos.tolist() == [0.3] and vel is None and eff is None


def test_joint_state_missing_joint_is_refused():
    msg = to_joint_state(0, ['j1'], [1.0])
    with pytest.raises(CommandError, match=r'^joint_states: missing joint\(s\) j2'):
        from_joint_state(msg, ['j1', 'j2'])


def test_joint_state_non_finite_needed_entry_names_field():
    msg = to_joint_state(0, ['j1', 'j2'], [1.0, 2.0], velocity=[0.0, math.nan])
    with pytest.raises(CommandError, match=r'^joint_states\.velocity\[1\] \(j2\) is NaN'):
        from_joint_state(msg, ['j1', 'j2'])
    # an unused joint may be anything
    pos, _, _ = from_joint_state(msg, ['j1'])
    assert pos.tolist() == [1.0]


def test_joint_state_length_mismatch_is_refused():
    msg = JointState()
    msg.name = ['j1', 'j2']
    msg.position = [1.0]
    with pytest.raises(CommandError, match=r'position: 1 values for 2 joint names'):
        from_joint_state(msg, ['j1'])
    with pytest.raises(CommandError, match='position'):
        to_joint_state(0, ['j1', 'j2'], [1.0])


def test_joint_state_duplicate_name_is_refused():
    msg = to_joint_state(0, ['j1', 'j1'], [1.0, 2.0])
    with pytest.raises(CommandError, match='twice'):
        from_joint_state(msg, ['j1'])


@pytest.mark.parametrize('ns', [0, 1, 999_999_999, 1_000_000_000, 1_734_000_123_456_789, -1])
def test_stamp_round_trip(ns):
    stamp = ns_to_stamp(ns)
    assert 0 <= stamp.nanosec < 1_000_000_000
    assert stamp_to_ns(stamp) == ns
