"""Mechanism parameters and their YAML file (chapter Sec. 3.3 and the package's defaults)."""
import math

import numpy as np
import pytest

from robust_control_ros.config_values import read_yaml_file
from robust_control_ros.errors import ConfigError
from robust_control_ros.ra_pkm.params import (MechanismParams, load_mechanism_params, load_motor_constants,
                                              P_BASE, P_SIGMA)
from robust_control_ros.resources import config_path


def test_mechanism_parameter_values(model):
    np.testing.assert_allclose(model.base, [[-0.2, -0.115470], [0.2, -0.115470], [0.0, 0.230940]], atol=1e-6)
    sides = [np.hypot(*np.subtract(model.base[i], model.base[j])) for i, j in ((0, 1), (0, 2), (1, 2))]
    np.testing.assert_allclose(sides, 0.4, rtol=1e-12)
    assert (model.l1, model.l2, model.m1, model.m2, model.lc1, model.lc2) == (0.2, 0.2, 0.067, 0.067, 0.1, 0.1)
    assert model.I1 == pytest.approx(2.2333e-4, rel=1e-4) and model.I2 == model.I1
    assert model.m_E == 0 and model.J_m == 0 and model.working_mode == (1, 1, 1)
    assert model.viscous == (0, 0, 0) and model.coulomb == (0, 0, 0) and model.gravity == (0, 0)
    motor = load_motor_constants()
    assert (motor.R_a, motor.k_t) == (0.611, 25.9e-3)


def test_every_chapter_silent_value_is_marked_proposed():
    text = config_path('ra_pkm', 'params.yaml').read_text()
    for key in ('m1', 'm2', 'lc1', 'lc2', 'I1', 'I2', 'm_E', 'J_m', 'working_mode', 'viscous', 'coulomb',
                'gravity', 'R_a', 'k_t', 'base_angles'):
        lines = [ln for ln in text.splitlines() if ln.strip().startswith(key + ':')]
        assert lines, key
        window = text[text.index(lines[0]) - 200:text.index(lines[0]) + len(lines[0])]
        assert 'PROPOSED' in window, key
    controller = config_path('ra_pkm', 'controller.yaml').read_text()
    assert controller.count('PROPOSED') >= 8


def test_vector_layout(model):
    p = model.vector()
    np.testing.assert_array_equal(p[P_BASE:P_BASE + 6], np.ravel(model.base))
    np.testing.assert_array_equal(p[P_SIGMA:P_SIGMA + 3], [1, 1, 1])


def test_variants_and_overrides():
    assert load_mechanism_params(variant='rotor_inertia').J_m == 3.35e-6
    heavy = load_mechanism_params(variant='segment_mass_0134')
    assert heavy.m1 == 0.134 and heavy.I2 == pytest.approx(2 * 2.2333e-4, rel=1e-4)
    assert load_mechanism_params(overrides={'m_E': 0.05}).m_E == 0.05
    with pytest.raises(ConfigError) as exc:
        load_mechanism_params(variant='nope')
    assert exc.value.field == 'variant'


def test_base_offsets_move_only_the_plant(model):
    moved = model.with_base_offsets([[0, 0], [0, 0], [0.5e-3, -0.3e-3]])
    np.testing.assert_allclose(np.subtract(moved.base, model.base), [[0, 0], [0, 0], [0.5e-3, -0.3e-3]], atol=1e-15)
    with pytest.raises(ConfigError) as exc:
        model.with_base_offsets([[0, 0], [0, 0]])
    assert exc.value.field == 'base_offsets'


@pytest.mark.parametrize('key, value, field', [
    ('l1', -0.2, 'mechanism.l1'),
    ('m1', 'abc', 'mechanism.m1'),
    ('working_mode', [1, 0, 1], 'mechanism.working_mode'),
    ('viscous', [0, 0], 'mechanism.viscous'),
    ('gravity', [0, 'x'], 'mechanism.gravity[1]'),
    ('typo', 1, 'mechanism.typo'),
])
def test_loader_names_the_bad_field(key, value, field):
    raw = read_yaml_file(config_path('ra_pkm', 'params.yaml'), 'params')['mechanism']
    raw = dict(raw, **{key: value})
    with pytest.raises(ConfigError) as exc:
        MechanismParams.from_mapping(raw)
    assert exc.value.field == field


def test_arithmetic_strings_are_evaluated():
    raw = read_yaml_file(config_path('ra_pkm', 'params.yaml'), 'params')['mechanism']
    assert raw['I1'] == '0.067*0.2**2/12' and isinstance(raw['base_angles'][0], str)
    assert MechanismParams.from_mapping(raw).base[2][1] == pytest.approx(0.4 / math.sqrt(3))
