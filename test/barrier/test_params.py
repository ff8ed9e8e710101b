"""The package's parameter set: loading, strict validation, derived values and the J/friction mismatch."""
import math

import pytest

from robust_control_ros.barrier import mechanism as mech
from robust_control_ros.barrier.params import (PARAMETER_RANGES, BarrierParams, default_barrier_params,
                                               load_barrier_params)
from robust_control_ros.errors import ConfigError


@pytest.fixture()
def mapping():
    return default_barrier_params().to_mapping()


def test_default_params_are_the_proposed_set():
    p = default_barrier_params()
    assert (p.V_ac, p.f_mains, p.V_D, p.n_br, p.i_aM) == (24.0, 50.0, 0.7, 0, 20.0)
    assert (p.R_a, p.L_a, p.k_t) == (0.8, 0.8e-3, 0.07)
    assert p.N_g == pytest.approx(1 / 300, rel=1e-15)
    assert (p.eta, p.J_mg, p.b_mg, p.tau_c) == (0.7, 1.2e-4, 2.5e-4, 0.075)
    assert (p.l_a, p.m_a, p.k_s, p.l_s0, p.l_l, p.d, p.b_s) == (4.0, 6.0, 15000.0, 0.3, 0.1, 0.3, 3000.0)
    assert p.phi == pytest.approx(math.pi / 2) and p.beta == pytest.approx(4 * math.pi / 3)
    assert p.beta - p.phi == pytest.approx(5 * math.pi / 6)
    assert (p.g, p.omega_eps, p.rho) == (9.81, 1.0, 40.0)
    assert p.theta_e == pytest.approx(math.pi / 4) and p.theta_f == pytest.approx(math.pi / 2)
    assert isinstance(p.n_br, int)


def test_round_trip_to_mapping(mapping):
    p = BarrierParams.from_mapping(mapping)
    assert p == default_barrier_params()
    assert p.to_mapping() == mapping
    assert all(type(v) in (float, int) for v in mapping.values())


def test_arithmetic_strings_are_evaluated(mapping):
    mapping.update(N_g='1/300', phi='pi/2', beta='4*pi/3', V_ac='sqrt(2)*24/sqrt(2)', k_s='1.5e4', n_br='2')
    p = BarrierParams.from_mapping(mapping)
    assert p.N_g == pytest.approx(1 / 300)
    assert p.beta == pytest.approx(4 * math.pi / 3)
    assert p.V_ac == pytest.approx(24.0)
    assert p.k_s == 15000.0 and p.n_br == 2


def test_missing_parameter_is_named(mapping):
    del mapping['R_a']
    with pytest.raises(ConfigError) as err:
        BarrierParams.from_mapping(mapping, where='plant.params')
    assert err.value.field == 'plant.params.R_a'
    assert 'missing' in str(err.value)


def test_unknown_parameter_is_named(mapping):
    mapping['R_b'] = 1.0
    with pytest.raises(ConfigError) as err:
        BarrierParams.from_mapping(mapping)
    assert err.value.field == 'params.R_b'


@pytest.mark.parametrize('name, value', [('R_a', -1.0), ('R_a', 0.0), ('L_a', 0.8), ('L_a', 2.0), ('eta', 1.2),
                                         ('theta_e', 'pi/2'), ('theta_f', 'pi'), ('n_br', 7), ('k_s', 0.0),
                                         ('V_D', 10.0)])
def test_out_of_range_parameter_is_named_with_range(mapping, name, value):
    if name == 'L_a' and value == 0.8:
        value = 1.8      # an inductance typed in mH instead of H would be 0.8 -> accepted; 1.8 is not
    mapping[name] = value
    with pytest.raises(ConfigError) as err:
        BarrierParams.from_mapping(mapping)
    assert err.value.field == f'params.{name}'
    assert 'must be' in err.value.reason and ('[' in err.value.reason or '(' in err.value.reason)


@pytest.mark.parametrize('value', ['abc', '__import__("os")', 'pi/0', [1.0], None, True, float('nan'),
                                   float('inf'), 'exp(1)'])
def test_non_numeric_parameter_is_named(mapping, value):
    mapping['k_t'] = value
    with pytest.raises(ConfigError) as err:
        BarrierParams.from_mapping(mapping)
    assert err.value.field == 'params.k_t'


def test_non_integer_bridge_count_is_refused(mapping):
    mapping['n_br'] = 1.5
    with pytest.raises(ConfigError) as err:
        BarrierParams.from_mapping(mapping)
    assert err.value.field == 'params.n_br'


def test_degenerate_geometry_is_refused(mapping):
    # beta - phi = theta_e aligns strut and lever at the balance angle: no moment arm there
    mapping['beta'] = mapping['phi'] + mapping['theta_e']
    with pytest.raises(ConfigError) as err:
        BarrierParams.from_mapping(mapping)
    assert err.value.field == 'params.beta'


def test_direct_construction_is_validated(mapping):
    mapping['R_a'] = -0.8
    with pytest.raises(ConfigError):
        BarrierParams(**mapping)


def test_every_field_has_a_documented_range():
    from dataclasses import fields
    assert [f.name for f in fields(BarrierParams)] == list(PARAMETER_RANGES)


def test_params_are_immutable():
    p = default_barrier_params()
    with pytest.raises(AttributeError):
        p.R_a = 1.0
    with pytest.raises(AttributeError):
        p.s0 = 1.0


def test_mismatch_scales_inertia_and_friction_only():
    p = default_barrier_params()
    q = p.with_mismatch(J_scale=1.2, fr_scale=0.8)
    assert q.J_a == pytest.approx(1.2 * p.J_a)
    assert q.J_mg == pytest.approx(1.2 * p.J_mg)
    assert q.J_tot == pytest.approx(1.2 * p.J_tot)
    assert (q.b_mg, q.b_s, q.tau_c) == pytest.approx((0.8 * p.b_mg, 0.8 * p.b_s, 0.8 * p.tau_c))
    # the mechanism is unchanged: weight, pre-compression, load torque
    assert q.G == pytest.approx(p.G, rel=1e-12)
    assert q.s0 == pytest.approx(p.s0, rel=1e-12)
    for th in (0.0, 0.4, 1.2, math.pi / 2):
        assert mech.load_torque(q, th) == pytest.approx(mech.load_torque(p, th), abs=1e-9)
        assert mech.total_damping(q, th) == pytest.approx(
            p.b_mg * 0.8 + 0.8 * mech.bar_damping(p, th) * p.N_g ** 2 / p.eta, rel=1e-12)
    assert p.with_mismatch() is p
    with pytest.raises(ConfigError) as err:
        p.with_mismatch(J_scale=0.0)
    assert err.value.field == 'J_scale'
    with pytest.raises(ConfigError) as err:
        p.with_mismatch(fr_scale=-1.0)
    assert err.value.field == 'fr_scale'


def test_load_barrier_params_errors(tmp_path):
    missing = tmp_path / 'nope.yaml'
    with pytest.raises(ConfigError):
        load_barrier_params(missing)
    bad = tmp_path / 'bad.yaml'
    bad.write_text('R_a: [1, 2\n')
    with pytest.raises(ConfigError):
        load_barrier_params(bad)
    scalar = tmp_path / 'scalar.yaml'
    scalar.write_text('3.0\n')
    with pytest.raises(ConfigError):
        load_barrier_params(scalar, where='p')
    one_wrong = tmp_path / 'wrong.yaml'
    text = '\n'.join(f'{k}: {v}' for k, v in default_barrier_params().to_mapping().items())
    one_wrong.write_text(text.replace('tau_c: 0.075', 'tau_c: -0.075'))
    with pytest.raises(ConfigError) as err:
        load_barrier_params(one_wrong, where='p')
    assert err.value.field == 'p.tau_c'
