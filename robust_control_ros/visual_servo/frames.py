"""What each visual-servo node does with one camera frame, as plain objects (no rclpy): the plant simulator's arm and
camera (:class:`ArmCamera`), the feature tracker (:class:`FrameTracker`) and the controller (:class:`FrameController`).

:mod:`robust_control_ros.visual_servo.configure` builds them from the nodes' parameters; the nodes, the composed
loop and :mod:`robust_control_ros.visual_servo.frame_loop` (the three in one process) drive them.
"""
import array
import math
from dataclasses import dataclass

import numpy as np

from robust_control_ros import config_values as cv
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.visual_servo import topics
from robust_control_ros.visual_servo.camera import PinholeCamera
from robust_control_ros.visual_servo.controller import ImageSpaceController, gravity_compensation
from robust_control_ros.visual_servo.image import MarkerRenderer
from robust_control_ros.visual_servo.lyapunov import sigmoid_integral
from robust_control_ros.visual_servo.measurement import FeatureImperfections, Latency
from robust_control_ros.visual_servo.plant import ArmPlant, PlantDiverged
from robust_control_ros.visual_servo.reconstruction import AffineReconstruction, ExactReconstruction, IdealReconstruction
from robust_control_ros.visual_servo.tracking import FeatureLost, MarkerTracker

__all__ = ['SENSORS', 'REFERENCE_SOURCES', 'checked_phi_d', 'ArmCamera', 'FrameResult', 'FrameTracker', 'Answer',
           'controller_potential', 'FrameController']

#: What the plant's camera delivers (see the module docstring).
SENSORS = ('image', 'features', 'joints')

#: Where the controller takes φ_d from: the scenario's schedule (time from the start), the parameter
#: ``reference.phi_d`` or the ``reference`` topic (starting from ``reference.phi_d``); changeable at run time.
REFERENCE_SOURCES = ('schedule', 'parameter', 'topic')
_DEG = 180.0 / math.pi
_CODE_STATUS = {code: name for name, code in topics.FEATURE_STATUS.items()}


def _vector(value, field, n=3, **limits):
    if isinstance(value, (np.ndarray, array.array)):   # numpy, or a ROS double array
        value = list(value)
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ConfigError(field, f'must be a list of {n} numbers, got {value!r}')
    return tuple(cv.number(v, f'{field}[{i}]', **limits) for i, v in enumerate(value))


def checked_phi_d(value, field='reference.phi_d'):
    """φ_d as a float array of 3 finite angles in ±100 rad; ConfigError naming ``field`` otherwise."""
    return np.array(_vector(value, field, lo=-100.0, hi=100.0, unit='rad'))


# -- the plant simulator's arm and camera ------------------------------------------------------------------------

class ArmCamera:
    """The arm (chapter eq. (1)) and the fixed camera (eq. (8)), one camera frame at a time, as the plant simulator runs
    them.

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
        RK4 sub-steps per frame (20 at 50 Hz: 1 kHz joint dynamics).
    q0 : sequence of 3 floats
        Initial (and reset) pose, rad; q̇(0) = 0.
    quant, noise, seed
        Feature imperfections of the ``features`` sensor (px; measurement.py conventions).

    Notes
    -----
    Brakes (the package's own): each frame is either integrated with the torques or held by the arm's brakes (at rest
    where it is, no torque). From construction and after :meth:`reset` the arm waits braked at q(0) with its time at 0;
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
    """Markers in the camera frame → features → φ, with the status the controller needs.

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
        What the calibration image gave (``affine``).
    phi0 : sequence of 3 floats
        The known initial pose, rad: the seed of frame 0 (from the calibration pose the
        solve would converge to the mirror-image alias).
    delay : int
        Frames of latency between the frame and the φ handed on (S3; the status travels with φ).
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
    """V_pot = P1(φ) − P1(φ_d) + Σ Ψ2j(z_j) ((22)–(23) corrected) with the controller's own gravity model, V·rad.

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
    """Law (15)–(18) at the camera rate, from φ only, with its safe output and its set-point source.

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
        """Run the law from the next φ: filter initialised with w_0 = −φ_0 (z_0 = 0), t = 0 there."""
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
