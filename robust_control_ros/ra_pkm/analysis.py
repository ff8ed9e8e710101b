"""Closed-form analysis of antagonism (chapter Secs. 3.1–3.2): the antagonism-filter projectors (corrected and
literal (17)), and the rest prestress that encoder offsets and base-geometry errors cause under decentralised
PD (chapter (13)–(14), corrected: c⁰ = −K_P(e_a + Δq_a), and (14) with the factor Aᵀ and the weight restored).
"""
import numpy as np
from scipy.optimize import fsolve

from robust_control_ros.ra_pkm import kinematics as kin

__all__ = ['af_projector', 'af_command_projector', 'literal_af_projector', 'linear_rest_prestress', 'rest_equilibrium']


def af_projector(A):
    """R_{Aᵀ} = A(AᵀA)⁻¹Aᵀ (3×3), chapter (15); equals I − η̂η̂ᵀ. Any valid parameterization gives the same R."""
    A = np.asarray(A, float)
    return A @ np.linalg.solve(A.T @ A, A.T)


def af_command_projector(A, k):
    """K⁻¹ R_{Aᵀ} K (3×3) for the drive-command form of the AF with diagonal gains ``k`` (3): e_eff = K_P⁻¹RK_P ẽ_a,
    ė_eff = K_D⁻¹RK_D ẽ̇_a (the package's correction of (17) for unequal gains). The drive's PD then produces exactly R
    c_PD. Not symmetric."""
    k = np.asarray(k, float)
    return (af_projector(A) * k[None, :]) / k[:, None]


def literal_af_projector(A, k):
    """The chapter's (17) read literally, R_{AᵀK} = (AᵀK)⁺(AᵀK) with the Moore–Penrose inverse: the orthogonal
    projector onto range(K A). It keeps Aᵀc but leaves an antagonistic part unless K ∝ I (the reason for the
    package's correction); kept for comparison only."""
    M = np.asarray(A, float).T * np.asarray(k, float)[None, :]
    return np.linalg.pinv(M) @ M


def linear_rest_prestress(model_p, x_d, k_p, offset, plant_p=None):
    """First-order rest state of decentralised PD with encoder offsets (and base-geometry errors):
    chapter (13) and (14), corrected.

    The geometric error enters as the offset δ = q_a^IK,plant(x^d) − q_a^IK,model(x^d), so the
    total Δ = Δq_a + δ, and with A = A_x at the setpoint:

        e_x = −(AᵀK_PA)⁻¹AᵀK_P Δ,   c⁰ = −K_P (I − A(AᵀK_PA)⁻¹AᵀK_P) Δ ∈ null(Aᵀ)

    (for K_P = k_p I: c⁰ = −k_p η̂η̂ᵀΔ). The chapter prints c⁰ with a + sign and (14) with mismatched
    dimensions; the package uses the corrected forms above.

    Parameters
    ----------
    model_p : ndarray
        Controller model parameter vector.
    x_d : array_like (2)
        Setpoint, m.
    k_p : array_like (3)
        Diagonal PD stiffness, N·m/rad.
    offset : array_like (3)
        Encoder offsets Δq_a, rad.
    plant_p : ndarray, optional
        Plant parameter vector if it differs from the model.

    Returns
    -------
    dict
        ``c`` (3, N·m), ``e_x`` (2, m), ``delta`` (3, rad: the total effective offset).
    """
    K = np.diag(np.asarray(k_p, float))
    q_model = kin.inverse_kinematics(model_p, x_d)
    delta = np.asarray(offset, float).copy()
    if plant_p is not None:
        q_plant = kin.inverse_kinematics(plant_p, x_d)
        delta += np.array([kin.wrap_angle(a) for a in q_plant[:3] - q_model[:3]])
    _, A = kin.ee_maps(model_p, q_model)
    X = np.linalg.solve(A.T @ K @ A, A.T @ K)
    return {'c': -K @ (np.eye(3) - A @ X) @ delta, 'e_x': -X @ delta, 'delta': delta}


def rest_equilibrium(model_p, x_d, k_p, offset, plant_p=None):
    """Exact rest state of decentralised PD with offsets (chapter (13)): solve A_x(q(x))ᵀ c = 0 for x, with
    c = −K_P wrap(q_a(x) − q_a^d + Δq_a), q(x) the plant's IK (frictionless plant, Q = 0).

    Returns
    -------
    dict
        ``x`` (2, m), ``c`` (3, N·m), ``e_x`` = x − x^d (2, m).
    """
    plant_p = model_p if plant_p is None else plant_p
    K = np.asarray(k_p, float)
    qd_a = kin.inverse_kinematics(model_p, x_d)[:3]
    offset = np.asarray(offset, float)

    def torque(x):
        q = kin.inverse_kinematics(plant_p, x)
        e = np.array([kin.wrap_angle(a) for a in q[:3] - qd_a + offset])
        return q, -K * e

    def residual(x):
        q, c = torque(x)
        _, A = kin.ee_maps(plant_p, q)
        return A.T @ c

    x, info, ier, msg = fsolve(residual, np.asarray(x_d, float), xtol=1e-12, full_output=True)
    if ier != 1 or np.max(np.abs(info['fvec'])) > 1e-10:
        raise ValueError(f'rest equilibrium not found: {msg}')
    _, c = torque(x)
    return {'x': x, 'c': c, 'e_x': x - np.asarray(x_d, float)}
