"""The command-flood benchmark: a plant simulator process flooded from here, its CPU share measured."""
import math

import pytest

from robust_control_ros.ros.flood_bench import measure_flood

pytestmark = pytest.mark.slow

DOMAIN_ID = 66


def test_a_light_flood_is_measured_and_the_plant_survives_it(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', str(DOMAIN_ID))
    result = measure_flood(rate_hz=500.0, window_s=1.0)   # raises if the plant died or never published
    assert 0.0 < result['reached_hz'] <= 510.0
    assert result['plant_cpu_quiet_percent'] > 0.0 and result['plant_cpu_flooded_percent'] > 0.0
    assert math.isfinite(result['cpu_us_per_message'])
