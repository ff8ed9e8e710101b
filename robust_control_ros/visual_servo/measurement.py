"""Measurement imperfections (options of the scenarios) with the package's conventions.

* Noise: Gaussian, σ px per feature coordinate, from a seeded generator (S9; numbers vary ±10 % with the
  seed).
* Quantisation: y_q = Δ·round(y/Δ), z_q = Δ·round(z/Δ) on principal-point-relative coordinates with
  round-half-to-even, the principal point on a pixel centre (the S7/S8 results depend on this grid phase). Noise is
  added first (the sensor sees a noisy continuous position and then pixelises it).
* Latency: the controller gets φ_{k−d}; for k < d it gets φ_0; the filter (18) is fed with the delayed φ and
  the reported φ̃ is the delayed one.
* Camera roll: the plant's camera is built rolled (:meth:`CameraParams.rolled`) while the reconstruction
  keeps θ = 0 (S11); nothing to do here.
"""
from collections import deque

import numpy as np

from robust_control_ros import config_values as cv

__all__ = ['FeatureImperfections', 'Latency']


class FeatureImperfections:
    """Noise then quantisation on a feature vector [y_E, z_E, y_T, z_T] (px).

    Parameters
    ----------
    quant : float
        Rounding step Δ, px (0: none; 1: integer pixels, S8; 0.1: centroiding, S7).
    noise : float
        Standard deviation σ of the Gaussian noise per coordinate, px (0: none; S9: 0.3).
    seed : int
        Seed of :func:`numpy.random.default_rng`.
    """

    def __init__(self, quant=0.0, noise=0.0, seed=0):
        self.quant = cv.number(quant, 'measurement.quant', lo=0.0, hi=100.0, unit='px')
        self.noise = cv.number(noise, 'measurement.noise', lo=0.0, hi=100.0, unit='px')
        self.seed = cv.integer(seed, 'measurement.seed', lo=0)
        self.reset()

    @property
    def active(self):
        """True if the chain changes features at all."""
        return self.quant > 0.0 or self.noise > 0.0

    def reset(self):
        """Restart the noise sequence from the seed."""
        self._rng = np.random.default_rng(self.seed)

    def apply(self, features):
        """Imperfect copy of ``features`` (px)."""
        f = np.array(features, dtype=float)
        if self.noise > 0.0:
            f += self._rng.normal(0.0, self.noise, f.shape)
        if self.quant > 0.0:
            f = self.quant * np.round(f / self.quant)      # numpy rounds half to even
        return f


class Latency:
    """A ``delay``-frame delay line for φ (φ_0 for the first d frames).

    Parameters
    ----------
    delay : int
        Frames of latency (0: none; S3: 1).
    """

    def __init__(self, delay=0):
        self.delay = cv.integer(delay, 'measurement.delay', lo=0, hi=1000)
        self.reset()

    def reset(self):
        """Empty the line: the next value pushed fills it (φ_{k−d} := φ_0 for k < d)."""
        self._line = deque(maxlen=self.delay + 1)

    def push(self, phi):
        """Enter φ_k and return φ_{k−d} (a copy)."""
        phi = np.array(phi, dtype=float)
        if not self._line:
            for _ in range(self.delay):
                self._line.append(phi.copy())
        self._line.append(phi)
        return self._line[0].copy()
