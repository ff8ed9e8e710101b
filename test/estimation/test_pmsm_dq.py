"""Mercorelli's decoupling estimator ([M] Sec. 3): recovery, Jacobians, flux observer, coupling gate."""
import math

import numpy as np
import pytest

from robust_control_ros.errors import ConfigError
from robust_control_ros.estimation import codes
from robust_control_ros.estimation.config import estimator_config
from robust_control_ros.estimation.offline import fit_record
from robust_control_ros.estimation.online import make_online_estimator, run_online
from robust_control_ros.estimation.pmsm_dq import FluxObserver, ModeBModel, algebraic_flux
from robust_control_ros.estimation.pmsm_experiment import (CurrentLoop, DqMotor, injection_schedule,
                                                           simulate_imposed_speed)
from robust_control_ros.estimation.signals import roles_from_record

TS = 1e-4
M_MOTOR = DqMotor()                        # [M] Sec. 4: 0.08723 Ohm, 0.8 mH, 0.167 Wb, p = 22
BASE = {'sample_time': TS, 'known': {'pole_pairs': 22}, 'flux': {'omega_n': 1497.5, 'k_app': 2e-5}}


def _s3(duration=4.0, noise=None, seed=0, omega_final=1497.5, ramp=1.5, levels=(-30.0, 10.0)):
    idr = injection_schedule(np.random.default_rng(seed), levels, (5e-3, 10e-3, 20e-3), duration, TS)
    return simulate_imposed_speed(M_MOTOR, CurrentLoop(), TS, duration, omega_final=omega_final, ramp_time=ramp,
                                  id_ref=idr, iq_ref=100.0, noise=noise, seed=seed + 1)


@pytest.fixture(scope='module')
def clean_s3():
    return _s3(noise=None)


@pytest.mark.parametrize('recover', ['zoh', 'ie'])
def test_mode_b_jacobian_is_the_analytic_one(recover):
    model = ModeBModel(estimator_config('pmsm_dq', {**BASE, 'pmsm': {'recover': recover}}))
    theta = model.theta_from_physical(0.08723, 0.8e-3, 0.9e-3)
    if recover == 'ie':
        assert model.physical(theta)[0] == pytest.approx(0.08723, rel=1e-12)
    else:
        assert model.physical(theta) == pytest.approx([0.08723, 0.8e-3, 0.9e-3], rel=1e-12)
    from robust_control_ros.estimation.dc_motor import numerical_jacobian
    assert model.jacobian(theta) == pytest.approx(numerical_jacobian(model.physical, theta), rel=1e-5)


def test_implicit_euler_and_zoh_recovery_differ_by_ts_r_over_2l():
    # implicit Euler vs exact ZOH recovery differ by about T_s R/(2L): 0.55 % for the [M] motor at 10 kHz
    zoh = ModeBModel(estimator_config('pmsm_dq', BASE))
    ie = ModeBModel(estimator_config('pmsm_dq', {**BASE, 'pmsm': {'recover': 'ie'}}))
    theta = zoh.theta_from_physical(0.08723, 0.8e-3, 0.8e-3)
    ratio = ie.physical(theta)[1] / zoh.physical(theta)[1]
    assert 1 - ratio == pytest.approx(TS * 0.08723 / (2 * 0.8e-3), rel=0.02)
    assert 1 - ratio == pytest.approx(0.0055, abs=2e-4)


def test_mode_b_structural_floor_on_noise_free_data(clean_s3):
    # trapezoidal coupling, R +0.05 %, L_d -0.07 %, L_q -0.0004 % without noise
    res = fit_record(clean_s3, 'pmsm_dq', BASE, method='ls', delay_scan=False)
    R, L_d, L_q = res.estimate.values
    assert abs(R / 0.08723 - 1) < 2e-3 and abs(L_d / 0.8e-3 - 1) < 2e-3 and abs(L_q / 0.8e-3 - 1) < 1e-4
    assert res.flux['value'] == pytest.approx(0.167, rel=5e-4)


def test_flux_observer_m50c_follows_the_q_axis_equation(clean_s3):
    rec = clean_s3
    w = rec['omega_el']
    # the voltage of row k acts on (t_k, t_k+1]: u_q[k] of (M-50c) is the previous row's command (d = 1)
    u_q = np.concatenate(([0.0], rec['u_q'][:-1]))
    obs = FluxObserver(2e-5, TS, omega_min=149.75, psi0=0.12)
    psi = np.array([obs.update(u_q[k], rec['i_d'][k], rec['i_q'][k], w[k], 0.08723, 0.8e-3, 0.8e-3)
                    for k in range(w.size)])
    late = rec['t'] > 3.0
    assert np.mean(psi[late]) == pytest.approx(0.167, rel=2e-4)
    alg = algebraic_flux(u_q, rec['i_d'], rec['i_q'], w, 0.08723, 0.8e-3, 0.8e-3, TS)
    assert np.nanmedian(alg[late]) == pytest.approx(0.167, rel=2e-4)
    # speed gate: below omega_min the observer holds, and re-anchors without a jump
    held = obs.update(u_q[-1], rec['i_d'][-1], rec['i_q'][-1], 10.0, 0.08723, 0.8e-3, 0.8e-3)
    assert held == psi[-1] and obs.eta is None
    again = obs.update(u_q[-1], rec['i_d'][-1], rec['i_q'][-1], w[-1], 0.08723, 0.8e-3, 0.8e-3)
    assert abs(again - held) < 1e-3


def test_flux_observer_is_stable_for_negative_speed_and_any_gain():
    # K = k_app |omega| / L ([M]'s k_app omega / L is unstable for omega < 0), sign handled by s = sign(omega);
    # implicit Euler is stable for any k_app
    for k_app in (2e-5, 2.0, 200.0):
        obs = FluxObserver(k_app, TS, omega_min=1.0, psi0=0.1)
        psi = 0.0
        for _ in range(20000):          # 2 s: ten time constants of the slowest gain (K = 20 rad/s)
            w, i_d, i_q, R, L = -1000.0, -10.0, 50.0, 0.1, 1e-3
            u_q = R * i_q + w * L * i_d + w * 0.167          # steady state, di_q/dt = 0
            psi = obs.update(u_q, i_d, i_q, w, R, L, L)
        assert psi == pytest.approx(0.167, rel=1e-6)


def test_coupling_gate_at_standstill_keeps_lq_unidentified_and_publishes_ld():
    # at standstill c = omega i_q is noise; with L_q0 = 2 mH the ungated estimate
    # would echo the guess, so L_q is flagged and L_dq falls back to the pole estimate L_d
    rec = _s3(duration=1.2, noise={'current': 0.5, 'speed': 0.5}, omega_final=0.0, ramp=0.0)
    cfg = estimator_config('pmsm_dq', {**BASE, 'initial': {'R0': 0.12, 'L0': 1e-3, 'Lq0': 2e-3},
                                       'noise': {'current': 0.5, 'speed': 0.5}})
    est = make_online_estimator(cfg)
    t, sig, _, _ = roles_from_record(rec, 'pmsm_dq', pole_pairs=22)
    final, _ = run_online(est, t, sig)
    assert codes.LQ_NOT_IDENTIFIED in final.warnings
    assert math.isnan(final.std('L_q'))
    assert final.value('L_dq') == final.value('L_d')
    assert final.value('L_d') == pytest.approx(0.8e-3, rel=0.05)
    assert final.value('R_s') == pytest.approx(0.08723, rel=0.05)       # R and L_d identifiable at standstill
    assert final.extra['coupling_gate_open'] is False


def test_salient_names_and_isotropic_names():
    iso = make_online_estimator(estimator_config('pmsm_dq', BASE))
    sal = make_online_estimator(estimator_config('pmsm_dq', {**BASE, 'pmsm': {'isotropic': False}}))
    assert iso.names == ('R_s', 'L_d', 'L_q', 'Phi', 'L_dq')
    assert sal.names == ('R_s', 'L_d', 'L_q', 'Phi')
    assert iso.estimate.status == 'INIT'


@pytest.mark.parametrize('els', [False, True])
def test_mode_a_faithful_at_low_speed(els):
    # scenario S3-F: the literal scheme converges when the cancellation residual is small (2 % of nominal speed)
    rec = _s3(duration=2.0, omega_final=29.95, ramp=1.5)
    cfg = estimator_config('pmsm_dq', {**BASE, 'estimator': 'rls', 'initial': {'R0': 0.12, 'L0': 1e-3},
                                       'pmsm': {'method': 'mercorelli_faithful', 'recover': 'ie', 'els': els}})
    est = make_online_estimator(cfg)
    assert est.method == 'mercorelli_faithful' and est.model.n_theta == (3 if els else 2)
    t, sig, _, _ = roles_from_record(rec, 'pmsm_dq', pole_pairs=22)
    final, _ = run_online(est, t, sig)
    assert final.value('R_s') == pytest.approx(0.08723, rel=0.03)
    assert final.value('L_d') == pytest.approx(0.8e-3, rel=0.02)
    assert final.value('L_q') == final.value('L_d')              # one inductance in [M]
    assert final.extra['predictor_rms'] < 1.0                    # the minimum-variance predictor of [M]
    with pytest.raises(ConfigError) as info:                     # Mode A is RLS
        make_online_estimator(estimator_config('pmsm_dq', {**BASE, 'pmsm': {'method': 'mercorelli_faithful'}}))
    assert info.value.field == 'estimator.estimator'
