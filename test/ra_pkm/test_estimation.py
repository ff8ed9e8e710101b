"""Configuration estimate from the three measured angles and the desired joint motion."""
import numpy as np
import pytest

from robust_control_ros.ra_pkm import estimation as est
from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm.params import load_mechanism_params


def test_exact_angles_give_the_true_configuration(p, states):
    for x, xd, _, q, qd, _ in states[:50]:
        r = est.estimate(p, q[:3], qd[:3], x + np.array([3e-3, -2e-3]), iterations=10)
        assert r['status'] == est.OK
        np.testing.assert_allclose(r['x'], x, rtol=0, atol=1e-14)
        np.testing.assert_allclose(r['q'], q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(r['qd'], qd, rtol=0, atol=1e-12 * max(1.0, np.max(np.abs(qd))))
        assert r['residual'] < 1e-12


def test_offsets_move_the_estimate_by_A_pinv_times_the_offset(p, states):
    """x̂ − x = A_x⁺ Δq_a to first order; q̂ is consistent (h(q̂) = 0, J q̂̇ = 0)."""
    dq = np.array([4e-4, 3e-4, -2e-4])
    for x, xd, _, q, qd, _ in states[:50]:
        r = est.estimate(p, q[:3] + dq, qd[:3], x)
        _, A = kin.ee_maps(p, q)
        first_order = np.linalg.pinv(A) @ dq
        assert np.linalg.norm(r['x'] - x - first_order) < 0.05 * np.linalg.norm(first_order)
        np.testing.assert_allclose(kin.loop_constraints(p, r['q']), 0, atol=1e-15)
        np.testing.assert_allclose(kin.constraint_jacobian(p, r['q']) @ r['qd'], 0, atol=1e-12)
        _, Ah = kin.ee_maps(p, r['q'])
        np.testing.assert_allclose(r['xd'], np.linalg.lstsq(Ah, qd[:3], rcond=None)[0], atol=1e-12)


def test_three_steps_from_five_centimetres_and_early_stop(p):
    q = kin.inverse_kinematics(p, [0, 0])
    r = est.estimate(p, q[:3], np.zeros(3), [0.05, 0.0], iterations=3)
    assert r['steps'] == 3 and np.linalg.norm(r['x']) < 1e-5
    r = est.estimate(p, q[:3], np.zeros(3), [0.05, 0.0], iterations=20)
    assert r['steps'] < 20 and np.linalg.norm(r['x']) < 1e-15


def test_a_flipped_working_mode_leaves_a_large_residual(p):
    """Angles of a limb in the other elbow branch cannot be reconciled with the model's working mode."""
    flipped = load_mechanism_params(overrides={'working_mode': [-1, 1, 1]}).vector()
    x = np.array([0.02, 0.01])
    q_flip = kin.inverse_kinematics(flipped, x)
    r = est.estimate(p, q_flip[:3], np.zeros(3), x, iterations=10)
    assert r['residual'] > 0.3
    assert est.estimate(p, kin.inverse_kinematics(p, x)[:3], np.zeros(3), x)['residual'] < 1e-12


def test_unreachable_warm_start_is_reported(p):
    q = kin.inverse_kinematics(p, [0, 0])
    assert est.estimate(p, q[:3], np.zeros(3), [0.0, -0.5])['status'] == est.OUT_OF_REACH


def test_desired_motion(p, states):
    for x, xd, xdd, q, qd, qdd in states[:30]:
        out = [np.empty(6) for _ in range(3)]
        F, A = np.empty((6, 2)), np.empty((3, 2))
        s = est.desired_motion_into(p, np.concatenate((x, xd, xdd)), *out, F, A)
        assert s == pytest.approx(np.min(np.abs(np.sin(q[3:]))))
        for got, want in zip(out, (q, qd, qdd)):
            np.testing.assert_allclose(got, want, atol=1e-12)
    assert est.desired_motion_into(p, np.array([0, -0.5, 0, 0, 0, 0.0]), *[np.empty(6)] * 3, np.empty((6, 2)),
                                   np.empty((3, 2))) < 0
