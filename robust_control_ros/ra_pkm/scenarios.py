"""RA-PKM reference scenarios S1–S10 (docs/scenarios.md) as data: ``config/scenarios/ra_pkm_*.yaml``.

File schema (every key is checked; an unknown key is an error; numbers may be arithmetic strings)::

    system: ra_pkm                     # required, marks the file for this loader
    name: ra_pkm_s1                    # required, = file stem
    description: text                  # optional
    spec: "S1"                         # optional, where the scenario comes from (free text)
    expect: pass | failure             # failure: the criteria document an expected breakdown (S6)
    duration: 8.0                      # s
    model: {variant: rotor_inertia}    # optional variant of config/ra_pkm/params.yaml (model and plant)
    reference:                         # EE reference
      kind: triangle                   # radius 0.14 m, t_start 1 s, motion_time 5 s by default (Fig. 4)
      # or kind: setpoint, x: [0.05, 0]
    initial: [0.0, 0.0]                # optional plant start at rest, m (default x^d(0))
    plant:                             # defaults of every case (all optional)
      offset: [4.0e-3, 3.0e-3, -2.0e-3]          # encoder offsets, rad
      quantization: 0                            # encoder step, rad
      base_offsets: [[0, 0], [0, 0], [0, 0]]     # plant base joints moved by (dx, dy), m
      n_sub: 1                                   # RK4 steps per sample
    controller: {mode: pd}             # overrides of config/ra_pkm/controller.yaml for every case
    cases:                             # one closed-loop run per entry
      - name: pd
        plant: {...}                   # optional per-case overrides (merged)
        controller: {...}
        switches: [{t: 3.0, mode: ctc}]   # optional run-time mode switches
    ros: {case: pd}                    # optional: how it runs over ROS 2 (robust_control_ros.ra_pkm.configure)
    criteria:                          # pass criteria
      - metric: rest_torque            # a name of metrics.METRICS, or of metrics.COMPARISONS with `against`
        approx: [-0.03217, -0.03899, 0.00878]   # or le / lt / ge / gt: number
        rtol: 0.03                     # approx only (atol too); pass if |v − x| <= atol + rtol |x|
        window: [7.5, 8.0]             # optional time window [t0, t1), s (single-run metrics)
        case: pd                       # optional: only this case (default: every case)
        against: pd_clean              # comparisons: the other case
        or_failed: false               # true: a run that stopped early passes (expected breakdowns)
"""
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robust_control_ros.cases import NamedCases, load_named_scenario
from robust_control_ros.criteria import Criterion, Style
from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError
from robust_control_ros.ra_pkm.controller_config import load_controller_config
from robust_control_ros.ra_pkm.laws import MODES
from robust_control_ros.ra_pkm.metrics import COMPARISONS, METRICS, VECTOR_METRICS

__all__ = ['SCENARIO_NAMES', 'MODEL_VARIANTS', 'RaPkmCase', 'STYLE', 'RaPkmScenario', 'ra_pkm_scenario_from_mapping',
           'load_ra_pkm_scenario', 'describe']

SCENARIO_NAMES = tuple(f'ra_pkm_s{i}' for i in range(1, 11))
_TOP_REQUIRED = ('system', 'name', 'expect', 'duration', 'reference', 'cases', 'criteria')
_TOP_OPTIONAL = ('description', 'spec', 'model', 'initial', 'plant', 'controller', 'ros')
_PLANT_KEYS = ('offset', 'quantization', 'base_offsets', 'n_sub')
_OPS = ('le', 'lt', 'ge', 'gt', 'approx')
#: Variants of ``config/ra_pkm/params.yaml`` a scenario may run (``model.variant``).
MODEL_VARIANTS = ('rotor_inertia', 'segment_mass_0134')


@dataclass(frozen=True)
class RaPkmCase:
    """One run of a scenario: plant options (``offset``, ``quantization``, ``base_offsets``, ``n_sub``), the
    controller overrides (a partial ``controller:`` mapping) and run-time mode switches ((t, mode), ...)."""

    name: str
    plant: dict
    controller: dict
    switches: tuple = ()
    description: str = ''


def _subject(criterion):
    against = criterion.arg('against')
    return criterion.metric + (f' vs {against}' if against else '')


def _value_text(value):
    return np.array2string(np.asarray(value), precision=4) if np.ndim(value) else f'{value:.4g}'


#: How RA-PKM criteria and results read in reports: ``PASS [pd] max_torque vs pd_clean <= 0.5: 0.1``.
STYLE = Style(on_failure=' (or early stop)', value=_value_text, result='{verdict} [{case}] {criterion}: {value}',
              subject=_subject)


@dataclass(frozen=True)
class RaPkmScenario(NamedCases):
    """A checked RA-PKM scenario (see the module docstring)."""

    name: str
    description: str
    spec: str
    expect: str
    duration: float
    model_variant: object
    reference: dict
    initial: object
    cases: tuple
    criteria: tuple
    path: Path = None


def _pair(value, field, lo=-1.0, hi=1.0):
    if not isinstance(value, list) or len(value) != 2:
        raise ConfigError(field, f'must be [x, y] in m, got {value!r}')
    return tuple(cv.number(v, f'{field}[{i}]', lo=lo, hi=hi, unit='m') for i, v in enumerate(value))


def _reference(m, where):
    cv.section(m, where, required=('kind',), optional=('radius', 't_start', 'motion_time', 'x'))
    kind = cv.choice(m['kind'], f'{where}.kind', ('triangle', 'setpoint'))
    if kind == 'setpoint':
        cv.section(m, where, required=('kind', 'x'))
        return {'kind': kind, 'x': _pair(m['x'], f'{where}.x')}
    return {'kind': kind,
            'radius': cv.number(m.get('radius', 0.14), f'{where}.radius', lo=0.0, hi=0.2, lo_open=True, unit='m'),
            't_start': cv.number(m.get('t_start', 1.0), f'{where}.t_start', lo=0.0, unit='s'),
            'motion_time': cv.number(m.get('motion_time', 5.0), f'{where}.motion_time', lo=0.0, lo_open=True,
                                     unit='s')}


def _plant(m, where):
    cv.section(m, where, optional=_PLANT_KEYS)
    out = {'offset': (0.0, 0.0, 0.0), 'quantization': 0.0, 'base_offsets': None, 'n_sub': 1}
    if 'offset' in m:
        off = m['offset']
        if not isinstance(off, list) or len(off) != 3:
            raise ConfigError(f'{where}.offset', f'must be three encoder offsets in rad, got {off!r}')
        out['offset'] = tuple(cv.number(v, f'{where}.offset[{i}]', lo=-0.5, hi=0.5, unit='rad')
                              for i, v in enumerate(off))
    if 'quantization' in m:
        out['quantization'] = cv.number(m['quantization'], f'{where}.quantization', lo=0.0, hi=0.1, unit='rad')
    if 'base_offsets' in m:
        b = m['base_offsets']
        if not isinstance(b, list) or len(b) != 3:
            raise ConfigError(f'{where}.base_offsets', f'must be three [dx, dy] pairs in m, got {b!r}')
        out['base_offsets'] = tuple(_pair(v, f'{where}.base_offsets[{i}]', lo=-0.1, hi=0.1) for i, v in enumerate(b))
    if 'n_sub' in m:
        out['n_sub'] = cv.integer(m['n_sub'], f'{where}.n_sub', lo=1, hi=1000)
    return out


def _switches(items, where, duration):
    if not isinstance(items, list):
        raise ConfigError(where, f'must be a list of {{t, mode}}, got {items!r}')
    out = []
    for i, s in enumerate(items):
        field = f'{where}[{i}]'
        cv.section(s, field, required=('t', 'mode'))
        out.append((cv.number(s['t'], f'{field}.t', lo=0.0, hi=duration, unit='s'),
                    cv.choice(s['mode'], f'{field}.mode', MODES)))
    if [t for t, _ in out] != sorted(t for t, _ in out):
        raise ConfigError(where, 'switch times must be increasing')
    return tuple(out)


def _cases(items, where, plant_default, controller_default, duration):
    cases, names = [], set()
    for i, m in enumerate(cv.items(items, where, 'cases')):
        field = f'{where}[{i}]'
        cv.section(m, field, required=('name',), optional=('description', 'plant', 'controller', 'switches'))
        name = m['name']
        if not isinstance(name, str) or not name or name in names:
            raise ConfigError(f'{field}.name', f'must be a new non-empty name, got {name!r}')
        names.add(name)
        plant_raw = cv.merged(plant_default, cv.section(m.get('plant', {}) or {}, f'{field}.plant', optional=_PLANT_KEYS))
        plant = _plant(plant_raw, f'{field}.plant')
        ctrl = cv.merged(controller_default, m.get('controller', {}) or {})
        try:
            load_controller_config(ctrl)    # every override checked now, not at run time
        except ConfigError as exc:
            raise ConfigError(f'{field}.{exc.field}', exc.reason) from None
        switches = _switches(m.get('switches', []), f'{field}.switches', duration)
        cases.append(RaPkmCase(name, plant, ctrl, switches, str(m.get('description', ''))))
    return tuple(cases)


def _criteria(items, where, case_names):
    out = []
    for i, m in enumerate(cv.items(items, where, 'criteria')):
        field = f'{where}[{i}]'
        cv.section(m, field, required=('metric',),
                   optional=_OPS + ('rtol', 'atol', 'window', 'case', 'against', 'or_failed'))
        against = m.get('against')
        if against is not None:
            metric = cv.choice(m['metric'], f'{field}.metric', tuple(COMPARISONS))
            if against not in case_names:
                raise ConfigError(f'{field}.against', f'must name a case ({", ".join(case_names)}), got {against!r}')
        else:
            metric = m['metric']
            if metric in COMPARISONS:
                raise ConfigError(f'{field}.against', f'is required for the comparison metric {metric!r}')
            metric = cv.choice(metric, f'{field}.metric', tuple(METRICS))
        case = m.get('case')
        if case is not None and case not in case_names:
            raise ConfigError(f'{field}.case', f'must name a case ({", ".join(case_names)}), got {case!r}')
        if against is not None and case is None:
            raise ConfigError(f'{field}.case', 'is required with "against"')
        ops = [op for op in _OPS if op in m]
        if len(ops) != 1:
            raise ConfigError(field, f'needs exactly one of {", ".join(_OPS)}')
        op = ops[0]
        if op == 'approx':
            raw = m[op]
            if isinstance(raw, list):
                if metric not in VECTOR_METRICS or len(raw) != 3:
                    raise ConfigError(f'{field}.approx', f'a list of three values needs a per-motor metric '
                                                         f'({", ".join(VECTOR_METRICS)})')
                limit = tuple(cv.number(v, f'{field}.approx[{j}]') for j, v in enumerate(raw))
            else:
                if metric in VECTOR_METRICS:
                    raise ConfigError(f'{field}.approx', f'{metric} is per motor: give a list of three values')
                limit = cv.number(raw, f'{field}.approx')
            if 'rtol' not in m and 'atol' not in m:
                raise ConfigError(field, 'approx needs rtol and/or atol')
        else:
            if metric in VECTOR_METRICS:
                raise ConfigError(f'{field}.{op}', f'{metric} is per motor: use approx with a list of three values')
            limit = cv.number(m[op], f'{field}.{op}')
            if 'rtol' in m or 'atol' in m:
                raise ConfigError(field, 'rtol/atol only apply to approx')
        window = None
        if 'window' in m:
            if against is not None:
                raise ConfigError(f'{field}.window', 'comparisons take no window')
            w = m['window']
            if not isinstance(w, list) or len(w) != 2:
                raise ConfigError(f'{field}.window', f'must be [t_start, t_end] in s, got {w!r}')
            window = (cv.number(w[0], f'{field}.window[0]', unit='s'), cv.number(w[1], f'{field}.window[1]', unit='s'))
            if window[1] <= window[0]:
                raise ConfigError(f'{field}.window', f'must have t_end > t_start, got {w!r}')
        out.append(Criterion(
            metric=metric, op=op, limit=limit,
            rtol=cv.number(m.get('rtol', 0.0), f'{field}.rtol', lo=0.0, hi=10.0),
            atol=cv.number(m.get('atol', 0.0), f'{field}.atol', lo=0.0),
            window=window, cases=None if case is None else (case,), args={'against': against}, style=STYLE,
            passes_on_failure=cv.flag(m.get('or_failed', False), f'{field}.or_failed')))
    return tuple(out)


def ra_pkm_scenario_from_mapping(raw, where='scenario', path=None):
    """Check a scenario mapping (the parsed YAML) and return a :class:`RaPkmScenario`.

    Raises
    ------
    ConfigError
        Naming the offending field, for any missing, unknown or out-of-range entry.
    """
    cv.section(raw, where, required=_TOP_REQUIRED, optional=_TOP_OPTIONAL)
    if raw['system'] != 'ra_pkm':
        raise ConfigError(f'{where}.system', f'must be "ra_pkm" for this loader, got {raw["system"]!r}')
    duration = cv.number(raw['duration'], f'{where}.duration', lo=0.0, lo_open=True, hi=100.0, unit='s')
    model = cv.section(raw.get('model', {}) or {}, f'{where}.model', optional=('variant',))
    variant = model.get('variant')
    if variant is not None:
        variant = cv.choice(variant, f'{where}.model.variant', MODEL_VARIANTS)
    initial = None if raw.get('initial') is None else _pair(raw['initial'], f'{where}.initial')
    plant_default = cv.section(raw.get('plant', {}) or {}, f'{where}.plant', optional=_PLANT_KEYS)
    _plant(plant_default, f'{where}.plant')
    controller_default = raw.get('controller', {}) or {}
    if not isinstance(controller_default, dict):
        raise ConfigError(f'{where}.controller', 'must be a mapping of controller.yaml overrides')
    cases = _cases(raw['cases'], f'{where}.cases', plant_default, controller_default, duration)
    return RaPkmScenario(
        name=str(raw['name']), description=str(raw.get('description', '')), spec=str(raw.get('spec', '')),
        expect=cv.choice(raw['expect'], f'{where}.expect', ('pass', 'failure')), duration=duration,
        model_variant=variant, reference=_reference(raw['reference'], f'{where}.reference'), initial=initial,
        cases=cases, criteria=_criteria(raw['criteria'], f'{where}.criteria', [c.name for c in cases]), path=path)


def load_ra_pkm_scenario(name):
    """Read ``config/scenarios/<name>.yaml`` (or a path) as an RA-PKM scenario.

    Parameters
    ----------
    name : str or pathlib.Path
        ``'ra_pkm_s1'`` … ``'ra_pkm_s10'`` (:data:`SCENARIO_NAMES`) or the path of a YAML file.

    Raises
    ------
    ConfigError
        For a missing file, invalid YAML, a name that does not match the file, or any schema error.
    """
    return load_named_scenario(name, ra_pkm_scenario_from_mapping)


def describe(results):
    """One line per criterion result (for a report or a failing test)."""
    return '\n'.join(str(r) for r in results)
