"""Current observer (chapter (60)–(61)) and load-torque estimator (chapter (62)–(66))."""
import math

import numpy as np
import pytest

from robust_control_ros.errors import CommandError
from robust_control_ros.pmsm import linearization as lin
from robust_control_ros.pmsm.observer import CurrentObserver, acceleration_estimate, speed_estimate
from robust_control_ros.pmsm.params import default_motor_params
from robust_control_ros.pmsm.plant import PmsmPlant, StepLoad
from robust_control_ros.pmsm.torque_estimator import TorqueEstimator

P_NOM = default_motor_params()
K = lin.coefficients(P_NOM)
TAU = 1.25e-4


@pytest.mark.parametrize('x2, x3, x4, u1', [(12.0, 1e-3, 0.25, 0.1), (-8.0, -0.02, -0.3, -0.5), (3.0, 0.5, 4.0, 2.0)])
def test_jacobi_recursion_converges_to_true_currents_eq61(x2, x3, x4, u1):
    # exact ṡ1 = i̇_d and s̈2 + θ̈_ref = Ω̇ of the load-free model (reference derivatives 0)
    s1_dot = K[3] * x3 + K[4] * x2 * x4 + K[5] * u1
    s2_ddot = (K[0] * x3 + K[1]) * x4 + K[2] * x2
    obs = CurrentObserver(P_NOM)
    for _ in range(12):    # contraction ≈ 2e-4·|x2 x4| per step
        est = obs.step(s1_dot, s2_ddot, x2, u1, 0.0)
    assert est == pytest.approx((x3, x4), abs=1e-9)


def test_jacobi_recursion_uses_previous_estimates_only():
    obs = CurrentObserver(P_NOM, x3_0=0.0, x4_0=0.0)
    x3, x4 = obs.peek(10.0, 50.0, 5.0, 0.3, 1.0)
    assert (obs.x3, obs.x4) == (0.0, 0.0)                 # peek does not move the state
    assert x3 == pytest.approx((10.0 - K[5] * 0.3) / K[3])  # x̃4(k) = 0 in the i_d line
    assert x4 == pytest.approx((50.0 - K[2] * 5.0 + 1.0) / K[1])
    obs.set(x3, x4)
    assert (obs.x3, obs.x4) == (x3, x4)
    obs.reset()
    assert (obs.x3, obs.x4) == (0.0, 0.0)


def test_observer_refuses_non_finite_inputs_and_keeps_state():
    obs = CurrentObserver(P_NOM, x3_0=0.1, x4_0=0.2)
    with pytest.raises(CommandError):
        obs.step(math.nan, 0.0, 0.0, 0.0, 0.0)
    assert (obs.x3, obs.x4) == (0.1, 0.2)


def test_speed_and_acceleration_add_the_reference_derivatives_eq64():
    assert speed_estimate(0.25, 12.0) == 12.25
    assert acceleration_estimate(-3.0, 60.0) == 57.0


def test_torque_estimate_tracks_a_load_step_eq66():
    # open loop, constant u_q: at steady speed T_em = T_l + BΩ, and (66) must return T_l
    T_L = 0.5
    plant = PmsmPlant(P_NOM, load=StepLoad(T_L, 0.2, 10.0))
    est = TorqueEstimator(P_NOM)
    t_hat, t_true, times = [], [], []
    for j in range(int(1.5 / TAU)):
        m = plant.measure()
        t_hat.append(est.value(m.theta, m.i_d, m.i_q, 0.0, 0.0))
        t_true.append(plant.load_torque())
        times.append(m.t)
        est.advance(m.theta, TAU)
        plant.step((0.0, 8.0), TAU)
    times, err = np.array(times), np.array(t_hat) - np.array(t_true)
    late = times > 1.0
    assert abs(np.mean(err[late])) <= 0.02     # S3 plateau bias bound
    assert np.max(np.abs(err[late])) <= 0.15   # S3 plateau ripple bound
    assert plant.state[1] > 1.0                # the motor did turn against the load


def test_torque_estimator_refuses_nan_and_keeps_state():
    est = TorqueEstimator(P_NOM)
    est.advance(0.01, TAU)
    before = est.differentiator.z
    with pytest.raises(CommandError):
        est.advance(math.nan, TAU)
    assert est.differentiator.z == before
