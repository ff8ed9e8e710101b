"""Number expressions in configuration files are evaluated safely and checked."""
import math

import pytest

from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError


@pytest.mark.parametrize('text, value', [('1/300', 1 / 300), ('pi/2', math.pi / 2), ('4*pi/3', 4 * math.pi / 3),
                                         ('sqrt(2)*24', math.sqrt(2) * 24), ('-2**3', -8.0), ('1e-3', 1e-3)])
def test_expressions(text, value):
    assert cv.number(text, 'x') == pytest.approx(value)


@pytest.mark.parametrize('text', ['__import__("os")', 'open("f")', 'pi.real', '1/0', 'x + 1', '', '[1]'])
def test_unsafe_or_invalid_expressions_are_refused(text):
    with pytest.raises(ConfigError) as info:
        cv.number(text, 'params.k_t')
    assert info.value.field == 'params.k_t'


@pytest.mark.parametrize('value', [math.nan, math.inf, -math.inf, True, None, [1.0]])
def test_non_finite_and_non_numbers_are_refused(value):
    with pytest.raises(ConfigError):
        cv.number(value, 'f')


def test_range_message_names_bounds_and_unit():
    with pytest.raises(ConfigError) as info:
        cv.number(5.0, 'plant.restitution', lo=0.0, hi=0.3)
    assert '[0.0, 0.3]' in str(info.value) and 'got 5' in str(info.value)
    with pytest.raises(ConfigError) as info:
        cv.number(0.0, 'params.R_a', lo=0.0, hi=100.0, lo_open=True, unit='Ohm')
    assert '(0.0, 100.0] Ohm' in str(info.value)


def test_integer_and_section():
    assert cv.integer(3.0, 'n') == 3
    with pytest.raises(ConfigError):
        cv.integer(2.5, 'n')
    with pytest.raises(ConfigError) as info:
        cv.section({'a': 1}, 'top', required=('a', 'b'))
    assert info.value.field == 'top.b'


def test_merged_merges_nested_mappings_replaces_the_rest_and_shares_nothing():
    base = {'plant': {'n_sub': 10, 'offset': [1.0, 2.0]}, 'kind': 'a', 'wind': {'kind': 'gust', 'tau': 1.0}}
    override = {'plant': {'offset': [0.0]}, 'kind': 'b', 'wind': {'kind': 'constant'}}
    out = cv.merged(base, override)
    assert out == {'plant': {'n_sub': 10, 'offset': [0.0]}, 'kind': 'b', 'wind': {'kind': 'constant', 'tau': 1.0}}
    out['plant']['offset'].append(5.0)
    assert override['plant']['offset'] == [0.0] and base['plant']['offset'] == [1.0, 2.0]
    # a mapping that names a new kind replaces the base's whole where the caller says so
    kept = cv.merged(base, override, keep=lambda value: 'kind' in value)
    assert kept['wind'] == {'kind': 'constant'}
    assert cv.merged(base, None) == base and cv.merged(base, None) is not base
    assert cv.merged(3, {'a': 1}) == {'a': 1}


def test_nested_recording_blocks_that_record_alike_close_in_any_order():
    with cv.recorded_constraints() as outer:
        with cv.recorded_constraints() as inner:      # both empty so far: equal dicts, different blocks
            pass
        cv.number(1.0, 'x', lo=0.0, unit='s')
    assert 'x' in outer and inner == {}
