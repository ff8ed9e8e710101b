"""Offline identification and the barrier parameter file it writes."""
import math
from dataclasses import replace

import numpy as np
import pytest
import yaml

from robust_control_ros.barrier.params import default_barrier_params, load_barrier_params
from robust_control_ros.errors import ConfigError
from robust_control_ros.estimation import codes
from robust_control_ros.estimation.barrier_experiments import gearmotor_staircase, locked_rotor_steps
from robust_control_ros.estimation.barrier_identification import (IDENTIFIED, identify_barrier,
                                                                  validate_on_duty_staircase,
                                                                  write_identification)
from robust_control_ros.estimation.offline import fit_record, pmsm_params_mapping
from robust_control_ros.resources import config_path

#: a barrier whose gear-motor differs from the nominal set by up to 20 % (the end-to-end plant)
SCALES = {'k_t': 1.2, 'R_a': 1.2, 'J_mg': 1.2, 'tau_c': 1.2, 'b_mg': 1.2, 'L_a': 0.85}


def true_barrier():
    p = default_barrier_params()
    return replace(p, **{k: getattr(p, k) * s for k, s in SCALES.items()})


@pytest.fixture(scope='module')
def identification():
    true = true_barrier()
    return true, identify_barrier(locked_rotor_steps(true, seed=3), gearmotor_staircase(true, seed=3),
                                  config_path('barrier', 'params.yaml'))


def test_fit_record_infers_the_sample_time_and_reports(s1_record):
    res = fit_record(s1_record, 'dc_locked_rotor')
    assert res.config.sample_time == pytest.approx(0.5e-3)
    rep = res.report()
    assert rep['values']['R_a'] == pytest.approx(2.0, rel=3e-3) and rep['std_dev']['R_a'] > 0
    assert set(rep['delay_scan']) == {0, 1, 2, 3} and rep['input_delay_samples'] == {'configured': 0, 'selected': 0}
    assert rep['pe']['min_eig'] >= 4.6e-3               # DC locked rotor, random steps
    assert 0 < rep['nrmse'] < 0.05 and rep['status'] == 'CONVERGED'
    with pytest.raises(ConfigError) as info:
        fit_record({'t': s1_record['t'], 'u_a_mean': s1_record['u_a_mean']}, 'dc_locked_rotor')
    assert info.value.field == 'record.i_mean'


def test_misaligned_record_is_flagged_and_the_scan_recovers(s1_record):
    res = fit_record(s1_record, 'dc_locked_rotor', {'input_delay_samples': 1})
    assert res.selected_delay == 0 and codes.DELAY_MISMATCH in res.warnings
    assert res.value('R_a') == pytest.approx(2.0, rel=3e-3)
    wrong = fit_record(s1_record, 'dc_locked_rotor', {'input_delay_samples': 1}, delay_scan=False)
    assert abs(wrong.value('R_a') / 2.0 - 1) > 3e-3               # the wrong delay d = 1: R +0.46 %


def test_no_excitation_offline_is_flagged_not_corrupted():
    n = 2000
    rec = {'t': np.arange(n) * 0.5e-3, 'u_a_mean': np.full(n, 6.0), 'i_mean': np.full(n, 3.0) +
           0.02 * np.random.default_rng(0).normal(size=n), 'omega_m': np.zeros(n)}
    res = fit_record(rec, 'dc_locked_rotor')
    assert res.estimate.status == 'INVALID'
    assert codes.POOR_EXCITATION in res.warnings
    ident = identify_barrier(rec, gearmotor_staircase(default_barrier_params()), default_barrier_params())
    assert 'R_a' in ident.kept and 'L_a' in ident.kept
    assert ident.params.R_a == default_barrier_params().R_a                      # base value kept


def test_barrier_identification_accuracy(identification):
    true, ident = identification
    assert not ident.kept
    tolerance = {'R_a': 0.003, 'L_a': 0.02, 'k_t': 0.002, 'J_mg': 0.03, 'b_mg': 0.05, 'tau_c': 0.02}
    for name, (value, std) in ident.identified.items():
        assert abs(value / getattr(true, name) - 1) < tolerance[name], name
        assert std > 0
    assert set(ident.identified) == set(IDENTIFIED)
    mech = ident.results['mechanical']
    assert codes.B_SHARE_LOW in mech.warnings                  # the barrier's b_mg share is 4 % (< 5 %)
    assert mech.estimate.extra['levels'] >= 3
    # the electrical lag of the free motor looks like a fraction of a sample of delay: the scan's residuals
    # differ by < 1 %, and the delay margin keeps the configured d = 0 instead of flagging a mismatch
    scan = mech.delay_scan
    assert abs(scan[1] / scan[0] - 1) < 0.01 and mech.selected_delay == 0
    assert codes.DELAY_MISMATCH not in mech.warnings
    assert ident.results['locked_rotor'].delay_scan[1] > 5 * ident.results['locked_rotor'].delay_scan[0]


def test_parameter_file_is_accepted_by_the_barrier_loader(identification, tmp_path):
    true, ident = identification
    paths = write_identification(ident, tmp_path, source='test')
    params = load_barrier_params(tmp_path / 'params.yaml')
    assert params == ident.params
    for name in IDENTIFIED:
        assert getattr(params, name) == ident.identified[name][0]
    # the other entries are copied from the base file, in its written form (arithmetic strings kept)
    text = (tmp_path / 'params.yaml').read_text()
    assert 'N_g: 1/300' in text and 'phi: pi/2' in text
    base = yaml.safe_load(config_path('barrier', 'params.yaml').read_text())
    assert list(yaml.safe_load(text)) == list(base)
    report = yaml.safe_load((tmp_path / 'report.yaml').read_text())
    assert set(report['experiments']) == {'locked_rotor', 'inservice', 'mechanical'}
    assert report['experiments']['locked_rotor']['delay_scan']
    assert {p.name for p in paths} >= {'params.yaml', 'report.yaml', 'fit_locked_rotor.png', 'fit_mechanical.png'}
    assert all(p.stat().st_size > 1000 for p in paths if p.suffix == '.png')


def test_identified_model_reproduces_the_plant_on_the_duty_staircase(identification):
    # [BB] Fig. 5 right: validation on the barrier plant itself with the product's driver
    true, ident = identification
    identified = validate_on_duty_staircase(true, ident.params)
    nominal = validate_on_duty_staircase(true, default_barrier_params())
    assert identified['nrmse_speed'] < 0.01 and identified['nrmse_current'] < 0.02
    assert nominal['nrmse_speed'] > 10 * identified['nrmse_speed']


def test_known_k_t_variant_keeps_the_base_torque_constant(identification):
    true, ident = identification
    lr = locked_rotor_steps(true, seed=3)
    st = gearmotor_staircase(true, seed=3)
    known = identify_barrier(lr, st, default_barrier_params(), k_t='known', coulomb=False)
    assert 'k_t' not in known.identified and 'tau_c' not in known.identified
    assert known.params.k_t == default_barrier_params().k_t


def test_pmsm_injection_run_on_the_package_plant():
    # the d-axis injection experiment on robust_control_ros.pmsm.plant (ch13 motor, free mechanics)
    from robust_control_ros.estimation.pmsm_experiment import injection_run
    from robust_control_ros.pmsm.params import default_motor_params, MotorParams
    p = default_motor_params()
    rec = injection_run(p, duration=2.0, noise={'current': 0.02, 'speed': 0.1}, model_error=0.15)
    cfg = {'known': {'pole_pairs': 3}, 'scale': {'current': 5.0, 'voltage': 100.0, 'coupling': 3000.0},
           'noise': {'current': 0.02, 'speed': 0.3}, 'pmsm': {'isotropic': False},
           'flux': {'omega_n': 450.0, 'enable_after': 0.5}}
    res = fit_record(rec, 'pmsm_dq', cfg)
    assert res.selected_delay == 1 and not res.warnings
    assert res.value('R_s') == pytest.approx(p.R, rel=5e-3)
    assert res.value('L_d') == pytest.approx(p.Ld, rel=5e-3)
    assert res.value('L_q') == pytest.approx(p.Lq, rel=5e-3)
    assert res.value('Phi') == pytest.approx(p.psi_f, rel=2e-3)
    mapping = pmsm_params_mapping(res, p)
    assert MotorParams.from_mapping(mapping).R == pytest.approx(res.value('R_s'))
    assert math.isfinite(res.std('Phi'))
