"""From a visual-servo scenario file to the parameters of its three ROS nodes, from node parameters back to the core
objects, and what each node does with one camera frame — as plain objects, so the nodes stay thin adapters and
the loop they run together can be run in one process
(:func:`robust_control_ros.visual_servo.frame_loop.run_in_process`).

A visual-servo scenario (``config/scenarios/visual_servo_*.yaml``, schema in
:mod:`robust_control_ros.visual_servo.scenarios`) states the experiment; its optional ``ros:`` section says how
it runs over ROS 2 (every key optional)::

    ros:
      namespace: /visual_servo     # namespace of the nodes
      case: nominal                # the case the nodes are configured for (default: the first)
      measurement:                 # replaces the scenario's measurement over ROS (default: its own), same keys:
        mode: exact                #   mode, image, delay, use_elbow, quant, noise, seed (quant/noise: feature path)
        image: true
      command_wait: 0.25           # how long the plant waits for the torque answering a frame, s (lock-step)
      command_timeout: 0.5         # no valid command for this long -> the plant's brakes hold the arm, s
      measurement_timeout: 0.5     # no φ for this long -> the controller's safe output, s
      torque_limit: 100            # the plant refuses a torque beyond this (brakes on), V

The measurement decides what the plant's camera delivers (``plant.sensor``): ``image`` (a rendered mono8 frame
per camera tick, the chapter's thresholding camera), ``features`` (an idealised blob detector: true marker positions
with the scenario's noise and quantisation) or ``joints`` (the true q for the ``ideal`` mode φ = q, which bypasses
the camera).  The feature tracker reads that, reconstructs φ (``exact``, ``affine`` or ``ideal``) and hands it to
the controller, which answers every frame with a command — torques, or the brakes while it is idle: the plant
waits for that answer and then integrates the frame with it (lock-step at the camera rate, stamps in plant time).
The arm waits braked at q(0), its time at 0, until the first frame with torques, which is thus frame 0 of the
batch loop.

Over ROS a frame without φ (no marker, merged markers, a marker cut by the border with no elbow left, an
unreadable image) is answered with the controller's safe output ĝ_φ(φ_d) and leaves the law's filter untouched; a
frame where only the elbow is seen is reconstructed from the elbow (status ``elbow_only``) and controlled
normally.  The batch option ``measurement.on_lost`` does not apply over ROS.  S0 (continuous time) runs in batch
only.
"""
import array
from dataclasses import replace

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.config_values import flatten, unflatten
from robust_control_ros.errors import ConfigError
from robust_control_ros.lockstep import KEYS as LOCKSTEP_KEYS, lockstep_settings
from robust_control_ros.visual_servo.camera import PinholeCamera
from robust_control_ros.visual_servo.frames import (REFERENCE_SOURCES, SENSORS, ArmCamera, FrameController, FrameTracker,
                                                    _vector, checked_phi_d)
from robust_control_ros.visual_servo.params import (ARM_RANGES, CAMERA_RANGES, FILTERS, GEOMETRY_RANGES,
                                                     MARKER_RANGES, PSI_UNITS, ArmGeometry, ArmParams, CameraParams,
                                                     ControllerGains, MarkerParams)
from robust_control_ros.visual_servo.reconstruction import AffineCalibration, calibrate
from robust_control_ros.visual_servo.reference import HarmonicReference, StepReference

__all__ = ['NODES', 'PLANT_MODEL', 'ROS_KEYS', 'DEFAULT_NAMESPACE', 'DEFAULT_TORQUE_LIMIT', 'CAMERA_INTEGERS',
           'MARKER_INTEGERS', 'load_detail', 'ros_settings', 'ros_run_config', 'sensor_of', 'node_sections',
           'node_parameters', 'NODE_READERS', 'geometry_of', 'camera_of', 'markers_of', 'resolve_plant',
           'build_plant', 'resolve_tracker', 'calibration_of', 'build_tracker', 'resolve_controller',
           'resolve_reference', 'build_controller', 'REFERENCE_SOURCES', 'checked_phi_d']

#: Nodes of a visual-servo scenario, in start order.
NODES = ('plant_simulator', 'feature_tracker', 'visual_servo_controller')
#: ``plant.model`` of the plant simulator: its visual-servo model (robust_control_ros.systems, ``plant_models``).
PLANT_MODEL = 'visual_servo'
ROS_KEYS = LOCKSTEP_KEYS + ('measurement', 'torque_limit')
DEFAULT_NAMESPACE = '/visual_servo'
#: Largest torque the simulated amplifier accepts, V (the law's structural bound is (15.3, 4.6, 3.6) V).
DEFAULT_TORQUE_LIMIT = 100.0
#: Integer-valued entries of the camera and marker tables (every other entry is a float parameter).
CAMERA_INTEGERS = ('width', 'height', 'u0', 'v0')
MARKER_INTEGERS = ('background', 'foreground', 'threshold', 'supersample')


# -- scenario -> ros settings -> node parameters ---------------------------------------------------------------

def load_detail(raw, where, path):
    """The checked :class:`~robust_control_ros.visual_servo.scenarios.VisualServoScenario` of a parsed file."""
    from robust_control_ros.visual_servo.scenarios import visual_servo_scenario_from_mapping
    scenario = visual_servo_scenario_from_mapping(raw, where=where, path=path)
    if path is not None and scenario.name != path.stem:
        raise ConfigError(f'{where}.name', f'must equal the file name {path.stem!r}, got {scenario.name!r}')
    return scenario


def ros_settings(raw, scenario, where='ros'):
    """The checked ``ros:`` section of a scenario (lock-step keys of :mod:`robust_control_ros.lockstep` and
    ``measurement``, ``torque_limit``; defaults filled in).

    Parameters
    ----------
    raw : dict or None
        The section as written.
    scenario : VisualServoScenario

    Returns
    -------
    dict
        ``namespace``, ``case``, ``command_wait``, ``command_timeout``, ``measurement_timeout`` (s),
        ``measurement`` (the checked replacement, or None: each case's own), ``torque_limit`` (V).
    """
    from robust_control_ros.visual_servo.scenarios import _measurement
    frame = max(1.0 / c.frame_rate for c in scenario.cases)
    out, raw = lockstep_settings(raw, scenario, where, namespace=DEFAULT_NAMESPACE, period=frame,
                                 extra_keys=('measurement', 'torque_limit'))
    measurement = None
    if 'measurement' in raw:
        measurement = _measurement(raw['measurement'] or {}, f'{where}.measurement', scenario.time)
    for c in scenario.cases:
        mode = (measurement or c.measurement)['mode']
        if c.plant['camera_roll'] and mode == 'ideal':
            raise ConfigError(f'{where}.measurement.mode', f'case {c.name} rolls the camera, which the ideal '
                                                           'measurement (φ = q) does not see')
    return dict(out, measurement=measurement,
                torque_limit=cv.number(raw.get('torque_limit', DEFAULT_TORQUE_LIMIT), f'{where}.torque_limit',
                                       lo=0.0, lo_open=True, hi=1.0e4, unit='V'))


def ros_run_config(scenario, ros, case=None):
    """The :class:`~robust_control_ros.visual_servo.simulate.RunConfig` of a case with the measurement used over ROS.

    The nodes are configured from it, and the run report evaluates the recorded log against it.
    """
    from robust_control_ros.visual_servo.scenarios import run_config
    c = scenario.case(ros['case'] if case is None else case)
    m = ros['measurement'] or c.measurement
    return replace(run_config(scenario, c), mode=m['mode'], quant=m['quant'], noise=m['noise'], seed=m['seed'],
                   delay=m['delay'], image=m['image'], on_lost=m['on_lost'], use_elbow=m['use_elbow'])


def _floats(values):
    return [float(v) for v in np.asarray(values, dtype=float).ravel()]


def sensor_of(cfg):
    """What the plant's camera delivers for a run config: ``joints`` (ideal), ``image`` or ``features``."""
    if cfg.mode == 'ideal':
        return 'joints'
    return 'image' if cfg.image else 'features'


def _arm_mapping(arm):
    v = arm.vector()
    return dict(zip(ARM_RANGES, (float(x) for x in v)))


def _table_mapping(obj, ranges, integers=()):
    """The fields of ``ranges`` of a parameter object, floats except ``integers`` (the ROS parameter types)."""
    return {name: int(getattr(obj, name)) if name in integers else float(getattr(obj, name)) for name in ranges}


def _reference_mapping(reference):
    if isinstance(reference, StepReference):
        schedule = {'kind': 'steps', 'step_times': _floats(reference.times), 'step_phi_d': _floats(reference.values)}
    else:
        schedule = {'kind': 'harmonic', 'center': _floats(reference.center),
                    'sin_amplitude': _floats(reference.sin_amplitude),
                    'cos_amplitude': _floats(reference.cos_amplitude), 'period': float(reference.period)}
    return {'source': 'schedule', **schedule, 'phi_d': _floats(reference(0.0))}


def _gains_mapping(gains):
    return {'k1': _floats(gains.k1), 'k2': _floats(gains.k2), 'k1_z': _floats(gains.psi2_k1),
            'k2_z': _floats(gains.psi2_k2), 'alpha': float(gains.alpha), 'a4': float(gains.a4), 'a5': float(gains.a5),
            'g_bar': float(gains.g_bar), 'psi_unit': gains.psi_unit, 'filter': gains.filter}


def node_sections(scenario, ros):
    """Nested parameter sections of the three nodes for the configured case: ``{'plant_simulator': {...}, ...}``.

    Raises
    ------
    ConfigError
        For a continuous-time scenario (S0): it integrates plant and filter as one ODE and runs in batch only.
    """
    if scenario.time == 'continuous':
        raise ConfigError(f'{scenario.name}.time', 'a continuous-time scenario (S0) integrates plant and filter as '
                                                   'one ODE and runs in batch only: robust_control_ros.visual_servo.'
                                                   f"simulate.check('{scenario.name}')")
    cfg = ros_run_config(scenario, ros)
    sensor = sensor_of(cfg)
    geometry = _table_mapping(cfg.geometry, GEOMETRY_RANGES)            # nominal: what the tracker assumes
    true_geometry = _table_mapping(cfg.true_geometry, GEOMETRY_RANGES)  # the simulated arm's (link length errors)
    markers = _table_mapping(cfg.markers, MARKER_RANGES, MARKER_INTEGERS)
    # the real camera, the nominal link lengths (as in the batch run)
    cal = calibrate(PinholeCamera(cfg.plant_camera), cfg.geometry)
    plant = {'model': PLANT_MODEL, 'sensor': sensor, 'frame_rate': float(cfg.frame_rate), 'n_sub': cfg.n_sub,
             'q0': _floats(cfg.q0), 'quant': float(cfg.quant), 'noise': float(cfg.noise), 'seed': cfg.seed,
             'torque_limit': ros['torque_limit'], 'command_wait': ros['command_wait'],
             'command_timeout': ros['command_timeout']}
    tracker = {'input': sensor, 'mode': cfg.mode, 'phi0': _floats(cfg.q0), 'delay': cfg.delay,
               'use_elbow': bool(cfg.use_elbow), 'input_timeout': ros['measurement_timeout']}
    calibration = {'shoulder': _floats(cal.shoulder), 'base': _floats(cal.base), 'L1': cal.L1, 'L2': cal.L2,
                   'L3': cal.L3}
    controller = dict(_gains_mapping(cfg.gains), frame_rate=float(cfg.frame_rate),
                      measurement_timeout=ros['measurement_timeout'])
    return {
        'plant_simulator': {'arm': _arm_mapping(cfg.arm), 'geometry': true_geometry,
                            'camera': _table_mapping(cfg.plant_camera, CAMERA_RANGES, CAMERA_INTEGERS), 'markers': markers,
                            'plant': plant},
        'feature_tracker': {'geometry': geometry, 'camera': _table_mapping(cfg.camera, CAMERA_RANGES, CAMERA_INTEGERS),
                            'markers': markers, 'calibration': calibration, 'tracker': tracker},
        'visual_servo_controller': {'controller': controller, 'reference': _reference_mapping(cfg.reference)},
    }


def node_parameters(scenario, ros):
    """Flat ROS parameters ``{node: {dotted name: value}}`` of :func:`node_sections`, each node's read as the node
    reads them (:data:`NODE_READERS`)."""
    return cv.checked_node_parameters(node_sections(scenario, ros), NODE_READERS)


def _read_plant_node(sections):
    plant = flatten(sections)
    ArmParams.from_mapping(unflatten(plant, 'arm'), 'arm')
    _read_scene(plant)
    resolve_plant(unflatten(plant, 'plant'))


def _read_scene(flat):
    geometry_of(flat)
    camera_of(flat)
    markers_of(flat)


def _read_tracker_node(sections):
    tracker = flatten(sections)
    _read_scene(tracker)
    calibration_of(tracker)
    resolve_tracker(unflatten(tracker, 'tracker'))


def _read_controller_node(sections):
    controller = flatten(sections)
    resolve_controller(unflatten(controller, 'controller'))
    resolve_reference(unflatten(controller, 'reference'))


#: Node -> the reader of its nested parameter sections (a node started with a complete parameter file is checked
#: by it alone, without the scenario file: :mod:`robust_control_ros.ros.scenario_params`).
NODE_READERS = {'plant_simulator': _read_plant_node, 'feature_tracker': _read_tracker_node,
                'visual_servo_controller': _read_controller_node}


# -- node parameters -> core objects -----------------------------------------------------------------------------

def _section(values, name, ranges, integers=()):
    m = cv.section(unflatten(values, name), name, required=tuple(ranges))
    return cv.checked_table(m, ranges, name, integers=integers)


def geometry_of(values):
    """:class:`ArmGeometry` from a node's ``geometry.*`` parameters."""
    return ArmGeometry(**_section(values, 'geometry', GEOMETRY_RANGES))


def camera_of(values):
    """:class:`CameraParams` from a node's ``camera.*`` parameters."""
    return CameraParams(**_section(values, 'camera', CAMERA_RANGES, integers=CAMERA_INTEGERS))


def markers_of(values):
    """:class:`MarkerParams` from a node's ``markers.*`` parameters."""
    return MarkerParams(**_section(values, 'markers', MARKER_RANGES, integers=MARKER_INTEGERS))


def resolve_plant(plant):
    """Checked ``plant`` section of the plant simulator (units in :func:`node_sections`)."""
    w = 'plant'
    cv.section(plant, w, required=('model', 'sensor', 'frame_rate', 'n_sub', 'q0', 'quant', 'noise', 'seed',
                                   'torque_limit', 'command_wait', 'command_timeout'))
    cv.choice(plant['model'], f'{w}.model', (PLANT_MODEL,))
    out = {'sensor': cv.choice(plant['sensor'], f'{w}.sensor', SENSORS),
           'frame_rate': cv.number(plant['frame_rate'], f'{w}.frame_rate', lo=0.1, hi=10000.0, unit='frames/s'),
           'n_sub': cv.integer(plant['n_sub'], f'{w}.n_sub', lo=1, hi=100000),
           'q0': _vector(plant['q0'], f'{w}.q0', lo=-100.0, hi=100.0, unit='rad'),
           'quant': cv.number(plant['quant'], f'{w}.quant', lo=0.0, hi=100.0, unit='px'),
           'noise': cv.number(plant['noise'], f'{w}.noise', lo=0.0, hi=100.0, unit='px'),
           'seed': cv.integer(plant['seed'], f'{w}.seed', lo=0),
           'torque_limit': cv.number(plant['torque_limit'], f'{w}.torque_limit', lo=0.0, lo_open=True, hi=1e4,
                                     unit='V'),
           'command_wait': cv.number(plant['command_wait'], f'{w}.command_wait', lo=0.0, hi=1.0, unit='s'),
           'command_timeout': cv.number(plant['command_timeout'], f'{w}.command_timeout', lo=0.0, lo_open=True,
                                        hi=10.0, unit='s')}
    if out['sensor'] != 'features':
        for key in ('quant', 'noise'):
            if out[key]:
                raise ConfigError(f'{w}.{key}', f'applies to sensor features only (the {out["sensor"]} sensor '
                                                'measures its own values)')
    return out


def build_plant(values):
    """The :class:`ArmCamera` of the plant simulator from its parameters (``arm.*``, ``geometry.*``, ``camera.*``,
    ``markers.*``, ``plant.*``)."""
    config = resolve_plant(unflatten(values, 'plant'))
    arm = ArmParams.from_mapping(unflatten(values, 'arm'), 'arm')
    return ArmCamera(arm, geometry_of(values), camera_of(values), markers_of(values), sensor=config['sensor'],
                     frame_rate=config['frame_rate'], n_sub=config['n_sub'], q0=config['q0'],
                     quant=config['quant'], noise=config['noise'], seed=config['seed'])


def resolve_tracker(tracker):
    """Checked ``tracker`` section of the feature tracker; the mode must suit the input."""
    w = 'tracker'
    cv.section(tracker, w, required=('input', 'mode', 'phi0', 'delay', 'use_elbow', 'input_timeout'))
    out = {'input': cv.choice(tracker['input'], f'{w}.input', SENSORS),
           'mode': cv.choice(tracker['mode'], f'{w}.mode', ('ideal', 'exact', 'affine')),
           'phi0': _vector(tracker['phi0'], f'{w}.phi0', lo=-100.0, hi=100.0, unit='rad'),
           'delay': cv.integer(tracker['delay'], f'{w}.delay', lo=0, hi=1000),
           'use_elbow': cv.flag(tracker['use_elbow'], f'{w}.use_elbow'),
           'input_timeout': cv.number(tracker['input_timeout'], f'{w}.input_timeout', lo=0.0, lo_open=True, hi=10.0,
                                      unit='s')}
    if (out['mode'] == 'ideal') != (out['input'] == 'joints'):
        raise ConfigError(f'{w}.mode', f'mode {out["mode"]!r} does not go with input {out["input"]!r} (ideal '
                                       'reads joints; exact and affine read image or features)')
    return out


def calibration_of(values):
    """:class:`AffineCalibration` from the feature tracker's ``calibration.*`` parameters (px)."""
    m = cv.section(unflatten(values, 'calibration'), 'calibration', required=('shoulder', 'base', 'L1', 'L2', 'L3'))
    lengths = {k: cv.number(m[k], f'calibration.{k}', lo=0.0, lo_open=True, hi=1e5, unit='px')
               for k in ('L1', 'L2', 'L3')}
    return AffineCalibration(shoulder=np.array(_vector(m['shoulder'], 'calibration.shoulder', n=2)),
                             base=np.array(_vector(m['base'], 'calibration.base', n=2)), **lengths)


def build_tracker(values):
    """The :class:`FrameTracker` of the feature tracker from its parameters."""
    config = resolve_tracker(unflatten(values, 'tracker'))
    return FrameTracker(input=config['input'], mode=config['mode'], camera=camera_of(values),
                        geometry=geometry_of(values), markers=markers_of(values), calibration=calibration_of(values),
                        phi0=config['phi0'], delay=config['delay'], use_elbow=config['use_elbow'])


def resolve_controller(controller):
    """Checked ``controller`` section: the gains of (15)–(18), the frame rate and the φ watchdog time."""
    w = 'controller'
    cv.section(controller, w, required=('k1', 'k2', 'k1_z', 'k2_z', 'alpha', 'a4', 'a5', 'g_bar', 'psi_unit',
                                        'filter', 'frame_rate', 'measurement_timeout'))
    with cv.fields_renamed('gains', w):     # the gains check their own ranges, as gains.<name>
        gains = ControllerGains(k1=_vector(controller['k1'], f'{w}.k1'), k2=_vector(controller['k2'], f'{w}.k2'),
                                k1_z=_vector(controller['k1_z'], f'{w}.k1_z'),
                                k2_z=_vector(controller['k2_z'], f'{w}.k2_z'), alpha=controller['alpha'],
                                a4=controller['a4'], a5=controller['a5'], g_bar=controller['g_bar'],
                                psi_unit=cv.choice(controller['psi_unit'], f'{w}.psi_unit', PSI_UNITS),
                                filter=cv.choice(controller['filter'], f'{w}.filter', FILTERS))
    return {'gains': gains,
            'frame_rate': cv.number(controller['frame_rate'], f'{w}.frame_rate', lo=0.1, hi=10000.0,
                                    unit='frames/s'),
            'measurement_timeout': cv.number(controller['measurement_timeout'], f'{w}.measurement_timeout', lo=0.0,
                                             lo_open=True, hi=10.0, unit='s')}


def resolve_reference(reference):
    """Checked ``reference`` section: source, the scenario's schedule (steps or harmonic, rad) and ``phi_d``."""
    w = 'reference'
    kind = cv.choice(reference.get('kind'), f'{w}.kind', ('steps', 'harmonic'))
    keys = ('step_times', 'step_phi_d') if kind == 'steps' else ('center', 'sin_amplitude', 'cos_amplitude',
                                                                'period')
    cv.section(reference, w, required=('source', 'kind', 'phi_d') + keys)
    if kind == 'steps':
        times, values = ([list(v) if isinstance(v, (np.ndarray, array.array)) else v
                          for v in (reference['step_times'], reference['step_phi_d'])])
        if not isinstance(times, (list, tuple)) or not times:
            raise ConfigError(f'{w}.step_times', f'must be a non-empty list of switch times in s, got {times!r}')
        times = [cv.number(t, f'{w}.step_times[{i}]', lo=0.0, unit='s') for i, t in enumerate(times)]
        if times[0] != 0.0 or any(b <= a for a, b in zip(times, times[1:])):
            raise ConfigError(f'{w}.step_times', f'must start at 0 and increase, got {times}')
        if not isinstance(values, (list, tuple)) or len(values) != 3 * len(times):
            raise ConfigError(f'{w}.step_phi_d', f'must hold 3 angles (rad) per switch time, {3 * len(times)} '
                                                 f'numbers, got {values!r}')
        flat = _vector(values, f'{w}.step_phi_d', n=3 * len(times), lo=-100.0, hi=100.0, unit='rad')
        schedule = StepReference(list(zip(times, np.reshape(flat, (-1, 3)))))
    else:
        schedule = HarmonicReference(np.array(_vector(reference['center'], f'{w}.center')),
                                     np.array(_vector(reference['sin_amplitude'], f'{w}.sin_amplitude')),
                                     np.array(_vector(reference['cos_amplitude'], f'{w}.cos_amplitude')),
                                     cv.number(reference['period'], f'{w}.period', lo=0.0, lo_open=True, hi=1e4,
                                               unit='s'))
    return {'source': cv.choice(reference['source'], f'{w}.source', REFERENCE_SOURCES), 'schedule': schedule,
            'phi_d': checked_phi_d(reference['phi_d'])}


def build_controller(values):
    """The :class:`FrameController` of the visual-servo controller from its parameters."""
    config = resolve_controller(unflatten(values, 'controller'))
    ref = resolve_reference(unflatten(values, 'reference'))
    return FrameController(config['gains'], config['frame_rate'], ref['schedule'], ref['phi_d'], ref['source'])
