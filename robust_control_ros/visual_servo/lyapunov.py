"""Lyapunov function of Theorem 1 with the package's corrections ((22) and the strict form of (17)), the
global conditions (a), (b) that replace (17), and the equilibria and offset bounds of the package's
payload analysis.

    V = ½ φ̇ᵀ M φ̇ + P1(φ) − P1(φ_d) + Σ_j Ψ2j(z_j)                                       (23) corrected
    P1(φ) = Σ_j Ψ1j(φ̃_j) − φ̃ᵀ ĝ_φ(φ_d) + P_φ(φ),   Ψ(x) = (2k1/π)[x atan(x/k2) − (k2/2) ln(1 + x²/k2²)]

The chapter's second line of (22) is wrong (checked by V̇ ≤ 0 numerically); Ψ above is the integral of the sigmoid ψ.
Along the continuous closed loop with exact gravity, V̇ = −α zᵀψ2(z) − q̇ᵀ diag(b) q̇ ≤ 0 (24).
"""
import math

import numpy as np
from scipy.optimize import fsolve

from robust_control_ros.visual_servo import dynamics
from robust_control_ros.visual_servo.controller import gravity_compensation, sigmoid

__all__ = ['sigmoid_integral', 'closed_loop_potential', 'lyapunov', 'lyapunov_trajectory', 'hessian_p1',
           'model_gravity_bound', 'global_conditions', 'static_offset', 'offset_bound']

_DEG = 180.0 / math.pi


def sigmoid_integral(x, k1, k2):
    """Ψ(x) = ∫₀ˣ ψ = (2k1/π)[x atan(x/k2) − (k2/2) ln(1 + x²/k2²)], V·rad; even, ≥ 0, linear growth."""
    x, k1, k2 = np.asarray(x, dtype=float), np.asarray(k1, dtype=float), np.asarray(k2, dtype=float)
    return (2.0 / math.pi) * k1 * (x * np.arctan(x / k2) - 0.5 * k2 * np.log1p((x / k2) ** 2))


def _scaled_integral(x, k1, k2, scale):
    # ∫₀ˣ ψ(scale·s) ds = Ψ(scale·x)/scale (the psi_unit = 'deg' case)
    return sigmoid_integral(scale * np.asarray(x, dtype=float), k1, k2) / scale


def closed_loop_potential(phi, phi_d, arm, gains):
    """P1(φ) − P1(φ_d), V·rad ((22) corrected; minimum 0 at φ_d under conditions (a), (b)).

    Parameters
    ----------
    phi, phi_d : array_like, shape (3,)
        Joint image angles and the set-point, rad.
    arm : ArmParams
        Supplies P_φ = π7 sin φ2 + π8 sin(φ2+φ3) (the true plant; Theorem 1 assumes ĝ_φ = g_φ).
    gains : ControllerGains
    """
    phi, phi_d = np.asarray(phi, dtype=float), np.asarray(phi_d, dtype=float)
    scale = _DEG if gains.psi_unit == 'deg' else 1.0
    e = phi - phi_d
    return float(np.sum(_scaled_integral(e, gains.k1, gains.k2, scale)) - e @ gravity_compensation(phi_d, gains)
                 + dynamics.potential(phi, arm) - dynamics.potential(phi_d, arm))


def lyapunov(q, qd, z, phi_d, arm, gains):
    """V of (23) corrected with φ = q (ideal reconstruction), V·rad.

    Parameters
    ----------
    q, qd : array_like, shape (3,)
        Joint angles (rad) and speeds (rad/s).
    z : array_like, shape (3,)
        Filter output z = w + φ, rad.
    phi_d : array_like, shape (3,)
        Set-point, rad.
    arm : ArmParams
    gains : ControllerGains
    """
    scale = _DEG if gains.psi_unit == 'deg' else 1.0
    return (dynamics.kinetic_energy(q, qd, arm) + closed_loop_potential(q, phi_d, arm, gains)
            + float(np.sum(_scaled_integral(z, gains.psi2_k1, gains.psi2_k2, scale))))


def lyapunov_trajectory(q, qd, z, phi_d, arm, gains):
    """V of :func:`lyapunov` at every row of a trajectory (arrays of shape (N, 3)), V·rad; vectorised."""
    q, qd, z, phi_d = (np.asarray(a, dtype=float) for a in (q, qd, z, phi_d))
    p1, p2, p3, p4, p5, p6, p7, p8 = arm.pi
    c2, c3, c23 = np.cos(q[:, 1]), np.cos(q[:, 2]), np.cos(q[:, 1] + q[:, 2])
    m11 = p1 + p2 * c2 ** 2 + p3 * c23 ** 2 + 2 * p4 * c2 * c23 + arm.Jr[0]
    m22 = p5 + 2 * p4 * c3 + arm.Jr[1]
    m23 = p6 + p4 * c3
    m33 = p6 + arm.Jr[2]
    kinetic = 0.5 * (m11 * qd[:, 0] ** 2 + m22 * qd[:, 1] ** 2 + 2 * m23 * qd[:, 1] * qd[:, 2] + m33 * qd[:, 2] ** 2)
    scale = _DEG if gains.psi_unit == 'deg' else 1.0
    e = q - phi_d
    a4, a5 = gains.g_bar * gains.a4, gains.g_bar * gains.a5
    cd2, cd23 = np.cos(phi_d[:, 1]), np.cos(phi_d[:, 1] + phi_d[:, 2])
    g_hat = np.stack([np.zeros(len(q)), a4 * cd2 + a5 * cd23, a5 * cd23], axis=1)

    def pot(x):
        return p7 * np.sin(x[:, 1]) + p8 * np.sin(x[:, 1] + x[:, 2])

    p1_diff = (np.sum(_scaled_integral(e, gains.k1, gains.k2, scale), axis=1) - np.sum(e * g_hat, axis=1)
               + pot(q) - pot(phi_d))
    return kinetic + p1_diff + np.sum(_scaled_integral(z, gains.psi2_k1, gains.psi2_k2, scale), axis=1)


def hessian_p1(phi, phi_d, gains, arm):
    """∂²P1/∂φ² = diag(ψ1'(φ̃)) + ∂g/∂φ(φ), V/rad."""
    e = np.asarray(phi, dtype=float) - np.asarray(phi_d, dtype=float)
    k1, k2 = np.asarray(gains.k1), np.asarray(gains.k2)
    slope = 2.0 * k1 / (math.pi * k2) / (1.0 + (e / k2) ** 2)
    return np.diag(slope) + dynamics.gravity_jacobian(phi, arm)


def model_gravity_bound(gains):
    """c_gφ of the controller's gravity model ḡ(a4, a5) (Property 4', eq. (13)), V/rad
    (0.1839 for ḡ = 1, 1.8036 for ḡ = 9.81)."""
    p7, p8 = gains.g_bar * gains.a4, gains.g_bar * gains.a5
    q2, q3 = np.meshgrid(np.linspace(-math.pi, math.pi, 721), np.linspace(-math.pi, math.pi, 721))
    a = -p7 * np.sin(q2) - p8 * np.sin(q2 + q3)
    b = -p8 * np.sin(q2 + q3)
    mean, half = 0.5 * (a + b), np.sqrt(0.25 * (a - b) ** 2 + b ** 2)
    return float(np.max(np.maximum(np.abs(mean - half), np.abs(mean + half))))


def global_conditions(gains):
    """Conditions (a) and (b) that make Theorem 1 global (the package's replacement for (17)), for the controller's
    gravity model.

    Returns
    -------
    dict
        ``G_bar`` (V): Ḡ_j = 2 sup|g_j|; ``r`` (rad): r_j = k2_j tan(πḠ_j/(2k1_j)) (inf where (a) fails);
        ``slope_at_r`` (V/rad): ψ1j'(r_j); ``c_g`` (V/rad); ``a``, ``b``: whether (a) and (b) hold.
        Chapter gains, ḡ = 1: Ḡ = (0, 0.187, 0.183), r = (0, 14.9°, 10.9°), ψ1'(r) = (1.12, 0.711, 0.943) >
        c_g = 0.184. With ḡ = 9.81, Ḡ3 = 1.793 > k1_3 = 1.75 and (a) fails.
    """
    a4, a5 = abs(gains.g_bar * gains.a4), abs(gains.g_bar * gains.a5)
    g_bar = 2.0 * np.array([0.0, a4 + a5, a5])
    k1, k2 = np.asarray(gains.k1), np.asarray(gains.k2)
    cond_a = bool(np.all(k1 > g_bar))
    with np.errstate(invalid='ignore'):
        r = np.where(k1 > g_bar, k2 * np.tan(math.pi * g_bar / (2.0 * k1)), math.inf)
    slope = 2.0 * k1 / (math.pi * k2) / (1.0 + (r / k2) ** 2)
    c_g = model_gravity_bound(gains)
    return {'G_bar': g_bar, 'r': r, 'slope_at_r': slope, 'c_g': c_g, 'a': cond_a,
            'b': bool(cond_a and np.min(slope) > c_g)}


def static_offset(phi_d, gains, arm_true, guess=None):
    """Equilibrium offset φ̃* of the regulator on a plant whose gravity differs from ĝ_φ (the package's payload
    analysis).

    Solves ψ1(φ̃*) = ĝ_φ(φ_d) − g_true(φ_d + φ̃*) (g_true: the plant's gravity) by Newton's method from ``guess``
    (default 0);
    joint 1 has no gravity, so φ̃1* = 0.

    Returns
    -------
    numpy.ndarray, shape (3,)
        φ̃*, rad (payload 0.05 kg: (0, −3.258, −0.628)° at (−30, −30, −30)°, (0, −3.639, −0.970)° at (30, 40, 40)°).
    """
    phi_d = np.asarray(phi_d, dtype=float)
    scale = _DEG if gains.psi_unit == 'deg' else 1.0
    g_hat = gravity_compensation(phi_d, gains)

    def residual(e):
        return sigmoid(scale * e, gains.k1, gains.k2) - g_hat + dynamics.gravity(phi_d + e, arm_true)

    x0 = np.zeros(3) if guess is None else np.asarray(guess, dtype=float)
    sol, info, ok, msg = fsolve(residual, x0, xtol=1e-13, full_output=True)
    if ok != 1:
        raise RuntimeError(f'static offset not found from {x0}: {msg}')
    return sol


def offset_bound(phi_d, gains, arm_true):
    """Guaranteed bound on ‖φ̃*‖₂ (secant slope of ψ1 against c_g,true), rad.

    ‖φ̃*‖ ≤ ‖Δg(φ_d)‖ / (σ(r) − c_g,true) with σ(r) = min_j (2k1_j/π) atan(r/k2_j)/r, solved for the smallest
    consistent r by fixed-point iteration r = bound (payload 0.05 kg at (−30, −30, −30)°: 6.83°).

    Returns
    -------
    float
        The bound, or inf if the iteration finds no r with σ(r) > c_g,true.
    """
    phi_d = np.asarray(phi_d, dtype=float)
    dg = dynamics.gravity(phi_d, arm_true) - gravity_compensation(phi_d, gains)
    c_true = dynamics.gravity_gradient_bound(arm_true)
    k1, k2 = np.asarray(gains.k1), np.asarray(gains.k2)
    norm_dg = float(np.linalg.norm(dg))
    r = 1e-9
    for _ in range(500):
        sigma = float(np.min(2.0 * k1 / math.pi * np.arctan(r / k2) / r))
        if sigma <= c_true:
            return math.inf
        new = norm_dg / (sigma - c_true)
        if abs(new - r) < 1e-14:
            return new
        r = new
    return r
