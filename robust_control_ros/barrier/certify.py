"""Interval-arithmetic proofs of the accuracy of the feedback linearisation: Prop. 2 and Lemma 1.

The inverse (19) of the driver map is exact up to the mismatch Ψ of (18), (21); Lemma 1 bounds it by
|Ψ| < 0.01001 for every normalised duty δ̃ ∈ [0, 1] and back-EMF e_a ∈ [0, V̂), which is the 1 %
accuracy claimed by Proposition 1. The paper proves the bound with the Coq Interval tactic through
Proposition 2 (the cubic (3a − a³)/2 approximates sin(πa/2) within 0.02002) and the parametrisation
of Sec. V-C (with e_a = V̂ cos s, see below). This module repeats both proofs with mpmath's interval
arithmetic (``mpmath.iv``,
outward rounding) over the whole domain, not over a grid, and returns what was established as a
:class:`Certificate`.

The symbol ``a`` is the dummy variable of Prop. 2 / Lemma 2 (δ̃ = (1 − a)/2), ``s`` the angle of the
parametrisation e_a = V̂ cos s of the proof of Lemma 1 (Sec. V-C; the printed e_a = V̂(1 − 2s/π) does not
reproduce the printed Ψ̄, e_a = V̂ cos s does).
"""
import math
import time
from dataclasses import dataclass

import numpy as np
from mpmath import iv, mp

__all__ = ['Certificate', 'xi', 'psi_bar', 'prove_xi_bounds', 'prove_psi_bar_bounds', 'psi_bar_enclosure',
           'prove_lemma_1']


@dataclass(frozen=True)
class Certificate:
    """Outcome of an interval proof.

    Attributes
    ----------
    claim : str
        The statement, in words.
    proved : bool
        True if every box of the domain was settled; False if the bisection hit ``max_depth``.
    n_boxes : int
        Boxes examined (settled and split).
    max_depth : int
        Deepest bisection level reached.
    upper_bound : float or None
        The upper bound actually established for the quantity of the claim (≤ the target).
    lower_bound : float or None
        The lower bound actually established.
    time_s : float
        Wall time, s.
    failure : str or None
        The box that could not be settled, when ``proved`` is False.
    parts : tuple of Certificate
        Sub-proofs a combined claim rests on.
    """

    claim: str
    proved: bool
    n_boxes: int
    max_depth: int
    upper_bound: float | None
    lower_bound: float | None
    time_s: float
    failure: str | None = None
    parts: tuple = ()


# ------------------------------------------------------------------------------------------------
# floating-point versions (for tests and plots; not part of any proof)
# ------------------------------------------------------------------------------------------------
def xi(a):
    """ξ(a) = sin(πa/2) − (3a − a³)/2, the error of the cubic approximation of Prop. 2 (float)."""
    a = np.asarray(a, dtype=float)
    value = np.sin(0.5 * np.pi * a) - 0.5 * (3.0 * a - a ** 3)
    return float(value) if value.ndim == 0 else value


def psi_bar(a, s):
    """Ψ̄(a, s) = Ψ((1 − a)/2, V̂ cos s) in closed form (proof of Lemma 1, Sec. V-C), float.

    Parameters
    ----------
    a : float or array_like
        δ̃ = (1 − a)/2; a ∈ [0, 1] covers δ̃ ∈ [0, ½], a ∈ [−1, 0] the other half.
    s : float or array_like
        e_a = V̂ cos s, s ∈ (0, π/2]; s → 0 is e_a → V̂.

    Returns
    -------
    float or ndarray

    Notes
    -----
    Ψ̄ = ½ [sin(πa/2) − (sin(a s) − a s cos s)/(sin s − s cos s)], derived from (21) in
    :func:`prove_psi_bar_bounds`. It equals the form
    ½(sin(πa/2) − a − a(1 − a)[Φ(s) − Φ(as)]/[(1 − a) s Φ'(s)]) with Φ(s) = sin(s)/s. Loses accuracy
    to cancellation for s below ≈ 1e-3 (e/V̂ above 1 − 5e-7).
    """
    a = np.asarray(a, dtype=float)
    s = np.asarray(s, dtype=float)
    value = 0.5 * (np.sin(0.5 * np.pi * a) - (np.sin(a * s) - a * s * np.cos(s)) / (np.sin(s) - s * np.cos(s)))
    return float(value) if value.ndim == 0 else value


# ------------------------------------------------------------------------------------------------
# interval helpers
# ------------------------------------------------------------------------------------------------
_PREC = 53


class _precision:
    """Run with mpmath's interval context at a given binary precision, restoring it afterwards."""

    def __init__(self, prec):
        self.prec = prec

    def __enter__(self):
        self.saved = iv.prec
        iv.prec = self.prec

    def __exit__(self, *exc):
        iv.prec = self.saved


def _lo(x):
    """Exact lower endpoint of an interval, as an mpf."""
    return mp.make_mpf(x._mpi_[0])


def _hi(x):
    """Exact upper endpoint of an interval, as an mpf."""
    return mp.make_mpf(x._mpi_[1])


def _iv_xi(a):
    return iv.sin(iv.pi * a / 2) - (3 * a - a ** 3) / 2


def _iv_dxi(a):
    """ξ'(a) = (π/2) cos(πa/2) − 3(1 − a²)/2."""
    return iv.pi / 2 * iv.cos(iv.pi * a / 2) - 3 * (1 - a ** 2) / 2


def _iv_d2xi(a):
    """ξ''(a) = −(π²/4) sin(πa/2) + 3a."""
    return -(iv.pi ** 2 / 4) * iv.sin(iv.pi * a / 2) + 3 * a


# ------------------------------------------------------------------------------------------------
# Proposition 2
# ------------------------------------------------------------------------------------------------
def prove_xi_bounds(lo=0.0, hi=0.02002, *, max_depth=40):
    """Prove lo ≤ ξ(a) = sin(πa/2) − (3a − a³)/2 ≤ hi for every a ∈ [0, 1] (Prop. 2, Sec. V-C).

    Parameters
    ----------
    lo : float
        Lower bound to establish; ξ(0) = ξ(1) = 0, so lo ≤ 0 is required for a proof.
    hi : float or str
        Upper bound to establish (the paper's 0.02002; max ξ ≈ 0.0200170 at a ≈ 0.4428). A string is
        read as a decimal and the bound is its lower enclosure, so the claim holds for the decimal.
    max_depth : int
        Deepest bisection level before giving up (box width 2^-max_depth).

    Returns
    -------
    Certificate
        ``upper_bound`` is the largest interval upper bound over the settled boxes: ξ ≤ upper_bound
        ≤ hi is proved. ``lower_bound`` is the smallest proved lower bound.

    Notes
    -----
    Adaptive bisection of [0, 1]. A box X = [l, r] is settled when both sides are proved:

    * upper: the smaller of the natural interval extension ξ(X) and the centred (mean-value) form
      ξ(m) + ξ'(X)(X − m), m the midpoint, has upper endpoint ≤ hi. The centred form is what makes
      the bound provable: its overestimate shrinks with the square of the width, and the margin at the
      maximum is only 3e-6;
    * lower: either the same enclosures give ≥ lo, or a monotonicity argument does. ξ touches 0 at
      both ends (a simple zero at 0 with ξ'(0) = (π − 3)/2 > 0, a double zero at 1), so no enclosure
      of ξ on a box containing an end can be ≥ 0. Instead:

      - if ξ'(X) > 0, min over X is ξ(l): exactly 0 when l = 0, else the lower endpoint of ξ([l, l]);
      - if ξ'(X) < 0, min over X is ξ(r): exactly 0 when r = 1;
      - if r = 1 and ξ''(X) > 0 (ξ''(1) = 3 − π²/4 > 0), ξ' is increasing on X and ξ'(1) = 0, so
        ξ' ≤ 0 on X and min over X is ξ(1) = 0 (the paper's argument on [0.99, 1]).

      The only facts used outside interval arithmetic are the exact values ξ(0) = 0, ξ(1) = 0 and
      ξ'(1) = 0 (sin 0 = 0, sin(π/2) = 1, cos(π/2) = 0).

    Interval evaluation uses mpmath ``iv`` at 53-bit precision with outward rounding; π is an
    enclosing interval. Runtime ≈ 0.03 s, about 100 boxes for hi = 0.02002.
    """
    start = time.perf_counter()
    with _precision(_PREC):
        target_hi = _lo(iv.mpf(hi if isinstance(hi, str) else float(hi)))
        target_lo = mp.mpf(float(lo))
        zero = mp.mpf(0)
        stack = [(mp.mpf(0), mp.mpf(1), 0)]
        n_boxes = depth_reached = 0
        best_hi, best_lo = mp.mpf('-inf'), mp.mpf('inf')
        while stack:
            left, right, depth = stack.pop()
            n_boxes += 1
            depth_reached = max(depth_reached, depth)
            box = iv.mpf([left, right])
            mid = (left + right) / 2
            slope = _iv_dxi(box)
            natural = _iv_xi(box)
            centred = _iv_xi(iv.mpf(mid)) + slope * (box - mid)
            upper = min(_hi(natural), _hi(centred))
            lower = max(_lo(natural), _lo(centred))
            if lower < target_lo and target_lo <= zero:
                lower = max(lower, _monotone_lower_bound(left, right, slope, box))
            if upper <= target_hi and lower >= target_lo:
                best_hi, best_lo = max(best_hi, upper), min(best_lo, lower)
                continue
            if depth >= max_depth:
                return Certificate(
                    claim=f'{lo} <= xi(a) <= {hi} for all a in [0, 1]', proved=False, n_boxes=n_boxes,
                    max_depth=depth_reached, upper_bound=None, lower_bound=None,
                    time_s=time.perf_counter() - start,
                    failure=f'box [{left}, {right}]: enclosure [{lower}, {upper}]')
            stack.extend([(mid, right, depth + 1), (left, mid, depth + 1)])
    return Certificate(claim=f'{lo} <= xi(a) <= {hi} for all a in [0, 1]', proved=True, n_boxes=n_boxes,
                       max_depth=depth_reached, upper_bound=float(best_hi), lower_bound=float(best_lo),
                       time_s=time.perf_counter() - start)


def _monotone_lower_bound(left, right, slope, box):
    """Lower bound of ξ on [left, right] from a proved sign of ξ' or ξ'' (-inf if none applies)."""
    if _lo(slope) > 0:                                   # increasing: the minimum is at the left end
        return mp.mpf(0) if left == 0 else _lo(_iv_xi(iv.mpf(left)))
    if _hi(slope) < 0:                                   # decreasing: the minimum is at the right end
        return mp.mpf(0) if right == 1 else _lo(_iv_xi(iv.mpf(right)))
    if right == 1 and _lo(_iv_d2xi(box)) > 0:            # ξ' increasing up to ξ'(1) = 0
        return mp.mpf(0)
    return mp.mpf('-inf')


# ------------------------------------------------------------------------------------------------
# Lemma 1
# ------------------------------------------------------------------------------------------------
#: Last index n of the truncated series; the tail is enclosed rigorously (see prove_psi_bar_bounds).
_TERMS = 14


def _factorials():
    return [iv.mpf(math.factorial(2 * n + 1)) for n in range(_TERMS + 2)]


def _tail_bound(fact):
    """T ≥ |Σ_{n>N} term_n| for every series of :func:`_sign_facts` on u ≤ π²/4 (item 4 of the proof)."""
    n = _TERMS + 1
    return _hi(iv.mpf(n) ** 3 * (iv.pi ** 2 / 4) ** (n - 1) / fact[n] / iv.mpf('0.99'))


def _p_n(n, x):
    """p_n(x) = Σ_{j=0}^{n-2} (n − 1 − j) x^j, Horner form."""
    acc = iv.mpf(0)
    for j in range(n - 2, -1, -1):
        acc = acc * x + (n - 1 - j)
    return acc


def _series(coefficient, u, n0, fact, tail):
    """Σ_{n=n0}^{N} (−1)^n c_n u^(n−n0) / (2n+1)! plus the tail enclosure [−tail, tail]."""
    total = iv.mpf(0)
    power = iv.mpf(1)
    for n in range(n0, _TERMS + 1):
        term = coefficient(n) * power / fact[n]
        total = total + term if n % 2 == 0 else total - term
        power = power * u
    return total + iv.mpf([-tail, tail])


def _sign_facts():
    """The four series of the Lemma-1 proof with their required sign: name -> (f(x, u), sign)."""
    return {
        'Pden(u) > 0': (lambda x, u, f, t: _series(lambda n: -2 * n, u, 1, f, t), +1),
        "Pden'(u) < 0": (lambda x, u, f, t: _series(lambda n: -2 * n * (n - 1), u, 2, f, t), -1),
        'G(x, u) > 0': (lambda x, u, f, t: _series(lambda n: _p_n(n, x), u, 2, f, t), +1),
        "(u G)'(x, u) > 0": (lambda x, u, f, t: _series(lambda n: (n - 1) * _p_n(n, x), u, 2, f, t), +1),
    }


def prove_psi_bar_bounds(*, max_depth=12):
    """Prove 0 ≤ Ψ̄(a, s) ≤ ½ ξ(a) for every a ∈ [0, 1] and s ∈ (0, π/2] (Lemma 1 without Prop. 2).

    In the original variables: 0 ≤ Ψ(δ̃, e_a) ≤ ½ ξ(1 − 2δ̃) for every δ̃ ∈ [0, ½] and every
    e_a ∈ [0, V̂) — the whole domain, including e_a → V̂, not a grid.

    Parameters
    ----------
    max_depth : int
        Deepest bisection level of the (x, u) boxes.

    Returns
    -------
    Certificate
        ``upper_bound`` = 0 and ``lower_bound`` = −∞ refer to Ψ̄ − ½ξ; see ``parts`` for the four sign
        facts, each with its own box count.

    Notes
    -----
    Derivation (exact algebra; checked numerically by the tests, not by the interval code):

    1. With e_a = V̂ cos s, (15a) gives δ_m = ½ − s/π, hence σ = π(1 − 2δ_m) = 2s and q = tan(πδ_m)
       = cot s; with δ̃ = (1 − a)/2, σδ̃ = (1 − a)s, cos(πδ̃) = sin(πa/2) and sin²(πδ̃/2) =
       (1 − sin(πa/2))/2. Multiplying numerator and denominator of (21) by sin s:

           Ψ̄(a, s) = ½ [sin(πa/2) − P(a, s)],   P(a, s) = (sin(as) − a s cos s) / (sin s − s cos s).

       P is odd in a, so Ψ̄(−a, s) = −Ψ̄(a, s): this is Lemma 2, and the bound for δ̃ ∈ [½, 1]
       follows from the one proved here. At s = π/2 (e_a = 0), P = sin(πa/2) and Ψ̄ = 0.
    2. Taylor series in u = s², x = a² (they converge for every s):
       sin s − s cos s = s³ Pden(u), Pden(u) = Σ_{n≥1} (−1)^{n+1} 2n u^{n−1}/(2n+1)!, and
       collecting sin(as) − a s cos s term by term, with (n − 1) − n x + x^n = (1 − x)² p_n(x),
       p_n(x) = Σ_{j=0}^{n−2} (n − 1 − j) x^j:

           P(a, s) = (3a − a³)/2 + a (1 − a²)² Λ(x, u),   Λ = u G(x, u) / Pden(u),
           G(x, u) = Σ_{n≥2} (−1)^n p_n(x) u^{n−2} / (2n+1)!,

       so that  Ψ̄(a, s) = ½ ξ(a) − ½ a (1 − a²)² Λ(a², s²).
    3. Proved here by interval arithmetic on x ∈ [0, 1], u ∈ [0, π²/4]: Pden > 0, Pden' < 0, G > 0
       and (uG)' > 0. Hence Λ ≥ 0, i.e. Ψ̄ ≤ ½ ξ(a); and ∂Λ/∂u = [(uG)' Pden − uG Pden']/Pden² > 0,
       so Λ(x, u) ≤ Λ(x, π²/4) and Ψ̄(a, s) ≥ Ψ̄(a, π/2) = 0 (the paper's "Ψ̄ non-increasing in s").
    4. Truncation: the series are summed up to n = 14 and the tail is added as [−T, T]. For n ≥ 2
       every coefficient is at most n³ (2n, 2n(n − 1), p_n(1) = n(n − 1)/2, (n − 1)p_n(1)) and
       u^k ≤ (π²/4)^{n−1}, so |term_n| ≤ t_n = n³ (π²/4)^{n−1}/(2n+1)!; for n ≥ 15,
       t_{n+1}/t_n < 0.01, hence tail ≤ t_15/0.99 =: T (≈ 1.3e-25), computed with intervals.

    What is proved by machine: the sign facts of item 3 (rigorous, outward-rounded intervals).
    What rests on the algebra of items 1-2 (hand derivation, verified numerically against (21)
    to ≈ 1e-12 in the tests): the identity between (21) and the form used. The identity between
    (21) and the definition (17c) is the paper's and is checked numerically in the driver tests.
    """
    start = time.perf_counter()
    parts = []
    with _precision(_PREC):
        fact = _factorials()
        u_max = iv.pi ** 2 / 4
        tail = _tail_bound(fact)
        for name, (function, sign) in _sign_facts().items():
            parts.append(_prove_sign(name, function, sign, u_max, fact, tail, max_depth))
    proved = all(p.proved for p in parts)
    return Certificate(
        claim='0 <= psi_bar(a, s) <= xi(a)/2 for all a in [0, 1], s in (0, pi/2]', proved=proved,
        n_boxes=sum(p.n_boxes for p in parts), max_depth=max(p.max_depth for p in parts),
        upper_bound=0.0 if proved else None, lower_bound=None, time_s=time.perf_counter() - start,
        failure=None if proved else '; '.join(p.failure for p in parts if p.failure), parts=tuple(parts))


def _prove_sign(name, function, sign, u_max, fact, tail, max_depth):
    """Bisect [0, 1] × [0, u_max] until sign·f > 0 is proved on every box.

    The certificate's ``lower_bound`` is the smallest proved lower bound of sign·f over the boxes.
    """
    start = time.perf_counter()
    stack = [(iv.mpf([0, 1]), iv.mpf([0, _hi(u_max)]), 0)]
    n_boxes = depth_reached = 0
    worst = mp.mpf('inf')
    while stack:
        x, u, depth = stack.pop()
        n_boxes += 1
        depth_reached = max(depth_reached, depth)
        value = function(x, u, fact, tail)
        margin = _lo(value) if sign > 0 else -_hi(value)
        if margin > 0:
            worst = min(worst, margin)
            continue
        if depth >= max_depth:
            return Certificate(claim=name, proved=False, n_boxes=n_boxes, max_depth=depth_reached,
                               upper_bound=None, lower_bound=None, time_s=time.perf_counter() - start,
                               failure=f'{name}: box x={x}, u={u}, value {value}')
        x_lo, x_hi, u_lo, u_hi = _lo(x), _hi(x), _lo(u), _hi(u)
        if x_hi - x_lo >= (u_hi - u_lo) / _hi(u_max):
            mid = (x_lo + x_hi) / 2
            stack += [(iv.mpf([x_lo, mid]), u, depth + 1), (iv.mpf([mid, x_hi]), u, depth + 1)]
        else:
            mid = (u_lo + u_hi) / 2
            stack += [(x, iv.mpf([u_lo, mid]), depth + 1), (x, iv.mpf([mid, u_hi]), depth + 1)]
    return Certificate(claim=name, proved=True, n_boxes=n_boxes, max_depth=depth_reached,
                       upper_bound=None, lower_bound=float(worst),
                       time_s=time.perf_counter() - start)


def psi_bar_enclosure(a, s):
    """Rigorous enclosure of Ψ̄(a, s) from the decomposition Ψ̄ = ½ξ(a) − ½a(1 − a²)² Λ(a², s²).

    Parameters
    ----------
    a : float
        In [−1, 1].
    s : float
        In [0, π/2]; s = 0 gives the supremum ½ ξ(a) of Ψ (e_a → V̂).

    Returns
    -------
    (float, float)
        Lower and upper end of an interval that contains Ψ̄(a, s).

    Notes
    -----
    Uses the same truncated series and tail bound as :func:`prove_psi_bar_bounds`, so comparing it
    with (21) checks the algebra that proof rests on. Free of the cancellation of the closed form at
    small s.
    """
    with _precision(_PREC):
        fact = _factorials()
        tail = _tail_bound(fact)
        facts = _sign_facts()
        A = iv.mpf(float(a))
        x, u = A * A, iv.mpf(float(s)) ** 2
        pden = facts['Pden(u) > 0'][0](x, u, fact, tail)
        g = facts['G(x, u) > 0'][0](x, u, fact, tail)
        value = _iv_xi(A) / 2 - A * (1 - x) ** 2 * u * g / pden / 2
        return float(_lo(value)), float(_hi(value))


def prove_lemma_1(bound=0.01001):
    """Prove |Ψ(δ̃, e_a)| ≤ ½ max ξ < bound for every δ̃ ∈ [0, 1], e_a ∈ [0, V̂) (Lemma 1, Sec. V-B).

    Parameters
    ----------
    bound : float
        The paper's 0.01001.

    Returns
    -------
    Certificate
        ``upper_bound`` is the bound established on |Ψ| (half the proved bound on ξ, ≈ 0.0100099);
        ``parts`` are the certificates of :func:`prove_xi_bounds` and :func:`prove_psi_bar_bounds`.

    Notes
    -----
    0 ≤ Ψ̄(a, s) ≤ ½ ξ(a) (:func:`prove_psi_bar_bounds`) and ξ(a) ≤ U < 2·bound
    (:func:`prove_xi_bounds` with hi = 2·bound) give 0 ≤ Ψ ≤ U/2 on δ̃ ∈ [0, ½]; the oddness of Ψ̄ in a
    (Lemma 2) gives −U/2 ≤ Ψ ≤ 0 on [½, 1]. The statement is about Ψ of (21) in exact arithmetic; a
    float64 evaluation near e_a → V̂ differs by cancellation (float64 gives 0.0100086–0.0100088
    for the exact supremum 0.0100085).
    """
    start = time.perf_counter()
    xi_part = prove_xi_bounds(0.0, 2.0 * bound)
    psi_part = prove_psi_bar_bounds()
    proved = xi_part.proved and psi_part.proved and 0.5 * xi_part.upper_bound < bound
    upper = 0.5 * xi_part.upper_bound if proved else None
    return Certificate(claim=f'|psi(delta_tilde, e_a)| < {bound} for all delta_tilde in [0, 1], e_a in [0, V_hat)',
                       proved=proved, n_boxes=xi_part.n_boxes + psi_part.n_boxes,
                       max_depth=max(xi_part.max_depth, psi_part.max_depth), upper_bound=upper,
                       lower_bound=-upper if proved else None, time_s=time.perf_counter() - start,
                       failure=None if proved else (xi_part.failure or psi_part.failure),
                       parts=(xi_part, psi_part))
