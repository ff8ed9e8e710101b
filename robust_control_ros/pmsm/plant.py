"""dq PMSM simulator: chapter eq. (33) integrated with fixed-step RK4 under a zero-order-held voltage.

State x = [θ, Ω, i_d, i_q] (mechanical angle rad, mechanical speed rad/s, currents A), input u = [u_d, u_q] (V),
load torque T_l(t) (N·m, the package's trapezoid/step profiles). The per-step integrator is one function
written in the subset of Python that numba compiles; the ``'python'`` backend runs the very same source
uncompiled, as a reference.
"""
import math
from dataclasses import dataclass

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros import jit
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.pmsm.params import MotorParams, k_coeffs

__all__ = ['OMEGA_DIVERGED', 'CURRENT_DIVERGED', 'PlantDiverged', 'TrapezoidLoad', 'NoLoad', 'StepLoad', 'rhs',
           'PmsmMeasurement', 'PmsmPlant']



#: Divergence thresholds (the package's rule): the run is stopped when |Ω| or |i_d|, |i_q| exceed these.
OMEGA_DIVERGED = 1.0e5
CURRENT_DIVERGED = 1.0e5


class PlantDiverged(RuntimeError):
    """The simulated state became non-finite or left the envelope (|Ω| > 10⁵ rad/s or |i| > 10⁵ A).

    Attributes
    ----------
    t : float
        Time at the end of the step that diverged, s.
    state : numpy.ndarray
        [θ, Ω, i_d, i_q] at that time (possibly non-finite).
    """

    def __init__(self, t, state):
        self.t = t
        self.state = np.array(state, dtype=float)
        super().__init__(f'PMSM plant diverged at t = {t:.6g} s: [theta, Omega, i_d, i_q] = {self.state}')


# ------------------------------------------------------------------------------------------- loads
class TrapezoidLoad:
    """Load torque T_L·min(ramp_up, ramp_down), N·m (the package's profile).

    Parameters
    ----------
    T_L : float
        Plateau torque, N·m (may be negative: a driving load).
    t_on, t_off : float
        Start of the up-ramp and of the down-ramp, s (t_off ≥ t_on).
    t_r : float
        Ramp duration, s; 0 gives steps (0 before t_on, T_L on [t_on, t_off), 0 from t_off on).

    Notes
    -----
    The chapter gives only magnitudes (2 N·m in Fig. 11, ≈ 0.5 N·m in the experiment). The ramps keep
    the load's contribution to s⃛2, −(k3 T_l + Ṫ_l)/J, below the scheme-A gain α2 = 3300
    (J = 0.0037 kg·m²: 497 and 1081 rad/s³).
    """

    def __init__(self, T_L=2.0, t_on=1.0, t_off=3.0, t_r=0.5):
        self.T_L = cv.number(T_L, 'load.T_L', lo=-100.0, hi=100.0, unit='N m')
        self.t_on = cv.number(t_on, 'load.t_on', unit='s')
        self.t_off = cv.number(t_off, 'load.t_off', lo=self.t_on, unit='s')
        self.t_r = cv.number(t_r, 'load.t_r', lo=0.0, unit='s')

    def profile(self):
        """``(T_L, t_on, t_off, t_r)`` as the float64 array the integrator evaluates at RK stage times."""
        return np.array([self.T_L, self.t_on, self.t_off, self.t_r])

    def __call__(self, t):
        """T_l(t), N·m (scalar or array ``t``)."""
        if isinstance(t, (float, int)) or np.ndim(t) == 0:
            return _load_torque(float(t), (self.T_L, self.t_on, self.t_off, self.t_r))
        return np.array([_load_torque(float(ti), self.profile()) for ti in np.ravel(t)]).reshape(np.shape(t))

    def __repr__(self):
        return f'{type(self).__name__}(T_L={self.T_L}, t_on={self.t_on}, t_off={self.t_off}, t_r={self.t_r})'


class NoLoad(TrapezoidLoad):
    """T_l ≡ 0 (scenarios S1, S2, S4–S6)."""

    def __init__(self):
        super().__init__(T_L=0.0, t_on=0.0, t_off=0.0, t_r=0.0)

    def __repr__(self):
        return 'NoLoad()'


class StepLoad(TrapezoidLoad):
    """Load step T_L on [t_on, t_off), zero elsewhere (the package's step variant: 0.5 N·m; scenario S3-c)."""

    def __init__(self, T_L=0.5, t_on=1.0, t_off=3.0):
        super().__init__(T_L=T_L, t_on=t_on, t_off=t_off, t_r=0.0)


def _load_torque(t, lp):
    """T_l(t) of :class:`TrapezoidLoad` for the profile ``lp = (T_L, t_on, t_off, t_r)``, N·m."""
    T_L = lp[0]
    t_on = lp[1]
    t_off = lp[2]
    t_r = lp[3]
    if T_L == 0.0 or t < t_on:
        return 0.0
    if t_r > 0.0:
        up = min((t - t_on) / t_r, 1.0)
        down = 1.0 if t < t_off else max(1.0 - (t - t_off) / t_r, 0.0)
        return T_L * min(up, down)
    return T_L if t < t_off else 0.0


# ------------------------------------------------------------------------------------------- model
def _derivs(x2, x3, x4, u1, u2, T_l, k, J):
    """Right-hand side of eq. (33) without the trivial θ̇ = Ω row: (Ω̇, i̇_d, i̇_q)."""
    dx2 = (k[1] * x3 + k[2]) * x4 + k[3] * x2 - T_l / J
    dx3 = k[4] * x3 + k[5] * x2 * x4 + k[6] * u1
    dx4 = k[7] * x2 + k[8] * x2 * x3 + k[9] * x4 + k[10] * u2
    return dx2, dx3, dx4


def rhs(x, u, T_l, k, J):
    """ẋ of the dq model, chapter eq. (33).

    Parameters
    ----------
    x : sequence of 4 floats
        [θ (rad), Ω (rad/s), i_d (A), i_q (A)].
    u : sequence of 2 floats
        [u_d, u_q], V.
    T_l : float
        Load torque, N·m.
    k : numpy.ndarray, shape (11,)
        Coefficients from :func:`~robust_control_ros.pmsm.params.k_coeffs` (k[1] … k[10]).
    J : float
        Inertia, kg·m² (the load enters as −T_l/J).

    Returns
    -------
    numpy.ndarray, shape (4,)
        [θ̇, Ω̇, i̇_d, i̇_q] in rad/s, rad/s², A/s, A/s.
    """
    dx2, dx3, dx4 = _derivs(float(x[1]), float(x[2]), float(x[3]), float(u[0]), float(u[1]), float(T_l), k,
                            float(J))
    return np.array([float(x[1]), dx2, dx3, dx4])


def _integrate_step(x, u1, u2, t0, tau, n_sub, k, J, lp):
    """Advance ``x = [θ, Ω, i_d, i_q]`` in place over [t0, t0 + τ) with (u1, u2) held: RK4, h = τ/n_sub.

    T_l is evaluated at the RK stage times (t, t + h/2, t + h).
    """
    h = tau / n_sub
    x1 = x[0]
    x2 = x[1]
    x3 = x[2]
    x4 = x[3]
    for j in range(n_sub):
        t = t0 + j * h
        tl0 = _load_torque(t, lp)
        tlm = _load_torque(t + 0.5 * h, lp)
        tl1 = _load_torque(t + h, lp)
        a2, a3, a4 = _derivs(x2, x3, x4, u1, u2, tl0, k, J)
        a1 = x2
        b1 = x2 + 0.5 * h * a2
        b2, b3, b4 = _derivs(b1, x3 + 0.5 * h * a3, x4 + 0.5 * h * a4, u1, u2, tlm, k, J)
        c1 = x2 + 0.5 * h * b2
        c2, c3, c4 = _derivs(c1, x3 + 0.5 * h * b3, x4 + 0.5 * h * b4, u1, u2, tlm, k, J)
        d1 = x2 + h * c2
        d2, d3, d4 = _derivs(d1, x3 + h * c3, x4 + h * c4, u1, u2, tl1, k, J)
        x1 += h / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        x2 += h / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        x3 += h / 6.0 * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
        x4 += h / 6.0 * (a4 + 2.0 * b4 + 2.0 * c4 + d4)
    x[0] = x1
    x[1] = x2
    x[2] = x3
    x[3] = x4


# the same source as _integrate_step, with its helpers bound to their compiled versions
_integrate_step_nb = jit.bound_kernel(_integrate_step, '_integrate_step_nb',
                                      {'_load_torque': jit.kernel(_load_torque), '_derivs': jit.kernel(_derivs),
                                       'range': range})


@dataclass(frozen=True)
class PmsmMeasurement:
    """What the sensors give at a sample: time (s), encoder angle θ (rad), phase-current-derived i_d, i_q (A)."""

    t: float
    theta: float
    i_d: float
    i_q: float


class PmsmPlant:
    """The "true" motor of the scenarios: eq. (33) with load torque and (optionally perturbed) parameters.

    Parameters
    ----------
    params : MotorParams
        True plant parameters (use :func:`~robust_control_ros.pmsm.params.perturbed` for mismatch).
    n_sub : int
        RK4 sub-steps per control step, 1 … 1000 (default 4: h|λ| ≈ 0.06 at the stiffest corner).
    load : TrapezoidLoad, optional
        :class:`NoLoad` (default), :class:`TrapezoidLoad` or :class:`StepLoad`.
    backend : {'numba', 'python'}
        Compiled or plain-Python run of the same integrator.
    x0 : sequence of 4 floats, optional
        Initial [θ, Ω, i_d, i_q]; default at rest, 0.
    t0 : float
        Initial time, s.
    theta_noise : float
        Half-width ε of a uniform encoder noise added by :meth:`measure`, rad (0: ideal sensor, as in
        every acceptance scenario).
    seed : int, optional
        Seed of that noise.

    Raises
    ------
    ConfigError
        For a bad ``n_sub``, ``backend``, ``load``, ``x0`` or ``theta_noise``.

    Notes
    -----
    Divergence (the package's rule): after every :meth:`step` the state is checked; a non-finite state, |Ω| > 10⁵ rad/s
    or |i_d|, |i_q| > 10⁵ A raises :class:`PlantDiverged` (the state is left at the diverged value and
    :attr:`diverged` becomes True; further steps raise again). Expected-failure scenarios catch it.
    """

    def __init__(self, params, *, n_sub=4, load=None, backend='numba', x0=None, t0=0.0, theta_noise=0.0,
                 seed=None):
        if not isinstance(params, MotorParams):
            raise ConfigError('params', f'must be a MotorParams, got {type(params).__name__}')
        self.params = params
        self.n_sub = cv.integer(n_sub, 'n_sub', lo=1, hi=1000)
        self.backend = jit.checked_backend(backend, _integrate_step_nb)
        self.load = NoLoad() if load is None else load
        if not isinstance(self.load, TrapezoidLoad):
            raise ConfigError('load', 'must be NoLoad, TrapezoidLoad or StepLoad (the integrator evaluates the '
                                      f'trapezoid or step profile itself), got {type(self.load).__name__}')
        self._lp = self.load.profile()
        self._k = k_coeffs(params)
        self._J = float(params.J)
        self._step_fn = _integrate_step_nb if self.backend == 'numba' else _integrate_step
        self.theta_noise = cv.number(theta_noise, 'theta_noise', lo=0.0, unit='rad')
        self._rng = np.random.default_rng(seed)
        self.reset(x0, t0)

    def reset(self, x0=None, t0=0.0):
        """Put the motor back to ``x0`` (default at rest) at time ``t0``."""
        if x0 is None:
            x0 = (0.0, 0.0, 0.0, 0.0)
        x = np.array(x0, dtype=float).ravel()
        if x.shape != (4,) or not np.all(np.isfinite(x)):
            raise ConfigError('x0', f'must be 4 finite numbers [theta, Omega, i_d, i_q], got {x0!r}')
        self._x = x
        self._t = cv.number(t0, 't0', unit='s')
        self.diverged = False

    @property
    def state(self):
        """Copy of the true state [θ (rad), Ω (rad/s), i_d (A), i_q (A)]."""
        return self._x.copy()

    @property
    def t(self):
        """Current time, s."""
        return self._t

    def load_torque(self, t=None):
        """T_l at ``t`` (default: now), N·m."""
        return float(self.load(self._t if t is None else t))

    def step(self, u, tau):
        """Hold u = (u_d, u_q) over [t, t + τ) and integrate (RK4, ``n_sub`` steps).

        Parameters
        ----------
        u : sequence of 2 floats
            Voltages u_d, u_q, V.
        tau : float
            Control period τ, s (> 0; 125 µs in the scenarios).

        Returns
        -------
        numpy.ndarray
            Copy of the new state [θ, Ω, i_d, i_q].

        Raises
        ------
        CommandError
            For a voltage vector that is not 2 finite numbers, or a non-positive / non-finite τ; the state is
            not touched.
        PlantDiverged
            When the new state leaves the envelope (see the class notes).
        """
        try:
            u1, u2 = u
            u1 = float(u1)
            u2 = float(u2)
        except (TypeError, ValueError):
            raise CommandError(f'voltage command must be 2 numbers (u_d, u_q), got {u!r}') from None
        if not (math.isfinite(u1) and math.isfinite(u2)):
            raise CommandError(f'voltage command must be finite, got ({u1}, {u2})')
        tau = float(tau)
        if not (tau > 0.0 and math.isfinite(tau)):
            raise CommandError(f'step length tau must be a positive finite number of seconds, got {tau}')
        self.advance(u1, u2, tau)
        return self._x.copy()

    def measure(self):
        """Sensor readings at the current time (θ with the optional uniform noise; i_d, i_q exact).

        Returns
        -------
        PmsmMeasurement
        """
        return PmsmMeasurement(self._t, *self.readings())

    def readings(self):
        """(θ rad, i_d A, i_q A) of :meth:`measure` as a plain tuple (one loop period's reading, no record)."""
        x = self._x
        theta = float(x[0])
        if self.theta_noise > 0.0:
            theta += self._rng.uniform(-self.theta_noise, self.theta_noise)
        return theta, float(x[2]), float(x[3])

    def advance(self, u1, u2, tau):
        """:meth:`step` for a caller that has checked its input: ``u1``, ``u2`` finite floats (V), ``tau`` a
        positive finite float (s); returns nothing (no copy of the state).

        Raises
        ------
        PlantDiverged
            As :meth:`step`.
        """
        if self.diverged:
            raise PlantDiverged(self._t, self._x)
        self._step_fn(self._x, u1, u2, self._t, tau, self.n_sub, self._k, self._J, self._lp)
        self._t += tau
        x = self._x
        if not (abs(x[1]) <= OMEGA_DIVERGED and abs(x[2]) <= CURRENT_DIVERGED and abs(x[3]) <= CURRENT_DIVERGED
                and math.isfinite(x[0])):
            self.diverged = True
            raise PlantDiverged(self._t, x)
