"""Arm dynamics in closed form with the checks of chapter Properties 1–4, eqs. (2)–(5) (against a Lagrangian)."""
import math

import numpy as np
import pytest

from robust_control_ros.visual_servo import dynamics as dyn
from robust_control_ros.visual_servo.kinematics import feature_jacobians, feature_points
from robust_control_ros.visual_servo.params import ArmParams, default_system_params

SP = default_system_params()
ARM = SP.arm
GEO = SP.geometry

# the SI parameter set behind the reference plant RP, used for an independent Lagrangian check of the base-parameter
# form
K_U, G0 = 2.0124, 9.81
M2, LC2, M3, LC3 = 0.50, -0.07414, 0.25, 0.075
I1 = 0.004
I2 = (0.0002, 0.002, 0.002)        # (long axis a, joint axis n, third axis t)
I3 = (0.0001, 0.0006, 0.0006)
JR_SI = (0.06, 0.05, 0.025)


def _base_from_physical():
    l2 = GEO.l2
    pi = (I1 + I2[0] + I3[0], I2[2] - I2[0] + M2 * LC2 ** 2 + M3 * l2 ** 2, I3[2] - I3[0] + M3 * LC3 ** 2,
          M3 * l2 * LC3, I2[1] + I3[1] + M2 * LC2 ** 2 + M3 * (l2 ** 2 + LC3 ** 2), I3[1] + M3 * LC3 ** 2,
          G0 * (M2 * LC2 + M3 * l2), G0 * M3 * LC3)
    return ArmParams(pi=tuple(x / K_U for x in pi), Jr=tuple(x / K_U for x in JR_SI), b=(0.0, 0.0, 0.0))


def _lagrangian_mass_and_gravity(q):
    """M and g of the RRR arm from first principles: centre-of-mass Jacobians (finite differences), angular
    velocities ω2 = q̇1 e_z + q̇2 a, ω3 = q̇1 e_z + (q̇2 + q̇3) a, principal inertias, rotors; V-units."""
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    h = np.array([c1, s1, 0.0])
    ez = np.array([0.0, 0.0, 1.0])
    a = np.array([-s1, c1, 0.0])                     # joint axis of joints 2 and 3 (horizontal, ⟂ arm plane)

    def coms(qq):
        hh = np.array([math.cos(qq[0]), math.sin(qq[0]), 0.0])
        u2 = math.cos(qq[1]) * hh + math.sin(qq[1]) * ez
        u3 = math.cos(qq[1] + qq[2]) * hh + math.sin(qq[1] + qq[2]) * ez
        s = np.array([0.0, 0.0, GEO.d1])
        return s + LC2 * u2, s + GEO.l2 * u2 + LC3 * u3

    eps = 1e-6
    jv = [np.zeros((3, 3)), np.zeros((3, 3))]
    for i in range(3):
        dq = np.zeros(3)
        dq[i] = eps
        plus, minus = coms(q + dq), coms(q - dq)
        for k in range(2):
            jv[k][:, i] = (plus[k] - minus[k]) / (2 * eps)
    u2 = math.cos(q[1]) * h + math.sin(q[1]) * ez
    u3 = math.cos(q[1] + q[2]) * h + math.sin(q[1] + q[2]) * ez
    m = np.diag([I1, 0.0, 0.0]) + np.diag(JR_SI)
    for mass, jvk, u, inertia, jw in ((M2, jv[0], u2, I2, np.stack([ez, a, 0 * a], axis=1)),
                                      (M3, jv[1], u3, I3, np.stack([ez, a, a], axis=1))):
        frame = np.stack([u, a, np.cross(u, a)], axis=1)       # principal axes (long, joint, third)
        inertia_world = frame @ np.diag(inertia) @ frame.T
        m = m + mass * jvk.T @ jvk + jw.T @ inertia_world @ jw
    # gravity = ∇P with P = g0 Σ m z_com
    grav = G0 * (M2 * jv[0][2] + M3 * jv[1][2])
    return m / K_U, grav / K_U


def test_base_parameter_form_equals_lagrangian():
    arm = _base_from_physical()
    rng = np.random.default_rng(11)
    for _ in range(200):
        q = rng.uniform(-math.pi, math.pi, 3)
        m_l, g_l = _lagrangian_mass_and_gravity(q)
        np.testing.assert_allclose(dyn.mass_matrix(q, arm), m_l, rtol=0, atol=1e-11)
        np.testing.assert_allclose(dyn.gravity(q, arm), g_l, rtol=0, atol=1e-10)


def test_physical_link_parameters_reproduce_the_table_only_to_0_6_percent():
    arm = _base_from_physical()
    assert arm.pi == pytest.approx((0.002137, 0.005055, 0.000947, 0.001398, 0.006152, 0.000997, 0.002096,
                                    0.091402), abs=1e-6)
    rel = [abs(a / b - 1) for a, b in zip(arm.pi + arm.Jr, ARM.pi + ARM.Jr)]
    assert 0.002 < max(rel) < 0.0065
    # hence the check values are those of the V-unit table, not of the SI story
    q = np.radians([10, -100, -110])
    assert dyn.mass_matrix(q, arm)[0, 0] == pytest.approx(0.0332351, abs=2e-7)


def test_reference_plant_check_values():
    q = np.radians([10, -100, -110])
    qd = np.array([0.3, -0.2, 0.5])
    np.testing.assert_allclose(dyn.mass_matrix(q, ARM), [[0.0334262, 0, 0], [0, 0.0301923, 0.0005212],
                                                        [0, 0.0005212, 0.0135000]], atol=5e-8)
    np.testing.assert_allclose(dyn.coriolis_matrix(q, qd, ARM),
                               [[0.0005717, -0.0004579, 0.0001599], [0.0004579, 0.0006578, 0.0003947],
                                [-0.0001599, 0.0002631, 0]], atol=5e-8)
    np.testing.assert_allclose(dyn.gravity(q, ARM), [0, -0.0795194, -0.0791547], atol=5e-8)


def test_skew_symmetry_of_mdot_minus_2c_property_2():
    rng = np.random.default_rng(1)
    worst = 0.0
    h = 1e-6
    for _ in range(5000):
        q = rng.uniform(-math.pi, math.pi, 3)
        qd = rng.uniform(-3, 3, 3)
        mdot = (dyn.mass_matrix(q + h * qd, ARM) - dyn.mass_matrix(q - h * qd, ARM)) / (2 * h)
        n = mdot - 2 * dyn.coriolis_matrix(q, qd, ARM)
        worst = max(worst, float(np.max(np.abs(n + n.T))))
    assert worst < 1e-9


def test_regressor_times_pi_is_the_dynamics_property_3():
    rng = np.random.default_rng(2)
    theta = np.array(ARM.pi + ARM.Jr + ARM.b)
    for _ in range(2000):
        q, qd, qdd = rng.uniform(-math.pi, math.pi, 3), rng.uniform(-3, 3, 3), rng.uniform(-20, 20, 3)
        rigid = (dyn.mass_matrix(q, ARM) - np.diag(ARM.Jr)) @ qdd + dyn.coriolis_matrix(q, qd, ARM) @ qd \
            + dyn.gravity(q, ARM)
        np.testing.assert_allclose(dyn.regressor(q, qd, qdd) @ np.array(ARM.pi), rigid, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(dyn.full_regressor(q, qd, qdd) @ theta, dyn.inverse_dynamics(q, qd, qdd, ARM),
                                   rtol=1e-12, atol=1e-15)


def test_inertia_eigenvalues_over_random_poses_property_1():
    rng = np.random.default_rng(3)
    q = rng.uniform(-math.pi, math.pi, (50000, 3))
    m = np.array([dyn.mass_matrix(x, ARM) for x in q])
    eig = np.linalg.eigvalsh(m)
    assert eig.min() == pytest.approx(0.01322, abs=2e-5) and eig.max() == pytest.approx(0.04095, abs=2e-5)
    assert np.allclose(m, np.transpose(m, (0, 2, 1)))
    # Property 1 (for every x, with norms): m̲‖x‖² ≤ xᵀMx ≤ m̄‖x‖² with m̲ = 0.0132, m̄ = 0.0410
    assert eig.min() >= 0.0132 and eig.max() <= 0.0410


def test_gravity_is_the_gradient_of_the_potential_and_its_jacobian_symmetric():
    rng = np.random.default_rng(4)
    h = 1e-6
    for _ in range(100):
        q = rng.uniform(-math.pi, math.pi, 3)
        grad = [(dyn.potential(q + h * e, ARM) - dyn.potential(q - h * e, ARM)) / (2 * h) for e in np.eye(3)]
        np.testing.assert_allclose(dyn.gravity(q, ARM), grad, atol=1e-10)
        jac = np.array([(dyn.gravity(q + h * e, ARM) - dyn.gravity(q - h * e, ARM)) / (2 * h) for e in np.eye(3)]).T
        np.testing.assert_allclose(dyn.gravity_jacobian(q, ARM), jac, atol=1e-9)


def test_gravity_gradient_bound_property_4():
    assert dyn.gravity_gradient_bound(ARM) == pytest.approx(0.1839, abs=1e-4)
    assert dyn.gravity_gradient_closed_form(ARM) >= dyn.gravity_gradient_bound(ARM)
    assert dyn.gravity_gradient_closed_form(ARM) == pytest.approx(dyn.gravity_gradient_bound(ARM), rel=1e-4)
    assert dyn.gravity_gradient_bound(ARM.with_gravity_scale(9.81)) == pytest.approx(1.8036, abs=1e-4)
    # payloads of S5a/S5b: c_g,true = 0.2767 and 0.3709 V/rad
    assert dyn.gravity_gradient_bound(ARM.with_payload(0.05, GEO)) == pytest.approx(0.2767, abs=1e-4)
    assert dyn.gravity_gradient_bound(ARM.with_payload(0.10, GEO)) == pytest.approx(0.3709, abs=1e-4)


def test_forward_and_inverse_dynamics_are_inverse():
    rng = np.random.default_rng(5)
    for _ in range(50):
        q, qd, tau = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 3)
        qdd = dyn.forward_dynamics(q, qd, tau, ARM)
        np.testing.assert_allclose(dyn.inverse_dynamics(q, qd, qdd, ARM), tau, atol=1e-12)


def test_point_jacobians_and_positions():
    q = np.radians([90, 0, 0])
    np.testing.assert_allclose(feature_points(q, GEO), [[0, 0.15, 0.2], [0, 0.30, 0.2]], atol=1e-15)
    rng = np.random.default_rng(6)
    h = 1e-6
    for _ in range(50):
        q = rng.uniform(-math.pi, math.pi, 3)
        num = np.stack([(feature_points(q + h * e, GEO) - feature_points(q - h * e, GEO)) / (2 * h)
                        for e in np.eye(3)], axis=-1)
        np.testing.assert_allclose(feature_jacobians(q, GEO), num, atol=1e-9)
    many = rng.uniform(-3, 3, (7, 3))
    np.testing.assert_allclose(feature_points(many, GEO), [feature_points(x, GEO) for x in many], atol=1e-15)
