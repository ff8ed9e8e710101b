"""Closed-loop opening without ROS (Sec. VI-B, VII; docs/evaluation.md): the objects the nodes use, run in batch."""
import math

import numpy as np
import pytest

from robust_control_ros.barrier.control import FeedbackLinearisingPD, ProductionPD
from robust_control_ros.barrier.params import default_barrier_params
from robust_control_ros.barrier.plant import BarrierPlant
from robust_control_ros.barrier.reference import BarrierReference
from robust_control_ros.barrier.simulate import simulate_opening

HALF_PI = 0.5 * math.pi
K_20 = dict(k_p=6.8059, k_d=0.3257)       # LMI design (alpha, theta) = (20, pi/6), Fig. 10


@pytest.fixture(scope='module')
def p():
    return default_barrier_params()


@pytest.fixture(scope='module')
def ref(p):
    return BarrierReference.rest_to_rest(p, t_move=3.5, duration=5.0)


def test_fl_pd_opens_switched_plant_without_hard_impact(p, ref):
    log = simulate_opening(BarrierPlant(p), FeedbackLinearisingPD(p, **K_20), ref, duration=5.0)
    m = log.metrics()
    assert log.theta_bar.size == 500
    assert log.theta_bar[-1] >= 0.99 * HALF_PI
    assert m['t99'] is not None and m['t99'] < 5.0
    assert m['impact_ok'] and (m['impact_speed_bar'] is None or m['impact_speed_bar'] <= 0.05)
    assert m['speed_peaks'] == 1                           # no oscillation
    assert m['nrmse_window'] < 0.05
    assert m['max_current_mean'] <= 0.5 * p.i_aM


def test_log_is_on_the_period_grid(p, ref):
    log = simulate_opening(BarrierPlant(p), FeedbackLinearisingPD(p, **K_20), ref, duration=1.0)
    np.testing.assert_allclose(log.t, np.arange(100) * p.T, atol=1e-12)
    np.testing.assert_array_equal(log.omega_ref, ref.omega_m[:100])
    np.testing.assert_array_equal(log.theta_m_ref, ref.theta_m[:100])
    np.testing.assert_array_equal(log.delta, log.delta_applied)
    assert np.all((log.delta >= 0.0) & (log.delta <= 1.0))
    np.testing.assert_allclose(log.u, log.u_ff + log.u_fb, rtol=1e-12, atol=1e-12)
    assert log.theta_m[0] == 0.0 and log.i_mean[0] > 0.0


def test_feedforward_only_runs_ahead_on_the_real_driver(p, ref):
    ff = FeedbackLinearisingPD(p, 0.0, 0.0)
    on_model = simulate_opening(BarrierPlant(p, mode='paper_avg'), ff, ref).metrics()
    on_switched = simulate_opening(BarrierPlant(p), ff, ref).metrics()
    # the inverse model is right for the model it inverts ...
    assert on_model['nrmse_window'] < 0.1
    # ... but the bias of (14) makes the bar run ahead on the switched driver and slam into the stop
    assert on_switched['nrmse_window'] > 2 * on_model['nrmse_window']
    assert on_switched['t_stop'] < 3.5 and not on_switched['impact_ok']
    corrected = simulate_opening(BarrierPlant(p), FeedbackLinearisingPD(p, 0.0, 0.0, bias_correction=True),
                                 ref).metrics()
    assert corrected['nrmse_window'] < 0.5 * on_switched['nrmse_window']


def test_production_pd_baseline_ends_short_of_the_stop(p, ref):
    m = simulate_opening(BarrierPlant(p), ProductionPD(0.16, 0.02), ref).metrics()
    assert m['t99'] is not None
    assert m['t_stop'] is None                            # proportional-only position action
    assert 89.0 < m['final_angle_deg'] < 90.0


def test_fl_pd_with_encoder_speed_and_delay_scenario_s8(p, ref):
    plant = BarrierPlant(p, speed_meas='enc', delay=1)
    log = simulate_opening(plant, FeedbackLinearisingPD(p, **K_20), ref)
    assert log.delta_applied[0] == 0.0 and log.delta_applied[1] == log.delta[0]
    assert log.omega_m_meas[0] == 0.0
    m = log.metrics()
    assert log.theta_bar[-1] >= 0.99 * HALF_PI and m['impact_ok']
