"""Position reference of the PMSM scenarios: θ_ref(t) = A (1 − cos ωt)² and its first four derivatives.

The chapter gives no reference; this one starts at rest with θ̇, θ̈, θ⃛ = 0 (so the plant at rest is on the
sliding manifold), reverses at t = π/ω, and is smooth to any order, which the 3- and 4-sliding laws need
(scheme A uses up to θ⃛_ref, scheme B up to θ_ref⁽⁴⁾).
"""
import math
from dataclasses import dataclass

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.errors import CommandError

__all__ = ['cos_squared_reference', 'reference_peaks', 'ReferenceLimits', 'extrapolated', 'checked_reference_sample']


def cos_squared_reference(A=0.5 * math.pi, omega=math.pi):
    """Reference generator t ↦ (θ, θ̇, θ̈, θ⃛, θ⁽⁴⁾) of the package's scenarios.

    Parameters
    ----------
    A : float
        Amplitude, rad; the peak is 4A at t = π/ω (default π/2 rad: peak 2π rad).
    omega : float
        Angular frequency, rad/s, > 0 (default π rad/s: period 2 s).

    Returns
    -------
    callable
        ``ref(t)`` returning a 5-tuple of floats for a scalar ``t`` (s), or of numpy arrays for an
        array ``t``:
        θ = A(1 − cos ωt)², θ̇ = 2Aω(1 − cos ωt) sin ωt, θ̈ = 2Aω²(cos ωt − cos 2ωt),
        θ⃛ = 2Aω³(−sin ωt + 2 sin 2ωt), θ⁽⁴⁾ = 2Aω⁴(−cos ωt + 4 cos 2ωt).

    Raises
    ------
    ConfigError
        Naming ``A`` (non-finite) or ``omega`` (not > 0).

    Notes
    -----
    With the defaults |θ̇| ≤ 12.8 rad/s, |θ̈| ≤ 62 rad/s², |θ⃛| ≤ 266 rad/s³, |θ⁽⁴⁾| ≤ 1530 rad/s⁴. The
    scalar path uses ``math`` (about 1 µs per call) because the controller evaluates it at every sample.
    """
    A = cv.number(A, 'A')
    omega = cv.number(omega, 'omega', lo=0.0, lo_open=True, unit='rad/s')
    c1 = 2.0 * A * omega
    c2 = c1 * omega
    c3 = c2 * omega
    c4 = c3 * omega

    def ref(t):
        if isinstance(t, (float, int)) or np.ndim(t) == 0:
            wt = omega * float(t)
            c, s = math.cos(wt), math.sin(wt)
            c2wt, s2wt = math.cos(2.0 * wt), math.sin(2.0 * wt)
        else:
            wt = omega * np.asarray(t, dtype=float)
            c, s = np.cos(wt), np.sin(wt)
            c2wt, s2wt = np.cos(2.0 * wt), np.sin(2.0 * wt)
        one_c = 1.0 - c
        return (A * one_c * one_c, c1 * one_c * s, c2 * (c - c2wt), c3 * (2.0 * s2wt - s),
                c4 * (4.0 * c2wt - c))

    ref.A = A
    ref.omega = omega
    return ref


def reference_peaks(A, omega, samples=4001):
    """Peaks (max |θ|, |θ̇|, |θ̈|, |θ⃛|, |θ⁽⁴⁾|) of the cos² reference over one period 2π/ω (rad, rad/s, …)."""
    ref = cos_squared_reference(A, omega)
    t = np.linspace(0.0, 2.0 * math.pi / omega, samples)
    return tuple(float(np.max(np.abs(x))) for x in ref(t))


@dataclass(frozen=True)
class ReferenceLimits:
    """What a reference sample may ask of the motor before the controller refuses it.

    The HOSM law only follows a reference whose derivatives it can dominate: the sampling residual of
    the voltage hold, (τ/2)|k2 k7 Ω̇|, must stay below α2, and a step in θ_ref hits the 3-sliding law as an impulse in
    its highest derivative (a voltage spike, not a motion).  The defaults keep the scenarios' trajectory
    (12.8 rad/s, 62 rad/s², 266 rad/s³) well inside and stop anything near the measured envelope (failure at
    |θ̈| ≈ 1100 rad/s²).

    Attributes
    ----------
    max_velocity : float
        |θ̇_ref| limit, rad/s.
    max_acceleration : float
        |θ̈_ref| limit, rad/s².
    max_jerk : float
        |θ⃛_ref| limit, rad/s³.
    max_step : float
        Largest distance, rad, between a new sample and the previous one carried forward to the new
        sample's time (its Taylor extrapolation) — a jump — and between the reference and the measured
        position when the controller (re-)engages.
    """

    max_velocity: float = 100.0
    max_acceleration: float = 500.0
    max_jerk: float = 1.0e4
    max_step: float = 0.01


def extrapolated(sample, dt):
    """The reference sample (θ … θ⁽⁴⁾) carried ``dt`` seconds forward by its Taylor polynomial."""
    th, d1, d2, d3, d4 = sample
    return (th + dt * (d1 + dt * (d2 / 2.0 + dt * (d3 / 6.0 + dt * d4 / 24.0))),
            d1 + dt * (d2 + dt * (d3 / 2.0 + dt * d4 / 6.0)),
            d2 + dt * (d3 + dt * d4 / 2.0),
            d3 + dt * d4,
            d4)


def checked_reference_sample(sample, limits, previous=None, dt=0.0):
    """A reference sample as a 5-tuple of floats, or CommandError naming what is wrong with it.

    Parameters
    ----------
    sample : sequence of 4 or 5 floats
        θ_ref (rad), θ̇_ref, θ̈_ref, θ⃛_ref and optionally θ_ref⁽⁴⁾ (0 when absent; scheme A needs none).
    limits : ReferenceLimits
    previous : 5-tuple, optional
        The last accepted sample; with it, a jump larger than ``limits.max_step`` is refused.
    dt : float
        Time from ``previous`` to ``sample``, s.
    """
    values = [float(v) for v in sample]
    if len(values) not in (4, 5):
        raise CommandError(f'reference must hold 4 or 5 values (theta, dtheta, ddtheta, dddtheta[, ddddtheta]), '
                           f'got {len(values)}')
    if not all(math.isfinite(v) for v in values):
        raise CommandError(f'reference holds a non-finite value: {values}')
    if len(values) == 4:
        values.append(0.0)
    for index, name, limit in ((1, 'velocity', limits.max_velocity), (2, 'acceleration', limits.max_acceleration),
                               (3, 'jerk', limits.max_jerk)):
        if abs(values[index]) > limit:
            raise CommandError(f'reference {name} {values[index]:.4g} exceeds the limit {limit:g}')
    if previous is not None:
        jump = values[0] - extrapolated(previous, dt)[0]
        if abs(jump) > limits.max_step:
            raise CommandError(f'reference jumps by {jump:.4g} rad in one sample (limit {limits.max_step:g} rad)')
    return tuple(values)
