"""The arm and its camera as the plant simulator runs them, one camera frame per period, no rclpy.

The plant simulator's ``visual_servo`` model (:mod:`robust_control_ros.ros.plants.visual_servo`) and the composed
loop (:mod:`robust_control_ros.ros.loop_worker`) both drive this object: the camera's measurement of frame k,
the check of a command (three torques and a brake flag), and the frame integrated with it.
"""
import math

import numpy as np

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError
from robust_control_ros.visual_servo import topics
from robust_control_ros.visual_servo.configure import build_plant, camera_of, resolve_plant

__all__ = ['SAFE', 'measurement_topic', 'measurement_words', 'checked_command', 'SimulatedArmCamera']

#: The safe command: brakes on, no torque (τ1, τ2, τ3 in V, brake).
SAFE = (0.0, 0.0, 0.0, 1.0)


def measurement_topic(sensor, camera):
    """The topic of the camera's measurement by ``plant.sensor`` and its width in a composed loop's frames, in
    float64 words: an image travels as its bytes, 8 to a word (320·240/8 = 9600); ``camera_features`` as its
    labelled row (the stamp's two fields and the four pixel coordinates); ``joint_states`` as q."""
    if sensor == 'image':
        return 'image', camera.width * camera.height // 8
    if sensor == 'features':
        return 'camera_features', len(topics.CAMERA_FEATURE_LABELS)
    return 'joint_states', len(topics.JOINT_NAMES)


def measurement_words(measurement, sensor, stamp_ns):
    """One frame's measurement as the float64 words of :func:`measurement_topic`."""
    if sensor == 'image':
        return np.ascontiguousarray(measurement, dtype=np.uint8).reshape(-1).view(np.float64)
    if sensor == 'features':
        return (float(stamp_ns // 1_000_000_000), float(stamp_ns % 1_000_000_000), *map(float, measurement))
    return tuple(map(float, measurement))


def checked_command(command, limit):
    """``(τ1, τ2, τ3, brake)`` as floats, or CommandError naming the entry: a torque that is not finite or beyond
    ``limit`` (V), or a brake flag other than 0 or 1."""
    c = [float(v) for v in command]
    if len(c) != len(topics.COMMAND_LABELS):
        raise CommandError(f'commands: {len(c)} values, expected {", ".join(topics.COMMAND_LABELS)}')
    for name, value in zip(topics.COMMAND_LABELS, c):
        if not math.isfinite(value):
            raise CommandError(f'commands.{name} = {value!r} is not finite')
    worst = int(np.argmax(np.abs(c[:3])))
    if abs(c[worst]) > limit:
        raise CommandError(f'commands.{topics.COMMAND_LABELS[worst]} = {c[worst]:g} V is beyond '
                           f'plant.torque_limit {limit:g} V')
    if c[3] not in (0.0, 1.0):
        raise CommandError(f'commands.brake = {c[3]:g} must be 0 (apply the torques) or 1 (hold the arm)')
    return tuple(c)


class SimulatedArmCamera:
    """:class:`~robust_control_ros.visual_servo.frames.ArmCamera` behind the plant simulator's rules.

    Parameters
    ----------
    values : dict
        The plant simulator's flat parameters (``plant.*``, ``params``-like sections of the arm and camera).
    report : callable
        ``report(key, text)``: a warning for the plant's /diagnostics (a divergence).
    """

    def __init__(self, values, report):
        self.config = resolve_plant(unflatten(values, 'plant'))
        self.arm = build_plant(values)
        self.camera = camera_of(values)
        build_plant(values).step((0.0, 0.0, 0.0))  # compile the integrator (numba) now
        self.period = 1.0 / self.config['frame_rate']
        self.sensor = self.config['sensor']
        self.limit = self.config['torque_limit']
        self._report = report
        self.reset_requested = False
        self._reported_divergence = False

    def check_command(self, command):
        """The command as floats; CommandError for one the plant refuses (:func:`checked_command`)."""
        return checked_command(command, self.limit)

    def measure(self):
        """The camera's measurement of this frame (image array, marker pixels or q) and whether a pending reset
        took effect with it."""
        reset = self.reset_requested
        if reset:
            self.reset_requested = False
            self._reported_divergence = False
            self.arm.reset()
        return self.arm.measurement(), reset

    def step(self, command, stamp_ns):
        """Integrate the frame with ``command`` held (brake flag 1: held at rest); the ``plant_state`` row."""
        row = self.arm.step(command[:3], brake=command[3] != 0.0)
        if self.arm.diverged and not self._reported_divergence:
            self._reported_divergence = True
            self._report('plant_diverged', f'{self.arm.divergence}; parked at q(0), call ~/reset')
        return (stamp_ns * 1e-9, *row)
