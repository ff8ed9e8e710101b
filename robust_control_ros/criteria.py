"""Pass criteria of the scenario files, shared by every system (docs/scenarios.md).

A criterion compares one metric of a run with a limit: ``value <op> limit``.  Each system's scenario
parser checks its own keys and metrics and builds :class:`Criterion` objects; each system's ``evaluate``
returns :class:`CriterionResult` objects.  What differs between the systems is kept as data: the metric's
own arguments (``args``: the other case of a comparison, the run and parameter of an estimation, a
settling threshold, ...) and the way a criterion is written in reports (:class:`Style`).

Operators (:data:`OPS`), element-wise for a vector value (every element must pass):

======  ======  =======================================================
le      <=      value ≤ limit
lt      <       value < limit
ge      >=      value ≥ limit
gt      >       value > limit
eq      ==      value = limit
near    =       |value − limit| ≤ tol
approx  ≈       |value − limit| ≤ atol + rtol·|limit|, shapes must match
======  ======  =======================================================

A NaN value fails every operator, and so does ±inf unless the criterion sets ``allow_inf`` (a time to an
event that never came is +inf, and "later than 4 s" holds for it).
"""
from dataclasses import dataclass, field

import numpy as np

__all__ = ['OPS', 'numbers', 'Style', 'Criterion', 'CriterionResult']


def _near(v, lim, c):
    return np.abs(v - lim) <= np.asarray(c.tol, dtype=float)


def _approx(v, lim, c):
    return np.abs(v - lim) <= c.atol + c.rtol * np.abs(lim)


#: Operator name -> (symbol in the text of a criterion, comparison(value, limit, criterion) -> bool array).
OPS = {
    'le': ('<=', lambda v, lim, c: v <= lim),
    'lt': ('<', lambda v, lim, c: v < lim),
    'ge': ('>=', lambda v, lim, c: v >= lim),
    'gt': ('>', lambda v, lim, c: v > lim),
    'eq': ('==', lambda v, lim, c: v == lim),
    'near': ('=', _near),
    'approx': ('≈', _approx),
}


def numbers(value, spec='.4g'):
    """A number as ``format(x, spec)``, a vector as ``[a, b, c]`` of such numbers."""
    v = np.atleast_1d(np.asarray(value, dtype=float))
    text = ', '.join(format(x, spec) for x in v)
    return f'[{text}]' if v.size > 1 else text


def _metric_only(criterion):
    return criterion.metric


def _no_text(criterion):
    return ''


@dataclass(frozen=True)
class Style:
    """How a system writes its criteria and their results (reports and summaries keep their wording).

    Attributes
    ----------
    window : str
        Format of the window, filled with (t0, t1).
    on_failure : str
        Appended to a criterion that a failed run passes (``passes_on_failure``).
    number : callable
        Text of a limit and of a tolerance (``near``); ``approx`` writes its target with
        ``numpy.array2string(precision=5)``.
    value : callable
        Text of a result's value.
    result : str
        Format of a result, with the fields ``verdict`` (PASS/FAIL), ``case``, ``criterion`` and ``value``.
    subject : callable
        ``subject(criterion)``: the metric and its arguments, before the window.
    qualifier : callable
        ``qualifier(criterion)``: text after the window (e.g. a reduction over joints).
    """

    window: str = ' on [{:g}, {:g}) s'
    on_failure: str = ''
    number: object = '{:g}'.format
    value: object = numbers
    result: str = '{verdict} {criterion}: {value}'
    subject: object = _metric_only
    qualifier: object = _no_text


@dataclass(frozen=True)
class Criterion:
    """One pass criterion: ``metric <op> limit``, checked on a run (or on each of ``cases``).

    Attributes
    ----------
    metric : str
        A metric of the system.
    op : str
        A key of :data:`OPS`.
    limit : float or tuple of float
        One number, or one per element of a vector metric.
    tol : float or tuple of float, optional
        Tolerance of ``near``.
    rtol, atol : float
        Tolerances of ``approx``.
    window : (float, float), optional
        Time window of the metric, s.
    cases : tuple of str, optional
        The cases it is checked on (default: every case).
    passes_on_failure : bool
        A run that diverged or stopped early passes (the criteria of an expected failure).
    note : str
        Where the limit comes from.
    args : tuple of (str, object)
        The metric's own arguments, by name (a mapping is accepted; None values are dropped); read with
        :meth:`arg`.
    allow_inf : bool
        ±inf is compared like a number; otherwise every non-finite value fails.
    style : Style
        How the criterion and its results are written.
    """

    metric: str
    op: str
    limit: object
    tol: object = None
    rtol: float = 0.0
    atol: float = 0.0
    window: tuple = None
    cases: tuple = None
    passes_on_failure: bool = False
    note: str = ''
    args: tuple = ()
    allow_inf: bool = False
    style: Style = field(default=Style(), compare=False, repr=False)

    def __post_init__(self):
        if self.op not in OPS:
            raise ValueError(f'unknown operator {self.op!r} (known: {", ".join(OPS)})')
        if self.op == 'near' and self.tol is None:
            raise ValueError('operator "near" needs tol')
        items = self.args.items() if hasattr(self.args, 'items') else self.args
        object.__setattr__(self, 'args', tuple((str(k), v) for k, v in items if v is not None))
        if self.cases is not None:
            object.__setattr__(self, 'cases', tuple(self.cases))

    def arg(self, name, default=None):
        """The metric argument ``name`` (``default`` if the criterion does not set it)."""
        return dict(self.args).get(name, default)

    def applies_to(self, case):
        """True if the criterion is checked on the case named ``case``."""
        return self.cases is None or case in self.cases

    def check(self, value, failed=False):
        """True if a run with metric ``value`` meets the criterion.

        Parameters
        ----------
        value : float or array_like
            The metric; a vector passes if every element passes.
        failed : bool
            The run diverged or stopped early: it passes only if ``passes_on_failure``.

        Returns
        -------
        bool
            False for a NaN value, and for ±inf unless ``allow_inf``; False where the shapes of value and
            limit do not match (``approx``) or do not broadcast.
        """
        if failed:
            return self.passes_on_failure
        v = np.asarray(value, dtype=float)
        if np.any(np.isnan(v)) or not (self.allow_inf or np.all(np.isfinite(v))):
            return False
        lim = np.asarray(self.limit, dtype=float)
        if self.op == 'approx' and v.shape != lim.shape:
            return False
        try:
            return bool(np.all(OPS[self.op][1](v, lim, self)))
        except ValueError:          # shapes that do not broadcast
            return False

    def comparison(self):
        """The operator and limit as text, e.g. ``<= 0.01``."""
        sym, number = OPS[self.op][0], self.style.number
        if self.op == 'near':
            return f'{sym} {number(self.limit)} ± {number(self.tol)}'
        if self.op == 'approx':
            target = np.array2string(np.asarray(self.limit), precision=5)
            return f'{sym} {target} (rtol {self.rtol:g}, atol {self.atol:g})'
        return f'{sym} {number(self.limit)}'

    def __str__(self):
        s = self.style
        win = s.window.format(*self.window) if self.window else ''
        tail = s.on_failure if self.passes_on_failure else ''
        return f'{s.subject(self)}{win}{s.qualifier(self)} {self.comparison()}{tail}'


@dataclass(frozen=True)
class CriterionResult:
    """Outcome of one criterion on one run (or on one case over its seeds).

    Attributes
    ----------
    criterion : Criterion
    value : float or numpy.ndarray
        The metric (the worst over the seeds where a case has several).
    passed : bool
    case : str, optional
        The case it was checked on.
    values : list, optional
        The metric on each seed.
    """

    criterion: Criterion
    value: object
    passed: bool
    case: str = None
    values: list = None

    def __str__(self):
        style = self.criterion.style
        return style.result.format(verdict='PASS' if self.passed else 'FAIL', case=self.case,
                                   criterion=self.criterion, value=style.value(self.value))
