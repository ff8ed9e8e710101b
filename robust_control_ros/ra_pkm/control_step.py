"""One complete controller sample as a single kernel: input checks, desired joint motion, configuration
estimate (``estimation.py``), control law (``laws.py``), bumpless mode fade, torque limit and the signals vector.

One compiled call per sample keeps the 1 kHz update cheap (each Python-level numpy call costs microseconds);
:class:`~robust_control_ros.ra_pkm.controllers.RaPkmController` only converts inputs, maps the status codes
to errors and commits the new state.
"""
import math

import numpy as np

from robust_control_ros.ra_pkm import estimation as est
from robust_control_ros.ra_pkm import kinematics as kin
from robust_control_ros.ra_pkm import laws
from robust_control_ros.ra_pkm.jit import kernel

__all__ = ['SIGNAL_LAYOUT', 'N_SIGNALS', 'OK', 'BAD_MEASUREMENT', 'BAD_REFERENCE', 'REFERENCE_OUT_OF_REACH',
           'REFERENCE_SINGULAR', 'ESTIMATE_OUT_OF_REACH', 'ESTIMATE_NOT_FINITE', 'NOT_RECONCILED', 'ESTIMATE_SINGULAR',
           'LAW_SINGULAR', 'N_BLEND', 'control_step']

#: Layout of the signals vector: name -> (offset, length). Units: m, m/s, N·m, rad.
SIGNAL_LAYOUT = {
    'x_hat': (0, 2),            # estimated EE position x̂, m
    'xd_hat': (2, 2),           # estimated EE velocity, m/s
    'x_ref': (4, 2),            # desired EE position x^d, m
    'ee_error': (6, 2),         # x̂ − x^d, m
    'c': (8, 3),                # output torques (after fade and limit), N·m
    'c_raw': (11, 3),           # torques before the limit, N·m
    'c_null': (14, 3),          # antagonistic part η̂ η̂ᵀ c of the output at q̂, N·m
    'null_torque': (17, 1),     # η̂(q̂)ᵀ c (signed), N·m
    'prestress': (18, 1),       # |η̂(q̂)ᵀ c| = |c_null|, N·m
    'eta': (19, 3),             # η̂(q̂)
    'residual': (22, 1),        # estimator residual |wrap(q_a^IK(x̂) − q̃_a)|, rad
    'pair': (23, 1),            # 1, 2, 3 = pair (1,2), (1,3), (2,3) used by (27) or as q_2; 0: none
    'pair_det': (24, 1),        # det(Ã_1Ã_1ᵀ) of that pair (redundant modes), else NaN
    'cond_J1': (25, 1),         # cond(J_1) of the minimal coordinates (ctc_minimal), else NaN
    'saturated': (26, 1),       # 1 if the limit clipped some c_i
    'blend': (27, 1),           # weight (1 → 0) of the torque difference left from the last mode switch
    'mode': (28, 1),            # index into laws.MODES
    'q_cmd': (29, 3),           # AF command form: position commands q^d_eff (18), rad; else NaN
    'qd_cmd': (32, 3),          # AF command form: velocity commands q̇^d_eff (18), rad/s; else NaN
}
N_SIGNALS = 35

# status codes of control_step
OK = 0
BAD_MEASUREMENT = 1          # not finite
BAD_REFERENCE = 2            # not finite
REFERENCE_OUT_OF_REACH = 3
REFERENCE_SINGULAR = 4       # x^d next to a stretched/folded limb
ESTIMATE_OUT_OF_REACH = 5    # no reachable configuration near the warm start explains the angles
ESTIMATE_NOT_FINITE = 6
NOT_RECONCILED = 7           # residual above max_residual: working-mode flip, encoder fault
ESTIMATE_SINGULAR = 8        # q̂ next to a stretched/folded limb
LAW_SINGULAR = 9             # minimal coordinates singular / non-finite torque

#: Blend state vector: [active (0/1), t0 (s), δ_1, δ_2, δ_3 (N·m)].
N_BLEND = 5


@kernel
def control_step(p, mode, kp, kd, command_form, use_svd, min_pair, iterations, tol, max_residual, min_sine,
                 prestress, torque_limit, switch_time, t, meas, ref, x_start, has_start, c_last, pending, blend,
                 blend_new, out, sig):
    """One controller sample (see the module docstring).

    Parameters
    ----------
    p : ndarray
        Model parameter vector.
    mode, kp, kd, command_form, use_svd, min_pair, prestress :
        As in :func:`~robust_control_ros.ra_pkm.laws.control_torque_into`.
    iterations, tol, max_residual, min_sine : int, float
        Estimator settings (:class:`~robust_control_ros.ra_pkm.controller_config.ControllerConfig`).
    torque_limit : float
        |c_i| limit, N·m.
    switch_time : float
        Fade time of a mode switch, s.
    t : float
        Sample time, s.
    meas : ndarray (6)
        q̃_a (rad), q̃̇_a (rad/s).
    ref : ndarray (2 or 6)
        x^d (m) [, ẋ^d (m/s), ẍ^d (m/s²)]; 2 entries = a setpoint.
    x_start : ndarray (2)
        Warm start of the estimate; ignored unless ``has_start`` (then x^d is used).
    c_last : ndarray (3)
        Last applied torque; with ``pending`` (a mode switch since then) its difference to the new law's
        torque starts a fade.
    blend, blend_new : ndarray (:data:`N_BLEND`)
        Fade state before / after this sample.
    out : ndarray (3)
        Filled with the torques, N·m.
    sig : ndarray (:data:`N_SIGNALS`)
        Filled with the signals.

    Returns
    -------
    (int, float)
        Status code and a diagnostic value (residual, |sin|, cond(J_1)) for the error message.
    """
    for a in range(6):
        if not math.isfinite(meas[a]):
            return BAD_MEASUREMENT, meas[a]
    r = np.zeros(6)
    for a in range(ref.shape[0]):
        if not math.isfinite(ref[a]):
            return BAD_REFERENCE, ref[a]
        r[a] = ref[a]
    qdes = np.empty(6)
    qddes = np.empty(6)
    qdddes = np.empty(6)
    F = np.empty((6, 2))
    A = np.empty((3, 2))
    s_des = est.desired_motion_into(p, r, qdes, qddes, qdddes, F, A)
    if s_des < 0.0:
        return REFERENCE_OUT_OF_REACH, s_des
    if s_des < min_sine:
        return REFERENCE_SINGULAR, s_des
    qa = meas[0:3]
    qad = meas[3:6]
    xs = np.empty(2)
    if has_start:
        xs[0] = x_start[0]
        xs[1] = x_start[1]
    else:
        xs[0] = r[0]
        xs[1] = r[1]
    xh = np.empty(2)
    xdh = np.empty(2)
    qh = np.empty(6)
    qdh = np.empty(6)
    status, residual, s_min, _ = est.estimate_into(p, qa, qad, xs, iterations, tol, xh, xdh, qh, qdh, F, A)
    if status == est.OUT_OF_REACH:
        return ESTIMATE_OUT_OF_REACH, residual
    if status != est.OK:
        return ESTIMATE_NOT_FINITE, residual
    if not residual <= max_residual:
        return NOT_RECONCILED, residual
    if s_min < min_sine:
        return ESTIMATE_SINGULAR, s_min
    c = np.empty(3)
    diag = np.empty(laws.N_DIAG)
    if laws.control_torque_into(p, mode, kp, kd, command_form, use_svd, min_pair, qa, qad, qh, qdh, A,
                                qdes, qddes, qdddes, prestress, c, diag) != laws.OK:
        return LAW_SINGULAR, diag[laws.D_COND_J1]
    # bumpless mode switch: take over the difference to the last output, fade it out linearly
    for a in range(N_BLEND):
        blend_new[a] = blend[a]
    if pending:
        blend_new[0] = 1.0
        blend_new[1] = t
        for i in range(3):
            blend_new[2 + i] = c_last[i] - c[i]
    weight = 0.0
    if blend_new[0] != 0.0:
        if switch_time > 0.0:
            weight = min(1.0, max(0.0, 1.0 - (t - blend_new[1]) / switch_time))
        if weight == 0.0:
            blend_new[0] = 0.0
    saturated = 0.0
    for i in range(3):
        v = c[i] + weight * blend_new[2 + i]
        sig[11 + i] = v
        if v > torque_limit:
            v = torque_limit
            saturated = 1.0
        elif v < -torque_limit:
            v = -torque_limit
            saturated = 1.0
        out[i] = v
    eta = np.empty(3)
    kin.null_direction_into(p, qh, eta)
    null = eta[0] * out[0] + eta[1] * out[1] + eta[2] * out[2]
    sig[0] = xh[0]
    sig[1] = xh[1]
    sig[2] = xdh[0]
    sig[3] = xdh[1]
    sig[4] = r[0]
    sig[5] = r[1]
    sig[6] = xh[0] - r[0]
    sig[7] = xh[1] - r[1]
    for i in range(3):
        sig[8 + i] = out[i]
        sig[14 + i] = null * eta[i]
        sig[19 + i] = eta[i]
    sig[17] = null
    sig[18] = abs(null)
    sig[22] = residual
    pair = diag[laws.D_PAIR]
    sig[23] = pair + 1.0 if math.isfinite(pair) else 0.0
    sig[24] = diag[laws.D_PAIR_DET]
    sig[25] = diag[laws.D_COND_J1]
    sig[26] = saturated
    sig[27] = weight
    sig[28] = mode
    for a in range(6):
        sig[29 + a] = diag[laws.D_QD_EFF + a]
    return OK, 0.0
