"""Scenarios S7 and S8 (docs/scenarios.md): the differentiator and the nested laws alone, with their criteria.

S1–S6c are closed loops around the motor (:mod:`robust_control_ros.pmsm.scenarios`); S7 and S8 check the two
building blocks on signals whose derivatives are known exactly, so that an error in either shows up before it
is buried in a closed loop.  Each is a YAML file ``config/scenarios/pmsm_s7.yaml`` / ``pmsm_s8.yaml`` (``system: pmsm_unit``,
batch only: ``robust-control scenarios`` lists them, ``robust-control run`` says how to run them) holding its
cases and pass criteria:

* **S7** (``kind: differentiator``): Levant's robust exact differentiator of order n = 1, 2, 3, Euler and
  Taylor discretisation (Livne & Levant 2014), on f = sin ωt with L = ω^(n+1) and the Levant-2003 gains.  Every
  pre-update error max|z_i − f⁽ⁱ⁾| over the window must lie within ``table_factor`` of the package's accuracy table
  (``pmsm_s7.yaml``), all errors must have settled (below 10× their final max) before ``converge_before``; with
  uniform noise |η| ≤ ε every error must stay within ``factor``·L^(i/(n+1))·ε^((n+1−i)/(n+1)) (the accuracy of
  Levant 2003, Theorem 5, with the package's constant 6 and a fixed seed), and max|z_0 − f| must exceed
  :data:`NOISE_REACH`·ε (the noise did reach the estimate, so the bound is not met trivially).
* **S8** (``kind: chain``): the nested r-sliding law (chapter eq. 7–10, with the corrected r = 4 law of
  (10)) or its time-scaled form (Levant & Michael 2009) on s⁽ʳ⁾ = u, u held over each step of τ and the chain integrated
  exactly.  The final |s| (max over the last quarter) must be ≤ 3·μ·α·τ^r (the accuracy of r-sliding under
  sampling), α the total gain; where a case gives ``converge_within``, |s| must be below 10× its final
  value from then on, and final |s| < 10⁻³ |s(0)| (it converged, not merely stayed put).

:func:`evaluate` returns one :class:`Verdict` per criterion; ``python -m robust_control_ros.pmsm.unit_scenarios
pmsm_s7`` prints them as a table and exits 1 if any fails.
"""
import math
import sys
from dataclasses import dataclass

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.cases import load_named_scenario, time_window
from robust_control_ros.errors import ConfigError
from robust_control_ros.pmsm.differentiator import DISCRETIZATIONS, LevantDifferentiator, lambdas_from_L
from robust_control_ros.pmsm.hosm import nested, nested_scaled
from robust_control_ros.verdict import verdict_table

__all__ = ['UNIT_SCENARIO_NAMES', 'KINDS', 'SYSTEM', 'NOISE_REACH', 'UnitScenario', 'Verdict', 'differentiator_errors',
           'chain_response', 'settling_time', 'unit_scenario_from_mapping', 'load_unit_scenario', 'evaluate',
           'summary_of', 'main']

#: The unit scenarios shipped in config/scenarios.
UNIT_SCENARIO_NAMES = ('pmsm_s7', 'pmsm_s8')
KINDS = ('differentiator', 'chain')
#: The ``system`` of their files: batch only (not runnable over ROS), listed with the others.
SYSTEM = 'pmsm_unit'
_HEADER = ('system', 'name', 'kind', 'spec', 'description')
#: With noise, max|z_0 − f| must exceed this share of ε: the bound is met by a differentiator the noise reaches.
NOISE_REACH = 0.1


@dataclass(frozen=True)
class UnitScenario:
    """A checked S7/S8 file: ``settings`` holds its numbers (``tau`` and ``omega``/``accuracy``/``noise`` for S7,
    ``tau``/``duration``/``cases`` for S8), converted and range-checked."""

    name: str
    kind: str
    spec: str
    description: str
    settings: dict


@dataclass(frozen=True)
class Verdict:
    """One criterion of one case: ``value`` against ``limit`` in words (``criterion``)."""

    case: str
    criterion: str
    value: float
    limit: float
    passed: bool


def differentiator_errors(n, discretization, tau, duration, omega, eps=0.0, seed=7):
    """Pre-update errors of the order-``n`` differentiator on f = sin ωt (+ uniform noise of bound ``eps``).

    Returns
    -------
    t : ndarray, shape (K,)
        Sample times, s.
    err : ndarray, shape (K, n + 1)
        |z_i(t_k) − f⁽ⁱ⁾(t_k)| before the update with sample k (the accuracy table's convention).
    L : float
        The Lipschitz constant ω^(n+1) of f⁽ⁿ⁾ the gains were scaled for.
    """
    L = omega ** (n + 1)
    diff = LevantDifferentiator(n, lambdas_from_L(n, L), discretization)
    steps = int(round(duration / tau))
    t = np.arange(steps) * tau
    samples = np.sin(omega * t)
    if eps > 0.0:
        samples = samples + np.random.default_rng(seed).uniform(-eps, eps, steps)
    z = np.empty((steps, n + 1))
    for k, f in enumerate(samples.tolist()):
        z[k] = diff.z
        diff.update(f, tau)
    exact = np.array([omega ** i * np.sin(omega * t + 0.5 * i * math.pi) for i in range(n + 1)]).T
    return t, np.abs(z - exact), L


def chain_response(r, s0, law, tau, duration):
    """s and its r − 1 derivatives along s⁽ʳ⁾ = ``law(s)``, the control held over each step, integrated exactly.

    Returns
    -------
    t : ndarray, shape (K + 1,)
    s : ndarray, shape (K + 1, r)
        (s, ṡ, …, s⁽ʳ⁻¹⁾) at each sample.
    """
    s = [float(v) for v in s0]
    steps = int(round(duration / tau))
    fact = [math.factorial(m) for m in range(r + 1)]
    powers = [tau ** m for m in range(r + 1)]
    out = np.empty((steps + 1, r))
    out[0] = s
    for k in range(steps):
        u = law(s)
        s = [sum(s[j + m] * powers[m] / fact[m] for m in range(r - j)) + u * powers[r - j] / fact[r - j]
             for j in range(r)]
        out[k + 1] = s
    return np.arange(steps + 1) * tau, out


def settling_time(t, err, final):
    """Last time any error is ≥ 10× its ``final`` value (0 if never): after it the signal has converged.

    ``err`` is one signal (K,) with a scalar ``final`` or several (K, m) with one ``final`` each.
    """
    late = np.asarray(err) >= 10.0 * np.asarray(final)
    if late.ndim > 1:
        late = late.any(axis=1)
    return float(t[late].max()) if late.any() else 0.0


# -- schema ---------------------------------------------------------------------------------------------------

def _positive(m, key, where, unit='s'):
    return cv.number(m[key], f'{where}.{key}', lo=0.0, lo_open=True, unit=unit)


def _s7(raw, where):
    cv.section(raw, where, required=_HEADER + ('tau', 'omega', 'accuracy', 'noise'))
    acc = cv.section(raw['accuracy'], f'{where}.accuracy',
                     required=('duration', 'window', 'table_factor', 'converge_before', 'cases'))
    noise = cv.section(raw['noise'], f'{where}.noise',
                       required=('duration', 'seed', 'factor', 'n', 'discretization', 'eps'))
    out = dict(tau=_positive(raw, 'tau', where), omega=_positive(raw, 'omega', where, 'rad/s'))
    accuracy = dict(duration=_positive(acc, 'duration', f'{where}.accuracy'),
                    window=time_window(acc['window'], f'{where}.accuracy.window'),
                    table_factor=cv.number(acc['table_factor'], f'{where}.accuracy.table_factor', lo=1.0),
                    converge_before=_positive(acc, 'converge_before', f'{where}.accuracy'), cases=[])
    if accuracy['window'][1] > accuracy['duration']:
        raise ConfigError(f'{where}.accuracy.window', f'must end within the duration {accuracy["duration"]:g} s')
    for i, c in enumerate(cv.items(acc['cases'], f'{where}.accuracy.cases')):
        field = f'{where}.accuracy.cases[{i}]'
        cv.section(c, field, required=('n', 'discretization', 'table'))
        n = cv.integer(c['n'], f'{field}.n', lo=1, hi=5)
        table = c['table']
        if not isinstance(table, list) or len(table) != n + 1:
            raise ConfigError(f'{field}.table', f'must list the n + 1 = {n + 1} max errors of z_0 … z_{n}')
        accuracy['cases'].append(dict(
            n=n, discretization=cv.choice(c['discretization'], f'{field}.discretization', DISCRETIZATIONS),
            table=tuple(cv.number(v, f'{field}.table[{j}]', lo=0.0, lo_open=True) for j, v in enumerate(table))))
    lists = {}
    for key, check in (('n', lambda v, f: cv.integer(v, f, lo=1, hi=5)),
                       ('discretization', lambda v, f: cv.choice(v, f, DISCRETIZATIONS)),
                       ('eps', lambda v, f: cv.number(v, f, lo=0.0, lo_open=True))):
        values = cv.items(noise[key], f'{where}.noise.{key}')
        lists[key] = tuple(check(v, f'{where}.noise.{key}[{j}]') for j, v in enumerate(values))
    out['accuracy'] = accuracy
    out['noise'] = dict(lists, duration=_positive(noise, 'duration', f'{where}.noise'),
                        seed=cv.integer(noise['seed'], f'{where}.noise.seed', lo=0),
                        factor=_positive(noise, 'factor', f'{where}.noise', ''))
    return out


def _s8(raw, where):
    cv.section(raw, where, required=_HEADER + ('tau', 'duration', 'cases'))
    out = dict(tau=_positive(raw, 'tau', where), duration=_positive(raw, 'duration', where), cases=[])
    for i, c in enumerate(cv.items(raw['cases'], f'{where}.cases')):
        field = f'{where}.cases[{i}]'
        cv.section(c, field, required=('name', 'r', 'alpha', 's0', 'mu'), optional=('lam_c', 'converge_within'))
        r = cv.integer(c['r'], f'{field}.r', lo=1, hi=4)
        if not isinstance(c['s0'], list) or len(c['s0']) != r:
            raise ConfigError(f'{field}.s0', f'must list s(0) and its first {r - 1} derivatives ({r} numbers)')
        case = dict(name=str(c['name']), r=r, alpha=_positive(c, 'alpha', field, ''),
                    s0=tuple(cv.number(v, f'{field}.s0[{j}]') for j, v in enumerate(c['s0'])),
                    mu=_positive(c, 'mu', field, ''), lam_c=None, converge_within=None)
        if case['s0'][0] == 0.0:
            raise ConfigError(f'{field}.s0[0]', 'must be non-zero: convergence is judged relative to it')
        if 'lam_c' in c:
            case['lam_c'] = _positive(c, 'lam_c', field, '')
        if 'converge_within' in c:
            case['converge_within'] = _positive(c, 'converge_within', field)
        out['cases'].append(case)
    return out


def unit_scenario_from_mapping(raw, where='scenario'):
    """A :class:`UnitScenario` from a parsed file; ConfigError naming the field otherwise."""
    if not isinstance(raw, dict):
        raise ConfigError(where, f'must be a mapping, got {type(raw).__name__}')
    if raw.get('system') != SYSTEM:
        raise ConfigError(f'{where}.system', f'must be {SYSTEM!r}, got {raw.get("system")!r}')
    kind = cv.choice(raw.get('kind'), f'{where}.kind', KINDS)
    settings = _s7(raw, where) if kind == 'differentiator' else _s8(raw, where)
    for key in ('name', 'spec', 'description'):
        if not isinstance(raw[key], str) or not raw[key]:
            raise ConfigError(f'{where}.{key}', f'must be a non-empty string, got {raw[key]!r}')
    return UnitScenario(raw['name'], kind, raw['spec'], raw['description'], settings)


def load_unit_scenario(name):
    """Read ``config/scenarios/<name>.yaml`` (``'pmsm_s7'``, ``'pmsm_s8'``) or a path as a :class:`UnitScenario`."""
    return load_named_scenario(name, lambda raw, where, path: unit_scenario_from_mapping(raw, where))


# -- evaluation -----------------------------------------------------------------------------------------------

def _s7_verdicts(sc):
    acc, noise, tau, omega = sc['accuracy'], sc['noise'], sc['tau'], sc['omega']
    out = []
    for c in acc['cases']:
        n, disc = c['n'], c['discretization']
        case = f'n{n}-{disc}'
        t, err, _ = differentiator_errors(n, disc, tau, acc['duration'], omega)
        t0, t1 = acc['window']
        final = err[(t >= t0) & (t <= t1)].max(axis=0)
        f = acc['table_factor']
        for i, (got, table) in enumerate(zip(final, c['table'])):
            ratio = float(got / table)
            out.append(Verdict(case, f'z{i} max error / table {table:.2g}, in [1/{f:g}, {f:g}]', ratio, f,
                               1.0 / f <= ratio <= f))
        settle = settling_time(t, err, final)
        limit = acc['converge_before']
        out.append(Verdict(case, f'settling time (errors < 10x final) < {limit:g} s', settle, limit,
                           settle < limit))
    for n in noise['n']:
        for disc in noise['discretization']:
            for eps in noise['eps']:
                t, err, L = differentiator_errors(n, disc, tau, noise['duration'], omega, eps, noise['seed'])
                worst = err[t >= acc['window'][0]].max(axis=0)
                bound = noise['factor'] * np.array([L ** (i / (n + 1)) * eps ** ((n + 1 - i) / (n + 1))
                                                    for i in range(n + 1)])
                ratio = float(np.max(worst / bound))
                case = f'n{n}-{disc}-eps{eps:g}'
                out.append(Verdict(case, f'max_i error / noise bound (factor {noise["factor"]:g}) <= 1', ratio, 1.0,
                                   ratio <= 1.0))
                reach = float(worst[0] / eps)
                out.append(Verdict(case, f'z0 max error / eps > {NOISE_REACH:g} (noise reaches z0)',
                                   reach, NOISE_REACH, reach > NOISE_REACH))
    return out


def _s8_verdicts(sc):
    tau, duration = sc['tau'], sc['duration']
    out = []
    for c in sc['cases']:
        r, alpha, lam_c = c['r'], c['alpha'], c['lam_c']
        if lam_c is None:
            total = alpha
            law = lambda s, r=r, a=alpha: nested(r, s, a)                           # noqa: E731
        else:
            total = alpha * lam_c ** r
            law = lambda s, r=r, a=total, lc=lam_c: nested_scaled(r, s, a, lc)       # noqa: E731
        t, s = chain_response(r, c['s0'], law, tau, duration)
        final = float(np.max(np.abs(s[t >= 0.75 * duration, 0])))
        bound = 3.0 * c['mu'] * total * tau ** r
        out.append(Verdict(c['name'], f'final |s| <= 3 mu alpha tau^r = {bound:.3g}', final, bound, final <= bound))
        if c['converge_within'] is not None:
            settle = settling_time(t, s[:, 0], final)
            out.append(Verdict(c['name'], f'convergence time (|s| < 10x final) <= {c["converge_within"]:g} s',
                               settle, c['converge_within'], settle <= c['converge_within']))
            limit = 1e-3 * abs(c['s0'][0])
            out.append(Verdict(c['name'], 'final |s| < 1e-3 |s(0)|', final, limit, final < limit))
    return out


def evaluate(scenario):
    """Run S7 or S8 (a name, a path or a loaded scenario); one :class:`Verdict` per criterion and case."""
    if not isinstance(scenario, UnitScenario):
        scenario = load_unit_scenario(scenario)
    return (_s7_verdicts if scenario.kind == 'differentiator' else _s8_verdicts)(scenario.settings)


def summary_of(verdicts):
    """The verdicts as a run summary (``criteria`` entries and ``passed``), the shape
    :func:`robust_control_ros.verdict.verdict_table` prints."""
    return {'criteria': [{'case': v.case, 'criterion': v.criterion, 'value': v.value, 'passed': v.passed}
                         for v in verdicts],
            'passed': all(v.passed for v in verdicts)}


def main(argv=None):
    """``python -m robust_control_ros.pmsm.unit_scenarios [pmsm_s7|pmsm_s8|FILE ...]``: verdict tables; 1 if any fails."""
    names = (sys.argv[1:] if argv is None else argv) or list(UNIT_SCENARIO_NAMES)
    failed = False
    for name in names:
        try:
            verdicts = evaluate(name)
        except ConfigError as exc:
            print(f'{name}: {exc}', file=sys.stderr)
            return 2
        summary = summary_of(verdicts)
        failed = failed or not summary['passed']
        print(f'{name}\n{verdict_table(summary)}\n')
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
