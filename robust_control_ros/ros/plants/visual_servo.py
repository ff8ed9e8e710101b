"""The 3-DOF arm and its fixed camera behind the plant simulator's topics
(:mod:`robust_control_ros.nodes.plant_simulator`).

One period is one camera frame (50 Hz in the chapter): the model publishes what the camera sees at t_k — a
rendered ``sensor_msgs/Image`` (mono8, 320×240, the two markers as blobs) with its ``sensor_msgs/CameraInfo``,
or, by ``plant.sensor``, the marker positions of an idealised detector (``camera_features``) or the true joint
angles (``joint_states``, for the ideal measurement) — then, once the torque answering that frame has come
(lock-step, plant-time stamps), integrates the frame with the torque held, ``plant.n_sub`` RK4 sub-steps (1 kHz at
50 Hz).  The ground truth of each frame goes out on ``plant_state`` once the loop is closed — from the first
command received on — so a run recorded from then on starts with every node answering (before, the arm waits
braked at q(0) and there is nothing to record).

A command is three torques and a brake flag (:data:`robust_control_ros.visual_servo.topics.COMMAND_LABELS`): with
the brake on the arm is held at rest where it is.  The arm waits braked at q(0) with its time at 0 until the first
frame with torques (:class:`robust_control_ros.visual_servo.frames.ArmCamera`), so the controller's first frame
is frame 0 of the batch loop; ``~/reset`` (std_srvs/Trigger) puts it back there from the next frame.  A command
that is not four finite numbers, has a torque beyond ``plant.torque_limit`` or a brake flag other than 0 or 1 is
refused, and so is silence for ``plant.command_timeout``: the brakes hold the arm (the safe command).
"""
import numpy as np
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.ros.composed import answer_plant_reset
from robust_control_ros.ros.conversions import from_multiarray, ns_to_stamp, to_joint_state, to_multiarray
from robust_control_ros.ros.qos import PUBLISH_QOS
from robust_control_ros.visual_servo import topics
from robust_control_ros.visual_servo.simulated_plant import SAFE, SimulatedArmCamera

__all__ = ('camera_info', 'image_message', 'composed_outputs', 'ImageBatch', 'VisualServoPlantModel')


def camera_info(params, stamp):
    """``sensor_msgs/CameraInfo`` of the camera: pinhole intrinsics f = αλ px, principal point (u0, v0), no
    distortion.  The chapter's projection scales by λ/(λ − X3) where the pinhole of CameraInfo has λ/(−X3): they
    differ by λ/D = 0.45 % at the 2 m of the scene (spec A11)."""
    msg = CameraInfo()
    msg.header.stamp = stamp
    msg.header.frame_id = topics.CAMERA_FRAME
    msg.width, msg.height = params.width, params.height
    f = params.alpha * params.focal_length
    msg.distortion_model = 'plumb_bob'
    msg.d = [0.0] * 5
    msg.k = [f, 0.0, float(params.u0), 0.0, f, float(params.v0), 0.0, 0.0, 1.0]
    msg.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    msg.p = [f, 0.0, float(params.u0), 0.0, 0.0, f, float(params.v0), 0.0, 0.0, 0.0, 1.0, 0.0]
    return msg


class VisualServoPlantModel:
    """Arm and camera (robust_control_ros/visual_servo/plant.py, camera.py); command (τ1, τ2, τ3 in V, brake), safe command: brakes on, no torque."""

    safe_command = SAFE
    #: stamps in plant time: frame times stay exact when a round trip takes longer than a frame
    plant_clock = True

    def __init__(self, node, values, publish_qos, composed=None):
        self.node = node
        self.core = SimulatedArmCamera(values, lambda key, text: node.diagnostics.fault(key, text))
        self.config = self.core.config
        self.arm = self.core.arm
        self.camera = self.core.camera
        self.period = self.core.period
        self.command_wait = self.config['command_wait']
        self.command_timeout = self.config['command_timeout']
        self.limit = self.config['torque_limit']
        self.composed = composed
        self._loop_closed = False      # a command has come: plant -> tracker -> controller -> plant all connected
        sensor = self.config['sensor']
        if composed is not None:        # the loop process runs the arm; observers get its frames as they come
            composed_outputs(node, composed, sensor, self.camera)
        elif sensor == 'image':
            self.image_pub = node.create_publisher(Image, 'image', publish_qos)
            self.info_pub = node.create_publisher(CameraInfo, 'camera_info', publish_qos)
            self._image = image_message(self.camera)
        elif sensor == 'features':
            self.feature_pub = node.create_publisher(Float64MultiArray, 'camera_features', publish_qos)
        else:
            self.joint_pub = node.create_publisher(JointState, 'joint_states', publish_qos)
        if composed is None:
            self.state_pub = node.create_publisher(Float64MultiArray, 'plant_state', publish_qos)
        node.create_service(Trigger, '~/reset', self.on_reset)

    def describe(self):
        return (f'visual-servo arm (RK4, {self.config["n_sub"]} sub-steps per frame) with camera output '
                f'{self.config["sensor"]}, braked at q(0) until the first frame with torques')

    def on_reset(self, request, response):
        return answer_plant_reset(response, self.composed, self.core,
                                  'arm back to q(0), braked until the next torque, t = 0, from the next frame')

    def decode_command(self, msg):
        self._loop_closed = True
        return self.core.check_command(from_multiarray(msg, len(topics.COMMAND_LABELS), field='commands',
                                                       labels=topics.COMMAND_LABELS))

    def check_command(self, command):
        """The command as floats; CommandError for one the plant refuses."""
        return self.core.check_command(command)

    def publish_measurement(self, stamp_ns):
        m, reset = self.core.measure()
        if reset:
            self.node.restart_counts()
        stamp = ns_to_stamp(stamp_ns)
        sensor = self.config['sensor']
        if sensor == 'image':
            self._image.header.stamp = stamp
            self._image.data = m.tobytes()
            self.image_pub.publish(self._image)
            self.info_pub.publish(camera_info(self.camera, stamp))
        elif sensor == 'features':
            self.feature_pub.publish(to_multiarray([stamp.sec, stamp.nanosec, *m], topics.CAMERA_FEATURE_LABELS))
        else:
            self.joint_pub.publish(to_joint_state(stamp, topics.JOINT_NAMES, position=m))

    def step(self, command, stamp_ns):
        row = self.core.step(command, stamp_ns)
        if self._loop_closed:
            self.state_pub.publish(to_multiarray(row, topics.PLANT_STATE_LABELS))


def image_message(camera):
    """An empty mono8 ``sensor_msgs/Image`` of the camera (the data and stamp are filled per frame)."""
    msg = Image()
    msg.header.frame_id = topics.CAMERA_FRAME
    msg.height, msg.width = camera.height, camera.width
    msg.encoding = topics.IMAGE_ENCODING
    msg.is_bigendian = 0
    msg.step = camera.width
    return msg


def composed_outputs(node, composed, sensor, camera):
    """The plant simulator's publishers in a composed loop: the camera's measurement and ``plant_state``."""
    if sensor == 'image':
        composed.add_output('image', ImageBatch(node, camera))
    elif sensor == 'features':
        composed.batch(node, 'camera_features', topics.CAMERA_FEATURE_LABELS)
    else:
        composed.joint_batch(node, 'joint_states', topics.JOINT_NAMES)
    composed.batch(node, 'plant_state', topics.PLANT_STATE_LABELS)


class ImageBatch:
    """The camera frames of a composed loop: each sample is a mono8 image as 8-byte words, published as a
    ``sensor_msgs/Image`` with its ``sensor_msgs/CameraInfo``, one message per frame, stamped with the frame."""

    stamped = True

    def __init__(self, node, camera):
        self.image_pub = node.create_publisher(Image, 'image', PUBLISH_QOS)
        self.info_pub = node.create_publisher(CameraInfo, 'camera_info', PUBLISH_QOS)
        self.camera = camera
        self.msg = image_message(camera)
        self.width = camera.width * camera.height // 8
        self.period_ns = int(round(1e9 / camera.frame_rate))

    def send(self, taken):
        """Publish ``(count, first stamp ns, values)``: ``count`` frames of :attr:`width` words each."""
        count, stamp_ns, values = taken
        raw = np.frombuffer(values, dtype=np.float64).view(np.uint8)
        size = self.camera.width * self.camera.height
        for i in range(count):
            stamp = ns_to_stamp(stamp_ns + i * self.period_ns)
            self.msg.header.stamp = stamp
            self.msg.data = raw[i * size:(i + 1) * size].tobytes()
            self.image_pub.publish(self.msg)
            self.info_pub.publish(camera_info(self.camera, stamp))
