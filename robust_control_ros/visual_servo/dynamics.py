"""Closed-form dynamics of the RRR arm in matrix form (chapter eq. (1) and Properties 1–4,
eqs. (2)–(5); the closed form is the package's derivation).

M(q) q̈ + C(q, q̇) q̇ + diag(b) q̇ + g(q) = τ, τ in V. C is the Christoffel-symbol form, so Ṁ − 2C is
skew-symmetric (P2, eq. (3)) exactly. These functions are the readable reference of the model and what the
tests and the Lyapunov check use; the plant integrates the same equations written with scalars
(:mod:`robust_control_ros.visual_servo.plant`), and the tests hold the two against each other.
"""
import math

import numpy as np

__all__ = ['mass_matrix', 'coriolis_matrix', 'gravity', 'gravity_jacobian', 'potential', 'kinetic_energy',
           'gravity_gradient_bound', 'gravity_gradient_closed_form', 'inverse_dynamics', 'forward_dynamics',
           'regressor', 'full_regressor']


def mass_matrix(q, arm):
    """Inertia matrix M(q) with the rotor inertias, V·s²/rad (M12 = M13 = 0).

    Parameters
    ----------
    q : array_like, shape (3,)
        Joint angles, rad.
    arm : ArmParams

    Returns
    -------
    numpy.ndarray, shape (3, 3)
    """
    p1, p2, p3, p4, p5, p6 = arm.pi[:6]
    c2, c3, c23 = math.cos(q[1]), math.cos(q[2]), math.cos(q[1] + q[2])
    m = np.zeros((3, 3))
    m[0, 0] = p1 + p2 * c2 * c2 + p3 * c23 * c23 + 2.0 * p4 * c2 * c23 + arm.Jr[0]
    m[1, 1] = p5 + 2.0 * p4 * c3 + arm.Jr[1]
    m[1, 2] = m[2, 1] = p6 + p4 * c3
    m[2, 2] = p6 + arm.Jr[2]
    return m


def coriolis_matrix(q, qd, arm):
    """Coriolis/centrifugal matrix C(q, q̇) in Christoffel form, V·s/rad (Property 2).

    Uses D2 = ∂M11/∂q2, D3 = ∂M11/∂q3 and h = π4 sin q3; the Christoffel form is the one for which
    Ṁ − 2C is skew-symmetric (P2), which the passivity argument of Theorem 1 needs.
    """
    p2, p3, p4 = arm.pi[1:4]
    q2, q3 = q[1], q[2]
    d2 = -p2 * math.sin(2 * q2) - p3 * math.sin(2 * (q2 + q3)) - 2 * p4 * math.sin(2 * q2 + q3)
    d3 = -p3 * math.sin(2 * (q2 + q3)) - p4 * (math.sin(2 * q2 + q3) + math.sin(q3))
    h = p4 * math.sin(q3)
    v1, v2, v3 = qd
    return np.array([[0.5 * (d2 * v2 + d3 * v3), 0.5 * d2 * v1, 0.5 * d3 * v1],
                     [-0.5 * d2 * v1, -h * v3, -h * (v2 + v3)],
                     [-0.5 * d3 * v1, h * v2, 0.0]])


def gravity(q, arm):
    """Gravity torque g(q) = [0; π7 c2 + π8 c23; π8 c23], V (the structure of ĝ_φ in (15))."""
    c2, c23 = math.cos(q[1]), math.cos(q[1] + q[2])
    p7, p8 = arm.pi[6], arm.pi[7]
    return np.array([0.0, p7 * c2 + p8 * c23, p8 * c23])


def gravity_jacobian(q, arm):
    """∂g/∂q (symmetric, it is the Hessian of the potential), V/rad (P4, eq. (5))."""
    s2, s23 = math.sin(q[1]), math.sin(q[1] + q[2])
    p7, p8 = arm.pi[6], arm.pi[7]
    a, b = -p7 * s2 - p8 * s23, -p8 * s23
    return np.array([[0.0, 0.0, 0.0], [0.0, a, b], [0.0, b, b]])


def potential(q, arm):
    """Potential energy P(q) = π7 sin q2 + π8 sin(q2 + q3), V·rad (so that ∂P/∂q = g)."""
    return arm.pi[6] * math.sin(q[1]) + arm.pi[7] * math.sin(q[1] + q[2])


def kinetic_energy(q, qd, arm):
    """½ q̇ᵀ M(q) q̇, V·rad."""
    qd = np.asarray(qd, dtype=float)
    return 0.5 * float(qd @ mass_matrix(q, arm) @ qd)


def gravity_gradient_bound(arm, n=361):
    """c_g = sup_q ‖∂g/∂q‖₂ over an n×n grid of (q2, q3), V/rad (P4, eq. (5); 0.1839 for RP).

    Also see :func:`gravity_gradient_closed_form` for the closed-form bound.
    """
    q2, q3 = np.meshgrid(np.linspace(-math.pi, math.pi, n), np.linspace(-math.pi, math.pi, n))
    a = -arm.pi[6] * np.sin(q2) - arm.pi[7] * np.sin(q2 + q3)
    b = -arm.pi[7] * np.sin(q2 + q3)
    # eigenvalues of the symmetric [[a, b], [b, b]]
    mean, half = 0.5 * (a + b), np.sqrt(0.25 * (a - b) ** 2 + b ** 2)
    return float(np.max(np.maximum(np.abs(mean - half), np.abs(mean + half))))


def gravity_gradient_closed_form(arm):
    """Closed-form bound √((|π7|+|π8|)² + 3π8²) ≥ c_g (tight for RP)."""
    p7, p8 = abs(arm.pi[6]), abs(arm.pi[7])
    return math.sqrt((p7 + p8) ** 2 + 3 * p8 ** 2)


def inverse_dynamics(q, qd, qdd, arm):
    """τ = M q̈ + C q̇ + diag(b) q̇ + g, V."""
    qd = np.asarray(qd, dtype=float)
    return (mass_matrix(q, arm) @ np.asarray(qdd, dtype=float) + coriolis_matrix(q, qd, arm) @ qd
            + np.asarray(arm.b) * qd + gravity(q, arm))


def forward_dynamics(q, qd, tau, arm):
    """q̈ = M⁻¹(τ − C q̇ − diag(b) q̇ − g), rad/s²."""
    qd = np.asarray(qd, dtype=float)
    rhs = np.asarray(tau, dtype=float) - coriolis_matrix(q, qd, arm) @ qd - np.asarray(arm.b) * qd - gravity(q, arm)
    return np.linalg.solve(mass_matrix(q, arm), rhs)


def regressor(q, qd, qdd):
    """Regressor Y(q, q̇, q̈) ∈ ℝ^{3×8} of the rigid-body part, τ_rigid = Y π (P3, eq. (4)).

    Returns
    -------
    numpy.ndarray, shape (3, 8)
        Columns in the order π1…π8. The rotor inertias and friction add q̈_i and q̇_i on row i
        (see :func:`full_regressor`).
    """
    q2, q3 = q[1], q[2]
    v1, v2, v3 = qd
    a1, a2, a3 = qdd
    c2, c3, s3, c23 = math.cos(q2), math.cos(q3), math.sin(q3), math.cos(q2 + q3)
    s2q2, s2q23, s2q2q3 = math.sin(2 * q2), math.sin(2 * (q2 + q3)), math.sin(2 * q2 + q3)
    y = np.zeros((3, 8))
    y[0, 0] = a1
    y[0, 1] = c2 * c2 * a1 - s2q2 * v1 * v2
    y[1, 1] = 0.5 * s2q2 * v1 * v1
    y[0, 2] = c23 * c23 * a1 - s2q23 * v1 * (v2 + v3)
    y[1, 2] = y[2, 2] = 0.5 * s2q23 * v1 * v1
    y[0, 3] = 2 * c2 * c23 * a1 - (2 * s2q2q3 * v2 + (s2q2q3 + s3) * v3) * v1
    y[1, 3] = 2 * c3 * a2 + c3 * a3 + s2q2q3 * v1 * v1 - s3 * (2 * v2 * v3 + v3 * v3)
    y[2, 3] = c3 * a2 + 0.5 * (s2q2q3 + s3) * v1 * v1 + s3 * v2 * v2
    y[1, 4] = a2
    y[1, 5] = a3
    y[2, 5] = a2 + a3
    y[1, 6] = c2
    y[1, 7] = y[2, 7] = c23
    return y


def full_regressor(q, qd, qdd):
    """Regressor of all 14 parameters [π1…π8, Jr1…Jr3, b1…b3] (Jr and b add the columns q̈ and q̇)."""
    return np.hstack([regressor(q, qd, qdd), np.diag(np.asarray(qdd, dtype=float)),
                      np.diag(np.asarray(qd, dtype=float))])
