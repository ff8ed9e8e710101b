"""Estimator reference scenarios S1–S5 as data.

Files ``config/scenarios/estimation_s1.yaml`` … ``estimation_s5.yaml``; every key is checked, an unknown
key is an error, numbers may be arithmetic strings.  Schema::

    system: estimation
    name: estimation_s1                  # = file stem
    description: text
    spec: "S1"                         # optional free text: where the scenario comes from
    expect: pass
    seeds: [0, 1, 2]                     # one experiment per seed; every criterion must hold for each
    experiment:                          # what is simulated
      kind: dc_rig | pmsm_imposed_speed
      ...                                # see EXPERIMENT_KEYS
    estimator: {plant_model: dc_locked_rotor, ...}   # overrides of config/estimation/estimator.yaml
    corrupt: {kind: none}                # bad-input injection: nan | drop | saturate | shuffle (fraction, field, gain)
    runs:                                # estimations on each record
      - {name: iv, kind: batch, method: iv}
      - {name: online, kind: online, estimator: {p0: 1.0e3}}
    cases:                               # variants; each may override experiment / estimator / corrupt / runs
      - name: nominal
      - name: delay_0
        experiment: {delay: 0.0}
      - name: s1_nan
        from: estimation_s1              # start from another scenario's experiment, estimator and runs
        corrupt: {kind: nan, fraction: 0.01, field: current}
    criteria:
      - {metric: rel_error, run: iv, param: R_a, le: 0.003}
      - {metric: max_rel_error_after, run: online, param: R_s, t_from: 1.5, le: 0.02, cases: [nominal]}

Read with :func:`load_estimation_scenario`; run with :func:`robust_control_ros.estimation.simulate.check`.
"""
from dataclasses import dataclass
from pathlib import Path

from robust_control_ros import config_values as cv
from robust_control_ros.cases import NamedCases
from robust_control_ros.criteria import Criterion, Style
from robust_control_ros.errors import ConfigError
from robust_control_ros.estimation.config import estimator_config
from robust_control_ros.resources import config_path

__all__ = ['SCENARIO_NAMES', 'EXPERIMENT_KINDS', 'RUN_KINDS', 'CORRUPT_KINDS', 'EXPERIMENT_KEYS', 'METRICS', 'RunSpec',
           'EstimationCase', 'STYLE', 'EstimationScenario', 'estimation_scenario_from_mapping',
           'load_estimation_scenario']

SCENARIO_NAMES = ('estimation_s1', 'estimation_s2', 'estimation_s3', 'estimation_s4', 'estimation_s5')
EXPERIMENT_KINDS = ('dc_rig', 'pmsm_imposed_speed')
RUN_KINDS = ('batch', 'online')
CORRUPT_KINDS = ('none', 'nan', 'drop', 'saturate', 'shuffle')
_TOP_REQUIRED = ('system', 'name', 'expect', 'experiment', 'estimator', 'runs', 'cases', 'criteria')
_TOP_OPTIONAL = ('description', 'spec', 'seeds', 'corrupt')
_CASE_KEYS = ('name', 'from', 'experiment', 'estimator', 'corrupt', 'runs', 'seeds', 'note')

#: Accepted keys of each experiment kind (nested sections listed with their own keys).
EXPERIMENT_KEYS = {
    'dc_rig': {'kind': None, 'setup': None, 'model': None, 'motor': ('R_a', 'L_a', 'k_t', 'J', 'b', 'tau_c', 'V_D'),
               'sample_time': None, 'delay': None, 'noise': ('current', 'voltage', 'speed'), 'encoder_cpr': None,
               'driver': None, 'voltage_channel': None, 'discard': None,
               'excitation': ('kind', 'levels', 'dwells', 'dwell', 'duration', 'level', 'off_fraction')},
    'pmsm_imposed_speed': {'kind': None, 'motor': ('R', 'L_d', 'L_q', 'psi', 'p'),
                           'loop': ('bandwidth_hz', 'R_c', 'L_dc', 'L_qc', 'psi_c'), 'sample_time': None,
                           'duration': None, 'speed': ('final', 'ramp_time'),
                           'references': ('i_q', 'i_d_levels', 'dwells'), 'noise': ('current', 'speed'),
                           'n_sub': None},
}

#: Metrics of the criteria (see robust_control_ros.estimation.simulate.metric_value); the keys each needs.
METRICS = {
    'rel_error': ('run', 'param'), 'signed_rel_error': ('run', 'param'), 'abs_error': ('run', 'param'),
    'std': ('run', 'param'), 'coverage': ('run', 'param', 'tol'), 'max_rel_error_after': ('run', 'param', 't_from'),
    'time_to_status': ('run', 'status'), 'status_count': ('run', 'status'), 'time_to_warning': ('run', 'code'),
    'has_warning': ('run', 'code'), 'selected_delay': ('run',), 'counter': ('run', 'code'),
    'counter_mismatch': ('run', 'code'), 'segments_mismatch': ('run',), 'ripple': ('run', 'param'),
    'extra_flux_rel_error': ('run', 'k_app'), 'extra_flux_ripple': ('run', 'k_app'),
    'online_vs_batch': ('run', 'param', 'ref'), 'nonfinite_outputs': ('run',),
    'corrupted_rows_used': ('run',), 'published_out_of_bounds': ('run', 'param', 'bounds'),
    'pe_min_eig': ('run',),
}
_OPS = ('le', 'ge', 'gt', 'eq')
_CRITERION_KEYS = ('metric', 'run', 'param', 'window', 'cases', 'code', 'status', 't_from', 'tol', 'ref', 'k_app',
                   'bounds', 'note') + _OPS


@dataclass(frozen=True)
class RunSpec:
    """One estimation on each record: ``kind`` batch (fit_record with ``method``) or online (run_online)."""

    name: str
    kind: str
    method: str = None
    estimator: dict = None
    delay_scan: bool = True
    extra_flux_gains: tuple = ()


@dataclass(frozen=True)
class EstimationCase:
    """A variant: its experiment, estimator settings, corruption, runs and seeds (all resolved)."""

    name: str
    experiment: dict
    estimator: dict
    corrupt: dict
    runs: tuple
    seeds: tuple
    note: str = ''

    def run(self, name):
        for r in self.runs:
            if r.name == name:
                return r
        raise ConfigError('run', f'case {self.name} has no run {name!r} (runs: {", ".join(r.name for r in self.runs)})')


def _subject(criterion):
    a = criterion.arg
    return f'{a("run")}: {criterion.metric}({a("param") or a("code") or a("status") or ""})'


#: How estimation criteria and results read in reports: ``PASS nominal: iv: rel_error(R_a) <= 0.003 -> 0.0001``.
STYLE = Style(result='{verdict} {case}: {criterion} -> {value}', subject=_subject)


@dataclass(frozen=True)
class EstimationScenario(NamedCases):
    name: str
    description: str
    spec: str
    expect: str
    cases: tuple
    criteria: tuple
    path: Path = None


def _merge(base, over):
    """``base`` updated by ``over``; a nested mapping that names a ``kind`` replaces the base's whole."""
    return cv.merged(base, over, keep=lambda value: 'kind' in value)


#: Experiment entries that are words, not numbers.
_TEXT_KEYS = {'kind': ('dc_rig', 'pmsm_imposed_speed', 'random_steps', 'staircase', 'constant'),
              'setup': ('locked', 'free'), 'model': ('full', 'first_order'), 'driver': ('lab', 'unidirectional'),
              'voltage_channel': ('measured', 'commanded')}


def _numbers(value, where, key):
    """Resolve numbers (and arithmetic strings) of an experiment entry; words are checked against _TEXT_KEYS."""
    if isinstance(value, dict):
        return {k: _numbers(v, f'{where}.{k}', k) for k, v in value.items()}
    if isinstance(value, list):
        return [_numbers(v, f'{where}[{i}]', key) for i, v in enumerate(value)]
    if key in _TEXT_KEYS:
        return cv.choice(value, where, _TEXT_KEYS[key])
    if value is None:
        return None
    return cv.number(value, where)


def _check_experiment(m, where):
    """Check an experiment section's keys and return it with every number resolved."""
    cv.section(m, where, required=('kind',), optional=tuple(EXPERIMENT_KEYS.get(m.get('kind'), {})))
    kind = cv.choice(m['kind'], f'{where}.kind', EXPERIMENT_KINDS)
    for key, sub in EXPERIMENT_KEYS[kind].items():
        if sub is not None and key in m:
            cv.section(m[key], f'{where}.{key}', optional=sub)
    return _numbers(m, where, None)


def _check_runs(items, where):
    if not isinstance(items, list) or not items:
        raise ConfigError(where, 'must be a non-empty list of runs')
    runs, names = [], set()
    for i, m in enumerate(items):
        field = f'{where}[{i}]'
        cv.section(m, field, required=('name', 'kind'),
                   optional=('method', 'estimator', 'delay_scan', 'extra_flux_gains'))
        name = str(m['name'])
        if name in names:
            raise ConfigError(f'{field}.name', f'duplicate run name {name!r}')
        names.add(name)
        kind = cv.choice(m['kind'], f'{field}.kind', RUN_KINDS)
        method = m.get('method')
        if kind == 'batch':
            method = cv.choice(method or 'iv', f'{field}.method', ('ls', 'iv', 'oe'))
        elif method is not None:
            raise ConfigError(f'{field}.method', 'online runs take their method from the estimator settings')
        gains = m.get('extra_flux_gains', [])
        if not isinstance(gains, list):
            raise ConfigError(f'{field}.extra_flux_gains', 'must be a list of k_app values (H)')
        runs.append(RunSpec(name, kind, method, dict(m.get('estimator') or {}),
                            cv.flag(m.get('delay_scan', True), f'{field}.delay_scan'),
                            tuple(cv.number(g, f'{field}.extra_flux_gains[{j}]', lo=0.0, lo_open=True)
                                  for j, g in enumerate(gains))))
    return tuple(runs)


def _check_corrupt(m, where):
    m = m or {'kind': 'none'}
    cv.section(m, where, required=('kind',), optional=('fraction', 'field', 'gain', 'seed'))
    cv.choice(m['kind'], f'{where}.kind', CORRUPT_KINDS)
    if m['kind'] != 'none':
        cv.number(m.get('fraction', 0.01), f'{where}.fraction', lo=0.0, hi=0.5)
    return m


def _seeds(value, where):
    if not isinstance(value, list) or not value:
        raise ConfigError(where, f'must be a non-empty list of integers, got {value!r}')
    return tuple(cv.integer(s, f'{where}[{i}]', lo=0) for i, s in enumerate(value))


def _raw(name):
    path = Path(name)
    if path.suffix not in ('.yaml', '.yml'):
        path = config_path('scenarios', f'{name}.yaml')
    return cv.read_yaml_file(path, 'scenario'), path


def _case(m, top, where, run_names_seen):
    cv.section(m, where, required=('name',), optional=_CASE_KEYS)
    base = top
    if 'from' in m:
        ref = str(m['from'])
        other, _ = _raw(ref)
        if not isinstance(other, dict) or other.get('system') != 'estimation':
            raise ConfigError(f'{where}.from', f'{ref!r} is not an estimation scenario')
        base = {k: other.get(k) for k in ('experiment', 'estimator', 'corrupt', 'runs', 'seeds')}
        base['seeds'] = top.get('seeds') or other.get('seeds')
    experiment = _check_experiment(_merge(base['experiment'], m.get('experiment')), f'{where}.experiment')
    estimator = _merge(base['estimator'], m.get('estimator'))
    if not isinstance(estimator, dict) or 'plant_model' not in estimator:
        raise ConfigError(f'{where}.estimator.plant_model', 'is required')
    sample_time = cv.number(experiment['sample_time'], f'{where}.experiment.sample_time', lo=1e-7, hi=1.0)
    settings = dict(estimator)
    plant_model = settings.pop('plant_model')
    estimator_config(plant_model, _merge(settings, {'sample_time': sample_time}), where=f'{where}.estimator')
    corrupt = _check_corrupt(m['corrupt'] if 'corrupt' in m else (base.get('corrupt') or {'kind': 'none'}),
                             f'{where}.corrupt')
    runs = _check_runs(m['runs'] if 'runs' in m else base['runs'], f'{where}.runs')
    for r in runs:
        if r.estimator:
            estimator_config(plant_model, _merge(_merge(settings, r.estimator), {'sample_time': sample_time}),
                             where=f'{where}.runs.{r.name}.estimator')
        run_names_seen.add(r.name)
    seeds = _seeds(m.get('seeds', base.get('seeds') or [0]), f'{where}.seeds')
    return EstimationCase(str(m['name']), experiment, estimator, corrupt, runs, seeds, str(m.get('note', '')))


def _criteria(items, where, case_names, run_names):
    if not isinstance(items, list) or not items:
        raise ConfigError(where, 'must be a non-empty list of criteria')
    out = []
    for i, m in enumerate(items):
        field = f'{where}[{i}]'
        cv.section(m, field, required=('metric', 'run'), optional=_CRITERION_KEYS)
        metric = cv.choice(m['metric'], f'{field}.metric', tuple(METRICS))
        for key in METRICS[metric]:
            if key not in m:
                raise ConfigError(f'{field}.{key}', f'is required by metric {metric}')
        ops = [op for op in _OPS if op in m]
        if len(ops) != 1:
            raise ConfigError(field, 'needs exactly one of le, ge, gt, eq')
        run = str(m['run'])
        if run not in run_names:
            raise ConfigError(f'{field}.run',
                              f'no run named {run!r} in any case (runs: {", ".join(sorted(run_names))})')
        cases = m.get('cases')
        if cases is not None:
            if not isinstance(cases, list) or not cases:
                raise ConfigError(f'{field}.cases', 'must be a non-empty list of case names')
            for c in cases:
                if c not in case_names:
                    raise ConfigError(f'{field}.cases', f'unknown case {c!r} (cases: {", ".join(case_names)})')
            cases = tuple(cases)
        window = None
        if 'window' in m:
            w = m['window']
            if not isinstance(w, list) or len(w) != 2:
                raise ConfigError(f'{field}.window', f'must be [t_start, t_end] in s, got {w!r}')
            window = (cv.number(w[0], f'{field}.window[0]', lo=0.0), cv.number(w[1], f'{field}.window[1]', lo=0.0))
            if window[1] <= window[0]:
                raise ConfigError(f'{field}.window', 'must have t_end > t_start')
        bounds = None
        if 'bounds' in m:
            b = m['bounds']
            if not isinstance(b, list) or len(b) != 2:
                raise ConfigError(f'{field}.bounds', f'must be [min, max], got {b!r}')
            bounds = (cv.number(b[0], f'{field}.bounds[0]'), cv.number(b[1], f'{field}.bounds[1]'))
        op = ops[0]
        limit = cv.number(m[op], f'{field}.{op}')
        args = {'run': run, 'param': m.get('param'), 'code': m.get('code'), 'status': m.get('status'),
                't_from': None if 't_from' not in m else cv.number(m['t_from'], f'{field}.t_from', lo=0.0),
                'tol': None if 'tol' not in m else cv.number(m['tol'], f'{field}.tol', lo=0.0),
                'ref': m.get('ref'),
                'k_app': None if 'k_app' not in m else cv.number(m['k_app'], f'{field}.k_app', lo=0.0, lo_open=True),
                'bounds': bounds}
        # a time to an event that never came is inf and compares as a number ("later than 4 s" holds)
        out.append(Criterion(metric, op, limit, window=window, cases=cases,
                             note=str(m.get('note', '')), args=args, allow_inf=True, style=STYLE))
    return tuple(out)


def estimation_scenario_from_mapping(raw, where='scenario', path=None):
    """Check a scenario mapping and return an :class:`EstimationScenario` (ConfigError naming the field)."""
    cv.section(raw, where, required=_TOP_REQUIRED, optional=_TOP_OPTIONAL)
    if raw['system'] != 'estimation':
        raise ConfigError(f'{where}.system', f'must be "estimation" for this loader, got {raw["system"]!r}')
    top = {'experiment': raw['experiment'], 'estimator': raw['estimator'], 'corrupt': raw.get('corrupt'),
           'runs': raw['runs'], 'seeds': raw.get('seeds')}
    if not isinstance(raw['cases'], list) or not raw['cases']:
        raise ConfigError(f'{where}.cases', 'must be a non-empty list of cases')
    cases, names, run_names = [], [], set()
    for i, m in enumerate(raw['cases']):
        case = _case(m, top, f'{where}.cases[{i}]', run_names)
        if case.name in names:
            raise ConfigError(f'{where}.cases[{i}].name', f'duplicate case name {case.name!r}')
        names.append(case.name)
        cases.append(case)
    criteria = _criteria(raw['criteria'], f'{where}.criteria', names, run_names)
    return EstimationScenario(str(raw['name']), str(raw.get('description', '')), str(raw.get('spec', '')),
                              cv.choice(raw['expect'], f'{where}.expect', ('pass', 'failure')), tuple(cases),
                              criteria, path)


def load_estimation_scenario(name):
    """Read ``config/scenarios/<name>.yaml`` (or a path) as an estimation scenario.

    Raises
    ------
    ConfigError
        For a missing file, invalid YAML, a name that does not match the file, or any schema error.
    """
    raw, path = _raw(name)
    scenario = estimation_scenario_from_mapping(raw, where=path.stem, path=path)
    if scenario.name != path.stem:
        raise ConfigError(f'{path.stem}.name', f'must equal the file name {path.stem!r}, got {scenario.name!r}')
    return scenario
