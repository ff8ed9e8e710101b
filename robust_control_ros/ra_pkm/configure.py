"""From an RA-PKM scenario file to the parameters of its ROS nodes, and from node parameters back to core objects.

A scenario (``config/scenarios/ra_pkm_*.yaml``, schema in :mod:`robust_control_ros.ra_pkm.scenarios`) runs over
ROS 2 at its controller rate (1 kHz) in lock-step (:mod:`robust_control_ros.lockstep`); its optional ``ros:``
section has the common lock-step keys (``namespace`` default ``/ra_pkm``, ``case``, ``command_wait``,
timeouts) and the controller's following-error window (``following_error_window``, m of EE position error, 0 =
off; ``following_error_time``, s).  The plant simulator gets the mechanism (the plant's, with the case's base-geometry error), the
encoder options and the initial EE position; the controller gets the model, the complete controller settings of
the case (``config/ra_pkm/controller.yaml`` merged with the scenario's overrides) and the EE reference.
"""
import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError
from robust_control_ros.lockstep import lockstep_settings
from robust_control_ros.ra_pkm.controller_config import controller_config_from_mapping, default_controller_mapping
from robust_control_ros.ra_pkm.controllers import RaPkmController
from robust_control_ros.ra_pkm.params import load_mechanism_params
from robust_control_ros.ra_pkm.plant import RaPkmPlant
from robust_control_ros.ra_pkm.scenarios import MODEL_VARIANTS
from robust_control_ros.ra_pkm.simulate import reference_of

__all__ = ['NODES', 'NO_VARIANT', 'PLANT_MODEL', 'DEFAULT_DRIVE_LIMIT', 'FOLLOWING_ERROR_DEFAULTS',
           'FOLLOWING_ERROR_LIMITS', 'load_detail', 'ros_settings', 'controller_mapping', 'node_sections',
           'node_parameters', 'check_node_sections', 'NODE_READERS', 'model_variant', 'mechanism', 'resolve_plant',
           'build_plant', 'resolve_controller', 'build_controller', 'resolve_watchdog', 'resolve_reference']

NODES = ('plant_simulator', 'ra_pkm_controller')
#: ``model.variant`` value meaning "the file's mechanism as it is".
NO_VARIANT = 'none'
#: ``plant.model`` of the plant simulator: its RA-PKM model (robust_control_ros.systems, ``plant_models``).
PLANT_MODEL = 'ra_pkm'
#: Largest torque the simulated drives accept, N·m; a command beyond it is rejected (zero torque).
DEFAULT_DRIVE_LIMIT = 1.0e4
#: Following-error supervision of the controller (:mod:`robust_control_ros.supervision`): the EE position error
#: may exceed the window (m, 0 = off) for this long (s) before the run is aborted to zero torque.  The shipped
#: tracking runs stay below 1.2 mm (S5) and the largest designed error is S8's 50 mm setpoint step, so 0.1 m
#: trips only on motion that has left the plan (foreign torques, a blocked or runaway arm).
FOLLOWING_ERROR_DEFAULTS = {'following_error_window': 0.1, 'following_error_time': 0.05}
#: Upper bounds of those two settings (m, s).
FOLLOWING_ERROR_LIMITS = {'window': 1.0, 'time': 10.0}


def load_detail(raw, where, path):
    """The checked :class:`~robust_control_ros.ra_pkm.scenarios.RaPkmScenario` of a parsed file."""
    from robust_control_ros.ra_pkm.scenarios import ra_pkm_scenario_from_mapping
    return ra_pkm_scenario_from_mapping(raw, where=where, path=path)


def ros_settings(raw, scenario, where='ros'):
    """The checked ``ros:`` section (lock-step keys, defaults filled in); the period is the controller's Ts."""
    case = scenario.case((raw or {}).get('case')) if isinstance(raw, dict) and 'case' in raw else scenario.cases[0]
    period = controller_config_from_mapping(controller_mapping(case)).Ts
    out, raw = lockstep_settings(raw, scenario, where, namespace='/ra_pkm', period=period,
                                 extra_keys=tuple(FOLLOWING_ERROR_DEFAULTS))
    out['following_error_window'] = cv.number(raw.get('following_error_window',
                                                      FOLLOWING_ERROR_DEFAULTS['following_error_window']),
                                              f'{where}.following_error_window', lo=0.0,
                                              hi=FOLLOWING_ERROR_LIMITS['window'], unit='m')
    out['following_error_time'] = cv.number(raw.get('following_error_time',
                                                    FOLLOWING_ERROR_DEFAULTS['following_error_time']),
                                            f'{where}.following_error_time', lo=0.0,
                                            hi=FOLLOWING_ERROR_LIMITS['time'], unit='s')
    return dict(out, tau=period)


def controller_mapping(case):
    """The complete ``controller:`` mapping of a case: the defaults file merged with the case's overrides."""
    return cv.merged(default_controller_mapping(), case.controller)


def node_sections(scenario, ros):
    """Nested parameter sections of both nodes for the case ``ros['case']``."""
    case = scenario.case(ros['case'])
    variant = scenario.model_variant or NO_VARIANT
    pl = case.plant
    base = pl['base_offsets'] if pl['base_offsets'] is not None else ((0.0, 0.0),) * 3
    reference = dict(scenario.reference)
    if 'x' in reference:
        reference['x'] = [float(v) for v in reference['x']]
    x0 = reference_of(scenario.reference)(0.0)[:2] if scenario.initial is None else scenario.initial
    controller = controller_mapping(case)
    plant = {'model': PLANT_MODEL, 'Ts': float(controller['Ts']), 'n_sub': int(pl['n_sub']),
             'offset': [float(v) for v in pl['offset']], 'quantization': float(pl['quantization']),
             'base_offsets': [float(v) for pair in base for v in pair], 'x0': [float(v) for v in x0],
             'drive_limit': DEFAULT_DRIVE_LIMIT, 'command_wait': ros['command_wait'],
             'command_timeout': ros['command_timeout']}
    return {'plant_simulator': {'model': {'variant': variant}, 'plant': plant},
            'ra_pkm_controller': {'model': {'variant': variant}, 'controller': _ros_values(controller),
                                  'reference': reference,
                                  'watchdog': {'measurement_timeout': ros['measurement_timeout'],
                                               'following_error_window': ros['following_error_window'],
                                               'following_error_time': ros['following_error_time']}}}


def _ros_values(mapping):
    """A mapping with every value a ROS parameter can hold (tuples to lists, numbers as floats)."""
    out = {}
    for key, value in mapping.items():
        if isinstance(value, dict):
            out[key] = _ros_values(value)
        elif isinstance(value, (list, tuple)):
            out[key] = [v if isinstance(v, (int, bool)) and key == 'minimal_pair' else float(v) for v in value]
        elif isinstance(value, (int, float)) and not isinstance(value, bool) and key not in ('iterations',):
            out[key] = float(value)
        else:
            out[key] = value
    return out


def node_parameters(scenario, ros):
    """Flat ROS parameters ``{node: {dotted name: value}}`` of :func:`node_sections`, each node's sections read as
    the node reads them (:data:`NODE_READERS`)."""
    return cv.checked_node_parameters(node_sections(scenario, ros), NODE_READERS)


def check_node_sections(sections):
    """Read every node's sections with :data:`NODE_READERS`, as the nodes read their parameters.

    A scenario whose nodes would refuse their parameters fails here, naming the parameter, and the ranges, units and
    choices of those readers are what :func:`~robust_control_ros.config_values.recorded_constraints` records under
    the parameter names (the nodes' ROS parameter descriptors).
    """
    cv.checked_node_parameters(sections, NODE_READERS)


def _read_plant_node(sections):
    model_variant(sections['model'])
    resolve_plant(sections['plant'])


def _read_controller_node(sections):
    model_variant(sections['model'])
    resolve_controller(sections['controller'])
    resolve_reference(sections['reference'])
    resolve_watchdog(sections['watchdog'])


#: Node -> the reader of its nested parameter sections (a node started with a complete parameter file is checked
#: by it alone, without the scenario file: :mod:`robust_control_ros.ros.scenario_params`).
NODE_READERS = {'plant_simulator': _read_plant_node, 'ra_pkm_controller': _read_controller_node}


# -- node parameters -> core objects -----------------------------------------------------------------------------

def model_variant(model):
    """The checked ``variant`` of a node's ``model`` section: :data:`NO_VARIANT` or a variant of the parameter file."""
    return cv.choice(model['variant'], 'model.variant', (NO_VARIANT,) + MODEL_VARIANTS)


def mechanism(model):
    """The mechanism parameters of a node's ``model`` section (``variant``)."""
    variant = model_variant(model)
    return load_mechanism_params(variant=None if variant == NO_VARIANT else variant)


def resolve_plant(plant):
    """Checked plant section of the plant simulator."""
    where = 'plant'
    cv.choice(plant.get('model', PLANT_MODEL), f'{where}.model', (PLANT_MODEL,))
    out = {'Ts': cv.number(plant['Ts'], f'{where}.Ts', lo=1e-5, hi=0.1, unit='s'),
           'n_sub': cv.integer(plant['n_sub'], f'{where}.n_sub', lo=1, hi=1000),
           'quantization': cv.number(plant['quantization'], f'{where}.quantization', lo=0.0, hi=0.1, unit='rad'),
           'drive_limit': cv.number(plant['drive_limit'], f'{where}.drive_limit', lo=0.0, lo_open=True, hi=1e6,
                                    unit='N m'),
           'command_timeout': cv.number(plant['command_timeout'], f'{where}.command_timeout', lo=0.0, lo_open=True,
                                        hi=10.0, unit='s'),
           'command_wait': cv.number(plant['command_wait'], f'{where}.command_wait', lo=0.0, hi=1.0, unit='s')}
    for key, size, unit in (('offset', 3, 'rad'), ('base_offsets', 6, 'm'), ('x0', 2, 'm')):
        value = plant[key]
        if not isinstance(value, (list, tuple)) or len(value) != size:
            raise ConfigError(f'{where}.{key}', f'must be {size} numbers ({unit}), got {value!r}')
        out[key] = tuple(cv.number(v, f'{where}.{key}[{i}]', unit=unit) for i, v in enumerate(value))
    return out


def build_plant(model, plant):
    """:class:`RaPkmPlant` of the plant simulator (the model's mechanism with the base-geometry error)."""
    params = mechanism(model)
    base = np.reshape(plant['base_offsets'], (3, 2))
    if np.any(base != 0.0):
        params = params.with_base_offsets(tuple(map(tuple, base)))
    return RaPkmPlant(params, plant['x0'], n_sub=plant['n_sub'], offset=plant['offset'],
                      quantization=plant['quantization'])


def resolve_controller(controller):
    """:class:`~robust_control_ros.ra_pkm.controller_config.ControllerConfig` of a node's controller section."""
    mapping = dict(controller)
    if isinstance(mapping.get('minimal_pair'), (list, tuple)):
        mapping['minimal_pair'] = [int(v) for v in mapping['minimal_pair']]
    return controller_config_from_mapping(mapping, 'controller')


def build_controller(model, config):
    """The controller object (the model's mechanism, the given settings)."""
    return RaPkmController(mechanism(model), config)


def resolve_watchdog(watchdog):
    """Checked ``watchdog`` section of the controller: measurement timeout (s), following-error window (m, 0 = off)
    and time (s)."""
    where = 'watchdog'
    return {'measurement_timeout': cv.number(watchdog['measurement_timeout'], f'{where}.measurement_timeout', lo=0.0,
                                             lo_open=True, hi=10.0, unit='s'),
            'following_error_window': cv.number(watchdog['following_error_window'],
                                                f'{where}.following_error_window', lo=0.0,
                                                hi=FOLLOWING_ERROR_LIMITS['window'], unit='m'),
            'following_error_time': cv.number(watchdog['following_error_time'], f'{where}.following_error_time',
                                              lo=0.0, hi=FOLLOWING_ERROR_LIMITS['time'], unit='s')}


def resolve_reference(reference):
    """The reference object of a node's reference section (checked like a scenario's)."""
    from robust_control_ros.ra_pkm.scenarios import _reference
    raw = {k: (list(v) if k == 'x' else v) for k, v in reference.items()}
    return reference_of(_reference(raw, 'reference'))
