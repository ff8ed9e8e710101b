"""From a PMSM scenario file to the parameters of its ROS nodes, and from node parameters back to core objects.

A PMSM scenario (``config/scenarios/pmsm_*.yaml``, schema in :mod:`robust_control_ros.pmsm.scenarios`) states the
experiment at the chapter's 8 kHz.  A topic loop between processes cannot carry 8 kHz, so a scenario's optional
``ros:`` section says how it runs over ROS 2 (every key optional)::

    ros:
      namespace: /pmsm          # namespace of the nodes
      tau: 1.0e-3               # loop period over topics, s (the plant is the clock)
      gains: scheme_a_1khz      # preset used at that rate (default: the scenario's own)
      case: nominal             # the case run by default (default: the first); the runner runs them all
      command_wait: 0.25        # how long the plant waits for the reply to a measurement, s (default 0.25 s:
                                # lock-step, every sample answered, the plant's clock stops while it waits,
                                # so the loop is the 1 kHz discrete loop exactly and runs slower than real
                                # time when a round trip takes longer than tau; <= 0.8 tau keeps real time
                                # and holds late replies for a period instead)
      command_timeout: 0.5      # no valid command for this long -> zero voltage at the plant, s
      measurement_timeout: 0.5  # no measurement for this long -> zero voltage from the controller, s

The plant keeps the scenario's RK4 sub-step (n_sub grows with τ, the package's plant rule), the load profile and the
case's parameter errors; the controller gets the nominal motor, the preset, and the package's cos² reference as its
internal trajectory.  The node parameters are flat dotted names (``plant.load.T_L``); :func:`build_plant` and
:func:`build_controller` turn them back into the objects :mod:`robust_control_ros.pmsm.simulate` uses, so
the nodes and the batch runs share one construction.
"""
import math

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.errors import ConfigError
from robust_control_ros.lockstep import KEYS as LOCKSTEP_KEYS, lockstep_settings
from robust_control_ros.pmsm.controller_a import SchemeAController
from robust_control_ros.pmsm.controller_b import SchemeBController
from robust_control_ros.pmsm.params import (RELATIVE_CHANGE_RANGE, MotorParams, default_motor_params, load_gain_preset,
                                            perturbed)
from robust_control_ros.pmsm.plant import PmsmPlant
from robust_control_ros.pmsm.reference import ReferenceLimits, cos_squared_reference, reference_peaks
from robust_control_ros.pmsm.scenarios import LOAD_KINDS, LOAD_RANGES, SCHEMES, load_value
from robust_control_ros.pmsm.torque_estimator import CHAPTER_LAMBDAS, TorqueEstimator

__all__ = ['NODES', 'ROS_KEYS', 'DEFAULT_ROS_TAU', 'DEFAULT_VOLTAGE_LIMIT', 'FOLLOWING_ERROR_WINDOW',
           'FOLLOWING_ERROR_TIME', 'REFERENCE_SOURCES', 'PLANT_MODEL', 'load_detail', 'ros_settings', 'node_sections',
           'node_parameters', 'check_node_sections', 'NODE_READERS', 'motor_params', 'resolve_plant', 'build_plant',
           'resolve_controller', 'build_controller', 'needs_currents', 'resolve_reference', 'internal_reference',
           'is_rest_point']

#: Nodes of a PMSM scenario, in start order.
NODES = ('plant_simulator', 'pmsm_hosm_controller')
ROS_KEYS = LOCKSTEP_KEYS + ('tau', 'gains')
DEFAULT_ROS_TAU = 1.0e-3
#: Largest voltage the simulated inverter accepts, V; a command beyond it is rejected (zero voltage).
DEFAULT_VOLTAGE_LIMIT = 1000.0
#: Following-error supervision of the controller (:mod:`robust_control_ros.supervision`): |θ − θ_ref| may exceed
#: this window (rad) for this long (s) before the controller faults to zero voltage.  The chapter's runs stay
#: below 2e-2 rad (S1–S3 at 8 kHz, docs/scenarios.md); a runaway or a diverging law leaves the window within ms.
FOLLOWING_ERROR_WINDOW = 0.5
FOLLOWING_ERROR_TIME = 0.05
#: Reference sources of the controller: the cos² trajectory inside the node, or samples on ``reference``.
REFERENCE_SOURCES = ('internal', 'topic')
#: ``plant.model`` of the plant simulator: its PMSM model (robust_control_ros.systems, ``plant_models``).
PLANT_MODEL = 'pmsm'


def load_detail(raw, where, path):
    """The checked :class:`~robust_control_ros.pmsm.scenarios.PmsmScenario` of a parsed file."""
    from robust_control_ros.pmsm.scenarios import pmsm_scenario_from_mapping
    return pmsm_scenario_from_mapping(raw, where=where, path=path)


def ros_settings(raw, scenario, where='ros'):
    """The checked ``ros:`` section of a scenario (defaults filled in).

    Parameters
    ----------
    raw : dict or None
        The section as written.
    scenario : PmsmScenario
        The checked scenario (for its gains, cases and period).

    Returns
    -------
    dict
    """
    section = cv.section(raw or {}, where, optional=ROS_KEYS)
    tau = cv.number(section.get('tau', DEFAULT_ROS_TAU), f'{where}.tau', lo=1e-4, hi=1e-1, unit='s')
    out, raw = lockstep_settings(raw, scenario, where, namespace='/pmsm', period=tau, extra_keys=('tau', 'gains'))
    from robust_control_ros.pmsm.params import gain_preset_names
    gains = cv.choice(raw.get('gains', scenario.controller['gains']), f'{where}.gains', gain_preset_names())
    if load_gain_preset(gains).scheme != scenario.controller['scheme']:
        raise ConfigError(f'{where}.gains', f'preset {gains!r} is not a scheme-{scenario.controller["scheme"]} preset')
    return dict(out, tau=tau, gains=gains)


def node_sections(scenario, ros):
    """Nested parameter sections of both nodes for one case: ``{'plant_simulator': {...}, ...}``."""
    case = scenario.case(ros['case'])
    p_nom = default_motor_params(scenario.motor_variant)
    load = {'kind': 'none', 'T_L': 0.0, 't_on': 0.0, 't_off': 0.0, 't_r': 0.0}
    load.update(scenario.load)
    n_sub = max(scenario.n_sub, int(round(scenario.n_sub * ros['tau'] / scenario.tau)))
    params = p_nom.to_mapping()
    c = scenario.controller
    oil = c.get('observer_in_loop', True) if case.observer_in_loop is None else case.observer_in_loop
    plant = {'model': PLANT_MODEL, 'tau': ros['tau'], 'n_sub': n_sub, 'x0': [float(v) for v in scenario.x0],
             'delta': {'R': case.dR, 'Ld': case.dLd, 'Lq': case.dLq, 'B': case.dB}, 'load': load,
             'theta_noise': 0.0, 'voltage_limit': DEFAULT_VOLTAGE_LIMIT, 'command_wait': ros['command_wait'],
             'command_timeout': ros['command_timeout']}
    controller = {'scheme': c['scheme'], 'gains': ros['gains'], 'tau': ros['tau'],
                  'tl_comp': bool(c.get('tl_comp', False)), 'torque_estimator': bool(c.get('torque_estimator', False)),
                  'observer_in_loop': bool(oil), 'discretization': c['discretization'],
                  'measurement_timeout': ros['measurement_timeout'],
                  'following_error_window': FOLLOWING_ERROR_WINDOW, 'following_error_time': FOLLOWING_ERROR_TIME}
    limits = ReferenceLimits()
    reference = {'source': 'internal', 'A': scenario.reference['A'], 'omega': scenario.reference['omega'],
                 'duration': scenario.duration, 'max_velocity': limits.max_velocity,
                 'max_acceleration': limits.max_acceleration, 'max_jerk': limits.max_jerk,
                 'max_step': limits.max_step}
    return {'plant_simulator': {'params': params, 'plant': plant},
            'pmsm_hosm_controller': {'params': params, 'controller': controller, 'reference': reference}}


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
    motor_params(sections['params'])
    resolve_plant(sections['plant'])


def _read_controller_node(sections):
    motor_params(sections['params'])
    resolve_controller(sections['controller'])
    resolve_reference(sections['reference'])


#: Node -> the reader of its nested parameter sections (what it accepts; a node started with a complete parameter
#: file is checked by it alone, without the scenario file: :mod:`robust_control_ros.ros.scenario_params`).
NODE_READERS = {'plant_simulator': _read_plant_node, 'pmsm_hosm_controller': _read_controller_node}


# -- node parameters -> core objects -----------------------------------------------------------------------------

def motor_params(params):
    """Nominal :class:`MotorParams` from a node's ``params`` section."""
    return MotorParams.from_mapping(params, where='params')


def resolve_plant(plant):
    """Checked plant section of the plant simulator (units in :func:`node_sections`)."""
    where = 'plant'
    cv.choice(plant.get('model', PLANT_MODEL), f'{where}.model', (PLANT_MODEL,))
    out = {'tau': cv.number(plant['tau'], f'{where}.tau', lo=1e-5, hi=0.1, unit='s'),
           'n_sub': cv.integer(plant['n_sub'], f'{where}.n_sub', lo=1, hi=10000),
           'theta_noise': cv.number(plant['theta_noise'], f'{where}.theta_noise', lo=0.0, hi=1.0, unit='rad'),
           'voltage_limit': cv.number(plant['voltage_limit'], f'{where}.voltage_limit', lo=0.0, lo_open=True,
                                      hi=1e5, unit='V'),
           'command_timeout': cv.number(plant['command_timeout'], f'{where}.command_timeout', lo=0.0, lo_open=True,
                                        hi=10.0, unit='s')}
    out['command_wait'] = cv.number(plant['command_wait'], f'{where}.command_wait', lo=0.0, hi=1.0, unit='s')
    x0 = plant['x0']
    if not isinstance(x0, (list, tuple)) or len(x0) != 4:
        raise ConfigError(f'{where}.x0', f'must be [theta, Omega, i_d, i_q], got {x0!r}')
    out['x0'] = tuple(cv.number(v, f'{where}.x0[{i}]') for i, v in enumerate(x0))
    lo, hi = RELATIVE_CHANGE_RANGE
    out['delta'] = {key: cv.number(plant['delta'][key], f'{where}.delta.{key}', lo=lo, hi=hi)
                    for key in ('R', 'Ld', 'Lq', 'B')}
    load = plant['load']
    kind = cv.choice(load['kind'], f'{where}.load.kind', LOAD_KINDS)
    out['load'] = {'kind': kind}
    if kind != 'none':
        from robust_control_ros.pmsm.scenarios import _load
        keys = ('T_L', 't_on', 't_off') + (('t_r',) if kind == 'trapezoid' else ())
        out['load'] = _load({'kind': kind, **{k: load[k] for k in keys}}, f'{where}.load')
    else:   # unused without a load, but parameters of the node all the same: the same ranges
        for key in LOAD_RANGES:
            if key in load:
                load_value(key, load[key], f'{where}.load')
    return out


def build_plant(params, plant):
    """:class:`PmsmPlant` of the plant simulator: the nominal motor with the case's errors (chapter Sec. 2.2.1)."""
    from robust_control_ros.pmsm.simulate import load_profile
    d = plant['delta']
    p_true = perturbed(motor_params(params), d['R'], d['Ld'], d['Lq'], d['B'])
    return PmsmPlant(p_true, n_sub=plant['n_sub'], load=load_profile(plant['load']), x0=plant['x0'],
                     theta_noise=plant['theta_noise'])


def resolve_controller(controller):
    """Checked controller section; the preset must belong to the scheme."""
    where = 'controller'
    scheme = cv.choice(controller['scheme'], f'{where}.scheme', SCHEMES)
    from robust_control_ros.pmsm.params import gain_preset_names
    gains = cv.choice(controller['gains'], f'{where}.gains', gain_preset_names())
    if load_gain_preset(gains).scheme != scheme:
        raise ConfigError(f'{where}.gains', f'preset {gains!r} is not a scheme-{scheme} preset')
    out = {'scheme': scheme, 'gains': gains,
           'tau': cv.number(controller['tau'], f'{where}.tau', lo=1e-5, hi=0.1, unit='s'),
           'tl_comp': cv.flag(controller['tl_comp'], f'{where}.tl_comp'),
           'torque_estimator': cv.flag(controller['torque_estimator'], f'{where}.torque_estimator'),
           'observer_in_loop': cv.flag(controller['observer_in_loop'], f'{where}.observer_in_loop'),
           'discretization': cv.choice(controller['discretization'], f'{where}.discretization', ('euler', 'taylor')),
           'measurement_timeout': cv.number(controller['measurement_timeout'], f'{where}.measurement_timeout',
                                            lo=0.0, lo_open=True, hi=10.0, unit='s'),
           'following_error_window': cv.number(controller['following_error_window'],
                                               f'{where}.following_error_window', lo=0.0, hi=1e4, unit='rad'),
           'following_error_time': cv.number(controller['following_error_time'], f'{where}.following_error_time',
                                             lo=0.0, hi=10.0, unit='s')}
    if out['tl_comp'] and not out['torque_estimator']:
        raise ConfigError(f'{where}.torque_estimator', 'must be true when tl_comp is true')
    return out


def build_controller(params, controller):
    """Scheme A or B controller object (with its torque estimator) from a checked controller section."""
    p_nom = motor_params(params)
    preset = load_gain_preset(controller['gains'])
    if controller['scheme'] == 'A':
        est = None
        if controller['torque_estimator']:
            est = TorqueEstimator(p_nom, preset.estimator_lambdas or CHAPTER_LAMBDAS, controller['discretization'])
        return SchemeAController(p_nom, preset, controller['tau'], controller['tl_comp'], torque_estimator=est,
                                 discretization=controller['discretization'])
    return SchemeBController(p_nom, preset, controller['tau'], controller['observer_in_loop'],
                             discretization=controller['discretization'])


def needs_currents(controller):
    """True if the law uses measured currents: scheme A always, scheme B only without the observer ((60)–(61))."""
    return controller['scheme'] == 'A' or not controller['observer_in_loop']


def resolve_reference(reference):
    """Checked reference section: source, the cos² trajectory and the limits every sample must respect.

    Raises
    ------
    ConfigError
        If the internal trajectory itself would break the limits (naming the limit and the peak).
    """
    where = 'reference'
    source = cv.choice(reference['source'], f'{where}.source', REFERENCE_SOURCES)
    limits = ReferenceLimits(
        max_velocity=cv.number(reference['max_velocity'], f'{where}.max_velocity', lo=0.0, lo_open=True,
                               unit='rad/s'),
        max_acceleration=cv.number(reference['max_acceleration'], f'{where}.max_acceleration', lo=0.0,
                                   lo_open=True, unit='rad/s^2'),
        max_jerk=cv.number(reference['max_jerk'], f'{where}.max_jerk', lo=0.0, lo_open=True, unit='rad/s^3'),
        max_step=cv.number(reference['max_step'], f'{where}.max_step', lo=0.0, lo_open=True, unit='rad'))
    out = {'source': source, 'limits': limits,
           'A': cv.number(reference['A'], f'{where}.A', lo=-1e3, hi=1e3, unit='rad'),
           'omega': cv.number(reference['omega'], f'{where}.omega', lo=0.0, lo_open=True, hi=1e3, unit='rad/s'),
           'duration': cv.number(reference['duration'], f'{where}.duration', lo=0.0, lo_open=True, unit='s')}
    if source == 'internal':
        peaks = reference_peaks(out['A'], out['omega'])
        for name, peak, limit in (('max_velocity', peaks[1], limits.max_velocity),
                                  ('max_acceleration', peaks[2], limits.max_acceleration),
                                  ('max_jerk', peaks[3], limits.max_jerk)):
            if peak > limit:
                raise ConfigError(f'{where}.{name}', f'the trajectory (A = {out["A"]:g} rad, omega = '
                                                     f'{out["omega"]:g} rad/s) peaks at {peak:.4g}, above {limit:g}')
    return out


def internal_reference(reference):
    """t ↦ (θ_ref … θ_ref⁽⁴⁾) of the internal trajectory, holding θ_ref(T) at rest after ``duration`` T."""
    ref = cos_squared_reference(reference['A'], reference['omega'])
    duration = reference['duration']
    final = np.array(ref(duration), dtype=float)
    final[1:] = 0.0
    final = tuple(final)

    def sample(t):
        return ref(t) if t < duration else final
    return sample


def is_rest_point(reference):
    """True if the internal trajectory ends at rest (duration a multiple of its period 2π/ω)."""
    periods = reference['duration'] * reference['omega'] / (2.0 * math.pi)
    return abs(periods - round(periods)) < 1e-9
