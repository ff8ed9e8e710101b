"""Levant's nested r-sliding controllers (chapter eqs. (8)–(10), corrected).

For a chain s⁽ʳ⁾ = a + b·u with |a| ≤ C and 0 < K_m ≤ b ≤ K_M, u = −α sgn ψ_{r−1,r}(s, ṡ, …, s⁽ʳ⁻¹⁾) drives
s, ṡ, …, s⁽ʳ⁻¹⁾ to zero in finite time once α is large enough; sampled at step τ the accuracy is
|s| ≈ μ α τ^r (Levant's accuracy of r-sliding under sampling). Conventions: sgn(0) = 0, fractional powers of |x|.

The explicit laws for r = 1 … 4 are written with ``math`` on Python floats because they run at every
controller sample; :func:`nested_surface` also implements the general recursion of (9) for any r.
"""
import math

from robust_control_ros.errors import CommandError, ConfigError

__all__ = ['NESTED_BETAS', 'nested_surface', 'nested', 'nested_scaled', 'ScaledNestedLaw']

#: Levant's β_1 … β_{r−1} of the listed controllers (chapter eq. (10)).
NESTED_BETAS = {1: (), 2: (1.0,), 3: (1.0, 2.0), 4: (0.5, 1.0, 3.0)}


def _sgn(x):
    """sgn with sgn(0) = 0."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def _homogeneity_p(r):
    """p = lcm(1, …, r) of Levant's listed controllers (6 for r = 3, 12 for r = 4, 60 for r = 5)."""
    p = 1
    for i in range(2, r + 1):
        p = p * i // math.gcd(p, i)
    return p


def _derivatives(r, s_derivs):
    """The first r entries of ``s_derivs`` as floats, refusing a short or non-finite vector."""
    if len(s_derivs) < r:
        raise CommandError(f'a {r}-sliding law needs s, ..., s^({r - 1}) ({r} values), got {len(s_derivs)}')
    d = [float(s_derivs[i]) for i in range(r)]
    for v in d:
        if not math.isfinite(v):
            raise CommandError(f'sliding variable and its derivatives must be finite, got {d}')
    return d


def _check_order(r):
    if isinstance(r, bool) or not isinstance(r, int) or r < 1:
        raise ConfigError('r', f'sliding order must be an integer >= 1, got {r!r}')


def nested_surface(s_derivs, betas, p=None):
    """ψ_{r−1,r}(s, ṡ, …, s⁽ʳ⁻¹⁾) of the general nested r-sliding recursion (chapter eq. (9) corrected).

    Parameters
    ----------
    s_derivs : sequence of r floats
        s, ṡ, …, s⁽ʳ⁻¹⁾ (r = len(betas) + 1).
    betas : sequence of r − 1 positive floats
        β_1 … β_{r−1}.
    p : float, optional
        Homogeneity exponent (any p > 0); default lcm(1, …, r), which reproduces Levant's listed laws.

    Returns
    -------
    float
        ψ_{r−1,r}; its sign is the switching function of the r-sliding law (ψ_{0,r} = s for r = 1).

    Notes
    -----
    N_{i,r} = (Σ_{j<i} |s⁽ʲ⁾|^{p/(r−j)})^{(r−i)/p} and ψ_{i,r} = s⁽ⁱ⁾ + β_i N_{i,r} sgn ψ_{i−1,r}. The chapter's
    (9) has a spurious minus on N_{1,r}, writes s⁽ʳ⁾ for s⁽ⁱ⁾ and leaves p undefined.
    Weights r, r−1, …, 1 of s, ṡ, … make ψ homogeneous, so the law is invariant to the time scaling of
    :func:`nested_scaled`.
    """
    r = len(betas) + 1
    d = _derivatives(r, s_derivs)
    if p is None:
        p = _homogeneity_p(r)
    psi = d[0]
    acc = 0.0
    for i in range(1, r):
        acc += abs(d[i - 1]) ** (p / (r - i + 1))
        n_ir = acc ** ((r - i) / p)
        psi = d[i] + betas[i - 1] * n_ir * _sgn(psi)
    return psi


def _psi_explicit(r, s):
    """ψ_{r−1,r} of the listed laws, r = 1 … 4 (chapter (10)), on floats ``s``."""
    if r == 1:
        return s[0]
    a0 = abs(s[0])
    if r == 2:
        return s[1] + math.sqrt(a0) * _sgn(s[0])
    if r == 3:
        psi1 = s[1] + a0 ** (2.0 / 3.0) * _sgn(s[0])
        return s[2] + 2.0 * (abs(s[1]) ** 3 + a0 * a0) ** (1.0 / 6.0) * _sgn(psi1)
    a1 = abs(s[1])
    psi1 = s[1] + 0.5 * a0 ** 0.75 * _sgn(s[0])
    n2 = a1 ** 4 + a0 ** 3
    psi2 = s[2] + n2 ** (1.0 / 6.0) * _sgn(psi1)
    n3 = s[2] ** 6 + n2
    return s[3] + 3.0 * n3 ** (1.0 / 12.0) * _sgn(psi2)


def nested(r, s_derivs, alpha, betas=None):
    """Control u = −α sgn ψ_{r−1,r}(s, …, s⁽ʳ⁻¹⁾) of the nested r-sliding law (chapter eqs. (8), (10)).

    Parameters
    ----------
    r : int
        Sliding order ≥ 1 (relative degree of s).
    s_derivs : sequence of floats
        s, ṡ, …, s⁽ʳ⁻¹⁾ (extra entries are ignored), in the unit of s per second^i. In the loops these are
        differentiator outputs z0 … z_{r−1}.
    alpha : float
        Relay gain α > 0, unit of s⁽ʳ⁾ (e.g. rad/s³ for r = 3 on the position error).
    betas : sequence of r − 1 floats, optional
        β_1 … β_{r−1}; default Levant's values :data:`NESTED_BETAS` (required for r ≥ 5, which Levant's
        list in the chapter does not cover).

    Returns
    -------
    float
        u ∈ {−α, 0, α}.

    Raises
    ------
    ConfigError
        Naming ``r`` (not an integer ≥ 1), ``alpha`` (not > 0) or ``betas`` (missing for r ≥ 5, wrong count).
    CommandError
        For fewer than r derivatives or a non-finite one.

    Notes
    -----
    r = 1 … 4 with default β's use the explicit formulas of (10) (with the chapter's r = 4 typos fixed: the
    first term is s⃛, and the inner root has s̈⁶); these agree with :func:`nested_surface`. The
    r = 2 law is the nested 2-sliding controller, not super-twisting (as the chapter claims after (10)); that is (15).
    """
    _check_order(r)
    if not alpha > 0.0:
        raise ConfigError('alpha', f'relay gain must be > 0, got {alpha!r}')
    if betas is None:
        if r not in NESTED_BETAS:
            raise ConfigError('betas', f'no default beta values for r = {r} (defaults exist for r = 1..4); '
                                       f'give {r - 1} positive betas')
        psi = _psi_explicit(r, _derivatives(r, s_derivs))
    else:
        if len(betas) != r - 1:
            raise ConfigError('betas', f'must hold r - 1 = {r - 1} values, got {len(betas)}')
        psi = nested_surface(list(s_derivs)[:r], betas)
    return -alpha * _sgn(psi)


def nested_scaled(r, s_derivs, alpha_total, lam_c, betas=None):
    """Time-scaled nested r-sliding law u = −α sgn ψ_{r−1,r}(s, ṡ/λc, …, s⁽ʳ⁻¹⁾/λc^{r−1}) (after Levant & Michael 2009).

    Parameters
    ----------
    r : int
        Sliding order ≥ 1.
    s_derivs : sequence of floats
        s, ṡ, …, s⁽ʳ⁻¹⁾.
    alpha_total : float
        TOTAL relay gain α = α_b λc^r > 0 (S4: 1e6 with λc = 6.7168; S6: 1e6 with λc = 11.892). Passing the
        base gain α_b here instead makes the law λc^r times too weak (S4 then fails with 6.6 rad errors).
    lam_c : float
        Time-scaling factor λc > 0; 1 reproduces :func:`nested`.
    betas : sequence of floats, optional
        As in :func:`nested`.

    Returns
    -------
    float
        u ∈ {−alpha_total, 0, alpha_total}.

    Raises
    ------
    ConfigError
        As :func:`nested`, and naming ``lam_c`` when it is not > 0 and finite.
    CommandError
        As :func:`nested`.

    Notes
    -----
    If s(t) solves the closed loop of the base law (α_b, λc = 1), then s(λc t) solves that of (α_b λc^r, λc):
    convergence λc times faster, a λc^r times larger tolerated disturbance, and the sampled behaviour at step
    τ equals the base law's at step λc τ (Levant & Michael, IJRNC 19(15), 2009).
    """
    return ScaledNestedLaw(r, alpha_total, lam_c, betas)(s_derivs)


class ScaledNestedLaw:
    """:func:`nested_scaled` with its order, gains and time scaling checked once: ``law(s_derivs)`` per sample.

    Parameters
    ----------
    r, alpha_total, lam_c, betas
        As :func:`nested_scaled`.

    Raises
    ------
    ConfigError
        As :func:`nested_scaled`, at construction.

    Notes
    -----
    A controller calls its laws at every sample (8000 times a second in the chapter's loops), so the checks of
    the configuration are made here once; each call does the arithmetic of :func:`nested_scaled` in the same
    order (the scale factors 1/λc, 1/λc², … are the same floats), so both give the same result to the bit.
    """

    __slots__ = ('r', 'alpha', 'betas', 'factors', '_explicit')

    def __init__(self, r, alpha_total, lam_c, betas=None):
        if not (lam_c > 0.0 and math.isfinite(lam_c)):
            raise ConfigError('lam_c', f'time-scaling factor must be > 0 and finite, got {lam_c!r}')
        _check_order(r)
        if not alpha_total > 0.0:
            raise ConfigError('alpha', f'relay gain must be > 0, got {alpha_total!r}')
        if betas is None and r not in NESTED_BETAS:
            raise ConfigError('betas', f'no default beta values for r = {r} (defaults exist for r = 1..4); '
                                       f'give {r - 1} positive betas')
        if betas is not None and len(betas) != r - 1:
            raise ConfigError('betas', f'must hold r - 1 = {r - 1} values, got {len(betas)}')
        self.r = r
        self.alpha = alpha_total
        self.betas = betas
        factors = [1.0]
        f = 1.0
        for _ in range(1, r):
            f /= lam_c
            factors.append(f)
        self.factors = tuple(factors)
        self._explicit = betas is None

    def __call__(self, s_derivs):
        """u ∈ {−α, 0, α} for s, ṡ, …, s⁽ʳ⁻¹⁾ (CommandError for fewer than r values or a non-finite one)."""
        r = self.r
        if len(s_derivs) < r:
            raise CommandError(f'a {r}-sliding law needs s, ..., s^({r - 1}) ({r} values), got {len(s_derivs)}')
        factors = self.factors
        if r == 1:      # the listed orders without a list: the same products, in the same order
            scaled = (float(s_derivs[0]),)
        elif r == 2:
            scaled = (float(s_derivs[0]), float(s_derivs[1]) * factors[1])
        elif r == 3:
            scaled = (float(s_derivs[0]), float(s_derivs[1]) * factors[1], float(s_derivs[2]) * factors[2])
        elif r == 4:
            scaled = (float(s_derivs[0]), float(s_derivs[1]) * factors[1], float(s_derivs[2]) * factors[2],
                      float(s_derivs[3]) * factors[3])
        else:
            scaled = [float(s_derivs[0])]
            for i in range(1, r):
                scaled.append(float(s_derivs[i]) * factors[i])
        for v in scaled:
            if not math.isfinite(v):
                raise CommandError(f'sliding variable and its derivatives must be finite, got {list(scaled)}')
        psi = _psi_explicit(r, scaled) if self._explicit else nested_surface(scaled, self.betas)
        return -self.alpha * _sgn(psi)
