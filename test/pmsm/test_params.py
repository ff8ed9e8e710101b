"""Motor parameters, coefficients k1…k10 and gain presets (chapter (32), Sec. 2.2.1, 2.2.2)."""
import math

import pytest

from robust_control_ros.errors import ConfigError
from robust_control_ros.pmsm.differentiator import lambdas_from_L
from robust_control_ros.pmsm.params import (MotorParams, default_motor_params, gain_preset_from_mapping,
                                            gain_preset_names, k_coeffs, load_gain_preset, perturbed)

# k1…k10 of chapter (32) (5 significant digits), J = 0.0037 and J = 0.00037
K_TABLE_J_DEFAULT = [19.135, 276.49, -0.91892, -122.22, 0.37778, 37.037, -300.88, -23.824, -970.59, 294.12]
K_TABLE_J_SMALL = [191.35, 2764.9, -9.1892, -122.22, 0.37778, 37.037, -300.88, -23.824, -970.59, 294.12]


def test_default_parameters_of_the_chapter():
    p = default_motor_params()
    assert (p.P, p.R, p.Ld, p.Lq, p.B, p.psi_f, p.J) == (3, 3.3, 0.027, 0.0034, 0.0034, 0.341, 0.0037)


@pytest.mark.parametrize('variant, table', [(None, K_TABLE_J_DEFAULT), ('J_small', K_TABLE_J_SMALL)])
def test_k_coefficients_of_eq_32(variant, table):
    k = k_coeffs(default_motor_params(variant))
    assert len(k) == 11 and math.isnan(k[0])
    for i, expected in enumerate(table, start=1):
        assert k[i] == pytest.approx(expected, rel=5e-5), f'k{i}'


def test_derived_values():
    p = default_motor_params()
    assert p.K_t == pytest.approx(1.023, rel=1e-9)
    assert p.i_d_singular == pytest.approx(-14.449, abs=1e-3)
    assert p.Ld / p.R == pytest.approx(8.18e-3, rel=1e-3)
    assert p.J / p.B == pytest.approx(1.088, rel=1e-3)
    assert default_motor_params('equal_inductances').i_d_singular == -math.inf


def test_equal_inductance_variant():
    p = default_motor_params('equal_inductances')
    assert p.Lq == p.Ld == 0.027
    assert k_coeffs(p)[1] == 0.0          # no reluctance torque


def test_perturbed_is_relative_and_leaves_psi_J_P():
    p = default_motor_params()
    q = perturbed(p, dR=0.5, dLd=-0.25, dLq=0.25, dB=-0.2)
    assert q.R == pytest.approx(4.95) and q.Ld == pytest.approx(0.02025)
    assert q.Lq == pytest.approx(0.00425) and q.B == pytest.approx(0.00272)
    assert (q.psi_f, q.J, q.P) == (p.psi_f, p.J, p.P)
    assert perturbed(p) == p


def test_perturbed_out_of_range_names_field():
    with pytest.raises(ConfigError) as info:
        perturbed(default_motor_params(), dLq=-1.0)
    assert info.value.field == 'dLq'


def test_from_mapping_accepts_expressions_and_rejects_bad_entries():
    base = default_motor_params().to_mapping()
    assert MotorParams.from_mapping({**base, 'J': '37/10000'}).J == pytest.approx(0.0037)
    with pytest.raises(ConfigError) as info:
        MotorParams.from_mapping({**base, 'Ld': 27.0}, where='motor')       # mH typed as H
    assert info.value.field == 'motor.Ld' and '(0.0, 10.0] H' in info.value.reason
    missing = dict(base)
    del missing['psi_f']
    with pytest.raises(ConfigError, match='psi_f'):
        MotorParams.from_mapping(missing)
    with pytest.raises(ConfigError, match='unknown key'):
        MotorParams.from_mapping({**base, 'Rs': 1.0})
    with pytest.raises(ConfigError) as info:
        MotorParams.from_mapping({**base, 'P': 2.5})
    assert info.value.field == 'params.P'
    with pytest.raises(ConfigError):
        default_motor_params('no_such_variant')


def test_presets_present_with_total_and_base_gains():
    assert {'scheme_a_chapter', 'scheme_a_robust', 'scheme_b_recommended', 'scheme_b_chapter'} <= set(
        gain_preset_names())
    a = load_gain_preset('scheme_a_chapter')
    assert (a.scheme, a.r1, a.r2, a.alpha1_total, a.alpha2_total) == ('A', 1, 3, 5.0, 3300.0)
    assert a.diff_s2_lambdas == (150.0, 160.0, 400.0) and a.estimator_lambdas == (130.0, 150.0, 500.0)
    robust = load_gain_preset('scheme_a_robust')
    assert robust.alpha2_total == 1e6 and robust.alpha2_base == pytest.approx(3300.0, rel=1e-4)
    b = load_gain_preset('scheme_b_recommended')
    assert (b.r1, b.r2) == (2, 4) and b.alpha2_base == pytest.approx(50.0, rel=1e-4)
    bc = load_gain_preset('scheme_b_chapter')
    assert bc.alpha2_total == 50.0 and bc.diff_s1_lambdas == (2.0, 1.5)
    assert bc.diff_s2_lambdas == (25.0, 25.0, 33.0, 500.0)


@pytest.mark.parametrize('preset, which, n, L', [
    ('scheme_a_robust', 'diff_s2_lambdas', 2, 2e6),
    ('scheme_b_recommended', 'diff_s2_lambdas', 3, 2e6),
    ('scheme_b_recommended', 'diff_s1_lambdas', 1, 10.0),
])
def test_recommended_lambdas_follow_levant_2003_recipe(preset, which, n, L):
    stored = getattr(load_gain_preset(preset), which)
    for got, expected in zip(stored, lambdas_from_L(n, L), strict=True):
        assert got == pytest.approx(expected, rel=2e-4)


def test_gain_preset_validation():
    good = {'scheme': 'A', 'alpha1_total': 5, 'lam_c1': 1, 'alpha2_total': 3300, 'lam_c2': 1,
            'diff_s2_lambdas': [150, 160, 400]}
    assert gain_preset_from_mapping('x', good).alpha2_total == 3300.0
    with pytest.raises(ConfigError) as info:
        gain_preset_from_mapping('x', {**good, 'diff_s2_lambdas': [1, 2, 3, 4]})
    assert info.value.field == 'presets.x.diff_s2_lambdas'
    with pytest.raises(ConfigError, match='alpha2_total'):
        gain_preset_from_mapping('x', {**good, 'alpha2_total': 0})
    with pytest.raises(ConfigError, match='diff_s1_lambdas'):
        gain_preset_from_mapping('x', {**good, 'scheme': 'B', 'diff_s2_lambdas': [1, 2, 3, 4]})
    with pytest.raises(ConfigError) as info:
        load_gain_preset('scheme_c')
    assert info.value.field == 'preset'
