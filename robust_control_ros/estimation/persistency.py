"""Persistency-of-excitation metrics and the sliding windows they are computed on.

The window metric is scale-free: with ``M = (1/W) Σ φφᵀ``, ``D = diag(M)^½`` and ``C = D⁻¹MD⁻¹``,
``pe_min_eig = λ_min(C)`` and ``pe_condition = λ_max(C)/λ_min(C)``.  A mandatory regressor that is
identically zero (``M_ii < 1e-12·max M_jj``, e.g. Δu ≡ 0 under a constant voltage) gives ``pe_min_eig = 0``.
The package restricts that rule to the columns a plant model declares mandatory (not the PMSM coupling), and
replaces the correlation metric for the PMSM (which depends on the operating point) by the d-current spread and the
predicted spread of R̂.
"""
import math

import numpy as np

__all__ = ['ZERO_COLUMN', 'correlation_pe', 'windowed_pe', 'SlidingMoments', 'SlidingStats']

#: Relative size below which a diagonal entry of M counts as a constant-zero regressor.
ZERO_COLUMN = 1e-12


def correlation_pe(M, mandatory=None):
    """``(pe_min_eig, pe_condition)`` of a second-moment matrix M.

    Parameters
    ----------
    M : numpy.ndarray, shape (n, n)
        ``(1/W) Σ φφᵀ`` over the window.
    mandatory : sequence of bool, optional
        Columns whose vanishing means "no excitation" (default: all).  A vanishing optional column is
        left out of the metric.

    Returns
    -------
    (float, float)
        ``(0, inf)`` when a mandatory column vanishes or M is empty.
    """
    M = np.asarray(M, dtype=float)
    n = M.shape[0]
    if n == 0:
        return 0.0, math.inf
    d = np.diag(M).copy()
    big = d.max() if d.size else 0.0
    if not big > 0.0:
        return 0.0, math.inf
    mandatory = np.ones(n, bool) if mandatory is None else np.asarray(mandatory, bool)
    zero = d < ZERO_COLUMN * big
    if np.any(zero & mandatory):
        return 0.0, math.inf
    keep = ~zero
    Mk = M[np.ix_(keep, keep)]
    s = np.sqrt(np.diag(Mk))
    C = Mk / np.outer(s, s)
    w = np.linalg.eigvalsh(0.5 * (C + C.T))
    lo, hi = float(w[0]), float(w[-1])
    if lo <= 0.0:
        return max(lo, 0.0), math.inf
    return lo, hi / lo


def windowed_pe(X, window, mandatory=None):
    """Worst (smallest) ``pe_min_eig`` over consecutive non-overlapping windows of ``window`` rows of X.

    Returns
    -------
    (float, float, numpy.ndarray)
        ``(min over windows, median over windows, per-window values)``; NaN if X has fewer rows than a window.
    """
    X = np.asarray(X, dtype=float)
    n_win = X.shape[0] // window
    if n_win == 0:
        return math.nan, math.nan, np.zeros(0)
    values = np.array([correlation_pe(X[i * window:(i + 1) * window].T @ X[i * window:(i + 1) * window] / window,
                                      mandatory)[0] for i in range(n_win)])
    return float(values.min()), float(np.median(values)), values


class SlidingMoments:
    """Σ φφᵀ (and with ``cross`` Σ zφᵀ, Σ zzᵀ) over the last ``length`` pushed rows, for the online PE tests.

    Parameters
    ----------
    dims : int
        Length of the rows.
    length : int
        Window length W in rows.
    cross : bool
        Keep instrument rows as well (the predicted variance of the PMSM test needs Σzφᵀ and Σzzᵀ).

    Notes
    -----
    A push only stores the row in a ring buffer; the sums are formed when they are read (once per status
    period), which costs less than updating them per sample and cannot accumulate rounding.
    """

    def __init__(self, dims, length, cross=False):
        self.dims = int(dims)
        self.length = int(length)
        self.cross = bool(cross)
        self.reset()

    def reset(self):
        self._phi = np.zeros((self.length, self.dims))
        self._z = np.zeros((self.length, self.dims)) if self.cross else None
        self.count = 0
        self._head = 0

    def push(self, phi, z=None):
        """Store a row (and its instrument row when ``cross``)."""
        h = self._head
        self._phi[h] = phi
        if self.cross:
            self._z[h] = phi if z is None else z
        self._head = (h + 1) % self.length
        if self.count < self.length:
            self.count += 1

    def _rows(self, buf):
        return buf[:self.count] if self.count < self.length else buf

    @property
    def pp(self):
        r = self._rows(self._phi)
        return r.T @ r

    @property
    def zp(self):
        return self._rows(self._z).T @ self._rows(self._phi)

    @property
    def zz(self):
        r = self._rows(self._z)
        return r.T @ r

    @property
    def full(self):
        return self.count == self.length

    def pe(self, mandatory=None):
        """``(pe_min_eig, pe_condition)`` of the window (:func:`correlation_pe`)."""
        if self.count == 0:
            return 0.0, math.inf
        return correlation_pe(self.pp / self.count, mandatory)


class SlidingStats:
    """Mean and spread of a few scalar channels over the last ``length`` pushes (ring buffer, read lazily)."""

    def __init__(self, channels, length):
        self.channels = int(channels)
        self.length = int(length)
        self.reset()

    def reset(self):
        self._buf = np.zeros((self.length, self.channels))
        self.count = 0
        self._head = 0

    def push(self, values):
        self._buf[self._head] = values
        self._head = (self._head + 1) % self.length
        if self.count < self.length:
            self.count += 1

    def _rows(self):
        return self._buf[:self.count] if self.count < self.length else self._buf

    @property
    def full(self):
        return self.count == self.length

    def mean(self):
        return self._rows().mean(axis=0) if self.count else np.zeros(self.channels)

    def mean_square(self):
        r = self._rows()
        return (r * r).mean(axis=0) if self.count else np.zeros(self.channels)

    def std(self):
        return self._rows().std(axis=0) if self.count else np.zeros(self.channels)
