"""The barrier board's DBC profile (config/can/barrier_board.dbc) through cantools."""
import math

import pytest

from robust_control_ros.can.dbc import COUNTER_MODULUS, load_profile
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path

DBC = config_path('can', 'barrier_board.dbc')


@pytest.fixture
def profile():
    return load_profile(DBC, 'BARRIER_CMD', 'BARRIER_FB')


def test_messages_have_the_documented_ids_and_lengths(profile):
    assert (profile.command_id, profile.command_length) == (0x6E0, 3)
    assert (profile.feedback_id, profile.feedback_length) == (0x6E1, 8)
    assert profile.duty_resolution == pytest.approx(1e-4)


@pytest.mark.parametrize('duty', [0.0, 1e-4, 0.123456, 0.5, 0.99995, 1.0])
def test_duty_round_trip_within_half_a_step(profile, duty):
    data = profile.encode_command(duty, True, False, 7)
    command = profile.decode_command(data)
    assert abs(command.duty - duty) <= 0.5e-4 + 1e-12
    assert (command.enable, command.fault_reset, command.counter) == (True, False, 7)


def test_duty_outside_0_1_cannot_be_encoded(profile):
    with pytest.raises(Exception):
        profile.encode_command(1.01, True, False, 0)


def test_feedback_round_trip_within_the_signal_resolutions(profile):
    theta, omega, i = 471.2389, -153.456, 12.3456          # theta at the open stop: (pi/2) / (1/300)
    data = profile.encode_feedback(theta, omega, i, ready=True, enabled=True, fault=False, overcurrent=True,
                                   counter=17)
    f = profile.decode_feedback(data)
    assert abs(f.theta_m - theta) <= 0.5 * 2 * math.pi / 4096 + 1e-9
    assert abs(f.omega_m - omega) <= 0.005 + 1e-9
    assert abs(f.i_a - i) <= 0.0005 + 1e-9
    assert (f.ready, f.enabled, f.fault, f.overcurrent) == (True, True, False, True)
    assert f.counter == 17 % COUNTER_MODULUS == 1


def test_feedback_beyond_a_signal_range_saturates(profile):
    f = profile.decode_feedback(profile.encode_feedback(0.0, 1000.0, -50.0, ready=True, enabled=False, fault=False,
                                                        overcurrent=False, counter=0))
    assert f.omega_m == pytest.approx(327.67) and f.i_a == pytest.approx(-32.768)


def test_a_frame_of_the_wrong_length_is_refused(profile):
    data = profile.encode_feedback(1.0, 2.0, 3.0, ready=True, enabled=True, fault=False, overcurrent=False, counter=3)
    with pytest.raises(ValueError):
        profile.decode_feedback(data[:7])
    with pytest.raises(ValueError):
        profile.decode_feedback(data + b'\x00')
    with pytest.raises(ValueError):
        profile.decode_command(b'\x00\x00')


def test_a_message_without_the_profile_signals_is_a_config_error(tmp_path):
    text = DBC.read_text().replace(' SG_ I_A ', ' SG_ I_MOTOR ')
    path = tmp_path / 'other.dbc'
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_profile(path, 'BARRIER_CMD', 'BARRIER_FB', where='b')
    assert info.value.field == 'b.feedback_message' and 'I_A' in info.value.reason


def test_an_unreadable_dbc_is_a_config_error(tmp_path):
    path = tmp_path / 'broken.dbc'
    path.write_text('BO_ this is not a dbc\n')
    with pytest.raises(ConfigError) as info:
        load_profile(path, 'BARRIER_CMD', 'BARRIER_FB', where='b')
    assert info.value.field == 'b.dbc'
