"""Statistics of a campaign: Wilson score interval of a pass rate, criterion margins, rank correlation."""
import math

import numpy as np

__all__ = ['wilson_interval', 'margin', 'spearman']

#: Normal quantile of a two-sided 95 % interval.
Z95 = 1.959963984540054


def wilson_interval(passed, n, z=Z95):
    """Wilson score interval of a binomial proportion (Wilson 1927, eq. for p̂ ± z√(p̂(1−p̂)/n + z²/4n²)).

    Parameters
    ----------
    passed, n : int
        Successes and trials (0 <= passed <= n).
    z : float
        Normal quantile (default: 95 %, two-sided).

    Returns
    -------
    (float, float)
        Lower and upper bound in [0, 1]; (0, 1) for n = 0.
    """
    if n < 0 or not 0 <= passed <= n:
        raise ValueError(f'need 0 <= passed <= n, got passed={passed}, n={n}')
    if n == 0:
        return 0.0, 1.0
    p = passed / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    lo = 0.0 if passed == 0 else max(0.0, centre - half)          # exact ends where rounding would miss them
    hi = 1.0 if passed == n else min(1.0, centre + half)
    return lo, hi


def margin(criterion, value):
    """Signed, relative distance of ``value`` to failing ``criterion``: > 0 passes, < 0 fails, NaN unknown.

    ``le``/``lt``: (limit − v)/|limit|; ``ge``/``gt``: (v − limit)/|limit|; ``near``: (tol − |v − limit|)/tol;
    ``approx``: (atol + rtol|limit| − |v − limit|) over the same; ``eq``: 0 when equal, −1 otherwise.  A vector
    takes its worst element; a limit of 0 divides by 1 instead.
    """
    try:
        v = np.asarray(value, dtype=float)
        lim = np.asarray(criterion.limit, dtype=float)
        op = criterion.op
        with np.errstate(invalid='ignore', divide='ignore'):
            if op in ('le', 'lt'):
                m = (lim - v) / _nonzero(np.abs(lim))
            elif op in ('ge', 'gt'):
                m = (v - lim) / _nonzero(np.abs(lim))
            elif op == 'near':
                tol = np.asarray(criterion.tol, dtype=float)
                m = (tol - np.abs(v - lim)) / _nonzero(tol)
            elif op == 'approx':
                tol = criterion.atol + criterion.rtol * np.abs(lim)
                m = (tol - np.abs(v - lim)) / _nonzero(tol)
            else:
                m = np.where(v == lim, 0.0, -1.0)
        m = np.asarray(m, dtype=float)
        if m.size == 0 or np.any(np.isnan(m)):
            return float('nan')
        return float(np.min(m))
    except (TypeError, ValueError):
        return float('nan')


def _nonzero(x):
    x = np.asarray(x, dtype=float)
    return np.where(x > 0, x, 1.0)


def _ranks(a):
    """Average ranks (ties share their mean rank)."""
    order = np.argsort(a, kind='mergesort')
    ranks = np.empty(len(a))
    ranks[order] = np.arange(len(a), dtype=float)
    sorted_a = a[order]
    i = 0
    while i < len(a):
        j = i
        while j + 1 < len(a) and sorted_a[j + 1] == sorted_a[i]:
            j += 1
        if j > i:
            ranks[order[i:j + 1]] = 0.5 * (i + j)
        i = j + 1
    return ranks


def spearman(x, y):
    """Spearman rank correlation of two samples (NaN pairs dropped); NaN if fewer than 3 pairs or no spread."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = ~(np.isnan(x) | np.isnan(y) | np.isinf(x) | np.isinf(y))
    x, y = x[keep], y[keep]
    if len(x) < 3:
        return float('nan')
    rx, ry = _ranks(x), _ranks(y)
    if np.std(rx) == 0 or np.std(ry) == 0:
        return float('nan')
    return float(np.corrcoef(rx, ry)[0, 1])
