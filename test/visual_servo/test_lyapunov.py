"""Lyapunov function (23) corrected and the global conditions (a), (b) of Theorem 1, the chapter's gains under both
readings of ḡ, and the payload offsets and bounds (with the true gravity and an a-priori box)."""
import math

import numpy as np
import pytest

from robust_control_ros.visual_servo import dynamics as dyn
from robust_control_ros.visual_servo.controller import continuous_law, sigmoid
from robust_control_ros.visual_servo.lyapunov import (closed_loop_potential, global_conditions, hessian_p1,
                                                      lyapunov, lyapunov_trajectory, model_gravity_bound,
                                                      offset_bound, sigmoid_integral, static_offset)
from robust_control_ros.visual_servo.params import default_system_params, load_gains
from robust_control_ros.visual_servo.plant import accel

SP = default_system_params()
ARM, GEO = SP.arm, SP.geometry
GAINS = load_gains()
LITERAL = GAINS.overridden({'g_bar': 9.81})
D1, D2 = np.radians([-30, -30, -30]), np.radians([30, 40, 40])


def test_sigmoid_integral_is_the_antiderivative():
    x = np.linspace(-5, 5, 101)
    h = 1e-6
    for k1, k2 in zip(GAINS.k1, GAINS.k2):
        num = (sigmoid_integral(x + h, k1, k2) - sigmoid_integral(x - h, k1, k2)) / (2 * h)
        np.testing.assert_allclose(num, sigmoid(x, k1, k2), atol=1e-8)
        assert sigmoid_integral(0.0, k1, k2) == 0.0 and np.all(sigmoid_integral(x, k1, k2) >= 0)


def test_lyapunov_value_from_rest():
    v = lyapunov(D1, np.zeros(3), np.zeros(3), D2, ARM, GAINS)
    assert v == pytest.approx(1.6135, abs=1e-4)
    assert lyapunov(D2, np.zeros(3), np.zeros(3), D2, ARM, GAINS) == pytest.approx(0.0, abs=1e-15)


def test_vectorised_lyapunov_matches_pointwise():
    rng = np.random.default_rng(0)
    q, qd, z = rng.uniform(-2, 2, (20, 3)), rng.uniform(-2, 2, (20, 3)), rng.uniform(-1, 1, (20, 3))
    pd = np.tile(D2, (20, 1))
    for gains in (GAINS, GAINS.overridden({'psi_unit': 'deg'})):
        np.testing.assert_allclose(lyapunov_trajectory(q, qd, z, pd, ARM, gains),
                                   [lyapunov(a, b, c, D2, ARM, gains) for a, b, c in zip(q, qd, z)], rtol=1e-12)


def test_eq_24_corrected_vdot_along_the_continuous_loop():
    """V̇ = −α zᵀψ2(z) − q̇ᵀ B q̇ at random states (chain rule with central differences of V)."""
    rng = np.random.default_rng(1)
    b = np.asarray(ARM.b)
    h = 1e-6
    for _ in range(50):
        q, qd, z = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3), rng.uniform(-0.5, 0.5, 3)
        w = z - q
        tau, wdot = continuous_law(q, w, D2, GAINS)
        qdd = accel(q, qd, tau, ARM)
        zdot = wdot + qd
        vdot = (lyapunov(q + h * qd, qd + h * qdd, z + h * zdot, D2, ARM, GAINS)
                - lyapunov(q - h * qd, qd - h * qdd, z - h * zdot, D2, ARM, GAINS)) / (2 * h)
        expected = -GAINS.alpha * z @ sigmoid(z, GAINS.k1, GAINS.k2) - qd @ (b * qd)
        assert vdot == pytest.approx(expected, abs=1e-7)
        assert vdot <= 1e-9


def test_corrected_p1_has_its_minimum_at_the_set_point():
    rng = np.random.default_rng(2)
    values = [closed_loop_potential(D1 + rng.uniform(-3, 3, 3), D1, ARM, GAINS) for _ in range(2000)]
    assert min(values) > 0.0
    assert closed_loop_potential(D1, D1, ARM, GAINS) == pytest.approx(0.0, abs=1e-15)


def test_theorem_1_conditions_for_the_default_reading():
    c = global_conditions(GAINS)
    np.testing.assert_allclose(c['G_bar'], [0, 0.187, 0.1828], atol=5e-5)
    np.testing.assert_allclose(np.degrees(c['r']), [0, 14.90, 10.91], atol=0.01)
    np.testing.assert_allclose(c['slope_at_r'], [1.1196, 0.7112, 0.9429], atol=1e-4)
    assert c['c_g'] == pytest.approx(0.1839, abs=1e-4)
    assert c['a'] and c['b']


def test_literal_reading_fails_condition_a():
    c = global_conditions(LITERAL)
    assert c['G_bar'][2] == pytest.approx(1.7933, abs=1e-4) and c['G_bar'][2] > LITERAL.k1[2]
    assert model_gravity_bound(LITERAL) == pytest.approx(1.8036, abs=1e-4)
    assert not c['a'] and not c['b']


def test_hessians_of_p1_at_the_set_points():
    lit_arm = ARM.with_gravity_scale(9.81)
    for gains, arm, point, eig in ((GAINS, ARM, D1, (0.780, 1.071, 1.120)), (GAINS, ARM, D2, (0.603, 0.908, 1.120)),
                                   (LITERAL, lit_arm, D1, (0.842, 1.120, 2.413)),
                                   (LITERAL, lit_arm, D2, (-0.936, 0.849, 1.120))):
        np.testing.assert_allclose(np.linalg.eigvalsh(hessian_p1(point, point, gains, arm)), eig, atol=1e-3)


def test_spurious_equilibrium_of_the_literal_reading():
    lit_arm = ARM.with_gravity_scale(9.81)
    e = static_offset(D2, LITERAL, lit_arm, guess=np.radians([0, -58, -45]))
    np.testing.assert_allclose(np.degrees(D2 + e), [30.0, -17.70, -5.22], atol=0.01)
    # it is a minimum of P1 (attracting), while φ_d itself is a saddle
    assert np.all(np.linalg.eigvalsh(hessian_p1(D2 + e, D2, LITERAL, lit_arm)) > 0)


@pytest.mark.parametrize('mass, point, offset, bound', [
    (0.05, D1, (-3.258, -0.628), 6.83), (0.05, D2, (-3.639, -0.970), 4.48),
    (0.10, D1, (-6.109, -1.071), 17.57), (0.10, D2, (-8.344, -2.530), 11.44)])
def test_payload_offsets_and_bounds(mass, point, offset, bound):
    true_arm = ARM.with_payload(mass, GEO)
    e = np.degrees(static_offset(point, GAINS, true_arm))
    assert e[0] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(e[1:], offset, atol=1.5e-3)
    b = math.degrees(offset_bound(point, GAINS, true_arm))
    assert b == pytest.approx(bound, abs=0.01)
    assert np.linalg.norm(e) < b


def test_a_priori_box_excludes_outer_equilibria_for_the_payloads():
    """With the true gravity, Ḡ_j = |ĝ_j(φ_d)| + sup|g_true,j| < k1 bounds any equilibrium in a box on which ψ1'
    exceeds c_g,true, so the static payload offsets are the unique equilibria."""
    for mass in (0.05, 0.10):
        true_arm = ARM.with_payload(mass, GEO)
        c_true = dyn.gravity_gradient_bound(true_arm)
        sup_true = np.array([0.0, abs(true_arm.pi[6]) + abs(true_arm.pi[7]), abs(true_arm.pi[7])])
        for point in (D1, D2):
            g_bar = np.abs(dyn.gravity(point, ARM)) + sup_true
            k1, k2 = np.array(GAINS.k1), np.array(GAINS.k2)
            assert np.all(g_bar < k1)
            box = k2 * np.tan(math.pi * g_bar / (2 * k1))
            slope = 2 * k1 / (math.pi * k2) / (1 + (box / k2) ** 2)
            assert np.degrees(box).max() < 23.2 and slope.min() > 0.69 > c_true
