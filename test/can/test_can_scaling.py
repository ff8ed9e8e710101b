"""Scaling counts <-> rad, velocity units <-> rad/s, per mille of rated torque <-> N m (module docstring of
robust_control_ros.can.scaling)."""
import math

import numpy as np
import pytest

from robust_control_ros.can.scaling import DriveScaling
from robust_control_ros.errors import CommandError, ConfigError


def test_resolutions_follow_counts_gear_and_rated_torque():
    s = DriveScaling(counts_per_rev=4096, gear_ratio=10.0, rated_torque=0.5)
    assert s.position_resolution == pytest.approx(2 * math.pi / 40960)
    assert s.velocity_resolution == pytest.approx(2 * math.pi / 40960)
    assert s.torque_resolution == pytest.approx(10.0 * 0.5 / 1000)          # joint N m per per mille
    rpm = DriveScaling(4096, 10.0, 0.5, velocity_unit='rpm')
    assert rpm.velocity_resolution == pytest.approx(2 * math.pi / 60 / 10)   # one motor rpm at the joint


def test_one_joint_revolution_is_counts_times_gear():
    s = DriveScaling(2000, 3.0, 0.1, position_offset=0.25)
    assert s.position_counts(0.25 + 2 * math.pi) == 6000
    assert s.position(6000) == pytest.approx(0.25 + 2 * math.pi)
    assert s.position_counts(0.25) == 0


@pytest.mark.parametrize('unit', ['counts_per_s', 'rpm'])
def test_round_trips_are_exact_to_half_a_unit(unit):
    s = DriveScaling(131072, 1.0, 0.086, velocity_unit=unit, position_offset=-0.1)
    rng = np.random.default_rng(8)
    for q, qd, tau in rng.uniform([-3, -40, -1], [3, 40, 1], size=(200, 3)):
        assert abs(s.position(s.position_counts(q)) - q) <= 0.5 * s.position_resolution + 1e-15
        assert abs(s.velocity(s.velocity_units(qd)) - qd) <= 0.5 * s.velocity_resolution + 1e-12
        assert abs(s.torque(s.torque_units(tau)) - tau) <= 0.5 * s.torque_resolution + 1e-15
        # drive -> SI -> drive is the identity on the integers
        n = int(rng.integers(-10 ** 6, 10 ** 6))
        assert s.position_counts(s.position(n)) == n
        assert s.torque_units(s.torque(n % 30000)) == n % 30000


def test_rounding_is_to_the_nearest_unit_and_symmetric():
    s = DriveScaling(1000, 1.0, 1.0)
    r = s.torque_resolution                   # 1 mN m
    assert s.torque_units(0.4 * r) == 0 and s.torque_units(0.6 * r) == 1
    assert s.torque_units(-0.6 * r) == -1 and s.torque_units(-0.4 * r) == 0


def test_max_motor_speed_is_rounded_up_so_the_limit_is_never_tighter():
    s = DriveScaling(1000, 2.0, 1.0)
    rpm = s.motor_speed_rpm(50.0)            # 50 rad/s joint = 954.93 motor rpm
    assert rpm == 955 and s.rpm_velocity(rpm) >= 50.0


def test_non_finite_values_are_command_errors():
    s = DriveScaling(1000, 1.0, 1.0)
    for f in (s.position_counts, s.velocity_units, s.torque_units):
        with pytest.raises(CommandError):
            f(math.nan)
        with pytest.raises(CommandError):
            f(math.inf)


@pytest.mark.parametrize('mapping, field', [
    ({'counts_per_rev': 1000, 'gear_ratio': 1, 'rated_torque': 0.0861}, 'scaling.rated_torque'),
    ({'counts_per_rev': 10.5, 'gear_ratio': 1, 'rated_torque': 0.1}, 'scaling.counts_per_rev'),
    ({'counts_per_rev': 1000, 'gear_ratio': 0, 'rated_torque': 0.1}, 'scaling.gear_ratio'),
    ({'counts_per_rev': 1000, 'gear_ratio': 1}, 'scaling.rated_torque'),
    ({'counts_per_rev': 1000, 'gear_ratio': 1, 'rated_torque': 0.1, 'offset': 1}, 'scaling.offset'),
])
def test_from_mapping_names_the_field(mapping, field):
    with pytest.raises(ConfigError) as info:
        DriveScaling.from_mapping(mapping)
    assert info.value.field == field


def test_from_mapping_evaluates_arithmetic_strings():
    s = DriveScaling.from_mapping({'counts_per_rev': '4*1024', 'gear_ratio': '1/2', 'rated_torque': 0.1,
                                   'position_offset': 'pi/2'})
    assert (s.counts_per_rev, s.gear_ratio, s.position_offset) == (4096, 0.5, pytest.approx(math.pi / 2))
