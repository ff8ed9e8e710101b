"""Estimator settings: defaults per plant model, strict overrides, derived values."""
import pytest

from robust_control_ros.errors import ConfigError
from robust_control_ros.estimation.config import default_settings, estimator_config, flux_gain


def test_defaults_input_delay_per_plugin_and_p0_of_s1():
    # d = 0 for the DC plugins (measured voltage), 1 for the PMSM (commanded voltage)
    assert estimator_config('dc_locked_rotor')['input_delay_samples'] == 0
    assert estimator_config('dc_mechanical', {'known': {'k_t': 0.08, 'R_a': 2.0}})['input_delay_samples'] == 0
    assert estimator_config('pmsm_dq', {'flux': {'omega_n': 100.0}})['input_delay_samples'] == 1
    # the online-vs-batch check of S1 needs p0 = 1e3 (with 0.1, L differs from the batch result by up to 9 %)
    assert estimator_config('dc_locked_rotor')['p0'] == 1e3
    assert estimator_config('dc_locked_rotor')['offline.estimator'] == 'iv'


def test_forgetting_is_a_memory_time():
    c = estimator_config('pmsm_dq', {'sample_time': 1e-4, 'memory_time': 1.0, 'flux': {'omega_n': 1497.5}})
    assert c.forgetting == pytest.approx(0.9999)        # scenario S3: lambda = 0.9999 at 10 kHz
    assert c.with_values(memory_time=None).forgetting == 1.0
    assert c.samples('warmup_time') == 2000


def test_dotted_and_nested_overrides_agree():
    a = estimator_config('dc_locked_rotor', {'pe': {'window': 0.5}})
    b = estimator_config('dc_locked_rotor', {'pe.window': 0.5})
    assert a['pe.window'] == b['pe.window'] == 0.5


@pytest.mark.parametrize('overrides, field', [
    ({'pe': {'windo': 0.2}}, 'estimator.pe.windo'),
    ({'memory_time': -1.0}, 'estimator.memory_time'),
    ({'estimator': 'kalman'}, 'estimator.estimator'),
    ({'coulomb': True}, 'estimator.coulomb'),                 # a dc_mechanical setting
    ({'bounds': {'R_a': [2.0, 1.0]}}, 'estimator.bounds.R_a'),
    ({'sample_time': 1e-3, 'pe': {'window': 1e-4}}, 'estimator.pe.window'),
])
def test_bad_settings_name_the_field(overrides, field):
    with pytest.raises(ConfigError) as info:
        estimator_config('dc_locked_rotor', overrides)
    assert info.value.field == field


def test_required_known_values_and_flux_speed():
    with pytest.raises(ConfigError) as info:
        estimator_config('dc_mechanical', {'known': {'R_a': 2.0}})
    assert info.value.field == 'estimator.known.k_t'
    with pytest.raises(ConfigError) as info:
        estimator_config('pmsm_dq')
    assert info.value.field == 'estimator.flux.omega_n'


def test_flux_gain_from_the_bandwidth_at_nominal_speed():
    # k_app = L_q omega_f / omega_n (observer (M-50c)); omega_f = 37 rad/s gives 2e-5 H for the [M] motor
    c = estimator_config('pmsm_dq', {'flux': {'omega_n': 1497.5, 'bandwidth_at_nominal_hz': 37.0 / 6.283185307}})
    assert flux_gain(c, 0.8e-3) == pytest.approx(1.977e-5, rel=1e-3)
    assert flux_gain(c.with_values(**{'flux.k_app': 2.0}), 0.8e-3) == 2.0


def test_every_model_has_defaults():
    for model in ('dc_locked_rotor', 'dc_mechanical', 'dc_motor_inservice', 'pmsm_dq'):
        assert 'pe' in default_settings(model)
    with pytest.raises(ConfigError):
        default_settings('induction_machine')
