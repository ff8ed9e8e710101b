"""Reference motion and feed-forward (rest-to-rest quintic, inverse of the averaged model (9) with L_a -> 0)."""
import math

import numpy as np
import pytest

from robust_control_ros.barrier import driver as drv
from robust_control_ros.barrier import mechanism as mech
from robust_control_ros.barrier.params import default_barrier_params
from robust_control_ros.barrier.reference import BarrierReference, ReferenceSample
from robust_control_ros.errors import CommandError, ConfigError


@pytest.fixture(scope='module')
def p():
    return default_barrier_params()


@pytest.fixture(scope='module')
def ref(p):
    return BarrierReference.rest_to_rest(p, t_move=3.5, duration=5.0)


def test_rest_to_rest_grid_and_end_points(p, ref):
    assert len(ref) == 501 and ref.duration == pytest.approx(5.0)
    np.testing.assert_allclose(ref.t, np.arange(501) * p.T, atol=1e-12)
    assert ref.theta_m[0] == 0.0 and ref.omega_m[0] == 0.0
    target_m = p.theta_f / p.N_g
    after = ref.t >= 3.5 - 1e-9
    np.testing.assert_allclose(ref.theta_m[after], target_m, rtol=1e-12)
    np.testing.assert_allclose(ref.omega_m[after], 0.0, atol=1e-9)
    # monotone opening, quintic peak speed 15/8 * stroke / t_move
    assert np.all(np.diff(ref.theta_m) >= 0.0) and np.all(ref.omega_m >= 0.0)
    assert ref.omega_m.max() == pytest.approx(1.875 * target_m / 3.5, rel=1e-4)


def test_rest_to_rest_speed_is_derivative_of_angle(ref):
    fd = np.gradient(ref.theta_m, ref.t)
    assert np.max(np.abs(fd[1:-1] - ref.omega_m[1:-1])) < 1e-3 * ref.omega_m.max()
    # zero speed and acceleration at both ends: the speed grows quadratically away from them
    assert ref.omega_m[1] / ref.omega_m[2] == pytest.approx(0.25, abs=0.01)
    assert ref.omega_m[349] / ref.omega_m[348] == pytest.approx(0.25, abs=0.01)


def test_inverse_model_feedforward_eq_9(p, ref):
    k = 120                                                   # mid-acceleration sample, inside the band
    t, theta_m, omega_m = ref.t[k], ref.theta_m[k], ref.omega_m[k]
    dt = 1e-6
    tau = np.array([t - dt, t + dt]) / 3.5
    s_dot = 30 * tau ** 2 * (1 - tau) ** 2 / 3.5
    alpha_m = (s_dot[1] - s_dot[0]) / (2 * dt) * p.theta_f / p.N_g
    torque = (p.J_tot * alpha_m + mech.motor_side_load_torque(p, theta_m, omega_m)
              + p.tau_c * math.tanh(omega_m / p.omega_eps))
    u_expected = p.R_a * torque / p.k_t + p.k_t * omega_m
    assert ref.u_ff[k] == pytest.approx(u_expected, rel=1e-6)


def test_feedforward_stays_in_tightened_voltage_band(p, ref):
    e = p.k_t * ref.omega_m
    u_m, u_M = drv.voltage_min(e, p.V_hat), drv.voltage_max(e, p.V_hat)
    mu = 0.05 * (u_M - u_m)
    assert np.all(ref.u_ff >= u_m + mu - 1e-12) and np.all(ref.u_ff <= u_M - mu + 1e-12)
    assert ref.u_ff[0] == pytest.approx(u_m[0] + mu[0])    # the unclipped value at rest is negative


def test_no_feedforward_option_and_custom_target(p):
    r = BarrierReference.rest_to_rest(p, 2.0, 3.0, theta_target=math.pi / 4, feedforward='none')
    assert np.all(r.u_ff == 0.0)
    assert r.theta_m[-1] == pytest.approx(math.pi / 4 / p.N_g)


@pytest.mark.parametrize('kwargs, field', [
    (dict(t_move=0.0, duration=5.0), 'reference.t_move'),
    (dict(t_move=3.5, duration=-1.0), 'reference.duration'),
    (dict(t_move=3.5, duration=5.0, theta_target=2.0), 'reference.theta_target'),
    (dict(t_move=3.5, duration=5.0, feedforward='ocp'), 'reference.feedforward')])
def test_rest_to_rest_validates_arguments(p, kwargs, field):
    with pytest.raises(ConfigError) as err:
        BarrierReference.rest_to_rest(p, **kwargs)
    assert err.value.field == field


def test_sample_rounds_to_grid_and_holds_ends(ref):
    s = ref.sample(0.014)
    assert isinstance(s, ReferenceSample) and s.t == 0.014
    assert s.theta_m == ref.theta_m[1] and s.omega_m == ref.omega_m[1] and s.u_ff == ref.u_ff[1]
    assert ref.sample(0.016).theta_m == ref.theta_m[2]
    assert ref.sample(1.23).omega_m == ref.omega_m[123]
    assert ref.sample(-3.0).theta_m == ref.theta_m[0]
    assert ref.sample(100.0).theta_m == ref.theta_m[-1] and ref.sample(100.0).u_ff == ref.u_ff[-1]
    with pytest.raises(CommandError):
        ref.sample(float('nan'))


def test_reference_arrays_are_validated():
    t = np.arange(5) * 0.01
    with pytest.raises(ConfigError) as err:
        BarrierReference(t, np.zeros(4), np.zeros(5), np.zeros(5))
    assert err.value.field == 'reference.theta_m'
    with pytest.raises(ConfigError) as err:
        BarrierReference(t, np.zeros(5), np.full(5, np.nan), np.zeros(5))
    assert err.value.field == 'reference.omega_m'
    with pytest.raises(ConfigError) as err:
        BarrierReference([0.0, 0.01, 0.03], np.zeros(3), np.zeros(3), np.zeros(3))
    assert err.value.field == 'reference.t'
    single = BarrierReference([0.0], [1.0], [2.0], [3.0])
    assert single.sample(7.0).u_ff == 3.0
