"""Kinematics (chapter Sec. 2.1, (1), (5)) and the check values of the reference path (no simulation needed)."""
import math

import numpy as np
import pytest

from robust_control_ros.ra_pkm import dynamics as dyn
from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm.trajectory import triangle_vertices


def test_wrap_angle_range():
    for a, w in ((math.pi, math.pi), (-math.pi, math.pi), (3 * math.pi, math.pi), (0.1 + 4 * math.pi, 0.1),
                 (-0.1 - 2 * math.pi, -0.1), (7.0, 7.0 - 2 * math.pi)):
        assert kin.wrap_angle(a) == pytest.approx(w, abs=1e-12)
        assert -math.pi < kin.wrap_angle(a) <= math.pi


def test_kinematics_check_values_at_home_and_triangle_vertices(p):
    np.testing.assert_allclose(kin.inverse_kinematics(p, [0, 0]),
                               [-0.43171784, 1.66267726, -2.52611294] + [1.91063324] * 3, atol=1e-8)
    _, A = kin.ee_maps(p, kin.inverse_kinematics(p, [0, 0]))
    np.testing.assert_allclose(A, [[0.48658692, 5.28093109], [-4.81671394, -2.21906891],
                                   [4.33012702, -3.06186218]], atol=1e-8)
    V = triangle_vertices()
    expected = ([-1.164906, 2.220767, -1.954324, 2.085732, 2.085732, 0.767056],
                [0.140071, 0.929489, -1.968023, 0.767056, 2.085732, 2.085732],
                [0.126372, 2.234466, 3.023884, 2.085732, 0.767056, 2.085732])
    for v, q in zip(V, expected):
        np.testing.assert_allclose(kin.inverse_kinematics(p, v), q, atol=1e-6)
    np.testing.assert_allclose(kin.null_direction(p, kin.inverse_kinematics(p, V[0])),
                               [0.627703, 0.759577, -0.170386], atol=1e-6)
    np.testing.assert_allclose(kin.null_direction(p, kin.inverse_kinematics(p, [0, 0])), np.ones(3) / math.sqrt(3),
                               atol=1e-12)


def test_working_mode_puts_the_elbow_right_of_the_base_to_ee_line(p):
    x = np.array([0.03, -0.02])
    q = kin.inverse_kinematics(p, x)
    base = np.reshape(p[:6], (3, 2))
    for i in range(3):
        assert 0 < q[i + 3] < math.pi
        elbow = base[i] + 0.2 * np.array([math.cos(q[i]), math.sin(q[i])])
        u, w = x - base[i], elbow - base[i]
        assert u[0] * w[1] - u[1] * w[0] < 0


def test_ik_closes_the_loops_and_refuses_out_of_reach(p, states):
    for x, *_ , q, _, _ in states:
        np.testing.assert_allclose(kin.loop_constraints(p, q), 0, atol=1e-15)
        np.testing.assert_allclose(kin.tip_positions(p, q)[1], x, atol=1e-15)
    with pytest.raises(ValueError):
        kin.inverse_kinematics(p, [0.0, -0.6])
    assert not kin.reachable(p, float('nan'), 0.0)


def test_constraint_jacobian_and_velocity_maps(p, states):
    for x, xd, xdd, q, qd, qdd in states:
        J = kin.constraint_jacobian(p, q)
        F, A = kin.ee_maps(p, q)
        np.testing.assert_allclose(J @ F, 0, atol=1e-13)
        np.testing.assert_allclose(J @ qdd + kin.convective(p, q, qd), 0, atol=1e-12)
        # J is the derivative of h: central differences
        h = 1e-7
        Jfd = np.column_stack([(kin.loop_constraints(p, q + h * e) - kin.loop_constraints(p, q - h * e)) / (2 * h)
                               for e in np.eye(6)])
        np.testing.assert_allclose(J, Jfd, atol=1e-8)


def test_control_matrix_closed_form_matches_ik_differences(p, states):
    for x, *_ in states[:50]:
        _, A = kin.ee_maps(p, kin.inverse_kinematics(p, x))
        h = 1e-7
        Afd = np.column_stack([(kin.inverse_kinematics(p, x + h * e)[:3] - kin.inverse_kinematics(p, x - h * e)[:3])
                               / (2 * h) for e in np.eye(2)])
        np.testing.assert_allclose(A, Afd, rtol=1e-6, atol=1e-7)


def test_eta_spans_the_null_space_of_A_transposed(p, states):
    for x, *_, q, _, _ in states:
        _, A = kin.ee_maps(p, q)
        eta = kin.null_direction(p, q)
        np.testing.assert_allclose(A.T @ eta, 0, atol=1e-13)
        null = np.linalg.svd(A.T)[2][-1]
        assert abs(abs(null @ eta) - 1) < 1e-12


def test_convective_term_and_jdot_against_finite_differences(p, states):
    for x, xd, xdd, q, qd, qdd in states[:40]:
        h = 1e-6
        Jd_fd = (kin.constraint_jacobian(p, q + h * qd) - kin.constraint_jacobian(p, q - h * qd)) / (2 * h)
        Jd = kin.constraint_jacobian_rate(p, q, qd)
        np.testing.assert_allclose(Jd, Jd_fd, atol=1e-7)
        np.testing.assert_allclose(kin.convective(p, q, qd), Jd @ qd, atol=1e-12)
        inconsistent = qd + np.linspace(-0.3, 0.4, 6)          # J̇q̇ holds for any q̇
        np.testing.assert_allclose(kin.convective(p, q, inconsistent),
                                   kin.constraint_jacobian_rate(p, q, inconsistent) @ inconsistent, atol=1e-12)


def test_parameterization_singularity_measure(p, states):
    """|det J_1^(ij)| = l1 l2³ |cross(d_i, d_j)| |sin q^{k+3}| (chapter Sec. 4.2, Fig. 8)."""
    for *_, q, _, _ in states[:50]:
        cross = kin.pair_cross(p, q)
        for n, pair in enumerate(dyn.PAIRS):
            k = dyn.PAIR_REST[n]
            _, _, J1 = dyn.minimal_velocity_map(p, q, pair)
            expected = 0.2 * 0.2 ** 3 * abs(cross[n]) * abs(math.sin(q[k + 3]))
            assert abs(np.linalg.det(J1)) == pytest.approx(expected, rel=1e-10)


def test_minimal_coordinates_give_the_same_motion_as_ee_coordinates(p, states):
    """F = F_x T⁻¹ with T = ∂(q^i, q^j)/∂x; A = [I; a_k] in joint order (chapter (5))."""
    for *_, q, _, _ in states[:30]:
        Fx, Ax = kin.ee_maps(p, q)
        for pair in dyn.PAIRS:
            F, A, _ = dyn.minimal_velocity_map(p, q, pair)
            T = Ax[list(pair)]
            np.testing.assert_allclose(F, Fx @ np.linalg.inv(T), rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(A[list(pair)], np.eye(2), atol=1e-12)
