"""Arm simulator: M(q) q̈ + C(q, q̇) q̇ + diag(b) q̇ + g(q) = τ (chapter eq. (1) with viscous friction) integrated with
fixed-step RK4 under a zero-order-held torque (one camera frame, 20 sub-steps of 1 ms at 50 Hz).

State x = [q1, q2, q3, q̇1, q̇2, q̇3] (rad, rad/s), input τ (V). The per-frame integrator is one function in
the subset of Python that numba compiles; the ``'python'`` backend runs the very same source uncompiled, as
a reference. M has M12 = M13 = 0, so q̈1 is a division and (q̈2, q̈3) a 2×2 solve.
"""
import math

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros import jit
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.visual_servo.params import ArmParams

__all__ = ['SPEED_DIVERGED', 'PlantDiverged', 'accel', 'compiled_accel', 'ArmPlant']


#: A speed above this (rad/s) or a non-finite state stops the run: no arm of ``params.py`` gets there under |τ| < 16 V.
SPEED_DIVERGED = 1.0e3


class PlantDiverged(RuntimeError):
    """The simulated state became non-finite or |q̇| exceeded :data:`SPEED_DIVERGED`."""

    def __init__(self, t, state):
        self.t = t
        self.state = np.array(state, dtype=float)
        super().__init__(f'arm plant diverged at t = {t:.6g} s: [q, qd] = {self.state}')


def _accel(q2, q3, v1, v2, v3, t1, t2, t3, p):
    """q̈ = M⁻¹(τ − C q̇ − diag(b) q̇ − g) for the base-parameter vector p = [π1…π8, Jr1…Jr3, b1…b3]."""
    c2 = math.cos(q2)
    c3 = math.cos(q3)
    s3 = math.sin(q3)
    c23 = math.cos(q2 + q3)
    sa = math.sin(2.0 * q2)
    sb = math.sin(2.0 * (q2 + q3))
    sc = math.sin(2.0 * q2 + q3)
    m11 = p[0] + p[1] * c2 * c2 + p[2] * c23 * c23 + 2.0 * p[3] * c2 * c23 + p[8]
    m22 = p[4] + 2.0 * p[3] * c3 + p[9]
    m23 = p[5] + p[3] * c3
    m33 = p[5] + p[10]
    d2 = -p[1] * sa - p[2] * sb - 2.0 * p[3] * sc
    d3 = -p[2] * sb - p[3] * (sc + s3)
    h = p[3] * s3
    # C q̇ (Christoffel form, so that Ṁ − 2C is skew: Property 2) and gravity
    cq1 = (d2 * v2 + d3 * v3) * v1
    cq2 = -0.5 * d2 * v1 * v1 - h * (2.0 * v2 * v3 + v3 * v3)
    cq3 = -0.5 * d3 * v1 * v1 + h * v2 * v2
    g2 = p[6] * c2 + p[7] * c23
    g3 = p[7] * c23
    r1 = t1 - cq1 - p[11] * v1
    r2 = t2 - cq2 - p[12] * v2 - g2
    r3 = t3 - cq3 - p[13] * v3 - g3
    det = m22 * m33 - m23 * m23
    return r1 / m11, (m33 * r2 - m23 * r3) / det, (m22 * r3 - m23 * r2) / det


def _integrate_frame(x, t1, t2, t3, dt, n_sub, p):
    """Advance ``x = [q, q̇]`` in place over one hold period ``dt`` with τ = (t1, t2, t3): RK4, h = dt/n_sub."""
    h = dt / n_sub
    q1 = x[0]
    q2 = x[1]
    q3 = x[2]
    v1 = x[3]
    v2 = x[4]
    v3 = x[5]
    for _ in range(n_sub):
        ka1, ka2, ka3 = _accel(q2, q3, v1, v2, v3, t1, t2, t3, p)
        b2 = q2 + 0.5 * h * v2
        b3 = q3 + 0.5 * h * v3
        bv1 = v1 + 0.5 * h * ka1
        bv2 = v2 + 0.5 * h * ka2
        bv3 = v3 + 0.5 * h * ka3
        kb1, kb2, kb3 = _accel(b2, b3, bv1, bv2, bv3, t1, t2, t3, p)
        c2 = q2 + 0.5 * h * bv2
        c3 = q3 + 0.5 * h * bv3
        cv1 = v1 + 0.5 * h * kb1
        cv2 = v2 + 0.5 * h * kb2
        cv3 = v3 + 0.5 * h * kb3
        kc1, kc2, kc3 = _accel(c2, c3, cv1, cv2, cv3, t1, t2, t3, p)
        d2 = q2 + h * cv2
        d3 = q3 + h * cv3
        dv1 = v1 + h * kc1
        dv2 = v2 + h * kc2
        dv3 = v3 + h * kc3
        kd1, kd2, kd3 = _accel(d2, d3, dv1, dv2, dv3, t1, t2, t3, p)
        q1 += h / 6.0 * (v1 + 2.0 * bv1 + 2.0 * cv1 + dv1)
        q2 += h / 6.0 * (v2 + 2.0 * bv2 + 2.0 * cv2 + dv2)
        q3 += h / 6.0 * (v3 + 2.0 * bv3 + 2.0 * cv3 + dv3)
        v1 += h / 6.0 * (ka1 + 2.0 * kb1 + 2.0 * kc1 + kd1)
        v2 += h / 6.0 * (ka2 + 2.0 * kb2 + 2.0 * kc2 + kd2)
        v3 += h / 6.0 * (ka3 + 2.0 * kb3 + 2.0 * kc3 + kd3)
    x[0] = q1
    x[1] = q2
    x[2] = q3
    x[3] = v1
    x[4] = v2
    x[5] = v3


def accel(q, qd, tau, arm):
    """q̈ from the scalar integrator model (the one the plant uses), rad/s²; for tests and the ODE of S0."""
    a = _accel(float(q[1]), float(q[2]), float(qd[0]), float(qd[1]), float(qd[2]), float(tau[0]), float(tau[1]),
               float(tau[2]), arm.vector())
    return np.array(a)


_accel_nb = jit.kernel(_accel) if jit.numba is not None else None
# the same source as _integrate_frame, with _accel bound to its compiled version
_integrate_frame_nb = jit.bound_kernel(_integrate_frame, '_integrate_frame_nb', {'_accel': _accel_nb, 'range': range})


def compiled_accel():
    """The compiled q̈ function ``(q2, q3, v1, v2, v3, t1, t2, t3, p) -> (a1, a2, a3)``, or the plain one."""
    return _accel_nb if _accel_nb is not None else _accel


class ArmPlant:
    """The "true" arm of the scenarios (the reference plant RP or a variant).

    Parameters
    ----------
    arm : ArmParams
        True plant parameters (use the ``with_*`` variants of :class:`ArmParams` for S2, S5, S6, N1).
    n_sub : int
        RK4 sub-steps per :meth:`step` (default 20: 1 ms at 50 Hz).
    q0, qd0 : sequence of 3 floats, optional
        Initial joint angles (rad) and speeds (rad/s); default 0.
    t0 : float
        Initial time, s.
    backend : {'numba', 'python'}, optional
        Compiled or plain-Python run of the same integrator; default numba when it is installed.

    Raises
    ------
    ConfigError
        For a bad ``arm``, ``n_sub``, ``backend`` or initial state.
    """

    def __init__(self, arm, *, n_sub=20, q0=None, qd0=None, t0=0.0, backend=None):
        if not isinstance(arm, ArmParams):
            raise ConfigError('arm', f'must be an ArmParams, got {type(arm).__name__}')
        self.arm = arm
        self.n_sub = cv.integer(n_sub, 'n_sub', lo=1, hi=100000)
        if backend is None:
            backend = 'numba' if _integrate_frame_nb is not None else 'python'
        self.backend = jit.checked_backend(backend, _integrate_frame_nb)
        self._step_fn = _integrate_frame_nb if self.backend == 'numba' else _integrate_frame
        self._p = arm.vector()
        self._x = np.zeros(6)
        self._x0 = np.zeros(6)
        for name, value, sl in (('q0', q0, slice(0, 3)), ('qd0', qd0, slice(3, 6))):
            if value is not None:
                if len(value) != 3:
                    raise ConfigError(name, f'must have 3 entries, got {len(value)}')
                self._x0[sl] = [cv.number(v, f'{name}[{i}]') for i, v in enumerate(value)]
        self._t0 = cv.number(t0, 't0', unit='s')
        self.reset()

    def reset(self):
        """Back to the initial state and time."""
        self._x[:] = self._x0
        self.t = self._t0
        self.diverged = False

    @property
    def state(self):
        """Copy of [q1, q2, q3, q̇1, q̇2, q̇3] (rad, rad/s)."""
        return self._x.copy()

    @property
    def q(self):
        """Copy of the joint angles, rad."""
        return self._x[:3].copy()

    @property
    def qd(self):
        """Copy of the joint speeds, rad/s."""
        return self._x[3:].copy()

    def measure(self):
        """Joint angles q (rad): what a perfect reconstruction would give (the ``ideal`` mode, φ = q)."""
        return self._x[:3].copy()

    def step(self, tau, dt):
        """Hold τ (V) for ``dt`` s and integrate (RK4, ``n_sub`` sub-steps).

        Raises
        ------
        CommandError
            For a τ that is not 3 finite numbers or a non-positive dt; the state is untouched.
        PlantDiverged
            When the state becomes non-finite or |q̇| > :data:`SPEED_DIVERGED`.
        """
        if self.diverged:
            raise PlantDiverged(self.t, self._x)
        try:
            t1, t2, t3 = (float(v) for v in tau)
        except (TypeError, ValueError):
            raise CommandError(f'torque must be 3 numbers, got {tau!r}') from None
        if not (math.isfinite(t1) and math.isfinite(t2) and math.isfinite(t3)):
            raise CommandError(f'torque must be finite, got {tau!r}')
        if not (dt > 0.0 and math.isfinite(dt)):
            raise CommandError(f'dt must be a positive time, got {dt!r}')
        self._step_fn(self._x, t1, t2, t3, float(dt), self.n_sub, self._p)
        self.t += dt
        if not (np.all(np.isfinite(self._x)) and np.max(np.abs(self._x[3:])) <= SPEED_DIVERGED):
            self.diverged = True
            raise PlantDiverged(self.t, self._x)
