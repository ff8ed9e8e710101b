"""Configuration estimate from the three measured actuator angles (the package's method: the chapter builds A, N_J "from
the measurements" without saying how).

The chapter builds A, N_J, … "from the measurements" without saying how a configuration is obtained from
three angles that, because of offsets and quantisation, do not satisfy the loop constraints. Here:
least-squares direct kinematics

    x̂ = argmin_x |wrap(q_a^IK(x) − q̃_a)|²,   Gauss–Newton  x̂ ← x̂ − A_x⁺ wrap(q_a^IK(x̂) − q̃_a),

warm-started from the previous sample, then q̂ = IK(x̂) (consistent: h(q̂) = 0), ẋ̂ = A_x(q̂)⁺ q̃̇_a and
q̂̇ = F_x(q̂) ẋ̂ (consistent: J q̂̇ = 0). To first order x̂ − x = A_x⁺ Δq_a for an offset Δq_a.
"""
import math

import numpy as np

from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm.jit import kernel

__all__ = ['OK', 'OUT_OF_REACH', 'NOT_FINITE', 'estimate_into', 'desired_motion_into', 'estimate']

#: Status codes of :func:`estimate_into`.
OK = 0
OUT_OF_REACH = 1      # an iterate (or the warm start) is out of reach of some limb
NOT_FINITE = 2        # the normal equations are singular or a step is not finite


@kernel
def estimate_into(p, qa, qad, x_start, iterations, tol, x_out, xd_out, q, qd, F, A):
    """Gauss–Newton least-squares direct kinematics from the three encoders.

    Parameters
    ----------
    p : ndarray
        Model parameter vector.
    qa, qad : ndarray (3)
        Measured actuator angles (rad) and rates (rad/s).
    x_start : ndarray (2)
        Warm start (previous estimate; at the first sample the desired position), m.
    iterations : int
        Maximum number of Gauss–Newton steps (3 by default).
    tol : float
        Early stop when |Δx| < tol, m.
    x_out, xd_out : ndarray (2)
        Filled with x̂ (m) and ẋ̂ (m/s).
    q, qd, F, A : ndarray
        Filled with q̂ (6), q̂̇ (6), F_x(q̂) (6×2) and A_x(q̂) (3×2).

    Returns
    -------
    (int, float, float, int)
        Status (:data:`OK`, :data:`OUT_OF_REACH`, :data:`NOT_FINITE`), the residual |wrap(q_a^IK(x̂) − q̃_a)|
        (rad), min |s_i| at q̂, and the number of steps taken. A step that would leave the reachable set is
        halved (up to 8 times) before the estimate gives up.
    """
    x0 = x_start[0]
    x1 = x_start[1]
    steps = 0
    xa = np.empty(2)
    for _ in range(iterations):
        xa[0] = x0
        xa[1] = x1
        if not kin.inverse_kinematics_into(p, xa, q):
            return OUT_OF_REACH, math.inf, 0.0, steps
        kin.ee_maps_into(p, q, F, A)
        a00 = 0.0
        a01 = 0.0
        a11 = 0.0
        b0 = 0.0
        b1 = 0.0
        for i in range(3):
            r = kin.wrap_angle(q[i] - qa[i])
            a00 += A[i, 0] * A[i, 0]
            a01 += A[i, 0] * A[i, 1]
            a11 += A[i, 1] * A[i, 1]
            b0 += A[i, 0] * r
            b1 += A[i, 1] * r
        det = a00 * a11 - a01 * a01
        dx0 = (a11 * b0 - a01 * b1) / det
        dx1 = (a00 * b1 - a01 * b0) / det
        if not (math.isfinite(dx0) and math.isfinite(dx1)):
            return NOT_FINITE, math.inf, 0.0, steps
        halvings = 0
        while not kin.reachable(p, x0 - dx0, x1 - dx1):
            halvings += 1
            if halvings > 8:
                return OUT_OF_REACH, math.inf, 0.0, steps
            dx0 *= 0.5
            dx1 *= 0.5
        x0 -= dx0
        x1 -= dx1
        steps += 1
        if math.sqrt(dx0 * dx0 + dx1 * dx1) < tol:
            break
    xa[0] = x0
    xa[1] = x1
    if not kin.inverse_kinematics_into(p, xa, q):
        return OUT_OF_REACH, math.inf, 0.0, steps
    s_min = kin.ee_maps_into(p, q, F, A)
    a00 = 0.0
    a01 = 0.0
    a11 = 0.0
    b0 = 0.0
    b1 = 0.0
    res = 0.0
    for i in range(3):
        r = kin.wrap_angle(q[i] - qa[i])
        res += r * r
        a00 += A[i, 0] * A[i, 0]
        a01 += A[i, 0] * A[i, 1]
        a11 += A[i, 1] * A[i, 1]
        b0 += A[i, 0] * qad[i]
        b1 += A[i, 1] * qad[i]
    det = a00 * a11 - a01 * a01
    v0 = (a11 * b0 - a01 * b1) / det
    v1 = (a00 * b1 - a01 * b0) / det
    if not (math.isfinite(v0) and math.isfinite(v1)):
        return NOT_FINITE, math.inf, s_min, steps
    x_out[0] = x0
    x_out[1] = x1
    xd_out[0] = v0
    xd_out[1] = v1
    for a in range(6):
        qd[a] = F[a, 0] * v0 + F[a, 1] * v1
    return OK, math.sqrt(res), s_min, steps


@kernel
def desired_motion_into(p, ref, q, qd, qdd, F, A):
    """Joint-space desired motion from the EE reference ``ref`` = (x^d, ẋ^d, ẍ^d) (6), by inverse kinematics.

    q^d = IK(x^d), q̇^d = F_x(q^d) ẋ^d, q̈^d = F_x(q^d) ẍ^d + γ(q^d, q̇^d) (all six joints; the actuator parts are
    the "inverse-kinematics commands" of the decentralised loops).

    Returns
    -------
    float
        min |s_i| at q^d, or −1 if x^d is out of reach.
    """
    xa = np.empty(2)
    xa[0] = ref[0]
    xa[1] = ref[1]
    if not kin.inverse_kinematics_into(p, xa, q):
        return -1.0
    s_min = kin.ee_maps_into(p, q, F, A)
    for a in range(6):
        qd[a] = F[a, 0] * ref[2] + F[a, 1] * ref[3]
    kin.acceleration_bias_into(p, q, qd, F, qdd)
    for a in range(6):
        qdd[a] += F[a, 0] * ref[4] + F[a, 1] * ref[5]
    return s_min


def estimate(p, qa, qad, x_start, iterations=3, tol=1e-12):
    """Array-returning form of :func:`estimate_into`.

    Returns
    -------
    dict
        ``status``, ``x`` (2), ``xd`` (2), ``q`` (6), ``qd`` (6), ``residual`` (rad), ``s_min``, ``steps``.
    """
    x, xd, q, qd = np.empty(2), np.empty(2), np.empty(6), np.empty(6)
    F, A = np.empty((6, 2)), np.empty((3, 2))
    status, res, s_min, steps = estimate_into(p, np.asarray(qa, float), np.asarray(qad, float),
                                              np.asarray(x_start, float), int(iterations), float(tol),
                                              x, xd, q, qd, F, A)
    return {'status': status, 'x': x, 'xd': xd, 'q': q, 'qd': qd, 'residual': res, 's_min': s_min,
            'steps': steps}
