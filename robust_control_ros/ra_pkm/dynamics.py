"""Dynamics of the RA-PKM (chapter Secs. 2.1, 2.3, 4.3): the tree-system model (chapter (2)), the minimal-coordinate
model (6)–(11), the redundant-coordinate model (21)–(25) with the explicit pseudoinverse (27), and the plant's equation
of motion in end-effector coordinates (the Voronets form (6) with q_2 = x).

Sign convention (chapter (2)): G q̈ + C q̇ + Q + Jᵀλ = S_aᵀ c, Q on the left, i.e. Q holds the *negatives* of the
applied forces (gravity +∂V/∂q, viscous friction +b q̇).

Pseudoinverse of Ãᵀ (6×3, rank 2): the normal-equation formula does not apply and ``numpy.linalg.pinv`` with
its default cutoff inverts the round-off third singular value in ~3 % of the path samples. The
controllers use the explicit formula (27) with the max-det pair (see :func:`select_pair`); the rank-2
truncated SVD is the reference (and a selectable alternative).
"""
import math

import numpy as np

from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm.jit import kernel
from robust_control_ros.ra_pkm.params import (P_COUL, P_COUL_V, P_GX, P_GY, P_I1, P_I2, P_JM, P_L1, P_L2, P_LC1,
                                              P_LC2, P_M1, P_M2, P_ME, P_VISC)

__all__ = ['PAIRS', 'PAIR_REST', 'mass_matrix_into', 'coriolis_into', 'generalized_forces_into', 'ee_acceleration',
           'null_projector_into', 'select_pair', 'pinv_explicit_into', 'pinv_truncated_into', 'mass_matrix', 'coriolis',
           'generalized_forces', 'null_projector', 'null_projector_rate', 'projected_control_matrix', 'pinv_explicit',
           'pinv_truncated', 'ee_mass_matrix', 'inverse_dynamics_minimal', 'inverse_dynamics_redundant',
           'minimal_velocity_map']

#: Actuator pairs (i, j) of the pair selection and of the minimal coordinates, with the remaining index k.
PAIRS = ((0, 1), (0, 2), (1, 2))
PAIR_REST = (2, 1, 0)


@kernel
def mass_matrix_into(p, q, G):
    """Fill the tree-system mass matrix G(q) (6×6), block diagonal with one 2×2 block per limb (chapter (2)).

    M11 = I1 + m1 lc1² + I2 + m2 (l1² + lc2² + 2 l1 lc2 cos θ) + J_m, M12 = I2 + m2 (lc2² + l1 lc2 cos θ),
    M22 = I2 + m2 lc2²; limb 2 carries the optional EE point mass m_E at distance l2 on its distal link.
    """
    l1 = p[P_L1]
    l2 = p[P_L2]
    m1 = p[P_M1]
    m2 = p[P_M2]
    lc1 = p[P_LC1]
    lc2 = p[P_LC2]
    I1 = p[P_I1]
    I2 = p[P_I2]
    mE = p[P_ME]
    for r in range(6):
        for c in range(6):
            G[r, c] = 0.0
    for i in range(3):
        ct = math.cos(q[i + 3])
        m11 = I1 + m1 * lc1 * lc1 + I2 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * ct) + p[P_JM]
        m12 = I2 + m2 * (lc2 * lc2 + l1 * lc2 * ct)
        m22 = I2 + m2 * lc2 * lc2
        if i == 1:
            m11 += mE * (l1 * l1 + l2 * l2 + 2.0 * l1 * l2 * ct)
            m12 += mE * (l2 * l2 + l1 * l2 * ct)
            m22 += mE * l2 * l2
        G[i, i] = m11
        G[i, i + 3] = m12
        G[i + 3, i] = m12
        G[i + 3, i + 3] = m22


@kernel
def coriolis_into(p, q, qd, C):
    """Fill C(q, q̇) (6×6) with Ġ − 2C skew-symmetric (chapter (2)).

    Per limb, h = m2 l1 lc2 sin θ (+ m_E l1 l2 sin θ on limb 2): C = [[−h θ̇, −h (q̇^i + θ̇)], [h q̇^i, 0]].
    """
    l1 = p[P_L1]
    h0 = p[P_M2] * l1 * p[P_LC2]
    for r in range(6):
        for c in range(6):
            C[r, c] = 0.0
    for i in range(3):
        st = math.sin(q[i + 3])
        h = h0 * st
        if i == 1:
            h += p[P_ME] * l1 * p[P_L2] * st
        C[i, i] = -h * qd[i + 3]
        C[i, i + 3] = -h * (qd[i] + qd[i + 3])
        C[i + 3, i] = h * qd[i]


@kernel
def generalized_forces_into(p, q, qd, Q):
    """Fill Q(q, q̇) (6) of chapter (2): friction on the actuated joints and optional in-plane gravity.

    Q^i = b_i q̇^i + f_c,i tanh(q̇^i / v_c) + ∂V/∂q^i. The smooth tanh keeps the fixed-step RK4 well defined;
    with the default frictionless, horizontal plant Q = 0.
    """
    l1 = p[P_L1]
    l2 = p[P_L2]
    gx = p[P_GX]
    gy = p[P_GY]
    for i in range(3):
        Q[i] = p[P_VISC + i] * qd[i] + p[P_COUL + i] * math.tanh(qd[i] / p[P_COUL_V])
        Q[i + 3] = 0.0
        if gx != 0.0 or gy != 0.0:
            phi = q[i]
            psi = q[i] + q[i + 3]
            gphi = -gx * math.sin(phi) + gy * math.cos(phi)   # g · e⊥(φ)
            gpsi = -gx * math.sin(psi) + gy * math.cos(psi)   # g · e⊥(ψ)
            m2 = p[P_M2]
            Q[i] -= p[P_M1] * p[P_LC1] * gphi + m2 * (l1 * gphi + p[P_LC2] * gpsi)
            Q[i + 3] -= m2 * p[P_LC2] * gpsi
            if i == 1:
                Q[i] -= p[P_ME] * (l1 * gphi + l2 * gpsi)
                Q[i + 3] -= p[P_ME] * l2 * gpsi


@kernel
def ee_acceleration(p, x, xd, c):
    """End-effector acceleration ẍ (2) of the plant under the torques ``c`` (3); the Voronets form (6) with q_2 = x.

    M_x ẍ = A_xᵀ c − F_xᵀ (G γ + C q̇ + Q), M_x = F_xᵀ G F_x, q̇ = F_x ẋ (Voronets form with q_2 = x): exact on
    the constraint manifold and free of pair singularities inside the workspace.

    Returns
    -------
    (bool, float, float)
        ``ok`` (False if ``x`` is out of reach or a limb is stretched/folded) and ẍ, m/s².
    """
    q = np.empty(6)
    if not kin.inverse_kinematics_into(p, x, q):
        return False, 0.0, 0.0
    F = np.empty((6, 2))
    A = np.empty((3, 2))
    if kin.ee_maps_into(p, q, F, A) < 1e-9:
        return False, 0.0, 0.0
    qd = np.empty(6)
    for a in range(6):
        qd[a] = F[a, 0] * xd[0] + F[a, 1] * xd[1]
    g = np.empty(6)
    kin.acceleration_bias_into(p, q, qd, F, g)
    G = np.empty((6, 6))
    C = np.empty((6, 6))
    Q = np.empty(6)
    mass_matrix_into(p, q, G)
    coriolis_into(p, q, qd, C)
    generalized_forces_into(p, q, qd, Q)
    w = np.empty(6)
    GF = np.zeros((6, 2))
    for a in range(6):
        s = Q[a]
        for b in range(6):
            s += G[a, b] * g[b] + C[a, b] * qd[b]
            GF[a, 0] += G[a, b] * F[b, 0]
            GF[a, 1] += G[a, b] * F[b, 1]
        w[a] = s
    m00 = 0.0
    m01 = 0.0
    m11 = 0.0
    r0 = 0.0
    r1 = 0.0
    for a in range(6):
        m00 += F[a, 0] * GF[a, 0]
        m01 += F[a, 0] * GF[a, 1]
        m11 += F[a, 1] * GF[a, 1]
        r0 -= F[a, 0] * w[a]
        r1 -= F[a, 1] * w[a]
    for i in range(3):
        r0 += A[i, 0] * c[i]
        r1 += A[i, 1] * c[i]
    det = m00 * m11 - m01 * m01
    return True, (m11 * r0 - m01 * r1) / det, (m00 * r1 - m01 * r0) / det


@kernel
def null_projector_into(J, N):
    """Fill N_J = I₆ − J⁺J (6×6), J⁺ = Jᵀ(JJᵀ)⁻¹: the orthogonal projector onto null(J), the tangent space
    of V (chapter Sec. 4.3, (21)). J must have full rank 4 (no c-space singularity)."""
    JJt = np.empty((4, 4))
    for r in range(4):
        for c in range(4):
            s = 0.0
            for a in range(6):
                s += J[r, a] * J[c, a]
            JJt[r, c] = s
    X = np.linalg.solve(JJt, np.ascontiguousarray(J))   # (JJᵀ)⁻¹ J, 4×6
    for r in range(6):
        for c in range(6):
            s = 0.0
            for a in range(4):
                s += J[a, r] * X[a, c]
            N[r, c] = (1.0 if r == c else 0.0) - s


@kernel
def select_pair(At):
    """Index into :data:`PAIRS` of the pair (i, j) that maximises det(Ã_1 Ã_1ᵀ), and that determinant.

    The chapter's rule (smallest ‖Ã_1‖_∞) picks the *most* singular pair in 77 % of the path samples of the
    reference triangle, so the package uses max det(Ã_1Ã_1ᵀ) instead; the chapter asks to monitor the rank of Ã_1Ã_1ᵀ.
    The max-det pair spans the largest area of the rows of Ã, so |B| ≤ 1 in (27); it selects
    exactly the same pair as min ‖B‖_∞. The pseudoinverse is unique, so switching pairs needs no hysteresis.
    """
    g00 = 0.0
    g11 = 0.0
    g22 = 0.0
    g01 = 0.0
    g02 = 0.0
    g12 = 0.0
    for c in range(6):
        g00 += At[0, c] * At[0, c]
        g11 += At[1, c] * At[1, c]
        g22 += At[2, c] * At[2, c]
        g01 += At[0, c] * At[1, c]
        g02 += At[0, c] * At[2, c]
        g12 += At[1, c] * At[2, c]
    d01 = g00 * g11 - g01 * g01
    d02 = g00 * g22 - g02 * g02
    d12 = g11 * g22 - g12 * g12
    if d01 >= d02 and d01 >= d12:
        return 0, d01
    if d02 >= d12:
        return 1, d02
    return 2, d12


@kernel
def pinv_explicit_into(At, pair, out):
    """Fill (Ãᵀ)⁺ (3×6) by the explicit formula (27) with Ã_1 = rows ``PAIRS[pair]`` of Ã, Ã_2 = the other row.

    (Ã_1ᵀ)⁺ = (Ã_1Ã_1ᵀ)⁻¹Ã_1, B = (Ã_1ᵀ)⁺Ã_2ᵀ, S = (1 + BᵀB)⁻¹Bᵀ(Ã_1ᵀ)⁺; rows i, j = (Ã_1ᵀ)⁺(I − Ã_2ᵀS) =
    (Ã_1ᵀ)⁺ − B S, row k = S, put back in actuator order. Exact when rank Ã = 2 and Ã_1 has full rank (proof:
    Ãᵀ = Ã_1ᵀ(I, B), then Woodbury; chapter (27)); the error grows like 1/det(Ã_1Ã_1ᵀ) near that pair's
    singularity, hence :func:`select_pair`.
    """
    i = 0
    j = 1
    k = 2
    if pair == 1:
        j = 2
        k = 1
    elif pair == 2:
        i = 1
        j = 2
        k = 0
    m00 = 0.0
    m01 = 0.0
    m11 = 0.0
    for c in range(6):
        m00 += At[i, c] * At[i, c]
        m01 += At[i, c] * At[j, c]
        m11 += At[j, c] * At[j, c]
    det = m00 * m11 - m01 * m01
    P0 = np.empty(6)
    P1 = np.empty(6)
    for c in range(6):
        P0[c] = (m11 * At[i, c] - m01 * At[j, c]) / det
        P1[c] = (m00 * At[j, c] - m01 * At[i, c]) / det
    b0 = 0.0
    b1 = 0.0
    for c in range(6):
        b0 += P0[c] * At[k, c]
        b1 += P1[c] * At[k, c]
    den = 1.0 + b0 * b0 + b1 * b1
    for c in range(6):
        s = (b0 * P0[c] + b1 * P1[c]) / den
        out[k, c] = s
        out[i, c] = P0[c] - b0 * s
        out[j, c] = P1[c] - b1 * s


@kernel
def pinv_truncated_into(At, out):
    """Fill (Ãᵀ)⁺ (3×6) from the SVD of Ãᵀ keeping exactly its two largest singular values (rank δ = 2, chapter Sec.
    4.3)."""
    U, s, Vt = np.linalg.svd(np.ascontiguousarray(At.T), full_matrices=False)
    for r in range(3):
        for c in range(6):
            out[r, c] = Vt[0, r] * U[c, 0] / s[0] + Vt[1, r] * U[c, 1] / s[1]


# --------------------------------------------------------------------------- array-returning versions
def mass_matrix(p, q):
    """G(q) (6×6), kg·m²."""
    G = np.empty((6, 6))
    mass_matrix_into(p, np.asarray(q, float), G)
    return G


def coriolis(p, q, qd):
    """C(q, q̇) (6×6), kg·m²/s."""
    C = np.empty((6, 6))
    coriolis_into(p, np.asarray(q, float), np.asarray(qd, float), C)
    return C


def generalized_forces(p, q, qd):
    """Q(q, q̇) (6), N·m (negatives of the applied forces, chapter (2))."""
    Q = np.empty(6)
    generalized_forces_into(p, np.asarray(q, float), np.asarray(qd, float), Q)
    return Q


def null_projector(J):
    """N_J (6×6) for a full-rank constraint Jacobian J (4×6)."""
    N = np.empty((6, 6))
    null_projector_into(np.ascontiguousarray(J, dtype=float), N)
    return N


def null_projector_rate(p, q, qd):
    """Ṅ_J = −(J⁺J̇N_J) − (J⁺J̇N_J)ᵀ (chapter Sec. 4.3, used in (24); the chapter prints B for J, a typo), valid for any
    q̇."""
    J = kin.constraint_jacobian(p, q)
    Jd = kin.constraint_jacobian_rate(p, q, qd)
    Jp = J.T @ np.linalg.inv(J @ J.T)
    X = Jp @ Jd @ null_projector(J)
    return -X - X.T


def projected_control_matrix(p, q):
    """Ã = S_a N_J (3×6), the actuator rows of N_J at ``q`` (chapter (21)); q̇_a = Ã q̇ for consistent q̇."""
    return null_projector(kin.constraint_jacobian(p, q))[:3]


def pinv_explicit(At, pair=None):
    """(Ãᵀ)⁺ (3×6) by (27); ``pair`` an index into :data:`PAIRS` (default: the max-det pair)."""
    At = np.ascontiguousarray(At, dtype=float)
    if pair is None:
        pair = select_pair(At)[0]
    out = np.empty((3, 6))
    pinv_explicit_into(At, int(pair), out)
    return out


def pinv_truncated(At, rank=2):
    """(Ãᵀ)⁺ (3×6) from the SVD of Ãᵀ with all but the ``rank`` largest singular values dropped (reference)."""
    U, s, Vt = np.linalg.svd(np.asarray(At, float).T, full_matrices=False)
    return (Vt[:rank].T / s[:rank]) @ U[:, :rank].T


def ee_mass_matrix(p, q):
    """M_x = F_xᵀ G F_x (2×2), the effective EE mass (0.175875·I₂ kg at x = 0 with the default parameters)."""
    F, _ = kin.ee_maps(p, q)
    return F.T @ mass_matrix(p, q) @ F


def inverse_dynamics_minimal(p, q, qd, qdd, W=None, c0=None):
    """Torques of chapter (11) with EE coordinates as q_2: c = (Aᵀ)⁺_W b + N_{Aᵀ,W} c⁰, b = F_xᵀ(Gq̈ + Cq̇ + Q).

    Parameters
    ----------
    p : ndarray
        Parameter vector.
    q, qd, qdd : array_like (6)
        A consistent motion on V (rad, rad/s, rad/s²).
    W : ndarray (3×3), optional
        Symmetric positive definite weight (default I: the minimum-norm torque, free of antagonism).
    c0 : array_like (3), optional
        Desired prestress torque, N·m (default 0).

    Returns
    -------
    ndarray (3)
        N·m. It is the torque among all with Aᵀc = b that is closest to c⁰ in the W-norm (chapter (11)); the
        choice of q_2 does not change it.
    """
    F, A = kin.ee_maps(p, q)
    b = F.T @ (mass_matrix(p, q) @ qdd + coriolis(p, q, qd) @ qd + generalized_forces(p, q, qd))
    Wi = np.eye(3) if W is None else np.linalg.inv(W)
    Ap = Wi @ A @ np.linalg.inv(A.T @ Wi @ A)
    c = Ap @ b
    if c0 is not None:
        c = c + (np.eye(3) - Ap @ A.T) @ np.asarray(c0, float)
    return c


def inverse_dynamics_redundant(p, q, qd, qdd, pair=None):
    """Torques of chapter (25), c = (Ãᵀ)⁺ N_J (Gq̈ + Cq̇ + Q), with (27) and the max-det pair (or ``pair``)."""
    J = kin.constraint_jacobian(p, q)
    N = null_projector(J)
    tau = N @ (mass_matrix(p, q) @ qdd + coriolis(p, q, qd) @ qd + generalized_forces(p, q, qd))
    return pinv_explicit(N[:3], pair) @ tau


def minimal_velocity_map(p, q, pair):
    """F (6×2), A (3×2) and J_1 (4×4) of the minimal coordinates q_2 = (q^i, q^j), ``pair`` = (i, j) 0-based
    (chapter (5)): q̇ = F q̇_2, F = [−J_1⁻¹J_2 ; I] in joint order; A = actuator rows of F."""
    i, j = pair
    dep = [a for a in range(6) if a not in (i, j)]
    J = kin.constraint_jacobian(p, q)
    J1 = J[:, dep]
    F = np.zeros((6, 2))
    F[dep] = -np.linalg.solve(J1, J[:, [i, j]])
    F[i, 0] = F[j, 1] = 1.0
    return F, F[:3], J1
