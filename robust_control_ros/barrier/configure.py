"""Build the boom-barrier plant, controller and reference from scenario sections.

The same functions serve the scenario loader (to check a file before anything starts), the nodes
(which receive the sections as flat ROS parameters) and batch mode, so every path builds the
same objects from the same numbers.
"""
import dataclasses
import math
from pathlib import Path

from robust_control_ros import config_values as cv
from robust_control_ros.config_values import flatten, unflatten
from robust_control_ros.barrier.control import CONTROLLER_KINDS, make_controller
from robust_control_ros.barrier.params import BarrierParams
from robust_control_ros.barrier.plant import BarrierPlant
from robust_control_ros.barrier.reference import BarrierReference
from robust_control_ros.errors import ConfigError
from robust_control_ros.resources import config_path

__all__ = ['PLANT_MODES', 'SPEED_SENSORS', 'REFERENCE_KINDS', 'FRESH_DESIGN', 'FEEDFORWARDS',
           'FOLLOWING_ERROR_DEFAULTS', 'CONTROLLER_NODE_KEYS', 'resolve_plant', 'plant_params',
           'FOLLOWING_ERROR_RANGES', 'resolve_controller', 'resolve_reference', 'design_path',
           'load_reference_design', 'resolve_sections', 'build_plant', 'build_controller', 'build_reference',
           'controller_parts', 'NODES', 'BarrierScenario', 'load_detail', 'ros_settings', 'node_parameters',
           'NODE_READERS', 'flatten', 'unflatten']

PLANT_MODES = ('switched', 'paper_avg', 'ideal_avg')
SPEED_SENSORS = ('ideal', 'enc')
REFERENCE_KINDS = ('rest_to_rest', 'design')
#: ``reference.design`` value that asks for a design made for the scenario's parameters at start-up
FRESH_DESIGN = 'fresh'
FEEDFORWARDS = ('inverse_model', 'none')
#: Following-error supervision of an opening (:mod:`robust_control_ros.supervision`): the motor-angle error
#: |θ_m* − θ_m| may exceed the window (rad, 0 = off) for this long (s) before the opening is aborted.  Off by
#: default: over ROS the shipped scenarios open safely with errors from 0.09 rad (S0avg) to 108 rad (S6; S9
#: 97 rad) at the motor, so no one window suits them all; set it for the machine at hand.
FOLLOWING_ERROR_DEFAULTS = {'following_error_window': 0.0, 'following_error_time': 0.1}
#: Controller keys of the node (supervision), not of the control law.
CONTROLLER_NODE_KEYS = ('measurement_timeout',) + tuple(FOLLOWING_ERROR_DEFAULTS)


def resolve_plant(raw, field='plant'):
    """Check the ``plant`` section and return it with typed values (plant (9), Sec. IV-A; driver (13)/(14))."""
    cv.section(raw, field, required=('model', 'mode', 'n_sub', 'mismatch', 'wind', 'restitution', 'sensing',
                                     'command_wait', 'command_timeout'), optional=('params_override',))
    cv.choice(raw['model'], f'{field}.model', ('barrier',))
    mismatch = cv.section(raw['mismatch'], f'{field}.mismatch', required=('J_scale', 'fr_scale'))
    wind = cv.section(raw['wind'], f'{field}.wind', required=('tau_w0', 'tau_w1', 'f_w'))
    sensing = cv.section(raw['sensing'], f'{field}.sensing', required=('speed_meas', 'cpr', 'delay'))
    return {
        'model': 'barrier',
        'mode': cv.choice(raw['mode'], f'{field}.mode', PLANT_MODES),
        'n_sub': cv.integer(raw['n_sub'], f'{field}.n_sub', lo=1, hi=100000),
        'mismatch': {
            'J_scale': cv.number(mismatch['J_scale'], f'{field}.mismatch.J_scale', lo=0.1, hi=10.0),
            'fr_scale': cv.number(mismatch['fr_scale'], f'{field}.mismatch.fr_scale', lo=0.0, hi=10.0),
        },
        'wind': {
            'tau_w0': cv.number(wind['tau_w0'], f'{field}.wind.tau_w0', lo=-1000.0, hi=1000.0, unit='N m'),
            'tau_w1': cv.number(wind['tau_w1'], f'{field}.wind.tau_w1', lo=-1000.0, hi=1000.0, unit='N m'),
            'f_w': cv.number(wind['f_w'], f'{field}.wind.f_w', lo=0.0, hi=50.0, unit='Hz'),
        },
        'restitution': cv.number(raw['restitution'], f'{field}.restitution', lo=0.0, hi=0.3),
        'sensing': {
            'speed_meas': cv.choice(sensing['speed_meas'], f'{field}.sensing.speed_meas', SPEED_SENSORS),
            'cpr': cv.integer(sensing['cpr'], f'{field}.sensing.cpr', lo=0, hi=10**7),
            'delay': cv.integer(sensing['delay'], f'{field}.sensing.delay', lo=0, hi=1),
        },
        'command_wait': cv.number(raw['command_wait'], f'{field}.command_wait', lo=0.0, hi=0.01, unit='s'),
        'command_timeout': cv.number(raw['command_timeout'], f'{field}.command_timeout', lo=0.005, hi=10.0,
                                     unit='s'),
        'params_override': _params_override(raw.get('params_override', {}), f'{field}.params_override'),
    }


def _params_override(raw, field):
    """Plant-only parameter changes (e.g. ``n_br: 2``, scenario S7): known names, numbers, checked on use."""
    names = [f.name for f in dataclasses.fields(BarrierParams)]
    cv.section(raw, field, optional=names)
    return {name: (cv.integer(value, f'{field}.{name}') if name == 'n_br' else cv.number(value, f'{field}.{name}'))
            for name, value in raw.items()}


def plant_params(params, plant):
    """The true plant's parameters: the model with the plant-only overrides, then the mismatch (J_scale, fr_scale)."""
    override = plant.get('params_override') or {}
    if override:
        params = BarrierParams.from_mapping(dict(params.to_mapping(), **override), where='plant.params_override')
    return params.with_mismatch(**plant['mismatch'])


#: Accepted following-error settings, ``key -> (lo, hi, unit)``: what the supervisor
#: (:class:`robust_control_ros.supervision.FollowingErrorWindow`) takes, a non-negative window of the motor-angle
#: error (0 = off; the shipped openings reach 108 rad) and a non-negative time beyond it (0 = at once) that ends
#: well within an opening.
FOLLOWING_ERROR_RANGES = {'following_error_window': (0.0, 1e4, 'rad'), 'following_error_time': (0.0, 10.0, 's')}


def _following_error(key, value, field):
    lo, hi, unit = FOLLOWING_ERROR_RANGES[key]
    return cv.number(value, f'{field}.{key}', lo=lo, hi=hi, unit=unit)


def resolve_controller(raw, params, design=None, field='controller', skip_design_point=False):
    """Check the ``controller`` section (gains via the controller's own validation).

    With ``design_point: {alpha_decay, theta_sector}`` instead of ``k_p``/``k_d``, the gains are those
    of that (α, ϑ) point of the scenario's design artifact (``reference.kind: design``).
    """
    if not isinstance(raw, dict):
        raise ConfigError(field, f'must be a mapping, got {type(raw).__name__}')
    if 'measurement_timeout' not in raw:
        raise ConfigError(f'{field}.measurement_timeout', 'is required but missing')
    resolved = {}
    for key, value in raw.items():
        if key in ('kind', 'bias_correction'):
            resolved[key] = value
        elif key == 'design_point':
            point = cv.section(value, f'{field}.design_point', required=('alpha_decay', 'theta_sector'))
            resolved[key] = {'alpha_decay': cv.number(point['alpha_decay'], f'{field}.design_point.alpha_decay',
                                                      lo=0.0, unit='1/s'),
                             'theta_sector': cv.number(point['theta_sector'], f'{field}.design_point.theta_sector',
                                                       lo=0.0, hi=math.pi / 2, lo_open=True, unit='rad')}
        elif key == 'measurement_timeout':
            resolved[key] = cv.number(value, f'{field}.measurement_timeout', lo=0.005, hi=10.0, unit='s')
        elif key in FOLLOWING_ERROR_DEFAULTS:
            resolved[key] = _following_error(key, value, field)
        else:
            resolved[key] = cv.number(value, f'{field}.{key}')
    for key, value in FOLLOWING_ERROR_DEFAULTS.items():
        if key not in resolved:                  # the defaults are checked too: they become node parameters
            resolved[key] = _following_error(key, value, field)
    if not (skip_design_point and 'design_point' in resolved):
        build_controller(params, resolved, design, field=field)
    return resolved


def resolve_reference(raw, params, duration, base_dir=None, field='reference'):
    """Check the ``reference`` section by building the reference once; return ``(section, design)``.

    ``kind: rest_to_rest`` needs ``t_move``, ``theta_target``, ``feedforward``; ``kind: design`` needs
    ``design``: a design directory (absolute, or relative to the scenario file's directory or to
    ``config/``) or ``fresh`` (designed for the scenario's parameters when the run starts).
    """
    if not isinstance(raw, dict) or 'kind' not in raw:
        raise ConfigError(f'{field}.kind', 'is required but missing')
    kind = cv.choice(raw['kind'], f'{field}.kind', REFERENCE_KINDS)
    if kind == 'design':
        cv.section(raw, field, required=('kind', 'design'))
        resolved = {'kind': kind, 'design': design_path(raw['design'], base_dir, f'{field}.design')}
        design = load_reference_design(params, resolved, f'{field}.design')
        return resolved, design
    cv.section(raw, field, required=('kind', 't_move', 'theta_target', 'feedforward'))
    resolved = {
        'kind': kind,
        't_move': cv.number(raw['t_move'], f'{field}.t_move', lo=0.1, hi=600.0, unit='s'),
        'theta_target': cv.number(raw['theta_target'], f'{field}.theta_target', lo=0.0, hi=params.theta_f,
                                  lo_open=True, unit='rad'),
        'feedforward': cv.choice(raw['feedforward'], f'{field}.feedforward', FEEDFORWARDS),
    }
    build_reference(params, resolved, duration)
    return resolved, None


def design_path(value, base_dir, field):
    """Absolute path of a design directory named in a scenario, or ``'fresh'``."""
    if not isinstance(value, str) or not value:
        raise ConfigError(field, f'must be a design directory or "{FRESH_DESIGN}", got {value!r}')
    if value == FRESH_DESIGN:
        return value
    candidate = Path(value)
    if candidate.is_absolute():
        return str(candidate)
    for root in ([Path(base_dir)] if base_dir else []) + [config_path()]:
        if (root / candidate).exists():
            return str((root / candidate).resolve())
    raise ConfigError(field, f'no design directory {value!r} (looked next to the scenario and in {config_path()}); '
                             f'make one with `robust-control design barrier --out DIR`')


def load_reference_design(params, reference, field='reference.design'):
    """The design artifact of a resolved ``reference`` section, checked against ``params`` (None if fresh)."""
    from robust_control_ros.barrier.design import check_design_params, load_design
    if reference.get('kind') != 'design' or reference['design'] == FRESH_DESIGN:
        return None
    design = load_design(reference['design'], where=field)
    check_design_params(design, params, where=field)
    return design


def resolve_sections(raw, duration, base_dir=None):
    """Resolve the ``params``, ``plant``, ``controller`` and ``reference`` sections of a scenario."""
    params = BarrierParams.from_mapping(raw['params'], where='params')
    plant = resolve_plant(raw['plant'])
    build_plant(params, plant, backend='python')
    reference, design = resolve_reference(raw['reference'], params, duration, base_dir)
    fresh = reference.get('design') == FRESH_DESIGN
    return {
        'params': params.to_mapping(),
        'plant': plant,
        'controller': resolve_controller(raw['controller'], params, design, skip_design_point=fresh),
        'reference': reference,
    }


def build_plant(params, plant, backend='numba'):
    """The simulated barrier of a resolved ``plant`` section, with overrides and mismatch on the plant only."""
    true_params = plant_params(params, plant)
    wind = plant['wind']
    sensing = plant['sensing']
    return BarrierPlant(true_params, mode=plant['mode'], n_sub=plant['n_sub'],
                        wind=(wind['tau_w0'], wind['tau_w1'], wind['f_w']),
                        restitution=plant['restitution'], speed_meas=sensing['speed_meas'],
                        cpr=sensing['cpr'] or None, delay=sensing['delay'], backend=backend)


def build_controller(params, controller, design=None, field='controller'):
    """The control law of a resolved ``controller`` section (gains of a design point from ``design``)."""
    law = {key: value for key, value in controller.items() if key not in CONTROLLER_NODE_KEYS}
    point = law.pop('design_point', None)
    if point is not None:
        if design is None:
            raise ConfigError(f'{field}.design_point', 'takes its gains from a design: needs reference.kind: design')
        if 'k_p' in law or 'k_d' in law:
            raise ConfigError(f'{field}.design_point', 'give either design_point or k_p/k_d, not both')
        law['k_p'], law['k_d'] = design.gains_for(point['alpha_decay'], point['theta_sector'],
                                                  where=f'{field}.design_point')
    return make_controller(params, law, where=field)


def build_reference(params, reference, duration, design=None):
    """The reference of a resolved ``reference`` section, sampled on the period grid over ``duration``."""
    if reference['kind'] == 'design':
        if design is None:
            raise ConfigError('reference.design', 'the design artifact is not loaded')
        return design.reference
    return BarrierReference.rest_to_rest(params, t_move=reference['t_move'], duration=duration,
                                         theta_target=reference['theta_target'],
                                         feedforward=reference['feedforward'])


def controller_parts(params, sections, duration, design=None):
    """``(law, reference, design)`` of resolved scenario sections — what a controller runs.

    ``design`` overrides the artifact named by the reference section (used for a fresh design).
    """
    design = design or load_reference_design(params, sections['reference'])
    reference = build_reference(params, sections['reference'], duration, design)
    law = build_controller(params, sections['controller'], design)
    return law, reference, design


# -- the scenario file (the Configure contract of robust_control_ros.systems) ------------------------------------
#: Executables of a separate run, in start order.
NODES = ('plant_simulator', 'barrier_controller')
_TOP_REQUIRED = ('name', 'system', 'namespace', 'duration', 'params', 'plant', 'controller', 'reference')
_TOP_OPTIONAL = ('description', 'extends', 'ros')


@dataclasses.dataclass(frozen=True)
class BarrierScenario:
    """A checked barrier scenario file.

    Attributes
    ----------
    name, description, namespace : str
    duration : float
        Plant time recorded after the start request, s.
    sections : dict
        ``params``, ``plant``, ``controller``, ``reference``, every value resolved (:func:`resolve_sections`).
    cases : tuple
        Empty: a barrier scenario is one run (its plant errors are in ``plant.mismatch``).
    """

    name: str
    description: str
    namespace: str
    duration: float
    sections: dict
    cases: tuple = ()


def load_detail(raw, where, path):
    """Check a barrier scenario file (``extends`` already merged) and resolve its sections.

    The fields are named as in the file, from its top (``controller.k_p``), whatever ``where`` says: a barrier
    file has one schema, the paper's (Sec. IV).  ``path`` (or None) locates design directories named relative to
    the file.
    """
    cv.section(raw, '', required=_TOP_REQUIRED, optional=_TOP_OPTIONAL)
    name = raw['name']
    if not isinstance(name, str) or not name:
        raise ConfigError('name', f'must be a non-empty string, got {name!r}')
    namespace = raw['namespace']
    if not (isinstance(namespace, str) and namespace.startswith('/') and len(namespace) > 1):
        raise ConfigError('namespace', f'must be an absolute ROS namespace such as "/barrier", got {namespace!r}')
    duration = cv.number(raw['duration'], 'duration', lo=0.0, hi=3600.0, lo_open=True, unit='s')
    sections = resolve_sections(raw, duration, base_dir=Path(path).parent if path is not None else None)
    return BarrierScenario(name=name, description=str(raw.get('description', '')), namespace=namespace,
                           duration=duration, sections=sections)


def ros_settings(section, detail, where='ros'):
    """The checked ``ros:`` section: ``execution`` (``separate`` or ``composed``), and the file's namespace."""
    from robust_control_ros.lockstep import EXECUTIONS
    section = cv.section(section or {}, 'ros', optional=('execution',))
    return {'namespace': detail.namespace,
            'execution': cv.choice(section.get('execution', 'separate'), 'ros.execution', EXECUTIONS)}


def node_parameters(detail, ros=None):
    """ROS parameters of the barrier nodes: ``{node: {dotted name: value}}``."""
    sections = detail.sections
    return {
        'plant_simulator': flatten({'params': sections['params'], 'plant': sections['plant']}),
        'barrier_controller': flatten({'params': sections['params'],
                                       'controller': dict(FOLLOWING_ERROR_DEFAULTS, **sections['controller']),
                                       'reference': dict(sections['reference'], duration=detail.duration)}),
    }


def _read_plant_node(sections):
    params = BarrierParams.from_mapping(sections['params'], where='params')
    plant_params(params, resolve_plant(sections['plant']))


def _read_controller_node(sections):
    params = BarrierParams.from_mapping(sections['params'], where='params')
    reference = dict(sections['reference'])
    duration = cv.number(reference.pop('duration', None), 'reference.duration', lo=0.0, hi=3600.0, lo_open=True,
                         unit='s')
    if cv.choice(reference.get('kind'), 'reference.kind', REFERENCE_KINDS) == 'design':
        cv.section(reference, 'reference', required=('kind', 'design'))   # the node loads and checks the design
    else:
        resolve_reference(reference, params, duration)
    controller = sections['controller']
    cv.choice(controller.get('kind'), 'controller.kind', CONTROLLER_KINDS)
    resolve_controller(controller, params, skip_design_point=True)


#: Node -> the reader of its nested parameter sections (a node started with a complete parameter file is checked
#: by it alone, without the scenario file: :mod:`robust_control_ros.ros.scenario_params`); a scenario file is
#: checked by :func:`load_detail`.
NODE_READERS = {'plant_simulator': _read_plant_node, 'barrier_controller': _read_controller_node}
