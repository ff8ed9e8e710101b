"""[BB] §IV-B regressions (eqs. (11), (12)): exact recovery, delay cancellation, check values."""
import math

import numpy as np
import pytest

from robust_control_ros.estimation import codes
from robust_control_ros.estimation.batch import fit_batch, stacked_rows
from robust_control_ros.estimation.config import estimator_config
from robust_control_ros.estimation.dc_motor import (InServiceModel, LockedRotorModel, MechanicalModel,
                                                    distinct_levels, numerical_jacobian)
from robust_control_ros.estimation.offline import fit_record
from robust_control_ros.estimation.rig import RigMotor, simulate_rig, staircase
from robust_control_ros.estimation.samples import align_record

from .conftest import S1_MOTOR, S2_LEVELS, S2_MOTOR, TS, s1_voltage


def _aligned(model, rec, delay=0):
    signals = {'voltage': rec['u_a_mean'], 'current': rec['i_mean'], 'speed': rec['omega_m']}
    return align_record(rec['t'], signals, sample_time=TS, tolerance=0.1, delay=delay, roles=model.roles,
                        model_rules=model.model_rules())


@pytest.mark.parametrize('delay', [0.0, 1.5e-4, 4.5e-4])
def test_bb11_recovers_r_l_and_the_delay_exactly_and_the_delay_cancels(delay):
    # noise-free locked-rotor data: (11) is exact for 0 <= Δ < T_s, R and L do not depend on Δ
    rec = simulate_rig(S1_MOTOR, s1_voltage(), TS, setup='locked', delay=delay)
    model = LockedRotorModel(estimator_config('dc_locked_rotor', {'sample_time': TS}))
    est = fit_batch(model, _aligned(model, rec), 'ls')
    R, L, d = est.values
    assert R == pytest.approx(2.0, rel=1e-9)
    assert L == pytest.approx(4.0e-3, rel=1e-8)
    assert d == pytest.approx(delay, abs=1e-10)
    # Γ = Γ0 + Γ1 = (1 - Φ)/R is the same whatever Δ
    pole, gamma = est.raw_theta[:2] * model.theta_scale()[:2]
    assert pole == pytest.approx(math.exp(-TS * 2.0 / 4e-3), rel=1e-10)
    assert gamma == pytest.approx((1 - pole) / 2.0, rel=1e-9)


def test_reparametrisation_improves_conditioning():
    # the reparametrisation: condition number 25 -> 17 on S1 ([y, u[k], u[k+1]] vs [y, u[k], Δu])
    rec = simulate_rig(S1_MOTOR, s1_voltage(), TS, setup='locked', delay=1.5e-4)
    model = LockedRotorModel(estimator_config('dc_locked_rotor', {'sample_time': TS}))
    _, X, _, _ = stacked_rows(model, _aligned(model, rec))
    plain = np.column_stack([X[:, 0], X[:, 1], X[:, 1] + X[:, 2]])

    def cond(A):
        return np.linalg.cond(A / np.linalg.norm(A, axis=0))
    assert cond(plain) == pytest.approx(25.0, rel=0.2)
    assert cond(X) == pytest.approx(17.0, rel=0.2)


def test_locked_rotor_jacobian_matches_the_analytic_formulas():
    cfg = estimator_config('dc_locked_rotor', {'sample_time': TS})
    model = LockedRotorModel(cfg)
    theta = model.theta_from_physical((2.0, 4e-3))
    _, J, ok = model.recover(theta)
    assert ok
    pole, gamma, _ = theta * model.theta_scale()
    R = (1 - pole) / gamma
    ln = math.log(pole)
    dR = [-1 / gamma, -(1 - pole) / gamma ** 2]
    dL = [-TS * (dR[0] / ln - R / (pole * ln ** 2)), -TS * dR[1] / ln]       # delta method
    scale = model.theta_scale()[:2]
    assert J[0, :2] == pytest.approx(np.array(dR) * scale, rel=1e-5)
    assert J[1, :2] == pytest.approx(np.array(dL) * scale, rel=1e-5)
    assert J[0, 2] == pytest.approx(0.0, abs=1e-9)


def test_s2_plant_numbers():
    # S2a: tau_m = 47.6 ms, Phi_m = 0.98955, peak 190 rad/s
    a = (1e-3 * 2.0 + 0.08 ** 2) / (2e-4 * 2.0)
    assert 1.0 / a == pytest.approx(47.6e-3, rel=1e-3)
    assert math.exp(-a * TS) == pytest.approx(0.98955, abs=1e-5)
    rec = simulate_rig(S2_MOTOR, staircase(S2_LEVELS, 0.25, TS), TS, setup='free', model='first_order')
    assert rec['omega_true'].max() == pytest.approx(190.3, abs=0.5)


def test_bb12_recovers_b_and_j_exactly_on_model_data():
    rec = simulate_rig(S2_MOTOR, staircase(S2_LEVELS, 0.25, TS), TS, setup='free', model='first_order', delay=1.5e-4)
    cfg = estimator_config('dc_mechanical', {'sample_time': TS, 'known': {'k_t': 0.08, 'R_a': 2.0}})
    model = MechanicalModel(cfg)
    est = fit_batch(model, _aligned(model, rec), 'ls')
    assert est.value('b_mg') == pytest.approx(1e-3, rel=1e-7)
    assert est.value('J_mg') == pytest.approx(2e-4, rel=1e-8)
    assert est.value('delay') == pytest.approx(1.5e-4, abs=1e-9)


def test_mechanical_sensitivities_and_b_share():
    # 1 % in k_t -> b -2.2 %, J +1 %; 1 % in R_a -> b -1 %, J -1 %
    cfg = estimator_config('dc_mechanical', {'sample_time': TS, 'known': {'k_t': 0.08, 'R_a': 2.0}})
    model = MechanicalModel(cfg)
    theta = model.theta_from_physical((1e-3, 2e-4))
    base = model.physical(theta)
    kt = model._physical_with(theta, 0.08 * 1.01, 2.0)
    ra = model._physical_with(theta, 0.08, 2.0 * 1.01)
    assert kt[0] / base[0] - 1 == pytest.approx(-0.022, abs=0.002)
    assert kt[1] / base[1] - 1 == pytest.approx(0.01, abs=0.001)
    assert ra[0] / base[0] - 1 == pytest.approx(-0.01, abs=0.001)
    assert ra[1] / base[1] - 1 == pytest.approx(-0.01, abs=0.001)
    assert model.b_share(1e-3) == pytest.approx(0.2381, abs=1e-3)            # "b R_a is 24 % in S2"
    # b-share warning factor (2s - 1)/s = -18 at s = 0.05: d ln b / d ln k_t
    s = 0.05
    b = s * 0.08 ** 2 / (2.0 * (1 - s))
    th = model.theta_from_physical((b, 2e-4))
    d = numerical_jacobian(lambda x: model._physical_with(th, x[0], 2.0)[:1], [0.08])[0, 0] * 0.08 / b
    assert d == pytest.approx((2 * s - 1) / s, rel=1e-4)


def test_known_parameter_uncertainty_is_propagated():
    cfg = {'sample_time': TS, 'known': {'k_t': 0.08, 'R_a': 2.0}}
    model0 = MechanicalModel(estimator_config('dc_mechanical', cfg))
    model1 = MechanicalModel(estimator_config('dc_mechanical', {**cfg, 'known': {'k_t': 0.08, 'R_a': 2.0,
                                                                               'k_t_std': 0.0008}}))
    theta = model0.theta_from_physical((1e-3, 2e-4))
    assert np.all(model0.extra_covariance(theta) == 0.0)
    cov = model1.extra_covariance(theta)
    assert math.sqrt(cov[0, 0]) / 1e-3 == pytest.approx(0.022, rel=0.05)       # 1 % k_t -> 2.2 % b


def test_coulomb_extension_recovers_tau_c_and_stiction_is_excluded():
    motor = RigMotor(R_a=0.8, L_a=0.8e-3, k_t=0.07, J=1.2e-4, b=2.5e-4, tau_c=0.075)   # the barrier gear-motor
    rec = simulate_rig(motor, staircase(S2_LEVELS, 0.25, TS), TS, setup='free', model='first_order', n_sub=20)
    cfg = {'sample_time': TS, 'known': {'k_t': 0.07, 'R_a': 0.8}}
    res = fit_record(rec, 'dc_mechanical', {**cfg, 'coulomb': True}, method='ls')
    assert res.value('tau_c') == pytest.approx(0.075, rel=2e-3)
    assert res.value('J_mg') == pytest.approx(1.2e-4, rel=2e-3)
    assert res.value('b_mg') == pytest.approx(2.5e-4, rel=2e-2)
    assert res.estimate.rejected[codes.STICTION] > 0
    # without the extension the Coulomb torque is read as viscous friction: b far off
    plain = fit_record(rec, 'dc_mechanical', cfg, method='ls')
    assert abs(plain.value('b_mg') / 2.5e-4 - 1) > 0.5
    assert codes.B_SHARE_LOW in res.warnings              # b R/(b R + k_t^2) = 4 % < 5 %


def test_in_service_regression_identifies_the_torque_constant():
    motor = RigMotor(R_a=0.96, L_a=0.68e-3, k_t=0.084, J=1.44e-4, b=3e-4, tau_c=0.09)
    rec = simulate_rig(motor, staircase(S2_LEVELS, 0.25, TS), TS, setup='free', model='full', n_sub=8)
    res = fit_record(rec, 'dc_motor_inservice', {'sample_time': TS}, method='ls')
    assert res.value('k_t') == pytest.approx(0.084, rel=1e-3)
    assert res.value('R_a') == pytest.approx(0.96, rel=2e-3)
    model = InServiceModel(res.config)
    assert model.names == ('R_a', 'L_a', 'k_t')


def test_distinct_levels_counts_steady_levels():
    u = staircase((4, 8, 12, 8, 4), 0.25, TS)
    assert distinct_levels(u, 0.6, 100) == 3
    assert distinct_levels(np.full(1000, 5.0), 0.6, 100) == 1
