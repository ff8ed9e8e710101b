"""Recursive least squares and recursive instrumental variables with (conditional) forgetting.

One update per accepted regression row ``y = φᵀθ + e`` with instruments ``z`` (``z = φ`` is RLS)::

    ε  = y − φᵀθ                                    a-priori error
    reject if |ε| > k·sqrt(σ̂²·max(1 + φᵀPz, 1))      OUTLIER (the max keeps RIV defined)
    g  = P z / (λe + φᵀ P z)
    θ ← θ + g ε ;  P ← (P − g φᵀP)/λe ;  RLS: P ← (P + Pᵀ)/2
    trace(P) > trace_max  ⇒  P ← P·trace_max/trace(P)
    S_zz ← λe S_zz + z zᵀ ;  σ̂² ← λσ σ̂² + (1 − λσ) e⁺²,  e⁺ = y − φᵀθ

λe is the forgetting factor of the update: the caller passes 1 while the excitation is poor (conditional
forgetting).  An ``active`` mask holds some coefficients: their rows and columns of P stay as they are and
the caller subtracts their contribution from ``y`` (the coupling gate of the PMSM estimator).
Rejections never modify θ or P.

The update kernel is written in the subset of Python that numba compiles; the ``'python'`` backend runs the
same source uncompiled (slow, a reference for tests), as in the plant simulators.
"""
import math

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros import jit
from robust_control_ros.errors import CommandError, ConfigError

__all__ = ['UPDATED', 'OUTLIER', 'DEGENERATE', 'RecursiveEstimator']


#: Result codes of :meth:`RecursiveEstimator.update`.
UPDATED, OUTLIER, DEGENERATE = 0, 1, 2

# layout of the scalar state vector handed to the kernel
_SIGMA2, _N_UPDATES, _LAM_SIGMA, _TRACE_MAX, _OUTLIER_K, _EPS, _Q = range(7)


def _update_kernel(theta, P, Szz, phi, z, y, lam, active, symmetric, s, work):
    """One RLS/RIV step in place; returns UPDATED, OUTLIER or DEGENERATE (see the module docstring).

    ``s`` holds [σ̂², number of updates, nominal λ for σ̂², trace_max, outlier factor (0: off), ε, φᵀPz];
    ``work`` is scratch of length 2n.
    """
    n = theta.shape[0]
    eps = y
    for i in range(n):
        eps -= phi[i] * theta[i]
    q = 0.0
    for i in range(n):
        pz = 0.0
        fp = 0.0
        if active[i] > 0.0:
            for j in range(n):
                if active[j] > 0.0:
                    pz += P[i, j] * z[j]
                    fp += phi[j] * P[j, i]
            q += phi[i] * pz
        work[i] = pz
        work[n + i] = fp
    s[_EPS] = eps
    s[_Q] = q
    k = s[_OUTLIER_K]
    if k > 0.0 and s[_SIGMA2] > 0.0:
        if abs(eps) > k * math.sqrt(s[_SIGMA2] * max(1.0 + q, 1.0)):
            return 1
    den = lam + q
    if not den > 1e-12:
        return 2
    for i in range(n):
        if active[i] > 0.0:
            theta[i] += work[i] / den * eps
    for i in range(n):
        if active[i] > 0.0:
            gi = work[i] / den
            for j in range(n):
                if active[j] > 0.0:
                    P[i, j] = (P[i, j] - gi * work[n + j]) / lam
    if symmetric:
        for i in range(n):
            for j in range(i + 1, n):
                m = 0.5 * (P[i, j] + P[j, i])
                P[i, j] = m
                P[j, i] = m
    tr = 0.0
    for i in range(n):
        tr += P[i, i]
    if tr > s[_TRACE_MAX]:
        f = s[_TRACE_MAX] / tr
        for i in range(n):
            for j in range(n):
                P[i, j] *= f
    for i in range(n):
        for j in range(n):
            Szz[i, j] = lam * Szz[i, j] + z[i] * z[j]
    e_post = y
    for i in range(n):
        e_post -= phi[i] * theta[i]
    lam_s = min(s[_LAM_SIGMA], 1.0 - 1.0 / (s[_N_UPDATES] + 1.0))
    s[_SIGMA2] = lam_s * s[_SIGMA2] + (1.0 - lam_s) * e_post * e_post
    s[_N_UPDATES] += 1.0
    return 0


_update_py = _update_kernel
_update_nb = jit.kernel(_update_kernel) if jit.numba is not None else None


class RecursiveEstimator:
    """RLS / RIV estimator of θ in ``y = φᵀθ + e`` in the caller's normalised units.

    Parameters
    ----------
    theta0 : sequence of float
        Initial θ (from the guesses of the plant model).
    p0 : float
        Initial covariance ``P0 = p0·I``.
    forgetting : float
        Nominal λ ∈ (0, 1]; also the factor of the running residual variance σ̂² (a running mean for λ = 1).
    trace_max : float
        Bound on trace(P).
    outlier_sigma : float or None
        Outlier threshold k; None disables the test.  The test also needs σ̂² > 0, so it is
        inactive until the first update; the caller enables it after the warm-up.
    instrumental : bool
        True for RIV: the covariance is σ̂²·P·S_zz·Pᵀ and P is not symmetrised.
    backend : {'numba', 'python'}

    Raises
    ------
    ConfigError
        Naming the bad argument.
    """

    def __init__(self, theta0, p0, *, forgetting=1.0, trace_max=1e3, outlier_sigma=None, instrumental=False,
                 backend='numba'):
        theta0 = np.array(theta0, dtype=float).ravel()
        if theta0.size == 0 or not np.all(np.isfinite(theta0)):
            raise ConfigError('theta0', f'must be a non-empty vector of finite numbers, got {theta0!r}')
        self.n = theta0.size
        self._theta0 = theta0
        self.p0 = cv.number(p0, 'p0', lo=0.0, lo_open=True)
        self.forgetting = cv.number(forgetting, 'forgetting', lo=0.0, hi=1.0, lo_open=True)
        self.trace_max = cv.number(trace_max, 'trace_max', lo=0.0, lo_open=True)
        self.outlier_sigma = None if outlier_sigma is None else cv.number(outlier_sigma, 'outlier_sigma', lo=0.0,
                                                                         lo_open=True)
        self.instrumental = cv.flag(instrumental, 'instrumental')
        self.backend = jit.checked_backend(backend, _update_nb)
        self._kernel = _update_nb if self.backend == 'numba' else _update_py
        self._all = np.ones(self.n)
        self._work = np.zeros(2 * self.n)
        self.outlier_test = False
        self.reset()

    def reset(self, theta0=None):
        """θ ← θ0 (or the given vector), P ← p0·I, S_zz ← 0, σ̂² ← 0."""
        if theta0 is not None:
            theta0 = np.array(theta0, dtype=float).ravel()
            if theta0.shape != (self.n,) or not np.all(np.isfinite(theta0)):
                raise ConfigError('theta0', f'must be {self.n} finite numbers, got {theta0!r}')
            self._theta0 = theta0
        self.theta = self._theta0.copy()
        self.P = self.p0 * np.eye(self.n)
        self.Szz = np.zeros((self.n, self.n))
        self._s = np.array([0.0, 0.0, self.forgetting, self.trace_max, 0.0, 0.0, 0.0])

    @property
    def sigma2(self):
        """Running variance of the a-posteriori equation error, normalised units squared."""
        return float(self._s[_SIGMA2])

    @property
    def n_updates(self):
        return int(self._s[_N_UPDATES])

    @property
    def last_error(self):
        """A-priori error ε of the last call (also when it was rejected)."""
        return float(self._s[_EPS])

    def update(self, y, phi, z=None, *, forgetting=None, active=None):
        """Process one regression row; returns :data:`UPDATED`, :data:`OUTLIER` or :data:`DEGENERATE`.

        Parameters
        ----------
        y : float
        phi, z : numpy.ndarray, shape (n,)
            Regressor and instruments (``z=None``: an RLS step).
        forgetting : float, optional
            λe of this step (default the nominal λ); pass 1 while the excitation is poor.
        active : numpy.ndarray of 0/1, optional
            Coefficients to update (default all); the others and their rows/columns of P are held.

        Raises
        ------
        CommandError
            For a non-finite y, φ or z, or a wrong length; θ and P are then untouched.
        """
        phi = np.asarray(phi, dtype=float)
        zz = phi if z is None else np.asarray(z, dtype=float)
        if phi.shape != (self.n,) or zz.shape != (self.n,):
            raise CommandError(f'regression row must have {self.n} entries, got {phi.shape} and {zz.shape}')
        if not math.isfinite(y + float(phi.sum()) + float(zz.sum())):   # NaN/Inf anywhere propagates
            raise CommandError('regression row must be finite')
        lam = self.forgetting if forgetting is None else float(forgetting)
        self._s[_OUTLIER_K] = self.outlier_sigma if (self.outlier_test and self.outlier_sigma) else 0.0
        mask = self._all if active is None else active
        return int(self._kernel(self.theta, self.P, self.Szz, phi, zz, float(y), lam, mask,
                                z is None, self._s, self._work))

    def covariance(self):
        """Cov θ in normalised units: σ̂²P (RLS) or σ̂²·P·S_zz·Pᵀ (RIV)."""
        if self.instrumental:
            return self.sigma2 * (self.P @ self.Szz @ self.P.T)
        return self.sigma2 * self.P
