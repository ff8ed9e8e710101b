"""From a visual-servo scenario file to the parameters of its three ROS nodes, from node parameters back to the core
objects, and what each node does with one camera frame — as plain objects, so the nodes stay thin adapters and
the loop they run together can be run in one process (:func:`run_in_process`).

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
per camera tick, spec §4.4 thresholding camera), ``features`` (an idealised blob detector: true marker positions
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
import math
import time
from dataclasses import dataclass, replace

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.config_values import flatten, unflatten
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.lockstep import KEYS as LOCKSTEP_KEYS, lockstep_settings
from robust_control_ros.visual_servo import topics
from robust_control_ros.visual_servo.camera import PinholeCamera
from robust_control_ros.visual_servo.controller import ImageSpaceController, gravity_compensation
from robust_control_ros.visual_servo.image import MarkerRenderer
from robust_control_ros.visual_servo.lyapunov import sigmoid_integral
from robust_control_ros.visual_servo.measurement import FeatureImperfections, Latency
from robust_control_ros.visual_servo.params import (ARM_RANGES, CAMERA_RANGES, FILTERS, GEOMETRY_RANGES,
                                                     MARKER_RANGES, PSI_UNITS, ArmGeometry, ArmParams, CameraParams,
                                                     ControllerGains, MarkerParams)
from robust_control_ros.visual_servo.plant import ArmPlant, PlantDiverged
from robust_control_ros.visual_servo.reconstruction import (AffineCalibration, AffineReconstruction,
                                                             ExactReconstruction, IdealReconstruction, calibrate)
from robust_control_ros.visual_servo.reference import HarmonicReference, StepReference
from robust_control_ros.visual_servo.tracking import FeatureLost, MarkerTracker

#: Nodes of a visual-servo scenario, in start order.
NODES = ('plant_simulator', 'feature_tracker', 'visual_servo_controller')
ROS_KEYS = LOCKSTEP_KEYS + ('measurement', 'torque_limit')
DEFAULT_NAMESPACE = '/visual_servo'
#: Largest torque the simulated amplifier accepts, V (the law's structural bound is (15.3, 4.6, 3.6) V, §6.1).
DEFAULT_TORQUE_LIMIT = 100.0
#: What the plant's camera delivers (see the module docstring).
SENSORS = ('image', 'features', 'joints')
#: Where the controller takes φ_d from: the scenario's schedule (time from the start), the parameter
#: ``reference.phi_d`` or the ``reference`` topic (starting from ``reference.phi_d``); changeable at run time.
REFERENCE_SOURCES = ('schedule', 'parameter', 'topic')
#: Integer-valued entries of the camera and marker tables (every other entry is a float parameter).
CAMERA_INTEGERS = ('width', 'height', 'u0', 'v0')
MARKER_INTEGERS = ('background', 'foreground', 'threshold', 'supersample')
_DEG = 180.0 / math.pi
_CODE_STATUS = {code: name for name, code in topics.FEATURE_STATUS.items()}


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
    geometry = _table_mapping(cfg.geometry, GEOMETRY_RANGES)
    markers = _table_mapping(cfg.markers, MARKER_RANGES, MARKER_INTEGERS)
    cal = calibrate(PinholeCamera(cfg.plant_camera), cfg.geometry)   # the real scene through the real camera
    plant = {'model': 'visual_servo', 'sensor': sensor, 'frame_rate': float(cfg.frame_rate), 'n_sub': cfg.n_sub,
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
        'plant_simulator': {'arm': _arm_mapping(cfg.arm), 'geometry': geometry,
                            'camera': _table_mapping(cfg.plant_camera, CAMERA_RANGES, CAMERA_INTEGERS), 'markers': markers,
                            'plant': plant},
        'feature_tracker': {'geometry': geometry, 'camera': _table_mapping(cfg.camera, CAMERA_RANGES, CAMERA_INTEGERS),
                            'markers': markers, 'calibration': calibration, 'tracker': tracker},
        'visual_servo_controller': {'controller': controller, 'reference': _reference_mapping(cfg.reference)},
    }


def node_parameters(scenario, ros):
    """Flat ROS parameters ``{node: {dotted name: value}}`` of :func:`node_sections`."""
    return {node: flatten(sections) for node, sections in node_sections(scenario, ros).items()}


# -- node parameters -> core objects -----------------------------------------------------------------------------

def _vector(value, field, n=3, **limits):
    if isinstance(value, (np.ndarray, array.array)):   # numpy, or a ROS double array
        value = list(value)
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ConfigError(field, f'must be a list of {n} numbers, got {value!r}')
    return tuple(cv.number(v, f'{field}[{i}]', **limits) for i, v in enumerate(value))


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
    try:
        gains = ControllerGains(k1=_vector(controller['k1'], f'{w}.k1'), k2=_vector(controller['k2'], f'{w}.k2'),
                                k1_z=_vector(controller['k1_z'], f'{w}.k1_z'),
                                k2_z=_vector(controller['k2_z'], f'{w}.k2_z'), alpha=controller['alpha'],
                                a4=controller['a4'], a5=controller['a5'], g_bar=controller['g_bar'],
                                psi_unit=cv.choice(controller['psi_unit'], f'{w}.psi_unit', PSI_UNITS),
                                filter=cv.choice(controller['filter'], f'{w}.filter', FILTERS))
    except ConfigError as exc:
        raise ConfigError(f'{w}.{exc.field.split(".", 1)[-1]}', exc.reason) from None
    return {'gains': gains,
            'frame_rate': cv.number(controller['frame_rate'], f'{w}.frame_rate', lo=0.1, hi=10000.0,
                                    unit='frames/s'),
            'measurement_timeout': cv.number(controller['measurement_timeout'], f'{w}.measurement_timeout', lo=0.0,
                                             lo_open=True, hi=10.0, unit='s')}


def checked_phi_d(value, field='reference.phi_d'):
    """φ_d as a float array of 3 finite angles in ±100 rad; ConfigError naming ``field`` otherwise."""
    return np.array(_vector(value, field, lo=-100.0, hi=100.0, unit='rad'))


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


# -- the plant simulator's arm and camera ------------------------------------------------------------------------

class ArmCamera:
    """The arm of spec §3 and the fixed camera of §4.2, one camera frame at a time, as the plant simulator runs them.

    Parameters
    ----------
    arm : ArmParams
        The true plant (variants applied).
    geometry : ArmGeometry
    camera : CameraParams
        The real camera (rolled in S11).
    markers : MarkerParams
    sensor : {'image', 'features', 'joints'}
        What :meth:`measurement` delivers (see the module docstring).
    frame_rate : float
        Camera frames per second; each :meth:`step` integrates one frame period.
    n_sub : int
        RK4 sub-steps per frame (20 at 50 Hz: 1 kHz joint dynamics, §6.2).
    q0 : sequence of 3 floats
        Initial (and reset) pose, rad; q̇(0) = 0.
    quant, noise, seed
        Feature imperfections of the ``features`` sensor (px; measurement.py conventions).

    Notes
    -----
    Brakes [OURS]: each frame is either integrated with the torques or held by the arm's brakes (at rest where it
    is, no torque).  From construction and after :meth:`reset` the arm waits braked at q(0) with its time at 0;
    the time starts with the first frame integrated, so the first frame a controller drives is frame 0 of the
    batch loop (t = 0, q = q(0)) whatever the order in which the nodes came up.  A real arm holds its brakes the
    same way until its drives are enabled, and again when they are switched off.
    """

    def __init__(self, arm, geometry, camera, markers, *, sensor, frame_rate, n_sub, q0, quant=0.0, noise=0.0,
                 seed=0):
        self.sensor = cv.choice(sensor, 'plant.sensor', SENSORS)
        self.period = 1.0 / frame_rate
        self.arm = arm
        self.n_sub = n_sub
        self.geometry = geometry
        self.camera = PinholeCamera(camera)
        self.q0 = np.array(q0, dtype=float)
        self.renderer = MarkerRenderer(self.camera, geometry, markers) if self.sensor == 'image' else None
        self.imperfections = FeatureImperfections(quant, noise, seed)
        self.reset()

    def reset(self):
        """Back to q(0) at rest, t = 0, brakes on until the first frame with torques; the noise restarts."""
        self.plant = ArmPlant(self.arm, n_sub=self.n_sub, q0=self.q0)
        self.imperfections.reset()
        self.started = False
        self.braked = True
        self.diverged = False
        self.divergence = ''

    @property
    def t(self):
        """Plant time of the current frame, s (0 until the first frame with torques)."""
        return self.plant.t

    def measurement(self):
        """What the camera delivers at the current frame: a mono8 image (height, width), the marker pixel
        positions [u_E, v_E, u_T, v_T] (px) or the joint angles q (rad), by ``sensor``."""
        q = self.plant.q
        if self.sensor == 'image':
            return self.renderer.render(q)
        if self.sensor == 'features':
            f = self.camera.features(q, self.geometry)
            if self.imperfections.active:
                f = self.imperfections.apply(f)
            return self.camera.to_pixels(f)
        return q

    def _hold(self, q, t):
        """Brakes on: at rest at ``q``; the time runs on once the run has started."""
        if np.any(self.plant.qd != 0.0):
            self.plant = ArmPlant(self.arm, n_sub=self.n_sub, q0=q, t0=t)
        if self.started:
            self.plant.t = t + self.period

    def step(self, tau, brake=False):
        """One frame: integrate with τ (V, three finite numbers) held, or hold the arm with its brakes.

        Returns
        -------
        tuple
            The entries of :data:`topics.PLANT_STATE_LABELS` after ``stamp``, at the frame's start t_k.
        """
        t, q, qd = self.plant.t, self.plant.q, self.plant.qd
        f = self.camera.features(q, self.geometry)
        uv = self.camera.to_pixels(f)
        outside = not self.camera.in_frame(f)
        applied = (0.0, 0.0, 0.0)
        self.braked = bool(brake) or self.diverged
        if self.braked:
            self._hold(q, t)
        else:
            self.started = True
            try:
                self.plant.step(tau, self.period)
                applied = tuple(float(v) for v in tau)
            except PlantDiverged as exc:          # parked braked at q(0) until reset
                self.diverged = self.braked = True
                self.divergence = str(exc)
                self.plant = ArmPlant(self.arm, n_sub=self.n_sub, q0=self.q0, t0=t + self.period)
        return (t, 1.0 if self.braked else 0.0, *q, *qd, *applied, *uv, 1.0 if outside else 0.0,
                1.0 if self.diverged else 0.0)


# -- the feature tracker -----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class FrameResult:
    """What the feature tracker makes of one frame.

    Attributes
    ----------
    phi : numpy.ndarray (3,)
        φ handed to the controller (after latency), rad; NaN when ``status`` is lost.
    status : str
        Key of :data:`topics.FEATURE_STATUS` of ``phi`` (after latency).
    frame_status : str
        Status of this frame itself (before latency).
    reason : str
        Key of :data:`topics.LOST_REASONS`: why this frame did not give both markers (``'none'`` if it did).
    uv : numpy.ndarray (4,)
        Measured marker positions [u_E, v_E, u_T, v_T] of this frame, px (NaN for a marker not found).
    residual : float
        Image residual of the reconstruction, px (NaN unless reconstructed from both markers).
    phi_rec : numpy.ndarray (3,)
        Reconstruction of this frame before latency, rad (NaN unless ``frame_status`` is ok).
    message : str
        The tracker's explanation for a lost frame.
    """

    phi: np.ndarray
    status: str
    frame_status: str
    reason: str
    uv: np.ndarray
    residual: float
    phi_rec: np.ndarray
    message: str = ''

    def feature_values(self):
        """The entries of :data:`topics.FEATURE_LABELS` after ``stamp``."""
        return (*self.uv, topics.FEATURE_STATUS[self.frame_status], topics.LOST_REASONS[self.reason], self.residual,
                *self.phi_rec)


def _float_array(value):
    """``value`` as a float array, or None if it is not numbers."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None


class FrameTracker:
    """Markers in the camera frame → features → φ, with the status the controller needs (spec §4.4).

    Parameters
    ----------
    input : {'image', 'features', 'joints'}
        What the plant's camera delivers.
    mode : {'ideal', 'exact', 'affine'}
        Reconstruction of φ (ideal reads joints; exact and affine read image or features).
    camera : CameraParams
        The camera the tracker assumes (θ = 0): image size, principal point, and the model of ``exact``.
    geometry : ArmGeometry
    markers : MarkerParams
        Threshold and blob acceptance limits of the thresholding tracker.
    calibration : AffineCalibration
        What the calibration image gave (``affine``; spec §4.4).
    phi0 : sequence of 3 floats
        The known initial pose, rad: the seed of frame 0 (review C2.1).
    delay : int
        Frames of latency between the frame and the φ handed on (S3; review C5.2, the status travels with φ).
    use_elbow : bool
        When only the elbow marker is seen, reconstruct φ from it (``exact``; status ``elbow_only``) instead of
        reporting the frame lost.

    Notes
    -----
    A lost frame is never guessed over: φ is NaN with status ``lost``, the reconstruction is told
    (:meth:`ExactReconstruction.mark_lost`) and re-acquires with a multi-start solve on the next full frame.
    An elbow-only frame is not a guess of the marker identity either: a lone blob is told apart by its area; φ3 is
    extrapolated, which the status says.
    """

    def __init__(self, *, input, mode, camera, geometry, markers, calibration, phi0, delay=0, use_elbow=True):
        self.input = cv.choice(input, 'tracker.input', SENSORS)
        self.mode = cv.choice(mode, 'tracker.mode', ('ideal', 'exact', 'affine'))
        self.camera = PinholeCamera(camera)
        self.geometry = geometry
        self.use_elbow = bool(use_elbow)
        self.blobs = MarkerTracker(camera, markers) if self.input == 'image' else None
        if self.mode == 'ideal':
            self.reconstruction = IdealReconstruction()
        elif self.mode == 'exact':
            self.reconstruction = ExactReconstruction(self.camera, geometry, phi0)
        else:
            self.reconstruction = AffineReconstruction(calibration, phi0)
        self.latency = Latency(delay)
        self._nan3 = np.full(3, math.nan)
        self.reset()

    def reset(self):
        """Forget the past: the next frame is frame 0 again (seeded with φ(0), latency line empty)."""
        self.reconstruction.reset()
        self.latency.reset()
        self.frames = 0

    def _delayed(self, phi, status):
        out = self.latency.push(np.append(phi, topics.FEATURE_STATUS[status]))
        return out[:3], _CODE_STATUS[float(out[3])]

    def refuse(self, reason, message, uv=None):
        """Result of a frame without φ (``reason`` a key of :data:`topics.LOST_REASONS`)."""
        self.reconstruction.mark_lost()
        self.frames += 1
        phi, status = self._delayed(self._nan3, 'lost')
        return FrameResult(phi=phi, status=status, frame_status='lost', reason=reason,
                           uv=np.full(4, math.nan) if uv is None else uv, residual=math.nan, phi_rec=self._nan3.copy(),
                           message=message)

    def frame(self, measurement):
        """φ and its status from one frame's measurement (image array, [u_E, v_E, u_T, v_T] px, or q rad).

        A measurement the tracker cannot read (wrong shape or type, non-finite) gives a lost frame with reason
        ``bad_input``; it never raises.
        """
        if self.mode == 'ideal':
            q = _float_array(measurement)
            if q is None or q.shape != (3,) or not np.all(np.isfinite(q)):
                return self.refuse('bad_input', f'joint angles must be 3 finite numbers, got {measurement!r}')
            self.frames += 1
            phi, status = self._delayed(q, 'ok')
            # no image: the markers are where the tracker's camera model puts them at φ = q
            return FrameResult(phi=phi, status=status, frame_status='ok', reason='none',
                               uv=self.camera.to_pixels(self.camera.features(q, self.geometry)), residual=0.0,
                               phi_rec=q.copy())
        partial = None
        try:
            if self.input == 'image':
                f = self.blobs.track(measurement)
            else:
                uv = _float_array(measurement)
                if uv is None or uv.shape != (4,) or not np.all(np.isfinite(uv)):
                    raise CommandError(f'features must be 4 finite pixel coordinates, got {measurement!r}')
                f = self.camera.from_pixels(uv)
        except CommandError as exc:
            return self.refuse('bad_input', str(exc))
        except FeatureLost as exc:
            partial = exc.partial
            uv = np.full(4, math.nan)
            if partial is not None:
                i = 0 if partial[0] == 'elbow' else 2
                uv[i:i + 2] = self.camera.to_pixels(partial[1])
            phi = None
            if self.use_elbow and partial is not None and partial[0] == 'elbow' and self.mode == 'exact':
                try:
                    phi = self.reconstruction.reconstruct_elbow(partial[1])
                except CommandError:                     # frame 0: the elbow alone cannot start
                    phi = None
            if phi is None:
                return self.refuse(exc.reason, str(exc), uv)
            self.frames += 1
            out, status = self._delayed(phi, 'elbow_only')
            return FrameResult(phi=out, status=status, frame_status='elbow_only', reason=exc.reason, uv=uv,
                               residual=math.nan, phi_rec=self._nan3.copy(), message=str(exc))
        phi = self.reconstruction.reconstruct(f)
        self.frames += 1
        out, status = self._delayed(phi, 'ok')
        return FrameResult(phi=out, status=status, frame_status='ok', reason='none', uv=self.camera.to_pixels(f),
                           residual=float(self.reconstruction.residual), phi_rec=phi.copy())


# -- the controller ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Answer:
    """The controller's answer to one φ: the command (torques, brake) and what it was computed from."""

    tau: np.ndarray
    fault: str
    phi_d: np.ndarray
    error: np.ndarray
    z: np.ndarray
    v_pot: float
    brake: bool = False

    def command(self):
        """The entries of :data:`topics.COMMAND_LABELS`: τ (V) and the brake flag."""
        return (*map(float, self.tau), 1.0 if self.brake else 0.0)

    def state_values(self, t_ref, active, phi, status_code):
        """The entries of :data:`topics.CONTROLLER_STATE_LABELS` after ``stamp``."""
        return (t_ref, 1.0 if active else 0.0, *phi, *self.phi_d, *self.error, *self.z, *self.command(), self.v_pot,
                status_code, topics.FAULT_CODES[self.fault])


def controller_potential(phi, phi_d, z, gains):
    """V_pot = P1(φ) − P1(φ_d) + Σ Ψ2j(z_j) (spec §7.2) with the controller's own gravity model, V·rad.

    The part of the Lyapunov function (23) the controller can evaluate: it has no velocity, so no kinetic energy.
    P1(φ) = Σ Ψ1j(φ̃_j) − φ̃ᵀĝ_φ(φ_d) + P̂(φ), P̂(φ) = ḡ(a4 sin φ2 + a5 sin(φ2+φ3)); equal to V − ½q̇ᵀMq̇ when
    ĝ matches the plant and φ = q.  NaN if φ or z is not finite.
    """
    scale = _DEG if gains.psi_unit == 'deg' else 1.0
    e = np.asarray(phi, dtype=float) - phi_d
    a4, a5 = gains.g_bar * gains.a4, gains.g_bar * gains.a5

    def pot(x):
        return a4 * math.sin(x[1]) + a5 * math.sin(x[1] + x[2])

    if not (np.all(np.isfinite(e)) and np.all(np.isfinite(z))):
        return math.nan
    return float(np.sum(sigmoid_integral(scale * e, gains.k1, gains.k2)) / scale
                 - e @ gravity_compensation(phi_d, gains) + pot(phi) - pot(phi_d)
                 + np.sum(sigmoid_integral(scale * np.asarray(z), gains.psi2_k1, gains.psi2_k2)) / scale)


class FrameController:
    """Law (15)–(18) at the camera rate, from φ only, with its safe output and its set-point source (spec §6).

    Parameters
    ----------
    gains : ControllerGains
    frame_rate : float
        frames/s; the filter (18) is discretised at 1/frame_rate.
    schedule : StepReference or HarmonicReference
        φ_d(t) of the scenario, t from the start.
    phi_d : sequence of 3 floats
        Set-point of the ``parameter`` source and the initial one of the ``topic`` source, rad.
    source : {'schedule', 'parameter', 'topic'}

    Notes
    -----
    Safe output: ĝ_φ(φ_d), the gravity-compensation torque of the current set-point (|τ| ≤ ḡ(a4 + a5) = 0.094 V
    for the chapter's numbers): it holds the arm at φ_d when it is there and does not let it fall as zero torque
    would.  It answers a lost frame, a φ that is not finite, and a φ the law refuses; the law's filter is left
    untouched, so the next valid φ continues from where the last one left it.
    """

    def __init__(self, gains, frame_rate, schedule, phi_d, source='schedule'):
        self.gains = gains
        self.Ts = 1.0 / frame_rate
        self.law = ImageSpaceController(gains, self.Ts)
        self.schedule = schedule
        self.source = cv.choice(source, 'reference.source', REFERENCE_SOURCES)
        self.phi_d_parameter = checked_phi_d(phi_d)
        self.phi_d_topic = self.phi_d_parameter.copy()
        self.active = False
        self._nan3 = np.full(3, math.nan)

    def start(self):
        """Run the law from the next φ: filter initialised with w_0 = −φ_0 (A16), t = 0 there."""
        self.law.reset()
        self.active = True

    def stop(self):
        """Idle: every φ is answered with the brakes on."""
        self.active = False

    def restart_filter(self):
        """After a gap in the φ stream: the next φ starts the filter again (z = 0, no derivative kick)."""
        self.law.reset()

    def phi_desired(self, t):
        """φ_d at frame time ``t`` (s since the start) from the current source, rad."""
        if self.source == 'schedule':
            return self.schedule(t)
        return (self.phi_d_parameter if self.source == 'parameter' else self.phi_d_topic).copy()

    def safe_torque(self, phi_d):
        """The safe output ĝ_φ(φ_d), V."""
        return gravity_compensation(phi_d, self.gains)

    def answer(self, t, phi, status):
        """The torque for frame time ``t`` (s) from φ (rad) with its feature status (a key or code).

        Returns
        -------
        Answer
            Idle (before :meth:`start`, after :meth:`stop`): brakes on, no torque.  Running: ``fault`` 'ok' when
            the law ran; otherwise the safe output with 'lost_feature' (status lost), 'rejected_phi' (a φ that is
            not 3 finite numbers, or an unknown status) or 'controller_refused'.
        """
        phi = np.asarray(phi, dtype=float)
        if not self.active:
            phi_d = self.phi_desired(0.0)
            return Answer(tau=np.zeros(3), fault='ok', phi_d=phi_d,
                          error=phi - phi_d if phi.shape == (3,) else self._nan3, z=self._nan3, v_pot=math.nan,
                          brake=True)
        phi_d = self.phi_desired(t)
        key = _CODE_STATUS.get(status, status) if not isinstance(status, str) else status
        fault = 'ok'
        if key == 'lost':
            fault = 'lost_feature'
        elif key not in ('ok', 'elbow_only') or phi.shape != (3,) or not np.all(np.isfinite(phi)):
            fault = 'rejected_phi'
        else:
            try:
                tau = self.law.update(t, phi, phi_d)
            except CommandError:
                fault = 'controller_refused'
        if fault != 'ok':
            tau = self.safe_torque(phi_d)
            z = self._nan3
        else:
            z = self.law.z.copy()
        error = phi - phi_d if phi.shape == (3,) else self._nan3
        return Answer(tau=tau, fault=fault, phi_d=phi_d, error=error, z=z,
                      v_pot=controller_potential(phi, phi_d, z, self.gains) if phi.shape == (3,) else math.nan)


# -- the three nodes in one process ------------------------------------------------------------------------------

def run_in_process(scenario, duration=None, timing=None):
    """The lock-step loop the three nodes run over ROS 2, in one process, with the same objects and messages'
    values: plant frame → tracker → controller → plant integrates (docs/interfaces.md).

    Parameters
    ----------
    scenario : robust_control_ros.scenario.Scenario
        A visual-servo scenario as ``load_scenario`` gives it (configured for its case).
    duration : float, optional
        s; default the case's duration.
    timing : list, optional
        Receives the time (s) the tracker and the controller took for each frame (the per-frame cost of part 6).

    Returns
    -------
    (VisualServoLog, dict)
        The log as :func:`robust_control_ros.visual_servo.report.log_from_rows` builds it from recorded topics,
        and the rows per topic (``plant_state``, ``features``, ``controller_state``: lists of label -> value).
    """
    from robust_control_ros.visual_servo.report import log_from_rows
    params = scenario.node_parameters()
    plant = build_plant(params['plant_simulator'])
    tracker = build_tracker(params['feature_tracker'])
    controller = build_controller(params['visual_servo_controller'])
    cfg = ros_run_config(scenario.detail, scenario.ros)
    duration = cfg.duration if duration is None else duration
    n = int(round(duration * cfg.frame_rate))
    period_ns = int(round(1e9 / cfg.frame_rate))
    rows = {'plant_state': [], 'features': [], 'controller_state': []}
    controller.start()      # running from frame 0; over ROS the braked frames before the start are not recorded
    for k in range(n):
        stamp = k * period_ns * 1e-9
        measurement = plant.measurement()
        t0 = time.perf_counter()
        result = tracker.frame(measurement)
        t_ref = round(k * period_ns * 1e-9 / controller.Ts) * controller.Ts
        answer = controller.answer(t_ref, result.phi, result.status)
        if timing is not None:
            timing.append(time.perf_counter() - t0)
        rows['features'].append(dict(zip(topics.FEATURE_LABELS, (stamp, *map(float, result.feature_values())))))
        status = topics.FEATURE_STATUS[result.status]
        rows['controller_state'].append(dict(zip(topics.CONTROLLER_STATE_LABELS, (stamp, *map(
            float, answer.state_values(t_ref, True, result.phi, status))))))
        rows['plant_state'].append(dict(zip(topics.PLANT_STATE_LABELS,
                                            (stamp, *map(float, plant.step(answer.tau, answer.brake))))))
    log = log_from_rows(rows['plant_state'], rows['controller_state'], rows['features'], cfg, duration=duration)[0]
    return log, rows


def frame_cost(scenario='visual_servo_s1', duration=None):
    """Per-frame compute time of tracking + reconstruction + control on a scenario's frames, µs.

    Measured in :func:`run_in_process` around the tracker's and the controller's work per frame (the image is
    rendered before, outside the timing).  ``python -c "from robust_control_ros.visual_servo.configure import
    frame_cost; print(frame_cost())"``.

    Returns
    -------
    dict
        ``frames``, ``mean_us``, ``p50_us``, ``p99_us``, ``max_us``, and the run's ``frames_lost``.
    """
    from robust_control_ros.scenario import load_scenario
    timing = []
    log, _ = run_in_process(load_scenario(scenario), duration=duration, timing=timing)
    us = np.array(timing) * 1e6
    return {'frames': len(us), 'mean_us': round(float(us.mean()), 1), 'p50_us': round(float(np.median(us)), 1),
            'p99_us': round(float(np.percentile(us, 99)), 1), 'max_us': round(float(us.max()), 1),
            'frames_lost': int(np.count_nonzero(log.lost))}
