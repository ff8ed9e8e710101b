"""Levant's arbitrary-order robust exact differentiator, recursive form (chapter eq. (20)).

The sliding laws need s, ṡ, …, s⁽ʳ⁻¹⁾ but only s is measured; this differentiator gives them with finite-time
convergence when f⁽ⁿ⁾ is L-Lipschitz, and with the optimal accuracy orders ε^{(n+1−i)/(n+1)} under noise
of size ε (Levant 2003). The update is written on Python floats with ``math`` because it runs at every
controller sample (n ≤ 3 in the schemes).
"""
import math

from robust_control_ros import config_values as cv
from robust_control_ros.errors import CommandError, ConfigError

__all__ = ['LEVANT_2003', 'LEVANT_2005', 'DISCRETIZATIONS', 'lambdas_from_L', 'LevantDifferentiator']

#: Levant's 2003 coefficients c_0 … c_5, used for the recommended gains.
LEVANT_2003 = (1.1, 1.5, 2.0, 3.0, 5.0, 8.0)
#: Levant's 2005 and later coefficients; they differ from 2003 from c_2 on.
LEVANT_2005 = (1.1, 1.5, 3.0, 5.0, 8.0, 12.0)

DISCRETIZATIONS = ('euler', 'taylor')


def lambdas_from_L(n, L, coeffs=LEVANT_2003):
    """Absolute gains λ_0 … λ_n of an order-n differentiator for a Lipschitz constant L (chapter (20); L-scaled).

    Parameters
    ----------
    n : int
        Differentiator order, 0 ≤ n < len(coeffs).
    L : float
        Lipschitz constant of f⁽ⁿ⁾ (a bound of |f⁽ⁿ⁺¹⁾|), in the unit of f per sⁿ⁺¹; > 0.
    coeffs : sequence of float
        Levant's c_0, c_1, … (:data:`LEVANT_2003` or :data:`LEVANT_2005`).

    Returns
    -------
    tuple of float
        λ_i = c_{n−i} L^{1/(n−i+1)}, i = 0 … n, in the chapter's indexing: the sign term (last line) gets
        c_0 L = 1.1 L, the square-root term c_1 L^{1/2}, and so on. E.g. n = 2, L = 2·10⁶ gives
        (251.98, 2121.3, 2.2·10⁶).

    Raises
    ------
    ConfigError
        Naming ``n`` or ``L``.

    Notes
    -----
    Reading Levant's "λ0 = 1.1, λ1 = 1.5, …" as the chapter's λ_0 (first line) instead fails completely on
    the S7 test signal (errors of 26 … 2.6·10⁴ instead of 10⁻⁹ … 0.6); the index reversal is essential.
    """
    if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n < len(coeffs):
        raise ConfigError('n', f'differentiator order must be an integer in [0, {len(coeffs) - 1}], got {n!r}')
    L = cv.number(L, 'L', lo=0.0, lo_open=True)
    return tuple(coeffs[n - i] * L ** (1.0 / (n - i + 1)) for i in range(n + 1))


class LevantDifferentiator:
    """Order-n recursive robust exact differentiator with absolute gains λ_0 … λ_n (chapter (20)).

    ::

        v_0 = −λ_0 |z_0 − f|^{n/(n+1)} sgn(z_0 − f) + z_1
        v_i = −λ_i |z_i − v_{i−1}|^{(n−i)/(n−i+1)} sgn(z_i − v_{i−1}) + z_{i+1},   0 < i < n
        ż_i = v_i (i < n),   ż_n = −λ_n sgn(z_n − v_{n−1})      (n = 0: ż_0 = −λ_0 sgn(z_0 − f))

    Parameters
    ----------
    n : int
        Order 0 … 5; the outputs z_0 … z_n estimate f, ḟ, …, f⁽ⁿ⁾.
    lambdas : sequence of n + 1 positive floats
        λ_0 … λ_n (chapter indexing; see :func:`lambdas_from_L`).
    discretization : {'euler', 'taylor'}
        ``'euler'`` (default, chapter-like): z_i ← z_i + τ v_i. ``'taylor'`` (Livne & Levant 2014):
        z_i ← z_i + τ v_i + Σ_{l=2}^{n−i} τ^l/l! z_{i+l}, which removes the O(τ) lag of the intermediate
        z_i that explicit Euler has (Livne & Levant 2014). z_n is updated the same way in both.
    z0 : float or sequence of n + 1 floats, optional
        Initial state: a scalar sets z_0 (higher z = 0); default all zero.

    Raises
    ------
    ConfigError
        Naming ``n``, ``lambdas``, ``discretization`` or ``z0``.

    Notes
    -----
    All v_i are computed from the old state and the current sample f_k, then every z_i is advanced
    (explicit Euler), i.e. ``.z`` after :meth:`update` at t_k is the estimate at t_{k+1}. The control laws use the
    state *before* the update at t_k (the package's rule), which is exactly the output of a Simulink forward-Euler
    integrator.
    """

    def __init__(self, n, lambdas, discretization='euler', z0=None):
        if isinstance(n, bool) or not isinstance(n, int) or not 0 <= n <= 5:
            raise ConfigError('n', f'differentiator order must be an integer in [0, 5], got {n!r}')
        self.n = n
        if not isinstance(lambdas, (list, tuple)) and not hasattr(lambdas, '__len__'):
            raise ConfigError('lambdas', f'must be a sequence of {n + 1} positive gains, got {lambdas!r}')
        if len(lambdas) != n + 1:
            raise ConfigError('lambdas', f'must hold n + 1 = {n + 1} positive gains, got {len(lambdas)}')
        self.lambdas = tuple(cv.number(v, f'lambdas[{i}]', lo=0.0, lo_open=True) for i, v in enumerate(lambdas))
        self.discretization = cv.choice(discretization, 'discretization', DISCRETIZATIONS)
        # exponent of the correction term of line i: (n − i)/(n − i + 1)
        self._exp = tuple((n - i) / (n - i + 1.0) for i in range(n + 1))
        self.reset(z0)

    @property
    def z(self):
        """Current estimates (z_0, …, z_n) ≈ (f, ḟ, …, f⁽ⁿ⁾), a tuple of floats."""
        return tuple(self._z)

    def reset(self, z0=None):
        """Set the state: ``None`` → all zero; a float → (z0, 0, …, 0); a sequence → all n + 1 values.

        Raises
        ------
        ConfigError
            Naming ``z0`` for a wrong length or a non-finite value.
        """
        n = self.n
        if z0 is None:
            z = [0.0] * (n + 1)
        elif isinstance(z0, (int, float)) and not isinstance(z0, bool):
            z = [float(z0)] + [0.0] * n
        else:
            try:
                z = [float(v) for v in z0]
            except (TypeError, ValueError):
                raise ConfigError('z0', f'must be a number or {n + 1} numbers, got {z0!r}') from None
            if len(z) != n + 1:
                raise ConfigError('z0', f'must hold n + 1 = {n + 1} values, got {len(z)}')
        if not all(math.isfinite(v) for v in z):
            raise ConfigError('z0', f'must be finite, got {z}')
        self._z = z

    def load(self, z):
        """Take the state ``z`` (n + 1 floats) that a compiled copy of :meth:`update` computed (no checks)."""
        self._z = list(z)

    def update(self, f, tau):
        """Advance the state by one sample of f over the step τ.

        Parameters
        ----------
        f : float
            Current sample f_k of the signal.
        tau : float
            Sampling step, s (> 0).

        Returns
        -------
        tuple of float
            The new state (z_0, …, z_n), the estimate for t_k + τ.

        Raises
        ------
        CommandError
            For a non-finite ``f`` or a non-positive / non-finite ``tau``; the state is left untouched, so a
            lost sample never poisons later estimates.
        """
        f = float(f)
        if not math.isfinite(f):
            raise CommandError(f'differentiator input must be finite, got {f}')
        if not (tau > 0.0 and math.isfinite(tau)):
            raise CommandError(f'differentiator step tau must be a positive finite number of seconds, got {tau}')
        z = self._z
        n = self.n
        lam = self.lambdas
        ex = self._exp
        if n == 0:
            e = z[0] - f
            self._z = [z[0] - tau * lam[0] * (1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0))]
            return tuple(self._z)
        if self.discretization == 'euler':    # z_i + τ v_i as each v_i is known: one pass, no list of v
            new = []
            prev = f
            zi = z[0]
            for i in range(n):
                e = zi - prev
                if e > 0.0:
                    corr = -lam[i] * e ** ex[i]
                elif e < 0.0:
                    corr = lam[i] * (-e) ** ex[i]
                else:
                    corr = 0.0
                z_next = z[i + 1]
                prev = corr + z_next
                new.append(zi + tau * prev)
                zi = z_next
            e = z[n] - prev
            zn = z[n] - tau * lam[n] * (1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0))
            new.append(zn)
            self._z = new
            return tuple(new)
        v = [0.0] * n
        prev = f
        for i in range(n):
            e = z[i] - prev
            if e > 0.0:
                corr = -lam[i] * e ** ex[i]
            elif e < 0.0:
                corr = lam[i] * (-e) ** ex[i]
            else:
                corr = 0.0
            prev = v[i] = corr + z[i + 1]
        e = z[n] - prev
        zn = z[n] - tau * lam[n] * (1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0))
        new = []
        for i in range(n):
            acc = z[i] + tau * v[i]
            term = tau
            for ell in range(2, n - i + 1):
                term *= tau / ell
                acc += term * z[i + ell]
            new.append(acc)
        new.append(zn)
        self._z = new
        return tuple(new)
