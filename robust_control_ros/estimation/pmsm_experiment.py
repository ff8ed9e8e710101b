"""PMSM identification experiments: dq current control with d-axis current injection (scenarios S3/S4; without
d-axis excitation R is not identifiable).

Two simulators:

* :func:`simulate_imposed_speed` — the reference plant of the scenarios: electrical dq model ([M] (3), corrected)
  with the speed imposed (a test stand), integrated exactly per sub-step (2×2 matrix exponential, ≥ 10 sub-steps,
  ω at the sub-step midpoint), PI current control computed at t_k and applied on (t_k, t_{k+1}] with
  decoupling and back-EMF feed-forward from deliberately wrong values.  Written in the subset of Python
  numba compiles, with the same source as the uncompiled fallback.
* :func:`injection_run` — the same current controller with an outer speed PI around the package's
  PMSM plant (:class:`robust_control_ros.pmsm.plant.PmsmPlant`, free mechanics): a d-injection run on
  the plant the rest of the package uses.

Both return a record keyed like the PMSM ``plant_state`` (``t``, ``omega`` mechanical, ``i_d``, ``i_q``,
``u_d``, ``u_q`` with the voltages applied over [t_k, t_k + T_s): input delay d = 1), plus ``omega_el`` and
the noise-free currents.
"""
import math
from dataclasses import dataclass

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros import jit
from robust_control_ros.errors import ConfigError

__all__ = ['DqMotor', 'CurrentLoop', 'injection_schedule', 'simulate_imposed_speed', 'injection_run']




@dataclass(frozen=True)
class DqMotor:
    """Electrical dq parameters: R (Ω), L_d, L_q (H), flux Φ (Wb), pole pairs p (the motor of [M] Sec. 4 by default)."""

    R: float = 0.08723
    L_d: float = 0.8e-3
    L_q: float = 0.8e-3
    psi: float = 0.167
    p: int = 22

    def __post_init__(self):
        for name in ('R', 'L_d', 'L_q', 'psi'):
            cv.number(getattr(self, name), f'motor.{name}', lo=0.0, lo_open=True)
        cv.integer(self.p, 'motor.p', lo=1, hi=200)


@dataclass(frozen=True)
class CurrentLoop:
    """PI current control with decoupling (scenario S3): K_p = 2π f_bw L_c, K_i = 2π f_bw R_c per axis.

    Attributes
    ----------
    bandwidth_hz : float
    R_c, L_dc, L_qc, psi_c : float
        The controller's (wrong) model: Ω, H, H, Wb.
    """

    bandwidth_hz: float = 200.0
    R_c: float = 0.1
    L_dc: float = 1.0e-3
    L_qc: float = 1.0e-3
    psi_c: float = 0.15


def injection_schedule(rng, levels, dwells, duration, sample_time):
    """i_d* per sample: alternating ``levels`` (A), each dwell drawn from ``dwells`` (s): a square wave of a few dwell
    times of the electrical time constant."""
    n = int(round(duration / sample_time))
    out = np.empty(n)
    k = 0
    j = 0
    while k < n:
        per = max(1, int(round(rng.choice(dwells) / sample_time)))
        out[k:k + per] = levels[j % len(levels)]
        k += per
        j += 1
    return out


def _expm_step(x0, x1, a11, a12, a21, a22, b0, b1, h):
    """Exact x(h) of ẋ = A x + b (2×2, A invertible), returned as a pair."""
    s = 0.5 * (a11 + a22)
    m11 = a11 - s
    m22 = a22 - s
    mu2 = m11 * m11 + a12 * a21
    if mu2 > 1e-300:
        mu = math.sqrt(mu2)
        c = math.cosh(mu * h)
        sh = math.sinh(mu * h) / mu
    elif mu2 < -1e-300:
        mu = math.sqrt(-mu2)
        c = math.cos(mu * h)
        sh = math.sin(mu * h) / mu
    else:
        c = 1.0
        sh = h
    es = math.exp(s * h)
    e11 = es * (c + sh * m11)
    e12 = es * sh * a12
    e21 = es * sh * a21
    e22 = es * (c + sh * m22)
    # A^{-1}(E − I) b
    det = a11 * a22 - a12 * a21
    r0 = (e11 - 1.0) * b0 + e12 * b1
    r1 = e21 * b0 + (e22 - 1.0) * b1
    y0 = (a22 * r0 - a12 * r1) / det
    y1 = (-a21 * r0 + a11 * r1) / det
    return e11 * x0 + e12 * x1 + y0, e21 * x0 + e22 * x1 + y1


def _closed_loop(R, Ld, Lq, psi, Ts, n_sub, w_final, t_ramp, kp_d, kp_q, ki_d, ki_q, Ldc, Lqc, psic,
                 id_ref, iq_ref, n_id, n_iq, n_w, out):
    """Run the imposed-speed closed loop; ``out`` columns: i_d, i_q (true at t_k), ω_el (at t_k), u_d, u_q."""
    n = id_ref.shape[0]
    i_d = 0.0
    i_q = 0.0
    int_d = 0.0
    int_q = 0.0
    h = Ts / n_sub
    for k in range(n):
        t = k * Ts
        w = w_final * min(t / t_ramp, 1.0) if t_ramp > 0.0 else w_final
        md = i_d + n_id[k]
        mq = i_q + n_iq[k]
        mw = w + n_w[k]
        ed = id_ref[k] - md
        eq = iq_ref[k] - mq
        int_d += Ts * ed
        int_q += Ts * eq
        ud = kp_d * ed + ki_d * int_d - mw * Lqc * mq
        uq = kp_q * eq + ki_q * int_q + mw * Ldc * md + mw * psic
        out[k, 0] = i_d
        out[k, 1] = i_q
        out[k, 2] = w
        out[k, 3] = ud
        out[k, 4] = uq
        for j in range(n_sub):
            tm = t + (j + 0.5) * h
            wm = w_final * min(tm / t_ramp, 1.0) if t_ramp > 0.0 else w_final
            a11 = -R / Ld
            a12 = wm * Lq / Ld
            a21 = -wm * Ld / Lq
            a22 = -R / Lq
            b0 = ud / Ld
            b1 = (uq - wm * psi) / Lq
            i_d, i_q = _expm_step(i_d, i_q, a11, a12, a21, a22, b0, b1, h)


_closed_loop_py = _closed_loop
# the same source as _closed_loop, with _expm_step bound to its compiled version
_closed_loop_nb = jit.bound_kernel(_closed_loop, '_closed_loop_nb',
                                   {'_expm_step': jit.kernel(_expm_step), 'min': min, 'range': range})


def simulate_imposed_speed(motor, loop, sample_time, duration, *, omega_final, ramp_time, id_ref, iq_ref,
                           noise=None, n_sub=10, seed=None, backend='numba'):
    """Closed-loop dq currents at an imposed speed ω_el(t) = min(t/ramp_time, 1)·omega_final (scenarios S3/S4).

    Parameters
    ----------
    motor : DqMotor
    loop : CurrentLoop
    sample_time, duration : float
        T_s and record length, s.
    omega_final, ramp_time : float
        Final electrical speed (rad/s) and ramp duration (s; 0 = constant speed).
    id_ref, iq_ref : array_like or float
        References per sample (A).
    noise : dict, optional
        ``{'current': σ_i (A), 'speed': σ_ω (rad/s)}``; the controller and the record see the noisy values.
    n_sub : int
        Exact sub-steps per sample (≥ 10).
    seed : int, optional

    Returns
    -------
    dict
        ``t``, ``i_d``, ``i_q``, ``omega_el``, ``omega`` (mechanical), ``u_d``, ``u_q`` (commanded = applied,
        over [t_k, t_{k+1})), ``theta`` (mechanical, from the true speed), ``i_d_true``, ``i_q_true``,
        ``omega_el_true``, ``i_d_ref``.
    """
    if not isinstance(motor, DqMotor) or not isinstance(loop, CurrentLoop):
        raise ConfigError('motor', 'must be a DqMotor and the loop a CurrentLoop')
    backend = cv.choice(backend, 'backend', jit.BACKENDS)
    Ts = cv.number(sample_time, 'sample_time', lo=0.0, lo_open=True)
    n = int(round(duration / Ts))
    id_ref = np.broadcast_to(np.asarray(id_ref, dtype=float), (n,)).copy()
    iq_ref = np.broadcast_to(np.asarray(iq_ref, dtype=float), (n,)).copy()
    noise = dict(noise or {})
    rng = np.random.default_rng(seed)
    s_i = noise.get('current', 0.0) or 0.0
    s_w = noise.get('speed', 0.0) or 0.0
    n_id = rng.normal(0.0, s_i, n) if s_i else np.zeros(n)
    n_iq = rng.normal(0.0, s_i, n) if s_i else np.zeros(n)
    n_w = rng.normal(0.0, s_w, n) if s_w else np.zeros(n)
    wb = 2.0 * math.pi * loop.bandwidth_hz
    out = np.zeros((n, 5))
    kernel = _closed_loop_nb if (backend == 'numba' and _closed_loop_nb is not None) else _closed_loop_py
    kernel(motor.R, motor.L_d, motor.L_q, motor.psi, Ts, int(n_sub), float(omega_final), float(ramp_time),
           wb * loop.L_dc, wb * loop.L_qc, wb * loop.R_c, wb * loop.R_c, loop.L_dc, loop.L_qc, loop.psi_c,
           id_ref, iq_ref, n_id, n_iq, n_w, out)
    t = np.arange(n) * Ts
    w_true = out[:, 2]
    theta_el = np.concatenate(([0.0], np.cumsum(0.5 * (w_true[1:] + w_true[:-1]) * Ts)))
    return {'t': t, 'i_d': out[:, 0] + n_id, 'i_q': out[:, 1] + n_iq, 'omega_el': w_true + n_w,
            'omega': (w_true + n_w) / motor.p, 'u_d': out[:, 3], 'u_q': out[:, 4], 'theta': theta_el / motor.p,
            'i_d_true': out[:, 0].copy(), 'i_q_true': out[:, 1].copy(), 'omega_el_true': w_true.copy(),
            'i_d_ref': id_ref}


def injection_run(params, *, duration=3.0, sample_time=1.25e-4, speed_final=150.0, ramp_time=1.0,
                  id_levels=(-2.0, 1.0), dwells=(5e-3, 10e-3, 20e-3), bandwidth_hz=150.0, speed_bandwidth_hz=5.0,
                  noise=None, seed=0, n_sub=4, model_error=0.0, load_torque=2.0):
    """d-axis current injection on the package's PMSM plant with free mechanics (the d-axis injection experiment).

    Parameters
    ----------
    params : robust_control_ros.pmsm.params.MotorParams
        The plant (ch13 motor by default in the package: the S4 machine).
    speed_final, ramp_time : float
        Mechanical speed target (rad/s) reached by a ramp; an outer PI sets i_q* to follow it.
    id_levels, dwells :
        The injected i_d* square wave (A) and its dwell set (s).
    bandwidth_hz, speed_bandwidth_hz : float
        Current- and speed-loop bandwidths.
    noise : dict, optional
        ``{'current': σ_i, 'speed': σ_ω (mechanical)}`` on what the controller sees and the record keeps.
    model_error : float
        Relative error of the controller's R, L_d, L_q, ψ (the decoupling uses wrong values, as in S3).
    load_torque : float
        Constant load torque from t = 0, N·m: it sets i_q, hence how well the coupling (L_q) is excited.

    Returns
    -------
    dict
        plant_state-like record (``t``, ``theta``, ``omega``, ``i_d``, ``i_q``, ``u_d``, ``u_q``) and the
        true currents.
    """
    from robust_control_ros.pmsm.plant import PmsmPlant, StepLoad
    rng = np.random.default_rng(seed)
    n = int(round(duration / sample_time))
    id_ref = injection_schedule(rng, id_levels, dwells, duration, sample_time)
    noise = dict(noise or {})
    s_i = noise.get('current', 0.0) or 0.0
    s_w = noise.get('speed', 0.0) or 0.0
    plant = PmsmPlant(params, n_sub=n_sub, load=StepLoad(T_L=load_torque, t_on=0.0, t_off=1e9))
    f = 1.0 + model_error
    R_c, Ldc, Lqc, psic = params.R * f, params.Ld * f, params.Lq * f, params.psi_f * f
    wb = 2.0 * math.pi * bandwidth_hz
    kt = params.P * params.psi_f
    ws = 2.0 * math.pi * speed_bandwidth_hz
    kp_w = ws * params.J / kt
    ki_w = kp_w * ws / 4.0
    rec = {k: np.zeros(n) for k in ('t', 'theta', 'omega', 'i_d', 'i_q', 'u_d', 'u_q', 'i_d_true', 'i_q_true',
                                    'omega_true')}
    int_d = int_q = int_w = 0.0
    P = params.P
    for k in range(n):
        x = plant.state
        t = plant.t
        md = x[2] + (rng.normal(0.0, s_i) if s_i else 0.0)
        mq = x[3] + (rng.normal(0.0, s_i) if s_i else 0.0)
        mw = x[1] + (rng.normal(0.0, s_w) if s_w else 0.0)
        w_ref = speed_final * min(t / ramp_time, 1.0)
        ew = w_ref - mw
        int_w += sample_time * ew
        iq_ref = max(-20.0, min(20.0, kp_w * ew + ki_w * int_w))
        ed = id_ref[k] - md
        eq = iq_ref - mq
        int_d += sample_time * ed
        int_q += sample_time * eq
        we = P * mw
        ud = wb * Ldc * ed + wb * R_c * int_d - we * Lqc * mq
        uq = wb * Lqc * eq + wb * R_c * int_q + we * Ldc * md + we * psic
        rec['t'][k], rec['theta'][k], rec['omega'][k] = t, x[0], mw
        rec['i_d'][k], rec['i_q'][k], rec['u_d'][k], rec['u_q'][k] = md, mq, ud, uq
        rec['i_d_true'][k], rec['i_q_true'][k], rec['omega_true'][k] = x[2], x[3], x[1]
        plant.step((ud, uq), sample_time)
    rec['i_d_ref'] = id_ref
    return rec
