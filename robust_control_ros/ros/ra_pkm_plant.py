"""The RA-PKM behind the plant simulator's topics (:mod:`robust_control_ros.nodes.plant_simulator`).

The mechanism of :class:`robust_control_ros.ra_pkm.plant.RaPkmPlant` integrates the held torques over each
period (RK4, ``plant.n_sub`` steps); the encoders report the actuated angles with the scenario's offsets and
quantisation.  Lock-step with plant-time stamps (:mod:`robust_control_ros.lockstep`); ``~/reset`` puts the
end-effector back to ``plant.x0`` at rest with t = 0.  A plant that leaves its workspace is reported and parked.
"""
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError
from robust_control_ros.ra_pkm import topics
from robust_control_ros.ra_pkm.configure import build_plant, resolve_plant
from robust_control_ros.ra_pkm.plant import PlantLeftWorkspace
from robust_control_ros.ros.conversions import from_multiarray, ns_to_stamp, to_joint_state, to_multiarray


class RaPkmPlantModel:
    """3-RRR mechanism with encoders; command c (3, N·m), safe command zero torque."""

    safe_command = np.zeros(3)
    plant_clock = True

    def __init__(self, node, values, publish_qos):
        self.node = node
        self.model = unflatten(values, 'model')
        self.config = resolve_plant(unflatten(values, 'plant'))
        self.plant = build_plant(self.model, self.config)
        build_plant(self.model, self.config).step(np.zeros(3), self.config['Ts'])  # compile (numba) now
        self.period = self.config['Ts']
        self.command_wait = self.config['command_wait']
        self.command_timeout = self.config['command_timeout']
        self.limit = self.config['drive_limit']
        self._reset_requested = False
        self._left = False
        self._applied = np.zeros(3)
        self.joint_pub = node.create_publisher(JointState, 'joint_states', publish_qos)
        self.state_pub = node.create_publisher(Float64MultiArray, 'plant_state', publish_qos)
        node.create_service(Trigger, '~/reset', self.on_reset)

    def describe(self):
        return (f'RA-PKM plant (RK4, {self.config["n_sub"]} steps per period, encoder offsets '
                f'{list(self.config["offset"])} rad, quantisation {self.config["quantization"]:g} rad)')

    def on_reset(self, request, response):
        self._reset_requested = True
        response.success = True
        response.message = f'end-effector back to x0 = {list(self.config["x0"])} m at rest, t = 0, at the next period'
        return response

    def decode_command(self, msg):
        c = from_multiarray(msg, len(topics.COMMAND_LABELS), field='commands')
        worst = int(np.argmax(np.abs(c)))
        if abs(c[worst]) > self.limit:
            raise CommandError(f'commands.{topics.COMMAND_LABELS[worst]} = {c[worst]:g} N m is beyond '
                               f'plant.drive_limit {self.limit:g} N m')
        return c

    def publish_measurement(self, stamp_ns):
        if self._reset_requested:
            self._reset_requested = False
            self.plant.reset(self.config['x0'])
            self.node.restart_counts()
            self._left = False
            self._applied = np.zeros(3)
        m = self.plant.measure()
        self.joint_pub.publish(to_joint_state(ns_to_stamp(stamp_ns), topics.JOINT_NAMES, position=m[:3],
                                              velocity=m[3:], effort=self._applied))

    def step(self, command, stamp_ns):
        t = self.plant.t
        q, qd, s = self.plant.q, self.plant.qd, self.plant.state
        applied = self.safe_command if self._left else command
        if not self._left:
            try:
                self.plant.step(applied, self.period)
            except PlantLeftWorkspace as exc:
                self._left = True
                self.node.diagnostics.fault('plant_left_workspace', f'{exc}; call ~/reset to start again')
        if self._left:  # parked where it was, the clock running on
            self.plant.reset(s[:2], (0.0, 0.0), t + self.period)
        self._applied = np.asarray(applied, dtype=float)
        self.state_pub.publish(to_multiarray(
            [stamp_ns * 1e-9, t, *q, *qd, *s, *self._applied, 1.0 if self._left else 0.0], topics.PLANT_STATE_LABELS))
