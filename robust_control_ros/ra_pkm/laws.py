"""The control laws of chapter Secs. 3 and 4 as one numba kernel per sample (the controller object in ``controllers.py``
adds the configuration estimate, mode switching, limits and signals).

Modes (integers in the kernel, names in the controller):

* ``pd`` — decentralised PD, chapter (12);
* ``pd_af`` — PD with the antagonism filter, chapter (15)–(18), force form c = R c_PD or the
  corrected position/velocity-command form (equal to the force form for any diagonal gains, provided the
  drive's PD runs on the same sample as the filter; a faster inner drive loop would apply
  unfiltered increments between filter updates);
* ``apd`` — augmented PD in redundant coordinates, chapter (28) second line;
* ``ctc`` — computed torque in redundant coordinates, chapter (32) with the consistent acceleration;
* ``ctc_minimal`` — computed torque in the minimal coordinates q_2 = (q^i, q^j), chapter (20)
  (comparison only: it breaks down at the pair's parameterization singularities).
"""
import math

import numpy as np

from robust_control_ros.ra_pkm import dynamics as dyn
from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm.jit import kernel

__all__ = ['MODE_PD', 'MODE_PD_AF', 'MODE_APD', 'MODE_CTC', 'MODE_CTC_MINIMAL', 'MODES', 'D_PAIR', 'D_PAIR_DET',
           'D_COND_J1', 'D_QD_EFF', 'D_QDD_EFF', 'N_DIAG', 'OK', 'SINGULAR', 'COND_SINGULAR', 'control_torque_into']

MODE_PD = 0
MODE_PD_AF = 1
MODE_APD = 2
MODE_CTC = 3
MODE_CTC_MINIMAL = 4
#: Mode names in the order of the kernel's integer codes.
MODES = ('pd', 'pd_af', 'apd', 'ctc', 'ctc_minimal')

# layout of the kernel's diagnostics vector
D_PAIR = 0        # index into dynamics.PAIRS of the pair used by (27) or by the minimal coordinates
D_PAIR_DET = 1    # det(Ã_1Ã_1ᵀ) of that pair (redundant modes)
D_COND_J1 = 2     # cond(J_1) of the minimal coordinates (ctc_minimal)
D_QD_EFF = 3      # 3 entries: position command q^d_eff of the command-form AF (18), rad
D_QDD_EFF = 6     # 3 entries: velocity command q̇^d_eff of (18), rad/s
N_DIAG = 9

#: Status codes of :func:`control_torque_into`.
OK = 0
SINGULAR = 1      # the minimal coordinates are singular (J_1 not invertible) or a result is not finite

#: cond(J_1) above which the minimal-coordinate model is treated as singular (double precision is gone).
COND_SINGULAR = 1e14


@kernel
def _af_projector(A, R):
    """R_{Aᵀ} = A (AᵀA)⁻¹ Aᵀ (3×3), chapter (15): the projector onto range(A) along null(Aᵀ) (= I − η̂η̂ᵀ)."""
    a00 = 0.0
    a01 = 0.0
    a11 = 0.0
    for i in range(3):
        a00 += A[i, 0] * A[i, 0]
        a01 += A[i, 0] * A[i, 1]
        a11 += A[i, 1] * A[i, 1]
    det = a00 * a11 - a01 * a01
    i00 = a11 / det
    i01 = -a01 / det
    i11 = a00 / det
    for r in range(3):
        for c in range(3):
            R[r, c] = (A[r, 0] * (i00 * A[c, 0] + i01 * A[c, 1]) + A[r, 1] * (i01 * A[c, 0] + i11 * A[c, 1]))


@kernel
def control_torque_into(p, mode, kp, kd, command_form, use_svd, min_pair, qa, qad, q_hat, qd_hat, A_hat,
                        q_des, qd_des, qdd_des, prestress, c, diag):
    """Torques c (3) of one control law at one sample.

    Parameters
    ----------
    p : ndarray
        Model parameter vector.
    mode : int
        One of the ``MODE_*`` codes.
    kp, kd : ndarray (3)
        Diagonal gains on the actuated coordinates: N·m/rad and N·m·s/rad for pd, pd_af, apd; s⁻² and s⁻¹ for
        ctc and ctc_minimal (zero on the passive coordinates, chapter (29)).
    command_form : bool
        pd_af only: go through the position/velocity commands (17)–(18), corrected for unequal gains:
        e_eff = K_P⁻¹RK_P ẽ_a, ė_eff = K_D⁻¹RK_D ẽ̇_a on the measured q̃_a (the package's correction of (17)–(18):
        the literal orthogonal projector of (17) leaves an antagonistic part for unequal gains; K_P⁻¹RK_P is (17)
        with the K_P²-weighted pseudoinverse and is not symmetric).
    use_svd : bool
        apd, ctc: rank-2 truncated SVD instead of the explicit formula (27).
    min_pair : int
        ctc_minimal: index into :data:`~robust_control_ros.ra_pkm.dynamics.PAIRS` of q_2.
    qa, qad : ndarray (3)
        Measured actuator angles q̃_a (rad) and rates q̃̇_a (rad/s).
    q_hat, qd_hat, A_hat : ndarray
        Estimated configuration q̂ (6), velocity q̂̇ (6) and A_x(q̂) (3×2), from the configuration estimate of
        ``estimation.py``.
    q_des, qd_des, qdd_des : ndarray (6)
        Desired joint motion q^d, q̇^d, q̈^d.
    prestress : float
        Desired prestress μ (N·m) added as μ η̂(q̂) by the antagonism-free laws (the prestress term of chapter (11)).
    c : ndarray (3)
        Filled with the torques, N·m.
    diag : ndarray (:data:`N_DIAG`)
        Filled with the diagnostics (pair, det, cond(J_1), AF commands); NaN where not applicable.

    Returns
    -------
    int
        :data:`OK` or :data:`SINGULAR`.
    """
    for a in range(N_DIAG):
        diag[a] = math.nan
    ea = np.empty(3)
    ead = np.empty(3)
    for i in range(3):
        ea[i] = kin.wrap_angle(qa[i] - q_des[i])
        ead[i] = qad[i] - qd_des[i]
    if mode == MODE_PD or mode == MODE_PD_AF:
        for i in range(3):
            c[i] = -kp[i] * ea[i] - kd[i] * ead[i]
        if mode == MODE_PD_AF:
            R = np.empty((3, 3))
            _af_projector(A_hat, R)
            if command_form:
                for r in range(3):
                    e_eff = 0.0
                    ed_eff = 0.0
                    for k in range(3):
                        e_eff += R[r, k] * kp[k] * ea[k]
                        ed_eff += R[r, k] * kd[k] * ead[k]
                    diag[D_QD_EFF + r] = qa[r] - e_eff / kp[r]
                    diag[D_QDD_EFF + r] = qad[r] - ed_eff / kd[r]
                for i in range(3):   # the drive's own PD law acting on the commands (18)
                    c[i] = (-kp[i] * kin.wrap_angle(qa[i] - diag[D_QD_EFF + i])
                            - kd[i] * (qad[i] - diag[D_QDD_EFF + i]))
            else:
                c_pd = c.copy()
                for r in range(3):
                    c[r] = R[r, 0] * c_pd[0] + R[r, 1] * c_pd[1] + R[r, 2] * c_pd[2]
    elif mode == MODE_APD or mode == MODE_CTC:
        J = np.empty((4, 6))
        kin.constraint_jacobian_into(p, q_hat, J)
        N = np.empty((6, 6))
        dyn.null_projector_into(J, N)
        G = np.empty((6, 6))
        C = np.empty((6, 6))
        Q = np.empty(6)
        dyn.mass_matrix_into(p, q_hat, G)
        dyn.coriolis_into(p, q_hat, qd_hat, C)
        dyn.generalized_forces_into(p, q_hat, qd_hat, Q)
        w = np.empty(6)
        if mode == MODE_APD:
            # τ = N_J (G q̈^d + C(q̂, q̂̇) q̇^d + Q − K̃_P e − K̃_D ė), e_p = ė_p = 0 (second line of (28))
            for a in range(6):
                s = Q[a]
                for b in range(6):
                    s += G[a, b] * qdd_des[b] + C[a, b] * qd_des[b]
                if a < 3:
                    s -= kp[a] * ea[a] + kd[a] * ead[a]
                w[a] = s
        else:
            # v = q̈^d − K_D ė − K_P e;  v_c = N_J v − J⁺(J̇q̂̇);  τ = N_J (G v_c + C q̂̇ + Q)  ((32), first line)
            v = qdd_des.copy()
            for i in range(3):
                v[i] -= kd[i] * ead[i] + kp[i] * ea[i]
            jdqd = np.empty(4)
            kin.convective_into(p, q_hat, qd_hat, jdqd)
            JJt = np.empty((4, 4))
            for r in range(4):
                for k in range(4):
                    s = 0.0
                    for a in range(6):
                        s += J[r, a] * J[k, a]
                    JJt[r, k] = s
            y = np.linalg.solve(JJt, jdqd)
            vc = np.empty(6)
            for a in range(6):
                s = 0.0
                for b in range(6):
                    s += N[a, b] * v[b]
                for r in range(4):
                    s -= J[r, a] * y[r]
                vc[a] = s
            for a in range(6):
                s = Q[a]
                for b in range(6):
                    s += G[a, b] * vc[b] + C[a, b] * qd_hat[b]
                w[a] = s
        tau = np.empty(6)
        for a in range(6):
            s = 0.0
            for b in range(6):
                s += N[a, b] * w[b]
            tau[a] = s
        At = np.ascontiguousarray(N[0:3, :])
        pair, det = dyn.select_pair(At)
        diag[D_PAIR] = pair
        diag[D_PAIR_DET] = det
        Pinv = np.empty((3, 6))
        if use_svd:
            dyn.pinv_truncated_into(At, Pinv)
        else:
            dyn.pinv_explicit_into(At, pair, Pinv)
        for i in range(3):
            s = 0.0
            for a in range(6):
                s += Pinv[i, a] * tau[a]
            c[i] = s
    else:
        # minimal coordinates q_2 = (q^i, q^j): chapter (5), (20)
        i0, j0 = dyn.PAIRS[min_pair]
        k0 = dyn.PAIR_REST[min_pair]
        J = np.empty((4, 6))
        kin.constraint_jacobian_into(p, q_hat, J)
        J1 = np.empty((4, 4))
        J2 = np.empty((4, 2))
        for r in range(4):
            J1[r, 0] = J[r, k0]
            J1[r, 1] = J[r, 3]
            J1[r, 2] = J[r, 4]
            J1[r, 3] = J[r, 5]
            J2[r, 0] = J[r, i0]
            J2[r, 1] = J[r, j0]
        cond = np.linalg.cond(J1)
        diag[D_PAIR] = min_pair
        diag[D_COND_J1] = cond
        if not (cond < COND_SINGULAR):
            return SINGULAR
        X = np.linalg.solve(J1, J2)
        F = np.zeros((6, 2))
        F[k0, 0] = -X[0, 0]
        F[k0, 1] = -X[0, 1]
        for r in range(3):
            F[3 + r, 0] = -X[1 + r, 0]
            F[3 + r, 1] = -X[1 + r, 1]
        F[i0, 0] = 1.0
        F[j0, 1] = 1.0
        qd2_0 = qad[i0]
        qd2_1 = qad[j0]
        qd = np.empty(6)
        for a in range(6):
            qd[a] = F[a, 0] * qd2_0 + F[a, 1] * qd2_1      # q̇ = F q̇_2 (the package's choice of velocity)
        jdqd = np.empty(4)
        kin.convective_into(p, q_hat, qd, jdqd)
        y = np.linalg.solve(J1, jdqd)
        fdq = np.zeros(6)                                  # Ḟ q̇_2 = [−J_1⁻¹ (J̇q̇) ; 0]
        fdq[k0] = -y[0]
        fdq[3] = -y[1]
        fdq[4] = -y[2]
        fdq[5] = -y[3]
        e0 = kin.wrap_angle(qa[i0] - q_des[i0])
        e1 = kin.wrap_angle(qa[j0] - q_des[j0])
        v0 = qdd_des[i0] - kd[i0] * (qd2_0 - qd_des[i0]) - kp[i0] * e0
        v1 = qdd_des[j0] - kd[j0] * (qd2_1 - qd_des[j0]) - kp[j0] * e1
        G = np.empty((6, 6))
        C = np.empty((6, 6))
        Q = np.empty(6)
        dyn.mass_matrix_into(p, q_hat, G)
        dyn.coriolis_into(p, q_hat, qd, C)
        dyn.generalized_forces_into(p, q_hat, qd, Q)
        acc = np.empty(6)
        for a in range(6):
            acc[a] = F[a, 0] * v0 + F[a, 1] * v1 + fdq[a]
        b0 = 0.0
        b1 = 0.0
        for a in range(6):
            s = Q[a]
            for b in range(6):
                s += G[a, b] * acc[b] + C[a, b] * qd[b]
            b0 += F[a, 0] * s
            b1 += F[a, 1] * s
        # c = A (AᵀA)⁻¹ Fᵀ[…], A = actuator rows of F: the minimum-norm torque
        a00 = 0.0
        a01 = 0.0
        a11 = 0.0
        for r in range(3):
            a00 += F[r, 0] * F[r, 0]
            a01 += F[r, 0] * F[r, 1]
            a11 += F[r, 1] * F[r, 1]
        det = a00 * a11 - a01 * a01
        z0 = (a11 * b0 - a01 * b1) / det
        z1 = (a00 * b1 - a01 * b0) / det
        for r in range(3):
            c[r] = F[r, 0] * z0 + F[r, 1] * z1
    if mode != MODE_PD and prestress != 0.0:
        eta = np.empty(3)
        kin.null_direction_into(p, q_hat, eta)
        for i in range(3):
            c[i] += prestress * eta[i]
    for i in range(3):
        if not math.isfinite(c[i]):
            return SINGULAR
    return OK
