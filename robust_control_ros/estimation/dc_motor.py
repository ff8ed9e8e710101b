"""The DC gear-motor identification problems of [BB] §IV-B as regression models.

``LockedRotorModel`` — eq. (10)-(11): locked rotor, ``y(k+1) = Φ y(k) + Γ0 u[k+1] + Γ1 u[k]`` with the
acquisition delay Δ inside Γ0, Γ1.  Reparametrised (better conditioned) as
``y(k) = Φ y(k−1) + Γ u[k−1] + Γ0 (u[k] − u[k−1])``, Γ = Γ0 + Γ1 = (1 − Φ)/R_a: the delay cancels in Γ, so
``R_a = (1 − Φ)/Γ`` and ``L_a = −R_a T_s/ln Φ`` do not depend on it; ``Δ = T_s + (L_a/R_a) ln(1 − R_a Γ0)``
is recovered as a diagnostic.

``MechanicalModel`` — eq. (12): free gear-motor from voltage to speed with L_a → 0,
``ω(k) = Φ ω(k−1) + Γ u[k−1] + Γ0 Δu[k]``, ``b_mg = [k_t(1 − Φ)/Γ − k_t²]/R_a``,
``J_mg = −k_t(1 − Φ) T_s/(R_a Γ ln Φ)`` with k_t and R_a known ([BB] eq. (12)).  Extension (``coulomb: true``):
[BB] neglects Coulomb friction in (12) and calibrates τ_c afterwards by the response RMSE; a Coulomb torque
−τ_c sign ω acts like the input offset −R_a τ_c/k_t sign ω, so the regressor ``sign ω(k−1)`` with
coefficient θ_c gives ``τ_c = −θ_c k_t/(R_a Γ)`` in the same fit.  Samples near standstill (stiction) are
then excluded (|ω| < ``limits.omega_stick``).

``InServiceModel`` — the package's experimental ``dc_motor_inservice`` extension: the electrical regression
of (11) on a running motor with the back-EMF as a further input, ``… − Γ k_t ω(k−1) + θ_Δω Δω(k)``, which
also yields ``k_t = −θ_ω/Γ``.  (The Δω column absorbs how the back-EMF is weighted inside the interval.)

All regressions are normalised by the scales (``scale.*`` settings); θ is in normalised units.
"""
import math

import numpy as np
from scipy.signal import lfilter

from robust_control_ros.estimation import codes

__all__ = ['numerical_jacobian', 'LockedRotorModel', 'MechanicalModel', 'InServiceModel', 'transitions',
           'distinct_levels']

_LN_TINY = 1e-300


def _zoh_inductance(R, pole, Ts):
    """L = −R T_s/ln Φ ([BB] after (11)); NaN outside 0 < Φ < 1."""
    if not (0.0 < pole < 1.0):
        return math.nan
    return -R * Ts / math.log(pole)


def _delay(pole, gamma_total, gamma0, Ts):
    """Δ = T_s + τ ln(1 − Γ0/K) with τ = −T_s/ln Φ and K = Γ/(1 − Φ) the DC gain (a diagnostic)."""
    if not (0.0 < pole < 1.0) or gamma_total == 0.0:
        return math.nan
    gain = gamma_total / (1.0 - pole)
    arg = 1.0 - gamma0 / gain
    if not arg > 0.0:
        return math.nan
    return Ts + (-Ts / math.log(pole)) * math.log(arg)


def numerical_jacobian(fun, x, rel_step=1e-7):
    """Central-difference Jacobian of ``fun`` at ``x`` with a relative step."""
    x = np.asarray(x, dtype=float)
    f0 = np.asarray(fun(x), dtype=float)
    J = np.empty((f0.size, x.size))
    for j in range(x.size):
        h = rel_step * max(abs(x[j]), 1e-8)
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        J[:, j] = (np.asarray(fun(xp), dtype=float) - np.asarray(fun(xm), dtype=float)) / (2.0 * h)
    return J


class _DcModel:
    """What the three DC problems share: first-order output with a voltage input, (Φ, Γ, Γ0, …)."""

    #: columns of φ after the output and the two voltage columns (names), set by subclasses
    extra_columns = ()
    output_role = 'current'
    #: lag (in entries) a batch row needs; online rows need one more for the delayed instruments of RIV
    batch_lag = 1

    def __init__(self, config):
        self.config = config
        self.Ts = config.sample_time
        self.U_n = config['scale.voltage']

    # -------------------------------------------------------------- scales and θ
    @property
    def n_theta(self):
        return 3 + len(self.extra_columns)

    @property
    def online_lag(self):
        return self.batch_lag + (1 if self.config['estimator'] == 'riv' else 0)

    def _y_scale(self):
        raise NotImplementedError

    def output_scale(self):
        """Scale of the output y (A or rad/s): y_phys = y_norm · scale."""
        return self._y_scale()

    def _extra_scales(self):
        return ()

    def theta_scale(self):
        """θ_phys = θ_norm · scale (element-wise)."""
        Y = self._y_scale()
        return np.array([1.0, Y / self.U_n, Y / self.U_n, *self._extra_scales()])

    def theta_from_physical(self, values):
        raise NotImplementedError

    # -------------------------------------------------------------- rows
    def _extra(self, data, k):
        """Extra regressor columns at entries ``k`` (array of indices), normalised."""
        return ()

    def rows(self, data, seg):
        """Batch rows of segment ``[a, b)``: ``(Y, X, k)`` normalised, rows k = a + batch_lag … b − 1."""
        a, b = seg
        k = np.arange(a + self.batch_lag, b)
        y = data[self.output_role] / self._y_scale()
        u = data['voltage'] / self.U_n
        X = np.column_stack([y[k - 1], u[k - 1], u[k] - u[k - 1], *self._extra(data, k)])
        return y[k], X, k

    def simulate(self, theta, data, seg):
        """Noise-free model output (normalised) over rows of ``seg`` from the measured first entry.

        The output regressor is replaced by its own simulation; the exogenous columns are the data.
        """
        a, b = seg
        k = np.arange(a + self.batch_lag, b)
        y = data[self.output_role] / self._y_scale()
        u = data['voltage'] / self.U_n
        exo = theta[1] * u[k - 1] + theta[2] * (u[k] - u[k - 1])
        for j, col in enumerate(self._extra(data, k)):
            exo = exo + theta[3 + j] * col
        zi = np.array([theta[0] * y[a + self.batch_lag - 1]])
        out, _ = lfilter([1.0], [1.0, -theta[0]], exo, zi=zi)
        return out

    def instruments(self, theta, data, seg):
        """Batch instruments: the simulated output in place of the measured one (``iv``)."""
        a, b = seg
        _, X, k = self.rows(data, seg)
        sim = self.simulate(theta, data, seg)
        Z = X.copy()
        first = data[self.output_role][a + self.batch_lag - 1] / self._y_scale()
        Z[:, 0] = np.concatenate(([first], sim[:-1]))
        return Z

    def online_row(self, hist):
        """``(y, φ, z)`` of the newest entry from the entry history (tuples ordered like ``roles``).

        ``z`` is None for RLS; for RIV it is φ with the output regressor delayed one more entry.
        """
        raise NotImplementedError

    # -------------------------------------------------------------- recovery
    def physical(self, theta):
        """Physical values from normalised θ (see ``names``)."""
        raise NotImplementedError

    def plausible(self, theta):
        """Plausible: 0 < Φ < 1 and Γ > 0 (and positive physical values)."""
        pole, gamma = theta[0], theta[1]
        if not (0.0 < pole < 1.0 and gamma > 0.0):
            return False
        values = self.physical(theta)
        return all(math.isfinite(v) for v in values[:self.n_positive]) and all(v > 0.0 for v in
                                                                                values[:self.n_positive])

    #: how many leading physical values must be positive
    n_positive = 2

    def recover(self, theta):
        """``(values, J, ok)``: physical values, their Jacobian w.r.t. normalised θ, plausibility."""
        theta = np.asarray(theta, dtype=float)
        ok = self.plausible(theta)
        values = np.asarray(self.physical(theta), dtype=float)
        if not ok:
            return values, np.full((values.size, theta.size), np.nan), False
        return values, numerical_jacobian(self.physical, theta), True

    def extra_covariance(self, theta):
        """Covariance added by uncertain known parameters (k_t, R_a for the mechanical problem)."""
        return 0.0

    def model_rules(self):
        """Rules of the model for :func:`~robust_control_ros.estimation.samples.align_record`."""
        return None

    def online_reasons(self, entry):
        """Model rules for one aligned online entry: tuple of rejection codes."""
        return ()

    def zero_current_mask(self, data):
        """ZERO_CURRENT: only for a commanded voltage (a measured one keeps the model valid), ``s·i ≤ i_min`` with s =
        sign u."""
        cfg = self.config
        if cfg['voltage_source'] != 'commanded':
            return None
        i_min = cfg['limits.i_min']
        if i_min is None:
            i_min = 0.02 * cfg.get('scale.current', 1.0)
        s = np.sign(np.nan_to_num(data['voltage']))
        return s * np.nan_to_num(data['current']) <= i_min

    def zero_current(self, u, i):
        cfg = self.config
        if cfg['voltage_source'] != 'commanded':
            return False
        i_min = cfg['limits.i_min']
        if i_min is None:
            i_min = 0.02 * cfg.get('scale.current', 1.0)
        s = 1.0 if u > 0 else (-1.0 if u < 0 else 0.0)
        return s * i <= i_min


class LockedRotorModel(_DcModel):
    """[BB] eq. (10)-(11), plugin ``dc_locked_rotor``: θ = [Φ_e, Γ, Γ0]; values R_a (Ω), L_a (H), Δ (s)."""

    plant_model = 'dc_locked_rotor'
    roles = ('voltage', 'current', 'speed')
    required_roles = ('voltage', 'current')
    names = ('R_a', 'L_a', 'delay')
    units = ('Ohm', 'H', 's')
    column_names = ('i(k-1)', 'u[k-1]', 'du[k]')
    mandatory = (True, True, True)

    def __init__(self, config):
        super().__init__(config)
        self.I_n = config['scale.current']

    def _y_scale(self):
        return self.I_n

    def theta_from_physical(self, values):
        R, L = values[0], values[1]
        pole = math.exp(-self.Ts * R / L)
        gamma = (1.0 - pole) / R
        return np.array([pole, gamma, gamma]) / self.theta_scale()

    def initial_theta(self):
        return self.theta_from_physical((self.config['initial.R0'], self.config['initial.L0']))

    def physical(self, theta):
        pole, gamma, gamma0 = np.asarray(theta, dtype=float) * self.theta_scale()
        R = (1.0 - pole) / gamma if gamma != 0.0 else math.nan
        L = _zoh_inductance(R, pole, self.Ts)
        return np.array([R, L, _delay(pole, gamma, gamma0, self.Ts)])

    def online_row(self, hist):
        u1, i1, _ = hist[-2]
        u0, i0, _ = hist[-1]
        In, Un = self.I_n, self.U_n
        phi = np.array([i1 / In, u1 / Un, (u0 - u1) / Un])
        if self.config['estimator'] == 'riv':
            z = np.array([hist[-3][1] / In, u1 / Un, (u0 - u1) / Un])
            return i0 / In, phi, z
        return i0 / In, phi, None

    def model_rules(self):
        omega_lock = self.config['limits.omega_lock']

        def rules(data, valid):
            out = {}
            zc = self.zero_current_mask(data)
            if zc is not None:
                out[codes.ZERO_CURRENT] = zc
            if omega_lock is not None and 'speed' in data:
                out[codes.ROTOR_NOT_LOCKED] = np.abs(np.nan_to_num(data['speed'])) > omega_lock
            return out
        return rules

    def online_reasons(self, entry):
        u, i, w = entry
        out = []
        if self.zero_current(u, i):
            out.append(codes.ZERO_CURRENT)
        lock = self.config['limits.omega_lock']
        if lock is not None and math.isfinite(w) and abs(w) > lock:
            out.append(codes.ROTOR_NOT_LOCKED)
        return tuple(out)


class MechanicalModel(_DcModel):
    """[BB] eq. (12), plugin ``dc_mechanical``: θ = [Φ_m, Γ, Γ0(, θ_c)]; values b_mg, J_mg, Δ (, τ_c)."""

    plant_model = 'dc_mechanical'
    roles = ('voltage', 'current', 'speed')
    required_roles = ('voltage', 'speed')
    output_role = 'speed'
    mandatory = (True, True, True, False)

    def __init__(self, config):
        super().__init__(config)
        self.W_n = config['scale.speed']
        self.coulomb = config['coulomb']
        self.k_t = config['known.k_t']
        self.R_a = config['known.R_a']
        self.k_t_std = config['known.k_t_std']
        self.R_a_std = config['known.R_a_std']
        self.extra_columns = ('sign(w(k-1))',) if self.coulomb else ()
        self.names = ('b_mg', 'J_mg', 'delay') + (('tau_c',) if self.coulomb else ())
        self.units = ('N m s/rad', 'kg m^2', 's') + (('N m',) if self.coulomb else ())
        self.column_names = ('w(k-1)', 'u[k-1]', 'du[k]') + self.extra_columns
        self.mandatory = (True, True, True) + ((False,) if self.coulomb else ())

    def _y_scale(self):
        return self.W_n

    def _extra_scales(self):
        return (self.W_n,) if self.coulomb else ()

    def _extra(self, data, k):
        if not self.coulomb:
            return ()
        return (np.sign(data['speed'][k - 1]),)

    def _physical_with(self, theta, k_t, R_a):
        th = np.asarray(theta, dtype=float) * self.theta_scale()
        pole, gamma, gamma0 = th[0], th[1], th[2]
        if gamma == 0.0 or not (0.0 < pole < 1.0):
            return np.full(len(self.names), math.nan)
        b = (k_t * (1.0 - pole) / gamma - k_t * k_t) / R_a
        J = -k_t * (1.0 - pole) * self.Ts / (R_a * gamma * math.log(pole))
        out = [b, J, _delay(pole, gamma, gamma0, self.Ts)]
        if self.coulomb:
            out.append(-th[3] * k_t / (R_a * gamma))
        return np.array(out)

    def physical(self, theta):
        return self._physical_with(theta, self.k_t, self.R_a)

    #: b_mg may be small; J_mg must be positive (b ≥ 0 is checked separately, b ≈ 0 is plausible)
    n_positive = 0

    def plausible(self, theta):
        th = np.asarray(theta, dtype=float) * self.theta_scale()
        if not (0.0 < th[0] < 1.0 and th[1] > 0.0):
            return False
        values = self.physical(theta)
        return math.isfinite(values[1]) and values[1] > 0.0 and math.isfinite(values[0])

    def theta_from_physical(self, values):
        b, J = values[0], values[1]
        tau_c = values[3] if self.coulomb and len(values) > 3 else 0.0
        k_t, R = self.k_t, self.R_a
        a = (b * R + k_t * k_t) / (J * R)
        gain = k_t / (b * R + k_t * k_t)
        pole = math.exp(-a * self.Ts)
        gamma = gain * (1.0 - pole)
        th = [pole, gamma, gamma]
        if self.coulomb:
            th.append(-gamma * R * tau_c / k_t)
        return np.array(th) / self.theta_scale()

    def initial_theta(self):
        return self.theta_from_physical((self.config['initial.b0'], self.config['initial.J0']))

    def extra_covariance(self, theta):
        """Known-parameter covariance: J_k σ_k² J_kᵀ + J_R σ_R² J_Rᵀ for the known k_t and R_a."""
        cov = 0.0
        if self.k_t_std > 0.0:
            Jk = numerical_jacobian(lambda x: self._physical_with(theta, x[0], self.R_a), [self.k_t])
            cov = cov + self.k_t_std ** 2 * (Jk @ Jk.T)
        if self.R_a_std > 0.0:
            Jr = numerical_jacobian(lambda x: self._physical_with(theta, self.k_t, x[0]), [self.R_a])
            cov = cov + self.R_a_std ** 2 * (Jr @ Jr.T)
        return cov

    def b_share(self, b):
        """b R_a/(b R_a + k_t²): the share of viscous friction in the speed pole (warned about when small)."""
        return b * self.R_a / (b * self.R_a + self.k_t ** 2)

    def online_row(self, hist):
        u1, _, w1 = hist[-2]
        u0, _, w0 = hist[-1]
        Wn, Un = self.W_n, self.U_n
        cols = [w1 / Wn, u1 / Un, (u0 - u1) / Un]
        if self.coulomb:
            cols.append(float(np.sign(w1)))
        phi = np.array(cols)
        if self.config['estimator'] == 'riv':
            w2 = hist[-3][2]
            z = phi.copy()
            z[0] = w2 / Wn
            if self.coulomb:
                z[3] = float(np.sign(w2))
            return w0 / Wn, phi, z
        return w0 / Wn, phi, None

    def model_rules(self):
        stick = self.config['limits.omega_stick']

        def rules(data, valid):
            out = {}
            zc = self.zero_current_mask(data) if 'current' in data else None
            if zc is not None:
                out[codes.ZERO_CURRENT] = zc
            if self.coulomb:
                out[codes.STICTION] = np.abs(np.nan_to_num(data['speed'])) < stick
            return out
        return rules

    def online_reasons(self, entry):
        u, i, w = entry
        out = []
        if math.isfinite(i) and self.zero_current(u, i):
            out.append(codes.ZERO_CURRENT)
        if self.coulomb and abs(w) < self.config['limits.omega_stick']:
            out.append(codes.STICTION)
        return tuple(out)


class InServiceModel(_DcModel):
    """Extension ``dc_motor_inservice``: θ = [Φ_e, Γ, Γ0, θ_ω, θ_Δω]; values R_a, L_a, k_t."""

    plant_model = 'dc_motor_inservice'
    roles = ('voltage', 'current', 'speed')
    required_roles = ('voltage', 'current', 'speed')
    names = ('R_a', 'L_a', 'k_t')
    units = ('Ohm', 'H', 'N m/A')
    extra_columns = ('w(k-1)', 'dw[k]')
    column_names = ('i(k-1)', 'u[k-1]', 'du[k]', 'w(k-1)', 'dw[k]')
    mandatory = (True, True, True, True, False)
    n_positive = 3

    def __init__(self, config):
        super().__init__(config)
        self.I_n = config['scale.current']
        self.W_n = config['scale.speed']

    def _y_scale(self):
        return self.I_n

    def _extra_scales(self):
        return (self.I_n / self.W_n, self.I_n / self.W_n)

    def _extra(self, data, k):
        w = data['speed'] / self.W_n
        return (w[k - 1], w[k] - w[k - 1])

    def physical(self, theta):
        pole, gamma, _, th_w, _ = np.asarray(theta, dtype=float) * self.theta_scale()
        R = (1.0 - pole) / gamma if gamma != 0.0 else math.nan
        return np.array([R, _zoh_inductance(R, pole, self.Ts), -th_w / gamma if gamma != 0.0 else math.nan])

    def theta_from_physical(self, values):
        R, L, k_t = values
        pole = math.exp(-self.Ts * R / L)
        gamma = (1.0 - pole) / R
        return np.array([pole, gamma, gamma, -gamma * k_t, 0.0]) / self.theta_scale()

    def initial_theta(self):
        c = self.config
        return self.theta_from_physical((c['initial.R0'], c['initial.L0'], c['initial.k_t0']))

    def online_row(self, hist):
        u1, i1, w1 = hist[-2]
        u0, i0, w0 = hist[-1]
        In, Un, Wn = self.I_n, self.U_n, self.W_n
        phi = np.array([i1 / In, u1 / Un, (u0 - u1) / Un, w1 / Wn, (w0 - w1) / Wn])
        if self.config['estimator'] == 'riv':
            z = phi.copy()
            z[0] = hist[-3][1] / In
            return i0 / In, phi, z
        return i0 / In, phi, None

    def model_rules(self):
        def rules(data, valid):
            zc = self.zero_current_mask(data)
            return {} if zc is None else {codes.ZERO_CURRENT: zc}
        return rules

    def online_reasons(self, entry):
        u, i, _ = entry
        return (codes.ZERO_CURRENT,) if self.zero_current(u, i) else ()


def transitions(voltage, threshold):
    """Number of input steps |u[k] − u[k−1]| > threshold (dc_locked_rotor excitation check)."""
    u = np.asarray(voltage, dtype=float)
    d = np.abs(np.diff(u))
    return int(np.count_nonzero(np.nan_to_num(d) > threshold))


def distinct_levels(voltage, tolerance, min_dwell):
    """Number of distinct steady voltage levels held ≥ ``min_dwell`` samples (dc_mechanical excitation check)."""
    u = np.asarray(voltage, dtype=float)
    u = u[np.isfinite(u)]
    if u.size == 0:
        return 0
    levels = []
    start = 0
    for k in range(1, u.size + 1):
        if k == u.size or abs(u[k] - u[start]) > tolerance:
            if k - start >= min_dwell:
                level = float(np.mean(u[start:k]))
                if all(abs(level - other) > tolerance for other in levels):
                    levels.append(level)
            start = k
    return len(levels)
