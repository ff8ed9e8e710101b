"""PMSM reference scenarios S1–S6c (docs/scenarios.md) as data: ``config/scenarios/pmsm_s1.yaml`` … ``pmsm_s6c.yaml``.

S7 and S8 (the differentiator and the nested laws alone, ``system: pmsm_unit``) are read by
:mod:`robust_control_ros.pmsm.unit_scenarios`.

File schema (every key is checked; an unknown key is an error, numbers may be arithmetic strings)::

    system: pmsm                       # required, marks the file for this loader
    name: pmsm_s1                      # required, = file stem
    description: text                  # optional
    spec: "chapter Sec. 2.2.1, S1"     # optional, where the scenario comes from
    expect: pass | failure             # what the criteria document (failure: S5, S6c)
    duration: 4.0                      # s
    tau: 1.25e-4                       # controller period, s (chapter: 8 kHz)
    n_sub: 4                           # RK4 sub-steps per period
    motor: {variant: J_small}          # optional; variant of config/pmsm/params.yaml (default J = 0.0037)
    x0: [0.05, 0, 0, 0]                # optional initial [θ, Ω, i_d, i_q]
    reference: {A: pi/2, omega: pi}    # θ_ref = A (1 − cos ωt)²
    load: {kind: none | trapezoid | step, T_L: 2.0, t_on: 1.0, t_off: 3.0, t_r: 0.5}
    controller:
      scheme: A | B
      gains: scheme_a_chapter          # preset of config/pmsm/gains.yaml
      tl_comp: false                   # scheme A: feed T̃_l forward (after (62))
      torque_estimator: true           # scheme A: run the (65)/(66) estimator and log T̃_l
      observer_in_loop: true           # scheme B ((60)–(61))
      discretization: euler | taylor   # differentiators
    cases:                             # one closed-loop run per entry
      - name: nominal
        delta: {R: 0, Ld: 0, Lq: 0, B: 0}   # relative plant-parameter errors (Sec. 2.2.1), all optional
        observer_in_loop: false             # optional per-case controller override (scheme B)
    ros: {tau: 1.0e-3, gains: scheme_a_1khz}   # optional: how it runs over ROS 2 (robust_control_ros.pmsm.configure)
    criteria:                          # pass criteria, each checked on every case
      - metric: emax                   # a name of robust_control_ros.pmsm.metrics.METRICS
        le: 1.0e-2                     # pass if value <= le   (or: gt: x -> pass if value > x)
        window: [1.75, 3.0]            # optional time window, s (metrics that take one)
        or_diverged: false             # true: a diverged run passes this criterion (expected failures)

A diverged run (non-finite state, |Ω| or |i| > 10⁵, or an unusable control) fails every criterion
not marked ``or_diverged``.
"""
from dataclasses import dataclass
from pathlib import Path

from robust_control_ros.cases import NamedCases, load_named_scenario, time_window
from robust_control_ros.criteria import Criterion, Style
from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError
from robust_control_ros.pmsm.metrics import METRICS, WINDOWED_METRICS

__all__ = ['SCENARIO_NAMES', 'LOAD_KINDS', 'SCHEMES', 'PmsmCase', 'STYLE', 'PmsmScenario', 'LOAD_RANGES', 'load_value',
           'pmsm_scenario_from_mapping', 'load_pmsm_scenario']

SCENARIO_NAMES = ('pmsm_s1', 'pmsm_s1b', 'pmsm_s2', 'pmsm_s3a', 'pmsm_s3b', 'pmsm_s3c', 'pmsm_s4',
                  'pmsm_s5', 'pmsm_s6', 'pmsm_s6c')
LOAD_KINDS = ('none', 'trapezoid', 'step')
SCHEMES = ('A', 'B')
_TOP_REQUIRED = ('system', 'name', 'expect', 'duration', 'tau', 'reference', 'load', 'controller', 'cases',
                 'criteria')
_TOP_OPTIONAL = ('description', 'spec', 'n_sub', 'motor', 'x0', 'ros')


@dataclass(frozen=True)
class PmsmCase:
    """One run of a scenario: relative plant-parameter errors (Sec. 2.2.1) and an optional controller override."""

    name: str
    dR: float = 0.0
    dLd: float = 0.0
    dLq: float = 0.0
    dB: float = 0.0
    observer_in_loop: object = None


#: How PMSM criteria read in reports: ``emax on [1.75, 3] s <= 0.01 (or divergence)``.
STYLE = Style(window=' on [{:g}, {:g}] s', on_failure=' (or divergence)')


@dataclass(frozen=True)
class PmsmScenario(NamedCases):
    """A checked PMSM scenario (see the module docstring for the meaning of each field)."""

    name: str
    description: str
    spec: str
    expect: str
    duration: float
    tau: float
    n_sub: int
    motor_variant: object
    x0: tuple
    reference: dict
    load: dict
    controller: dict
    cases: tuple
    criteria: tuple
    path: Path = None


def _reference(m, where):
    cv.section(m, where, optional=('A', 'omega'))
    return {'A': cv.number(m.get('A', 'pi/2'), f'{where}.A', unit='rad'),
            'omega': cv.number(m.get('omega', 'pi'), f'{where}.omega', lo=0.0, lo_open=True, unit='rad/s')}


#: Load profile entries: ``name -> (lo, hi, unit)``; |T_L| up to 6 N m (the S2 trapezoid peaks at 2 N m).
LOAD_RANGES = {'T_L': (-6.0, 6.0, 'N m'), 't_on': (0.0, None, 's'), 't_off': (0.0, None, 's'),
               't_r': (0.0, 10.0, 's')}


def load_value(name, value, where):
    """One entry of a load profile, checked against :data:`LOAD_RANGES` (``where``: the load section's field)."""
    lo, hi, unit = LOAD_RANGES[name]
    return cv.number(value, f'{where}.{name}', lo=lo, hi=hi, unit=unit)


def _load(m, where):
    cv.section(m, where, required=('kind',), optional=tuple(LOAD_RANGES))
    kind = cv.choice(m['kind'], f'{where}.kind', LOAD_KINDS)
    if kind == 'none':
        if len(m) > 1:
            raise ConfigError(where, 'kind "none" takes no other keys')
        return {'kind': 'none'}
    out = {'kind': kind,
           'T_L': load_value('T_L', m.get('T_L', 2.0 if kind == 'trapezoid' else 0.5), where),
           't_on': load_value('t_on', m.get('t_on', 1.0), where),
           't_off': load_value('t_off', m.get('t_off', 3.0), where)}
    if out['t_off'] < out['t_on']:
        raise ConfigError(f'{where}.t_off', f'must be >= t_on = {out["t_on"]:g} s, got {out["t_off"]:g}')
    if kind == 'trapezoid':
        out['t_r'] = load_value('t_r', m.get('t_r', 0.5), where)
    elif 't_r' in m:
        raise ConfigError(f'{where}.t_r', 'a step load has no ramp (use kind: trapezoid)')
    return out


def _controller(m, where):
    cv.section(m, where, required=('scheme', 'gains'),
               optional=('tl_comp', 'torque_estimator', 'observer_in_loop', 'discretization'))
    scheme = cv.choice(m['scheme'], f'{where}.scheme', SCHEMES)
    from robust_control_ros.pmsm.params import gain_preset_names, load_gain_preset
    gains = cv.choice(m['gains'], f'{where}.gains', gain_preset_names())
    if load_gain_preset(gains).scheme != scheme:
        raise ConfigError(f'{where}.gains', f'preset {gains!r} is not a scheme-{scheme} preset')
    out = {'scheme': scheme, 'gains': gains,
           'discretization': cv.choice(m.get('discretization', 'euler'), f'{where}.discretization',
                                       ('euler', 'taylor'))}
    a_only, b_only = ('tl_comp', 'torque_estimator'), ('observer_in_loop',)
    for key in (a_only if scheme == 'B' else b_only):
        if key in m:
            raise ConfigError(f'{where}.{key}', f'does not apply to scheme {scheme}')
    if scheme == 'A':
        out['tl_comp'] = cv.flag(m.get('tl_comp', False), f'{where}.tl_comp')
        out['torque_estimator'] = cv.flag(m.get('torque_estimator', out['tl_comp']), f'{where}.torque_estimator')
        if out['tl_comp'] and not out['torque_estimator']:
            raise ConfigError(f'{where}.torque_estimator', 'must be true when tl_comp is true')
    else:
        out['observer_in_loop'] = cv.flag(m.get('observer_in_loop', True), f'{where}.observer_in_loop')
    return out


def _cases(items, where, scheme):
    cases, names = [], set()
    for i, m in enumerate(cv.items(items, where, 'cases')):
        field = f'{where}[{i}]'
        cv.section(m, field, required=('name',), optional=('delta', 'observer_in_loop'))
        name = str(m['name'])
        if name in names:
            raise ConfigError(f'{field}.name', f'duplicate case name {name!r}')
        names.add(name)
        delta = cv.section(m.get('delta', {}) or {}, f'{field}.delta', optional=('R', 'Ld', 'Lq', 'B'))
        d = {key: cv.number(delta.get(key, 0.0), f'{field}.delta.{key}', lo=-0.9, hi=10.0)
             for key in ('R', 'Ld', 'Lq', 'B')}
        oil = None
        if 'observer_in_loop' in m:
            if scheme != 'B':
                raise ConfigError(f'{field}.observer_in_loop', 'only applies to scheme B')
            oil = cv.flag(m['observer_in_loop'], f'{field}.observer_in_loop')
        cases.append(PmsmCase(name, d['R'], d['Ld'], d['Lq'], d['B'], oil))
    return tuple(cases)


def _criteria(items, where):
    out = []
    for i, m in enumerate(cv.items(items, where, 'criteria')):
        field = f'{where}[{i}]'
        cv.section(m, field, required=('metric',), optional=('le', 'gt', 'window', 'or_diverged'))
        metric = cv.choice(m['metric'], f'{field}.metric', METRICS)
        ops = [op for op in ('le', 'gt') if op in m]
        if len(ops) != 1:
            raise ConfigError(field, 'needs exactly one of "le" (pass if value <= limit) or "gt" (pass if value > limit)')
        op = ops[0]
        limit = cv.number(m[op], f'{field}.{op}')
        window = None
        if 'window' in m:
            if metric not in WINDOWED_METRICS:
                raise ConfigError(f'{field}.window', f'metric {metric!r} takes no window '
                                                     f'(only {", ".join(WINDOWED_METRICS)})')
            window = time_window(m['window'], f'{field}.window')
        out.append(Criterion(metric, op, limit, window=window, style=STYLE,
                             passes_on_failure=cv.flag(m.get('or_diverged', False), f'{field}.or_diverged')))
    return tuple(out)


def pmsm_scenario_from_mapping(raw, where='scenario', path=None):
    """Check a scenario mapping (the parsed YAML) and return a :class:`PmsmScenario`.

    Raises
    ------
    ConfigError
        Naming the offending field, for any missing, unknown or out-of-range entry.
    """
    cv.section(raw, where, required=_TOP_REQUIRED, optional=_TOP_OPTIONAL)
    if raw['system'] != 'pmsm':
        raise ConfigError(f'{where}.system', f'must be "pmsm" for this loader, got {raw["system"]!r}')
    controller = _controller(raw['controller'], f'{where}.controller')
    motor = cv.section(raw.get('motor', {}) or {}, f'{where}.motor', optional=('variant',))
    variant = motor.get('variant')
    if variant is not None:
        variant = cv.choice(variant, f'{where}.motor.variant', ('J_small', 'equal_inductances'))
    x0 = raw.get('x0', [0.0, 0.0, 0.0, 0.0])
    if not isinstance(x0, list) or len(x0) != 4:
        raise ConfigError(f'{where}.x0', f'must be [theta, Omega, i_d, i_q], got {x0!r}')
    x0 = tuple(cv.number(v, f'{where}.x0[{i}]') for i, v in enumerate(x0))
    tau = cv.number(raw['tau'], f'{where}.tau', lo=1e-7, hi=1e-2, unit='s')
    duration = cv.number(raw['duration'], f'{where}.duration', lo=0.0, lo_open=True, hi=100.0, unit='s')
    return PmsmScenario(
        name=str(raw['name']), description=str(raw.get('description', '')), spec=str(raw.get('spec', '')),
        expect=cv.choice(raw['expect'], f'{where}.expect', ('pass', 'failure')),
        duration=duration, tau=tau, n_sub=cv.integer(raw.get('n_sub', 4), f'{where}.n_sub', lo=1, hi=1000),
        motor_variant=variant, x0=x0, reference=_reference(raw['reference'], f'{where}.reference'),
        load=_load(raw['load'], f'{where}.load'), controller=controller,
        cases=_cases(raw['cases'], f'{where}.cases', controller['scheme']),
        criteria=_criteria(raw['criteria'], f'{where}.criteria'), path=path)


def load_pmsm_scenario(name):
    """Read ``config/scenarios/<name>.yaml`` (or a path) as a PMSM scenario.

    Parameters
    ----------
    name : str or pathlib.Path
        ``'pmsm_s1'`` … ``'pmsm_s6c'`` (see :data:`SCENARIO_NAMES`) or the path of a YAML file.

    Returns
    -------
    PmsmScenario

    Raises
    ------
    ConfigError
        For a missing file, invalid YAML, a name that does not match the file, or any schema error.
    """
    return load_named_scenario(name, pmsm_scenario_from_mapping)
