"""Boom-barrier plant simulator: DC motor, phase-controlled driver, gearbox, bar with spring and end stops.

One call of :meth:`BarrierPlant.step` integrates one PWM / control period [kT, (k+1)T) with the duty
cycle held. The driver is either the switched circuit of eq. (13) (``mode='switched'``, the "truth"
of the evaluation), the paper's period average (14) (``'paper_avg'``) or the ideal-diode average
(``'ideal_avg'``, not in the paper). Friction is Karnopp stick-slip and the end stops are plastic by default
(package rules, not in the paper).

The per-period integrator is one function written in the subset of Python that numba compiles; the
``'python'`` backend runs the very same source uncompiled, as a slow reference for unit tests.
"""
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros import jit
from robust_control_ros.barrier.driver import rectified_voltage
from robust_control_ros.barrier.params import BarrierParams
from robust_control_ros.errors import CommandError, ConfigError

__all__ = ['MODES', 'SPEED_SENSORS', 'DEFAULT_N_SUB', 'CONTACTS', 'KARNOPP_EPS', 'THETA_OPEN_STOP',
           'BarrierMeasurement', 'BarrierState', 'Impact', 'PeriodRecord', 'BarrierPlant']


MODES = ('switched', 'paper_avg', 'ideal_avg')
SPEED_SENSORS = ('ideal', 'enc')
DEFAULT_N_SUB = {'switched': 1000, 'paper_avg': 100, 'ideal_avg': 100}
CONTACTS = (None, 'closed', 'open')

#: Speed below which the motor counts as at rest for the Karnopp friction logic, rad/s.
KARNOPP_EPS = 1e-9
#: Bar angle of the open end stop, rad (0 ≤ θ ≤ π/2).
THETA_OPEN_STOP = 0.5 * math.pi

_FREE, _CLOSED, _OPEN = 0, 1, 2
_MODE_CODE = {'switched': 0, 'paper_avg': 1, 'ideal_avg': 2}

# Layout of the constant vector handed to the integrator.
(_R_A, _K_T, _V_HAT, _V_D, _T, _N_G, _J_TOT, _B_MG, _B_S_M, _TAU_C, _K_S, _LS_REST, _DL, _D2L2, _COS_C, _SIN_C,
 _G, _TAU_W0, _TAU_W1, _F_W, _E_R, _TH_OPEN, _DECAY, _H, _NG_ETA, _N_CONST) = range(26)


@dataclass(frozen=True)
class BarrierMeasurement:
    """Sensed motor angle (rad) and speed (rad/s) at a period start."""

    theta_m: float
    omega_m: float


@dataclass(frozen=True)
class BarrierState:
    """True plant state at time t (s): current (A), motor angle (rad) and speed (rad/s), bar angle and speed,
    and ``contact`` ∈ {'closed', 'open', None} (resting on an end stop, or free)."""

    t: float
    i_a: float
    theta_m: float
    omega_m: float
    theta_bar: float
    omega_bar: float
    contact: str


@dataclass(frozen=True)
class Impact:
    """Contact with the open stop: time (s, sub-step resolution), bar speed just before it (rad/s) and the
    corresponding tip speed l_a ω (m/s) (docs/evaluation.md)."""

    t: float
    omega_bar: float
    tip_speed: float


@dataclass(frozen=True)
class PeriodRecord:
    """What one period [t, t + T) produced.

    Attributes
    ----------
    t : float
        Period start kT, s.
    delta_applied : float
        Duty cycle actually applied in this period (after the actuation delay).
    i_mean, i_max : float
        Mean and largest instantaneous armature current over the period, A.
    u_a_mean : float
        Mean terminal voltage over the period, V (the model's ū in the averaged modes).
    e_a, theta_m, omega_m, theta_bar, contact :
        Back-EMF (V), motor angle (rad), motor speed (rad/s), bar angle (rad) and contact at t.
    impact : Impact or None
        The first contact with the open stop during this period, if any.
    """

    t: float
    delta_applied: float
    i_mean: float
    i_max: float
    u_a_mean: float
    e_a: float
    theta_m: float
    omega_m: float
    theta_bar: float
    contact: str
    impact: Impact


def _integrate_period(x, P, vplus, delta, mode, t0, out):
    """Advance the state ``x = [i_a, θ_m, ω_m, contact]`` over one period with duty ``delta``.

    Fixed sub-step h = T/n_sub (n_sub = len(vplus)); ``vplus[j]`` is v+ at the midpoint of sub-step j.
    Writes ``out = [mean i, max i, mean u_a, hit flag, hit time, motor speed at hit]``.

    Per sub-step:

    1. e = k_t ω; driving voltage u_d from the gate at the sub-step midpoint (switched) or the
       period-average voltage (14) / ideal average re-evaluated with the current e.
    2. Exact exponential current update with u_d, e frozen, projected on i ≥ 0; in the switched mode
       a zero current stays zero while u_d ≤ e (the terminal floats at e).
    3. Semi-implicit Euler of the mechanics with Karnopp friction and the end stops; with a restitution
       e_r > 0 the bar bounces and enters contact only once |ω_m| ≤ ε_ω at the stop.
    """
    R_a = P[_R_A]
    k_t = P[_K_T]
    V_hat = P[_V_HAT]
    V_D = P[_V_D]
    N_g = P[_N_G]
    J = P[_J_TOT]
    b_mg = P[_B_MG]
    b_s_m = P[_B_S_M]
    tau_c = P[_TAU_C]
    k_s = P[_K_S]
    ls_rest = P[_LS_REST]
    dl = P[_DL]
    d2l2 = P[_D2L2]
    cos_c = P[_COS_C]
    sin_c = P[_SIN_C]
    G = P[_G]
    tau_w0 = P[_TAU_W0]
    tau_w1 = P[_TAU_W1]
    w_wind = 2.0 * math.pi * P[_F_W]
    e_r = P[_E_R]
    th_open = P[_TH_OPEN]
    decay = P[_DECAY]
    h = P[_H]
    ng_eta = P[_NG_ETA]
    n_sub = len(vplus)

    i = x[0]
    th = x[1]
    w = x[2]
    contact = int(x[3])
    t_on = (1.0 - delta) * P[_T]
    paper_on = V_hat / math.pi * (1.0 - math.cos(math.pi * delta))
    i_sum = 0.0
    i_max = 0.0
    ua_sum = 0.0
    hit = 0.0
    t_hit = 0.0
    w_hit = 0.0

    for j in range(n_sub):
        tau = (j + 0.5) * h
        e = k_t * w
        # -- electrical sub-step
        if mode == 0:
            if tau >= t_on:
                ud = vplus[j]
            else:
                ud = -V_D
            if i > 0.0 or ud > e:
                i_ss = (ud - e) / R_a
                i = i_ss + (i - i_ss) * decay
                if i < 0.0:
                    i = 0.0
                ua = ud
            else:
                ua = e
        else:
            if mode == 1:
                ua = e * (1.0 - delta) + paper_on
            else:
                ec = min(max(e, 0.0), V_hat)
                p = math.asin(ec / V_hat)
                dm = p / math.pi
                dc = min(max(delta, dm), 1.0 - dm)
                ua = (e * (1.0 - dc) + V_hat / math.pi * (1.0 - math.cos(math.pi * dc))
                      + V_hat / math.pi * (p * math.sin(p) + math.cos(p) - 1.0))
            i_ss = (ua - e) / R_a
            i = i_ss + (i - i_ss) * decay
            if i < 0.0:
                i = 0.0
        # -- mechanism torque at the motor shaft
        thb = N_g * th
        c_th = math.cos(thb)
        s_th = math.sin(thb)
        cos_g = cos_c * c_th + sin_c * s_th
        sin_g = sin_c * c_th - cos_c * s_th
        l_s = math.sqrt(d2l2 - 2.0 * dl * cos_g)
        arm = dl * sin_g / l_s
        tau_r = k_s * (ls_rest - l_s) * arm + G * c_th
        tau_w = tau_w0
        if tau_w1 != 0.0:
            tau_w += tau_w1 * math.sin(w_wind * (t0 + tau))
        tau_net = k_t * i - (tau_r + tau_w) * ng_eta - (b_mg + b_s_m * arm * arm) * w
        # -- mechanics: contact, Karnopp friction, stops
        if contact == _OPEN:
            if tau_net < -tau_c:
                w = h * (tau_net + tau_c) / J
                th += h * w
                contact = _FREE
        elif contact == _CLOSED:
            if tau_net > tau_c:
                w = h * (tau_net - tau_c) / J
                th += h * w
                contact = _FREE
        else:
            if abs(w) > KARNOPP_EPS:
                sgn = 1.0 if w > 0.0 else -1.0
                w_new = w + h * (tau_net - tau_c * sgn) / J
                if w_new * sgn < 0.0:
                    w_new = 0.0
            elif abs(tau_net) <= tau_c:
                w_new = 0.0
            elif tau_net > 0.0:
                w_new = h * (tau_net - tau_c) / J
            else:
                w_new = h * (tau_net + tau_c) / J
            th_new = th + h * w_new
            if th_new >= th_open and w_new > 0.0:
                if hit == 0.0:
                    hit = 1.0
                    t_hit = t0 + j * h + (th_open - th) / w_new
                    w_hit = w_new
                th = th_open
                if abs(e_r * w_new) <= KARNOPP_EPS:
                    w = 0.0
                    contact = _OPEN
                else:
                    w = -e_r * w_new
            elif th_new <= 0.0 and w_new < 0.0:
                th = 0.0
                if abs(e_r * w_new) <= KARNOPP_EPS:
                    w = 0.0
                    contact = _CLOSED
                else:
                    w = -e_r * w_new
            else:
                th = th_new
                w = w_new
                if abs(w) <= KARNOPP_EPS:
                    if th >= th_open:
                        contact = _OPEN
                    elif th <= 0.0:
                        contact = _CLOSED
        i_sum += i
        ua_sum += ua
        if i > i_max:
            i_max = i

    x[0] = i
    x[1] = th
    x[2] = w
    x[3] = float(contact)
    out[0] = i_sum / n_sub
    out[1] = i_max
    out[2] = ua_sum / n_sub
    out[3] = hit
    out[4] = t_hit
    out[5] = w_hit


_integrate_period_py = _integrate_period
_integrate_period_nb = jit.kernel(_integrate_period, fastmath=False) if jit.numba is not None else None


class BarrierPlant:
    """Simulated boom barrier, stepped once per PWM period (plant (9), driver (13)/(14)).

    Parameters
    ----------
    params : BarrierParams
        The plant's true parameters (apply a mismatch with :meth:`BarrierParams.with_mismatch`).
    mode : {'switched', 'paper_avg', 'ideal_avg'}
        Driver model: switched circuit (13), paper's average (14), or ideal-diode average (not in the paper).
    n_sub : int, optional
        Sub-steps per period, in [1, 100000]; default 1000 for 'switched', 100 for the averages.
    wind : (float, float, float)
        (τ_w0 [N m], τ_w1 [N m], f_w [Hz]): τ_w(t) = τ_w0 + τ_w1 sin(2π f_w t) at the bar, positive
        opposing opening. Torques in [-1000, 1000] N m, f_w in [0, 50] Hz.
    restitution : float
        End-stop restitution e_r ∈ [0, 0.3]; 0 (default) is a plastic stop.
    speed_meas : {'ideal', 'enc'}
        Speed sensing: the true ω_m, or the encoder position difference over the last period with
        ω̂_0 = 0.
    cpr : int, optional
        Encoder counts per motor revolution in [1, 1e7]; the angle is quantised as
        floor(θ_m cpr / 2π) 2π / cpr. None = exact angle.
    delay : int
        Actuation delay in periods, in [0, 10]: with 1 the δ given at k is applied in period k+1 and
        δ = 0 in period 0.
    backend : {'numba', 'python'}
        Compiled per-period integrator, or the same code interpreted (slow; use a small n_sub).

    Raises
    ------
    ConfigError
        Naming the offending option.

    Attributes
    ----------
    k : int
        Index of the next period to integrate; ``t = k T``.
    first_open_contact : Impact or None
        The first contact with the open stop since the last reset.
    """

    def __init__(self, params, *, mode='switched', n_sub=None, wind=(0.0, 0.0, 0.5), restitution=0.0,
                 speed_meas='ideal', cpr=None, delay=0, backend='numba'):
        if not isinstance(params, BarrierParams):
            raise ConfigError('params', f'must be a BarrierParams, got {type(params).__name__}')
        self.params = params
        self.mode = cv.choice(mode, 'mode', MODES)
        self.n_sub = DEFAULT_N_SUB[mode] if n_sub is None else cv.integer(n_sub, 'n_sub', lo=1, hi=100000)
        if isinstance(wind, (str, bytes)) or not hasattr(wind, '__len__') or len(wind) != 3:
            raise ConfigError('wind', f'must be (tau_w0, tau_w1, f_w), got {wind!r}')
        self.wind = (cv.number(wind[0], 'wind.tau_w0', lo=-1000.0, hi=1000.0, unit='N m'),
                     cv.number(wind[1], 'wind.tau_w1', lo=-1000.0, hi=1000.0, unit='N m'),
                     cv.number(wind[2], 'wind.f_w', lo=0.0, hi=50.0, unit='Hz'))
        self.restitution = cv.number(restitution, 'restitution', lo=0.0, hi=0.3)
        self.speed_meas = cv.choice(speed_meas, 'speed_meas', SPEED_SENSORS)
        self.cpr = None if cpr is None else cv.integer(cpr, 'cpr', lo=1, hi=10 ** 7)
        self.delay = cv.integer(delay, 'delay', lo=0, hi=10)
        self.backend = jit.checked_backend(backend, _integrate_period_nb)
        self.T = params.T
        self._mode_code = _MODE_CODE[self.mode]
        self._const = self._constants()
        tau_mid = (np.arange(self.n_sub) + 0.5) * (self.T / self.n_sub)
        self._vplus = np.ascontiguousarray(rectified_voltage(params, tau_mid), dtype=float)
        if self.backend == 'numba':
            self._kernel = _integrate_period_nb
            self._P = self._const
            self._vp = self._vplus
            # load (or compile) the integrator now, so that the first real step is as cheap as the others
            self._kernel(np.array([0.0, 0.0, 0.0, float(_CLOSED)]), self._P, self._vp[:1], 0.0, self._mode_code,
                         0.0, np.zeros(6))
        else:
            self._kernel = _integrate_period_py
            self._P = self._const.tolist()
            self._vp = self._vplus.tolist()
        self.reset()

    def _constants(self):
        p = self.params
        h = p.T / self.n_sub
        c = p.beta - p.phi + math.pi
        P = np.zeros(_N_CONST)
        P[_R_A], P[_K_T], P[_V_HAT], P[_V_D], P[_T] = p.R_a, p.k_t, p.V_hat, p.V_D, p.T
        P[_N_G], P[_J_TOT], P[_B_MG], P[_B_S_M] = p.N_g, p.J_tot, p.b_mg, p.b_s * p.N_g ** 2 / p.eta
        P[_TAU_C], P[_K_S], P[_LS_REST] = p.tau_c, p.k_s, p.l_s0 + p.s0
        P[_DL], P[_D2L2], P[_COS_C], P[_SIN_C] = p.d * p.l_l, p.d ** 2 + p.l_l ** 2, math.cos(c), math.sin(c)
        P[_G], P[_TAU_W0], P[_TAU_W1], P[_F_W] = p.G, self.wind[0], self.wind[1], self.wind[2]
        P[_E_R], P[_TH_OPEN] = self.restitution, THETA_OPEN_STOP / p.N_g
        P[_DECAY], P[_H], P[_NG_ETA] = math.exp(-p.R_a * h / p.L_a), h, p.N_g / p.eta
        return P

    # ------------------------------------------------------------------ state
    def reset(self, *, theta_m=0.0, omega_m=0.0, i_a=0.0):
        """Back to t = 0, by default with no current and the bar at rest on the closed stop.

        Parameters
        ----------
        theta_m : float
            Initial motor angle, rad, with the bar angle N_g θ_m in [0, π/2].
        omega_m : float
            Initial motor speed, rad/s.
        i_a : float
            Initial armature current, A, ≥ 0.

        Raises
        ------
        ConfigError
            Naming ``theta_m``, ``omega_m`` or ``i_a`` for a value out of range.

        Notes
        -----
        A bar at rest on a stop starts in contact with it; anywhere else it starts free.
        """
        theta_open_m = THETA_OPEN_STOP / self.params.N_g
        theta_m = cv.number(theta_m, 'theta_m', lo=0.0, hi=theta_open_m, unit='rad')
        omega_m = cv.number(omega_m, 'omega_m', lo=-1e5, hi=1e5, unit='rad/s')
        i_a = cv.number(i_a, 'i_a', lo=0.0, hi=1e4, unit='A')
        contact = _FREE
        if omega_m == 0.0 and theta_m == 0.0:
            contact = _CLOSED
        elif omega_m == 0.0 and theta_m == theta_open_m:
            contact = _OPEN
        self.k = 0
        self._x = np.array([i_a, theta_m, omega_m, float(contact)])
        self._out = np.zeros(6)
        self._theta_meas_prev = self._quantised(theta_m)
        self._pending = deque([0.0] * self.delay)
        self.first_open_contact = None

    @property
    def t(self):
        """Current time k T, s."""
        return self.k * self.T

    @property
    def state(self):
        """True state at t, :class:`BarrierState`."""
        i, th, w, contact = (float(v) for v in self._x)
        return BarrierState(self.t, i, th, w, self.params.N_g * th, self.params.N_g * w, CONTACTS[int(contact)])

    def _quantised(self, theta_m):
        if self.cpr is None:
            return theta_m
        step = 2.0 * math.pi / self.cpr
        return math.floor(theta_m / step) * step

    def measure(self):
        """Sensed angle and speed at t (sensing options).

        Returns
        -------
        BarrierMeasurement
            θ̂_m, quantised if ``cpr`` is set, and ω̂_m: the true speed ('ideal') or
            (θ̂_m(t) − θ̂_m(t − T))/T ('enc', 0 at k = 0). Calling it twice gives the same values.
        """
        theta = self._quantised(float(self._x[1]))
        if self.speed_meas == 'ideal':
            omega = float(self._x[2])
        elif self.k == 0:
            omega = 0.0
        else:
            omega = (theta - self._theta_meas_prev) / self.T
        return BarrierMeasurement(theta, omega)

    # ------------------------------------------------------------------ integration
    def step(self, delta):
        """Integrate the period [kT, (k+1)T) and advance k.

        Parameters
        ----------
        delta : float
            Duty cycle in [0, 1] computed at kT (applied now, or ``delay`` periods later).

        Returns
        -------
        PeriodRecord

        Raises
        ------
        CommandError
            If delta is not a finite number in [0, 1]; the state is then unchanged.
        """
        if isinstance(delta, (bool, np.bool_)):
            raise CommandError(f'duty cycle must be a number in [0, 1], got {delta!r}')
        try:
            delta = float(delta)
        except (TypeError, ValueError):
            raise CommandError(f'duty cycle must be a number in [0, 1], got {delta!r}') from None
        if not (math.isfinite(delta) and 0.0 <= delta <= 1.0):
            raise CommandError(f'duty cycle must be a finite number in [0, 1], got {delta!r}')
        if self.delay:
            self._pending.append(delta)
            applied = self._pending.popleft()
        else:
            applied = delta
        t0 = self.t
        x = self._x
        th0, w0, c0 = float(x[1]), float(x[2]), int(x[3])
        self._theta_meas_prev = self._quantised(th0)
        out = self._integrate(applied, t0)
        impact = None
        if out[3] > 0.0:
            omega_bar = self.params.N_g * out[5]
            impact = Impact(float(out[4]), float(omega_bar), float(self.params.l_a * omega_bar))
            if self.first_open_contact is None:
                self.first_open_contact = impact
        self.k += 1
        N_g = self.params.N_g
        return PeriodRecord(t0, applied, float(out[0]), float(out[1]), float(out[2]), self.params.k_t * w0,
                            th0, w0, N_g * th0, CONTACTS[c0], impact)

    def _integrate(self, delta, t0):
        if self.backend == 'numba':
            self._kernel(self._x, self._P, self._vp, delta, self._mode_code, t0, self._out)
            return self._out
        x = self._x.tolist()
        out = [0.0] * 6
        self._kernel(x, self._P, self._vp, delta, self._mode_code, t0, out)
        self._x[:] = x
        return out
