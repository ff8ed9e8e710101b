"""Law (15) with the dirty-derivative filter (18) in discrete time (w_0 = −φ_0; ĝ_φ the 3-vector read from the garbled
(15))."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from robust_control_ros.errors import CommandError
from robust_control_ros.visual_servo.controller import (ImageSpaceController, continuous_law,
                                                        gravity_compensation, sigmoid, torque_bound)
from robust_control_ros.visual_servo.params import load_gains

GAINS = load_gains()
PHI0 = np.radians([10, -100, -110])
PHI_D1 = np.radians([-30, -30, -30])
PHI_D2 = np.radians([30, 40, 40])


def test_s1_first_torque_of_eq_15_in_closed_form():
    ctrl = ImageSpaceController(GAINS, 0.02)
    np.testing.assert_allclose(ctrl.update(0.0, PHI0, PHI_D1), [-0.7750, 0.8394, 1.0281], atol=5e-5)
    np.testing.assert_allclose(ctrl.z, 0.0)                         # w0 = −φ0: no derivative kick


def test_a22_gravity_compensation_at_the_set_points():
    np.testing.assert_allclose(gravity_compensation(PHI_D2, GAINS), [0, 0.01748, 0.01587], atol=5e-6)
    np.testing.assert_allclose(gravity_compensation(PHI_D1, GAINS), [0, 0.04752, 0.04570], atol=5e-6)
    literal = GAINS.overridden({'g_bar': 9.81})
    np.testing.assert_allclose(gravity_compensation(PHI_D1, literal), 9.81 * gravity_compensation(PHI_D1, GAINS))
    rows = gravity_compensation(np.stack([PHI_D1, PHI_D2]), GAINS)
    np.testing.assert_allclose(rows, [gravity_compensation(PHI_D1, GAINS), gravity_compensation(PHI_D2, GAINS)])


def test_filter_is_the_exact_zoh_of_eq_18():
    ctrl = ImageSpaceController(GAINS, 0.02)
    assert ctrl.filter_pole == pytest.approx(0.904837, abs=1e-6)
    # φ held piecewise constant: the filter state at the frames equals the ODE ẇ = −α(w + φ) solution
    rng = np.random.default_rng(2)
    phis = PHI0 + np.cumsum(rng.normal(0, 0.02, (30, 3)), axis=0)
    w = -phis[0]
    for k, phi in enumerate(phis):
        ctrl.update(0.02 * k, phi, PHI_D1)
        sol = solve_ivp(lambda t, x: -GAINS.alpha * (x + phi), (0, 0.02), w, rtol=1e-12, atol=1e-14)
        w = sol.y[:, -1]
        np.testing.assert_allclose(ctrl.filter_state, w, atol=1e-10)
    euler = ImageSpaceController(GAINS.overridden({'filter': 'euler'}), 0.02)
    assert euler.filter_pole == pytest.approx(0.9)


def test_z_is_a_dirty_derivative_of_phi():
    # a ramp φ = φ0 + v t gives z → v/α (z = s/(s+α) φ)
    ctrl = ImageSpaceController(GAINS, 0.001)
    v = np.array([0.5, -1.0, 2.0])
    for k in range(3000):
        ctrl.update(0.001 * k, PHI0 + v * 0.001 * k, PHI_D1)
    np.testing.assert_allclose(ctrl.z, v / GAINS.alpha, rtol=3e-3)


def test_torque_bound_and_saturation():
    bound = torque_bound(GAINS)
    np.testing.assert_allclose(bound, [15.30, 4.5935, 3.5914], atol=1e-4)
    ctrl = ImageSpaceController(GAINS, 0.02)
    rng = np.random.default_rng(3)
    peak = np.zeros(3)
    for k in range(2000):
        phi = rng.uniform(-1e4, 1e4, 3)
        peak = np.maximum(peak, np.abs(ctrl.update(0.02 * k, phi, rng.uniform(-10, 10, 3))))
    assert np.all(peak < bound) and np.all(peak > 0.9 * bound)


def test_degrees_unit_scales_the_sigmoid_argument():
    deg = ImageSpaceController(GAINS.overridden({'psi_unit': 'deg'}), 0.02)
    tau = deg.update(0.0, PHI0, PHI_D1)
    expected = -sigmoid(np.degrees(PHI0 - PHI_D1), GAINS.k1, GAINS.k2) + gravity_compensation(PHI_D1, GAINS)
    np.testing.assert_allclose(tau, expected, atol=1e-12)


def test_reference_changes_at_run_time():
    ctrl = ImageSpaceController(GAINS, 0.02)
    ctrl.update(0.0, PHI_D1, PHI_D1)
    np.testing.assert_allclose(ctrl.update(0.02, PHI_D1, PHI_D1), gravity_compensation(PHI_D1, GAINS), atol=1e-12)
    tau = ctrl.update(0.04, PHI_D1, PHI_D2)
    np.testing.assert_allclose(tau, -sigmoid(PHI_D1 - PHI_D2, GAINS.k1, GAINS.k2)
                               + gravity_compensation(PHI_D2, GAINS), atol=1e-12)


@pytest.mark.parametrize('t, phi, phi_d', [
    (0.1, [0.1, math.nan, 0.0], PHI_D1), (0.1, [0.1, 0.2], PHI_D1), (0.1, PHI0, [0, 0, math.inf]),
    (0.1, 'abc', PHI_D1), (math.nan, PHI0, PHI_D1), (None, PHI0, PHI_D1), (0.1, PHI0, [[0, 0, 0]]),
])
def test_bad_input_is_refused_state_untouched_safe_output_holds_gravity(t, phi, phi_d):
    ctrl = ImageSpaceController(GAINS, 0.02)
    np.testing.assert_array_equal(ctrl.safe_output, np.zeros(3))      # before the first valid frame: zero
    ctrl.update(0.0, PHI0, PHI_D1)
    before = (ctrl.filter_state, ctrl.frames, ctrl.tau.copy())
    with pytest.raises(CommandError):
        ctrl.update(t, phi, phi_d)
    np.testing.assert_array_equal(ctrl.filter_state, before[0])
    assert ctrl.frames == before[1]
    np.testing.assert_array_equal(ctrl.tau, before[2])
    np.testing.assert_allclose(ctrl.safe_output, gravity_compensation(PHI_D1, GAINS))


def test_reset_restarts_the_filter():
    ctrl = ImageSpaceController(GAINS, 0.02)
    first = ctrl.update(0.0, PHI0, PHI_D1)
    ctrl.update(0.02, PHI0 + 0.1, PHI_D1)
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.update(0.0, PHI0, PHI_D1), first)


def test_continuous_law_matches_the_discrete_first_frame():
    tau, wdot = continuous_law(PHI0, -PHI0, PHI_D1, GAINS)
    np.testing.assert_allclose(tau, ImageSpaceController(GAINS, 0.02).update(0.0, PHI0, PHI_D1), atol=1e-12)
    np.testing.assert_allclose(wdot, 0.0)
