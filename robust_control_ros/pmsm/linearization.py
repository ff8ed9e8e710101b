"""Input–output linearisation of the PMSM dq model (chapter (35)–(43), (51)–(54)).

Outputs s1 = i_d − i_dref (relative degree 1) and s2 = θ − θ_ref (relative degree 3). Scheme A inverts
[ṡ1, s⃛2] = A(x) + B(x)·u; scheme B (dynamic extension) inverts [s̈1, s2⁽⁴⁾] = A'(x, u) + B(x)·u̇ with the
same decoupling matrix B. Everything here is plain float arithmetic on the chapter's coefficients k1…k10
(32) so that one controller sample stays cheap; the coefficients are always the *nominal* ones — the
mismatch to the true plant is what the sliding-mode terms w1, w2 have to dominate ((45)).

The coefficient tuple ``k`` used throughout is ``(k1, …, k10)`` in the chapter's order, as returned by
:func:`coefficients`.
"""
import math

from robust_control_ros.errors import CommandError
from robust_control_ros.pmsm.params import k_coeffs

__all__ = ['I_D_GUARD', 'DET_MARGIN', 'coefficients', 'A1', 'A2', 'B_matrix', 'decoupled_control', 'xi_terms', 'A1p',
           'A2p', 'Bp_matrix', 'all_finite']

#: Current used in the invertibility guard of B22 (the package's rule, after (40)): the motor's current limit, A.
I_D_GUARD = 6.0
#: det B is refused when |k1·x3 + k2| falls below this fraction of k2 (the package's rule).
DET_MARGIN = 0.1


def coefficients(params):
    """The model coefficients (k1, …, k10) of (32) for one parameter set.

    Parameters
    ----------
    params : MotorParams
        Any object with P, R, Ld, Lq, B, psi_f, J (SI units).

    Returns
    -------
    tuple of float
        (k1, …, k10) as in chapter (32): k1 = P(L_d − L_q)/J, k2 = Pψ_f/J, k3 = −B/J, k4 = −R/L_d,
        k5 = P L_q/L_d, k6 = 1/L_d, k7 = −Pψ_f/L_q, k8 = −P L_d/L_q, k9 = −R/L_q, k10 = 1/L_q.

    Notes
    -----
    The numbers of :func:`~robust_control_ros.pmsm.params.k_coeffs`, as a tuple of Python floats
    indexed from 0 (``k[0]`` is k1), which is what the per-sample scalar arithmetic below wants.
    """
    return tuple(float(v) for v in k_coeffs(params)[1:11])


def A1(k, x2, x3, x4):
    """Drift of ṡ1 = A1 + k6·u1 − ẋ3ref (35), A/s.

    Parameters
    ----------
    k : tuple of float
        (k1, …, k10) of (32).
    x2, x3, x4 : float
        Speed Ω (rad/s), currents i_d and i_q (A).
    """
    return k[3] * x3 + k[4] * x2 * x4


def A2(k, x2, x3, x4):
    """Drift of s⃛2 = A2 + B21·u1 + B22·u2 − θ⃛_ref (37), rad/s³ (chapter's k3 → k4 repaired).

    Parameters
    ----------
    k : tuple of float
        (k1, …, k10) of (32).
    x2, x3, x4 : float
        Speed Ω (rad/s), currents i_d and i_q (A).

    Notes
    -----
    The true plant adds −(k3·T_l + Ṫ_l)/J (derived from (33)): the load is a disturbance for w2 unless it is fed
    forward from the estimator of (62)–(66).
    """
    k1, k2, k3, k4, k5, _, k7, k8, k9, _ = k
    g = k1 * x3 + k2
    return (k1 * x4 * (k4 * x3 + k5 * x2 * x4) + g * (k7 * x2 + k8 * x2 * x3 + k9 * x4)
            + k3 * (g * x4 + k3 * x2))


def B_matrix(k, x3, x4):
    """Decoupling matrix B = [[B11, 0], [B21, B22]] of (38)/(40), as a 2×2 tuple.

    Parameters
    ----------
    k : tuple of float
        (k1, …, k10) of (32).
    x3, x4 : float
        Currents i_d and i_q, A.

    Returns
    -------
    tuple
        ((k6, 0), (k1·k6·x4, k10·(k1·x3 + k2))); det B = k6·k10·(k1·x3 + k2).

    Raises
    ------
    CommandError
        If B is (close to) singular: |k1·x̄3 + k2| < 0.1·|k2| with x̄3 = clip(x3, ±6 A) (the package's guard).
        With the chapter's data the singular current i_d = −ψ_f/(L_d − L_q) = −14.45 A lies outside
        the envelope, so this only fires for a grossly wrong state estimate.
    """
    k1, k2 = k[0], k[1]
    x3c = min(max(x3, -I_D_GUARD), I_D_GUARD)
    g = k1 * x3c + k2
    if not abs(g) >= DET_MARGIN * abs(k2):
        raise CommandError(f'decoupling matrix singular at i_d = {x3:g} A (|k1 i_d + k2| = {abs(g):g} '
                           f'< {DET_MARGIN} k2)')
    return ((k[5], 0.0), (k1 * k[5] * x4, k[9] * g))


def decoupled_control(k, w1, w2, a1, a2, x3, x4):
    """Solve B(x)·u = [w1 − a1, w2 − a2] for u (43), (54).

    Parameters
    ----------
    k : tuple of float
        Nominal (k1, …, k10).
    w1, w2 : float
        Sliding-mode inputs of the two channels (A/s and rad/s³ for scheme A; A/s² and rad/s⁴ for B).
    a1, a2 : float
        Drift terms including the reference derivatives: A10 = A1 − ẋ3ref and A20 = A2 − θ⃛_ref for
        scheme A, A1' − ẍ3ref and A2' − θ_ref⁽⁴⁾ for scheme B.
    x3, x4 : float
        Currents used in B (measured or estimated), A.

    Returns
    -------
    (float, float)
        u1 = (w1 − a1)/B11, u2 = (w2 − a2 − B21·u1)/B22 — voltages (V) in scheme A, voltage rates (V/s)
        in scheme B. B is lower triangular, so forward substitution is the exact inverse of (40).

    Raises
    ------
    CommandError
        From :func:`B_matrix` when B is singular.
    """
    # B_matrix's entries and guard, written out: this runs at every sample
    k1, k2 = k[0], k[1]
    g = k1 * min(max(x3, -I_D_GUARD), I_D_GUARD) + k2
    if not abs(g) >= DET_MARGIN * abs(k2):
        B_matrix(k, x3, x4)     # raises, with the guard's message
    b11 = k[5]
    b21 = k1 * k[5] * x4
    b22 = k[9] * g
    u1 = (w1 - a1) / b11
    u2 = (w2 - a2 - b21 * u1) / b22
    return u1, u2


def xi_terms(k, x2, x3, x4, u1, u2):
    """Load-free state derivatives (ξ2, ξ3, ξ4) = (Ω̇ + T_l/J, i̇_d, i̇_q) of (33) (dynamic extension, (51)).

    Parameters
    ----------
    k : tuple of float
        (k1, …, k10).
    x2, x3, x4 : float
        Ω (rad/s), i_d, i_q (A).
    u1, u2 : float
        Applied u_d, u_q, V.
    """
    k1, k2, k3, k4, k5, k6, k7, k8, k9, k10 = k
    xi2 = (k1 * x3 + k2) * x4 + k3 * x2
    xi3 = k4 * x3 + k5 * x2 * x4 + k6 * u1
    xi4 = k7 * x2 + k8 * x2 * x3 + k9 * x4 + k10 * u2
    return xi2, xi3, xi4


def A1p(k, x2, x3, x4, u1, u2):
    """Drift of s̈1 = A1' + k6·u̇1 − ẍ3ref in the dynamic extension (51), A/s².

    Parameters
    ----------
    k : tuple of float
        (k1, …, k10).
    x2, x3, x4 : float
        Ω (rad/s), i_d, i_q (A).
    u1, u2 : float
        Current voltage state u_d, u_q, V.

    Notes
    -----
    A1' = k4 ξ3 + k5 ξ2 x4 + k5 x2 ξ4: the time derivative of A1 along the load-free model; the chapter's
    printed form is correct.
    """
    xi2, xi3, xi4 = xi_terms(k, x2, x3, x4, u1, u2)
    return k[3] * xi3 + k[4] * (xi2 * x4 + x2 * xi4)


def A2p(k, x2, x3, x4, u1, u2):
    """Drift of s2⁽⁴⁾ = A2' + B21·u̇1 + B22·u̇2 − θ_ref⁽⁴⁾ in the dynamic extension (51), rad/s⁴.

    Parameters
    ----------
    k : tuple of float
        (k1, …, k10).
    x2, x3, x4 : float
        Ω (rad/s), i_d, i_q (A).
    u1, u2 : float
        Current voltage state u_d, u_q, V.

    Notes
    -----
    Structured Lie derivative (checked with sympy and by finite differences; the chapter's printed A2' (51) is garbled).
    It evaluates the back-EMF-rate term with the load-free acceleration ξ2, so a load adds about
    −k2·k7·T_l/J ≈ 2.25·10⁷·T_l rad/s⁴ to s2⁽⁴⁾: scheme B cannot carry loads above ≈ 0.04 N·m.
    """
    k1, k2, k3, k4, k5, _, k7, k8, k9, _ = k
    xi2, xi3, xi4 = xi_terms(k, x2, x3, x4, u1, u2)
    g = k1 * x3 + k2
    return (2.0 * k1 * xi3 * xi4 + k1 * x4 * (k4 * xi3 + k5 * xi2 * x4 + k5 * x2 * xi4)
            + g * (k7 * xi2 + k8 * xi2 * x3 + k8 * x2 * xi3 + k9 * xi4)
            + k3 * (k1 * xi3 * x4 + g * xi4 + k3 * xi2))


Bp_matrix = B_matrix
"""Decoupling matrix of the dynamic extension: B' = B ((51), (53))."""


def all_finite(*values):
    """True if every value is a finite float (the controllers' measurement check)."""
    try:
        return all(math.isfinite(v) for v in values)
    except TypeError:
        return False
