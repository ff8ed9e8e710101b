"""Identification experiments as scenario files that run over ROS 2 ([BB] §IV-B and the
PMSM d-axis injection; docs/interfaces.md, "Parameter estimation").

Files ``config/scenarios/identification_*.yaml``; every key is checked, an unknown key is an error, numbers
may be arithmetic strings.  Schema::

    system: identification
    name: identification_locked          # = file stem
    description: text
    experiment: locked_rotor | staircase | pmsm_injection
    machine:                             # the unknown machine on the rig
      params: barrier/params.yaml        # barrier experiments: base parameter file (config/ name or path)
      scale: {R_a: 1.2, L_a: 0.85}       # true value = base value x scale (entries of the base file)
      variant: null                      # pmsm_injection: variant of config/pmsm/params.yaml
    rig:                                 # barrier experiments: the [BB] §IV-B acquisition
      sample_time: 0.5e-3                # s (2 kHz)
      delay: 1.5e-4                      # s, acquisition delay Delta
      model: full                        # staircase: free motor with L_a (full) or L_a -> 0 (first_order)
      noise: {current: 0.02, voltage: 0.02, speed: 0.5}
      seed: 5
    excitation:
      kind: random_steps                 # locked_rotor: levels [lo, hi] V, dwells (s), duration (s), seed
      kind: staircase                    # staircase: levels (V), dwell (s)
      kind: d_injection                  # pmsm_injection: see INJECTION_DEFAULTS
    estimator: {plant_model: dc_locked_rotor, config: ''}   # the online parameter_estimator
    criteria:                            # pass criteria of the run: relative error against the truth
      - {source: offline, param: R_a, le: 0.003}     # offline fit of the bag | online final value
    ros: {namespace: /identification, command_wait: 0.25, command_timeout: 0.5, measurement_timeout: 0.5}

The scenario's duration is the schedule's length (plus a short tail at rest).  A file is read with
:func:`load_identification_scenario`; :mod:`robust_control_ros.identification.configure` turns it into
node parameters.
"""
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path

__all__ = ['EXPERIMENTS', 'EXCITATION_KIND', 'ONLINE_MODELS', 'TAIL', 'SOURCES', 'RIG_DEFAULTS', 'INJECTION_DEFAULTS',
           'Case', 'IdentificationScenario', 'IDENTIFIED', 'schedule_length', 'identification_scenario_from_mapping',
           'load_identification_scenario', 'voltage_schedule']

EXPERIMENTS = ('locked_rotor', 'staircase', 'pmsm_injection')
#: excitation kind of each experiment
EXCITATION_KIND = {'locked_rotor': 'random_steps', 'staircase': 'staircase', 'pmsm_injection': 'd_injection'}
#: online estimator of each experiment (the node's ``estimator.plant_model``)
ONLINE_MODELS = {'locked_rotor': ('dc_locked_rotor',), 'staircase': ('dc_motor_inservice', 'dc_mechanical'),
                 'pmsm_injection': ('pmsm_dq',)}
#: rest after the schedule, s: covers the start latency (the runner counts the duration from its start
#: request, the schedule begins a few round trips later) and records the last sample's response
TAIL = 0.25
_TOP_REQUIRED = ('system', 'name', 'experiment', 'machine', 'excitation')
_TOP_OPTIONAL = ('description', 'rig', 'estimator', 'ros', 'criteria')
SOURCES = ('offline', 'online')
RIG_DEFAULTS = {'sample_time': 0.5e-3, 'delay': 1.5e-4, 'model': 'full',
                'noise': {'current': 0.02, 'voltage': 0.02, 'speed': 0.5}, 'seed': 0}
#: d-axis injection run: i_d* square wave on a speed ramp, PI current loops with decoupling from a
#: deliberately wrong model (relative error ``model_error``), an outer speed PI setting i_q*.
INJECTION_DEFAULTS = {'tau': 1.0e-3, 'duration': 3.0, 'speed_final': 60.0, 'ramp_time': 0.5,
                      'id_levels': [-2.0, 1.0], 'dwells': [0.02, 0.04, 0.08], 'current_bandwidth_hz': 60.0,
                      'speed_bandwidth_hz': 3.0, 'model_error': 0.1, 'load_torque': 2.0, 'iq_limit': 20.0,
                      'seed': 0}


@dataclass(frozen=True)
class Case:
    """The one case of an identification scenario (the runner's case interface)."""

    name: str = 'nominal'


@dataclass(frozen=True)
class IdentificationScenario:
    """A checked identification scenario.

    Attributes
    ----------
    name, description, experiment : str
    machine : dict
        Barrier: ``params`` (the TRUE parameter mapping, base x scale), ``base`` (path of the base file),
        ``scale``.  PMSM: ``variant``, ``params`` (the motor mapping).
    rig : dict
        Barrier experiments: ``sample_time``, ``delay``, ``model``, ``noise``, ``seed``.
    excitation : dict
        ``kind`` and its settings (see the module docstring).
    estimator : dict
        ``plant_model``, ``config`` (overrides file or '').
    duration : float
        Schedule length plus :data:`TAIL`, s.
    sample_time : float
        Loop period, s (rig T_s, or the PMSM ``tau``).
    criteria : tuple of dict
        ``source``, ``param``, ``le`` (largest accepted |relative error|).
    """

    name: str
    description: str
    experiment: str
    machine: dict
    rig: dict
    excitation: dict
    estimator: dict
    duration: float
    sample_time: float
    criteria: tuple = ()
    path: Path = None
    cases: tuple = field(default=(Case(),))

    def case(self, name):
        if name not in ('nominal', '', None):
            raise ConfigError('case', f'{self.name} has one case, nominal; got {name!r}')
        return self.cases[0]

    @property
    def barrier(self):
        return self.experiment in ('locked_rotor', 'staircase')


def _resolve_file(value, where, folder):
    if not isinstance(value, str) or not value:
        raise ConfigError(where, f'must name a file, got {value!r}')
    p = Path(value)
    if p.is_file():
        return p.resolve()
    candidate = config_path(*value.split('/')) if '/' in value else config_path(folder, value)
    if candidate.is_file():
        return candidate
    raise ConfigError(where, f'no such file: {value}')


def _barrier_machine(raw, where):
    from robust_control_ros.barrier.params import BarrierParams
    cv.section(raw, where, optional=('params', 'scale'))
    base_path = _resolve_file(raw.get('params', 'barrier/params.yaml'), f'{where}.params', 'barrier')
    base = cv.read_yaml_file(base_path, f'{where}.params')
    base_params = BarrierParams.from_mapping(base, where=f'{where}.params')
    values = base_params.to_mapping()
    scale = raw.get('scale') or {}
    cv.section(scale, f'{where}.scale', optional=tuple(values))
    for key, s in scale.items():
        values[key] = values[key] * cv.number(s, f'{where}.scale.{key}', lo=0.2, hi=5.0)
    BarrierParams.from_mapping(values, where=f'{where} (base x scale)')
    return {'base': str(base_path), 'scale': {k: float(v) for k, v in scale.items()}, 'params': values}


def _pmsm_machine(raw, where):
    from robust_control_ros.pmsm.params import default_motor_params
    cv.section(raw, where, optional=('variant', 'scale'))
    variant = raw.get('variant')
    p = default_motor_params(variant)
    values = p.to_mapping()
    scale = raw.get('scale') or {}
    cv.section(scale, f'{where}.scale', optional=tuple(values))
    for key, s in scale.items():
        values[key] = values[key] * cv.number(s, f'{where}.scale.{key}', lo=0.2, hi=5.0)
    return {'variant': variant, 'scale': {k: float(v) for k, v in scale.items()}, 'params': values}


def _rig(raw, where, experiment):
    raw = cv.section(raw or {}, where, optional=tuple(RIG_DEFAULTS))
    Ts = cv.number(raw.get('sample_time', RIG_DEFAULTS['sample_time']), f'{where}.sample_time', lo=1e-5, hi=0.1,
                   unit='s')
    delay = cv.number(raw.get('delay', RIG_DEFAULTS['delay']), f'{where}.delay', lo=0.0, hi=Ts, hi_open=True,
                      unit='s')
    model = cv.choice(raw.get('model', 'full'), f'{where}.model', ('full', 'first_order'))
    noise_raw = cv.section(raw.get('noise', RIG_DEFAULTS['noise']), f'{where}.noise',
                           optional=('current', 'voltage', 'speed'))
    noise = {k: cv.number(noise_raw.get(k, 0.0), f'{where}.noise.{k}', lo=0.0, hi=100.0)
             for k in ('current', 'voltage', 'speed')}
    seed = cv.integer(raw.get('seed', 0), f'{where}.seed', lo=0, hi=2 ** 31 - 1)
    return {'sample_time': Ts, 'delay': delay, 'model': model, 'noise': noise, 'seed': seed,
            'setup': 'locked' if experiment == 'locked_rotor' else 'free'}


def _floats(value, where, *, lo=None, hi=None, min_len=1):
    if not isinstance(value, (list, tuple)) or len(value) < min_len:
        raise ConfigError(where, f'must be a list of at least {min_len} numbers, got {value!r}')
    return [cv.number(v, f'{where}[{i}]', lo=lo, hi=hi) for i, v in enumerate(value)]


def _excitation(raw, where, experiment):
    kind = EXCITATION_KIND[experiment]
    if not isinstance(raw, dict) or raw.get('kind', kind) != kind:
        raise ConfigError(f'{where}.kind', f'must be {kind!r} for experiment {experiment}')
    if kind == 'random_steps':
        cv.section(raw, where, optional=('kind', 'levels', 'dwells', 'duration', 'seed'))
        levels = _floats(raw.get('levels', [2.0, 10.0]), f'{where}.levels', lo=-100.0, hi=100.0, min_len=2)
        if len(levels) != 2 or levels[0] >= levels[1]:
            raise ConfigError(f'{where}.levels', f'must be [low, high] with low < high (V), got {levels}')
        return {'kind': kind, 'levels': levels,
                'dwells': _floats(raw.get('dwells', [5e-3, 10e-3, 20e-3]), f'{where}.dwells', lo=1e-4, hi=10.0),
                'duration': cv.number(raw.get('duration', 2.0), f'{where}.duration', lo=0.01, hi=600.0, unit='s'),
                'seed': cv.integer(raw.get('seed', 0), f'{where}.seed', lo=0, hi=2 ** 31 - 1)}
    if kind == 'staircase':
        from robust_control_ros.estimation.barrier_experiments import STAIRCASE_LEVELS
        cv.section(raw, where, optional=('kind', 'levels', 'dwell'))
        return {'kind': kind,
                'levels': _floats(raw.get('levels', list(STAIRCASE_LEVELS)), f'{where}.levels', lo=-100.0, hi=100.0,
                                  min_len=3),
                'dwell': cv.number(raw.get('dwell', 0.25), f'{where}.dwell', lo=1e-3, hi=60.0, unit='s')}
    cv.section(raw, where, optional=('kind',) + tuple(INJECTION_DEFAULTS))
    out = {'kind': kind}
    for key, default in INJECTION_DEFAULTS.items():
        value = raw.get(key, default)
        f = f'{where}.{key}'
        if key in ('id_levels', 'dwells'):
            out[key] = _floats(value, f, lo=-50.0 if key == 'id_levels' else 1e-3, hi=50.0 if key == 'id_levels'
                               else 10.0, min_len=2 if key == 'id_levels' else 1)
        elif key == 'seed':
            out[key] = cv.integer(value, f, lo=0, hi=2 ** 31 - 1)
        else:
            lo = -1e3 if key in ('load_torque',) else 0.0
            out[key] = cv.number(value, f, lo=lo, hi=1e4, lo_open=key not in ('load_torque', 'model_error'))
    if out['model_error'] >= 0.9:
        raise ConfigError(f'{where}.model_error', f'must be below 0.9, got {out["model_error"]:g}')
    return out


#: parameters each experiment identifies (offline names; the online estimator reports a subset)
IDENTIFIED = {'locked_rotor': ('R_a', 'L_a'), 'staircase': ('R_a', 'L_a', 'k_t', 'b_mg', 'J_mg', 'tau_c'),
              'pmsm_injection': ('R_s', 'L_d', 'L_q', 'Phi')}


def _criteria(raw, experiment):
    if not isinstance(raw, list):
        raise ConfigError('criteria', f'must be a list, got {type(raw).__name__}')
    out = []
    for i, c in enumerate(raw):
        where = f'criteria[{i}]'
        cv.section(c, where, required=('source', 'param', 'le'))
        out.append({'source': cv.choice(c['source'], f'{where}.source', SOURCES),
                    'param': cv.choice(c['param'], f'{where}.param', IDENTIFIED[experiment]),
                    'le': cv.number(c['le'], f'{where}.le', lo=0.0, lo_open=True, hi=10.0)})
    return tuple(out)


def schedule_length(experiment, excitation, sample_time):
    """Samples of the excitation schedule (after u[0]): the experiment's length / T_s."""
    if excitation['kind'] == 'random_steps':
        return int(round(excitation['duration'] / sample_time))
    if excitation['kind'] == 'staircase':
        return len(excitation['levels']) * int(round(excitation['dwell'] / sample_time))
    return int(round(excitation['duration'] / sample_time))


def identification_scenario_from_mapping(raw, where='scenario', path=None):
    """The checked :class:`IdentificationScenario` of a parsed file (ConfigError naming the bad field)."""
    cv.section(raw, '', required=_TOP_REQUIRED, optional=_TOP_OPTIONAL)
    if raw['system'] != 'identification':
        raise ConfigError('system', f'must be identification, got {raw["system"]!r}')
    name = raw['name']
    if not isinstance(name, str) or not name:
        raise ConfigError('name', f'must be a non-empty string, got {name!r}')
    if path is not None and Path(path).stem != name and Path(path).parent == config_path('scenarios'):
        raise ConfigError('name', f'must equal the file name {Path(path).stem!r}, got {name!r}')
    experiment = cv.choice(raw['experiment'], 'experiment', EXPERIMENTS)
    if experiment == 'pmsm_injection':
        if 'rig' in raw:
            raise ConfigError('rig', 'applies to the barrier experiments only (the PMSM runs on plant_simulator)')
        machine = _pmsm_machine(raw['machine'], 'machine')
        rig = {}
    else:
        machine = _barrier_machine(raw['machine'], 'machine')
        rig = _rig(raw.get('rig'), 'rig', experiment)
    excitation = _excitation(raw['excitation'], 'excitation', experiment)
    Ts = rig['sample_time'] if rig else excitation['tau']
    est_raw = cv.section(raw.get('estimator') or {}, 'estimator', optional=('plant_model', 'config'))
    plant_model = cv.choice(est_raw.get('plant_model', ONLINE_MODELS[experiment][0]), 'estimator.plant_model',
                            ONLINE_MODELS[experiment])
    est_config = est_raw.get('config', '')
    if est_config:
        est_config = str(_resolve_file(est_config, 'estimator.config', 'estimation'))
    criteria = _criteria(raw.get('criteria', []), experiment)
    n = schedule_length(experiment, excitation, Ts)
    duration = n * Ts + TAIL
    if not math.isfinite(duration) or n < 10:
        raise ConfigError('excitation', f'gives a schedule of {n} samples; at least 10 are needed')
    return IdentificationScenario(name=name, description=str(raw.get('description', '')), experiment=experiment,
                                  machine=machine, rig=rig, excitation=excitation,
                                  estimator={'plant_model': plant_model, 'config': est_config}, duration=duration,
                                  sample_time=Ts, criteria=criteria, path=Path(path) if path is not None else None)


def load_identification_scenario(name_or_path):
    """Read and check an identification scenario (a name in ``config/scenarios/`` or a path)."""
    from robust_control_ros.scenario import scenario_path
    path = scenario_path(name_or_path)
    return identification_scenario_from_mapping(cv.read_yaml_file(path, 'scenario'), where=path.stem, path=path)


def voltage_schedule(excitation, sample_time):
    """Rig voltage per sample u[0..n] (V; u[0] = 0, the rest before t_0) of a barrier experiment.

    The same construction as the batch experiments of
    :mod:`robust_control_ros.estimation.barrier_experiments` (``random_steps`` / ``staircase`` of
    :mod:`robust_control_ros.estimation.rig`), so a run over ROS and a batch run with the same seed apply
    the same voltages.
    """
    from robust_control_ros.estimation.rig import random_steps, staircase
    if excitation['kind'] == 'random_steps':
        rng = np.random.default_rng(excitation['seed'])
        lo, hi = excitation['levels']
        return random_steps(rng, lo, hi, excitation['dwells'], excitation['duration'], sample_time)
    if excitation['kind'] == 'staircase':
        return staircase(excitation['levels'], excitation['dwell'], sample_time)
    raise ConfigError('excitation.kind', f'{excitation["kind"]!r} is not a voltage schedule')
