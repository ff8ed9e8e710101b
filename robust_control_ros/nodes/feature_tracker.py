"""feature_tracker: the markers in each camera frame, their pixel coordinates and the joint image angles φ.

Each frame on ``image`` (sensor_msgs/Image, mono8) is thresholded, its blobs labelled and their coverage-weighted
centroids taken (sub-pixel); the larger blob is the elbow marker, the smaller the tip.  From the two centroids φ
is reconstructed (``tracker.mode``: ``exact`` Gauss–Newton on the full camera model, seeded at frame 0 with the
known q(0), the package's seed since the chapter gives none; or the chapter-like ``affine``).  With
``tracker.input`` ``features`` the marker positions come ready on ``camera_features``; with ``joints`` (mode ``ideal``) φ = q is read from ``joint_states``,
bypassing the camera.

Out, one message each per frame, stamped with the frame's stamp: ``features`` (the marker pixel coordinates, the
frame's status and reason, the reconstruction) and ``phi`` (sensor_msgs/JointState: φ1…φ3 and
``feature_status``).  A frame that does not give both markers is never guessed over: the tracker reports it on
/diagnostics (``fault.no_marker``, ``fault.merged``, ``fault.border``, ``fault.ambiguous``, ``fault.bad_input``)
and publishes φ as NaN with status ``lost`` — so the controller applies its safe output for that frame and the
plant still gets its answer in lock-step — unless only the elbow was seen and ``tracker.use_elbow`` is set: then
φ1, φ2 come from the elbow and φ3 is extrapolated (status ``elbow_only``).  ``~/reset`` (std_srvs/Trigger)
seeds the next frame with q(0) again.
"""
import math
import time

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError
from robust_control_ros.ros.conversions import from_joint_state, from_multiarray, stamp_to_ns, to_multiarray
from robust_control_ros.ros.diagnostics import DiagnosticsReporter, locked_subscription, scenario_peers
from robust_control_ros.ros.node_main import DEFERRED_SERVICES, main_for, open_services
from robust_control_ros.ros.qos import CONTROL_QOS, PUBLISH_QOS
from robust_control_ros.ros.scenario_params import declare_scenario_parameters
from robust_control_ros.ros.timing import LoopStats
from robust_control_ros.ros.watchdog import InputWatchdog
from robust_control_ros.visual_servo import topics
from robust_control_ros.visual_servo.configure import build_tracker, camera_of, geometry_of, markers_of, resolve_tracker
from robust_control_ros.visual_servo.image import MarkerRenderer

__all__ = ['FeatureTracker', 'main']


def image_array(msg, width, height):
    """The mono8 pixels of a ``sensor_msgs/Image`` as a (height, width) uint8 array (a view, no copy).

    Raises
    ------
    CommandError
        For another encoding, size or row step, or a data length that does not match.
    """
    if msg.encoding != topics.IMAGE_ENCODING:
        raise CommandError(f'image: encoding {msg.encoding!r}, expected {topics.IMAGE_ENCODING!r}')
    if (msg.width, msg.height) != (width, height):
        raise CommandError(f'image: {msg.width}x{msg.height} px, expected the camera\'s {width}x{height}')
    if msg.step != width or len(msg.data) != width * height:
        raise CommandError(f'image: step {msg.step} and {len(msg.data)} bytes do not make a {width}x{height} '
                           'mono8 frame')
    return np.frombuffer(msg.data, dtype=np.uint8).reshape(height, width)


class FeatureTracker(Node):
    """ROS adapter of :class:`robust_control_ros.visual_servo.configure.FrameTracker`.

    Parameters
    ----------
    composed : robust_control_ros.ros.composed.ComposedLoop, optional
        The tracker of a composed loop: the loop process tracks each frame between the camera and the controller
        (:class:`robust_control_ros.visual_servo.supervised.TrackedController`); this node keeps ``~/reset``,
        its parameters and diagnostics, and publishes ``phi`` and ``features`` as the loop sends them; no
        subscription.  None (default): a node of its own on topics.
    """

    def __init__(self, composed=None):
        super().__init__('feature_tracker', **DEFERRED_SERVICES)
        scenario, values = declare_scenario_parameters(
            self, 'feature_tracker', read_only_prefixes=('geometry.', 'camera.', 'markers.', 'calibration.',
                                                         'tracker.'))
        self.parameter_values = values
        self.composed = composed
        self.config = resolve_tracker(unflatten(values, 'tracker'))
        self.core = build_tracker(values)
        self.camera = camera_of(values)
        source = self.config['input']
        self.diagnostics = DiagnosticsReporter(self, 'tracker')
        self.source_lock = None
        if composed is None:
            self.phi_pub = self.create_publisher(JointState, 'phi', PUBLISH_QOS)
            self.feature_pub = self.create_publisher(Float64MultiArray, 'features', PUBLISH_QOS)
            msg_type, topic, callback = {'image': (Image, 'image', self.on_image),
                                         'features': (Float64MultiArray, 'camera_features', self.on_features)
                                         }.get(source, (JointState, 'joint_states', self.on_joints))
            self.source_lock = locked_subscription(self, self.diagnostics, msg_type, topic, callback, CONTROL_QOS,
                                                   scenario_peers(self, scenario))
        else:
            composed.joint_batch(self, 'phi', list(topics.PHI_NAMES) + [topics.STATUS_NAME])
            composed.batch(self, 'features', topics.FEATURE_LABELS)
            composed.attach('tracker', self.diagnostics)
        self.watchdog = InputWatchdog(source if source != 'features' else 'camera_features',
                                      self.config['input_timeout'], armed=False)
        self.stats = LoopStats(1.0 / self.camera.frame_rate) if composed is None else composed.stats
        self.diagnostics.add_loop('frame', self.stats)
        if composed is None:
            self.diagnostics.add_watchdog(self.watchdog)
        self._reset_requested = False
        self._counts = {'frames': 0, 'frames_lost': 0, 'frames_elbow_only': 0}
        # one message object per topic, refilled each frame
        self._phi_msg = JointState()
        self._phi_msg.name = list(topics.PHI_NAMES) + [topics.STATUS_NAME]
        self._feature_msg = to_multiarray([math.nan] * len(topics.FEATURE_LABELS), topics.FEATURE_LABELS)
        self._warm_up(values)
        open_services(self, ((Trigger, '~/reset', self.on_reset),), hold=composed is not None)
        self.get_logger().info(f'{self.config["mode"]} reconstruction from {source}, delay {self.config["delay"]} '
                               f'frames, scenario {scenario.name}')

    def _warm_up(self, values):
        """Track and reconstruct one frame of the arm at q(0) on a throwaway copy, so the first real frame is not
        slowed by first-call costs."""
        spare = build_tracker(values)
        q0 = np.array(self.config['phi0'])
        if self.config['input'] == 'joints':
            spare.frame(q0)
            return
        renderer = MarkerRenderer(spare.camera, geometry_of(values), markers_of(values))
        frame = renderer.render(q0)
        spare.frame(frame if self.config['input'] == 'image' else spare.camera.to_pixels(
            spare.camera.features(q0, spare.geometry)))

    def on_reset(self, request, response):
        if self.source_lock is not None:        # the input's publisher is chosen anew
            self.source_lock.reset()
        if self.composed is not None:
            try:
                self.composed.call('controller', 'reset_tracker')
            except (TimeoutError, RuntimeError) as exc:
                response.success, response.message = False, str(exc)
                return response
        self._reset_requested = True
        response.success = True
        response.message = 'the next frame is frame 0 again (seeded with q(0))'
        return response

    # -- inputs ------------------------------------------------------------------------------------------------
    def on_image(self, msg):
        wake_ns = time.monotonic_ns()
        try:
            measurement = image_array(msg, self.camera.width, self.camera.height)
        except CommandError as exc:
            measurement = exc
        self._frame(msg.header.stamp, measurement, wake_ns)

    def on_features(self, msg):
        wake_ns = time.monotonic_ns()
        labels = topics.CAMERA_FEATURE_LABELS
        data = np.asarray(msg.data, dtype=float)
        stamp = self.get_clock().now().to_msg()
        if data.size == len(labels) and np.all(np.isfinite(data[:2])):
            stamp = Time(sec=int(data[0]), nanosec=int(data[1]))
        try:
            measurement = from_multiarray(msg, len(labels), field='camera_features', labels=labels)[2:]
        except CommandError as exc:
            measurement = exc
        self._frame(stamp, measurement, wake_ns)

    def on_joints(self, msg):
        wake_ns = time.monotonic_ns()
        try:
            measurement, _, _ = from_joint_state(msg, topics.JOINT_NAMES)
        except CommandError as exc:
            measurement = exc
        self._frame(msg.header.stamp, measurement, wake_ns)

    # -- the frame ---------------------------------------------------------------------------------------------
    def _frame(self, stamp, measurement, wake_ns):
        self.watchdog.feed(time.monotonic())
        if self._reset_requested:
            self._reset_requested = False
            self.core.reset()
        if isinstance(measurement, CommandError):
            result = self.core.refuse('bad_input', str(measurement))
        else:
            result = self.core.frame(measurement)
        self._counts['frames'] += 1
        if result.frame_status != 'ok':
            self._counts['frames_lost'] += 1
            if result.frame_status == 'elbow_only':
                self._counts['frames_elbow_only'] += 1
            what = ('phi1, phi2 from the elbow, phi3 extrapolated' if result.frame_status == 'elbow_only'
                    else 'no phi for this frame (the controller applies its safe output)')
            self.diagnostics.fault(result.reason, f'{result.message}; {what}')
        self._phi_msg.header.stamp = stamp
        self._phi_msg.position = [float(v) for v in result.phi] + [topics.FEATURE_STATUS[result.status]]
        self.phi_pub.publish(self._phi_msg)
        self._feature_msg.data = [stamp_to_ns(stamp) * 1e-9, *map(float, result.feature_values())]
        self.feature_pub.publish(self._feature_msg)
        self.stats.record(wake_ns, wake_ns, time.monotonic_ns())
        for key, value in self._counts.items():
            self.diagnostics.set_value(key, value)


main = main_for(FeatureTracker)

if __name__ == '__main__':
    main()
