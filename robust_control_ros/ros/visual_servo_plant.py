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
frame with torques (:class:`robust_control_ros.visual_servo.configure.ArmCamera`), so the controller's first frame
is frame 0 of the batch loop; ``~/reset`` (std_srvs/Trigger) puts it back there from the next frame.  A command
that is not four finite numbers, has a torque beyond ``plant.torque_limit`` or a brake flag other than 0 or 1 is
refused, and so is silence for ``plant.command_timeout``: the brakes hold the arm (the safe command).
"""
import numpy as np
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.errors import CommandError
from robust_control_ros.ros.conversions import from_multiarray, ns_to_stamp, to_joint_state, to_multiarray
from robust_control_ros.visual_servo import topics
from robust_control_ros.visual_servo.configure import build_plant, camera_of, resolve_plant
from robust_control_ros.config_values import unflatten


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
    """Arm (spec §3) and camera (§4.2); command (τ1, τ2, τ3 in V, brake), safe command: brakes on, no torque."""

    safe_command = (0.0, 0.0, 0.0, 1.0)
    #: stamps in plant time: frame times stay exact when a round trip takes longer than a frame
    plant_clock = True

    def __init__(self, node, values, publish_qos):
        self.node = node
        self.config = resolve_plant(unflatten(values, 'plant'))
        self.arm = build_plant(values)
        self.camera = camera_of(values)
        build_plant(values).step((0.0, 0.0, 0.0))  # compile the integrator (numba) now
        self.period = 1.0 / self.config['frame_rate']
        self.command_wait = self.config['command_wait']
        self.command_timeout = self.config['command_timeout']
        self.limit = self.config['torque_limit']
        self._reset_requested = False
        self._reported_divergence = False
        self._loop_closed = False      # a command has come: plant -> tracker -> controller -> plant all connected
        sensor = self.config['sensor']
        if sensor == 'image':
            self.image_pub = node.create_publisher(Image, 'image', publish_qos)
            self.info_pub = node.create_publisher(CameraInfo, 'camera_info', publish_qos)
            self._image = Image()
            self._image.header.frame_id = topics.CAMERA_FRAME
            self._image.height, self._image.width = self.camera.height, self.camera.width
            self._image.encoding = topics.IMAGE_ENCODING
            self._image.is_bigendian = 0
            self._image.step = self.camera.width
        elif sensor == 'features':
            self.feature_pub = node.create_publisher(Float64MultiArray, 'camera_features', publish_qos)
        else:
            self.joint_pub = node.create_publisher(JointState, 'joint_states', publish_qos)
        self.state_pub = node.create_publisher(Float64MultiArray, 'plant_state', publish_qos)
        node.create_service(Trigger, '~/reset', self.on_reset)

    def describe(self):
        return (f'visual-servo arm (RK4, {self.config["n_sub"]} sub-steps per frame) with camera output '
                f'{self.config["sensor"]}, braked at q(0) until the first frame with torques')

    def on_reset(self, request, response):
        self._reset_requested = True
        response.success = True
        response.message = 'arm back to q(0), braked until the next torque, t = 0, from the next frame'
        return response

    def decode_command(self, msg):
        self._loop_closed = True
        c = from_multiarray(msg, len(topics.COMMAND_LABELS), field='commands', labels=topics.COMMAND_LABELS)
        worst = int(np.argmax(np.abs(c[:3])))
        if abs(c[worst]) > self.limit:
            raise CommandError(f'commands.{topics.COMMAND_LABELS[worst]} = {c[worst]:g} V is beyond '
                               f'plant.torque_limit {self.limit:g} V')
        if c[3] not in (0.0, 1.0):
            raise CommandError(f'commands.brake = {c[3]:g} must be 0 (apply the torques) or 1 (hold the arm)')
        return (float(c[0]), float(c[1]), float(c[2]), float(c[3]))

    def publish_measurement(self, stamp_ns):
        if self._reset_requested:
            self._reset_requested = False
            self._reported_divergence = False
            self.arm.reset()
            self.node.restart_counts()
        stamp = ns_to_stamp(stamp_ns)
        m = self.arm.measurement()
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
        row = self.arm.step(command[:3], brake=command[3] != 0.0)
        if self.arm.diverged and not self._reported_divergence:
            self._reported_divergence = True
            self.node.diagnostics.fault('plant_diverged', f'{self.arm.divergence}; parked at q(0), call ~/reset')
        if self._loop_closed:
            self.state_pub.publish(to_multiarray([stamp_ns * 1e-9, *row], topics.PLANT_STATE_LABELS))
