"""From an identification scenario to the parameters of its ROS nodes, and from node parameters back to objects.

An identification run (``config/scenarios/identification_*.yaml``, schema in
:mod:`robust_control_ros.identification.scenarios`) has three nodes:

* ``plant_simulator`` — the barrier's gear-motor on the identification rig (model ``dc_rig``,
  :mod:`robust_control_ros.ros.rig_plant`, the :class:`~robust_control_ros.estimation.rig.RigPlant` at the
  rig's 2 kHz), or the package's PMSM (model ``pmsm``) for the d-axis injection run;
* ``excitation_source`` — answers each measurement with the next command of the experiment's schedule, in
  lock-step (voltage steps / staircase, or the dq current loops with the injected i_d*);
* ``parameter_estimator`` — the online estimate, recorded with everything else.

The ``ros:`` section has the lock-step keys of :mod:`robust_control_ros.lockstep` (namespace default
``/identification``).  Node parameters are flat dotted names; :func:`rig_plant`, :func:`excitation_settings`
turn them back into the core objects, so the nodes and a batch run share one construction.
"""
from robust_control_ros import config_values as cv
from robust_control_ros.config_values import flatten
from robust_control_ros.errors import ConfigError
from robust_control_ros.lockstep import KEYS as LOCKSTEP_KEYS, lockstep_settings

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
    """Flat ROS parameters ``{node: {dotted name: value}}`` of :func:`node_sections`."""
    return {node: flatten(sections) for node, sections in node_sections(scenario, ros).items()}


# -- node parameters -> core objects -----------------------------------------------------------------------------

def resolve_rig(plant):
    """Checked ``plant`` section of the ``dc_rig`` model (units in :func:`node_sections`)."""
    where = 'plant'
    Ts = cv.number(plant['sample_time'], f'{where}.sample_time', lo=1e-5, hi=0.1, unit='s')
    noise = plant.get('noise', {})
    return {'setup': cv.choice(plant['setup'], f'{where}.setup', ('locked', 'free')),
            'rig_model': cv.choice(plant['rig_model'], f'{where}.rig_model', ('full', 'first_order')),
            'sample_time': Ts,
            'delay': cv.number(plant['delay'], f'{where}.delay', lo=0.0, hi=Ts, hi_open=True, unit='s'),
            'noise': {k: cv.number(noise.get(k, 0.0), f'{where}.noise.{k}', lo=0.0, hi=100.0)
                      for k in ('current', 'voltage', 'speed')},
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
    kind = excitation.get('kind')
    experiment = {'random_steps': 'locked_rotor', 'staircase': 'staircase', 'd_injection': 'pmsm_injection'}.get(kind)
    if experiment is None:
        raise ConfigError('excitation.kind', f'must be random_steps, staircase or d_injection, got {kind!r}')
    extra = ('sample_time', 'measurement_timeout')
    out = _excitation({k: v for k, v in excitation.items() if k not in extra}, 'excitation', experiment)
    out['sample_time'] = cv.number(excitation['sample_time'], 'excitation.sample_time', lo=1e-5, hi=0.1, unit='s')
    out['measurement_timeout'] = cv.number(excitation['measurement_timeout'], 'excitation.measurement_timeout',
                                           lo=0.0, lo_open=True, hi=10.0, unit='s')
    return out
