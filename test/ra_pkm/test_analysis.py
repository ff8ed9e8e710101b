"""Rest prestress of decentralised PD with offsets and geometry errors (chapter (13), (14) corrected)."""
import numpy as np
import pytest

from robust_control_ros.ra_pkm import analysis as an
from robust_control_ros.ra_pkm import kinematics as kin

V1 = np.array([0.0, -0.14])
OFFSET = np.array([4e-3, 3e-3, -2e-3])


def test_offset_prestress_at_v1(p):
    lin = an.linear_rest_prestress(p, V1, [10.0] * 3, OFFSET)
    np.testing.assert_allclose(lin['c'], [-0.032203, -0.038969, 0.008741], atol=1e-6)
    np.testing.assert_allclose(lin['e_x'], [-0.0017e-3, -0.1692e-3], atol=1e-7)
    eta = kin.null_direction(p, kin.inverse_kinematics(p, V1))
    np.testing.assert_allclose(lin['c'], -10 * eta * (eta @ OFFSET), atol=1e-15)     # −k_p η̂η̂ᵀΔq
    assert eta @ OFFSET == pytest.approx(5.1303e-3, abs=1e-7)
    exact = an.rest_equilibrium(p, V1, [10.0] * 3, OFFSET)
    np.testing.assert_allclose(exact['c'], [-0.032165, -0.038991, 0.008784], atol=1e-6)
    np.testing.assert_allclose(exact['e_x'], [-0.0032e-3, -0.1689e-3], atol=1e-7)
    q = kin.inverse_kinematics(p, exact['x'])
    _, A = kin.ee_maps(p, q)
    np.testing.assert_allclose(A.T @ exact['c'], 0, atol=1e-12)                 # no motion
    assert np.linalg.norm(exact['c']) == pytest.approx(abs(kin.null_direction(p, q) @ exact['c']), rel=1e-9)


def test_unequal_gains_example_of_a5(p):
    """V1, K_P = diag(10, 20, 5), Δq_a = (4, 3, −2) mrad: e_a nonlinear (0.3503, −0.3697, −0.3574) mrad, linear (0.3485,
    −0.3689, −0.3608) mrad; the chapter's (14) has mismatched dimensions, the corrected form is used."""
    kp = np.array([10.0, 20.0, 5.0])
    q_d = kin.inverse_kinematics(p, V1)
    exact = an.rest_equilibrium(p, V1, kp, OFFSET)
    e_exact = kin.inverse_kinematics(p, exact['x'])[:3] - q_d[:3]
    np.testing.assert_allclose(e_exact * 1e3, [0.3503, -0.3697, -0.3574], atol=2e-4)
    _, A = kin.ee_maps(p, q_d)
    K = np.diag(kp)
    e_lin = -A @ np.linalg.solve(A.T @ K @ A, A.T @ K @ OFFSET)
    np.testing.assert_allclose(e_lin * 1e3, [0.3485, -0.3689, -0.3608], atol=2e-4)
    np.testing.assert_allclose(A @ an.linear_rest_prestress(p, V1, kp, OFFSET)['e_x'], e_lin, atol=1e-15)
    # the weighted form of the corrected (14): e_a = −K_P⁻¹ (Aᵀ)⁺_{K_P⁻¹} Aᵀ K_P Δq_a
    W = np.linalg.inv(K)
    Ap_W = np.linalg.inv(W) @ A @ np.linalg.inv(A.T @ np.linalg.inv(W) @ A)
    np.testing.assert_allclose(-np.linalg.inv(K) @ Ap_W @ A.T @ K @ OFFSET, e_lin, atol=1e-15)


def test_base_geometry_error_acts_like_an_offset(model, p):
    """S10: B_3 moved by (+0.5, −0.3) mm; rest torque (−0.00362, −0.00439, 0.00101) vs −k_p N δ."""
    plant = model.with_base_offsets([[0, 0], [0, 0], [0.5e-3, -0.3e-3]]).vector()
    lin = an.linear_rest_prestress(p, V1, [10.0] * 3, np.zeros(3), plant)
    np.testing.assert_allclose(lin['c'], [-0.00358, -0.00433, 0.00097], atol=1e-5)
    exact = an.rest_equilibrium(p, V1, [10.0] * 3, np.zeros(3), plant)
    np.testing.assert_allclose(exact['c'], [-0.00362, -0.00439, 0.00101], atol=1e-5)
    assert np.linalg.norm(exact['c'] - lin['c']) / np.linalg.norm(lin['c']) < 0.03
