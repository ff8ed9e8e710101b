"""From an identification scenario to the parameters of its ROS nodes, and from node parameters back to objects.

An identification run (``config/scenarios/identification_*.yaml``, schema in
:mod:`robust_control_ros.identification.scenarios`) has three nodes:

* ``plant_simulator`` — the barrier's gear-motor on the identification rig (model ``dc_rig``,
  :mod:`robust_control_ros.ros.plants.identification`, the :class:`~robust_control_ros.estimation.rig.RigPlant` at the
  rig's 2 kHz), or the package's PMSM (model ``pmsm``) for the d-axis injection run;
* ``excitation_source`` — answers each measurement with the next command of the experiment's schedule, in
  lock-step (voltage steps / staircase, or the dq current loops with the injected i_d*);
* ``parameter_estimator`` — the online estimate, recorded with everything else.

The ``ros:`` section has the lock-step keys of :mod:`robust_control_ros.lockstep` (namespace default
``/identification``).  Node parameters are flat dotted names; :func:`rig_plant`, :func:`excitation_settings`
turn them back into the core objects, so the nodes and a batch run share one construction.  :func:`node_parameters`
reads every node's sections with the nodes' readers (:func:`check_node_sections`), so a scenario whose nodes would
refuse their parameters fails at load, and the ranges, units and choices of those readers become the nodes' ROS
parameter descriptors (:func:`robust_control_ros.config_values.recorded_constraints`).
"""
from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError
from robust_control_ros.lockstep import KEYS as LOCKSTEP_KEYS, lockstep_settings

__all__ = ['NODES', 'ROS_KEYS', 'DEFAULT_VOLTAGE_LIMIT', 'PMSM_VOLTAGE_LIMIT', 'PMSM_SUBSTEP', 'PUBLISH_PERIOD',
           'PLANT_MODELS', 'EXCITATION_KINDS', 'ESTIMATOR_RANGES', 'NOISE_UNITS', 'load_detail', 'ros_settings',
           'node_sections', 'node_parameters', 'check_node_sections', 'NODE_READERS', 'resolve_rig', 'rig_plant',
           'excitation_settings', 'resolve_estimator']

#: Nodes of an identification scenario, in start order.
NODES = ('plant_simulator', 'excitation_source', 'parameter_estimator')
ROS_KEYS = LOCKSTEP_KEYS
#: Largest rig voltage accepted (a lab supply), V; beyond it the command is refused (0 V applied).
DEFAULT_VOLTAGE_LIMIT = 100.0
#: PMSM inverter limit for the injection run, V.
PMSM_VOLTAGE_LIMIT = 1000.0
#: PMSM plant RK4 sub-step of the injection run, s (the chapter's 31.25 µs).
PMSM_SUBSTEP = 31.25e-6
#: estimates and diagnostics of the online node, wall-clock period, s
PUBLISH_PERIOD = 0.05
#: ``plant.model`` of the plant simulator: the identification rig, or the package's PMSM (d-axis injection).
PLANT_MODELS = ('dc_rig', 'pmsm')
#: ``excitation.kind`` of the excitation source, per experiment (identification/scenarios.py ``EXCITATION_KIND``).
EXCITATION_KINDS = ('random_steps', 'staircase', 'd_injection')
#: Ranges of the online estimator's settings, ``key -> (lo, hi, unit)``: those the parameter_estimator node declares
#: (robust_control_ros/nodes/parameter_estimator.py); ``pole_pairs`` is an integer.
ESTIMATOR_RANGES = {'sample_time': (1e-6, 10.0, 's'), 'pole_pairs': (1, 50, ''), 'publish_period': (1e-3, 10.0, 's')}
#: Units of the rig's measurement noise σ (white Gaussian, robust_control_ros/estimation/rig.py).
NOISE_UNITS = {'current': 'A', 'voltage': 'V', 'speed': 'rad/s'}


def load_detail(raw, where, path):
    """The checked :class:`~robust_control_ros.identification.scenarios.IdentificationScenario`."""
    from robust_control_ros.identification.scenarios import identification_scenario_from_mapping
    return identification_scenario_from_mapping(raw, where=where, path=path)


def ros_settings(raw, scenario, where='ros'):
    """The checked ``ros:`` section (lock-step keys, defaults filled in)."""
    out, _ = lockstep_settings(raw, scenario, where, namespace='/identification', period=scenario.sample_time)
    return out


def node_sections(scenario, ros):
    """Nested parameter sections of the three nodes: ``{'plant_simulator': {...}, ...}``."""
    if scenario.barrier:
        rig = scenario.rig
        plant = {'params': dict(scenario.machine['params']),
                 'plant': {'model': 'dc_rig', 'setup': rig['setup'], 'rig_model': rig['model'],
                           'sample_time': rig['sample_time'], 'delay': rig['delay'], 'noise': dict(rig['noise']),
                           'seed': rig['seed'], 'voltage_limit': DEFAULT_VOLTAGE_LIMIT,
                           'command_wait': ros['command_wait'], 'command_timeout': ros['command_timeout']}}
        excitation = {'excitation': dict(scenario.excitation, sample_time=scenario.sample_time,
                                         measurement_timeout=ros['measurement_timeout'])}
        pole_pairs = 1
    else:
        ex = scenario.excitation
        tau = ex['tau']
        n_sub = max(1, int(round(tau / PMSM_SUBSTEP)))
        load = {'kind': 'step', 'T_L': ex['load_torque'], 't_on': 0.0, 't_off': 1.0e6, 't_r': 0.0}
        plant = {'params': dict(scenario.machine['params']),
                 'plant': {'model': 'pmsm', 'tau': tau, 'n_sub': n_sub, 'x0': [0.0, 0.0, 0.0, 0.0],
                           'delta': {'R': 0.0, 'Ld': 0.0, 'Lq': 0.0, 'B': 0.0}, 'load': load, 'theta_noise': 0.0,
                           'voltage_limit': PMSM_VOLTAGE_LIMIT, 'command_wait': ros['command_wait'],
                           'command_timeout': ros['command_timeout']}}
        from robust_control_ros.pmsm.params import default_motor_params
        nominal = default_motor_params(scenario.machine['variant']).to_mapping()
        excitation = {'excitation': dict(ex, sample_time=tau, measurement_timeout=ros['measurement_timeout']),
                      'motor': nominal}
        pole_pairs = int(nominal['P'])
    estimator = {'estimator': {'plant_model': scenario.estimator['plant_model'],
                               'sample_time': scenario.sample_time, 'config': scenario.estimator['config'],
                               'pole_pairs': pole_pairs, 'publish_period': PUBLISH_PERIOD}}
    return {'plant_simulator': plant, 'excitation_source': excitation, 'parameter_estimator': estimator}


def node_parameters(scenario, ros):
    """Flat ROS parameters ``{node: {dotted name: value}}`` of :func:`node_sections`, each node's sections read as
    the node reads them (:data:`NODE_READERS`)."""
    return cv.checked_node_parameters(node_sections(scenario, ros), NODE_READERS)


def check_node_sections(sections):
    """Read every node's sections with :data:`NODE_READERS`, as the nodes read their parameters.

    The plant simulator's ``plant.model`` picks the reader of its ``params`` and ``plant`` sections (the rig's, or
    the PMSM's of :mod:`robust_control_ros.pmsm.configure`); the excitation source's ``excitation`` (and for the
    d-axis injection its ``motor``) and the estimator's ``estimator`` section follow.

    Raises
    ------
    ConfigError
        Naming the parameter a node would refuse.
    """
    cv.checked_node_parameters(sections, NODE_READERS)


def _read_plant_node(plant):
    model = cv.choice(plant['plant'].get('model'), 'plant.model', PLANT_MODELS)
    if model == 'dc_rig':
        from robust_control_ros.barrier.params import BarrierParams
        BarrierParams.from_mapping(plant['params'], where='params')
        resolve_rig(plant['plant'])
    else:
        from robust_control_ros.pmsm import configure as pmsm_configure
        pmsm_configure.NODE_READERS['plant_simulator'](plant)


def _read_source_node(source):
    if excitation_settings(source['excitation'])['kind'] == 'd_injection':
        from robust_control_ros.pmsm.params import MotorParams
        MotorParams.from_mapping(source['motor'], where='motor')


def _read_estimator_node(estimator):
    resolve_estimator(estimator['estimator'])


#: Node -> the reader of its nested parameter sections (a node started with a complete parameter file is checked
#: by it alone, without the scenario file: :mod:`robust_control_ros.ros.scenario_params`).
NODE_READERS = {'plant_simulator': _read_plant_node, 'excitation_source': _read_source_node,
                'parameter_estimator': _read_estimator_node}


# -- node parameters -> core objects -----------------------------------------------------------------------------

def resolve_rig(plant):
    """Checked ``plant`` section of the ``dc_rig`` model (units in :func:`node_sections`)."""
    where = 'plant'
    cv.choice(plant.get('model', 'dc_rig'), f'{where}.model', ('dc_rig',))
    Ts = cv.number(plant['sample_time'], f'{where}.sample_time', lo=1e-5, hi=0.1, unit='s')
    noise = plant.get('noise', {})
    return {'setup': cv.choice(plant['setup'], f'{where}.setup', ('locked', 'free')),
            'rig_model': cv.choice(plant['rig_model'], f'{where}.rig_model', ('full', 'first_order')),
            'sample_time': Ts,
            'delay': cv.number(plant['delay'], f'{where}.delay', lo=0.0, hi=Ts, hi_open=True, unit='s'),
            'noise': {k: cv.number(noise.get(k, 0.0), f'{where}.noise.{k}', lo=0.0, hi=100.0, unit=unit)
                      for k, unit in NOISE_UNITS.items()},
            'seed': cv.integer(plant['seed'], f'{where}.seed', lo=0, hi=2 ** 31 - 1),
            'voltage_limit': cv.number(plant['voltage_limit'], f'{where}.voltage_limit', lo=0.0, lo_open=True,
                                       hi=1e4, unit='V'),
            'command_wait': cv.number(plant['command_wait'], f'{where}.command_wait', lo=0.0, hi=1.0, unit='s'),
            'command_timeout': cv.number(plant['command_timeout'], f'{where}.command_timeout', lo=0.0,
                                         lo_open=True, hi=10.0, unit='s')}


def rig_plant(params, config):
    """:class:`~robust_control_ros.estimation.rig.RigPlant` of the ``dc_rig`` model: the barrier's gear-motor
    (``params`` a barrier parameter mapping) on the rig of ``config`` (:func:`resolve_rig`)."""
    from robust_control_ros.barrier.params import BarrierParams
    from robust_control_ros.estimation.rig import RigMotor, RigPlant
    motor = RigMotor.from_barrier(BarrierParams.from_mapping(params, where='params'))
    return RigPlant(motor, config['sample_time'], setup=config['setup'], model=config['rig_model'],
                    delay=config['delay'], noise={k: v for k, v in config['noise'].items() if v},
                    seed=config['seed'])


def excitation_settings(excitation):
    """Checked ``excitation`` section of the excitation source (the scenario's, with ``sample_time``)."""
    from robust_control_ros.identification.scenarios import _excitation
    from robust_control_ros.identification.scenarios import EXCITATION_KIND
    kind = cv.choice(excitation.get('kind'), 'excitation.kind', EXCITATION_KINDS)
    experiment = {k: e for e, k in EXCITATION_KIND.items()}[kind]
    extra = ('sample_time', 'measurement_timeout')
    out = _excitation({k: v for k, v in excitation.items() if k not in extra}, 'excitation', experiment)
    out['sample_time'] = cv.number(excitation['sample_time'], 'excitation.sample_time', lo=1e-5, hi=0.1, unit='s')
    out['measurement_timeout'] = cv.number(excitation['measurement_timeout'], 'excitation.measurement_timeout',
                                           lo=0.0, lo_open=True, hi=10.0, unit='s')
    return out


def resolve_estimator(estimator):
    """Checked ``estimator`` section of the parameter estimator: ``plant_model`` (one of
    :data:`robust_control_ros.estimation.config.PLANT_MODELS`), ``sample_time`` (s), ``config`` (a file or ''),
    ``pole_pairs`` and ``publish_period`` (s), in the ranges of :data:`ESTIMATOR_RANGES`."""
    from robust_control_ros.estimation.config import PLANT_MODELS as ESTIMATOR_MODELS
    w = 'estimator'
    cv.section(estimator, w, required=('plant_model', 'sample_time', 'config', 'pole_pairs', 'publish_period'))
    if not isinstance(estimator['config'], str):
        raise ConfigError(f'{w}.config', f'must be a file name or empty, got {estimator["config"]!r}')
    lo, hi, _ = ESTIMATOR_RANGES['pole_pairs']
    out = {'plant_model': cv.choice(estimator['plant_model'], f'{w}.plant_model', ESTIMATOR_MODELS),
           'config': estimator['config'],
           'pole_pairs': cv.integer(estimator['pole_pairs'], f'{w}.pole_pairs', lo=lo, hi=hi)}
    for key in ('sample_time', 'publish_period'):
        lo, hi, unit = ESTIMATOR_RANGES[key]
        out[key] = cv.number(estimator[key], f'{w}.{key}', lo=lo, hi=hi, unit=unit)
    return out
