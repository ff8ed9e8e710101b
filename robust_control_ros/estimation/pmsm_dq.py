"""Mercorelli's decoupling estimator of R_s, L_d(q), Φ ([M] Sec. 3, with the coupling gain identified).

Mode B (``decoupling_iv``, default).  The decoupled d axis (M-12/13) is a first-order RL circuit driven by
``u_d`` and by the coupling ``c = ω_el i_q``; exact ZOH sampling gives (the trapezoidal c mis-weights the
interval ends by only ±R T_s/(12 L_d))::

    i_d(k) = α i_d(k−1) + β u_d[k] + γ c(k),   c(k) = ½[ω(k) i_q(k) + ω(k−1) i_q(k−1)]
    α = exp(−T_s R/L_d),  β = (1 − α)/R,  γ = β L_q

so ``R = (1 − α)/β``, ``L_d = −R T_s/ln α`` (ZOH; ``T_s α/β`` for the implicit Euler of [M] eq. 14) and
``L_q = γ/β`` — the decoupling gain −F12/ω of [M] eq. (11) identified instead of cancelled.  Instruments are
the regressors delayed one more sample (``pmsm.iv_lag``), which removes the closed-loop noise bias of RLS.
The Diophantine matching of [M] eqs. (16)–(31) is not implemented: it yields the same two numbers
(once the sign of [M] eq. (29) is corrected), recovered here through (α, β).

Mode A (``mercorelli_faithful``): the literal scheme — the coupling is cancelled with the current L̂
(virtual decoupling ``v_d = u_d + ω L̂ i_q``) and [α, β(, c1)] is identified by RLS; kept for reproduction.

The flux follows from the q-axis equation (M-32c) through the observer (M-49c) in its implicit-Euler
form (M-50c), which cancels the derivative of the measured current ([M] Sec. 3.2, corrected).
"""
import math

import numpy as np

from robust_control_ros.estimation.dc_motor import numerical_jacobian

__all__ = ['ROLES', 'FluxObserver', 'algebraic_flux', 'ModeBModel', 'ModeAModel']

ROLES = ('u_d', 'u_q', 'i_d', 'i_q', 'omega_el')


class FluxObserver:
    """Flux observer (M-50c) with the package's speed gate and re-anchoring (the
    observer of [M] Sec. 3.2 needs ω_el ≠ 0).

    Parameters
    ----------
    k_app : float
        Observer gain, H; bandwidth at speed ω is K = k_app|ω|/L̂_q (rad/s).
    sample_time : float
        T_s, s.
    omega_min : float
        Gate: the observer runs only while |ω_el| ≥ ω_min (rad/s), since the algebraic flux error grows
        as 1/|ω| ([M] Remark 4); otherwise Φ̂ is held.
    psi0 : float
        Initial Φ̂, Wb.

    Notes
    -----
    η = Φ̂ + s k_app i_q with s = sign ω; implicit Euler of (M-49c) gives (M-50c), unconditionally stable
    for any k_app > 0 (the content of [M] Remark 5).  When the gate opens again, η is re-anchored on the
    held Φ̂ so that Φ̂ is continuous.
    """

    def __init__(self, k_app, sample_time, omega_min, psi0):
        self.k_app = float(k_app)
        self.Ts = float(sample_time)
        self.omega_min = float(omega_min)
        self.psi0 = float(psi0)
        self.reset()

    def reset(self):
        self.psi = self.psi0
        self.eta = None
        self._ka = 0.0
        self.updates = 0

    def update(self, u_q, i_d, i_q, omega, R, L_d, L_q, enabled=True):
        """Advance one sample; returns Φ̂ (Wb).  ``u_q`` is the voltage held on (t_{k−1}, t_k]."""
        if not enabled or abs(omega) < self.omega_min or not (L_q > 0.0):
            self.eta = None
            return self.psi
        ka = self.k_app if omega > 0.0 else -self.k_app
        if self.eta is None:
            self.eta = self.psi + ka * i_q
        elif (ka > 0.0) != (self._ka > 0.0):
            self.eta = self.psi + ka * i_q
        Ts = self.Ts
        num = (self.eta + Ts * ka * ka * omega * i_q / L_q + (Ts * ka / L_q) * (u_q - R * i_q)
               - Ts * ka * omega * (L_d / L_q) * i_d)
        self.eta = num / (1.0 + Ts * ka * omega / L_q)
        self._ka = ka
        self.psi = self.eta - ka * i_q
        self.updates += 1
        return self.psi


def algebraic_flux(u_q, i_d, i_q, omega, R, L_d, L_q, Ts):
    """Per-sample (M-32c) with a backward-difference derivative: Φ(k) = [u_q − R i_q − ω L_d i_d − L_q Δi_q/T_s]/ω.

    Arrays in, array out (NaN at k = 0); currents and speed as trapezoidal means of k and k−1, so that the
    voltage held on (t_{k−1}, t_k] meets the quantities of the same interval.
    """
    u_q, i_d, i_q, omega = (np.asarray(a, dtype=float) for a in (u_q, i_d, i_q, omega))
    out = np.full(u_q.size, np.nan)
    iq_m = 0.5 * (i_q[1:] + i_q[:-1])
    id_m = 0.5 * (i_d[1:] + i_d[:-1])
    w_m = 0.5 * (omega[1:] + omega[:-1])
    with np.errstate(divide='ignore', invalid='ignore'):
        out[1:] = (u_q[1:] - R * iq_m - w_m * L_d * id_m - L_q * np.diff(i_q) / Ts) / w_m
    return out


class ModeBModel:
    """Regression model of Mode B, θ = [α, β U_n/I_n, γ C_n/I_n] (the package's default method)."""

    plant_model = 'pmsm_dq'
    method = 'decoupling_iv'
    roles = ROLES
    required_roles = ROLES
    column_names = ('i_d(k-1)', 'u_d[k]', 'c(k)')
    names = ('R_s', 'L_d', 'L_q')
    units = ('Ohm', 'H', 'H')
    #: the coupling column is not a PE column (its correlation with u_d measures the load, not d-axis information)
    mandatory = (True, True, False)
    output_role = 'i_d'

    def __init__(self, config):
        self.config = config
        self.Ts = config.sample_time
        self.I_n = config['scale.current']
        self.U_n = config['scale.voltage']
        self.C_n = config['scale.coupling']
        self.lag = config['pmsm.iv_lag']
        self.batch_lag = self.lag + 1
        self.recover_zoh = config['pmsm.recover'] == 'zoh'
        self.isotropic = config['pmsm.isotropic']

    @property
    def online_lag(self):
        return self.lag + 1

    def output_scale(self):
        return self.I_n

    def extra_covariance(self, theta):
        return 0.0

    def online_reasons(self, entry):
        return ()

    def model_rules(self):
        return None

    def theta_scale(self):
        return np.array([1.0, self.I_n / self.U_n, self.I_n / self.C_n])

    def theta_from_physical(self, R, L_d, L_q):
        alpha = math.exp(-self.Ts * R / L_d)
        beta = (1.0 - alpha) / R
        return np.array([alpha, beta, beta * L_q]) / self.theta_scale()

    def initial_theta(self):
        c = self.config
        L_q0 = c['initial.Lq0'] if c['initial.Lq0'] is not None else c['initial.L0']
        return self.theta_from_physical(c['initial.R0'], c['initial.L0'], L_q0)

    # ------------------------------------------------------------------ rows
    def coupling(self, data):
        """c(k) = ½[ω(k)i_q(k) + ω(k−1)i_q(k−1)] (NaN at k = 0)."""
        p = data['omega_el'] * data['i_q']
        c = np.full(p.size, np.nan)
        c[1:] = 0.5 * (p[1:] + p[:-1])
        return c

    def rows(self, data, seg):
        a, b = seg
        k = np.arange(a + self.batch_lag, b)
        c = self.coupling(data) / self.C_n
        i_d = data['i_d'] / self.I_n
        u_d = data['u_d'] / self.U_n
        X = np.column_stack([i_d[k - 1], u_d[k], c[k]])
        return i_d[k], X, k

    def instruments(self, theta, data, seg):
        """z(k) = [i_d(k−L), u_d[k−L+1], c(k−L)], L = iv_lag (instruments free of the noise at k and k−1)."""
        a, b = seg
        k = np.arange(a + self.batch_lag, b)
        L = self.lag
        c = self.coupling(data) / self.C_n
        return np.column_stack([data['i_d'][k - L] / self.I_n, data['u_d'][k - L + 1] / self.U_n, c[k - L]])

    def simulate(self, theta, data, seg):
        """Predicted i_d (normalised) from u_d and the measured coupling: the [M] minimum-variance predictor."""
        from scipy.signal import lfilter
        a, b = seg
        k = np.arange(a + self.batch_lag, b)
        c = self.coupling(data) / self.C_n
        i_d = data['i_d'] / self.I_n
        exo = theta[1] * data['u_d'][k] / self.U_n + theta[2] * c[k]
        out, _ = lfilter([1.0], [1.0, -theta[0]], exo, zi=np.array([theta[0] * i_d[a + self.batch_lag - 1]]))
        return out

    # ------------------------------------------------------------------ recovery
    def physical_theta(self, theta):
        return np.asarray(theta, dtype=float) * self.theta_scale()

    def physical(self, theta):
        """[R_s, L_d, L_q] from normalised θ (NaN where undefined)."""
        alpha, beta, gamma = self.physical_theta(theta)
        if beta == 0.0:
            return np.array([math.nan] * 3)
        R = (1.0 - alpha) / beta
        if self.recover_zoh:
            L_d = -R * self.Ts / math.log(alpha) if 0.0 < alpha < 1.0 else math.nan
        else:
            L_d = self.Ts * alpha / beta
        return np.array([R, L_d, gamma / beta])

    def plausible(self, theta):
        alpha, beta, gamma = self.physical_theta(theta)
        if not (0.0 < alpha < 1.0 and beta > 0.0 and gamma > 0.0):
            return False
        return bool(np.all(self.physical(theta) > 0.0))

    def jacobian(self, theta):
        """∂[R, L_d, L_q]/∂θ_norm: the analytic derivatives of the recovery formulas, chained
        with the scales."""
        alpha, beta, gamma = self.physical_theta(theta)
        R = (1.0 - alpha) / beta
        dR = np.array([-1.0 / beta, -(1.0 - alpha) / beta ** 2, 0.0])
        if self.recover_zoh:
            la = math.log(alpha)
            dL = -self.Ts * (dR / la - np.array([R / (alpha * la * la), 0.0, 0.0]))
        else:
            dL = np.array([self.Ts / beta, -self.Ts * alpha / beta ** 2, 0.0])
        dLq = np.array([0.0, -gamma / beta ** 2, 1.0 / beta])
        return np.vstack([dR, dL, dLq]) * self.theta_scale()

    def recover(self, theta):
        theta = np.asarray(theta, dtype=float)
        ok = self.plausible(theta)
        values = self.physical(theta)
        if not ok:
            return values, np.full((3, 3), np.nan), False
        return values, self.jacobian(theta), True

    def rel_std_R(self, sigma2, zp, zz, theta):
        """Predicted relative std of R̂ from a window's Σzφᵀ, Σzzᵀ (2×2 [i_d, u_d] block)."""
        try:
            Ainv = np.linalg.inv(zp)
        except np.linalg.LinAlgError:
            return math.inf
        cov = sigma2 * (Ainv @ zz @ Ainv.T)
        alpha, beta, _ = self.physical_theta(theta)
        if not (beta > 0.0 and alpha < 1.0):
            return math.inf
        R = (1.0 - alpha) / beta
        g = np.array([-1.0 / beta, -(1.0 - alpha) / beta ** 2]) * self.theta_scale()[:2]
        var = float(g @ cov @ g)
        return math.sqrt(max(var, 0.0)) / R if R > 0.0 else math.inf


class ModeAModel:
    """Mode A (``mercorelli_faithful``): θ = [α, β U_n/I_n(, c1)] with v_d = u_d + c·L̂ ([M] Sec. 3.1)."""

    plant_model = 'pmsm_dq'
    method = 'mercorelli_faithful'
    names = ('R_s', 'L_dq')
    units = ('Ohm', 'H')
    roles = ROLES
    required_roles = ROLES
    output_role = 'i_d'

    def __init__(self, config):
        self.config = config
        self.Ts = config.sample_time
        self.I_n = config['scale.current']
        self.U_n = config['scale.voltage']
        self.els = config['pmsm.els']
        self.recover_zoh = config['pmsm.recover'] == 'zoh'
        self.column_names = ('i_d(k-1)', 'v_d[k]') + (('e+(k-1)',) if self.els else ())
        self.mandatory = (True, True) + ((False,) if self.els else ())
        self.online_lag = 1
        self.batch_lag = 1

    @property
    def n_theta(self):
        return 3 if self.els else 2

    def online_reasons(self, entry):
        return ()

    def extra_covariance(self, theta):
        return 0.0

    def theta_scale(self):
        s = [1.0, self.I_n / self.U_n]
        if self.els:
            s.append(1.0)
        return np.array(s)

    def initial_theta(self):
        """[M]'s implicit Euler (14): α0 = L0/(L0 + T_s R0), β0 = T_s/(L0 + T_s R0); c1 = 0."""
        c = self.config
        R0, L0 = c['initial.R0'], c['initial.L0']
        th = [L0 / (L0 + self.Ts * R0), self.Ts / (L0 + self.Ts * R0)]
        if self.els:
            th.append(0.0)
        return np.array(th) / self.theta_scale()

    def physical(self, theta):
        th = np.asarray(theta, dtype=float) * self.theta_scale()
        alpha, beta = th[0], th[1]
        if beta == 0.0:
            return np.array([math.nan, math.nan])
        R = (1.0 - alpha) / beta
        if self.recover_zoh:
            L = -R * self.Ts / math.log(alpha) if 0.0 < alpha < 1.0 else math.nan
        else:
            L = self.Ts * alpha / beta
        return np.array([R, L])

    def plausible(self, theta):
        th = np.asarray(theta, dtype=float) * self.theta_scale()
        if not (0.0 < th[0] < 1.0 and th[1] > 0.0):
            return False
        v = self.physical(theta)
        return bool(np.all(np.isfinite(v)) and np.all(v > 0.0))

    def recover(self, theta):
        theta = np.asarray(theta, dtype=float)
        ok = self.plausible(theta)
        values = self.physical(theta)
        if not ok:
            return values, np.full((2, theta.size), np.nan), False
        return values, numerical_jacobian(self.physical, theta), True
