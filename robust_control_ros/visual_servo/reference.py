"""Desired joint image angles φ_d(t) of the scenarios (docs/scenarios.md).

* :class:`StepReference`: piecewise-constant set-points, the chapter's regulation run (Sec. 4, Fig. 6): (−30, −30, −30)°
  from 0 s and (30, 40, 40)° from 5 s. A set-point switches at the first frame with t ≥ t_i (within 1e-9 s), so
  switching goes by frame index, not by a floating-point comparison of accumulated times.
* :class:`HarmonicReference`: φ_d(t) = c + a_s sin(2πt/P) + a_c cos(2πt/P), the tracking stand-in T1 (the
  trajectory of Fig. 7 is not given).
"""
import math

import numpy as np

__all__ = ['StepReference', 'HarmonicReference']

_EPS = 1e-9


class StepReference:
    """Piecewise-constant φ_d.

    Parameters
    ----------
    steps : sequence of (float, sequence of 3 floats)
        (t_i, φ_d,i) pairs: switch time (s, increasing, the first 0) and set-point (rad).
    """

    kind = 'steps'

    def __init__(self, steps):
        self.times = np.array([float(t) for t, _ in steps])
        self.values = np.array([np.asarray(v, dtype=float) for _, v in steps])

    def __call__(self, t):
        """φ_d(t), rad (a copy)."""
        i = int(np.searchsorted(self.times, t + _EPS, side='right')) - 1
        return self.values[max(i, 0)].copy()

    def windows(self, duration):
        """[t_i, t_{i+1}) intervals of constant set-point within the run (W1, W2 of S1), s."""
        edges = [t for t in self.times if t < duration - _EPS] + [duration]
        return tuple((float(a), float(b)) for a, b in zip(edges[:-1], edges[1:]))


class HarmonicReference:
    """φ_d(t) = center + sin_amplitude·sin(2πt/P) + cos_amplitude·cos(2πt/P) (rad), scenario T1.

    Parameters
    ----------
    center, sin_amplitude, cos_amplitude : sequence of 3 floats
        rad. T1: center (30, 10, 30)°, sin (0, 20, 0)°, cos (0, 0, 20)°.
    period : float
        P, s (8 or 16 in T1).
    """

    kind = 'harmonic'

    def __init__(self, center, sin_amplitude, cos_amplitude, period):
        self.center = np.asarray(center, dtype=float)
        self.sin_amplitude = np.asarray(sin_amplitude, dtype=float)
        self.cos_amplitude = np.asarray(cos_amplitude, dtype=float)
        self.period = float(period)
        self._w = 2.0 * math.pi / self.period

    def __call__(self, t):
        """φ_d(t), rad."""
        return self.center + self.sin_amplitude * math.sin(self._w * t) + self.cos_amplitude * math.cos(self._w * t)

    def windows(self, duration):
        """The first period (transient) and the rest [P, duration) over which T1 statistics are taken, s."""
        if duration <= self.period + _EPS:
            return ((0.0, float(duration)),)
        return ((0.0, self.period), (self.period, float(duration)))
