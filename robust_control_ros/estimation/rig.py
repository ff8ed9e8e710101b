"""The identification rig of [BB] §IV-B in simulation: the gear-motor on a lab supply with a lab acquisition.

[BB] identifies R_a, L_a with the rotor locked and b_mg, J_mg on the free gear-motor, sampling voltage,
current and speed at 20× the controller rate (2 kHz) with an acquisition delay Δ (2 kHz inferred from "20×" and the
100 Hz controller; configurable). The barrier plant of this package integrates one 10 ms PWM period per step
through the product's driver, which chops a rectified sine ([BB] eq. (11) needs a voltage constant per sample) — at
100 Hz the electrical pole e^{−T R/L} ≈ e^{−10} leaves L_a unidentifiable — so the experiments run on this rig, built
from the same parameters (:meth:`RigMotor.from_barrier`).

Timing (the package's convention, under which [BB] eq. (11) is exact): ``u[k]`` is held on (t_{k−1}, t_k] by the supply
(u = 0 before t = 0, system at rest). Sample k is taken at t_k − Δ (0 ≤ Δ < T_s): it reads the current, speed and angle
at t_k − Δ and the voltage held on (t_{k−1}, t_k] (the per-sample mean of the terminal voltage over that
interval, which for the lab supply is u[k]); so ``input_delay_samples = 0``.

The motor is integrated exactly between events (matrix exponential of the affine model over each
sub-interval); with Coulomb friction each sub-interval is split into ``n_sub`` steps with the friction
sign frozen, and stiction holds the rotor while |driving torque| ≤ τ_c.
"""
import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from robust_control_ros import config_values as cv
from robust_control_ros.errors import CommandError, ConfigError

__all__ = ['SETUPS', 'MODELS', 'DRIVERS', 'RigMotor', 'staircase', 'random_steps', 'RigSample', 'RigPlant',
           'simulate_rig']

SETUPS = ('locked', 'free')
MODELS = ('full', 'first_order')
DRIVERS = ('lab', 'unidirectional')


@dataclass(frozen=True)
class RigMotor:
    """Parameters of the DC gear-motor on the rig (SI, motor side; [BB] Table I).

    Attributes
    ----------
    R_a, L_a, k_t : float
        Ω, H, N m/A.
    J, b, tau_c : float
        Inertia of the free gear-motor J_mg (kg m²), viscous friction b_mg (N m s/rad), Coulomb torque (N m).
    V_D : float
        Freewheel diode drop of a unidirectional driver, V.
    """

    R_a: float
    L_a: float
    k_t: float
    J: float = 1e-4
    b: float = 1e-3
    tau_c: float = 0.0
    V_D: float = 0.7

    def __post_init__(self):
        for name, lo_open in (('R_a', True), ('L_a', True), ('k_t', True), ('J', True), ('b', False),
                              ('tau_c', False), ('V_D', False)):
            cv.number(getattr(self, name), f'motor.{name}', lo=0.0, lo_open=lo_open)

    @classmethod
    def from_barrier(cls, params):
        """The gear-motor of a :class:`~robust_control_ros.barrier.params.BarrierParams` (boom uncoupled)."""
        return cls(R_a=params.R_a, L_a=params.L_a, k_t=params.k_t, J=params.J_mg, b=params.b_mg,
                   tau_c=params.tau_c, V_D=params.V_D)


def staircase(levels, dwell, sample_time):
    """Voltage per sample (u[k] held on (t_{k−1}, t_k]) of a staircase: ``u[0] = 0`` (rest), then the levels.

    Parameters
    ----------
    levels : sequence of float
        V, each held ``dwell`` seconds (scenario S2: 4, 8, …, 6 V, 0.25 s).
    """
    per = int(round(dwell / sample_time))
    return np.concatenate(([0.0], np.repeat(np.asarray(levels, dtype=float), per)))


def random_steps(rng, low, high, dwells, duration, sample_time):
    """Piecewise-constant voltage of S1: levels uniform in [low, high] V, each dwell drawn from ``dwells`` (s)."""
    n = int(round(duration / sample_time))
    u = np.zeros(n + 1)
    k = 1
    while k <= n:
        per = int(round(rng.choice(dwells) / sample_time))
        u[k:k + per] = rng.uniform(low, high)
        k += per
    return u


class _Propagators:
    """Exact affine steps x ← F x + G w over a duration h, cached per (mode, h); w = [u, τ_c sign ω]."""

    def __init__(self, motor, model):
        m = motor
        self.model = model
        if model == 'full':           # x = [i, ω, θ]
            self.A = {'move': np.array([[-m.R_a / m.L_a, -m.k_t / m.L_a, 0.0],
                                        [m.k_t / m.J, -m.b / m.J, 0.0], [0.0, 1.0, 0.0]]),
                      'stuck': np.array([[-m.R_a / m.L_a, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])}
            self.B = {'move': np.array([[1.0 / m.L_a, 0.0], [0.0, -1.0 / m.J], [0.0, 0.0]]),
                      'stuck': np.array([[1.0 / m.L_a, 0.0], [0.0, 0.0], [0.0, 0.0]])}
        else:                         # x = [ω, θ], L_a -> 0 (the model (12) itself)
            a = (m.b * m.R_a + m.k_t ** 2) / (m.J * m.R_a)
            self.A = {'move': np.array([[-a, 0.0], [1.0, 0.0]]), 'stuck': np.zeros((2, 2))}
            self.B = {'move': np.array([[m.k_t / (m.R_a * m.J), -1.0 / m.J], [0.0, 0.0]]),
                      'stuck': np.zeros((2, 2))}
        self._cache = {}

    def get(self, mode, h):
        key = (mode, round(h, 15))
        if key not in self._cache:
            A, B = self.A[mode], self.B[mode]
            n = A.shape[0]
            M = np.zeros((n + 2, n + 2))
            M[:n, :n] = A
            M[:n, n:] = B
            E = expm(M * h)
            self._cache[key] = (E[:n, :n].copy(), E[:n, n:].copy())
        return self._cache[key]


def _advance_mechanics(x, u, h, prop, motor, n_sub):
    """Advance the free motor over h with voltage u, Coulomb friction and stiction."""
    full = prop.model == 'full'
    iw = 1 if full else 0
    step = h / n_sub
    for _ in range(n_sub):
        w = x[iw]
        if w == 0.0:
            drive = motor.k_t * x[0] if full else motor.k_t * u / motor.R_a
            if abs(drive) <= motor.tau_c:
                F, G = prop.get('stuck', step)
                x = F @ x + G @ np.array([u, 0.0])
                x[iw] = 0.0
                continue
            sgn = 1.0 if drive > 0.0 else -1.0
        else:
            sgn = 1.0 if w > 0.0 else -1.0
        F, G = prop.get('move', step)
        new = F @ x + G @ np.array([u, motor.tau_c * sgn])
        if motor.tau_c > 0.0 and new[iw] * sgn < 0.0:
            new[iw] = 0.0          # friction stops the rotor within the step
        x = new
    return x


def _advance_locked(i, u, h, motor, unidirectional):
    """Locked rotor over h: exact exponential; a unidirectional driver freewheels at −V_D while i > 0.

    Returns ``(i_end, ∫u_terminal dt)``.
    """
    a = motor.R_a / motor.L_a
    if unidirectional and u <= 0.0:
        if i <= 0.0:
            return 0.0, 0.0
        v = -motor.V_D
        i_inf = v / motor.R_a
        t_zero = math.log((i - i_inf) / (-i_inf)) / a if motor.V_D > 0.0 else math.inf
        if t_zero >= h:
            return i_inf + (i - i_inf) * math.exp(-a * h), v * h
        return 0.0, v * t_zero
    i_inf = u / motor.R_a
    return i_inf + (i - i_inf) * math.exp(-a * h), u * h


@dataclass(frozen=True)
class RigSample:
    """One acquisition sample at t_k − Δ: time t_k (s), voltage held on (t_{k−1}, t_k] (V, its mean over the
    interval), current (A), speed (rad/s) and angle (rad), as measured; and the true current and speed."""

    t: float
    u_a_mean: float
    i_mean: float
    omega_m: float
    theta_m: float
    i_true: float
    omega_true: float


class RigPlant:
    """The rig as a plant object: ``step(voltage)`` holds a voltage for one sample period, ``measure()`` reads
    the acquisition (the form of the package's plants, so a node can run it like the barrier plant).

    Parameters
    ----------
    motor : RigMotor
    sample_time : float
        T_s, s.
    setup : {'locked', 'free'}
        Locked rotor (e_a = 0, [BB] eq. 10) or free gear-motor (boom uncoupled, [BB] eq. 12).
    model : {'full', 'first_order'}
        Free motor with L_a (S2b, the realistic case) or with L_a → 0, i.e. (12) itself (S2a).
    delay : float
        Acquisition delay Δ ∈ [0, T_s), s.
    noise : dict, optional
        ``{'current': σ_i (A), 'voltage': σ_u (V), 'speed': σ_ω (rad/s)}``, white Gaussian.
    encoder_cpr : int, optional
        Speed from an encoder of this many counts per revolution, differenced over one sample (the
        realistic speed sensor of S2a-Q: about 1.25 rad/s of coloured noise for 12 bits at 2 kHz) instead of the exact
        speed plus noise.
    n_sub : int, optional
        Steps per sub-interval with Coulomb friction (default 1 without friction, 8 with).
    driver : {'lab', 'unidirectional'}
        Bidirectional lab supply, or a driver that freewheels (terminal at −V_D, then at e_a = 0) while the
        command is ≤ 0 — S5.7 (locked rotor only).
    seed : int, optional
        Noise seed.

    Raises
    ------
    ConfigError
        Naming the bad option.

    Notes
    -----
    Before t = 0 the voltage is 0 and the motor at rest; :meth:`step` ``(u)`` makes u the voltage held on
    (t_k, t_{k+1}] and advances to sample k + 1, taken at t_{k+1} − Δ.
    """

    def __init__(self, motor, sample_time, *, setup='locked', model='full', delay=0.0, noise=None,
                 encoder_cpr=None, n_sub=None, driver='lab', seed=None):
        if not isinstance(motor, RigMotor):
            raise ConfigError('motor', f'must be a RigMotor, got {type(motor).__name__}')
        self.motor = motor
        self.Ts = cv.number(sample_time, 'sample_time', lo=0.0, lo_open=True, unit='s')
        self.setup = cv.choice(setup, 'setup', SETUPS)
        self.model = cv.choice(model, 'model', MODELS)
        self.driver = cv.choice(driver, 'driver', DRIVERS)
        self.delay = cv.number(delay, 'delay', lo=0.0, hi=self.Ts, hi_open=True, unit='s')
        if self.driver == 'unidirectional' and self.setup != 'locked':
            raise ConfigError('driver', 'the unidirectional driver is simulated for the locked rotor only')
        self.noise = {k: float(v) for k, v in (noise or {}).items() if v}
        self.encoder_cpr = None if not encoder_cpr else cv.integer(int(encoder_cpr), 'encoder_cpr', lo=1)
        self._prop = _Propagators(motor, self.model) if self.setup == 'free' else None
        self._steps = n_sub or (8 if motor.tau_c > 0.0 else 1)
        self._seed = seed
        self.reset()

    def reset(self, u0=0.0):
        """Back to t = 0 with the motor at rest at t_0 − Δ and ``u0`` (V) held before t_0 (0: at rest);
        the noise generator restarts from the seed."""
        self.k = 0
        self._x = np.zeros(1 if self.setup == 'locked' else (3 if self.model == 'full' else 2))
        self._u = float(u0)
        self._u_mean = float(u0)
        self._i_first_order = 0.0
        self._theta_q_prev = 0.0
        self._rng = np.random.default_rng(self._seed)
        self._sample = self._measured()

    @property
    def t(self):
        return self.k * self.Ts

    def step(self, voltage):
        """Hold ``voltage`` (V) on (t_k, t_{k+1}]; returns the new :class:`RigSample`.

        Raises
        ------
        CommandError
            For a non-finite voltage; the state is then unchanged.
        """
        try:
            u = float(voltage)
        except (TypeError, ValueError):
            raise CommandError(f'voltage must be a number, got {voltage!r}') from None
        if not math.isfinite(u):
            raise CommandError(f'voltage must be finite, got {voltage!r}')
        d, Ts = self.delay, self.Ts
        if self.setup == 'locked':
            uni = self.driver == 'unidirectional'
            i, _ = _advance_locked(float(self._x[0]), self._u, d, self.motor, uni)
            i, area1 = _advance_locked(i, u, Ts - d, self.motor, uni)
            _, area2 = _advance_locked(i, u, d, self.motor, uni)       # look-ahead: mean over (t_k, t_{k+1}]
            self._x[0] = i
            self._u_mean = (area1 + area2) / Ts if uni else u
        else:
            x = self._x
            if d > 0.0:
                x = _advance_mechanics(x, self._u, d, self._prop, self.motor, self._steps)
            self._x = _advance_mechanics(x, u, Ts - d, self._prop, self.motor, self._steps)
            self._u_mean = u
            if self.model == 'first_order':
                self._i_first_order = (u - self.motor.k_t * self._x[0]) / self.motor.R_a
        self._u = u
        self.k += 1
        self._sample = self._measured()
        return self._sample

    def _true(self):
        if self.setup == 'locked':
            return float(self._x[0]), 0.0, 0.0
        if self.model == 'full':
            return float(self._x[0]), float(self._x[1]), float(self._x[2])
        return self._i_first_order, float(self._x[0]), float(self._x[1])

    def _measured(self):
        i, w, th = self._true()
        rng, n = self._rng, self.noise
        i_m = i + rng.normal(0.0, n['current']) if 'current' in n else i
        u_m = self._u_mean + rng.normal(0.0, n['voltage']) if 'voltage' in n else self._u_mean
        if self.encoder_cpr:
            q = 2.0 * math.pi / self.encoder_cpr
            th_q = math.floor(th / q) * q
            w_m = (th_q - self._theta_q_prev) / self.Ts if self.k > 0 else 0.0
            self._theta_q_prev = th_q
        else:
            w_m = w + rng.normal(0.0, n['speed']) if 'speed' in n else w
        return RigSample(self.t, u_m, i_m, w_m, th, i, w)

    def measure(self):
        """The acquisition sample of the current k (:class:`RigSample`); the same on repeated calls."""
        return self._sample


def simulate_rig(motor, voltage, sample_time, **options):
    """Record an identification experiment on the rig (:class:`RigPlant` stepped through ``voltage``).

    Parameters
    ----------
    motor : RigMotor
    voltage : array_like
        Commanded u[k] held on (t_{k−1}, t_k], k = 0 … n−1 (u[0] is the value before t_0 = 0; 0 at rest).
    sample_time : float
        T_s, s.
    **options
        ``setup``, ``model``, ``delay``, ``noise``, ``encoder_cpr``, ``n_sub``, ``driver``, ``seed`` of
        :class:`RigPlant`.

    Returns
    -------
    dict
        ``t`` (s), ``u_a_mean`` (V, measured), ``i_mean`` (A, sampled current), ``omega_m`` (rad/s),
        ``theta_m`` (rad), and the noise-free ``i_true``, ``omega_true``, ``u_cmd``; keys as in the barrier
        plant_state (see :mod:`~robust_control_ros.estimation.signals` for the timing).

    Raises
    ------
    ConfigError
        Naming the bad option.
    """
    u = np.asarray(voltage, dtype=float)
    if u.ndim != 1 or u.size < 2 or not np.all(np.isfinite(u)):
        raise ConfigError('voltage', 'must be a finite 1-D array of at least 2 samples')
    plant = RigPlant(motor, sample_time, **options)
    n = u.size
    keys = ('t', 'u_a_mean', 'i_mean', 'omega_m', 'theta_m', 'i_true', 'omega_true')
    out = {k: np.zeros(n) for k in keys}
    plant.reset(u0=u[0])
    samples = [plant.measure()] + [plant.step(v) for v in u[1:]]
    for j, smp in enumerate(samples):
        for k in keys:
            out[k][j] = getattr(smp, k)
    out['u_cmd'] = u.copy()
    return out
