"""Visual-servo reference scenarios (docs/scenarios.md) as data:
``config/scenarios/visual_servo_*.yaml``.

File schema (every key is checked; an unknown key is an error; numbers may be arithmetic strings)::

    system: visual_servo               # required, marks the file for this loader
    name: visual_servo_s1              # required, = file stem
    description: text                  # optional
    spec: "S1"                         # optional, where the scenario comes from (free text)
    expect: pass | informational | failure
    duration: 15.0                     # s
    frame_rate: 50                     # frames/s (optional, default the camera's 50; continuous: output grid)
    n_sub: 20                          # RK4 sub-steps per frame (optional, default ceil(T_s / 1 ms))
    time: discrete | continuous        # optional, default discrete; continuous = S0
    q0_deg: [10, -100, -110]           # initial pose (q̇(0) = 0), also the reconstruction's seed
    reference:                         # φ_d(t), degrees
      kind: steps
      steps: [{t: 0, phi_d_deg: [-30, -30, -30]}, {t: 5, phi_d_deg: [30, 40, 40]}]
      # or kind: harmonic, center_deg: [..], sin_deg: [..], cos_deg: [..], period: 8
    plant:                             # optional variants of the reference plant RP
      payload: 0.05                    # kg at the tip
      inertia_scale: 2                 # π1…π6 and Jr
      friction: 0                      # V s/rad, one number or a list of 3
      gravity_scale: 9.81              # π7, π8
      camera_roll_deg: 3               # the real camera's roll (the reconstruction assumes 0)
      link_scale_l2: 1.05              # true/nominal length of link 2 and link 3 (the controller and the
      link_scale_l3: 0.95              # reconstruction keep the nominal geometry; ArmParams.with_link_scale)
    measurement:                       # optional
      mode: ideal | exact | affine
      quant: 1.0                       # px rounding step
      noise: 0.3                       # px Gaussian σ
      seed: 0
      delay: 1                         # frames
      image: false                     # true: render -> track -> reconstruct
      on_lost: hold | safe             # image path: a frame without both markers holds φ or applies the
                                       # controller's safe output
      use_elbow: true                  # image path: solve φ1, φ2 from the elbow alone when only it is seen
    controller:                        # optional
      preset: chapter                  # of config/visual_servo/gains.yaml
      g_bar: 9.81                      # and any other field of ControllerGains
    cases:                             # optional; one run per entry, default one case "nominal"
      - name: x0.5
        plant: {inertia_scale: 0.5}    # overrides of duration, frame_rate, n_sub, plant, measurement,
                                       # controller, reference (merged key by key)
    criteria:                          # pass criteria (robust_control_ros.criteria.Criterion)
      - metric: settle                 # a name of metrics.METRICS
        threshold_deg: 1.0             # settle only
        window: [0, 5]                 # s, optional
        le: 3.0                        # or gt: x, or near: x with tol: t; a number or one per joint
        reduce: max                    # optional: compare the largest joint value only
        cases: [x0.5]                  # optional: cases it applies to
        or_diverged: false             # true: a diverged run passes (expected failures)
        note: text                     # optional: where the limit comes from
    ros: {...}                         # optional: how it runs over ROS 2, see visual_servo/configure.py
"""
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robust_control_ros.cases import NamedCases, load_named_scenario
from robust_control_ros.criteria import Criterion, Style, numbers
from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError
from robust_control_ros.visual_servo.metrics import METRICS, OPS
from robust_control_ros.visual_servo.params import default_system_params, gain_preset_names, load_gains
from robust_control_ros.visual_servo.reconstruction import MODES
from robust_control_ros.visual_servo.reference import HarmonicReference, StepReference
from robust_control_ros.visual_servo.run_config import LOST_POLICIES, RunConfig

__all__ = ['SCENARIO_NAMES', 'EXPECT', 'LINK_SCALE_RANGE', 'STYLE', 'VisualServoCase', 'VisualServoScenario',
           'visual_servo_scenario_from_mapping', 'load_visual_servo_scenario', 'run_config']

SCENARIO_NAMES = ('visual_servo_s0', 'visual_servo_s1', 'visual_servo_s1_image', 'visual_servo_s2',
                  'visual_servo_s3', 'visual_servo_s4a', 'visual_servo_s4b', 'visual_servo_s5a', 'visual_servo_s5b',
                  'visual_servo_s6', 'visual_servo_s7', 'visual_servo_s8', 'visual_servo_s9', 'visual_servo_s10',
                  'visual_servo_s11', 'visual_servo_n1', 'visual_servo_n2', 'visual_servo_n2_1khz',
                  'visual_servo_t1')
EXPECT = ('pass', 'informational', 'failure')
_TOP_REQUIRED = ('system', 'name', 'expect', 'duration', 'q0_deg', 'reference', 'criteria')
_RUN_KEYS = ('duration', 'frame_rate', 'n_sub', 'plant', 'measurement', 'controller', 'reference')
#: ``ros`` (how the scenario runs over ROS 2) is checked by :func:`robust_control_ros.visual_servo.configure.ros_settings`.
_TOP_OPTIONAL = ('description', 'spec', 'frame_rate', 'n_sub', 'time', 'plant', 'measurement', 'controller',
                 'cases', 'ros')
_PLANT_KEYS = ('payload', 'inertia_scale', 'friction', 'gravity_scale', 'camera_roll_deg', 'link_scale_l2',
               'link_scale_l3')
#: Accepted true/nominal link length ratios of ``plant.link_scale_l2``/``l3`` (a factor 2 either way).
LINK_SCALE_RANGE = (0.5, 2.0)
_MEAS_KEYS = ('mode', 'quant', 'noise', 'seed', 'delay', 'image', 'on_lost', 'use_elbow')
_CRITERION_KEYS = ('metric', 'window', 'threshold_deg', 'at', 'reduce', 'or_diverged', 'cases', 'note', 'tol') + OPS


def _subject(criterion):
    text = criterion.metric
    if criterion.arg('threshold_deg') is not None:
        text += f' ({criterion.arg("threshold_deg"):g} deg)'
    if criterion.arg('at') is not None:
        text += f' at {criterion.arg("at"):g} s'
    return text


def _reduction(criterion):
    reduce = criterion.arg('reduce')
    return f' {reduce} over joints' if reduce else ''


#: How visual-servo criteria read in reports: ``settle (1 deg) on [0, 5) s <= [2.7, 3.75, 3.26]``.
STYLE = Style(on_failure=' (or divergence)', number=numbers, subject=_subject, qualifier=_reduction)


@dataclass(frozen=True)
class VisualServoCase:
    """One run of a scenario with every setting resolved (degrees converted to rad)."""

    name: str
    duration: float
    frame_rate: float
    n_sub: int
    reference: object
    plant: dict
    measurement: dict
    gains: object


@dataclass(frozen=True)
class VisualServoScenario(NamedCases):
    """A checked scenario (see the module docstring for the fields)."""

    name: str
    description: str
    spec: str
    expect: str
    time: str
    q0: tuple
    cases: tuple
    criteria: tuple
    path: Path = None

    @property
    def duration(self):
        """The longest case duration, s (what a run over ROS 2 records; each case's log is cut to its own)."""
        return max(c.duration for c in self.cases)


def _angles(value, field):
    if not isinstance(value, list) or len(value) != 3:
        raise ConfigError(field, f'must be a list of 3 angles in deg, got {value!r}')
    return np.radians([cv.number(v, f'{field}[{i}]', lo=-3600.0, hi=3600.0, unit='deg') for i, v in enumerate(value)])


def _reference(m, where):
    cv.section(m, where, required=('kind',), optional=('steps', 'center_deg', 'sin_deg', 'cos_deg', 'period'))
    kind = cv.choice(m['kind'], f'{where}.kind', ('steps', 'harmonic'))
    if kind == 'steps':
        for key in ('center_deg', 'sin_deg', 'cos_deg', 'period'):
            if key in m:
                raise ConfigError(f'{where}.{key}', 'belongs to kind harmonic')
        steps = cv.items(m.get('steps'), f'{where}.steps', '{t, phi_d_deg}')
        out, last = [], -math.inf
        for i, s in enumerate(steps):
            f = f'{where}.steps[{i}]'
            cv.section(s, f, required=('t', 'phi_d_deg'))
            t = cv.number(s['t'], f'{f}.t', lo=0.0, unit='s')
            if i == 0 and t != 0.0:
                raise ConfigError(f'{f}.t', f'the first set-point must start at 0 s, got {t:g}')
            if t <= last:
                raise ConfigError(f'{f}.t', f'switch times must increase, got {t:g} after {last:g}')
            last = t
            out.append((t, _angles(s['phi_d_deg'], f'{f}.phi_d_deg')))
        return StepReference(out)
    if 'steps' in m:
        raise ConfigError(f'{where}.steps', 'belongs to kind steps')
    for key in ('center_deg', 'sin_deg', 'cos_deg', 'period'):
        if key not in m:
            raise ConfigError(f'{where}.{key}', 'is required for kind harmonic')
    return HarmonicReference(_angles(m['center_deg'], f'{where}.center_deg'), _angles(m['sin_deg'], f'{where}.sin_deg'),
                             _angles(m['cos_deg'], f'{where}.cos_deg'),
                             cv.number(m['period'], f'{where}.period', lo=0.0, lo_open=True, hi=1000.0, unit='s'))


def _plant(m, where):
    cv.section(m, where, optional=_PLANT_KEYS)
    friction = m.get('friction')
    if isinstance(friction, list):
        if len(friction) != 3:
            raise ConfigError(f'{where}.friction', f'must be a number or a list of 3, got {friction!r}')
        friction = tuple(cv.number(v, f'{where}.friction[{i}]', lo=0.0, hi=100.0) for i, v in enumerate(friction))
    elif friction is not None:
        friction = cv.number(friction, f'{where}.friction', lo=0.0, hi=100.0, unit='V s/rad')
    return {'payload': cv.number(m.get('payload', 0.0), f'{where}.payload', lo=0.0, hi=10.0, unit='kg'),
            'inertia_scale': cv.number(m.get('inertia_scale', 1.0), f'{where}.inertia_scale', lo=0.01, hi=100.0),
            'friction': friction,
            'gravity_scale': cv.number(m.get('gravity_scale', 1.0), f'{where}.gravity_scale', lo=0.0, hi=100.0),
            'camera_roll': math.radians(cv.number(m.get('camera_roll_deg', 0.0), f'{where}.camera_roll_deg',
                                                  lo=-45.0, hi=45.0, unit='deg')),
            **{key: cv.number(m.get(key, 1.0), f'{where}.{key}', lo=LINK_SCALE_RANGE[0], hi=LINK_SCALE_RANGE[1],
                              unit='true/nominal') for key in ('link_scale_l2', 'link_scale_l3')}}


def _measurement(m, where, time):
    cv.section(m, where, optional=_MEAS_KEYS)
    out = {'mode': cv.choice(m.get('mode', 'ideal'), f'{where}.mode', MODES),
           'quant': cv.number(m.get('quant', 0.0), f'{where}.quant', lo=0.0, hi=100.0, unit='px'),
           'noise': cv.number(m.get('noise', 0.0), f'{where}.noise', lo=0.0, hi=100.0, unit='px'),
           'seed': cv.integer(m.get('seed', 0), f'{where}.seed', lo=0),
           'delay': cv.integer(m.get('delay', 0), f'{where}.delay', lo=0, hi=1000),
           'image': cv.flag(m.get('image', False), f'{where}.image'),
           'on_lost': cv.choice(m.get('on_lost', 'hold'), f'{where}.on_lost', LOST_POLICIES),
           'use_elbow': cv.flag(m.get('use_elbow', True), f'{where}.use_elbow')}
    if not out['image']:
        for key in ('on_lost', 'use_elbow'):
            if key in m:
                raise ConfigError(f'{where}.{key}', 'only applies to the image path (image: true)')
    if out['mode'] == 'ideal':
        for key in ('quant', 'noise'):
            if out[key]:
                raise ConfigError(f'{where}.{key}', 'has no effect with mode ideal (φ = q); use exact or affine')
        if out['image']:
            raise ConfigError(f'{where}.image', 'the image path needs a reconstruction: use mode exact or affine')
    if out['image'] and (out['quant'] or out['noise']):
        raise ConfigError(f'{where}.quant' if out['quant'] else f'{where}.noise',
                          'the image path measures its own pixels; quant and noise apply to the feature path only')
    if time == 'continuous' and (out['mode'] != 'ideal' or out['delay']):
        raise ConfigError(f'{where}.mode' if out['mode'] != 'ideal' else f'{where}.delay',
                          'a continuous run (S0) measures φ = q without latency')
    return out


def _gains(m, where):
    cv.section(m, where, optional=('preset', 'k1', 'k2', 'k1_z', 'k2_z', 'alpha', 'a4', 'a5', 'g_bar', 'psi_unit',
                                   'filter'))
    preset = cv.choice(m.get('preset', 'chapter'), f'{where}.preset', gain_preset_names())
    return load_gains(preset).overridden({k: v for k, v in m.items() if k != 'preset'}, where)


def _case(name, raw, where, time):
    duration = cv.number(raw['duration'], f'{where}.duration', lo=0.0, lo_open=True, hi=1000.0, unit='s')
    frame_rate = cv.number(raw.get('frame_rate', default_system_params().camera.frame_rate), f'{where}.frame_rate',
                           lo=1.0, hi=10000.0, unit='frames/s')
    n_sub_default = max(1, math.ceil(round(1000.0 / frame_rate, 9)))
    n_sub = cv.integer(raw.get('n_sub', n_sub_default), f'{where}.n_sub', lo=1, hi=10000)
    plant = _plant(raw.get('plant', {}) or {}, f'{where}.plant')
    meas = _measurement(raw.get('measurement', {}) or {}, f'{where}.measurement', time)
    if plant['camera_roll'] and meas['mode'] == 'ideal':
        raise ConfigError(f'{where}.plant.camera_roll_deg', 'has no effect with mode ideal (φ = q)')
    return VisualServoCase(name=name, duration=duration, frame_rate=frame_rate, n_sub=n_sub,
                           reference=_reference(raw['reference'], f'{where}.reference'),
                           plant=plant, measurement=meas, gains=_gains(raw.get('controller', {}) or {},
                                                                      f'{where}.controller'))


def _limit(value, field, kind):
    if isinstance(value, list):
        if kind == 'scalar' or len(value) != 3:
            raise ConfigError(field, f'must be {"a number" if kind == "scalar" else "a number or a list of 3"}, '
                                     f'got {value!r}')
        return tuple(cv.number(v, f'{field}[{i}]') for i, v in enumerate(value))
    return cv.number(value, field)


def _criteria(items, where, case_names):
    if not isinstance(items, list) or not items:
        raise ConfigError(where, 'must be a non-empty list of criteria')
    out = []
    for i, m in enumerate(items):
        f = f'{where}[{i}]'
        cv.section(m, f, required=('metric',), optional=_CRITERION_KEYS)
        metric = cv.choice(m['metric'], f'{f}.metric', tuple(METRICS))
        unit, kind, needs = METRICS[metric]
        ops = [op for op in OPS if op in m]
        if len(ops) != 1:
            raise ConfigError(f, 'needs exactly one of "le", "gt" or "near" (with "tol")')
        op = ops[0]
        reduce = m.get('reduce')
        if reduce is not None:
            cv.choice(reduce, f'{f}.reduce', ('max',))
            if kind == 'scalar':
                raise ConfigError(f'{f}.reduce', f'metric {metric!r} is already a single number')
        limit = _limit(m[op], f'{f}.{op}', 'scalar' if reduce or kind == 'scalar' else kind)
        tol = None
        if op == 'near':
            if 'tol' not in m:
                raise ConfigError(f'{f}.tol', 'is required with "near"')
            tol = _limit(m['tol'], f'{f}.tol', 'scalar' if reduce or kind == 'scalar' else kind)
        elif 'tol' in m:
            raise ConfigError(f'{f}.tol', 'only goes with "near"')
        params = {}
        for key in ('threshold_deg', 'at'):
            if key == needs:
                if key not in m:
                    raise ConfigError(f'{f}.{key}', f'is required for metric {metric!r}')
                params[key] = cv.number(m[key], f'{f}.{key}', lo=0.0)
            elif key in m:
                raise ConfigError(f'{f}.{key}', f'does not apply to metric {metric!r}')
        window = None
        if 'window' in m:
            if metric == 'tau_at':
                raise ConfigError(f'{f}.window', 'tau_at takes a time "at", not a window')
            w = m['window']
            if not isinstance(w, list) or len(w) != 2:
                raise ConfigError(f'{f}.window', f'must be [t_start, t_end] in s, got {w!r}')
            window = (cv.number(w[0], f'{f}.window[0]', lo=0.0, unit='s'),
                      cv.number(w[1], f'{f}.window[1]', lo=0.0, unit='s'))
            if window[1] <= window[0]:
                raise ConfigError(f'{f}.window', f'must have t_end > t_start, got {w!r}')
        elif metric == 'settle':
            raise ConfigError(f'{f}.window', 'settle needs a window (its start is the time origin)')
        cases = None
        if 'cases' in m:
            cases = m['cases']
            if not isinstance(cases, list) or not cases:
                raise ConfigError(f'{f}.cases', f'must be a list of case names, got {cases!r}')
            for c in cases:
                cv.choice(c, f'{f}.cases', case_names)
            cases = tuple(cases)
        # settle is inf where a joint never settles: compared like a number (it fails <=)
        out.append(Criterion(metric=metric, op=op, limit=limit, tol=tol, window=window, cases=cases,
                             passes_on_failure=cv.flag(m.get('or_diverged', False), f'{f}.or_diverged'),
                             note=str(m.get('note', '')), args=dict(params, reduce=reduce), allow_inf=True,
                             style=STYLE))
    return tuple(out)


def visual_servo_scenario_from_mapping(raw, where='scenario', path=None):
    """Check a scenario mapping (the parsed YAML) and return a :class:`VisualServoScenario`.

    Raises
    ------
    ConfigError
        Naming the offending field, for any missing, unknown or out-of-range entry or a combination that
        cannot work (e.g. quantisation with the ideal measurement).
    """
    cv.section(raw, where, required=_TOP_REQUIRED, optional=_TOP_OPTIONAL)
    if raw['system'] != 'visual_servo':
        raise ConfigError(f'{where}.system', f'must be "visual_servo" for this loader, got {raw["system"]!r}')
    time = cv.choice(raw.get('time', 'discrete'), f'{where}.time', ('discrete', 'continuous'))
    q0 = _angles(raw['q0_deg'], f'{where}.q0_deg')
    base = {k: raw[k] for k in _RUN_KEYS if k in raw}
    items = raw.get('cases') or [{'name': 'nominal'}]
    if not isinstance(items, list):
        raise ConfigError(f'{where}.cases', 'must be a list of cases')
    cases, names = [], []
    for i, m in enumerate(items):
        f = f'{where}.cases[{i}]'
        cv.section(m, f, required=('name',), optional=_RUN_KEYS)
        name = str(m['name'])
        if name in names:
            raise ConfigError(f'{f}.name', f'duplicate case name {name!r}')
        names.append(name)
        merged = cv.merged(base, {k: v for k, v in m.items() if k != 'name'})
        cases.append(_case(name, merged, where if len(items) == 1 and 'cases' not in raw else f, time))
    criteria = _criteria(raw['criteria'], f'{where}.criteria', tuple(names))
    expect = cv.choice(raw['expect'], f'{where}.expect', EXPECT)
    return VisualServoScenario(name=str(raw['name']), description=str(raw.get('description', '')),
                               spec=str(raw.get('spec', '')), expect=expect, time=time, q0=tuple(q0),
                               cases=tuple(cases), criteria=criteria, path=path)


def load_visual_servo_scenario(name):
    """Read ``config/scenarios/<name>.yaml`` (or a path) as a visual-servo scenario.

    Parameters
    ----------
    name : str or pathlib.Path
        One of :data:`SCENARIO_NAMES` or the path of a YAML file.

    Raises
    ------
    ConfigError
        For a missing file, invalid YAML, a name that does not match the file, or any schema error.
    """
    return load_named_scenario(name, visual_servo_scenario_from_mapping)


def run_config(scenario, case=None):
    """The :class:`~robust_control_ros.visual_servo.simulate.RunConfig` of one case (default: the first)."""
    c = case if isinstance(case, VisualServoCase) else scenario.case(case)
    sp = default_system_params()
    arm = sp.arm
    p = c.plant
    # the true arm: link lengths first (they scale the bare arm's parameters), then a payload at the true tip
    true_geometry = sp.geometry.scaled(p['link_scale_l2'], p['link_scale_l3'])
    arm = arm.with_link_scale(p['link_scale_l2'], p['link_scale_l3'])
    if p['payload']:
        arm = arm.with_payload(p['payload'], true_geometry)
    if p['inertia_scale'] != 1.0:
        arm = arm.with_inertia_scale(p['inertia_scale'])
    if p['friction'] is not None:
        arm = arm.with_friction(p['friction'])
    if p['gravity_scale'] != 1.0:
        arm = arm.with_gravity_scale(p['gravity_scale'])
    m = c.measurement
    return RunConfig(duration=c.duration, frame_rate=c.frame_rate, n_sub=c.n_sub, time=scenario.time,
                     q0=np.array(scenario.q0), reference=c.reference, arm=arm, geometry=sp.geometry, camera=sp.camera,
                     plant_camera=sp.camera.rolled(p['camera_roll']) if p['camera_roll'] else sp.camera,
                     markers=sp.markers, gains=c.gains, mode=m['mode'], quant=m['quant'], noise=m['noise'],
                     seed=m['seed'], delay=m['delay'], image=m['image'], on_lost=m['on_lost'],
                     use_elbow=m['use_elbow'], name=f'{scenario.name}/{c.name}',
                     plant_geometry=None if true_geometry is sp.geometry else true_geometry)
