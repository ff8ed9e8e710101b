"""Kinematics of the 3-RRR RA-PKM (chapter Sec. 2.1, (1), (5)): inverse kinematics, loop constraints, Jacobians, the
velocity and acceleration maps in end-effector coordinates, the control matrix A_x and its null direction η.

Joint vector q = (q^1, q^2, q^3, q^4, q^5, q^6) (0-based in code): q[i] is the absolute base angle of limb i,
q[i+3] its elbow angle relative to the proximal link. ``p`` is the parameter vector of
:meth:`~robust_control_ros.ra_pkm.params.MechanismParams.vector`.

The ``*_into`` functions are numba kernels that fill preallocated outputs (the per-sample path of plant and
controllers); the functions without the suffix return new arrays and are for analysis and tests.
"""
import math

import numpy as np

from robust_control_ros.ra_pkm.jit import kernel
from robust_control_ros.ra_pkm.params import P_BASE, P_L1, P_L2, P_SIGMA

__all__ = ['TWO_PI', 'wrap_angle', 'reachable', 'inverse_kinematics_into', 'ee_maps_into', 'tip_acceleration_bias',
           'acceleration_bias_into', 'convective_into', 'constraint_jacobian_into', 'null_direction_into',
           'inverse_kinematics', 'ee_maps', 'acceleration_bias', 'convective', 'constraint_jacobian',
           'constraint_jacobian_rate', 'null_direction', 'tip_positions', 'loop_constraints', 'pair_cross']

TWO_PI = 2.0 * math.pi


@kernel
def wrap_angle(a):
    """``a`` wrapped to (−π, π], rad.

    Every difference of angles (tracking errors, offsets, estimator residuals) goes through this:
    q^3 passes ±π twice on the reference path.
    """
    w = a - TWO_PI * math.floor((a + math.pi) / TWO_PI)
    if w <= -math.pi:
        w += TWO_PI
    return w


@kernel
def reachable(p, x0, x1):
    """True if the point (x0, x1) (m) lies strictly inside every limb's annulus |l1 − l2| < ρ_i < l1 + l2."""
    l1 = p[P_L1]
    l2 = p[P_L2]
    for i in range(3):
        rx = x0 - p[P_BASE + 2 * i]
        ry = x1 - p[P_BASE + 2 * i + 1]
        c = (rx * rx + ry * ry - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
        if not (c > -1.0 and c < 1.0):
            return False
    return True


@kernel
def inverse_kinematics_into(p, x, q):
    """Fill ``q`` (6) with the joint angles that put the end-effector at ``x`` (2), in the working mode of ``p``.

    cos q^{i+3} = (ρ_i² − l1² − l2²)/(2 l1 l2), q^{i+3} = σ_i arccos(·),
    q^i = Φ_i − atan2(l2 sin q^{i+3}, l1 + l2 cos q^{i+3}), wrapped to (−π, π].

    Returns
    -------
    bool
        False if ``x`` is out of reach of some limb (or not finite); ``q`` then holds clamped values.
    """
    l1 = p[P_L1]
    l2 = p[P_L2]
    ok = True
    for i in range(3):
        rx = x[0] - p[P_BASE + 2 * i]
        ry = x[1] - p[P_BASE + 2 * i + 1]
        c = (rx * rx + ry * ry - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
        if not (c > -1.0 and c < 1.0):
            ok = False
            if c != c:
                c = 0.0
            c = min(1.0, max(-1.0, c))
        th = p[P_SIGMA + i] * math.acos(c)
        q[i + 3] = th
        q[i] = wrap_angle(math.atan2(ry, rx) - math.atan2(l2 * math.sin(th), l1 + l2 * math.cos(th)))
    return ok


@kernel
def ee_maps_into(p, q, F, A):
    """Fill the velocity map F_x (6×2) and the control matrix A_x (3×2) at ``q`` (A_x: the chapter's A with q_2 = x).

    Rows (i, i+3) of F_x are J_i⁻¹ (θ̇_i = J_i⁻¹ ẋ); A_x = ∂q_a/∂x holds the actuator rows,
    a_i = d_iᵀ/(l1 s_i): a base rate "sees" only the EE velocity along its distal link.

    Returns
    -------
    float
        min_i |s_i| = min |sin q^{i+3}|: EE coordinates fail where a limb is stretched or folded (s_i = 0).
    """
    l1 = p[P_L1]
    l2 = p[P_L2]
    s_min = 1.0
    for i in range(3):
        phi = q[i]
        psi = q[i] + q[i + 3]
        s = math.sin(q[i + 3])
        s_min = min(s_min, abs(s))
        k = 1.0 / (l1 * l2 * s)
        cps = math.cos(psi)
        sps = math.sin(psi)
        F[i, 0] = k * l2 * cps
        F[i, 1] = k * l2 * sps
        F[i + 3, 0] = -k * (l1 * math.cos(phi) + l2 * cps)
        F[i + 3, 1] = -k * (l1 * math.sin(phi) + l2 * sps)
        A[i, 0] = F[i, 0]
        A[i, 1] = F[i, 1]
    return s_min


@kernel
def tip_acceleration_bias(p, q, qd, i):
    """κ_i (2,): the tip acceleration of limb ``i`` when its joint accelerations are zero, m/s².

    κ_i = −l1 e(φ_i) (q̇^i)² − l2 e(ψ_i) (q̇^i + q̇^{i+3})².
    """
    l1 = p[P_L1]
    l2 = p[P_L2]
    phi = q[i]
    psi = q[i] + q[i + 3]
    w1 = qd[i] * qd[i]
    w2 = (qd[i] + qd[i + 3]) * (qd[i] + qd[i + 3])
    return (-l1 * math.cos(phi) * w1 - l2 * math.cos(psi) * w2,
            -l1 * math.sin(phi) * w1 - l2 * math.sin(psi) * w2)


@kernel
def acceleration_bias_into(p, q, qd, F, g):
    """Fill γ (6): q̈ = F_x ẍ + γ, rows (i, i+3) of γ = −J_i⁻¹ κ_i; ``F`` is F_x at ``q``."""
    for i in range(3):
        kx, ky = tip_acceleration_bias(p, q, qd, i)
        g[i] = -(F[i, 0] * kx + F[i, 1] * ky)
        g[i + 3] = -(F[i + 3, 0] * kx + F[i + 3, 1] * ky)


@kernel
def convective_into(p, q, qd, out):
    """Fill J̇q̇ (4) = [κ_1 − κ_2 ; κ_3 − κ_2], m/s²; valid for any q̇, consistent or not."""
    k1x, k1y = tip_acceleration_bias(p, q, qd, 0)
    k2x, k2y = tip_acceleration_bias(p, q, qd, 1)
    k3x, k3y = tip_acceleration_bias(p, q, qd, 2)
    out[0] = k1x - k2x
    out[1] = k1y - k2y
    out[2] = k3x - k2x
    out[3] = k3y - k2y


@kernel
def constraint_jacobian_into(p, q, J):
    """Fill J = ∂h/∂q (4×6) of the loop constraints h = [P_1 − P_2 ; P_3 − P_2] (chapter (1)).

    Rows 0–1: columns (0, 3) = J_1, columns (1, 4) = −J_2; rows 2–3: columns (2, 5) = J_3, (1, 4) = −J_2.
    """
    l1 = p[P_L1]
    l2 = p[P_L2]
    for r in range(4):
        for c in range(6):
            J[r, c] = 0.0
    for i in range(3):
        phi = q[i]
        psi = q[i] + q[i + 3]
        a = -l1 * math.sin(phi) - l2 * math.sin(psi)
        b = -l2 * math.sin(psi)
        c = l1 * math.cos(phi) + l2 * math.cos(psi)
        d = l2 * math.cos(psi)
        if i == 1:
            for r0 in (0, 2):
                J[r0, 1] = -a
                J[r0, 4] = -b
                J[r0 + 1, 1] = -c
                J[r0 + 1, 4] = -d
        else:
            r0 = 0 if i == 0 else 2
            J[r0, i] = a
            J[r0, i + 3] = b
            J[r0 + 1, i] = c
            J[r0 + 1, i + 3] = d


@kernel
def null_direction_into(p, q, eta):
    """Fill η̂ (3), the unit vector spanning null(A_xᵀ) (antagonistic torques, prestress; chapter Sec. 3.1).

    η_i = l1 s_i cross(d_j, d_k) for (i, j, k) cyclic, from the identity
    cross(d2,d3) d1 + cross(d3,d1) d2 + cross(d1,d2) d3 = 0. At the workspace centre η̂ = (1,1,1)/√3.

    Returns
    -------
    float
        |η| before normalisation (0 at an input singularity of the RA-PKM: all distal links parallel).
    """
    l1 = p[P_L1]
    dx0 = math.cos(q[0] + q[3])
    dy0 = math.sin(q[0] + q[3])
    dx1 = math.cos(q[1] + q[4])
    dy1 = math.sin(q[1] + q[4])
    dx2 = math.cos(q[2] + q[5])
    dy2 = math.sin(q[2] + q[5])
    eta[0] = l1 * math.sin(q[3]) * (dx1 * dy2 - dy1 * dx2)
    eta[1] = l1 * math.sin(q[4]) * (dx2 * dy0 - dy2 * dx0)
    eta[2] = l1 * math.sin(q[5]) * (dx0 * dy1 - dy0 * dx1)
    n = math.sqrt(eta[0] * eta[0] + eta[1] * eta[1] + eta[2] * eta[2])
    for i in range(3):
        eta[i] /= n
    return n


# --------------------------------------------------------------------------- array-returning versions
def inverse_kinematics(p, x):
    """Joint angles q (6) for the EE position ``x`` (2), m → rad.

    Raises
    ------
    ValueError
        If ``x`` is out of reach of some limb.
    """
    q = np.empty(6)
    if not inverse_kinematics_into(p, np.asarray(x, dtype=float), q):
        raise ValueError(f'end-effector position {x!r} is out of reach')
    return q


def ee_maps(p, q):
    """(F_x (6×2), A_x (3×2)) at ``q``."""
    F = np.empty((6, 2))
    A = np.empty((3, 2))
    ee_maps_into(p, np.asarray(q, dtype=float), F, A)
    return F, A


def acceleration_bias(p, q, qd):
    """γ (6) of q̈ = F_x ẍ + γ for a consistent velocity ``qd``."""
    F, _ = ee_maps(p, q)
    g = np.empty(6)
    acceleration_bias_into(p, np.asarray(q, float), np.asarray(qd, float), F, g)
    return g


def convective(p, q, qd):
    """J̇q̇ (4)."""
    out = np.empty(4)
    convective_into(p, np.asarray(q, float), np.asarray(qd, float), out)
    return out


def constraint_jacobian(p, q):
    """J (4×6) of chapter (1)."""
    J = np.empty((4, 6))
    constraint_jacobian_into(p, np.asarray(q, float), J)
    return J


def constraint_jacobian_rate(p, q, qd):
    """J̇ (4×6) as a matrix (needed only for Ṅ_J, chapter Sec. 4.3; the controllers use J̇q̇)."""
    l1, l2 = p[P_L1], p[P_L2]
    Jd = np.zeros((4, 6))
    for i in range(3):
        phi, psi = q[i], q[i] + q[i + 3]
        w1, w2 = qd[i], qd[i] + qd[i + 3]
        blk = np.array([[-l1 * math.cos(phi) * w1 - l2 * math.cos(psi) * w2, -l2 * math.cos(psi) * w2],
                        [-l1 * math.sin(phi) * w1 - l2 * math.sin(psi) * w2, -l2 * math.sin(psi) * w2]])
        if i == 1:
            Jd[0:2, [1, 4]] = -blk
            Jd[2:4, [1, 4]] = -blk
        else:
            r0 = 0 if i == 0 else 2
            Jd[r0:r0 + 2, [i, i + 3]] = blk
    return Jd


def null_direction(p, q):
    """η̂ (3), the unit null direction of A_xᵀ at ``q``."""
    eta = np.empty(3)
    null_direction_into(p, np.asarray(q, float), eta)
    return eta


def tip_positions(p, q):
    """Tips P_i (3×2) of the three limbs, m; they coincide on the constraint manifold."""
    l1, l2 = p[P_L1], p[P_L2]
    base = np.reshape(p[P_BASE:P_BASE + 6], (3, 2))
    phi = np.asarray(q[:3], float)
    psi = phi + np.asarray(q[3:6], float)
    return base + l1 * np.column_stack((np.cos(phi), np.sin(phi))) + l2 * np.column_stack((np.cos(psi), np.sin(psi)))


def loop_constraints(p, q):
    """h(q) = [P_1 − P_2 ; P_3 − P_2] (4), m; zero on the constraint manifold V (chapter (1))."""
    tips = tip_positions(p, q)
    return np.concatenate((tips[0] - tips[1], tips[2] - tips[1]))


def pair_cross(p, q):
    """cross(d_i, d_j) for the actuator pairs (0,1), (0,2), (1,2): zero at that pair's parameterization
    singularity (chapter Sec. 4.2, Fig. 8)."""
    psi = np.asarray(q[:3], float) + np.asarray(q[3:6], float)
    d = np.column_stack((np.cos(psi), np.sin(psi)))
    return np.array([d[i, 0] * d[j, 1] - d[i, 1] * d[j, 0] for i, j in ((0, 1), (0, 2), (1, 2))])
