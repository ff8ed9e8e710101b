"""Control laws of chapter Secs. 3–4 (the kernel and the AF projectors): identities that hold at any state."""

import numpy as np
import pytest

from robust_control_ros.ra_pkm import analysis as an
from robust_control_ros.ra_pkm import dynamics as dyn
from robust_control_ros.ra_pkm import estimation as est
from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm import laws

KP, KD = np.full(3, 10.0), np.full(3, 0.4)
KP_CTC, KD_CTC = np.full(3, 900.0), np.full(3, 60.0)


def _torque(p, mode, meas, q_hat, qd_hat, desired, kp=KP, kd=KD, command_form=False, use_svd=False, pair=0,
            prestress=0.0):
    _, A = kin.ee_maps(p, q_hat)
    c = np.empty(3)
    diag = np.empty(laws.N_DIAG)
    status = laws.control_torque_into(p, laws.MODES.index(mode), np.asarray(kp, float), np.asarray(kd, float),
                                      command_form, use_svd, pair, meas[:3].copy(), meas[3:].copy(), q_hat, qd_hat, A,
                                      *desired, prestress, c, diag)
    return status, c, diag


def _desired(p, x, xd, xdd):
    q, qd, qdd = np.empty(6), np.empty(6), np.empty(6)
    est.desired_motion_into(p, np.concatenate((x, xd, xdd)), q, qd, qdd, np.empty((6, 2)), np.empty((3, 2)))
    return q, qd, qdd


def test_all_model_based_laws_give_the_minimum_norm_inverse_dynamics_without_error(p, states):
    for x, xd, xdd, q, qd, qdd in states[:30]:
        desired = (q, qd, qdd)
        meas = np.concatenate((q[:3], qd[:3]))
        c_ref = dyn.inverse_dynamics_redundant(p, q, qd, qdd)
        for mode, kp, kd in (('apd', KP, KD), ('ctc', KP_CTC, KD_CTC), ('ctc_minimal', KP_CTC, KD_CTC)):
            status, c, _ = _torque(p, mode, meas, q, qd, desired, kp, kd, pair=2)
            assert status == laws.OK
            np.testing.assert_allclose(c, c_ref, atol=1e-12 * max(1.0, np.max(np.abs(c_ref))))


def test_apd_feedback_is_the_antagonism_filtered_pd(p, states):
    """(Ãᵀ)⁺N_J(−K̃_P e − K̃_D ė) = R_{Aᵀ}(−K̃_P ẽ_a − K̃_D ẽ̇_a) (APD = minimum-norm feedforward + AF-filtered PD, to
    1e-15)."""
    rng = np.random.default_rng(2)
    for *_, q, qd, _ in states[:50]:
        ea, ead = rng.normal(scale=1e-2, size=3), rng.normal(scale=0.1, size=3)
        kp, kd = rng.uniform(1, 30, 3), rng.uniform(0.1, 1, 3)
        N = dyn.null_projector(kin.constraint_jacobian(p, q))
        fb = np.concatenate((-kp * ea - kd * ead, np.zeros(3)))
        lhs = dyn.pinv_explicit(N[:3]) @ N @ fb
        _, A = kin.ee_maps(p, q)
        np.testing.assert_allclose(lhs, an.af_projector(A) @ fb[:3], atol=1e-14)


def test_af_force_and_corrected_command_forms_are_identical(p, states):
    rng = np.random.default_rng(3)
    for x, xd, xdd, q, qd, qdd in states[:50]:
        meas = np.concatenate((q[:3] + rng.normal(scale=3e-3, size=3), qd[:3] + rng.normal(scale=0.05, size=3)))
        for kp, kd in ((KP, KD), (np.array([10.0, 20.0, 5.0]), np.array([0.4, 0.8, 0.2]))):
            desired = _desired(p, x + 1e-3, xd, xdd)
            _, c_force, _ = _torque(p, 'pd_af', meas, q, qd, desired, kp, kd)
            _, c_cmd, diag = _torque(p, 'pd_af', meas, q, qd, desired, kp, kd, command_form=True)
            np.testing.assert_allclose(c_cmd, c_force, atol=1e-14)
            assert abs(kin.null_direction(p, q) @ c_force) < 1e-14
            # the drive's own PD on the commands reproduces the torque
            q_cmd, qd_cmd = diag[laws.D_QD_EFF:laws.D_QD_EFF + 3], diag[laws.D_QDD_EFF:laws.D_QDD_EFF + 3]
            np.testing.assert_allclose(-kp * (meas[:3] - q_cmd) - kd * (meas[3:] - qd_cmd), c_force, atol=1e-14)


def test_antagonism_filter_eq_17_at_v1_with_unequal_gains(p):
    """K_P = diag(10, 20, 5), ẽ_a = (4, 3, −2) mrad at V1."""
    q = kin.inverse_kinematics(p, [0.0, -0.14])
    _, A = kin.ee_maps(p, q)
    eta = kin.null_direction(p, q)
    kp = np.array([10.0, 20.0, 5.0])
    e = np.array([4e-3, 3e-3, -2e-3])
    c_pd = -kp * e
    c_lit = -kp * (an.literal_af_projector(A, kp) @ e)
    c_cor = -kp * (an.af_command_projector(A, kp) @ e)
    assert eta @ c_pd == pytest.approx(-7.239e-2, abs=1e-5)
    assert eta @ c_lit == pytest.approx(-6.19e-3, abs=1e-5)
    assert abs(eta @ c_cor) < 1e-16
    for c in (c_pd, c_lit, c_cor):
        np.testing.assert_allclose(A.T @ c, [0.023992, 0.066939], atol=1e-6)
    np.testing.assert_allclose(c_cor, [0.005437, -0.005017, -0.002334], atol=1e-6)
    # equal gains: literal and corrected coincide; the corrected one is (17) with the K_P²-weighted inverse
    equal = np.full(3, 10.0)
    np.testing.assert_allclose(an.literal_af_projector(A, equal), an.af_command_projector(A, equal), atol=1e-14)
    M = A.T * kp
    Wi = np.diag(1 / kp ** 2)
    weighted = Wi @ M.T @ np.linalg.inv(M @ Wi @ M.T) @ M
    np.testing.assert_allclose(weighted, an.af_command_projector(A, kp), atol=1e-14)
    Rk = an.af_command_projector(A, kp)
    assert np.max(np.abs(Rk - Rk.T)) > 0.1       # not symmetric ((17) with the K_P²-weighted pseudoinverse)


def test_af_projector_properties(p, states):
    for *_, q, _, _ in states[:50]:
        _, A = kin.ee_maps(p, q)
        R = an.af_projector(A)
        eta = kin.null_direction(p, q)
        np.testing.assert_allclose(A.T @ R, A.T, atol=1e-12)
        np.testing.assert_allclose(R, np.eye(3) - np.outer(eta, eta), atol=1e-13)


def _plant_acceleration(p, x, xd, c):
    q = kin.inverse_kinematics(p, x)
    F, _ = kin.ee_maps(p, q)
    qd = F @ xd
    ok, ax, ay = dyn.ee_acceleration(p, x, xd, c)
    assert ok
    return q, qd, F @ np.array([ax, ay]) + kin.acceleration_bias(p, q, qd)


def test_closed_loops_on_the_exact_model(p, states):
    """CTC: N_J(q̈ − v) = 0 with v = q̈^d − K_D ė − K_P e (chapter (32)); APD: N_J(Gë + Cė + K̃_D ė + K̃_P e) = 0."""
    for x, xd, xdd, q, qd, qdd in states[:40]:
        desired = _desired(p, x + np.array([2e-3, -1e-3]), xd + 0.05, xdd)
        qdes, qddes, qdddes = desired
        meas = np.concatenate((q[:3], qd[:3]))
        e = np.zeros(6)
        ed = np.zeros(6)
        e[:3] = [kin.wrap_angle(a) for a in q[:3] - qdes[:3]]
        ed[:3] = qd[:3] - qddes[:3]
        N = dyn.null_projector(kin.constraint_jacobian(p, q))
        _, c, _ = _torque(p, 'ctc', meas, q, qd, desired, KP_CTC, KD_CTC)
        _, _, qdd_plant = _plant_acceleration(p, x, xd, c)
        v = qdddes - np.concatenate((KD_CTC, np.zeros(3))) * ed - np.concatenate((KP_CTC, np.zeros(3))) * e
        assert np.max(np.abs(N @ (qdd_plant - v))) < 1e-10 * np.max(np.abs(v))
        _, c, _ = _torque(p, 'apd', meas, q, qd, desired)
        _, _, qdd_plant = _plant_acceleration(p, x, xd, c)
        G, C = dyn.mass_matrix(p, q), dyn.coriolis(p, q, qd)
        ee = np.concatenate(([kin.wrap_angle(a) for a in q[:3] - qdes[:3]], q[3:] - qdes[3:]))
        eed = qd - qddes
        r = N @ (G @ (qdd_plant - qdddes) + C @ eed + np.concatenate((KD * eed[:3], np.zeros(3)))
                 + np.concatenate((KP * ee[:3], np.zeros(3))))
        assert np.max(np.abs(r)) < 1e-10 * np.max(np.abs(G @ qdd_plant))


def test_prestress_adds_mu_eta(p, states):
    for x, xd, xdd, q, qd, qdd in states[:20]:
        meas = np.concatenate((q[:3], qd[:3]))
        _, c0, _ = _torque(p, 'ctc', meas, q, qd, (q, qd, qdd), KP_CTC, KD_CTC)
        _, c1, _ = _torque(p, 'ctc', meas, q, qd, (q, qd, qdd), KP_CTC, KD_CTC, prestress=0.2)
        np.testing.assert_allclose(c1 - c0, 0.2 * kin.null_direction(p, q), atol=1e-14)
        _, cpd, _ = _torque(p, 'pd', meas, q, qd, (q, qd, qdd), prestress=0.2)
        np.testing.assert_array_equal(cpd, 0.0)          # PD is decentralised: no model, no prestress


def _singular_configuration(p):
    """The EE position on the path where cross(d_1, d_2) = 0 (pair (1,2) singular), found by bisection."""
    from robust_control_ros.ra_pkm.trajectory import TriangleReference
    ref = TriangleReference()
    lo, hi = 1.50, 1.53
    f = lambda t: kin.pair_cross(p, kin.inverse_kinematics(p, ref(t)[:2]))[0]
    assert f(lo) * f(hi) < 0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(lo) * f(mid) > 0 else (lo, mid)
    return ref(lo)[:2]


def test_minimal_coordinates_are_singular_where_the_distal_links_are_parallel(p):
    x = _singular_configuration(p)
    q = kin.inverse_kinematics(p, x)
    F, _ = kin.ee_maps(p, q)
    qd = F @ np.array([0.1, 0.05])
    meas = np.concatenate((q[:3], qd[:3]))
    desired = (q, qd, np.zeros(6))
    status, c, diag = _torque(p, 'ctc_minimal', meas, q, qd, desired, KP_CTC, KD_CTC, pair=0)
    assert status == laws.SINGULAR and diag[laws.D_COND_J1] > 1e12
    status, c, _ = _torque(p, 'ctc_minimal', meas, q, qd, desired, KP_CTC, KD_CTC, pair=1)   # another pair works
    assert status == laws.OK and np.all(np.isfinite(c))
    status, c, _ = _torque(p, 'ctc', meas, q, qd, desired, KP_CTC, KD_CTC)                   # redundant: regular
    assert status == laws.OK and np.all(np.isfinite(c))
