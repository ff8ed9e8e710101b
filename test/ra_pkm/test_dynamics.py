"""Dynamics (chapter (2), (6)–(11), (21)–(27)): tree-system model, minimal and redundant coordinates, the
pseudoinverse (27), the plant's EE-coordinate ODE (tolerances that hold on every workspace configuration)."""
import math

import numpy as np
import pytest

from robust_control_ros.ra_pkm import dynamics as dyn
from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm.params import load_mechanism_params
from robust_control_ros.ra_pkm.trajectory import TriangleReference


def _Q_model(p, q, qd):
    return dyn.generalized_forces(p, q, qd)


def test_tree_model_eq_2_limb_block_and_ee_mass(p):
    q = kin.inverse_kinematics(p, [0, 0])
    assert math.degrees(q[3]) == pytest.approx(109.4712, abs=1e-4)
    G = dyn.mass_matrix(p, q)
    np.testing.assert_allclose(G[np.ix_([0, 3], [0, 3])], [[3.57333e-3, 4.4667e-4], [4.4667e-4, 8.9333e-4]],
                               rtol=1e-4)
    np.testing.assert_allclose(dyn.ee_mass_matrix(p, q), 0.175875 * np.eye(2), atol=1e-12)


@pytest.fixture(scope='module')
def loaded(model):
    """The mechanism with every option of ``config/ra_pkm/params.yaml`` switched on (EE mass, rotor inertia, friction,
    gravity)."""
    return load_mechanism_params(overrides={'m_E': 0.05, 'J_m': 3.35e-6, 'viscous': [0.01, 0.02, 0.03],
                                            'coulomb': [0.002, 0.001, 0.003], 'gravity': [1.0, -9.81]}).vector()


def _potential(p, q):
    """V = −Σ m g·r_COM, written from the link positions (independent of generalized_forces)."""
    g = np.array([p[26], p[27]])
    base = np.reshape(p[:6], (3, 2))
    V = 0.0
    for i in range(3):
        e1 = np.array([math.cos(q[i]), math.sin(q[i])])
        e2 = np.array([math.cos(q[i] + q[i + 3]), math.sin(q[i] + q[i + 3])])
        V -= p[8] * g @ (base[i] + 0.1 * e1) + p[9] * g @ (base[i] + 0.2 * e1 + 0.1 * e2)
        if i == 1:
            V -= p[14] * g @ (base[i] + 0.2 * e1 + 0.2 * e2)
    return V


def test_coriolis_matches_lagrange_equations_and_gravity_is_the_gradient_of_V(loaded, states):
    """C q̇ = Ġq̇ − ½ ∂(q̇ᵀGq̇)/∂q, Ġ − 2C skew, Q_gravity = ∂V/∂q (central differences)."""
    p = loaded
    h = 1e-6
    for *_, q, qd, _ in states[:40]:
        Gdot = (dyn.mass_matrix(p, q + h * qd) - dyn.mass_matrix(p, q - h * qd)) / (2 * h)
        dT = np.array([(qd @ dyn.mass_matrix(p, q + h * e) @ qd - qd @ dyn.mass_matrix(p, q - h * e) @ qd) / (2 * h)
                       for e in np.eye(6)])
        C = dyn.coriolis(p, q, qd)
        np.testing.assert_allclose(C @ qd, Gdot @ qd - 0.5 * dT, atol=1e-9)
        S = Gdot - 2 * C
        np.testing.assert_allclose(S, -S.T, atol=1e-9)
        grad = np.array([(_potential(p, q + h * e) - _potential(p, q - h * e)) / (2 * h) for e in np.eye(6)])
        friction = np.zeros(6)
        friction[:3] = np.array([0.01, 0.02, 0.03]) * qd[:3] + np.array([0.002, 0.001, 0.003]) * np.tanh(qd[:3] / 0.05)
        np.testing.assert_allclose(_Q_model(p, q, qd), grad + friction, atol=1e-9)


def _dae_acceleration(p, q, qd, c):
    """[G Jᵀ; J 0][q̈; λ] = [S_aᵀc − Cq̇ − Q; −J̇q̇] (chapter (2) at acceleration level), solved directly."""
    G, C, Q = dyn.mass_matrix(p, q), dyn.coriolis(p, q, qd), dyn.generalized_forces(p, q, qd)
    J = kin.constraint_jacobian(p, q)
    K = np.block([[G, J.T], [J, np.zeros((4, 4))]])
    u = np.zeros(6)
    u[:3] = c
    return np.linalg.solve(K, np.concatenate((u - C @ qd - Q, -kin.convective(p, q, qd))))[:6]


@pytest.mark.parametrize('which', ['default', 'loaded'])
def test_ee_ode_equals_the_dae(which, p, loaded, states):
    pv = p if which == 'default' else loaded
    rng = np.random.default_rng(1)
    for x, xd, *_ in states[:40]:
        q = kin.inverse_kinematics(pv, x)
        F, _ = kin.ee_maps(pv, q)
        qd = F @ xd
        c = rng.uniform(-0.05, 0.05, 3)
        ok, ax, ay = dyn.ee_acceleration(pv, x, xd, c)
        assert ok
        qdd = F @ np.array([ax, ay]) + kin.acceleration_bias(pv, q, qd)
        ref = _dae_acceleration(pv, q, qd, c)
        np.testing.assert_allclose(qdd, ref, rtol=1e-10, atol=1e-10 * np.max(np.abs(ref)))


def test_null_projector_properties(p, states):
    for *_, q, qd, _ in states:
        J = kin.constraint_jacobian(p, q)
        N = dyn.null_projector(J)
        np.testing.assert_allclose(N, N.T, atol=1e-14)
        np.testing.assert_allclose(N @ N, N, atol=1e-13)
        np.testing.assert_allclose(J @ N, 0, atol=1e-14)
        assert np.count_nonzero(np.linalg.svd(N, compute_uv=False) > 1e-9) == 2    # σ > 1e-9, not matrix_rank
        F, _ = kin.ee_maps(p, q)
        np.testing.assert_allclose(N, F @ np.linalg.solve(F.T @ F, F.T), atol=1e-12)
        np.testing.assert_allclose(N @ qd, qd, atol=1e-13)


def test_null_projector_at_the_centre(p):
    N = dyn.null_projector(kin.constraint_jacobian(p, kin.inverse_kinematics(p, [0, 0])))
    np.testing.assert_allclose(np.diag(N), [2 / 7] * 3 + [8 / 21] * 3, atol=1e-12)
    assert N[0, 1] == pytest.approx(-1 / 7, abs=1e-12)


def test_null_projector_rate_against_central_differences(p, states):
    """Ṅ_J = −(J⁺J̇N_J) − (J⁺J̇N_J)ᵀ (chapter Sec. 4.3 with J for the printed B), step 1e-6 along q̇, relative error <
    1e-7."""
    for *_, q, qd, _ in states[:40]:
        for v in (qd, qd + np.array([0.3, -0.2, 0.1, 0.5, -0.4, 0.2])):       # consistent and inconsistent
            h = 1e-6
            fd = (dyn.null_projector(kin.constraint_jacobian(p, q + h * v))
                  - dyn.null_projector(kin.constraint_jacobian(p, q - h * v))) / (2 * h)
            Nd = dyn.null_projector_rate(p, q, v)
            assert np.max(np.abs(Nd - fd)) < 1e-7 * np.max(np.abs(Nd))
        J = kin.constraint_jacobian(p, q)
        np.testing.assert_allclose(dyn.null_projector_rate(p, q, qd) @ qd,
                                   -np.linalg.pinv(J) @ kin.convective(p, q, qd), atol=1e-10)


def test_projected_control_matrix(p, states):
    for *_, q, qd, _ in states:
        At = dyn.projected_control_matrix(p, q)
        np.testing.assert_allclose(At @ qd, qd[:3], atol=1e-12)
        F, A = kin.ee_maps(p, q)
        np.testing.assert_allclose(At, A @ np.linalg.solve(F.T @ F, F.T), atol=1e-12)
        Fp, Ap, _ = dyn.minimal_velocity_map(p, q, (0, 2))
        np.testing.assert_allclose(At, Ap @ np.linalg.solve(Fp.T @ Fp, Fp.T), atol=1e-10)
        np.testing.assert_allclose(At.T @ kin.null_direction(p, q), 0, atol=1e-13)
        assert np.count_nonzero(np.linalg.svd(At, compute_uv=False) > 1e-9) == 2


def _rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


def test_explicit_pseudoinverse_27(p, states):
    """(27) vs rank-2 truncated SVD and the pair-free closed form A_x(A_xᵀA_x)⁻¹F_xᵀ."""
    all_pairs_checked = 0
    for *_, q, _, _ in states:
        At = dyn.projected_control_matrix(p, q)
        ref = dyn.pinv_truncated(At)
        F, A = kin.ee_maps(p, q)
        np.testing.assert_allclose(ref, A @ np.linalg.solve(A.T @ A, F.T), atol=1e-12 * np.max(np.abs(ref)))
        assert _rel(dyn.pinv_explicit(At), ref) < 1e-13
        G = At @ At.T
        dets = [G[i, i] * G[j, j] - G[i, j] ** 2 for i, j in dyn.PAIRS]
        if min(dets) > 1e-3:
            all_pairs_checked += 1
            for pair in range(3):
                assert _rel(dyn.pinv_explicit(At, pair), ref) < 1e-12
        P = dyn.pinv_explicit(At)
        np.testing.assert_allclose(At.T @ P, dyn.null_projector(kin.constraint_jacobian(p, q)), atol=1e-12)
        R = np.eye(3) - np.outer(*[kin.null_direction(p, q)] * 2)
        np.testing.assert_allclose(P @ At.T, R, atol=1e-12)
        out = np.empty((3, 6))
        dyn.pinv_truncated_into(np.ascontiguousarray(At), out)       # the kernel version used by pinv: svd
        np.testing.assert_allclose(out, ref, atol=1e-12 * np.max(np.abs(ref)))
    assert all_pairs_checked > 50


def test_max_det_pair_equals_min_B_and_bounds_B(p, states):
    """The max-area pair is the min-‖B‖∞ pair and has |B| ≤ 1."""
    for *_, q, _, _ in states:
        At = dyn.projected_control_matrix(p, q)
        best, det = dyn.select_pair(np.ascontiguousarray(At))
        norms = []
        for n, (i, j) in enumerate(dyn.PAIRS):
            A1 = At[[i, j]]
            B = np.linalg.solve(A1 @ A1.T, A1) @ At[dyn.PAIR_REST[n]]
            norms.append(np.max(np.abs(B)))
        assert int(np.argmin(norms)) == best
        assert norms[best] <= 1 + 1e-12


def test_chapter_pair_rule_picks_a_near_singular_pair_on_the_path(p):
    """The chapter's rule min ‖Ã_1‖∞ reaches det(Ã_1Ã_1ᵀ) ~ 1e-9 near t = 2.276 s; max det never drops below 0.05."""
    ref = TriangleReference()
    literal, chosen = [], []
    for t in np.arange(1.0, 6.0, 1e-3):
        At = dyn.projected_control_matrix(p, kin.inverse_kinematics(p, ref(t)[:2]))
        G = At @ At.T
        dets = [G[i, i] * G[j, j] - G[i, j] ** 2 for i, j in dyn.PAIRS]
        inf_norms = [np.max(np.sum(np.abs(At[[i, j]]), axis=1)) for i, j in dyn.PAIRS]
        literal.append(dets[int(np.argmin(inf_norms))])
        chosen.append(dyn.select_pair(np.ascontiguousarray(At))[1])
    assert min(literal) < 1e-6 and min(chosen) > 0.05


def test_redundant_inverse_dynamics_eq_25_check_value_and_equals_eq_11(p, states):
    x, xd, xdd = np.array([0.03, -0.02]), np.array([0.2, -0.1]), np.array([0.3, 0.4])
    q = kin.inverse_kinematics(p, x)
    np.testing.assert_allclose(q, [-0.50533193, 1.56824682, -2.33871114, 1.79755295, 2.12329804, 1.77380107],
                               atol=1e-8)
    F, _ = kin.ee_maps(p, q)
    qd = F @ xd
    qdd = F @ xdd + kin.acceleration_bias(p, q, qd)
    np.testing.assert_allclose(dyn.inverse_dynamics_redundant(p, q, qd, qdd), [0.01092891, -0.01128184, -0.00052721],
                               atol=1e-8)
    np.testing.assert_allclose(kin.null_direction(p, q), [0.63967846, 0.59704498, 0.48409582], atol=1e-8)
    for *_, q, qd, qdd in states:
        c25 = dyn.inverse_dynamics_redundant(p, q, qd, qdd)
        c11 = dyn.inverse_dynamics_minimal(p, q, qd, qdd)
        np.testing.assert_allclose(c25, c11, atol=1e-14 + 1e-12 * np.max(np.abs(c11)))
        # any valid minimal coordinates give the same minimum-norm torque (chapter (11))
        Fp, Ap, _ = dyn.minimal_velocity_map(p, q, (1, 2))
        b = Fp.T @ (dyn.mass_matrix(p, q) @ qdd + dyn.coriolis(p, q, qd) @ qd)
        np.testing.assert_allclose(Ap @ np.linalg.solve(Ap.T @ Ap, b), c11, atol=1e-12 * max(1, np.max(np.abs(c11))))


def test_weighted_inverse_dynamics_11(p, states):
    """c = (Aᵀ)⁺_W b + N_{Aᵀ,W} c⁰ is the W-closest torque to c⁰ with Aᵀc = b; N_{Aᵀ,W} = ηηᵀW/(ηᵀWη)."""
    W = np.diag([1.0, 2.5, 0.4]) + 0.1
    c0 = np.array([0.02, -0.01, 0.03])
    for *_, q, qd, qdd in states[:40]:
        F, A = kin.ee_maps(p, q)
        b = F.T @ (dyn.mass_matrix(p, q) @ qdd + dyn.coriolis(p, q, qd) @ qd)
        c = dyn.inverse_dynamics_minimal(p, q, qd, qdd, W=W, c0=c0)
        np.testing.assert_allclose(A.T @ c, b, atol=1e-12)
        eta = kin.null_direction(p, q)
        assert abs(eta @ W @ (c - c0)) < 1e-12          # KKT: W(c − c⁰) ∈ range(A)
        Wi = np.linalg.inv(W)
        N = np.eye(3) - Wi @ A @ np.linalg.solve(A.T @ Wi @ A, A.T)
        np.testing.assert_allclose(N, np.outer(eta, eta) @ W / (eta @ W @ eta), atol=1e-12)


def test_redundant_model_22_equals_23_and_ctc_lines_of_32(p, states):
    rng = np.random.default_rng(4)
    for *_, q, qd, qdd in states[:60]:
        J = kin.constraint_jacobian(p, q)
        N = dyn.null_projector(J)
        Nd = dyn.null_projector_rate(p, q, qd)
        G, C, Q = dyn.mass_matrix(p, q), dyn.coriolis(p, q, qd), dyn.generalized_forces(p, q, qd)
        Gt, Ct = N @ G @ N, N @ (C @ N + G @ Nd)
        np.testing.assert_allclose(N @ (G @ qdd + C @ qd + Q), Gt @ qdd + Ct @ qd + N @ Q, atol=1e-12)
        v = rng.normal(size=6)
        vc = N @ v - np.linalg.pinv(J) @ kin.convective(p, q, qd)
        line1 = Gt @ v + Ct @ qd + N @ Q
        np.testing.assert_allclose(line1, N @ (G @ vc + C @ qd + Q), atol=1e-12)
        line2 = N @ (G @ v + C @ qd + Q)
        assert np.max(np.abs(line2 - line1)) > 1e-6 * np.max(np.abs(line1))     # the two printed lines of (32) differ


def test_pinv_of_numpy_needs_a_cutoff(p):
    """With a sane cutoff (rcond = 1e-8) numpy's pinv agrees with (27); the third singular value of
    Ãᵀ is round-off (< 1e-14 relative), which numpy's default cutoff does not always drop."""
    ref = TriangleReference()
    worst = 0.0
    for t in np.arange(1.0, 6.0, 0.01):
        At = dyn.projected_control_matrix(p, kin.inverse_kinematics(p, ref(t)[:2]))
        s = np.linalg.svd(At, compute_uv=False)
        worst = max(worst, s[2] / s[0])
        assert _rel(np.linalg.pinv(At.T, rcond=1e-8), dyn.pinv_explicit(At)) < 1e-12
    assert worst < 1e-14
