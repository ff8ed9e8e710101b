"""The RA-PKM behind the plant simulator's topics (:mod:`robust_control_ros.nodes.plant_simulator`).

The mechanism of :class:`robust_control_ros.ra_pkm.plant.RaPkmPlant` integrates the held torques over each
period (RK4, ``plant.n_sub`` steps); the encoders report the actuated angles with the scenario's offsets and
quantisation.  Lock-step with plant-time stamps (:mod:`robust_control_ros.lockstep`); ``~/reset`` puts the
end-effector back to ``plant.x0`` at rest with t = 0.  A plant that leaves its workspace is reported and parked.
The model itself is :class:`robust_control_ros.ra_pkm.simulated_plant.SimulatedRaPkm` (no rclpy).
"""
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.config_values import unflatten
from robust_control_ros.ra_pkm import topics
from robust_control_ros.ra_pkm.configure import resolve_plant
from robust_control_ros.ra_pkm.simulated_plant import SAFE, SimulatedRaPkm
from robust_control_ros.ros.composed import request_plant_reset
from robust_control_ros.ros.conversions import from_multiarray, ns_to_stamp, to_joint_state, to_multiarray


class RaPkmPlantModel:
    """3-RRR mechanism with encoders; command c (3, N·m), safe command zero torque."""

    safe_command = SAFE
    plant_clock = True

    def __init__(self, node, values, publish_qos, composed=None):
        self.node = node
        self.model = unflatten(values, 'model')
        self.config = resolve_plant(unflatten(values, 'plant'))
        self.core = SimulatedRaPkm(self.model, self.config, lambda key, text: node.diagnostics.fault(key, text))
        self.plant = self.core.plant
        self.period = self.config['Ts']
        self.command_wait = self.config['command_wait']
        self.command_timeout = self.config['command_timeout']
        self.limit = self.config['drive_limit']
        self.composed = composed
        if composed is None:
            self.joint_pub = node.create_publisher(JointState, 'joint_states', publish_qos)
            self.state_pub = node.create_publisher(Float64MultiArray, 'plant_state', publish_qos)
        else:       # the loop process runs the model; observers get its samples in batches
            composed.joint_batch(node, 'joint_states', topics.JOINT_NAMES, fields=('position', 'velocity', 'effort'))
            composed.batch(node, 'plant_state', topics.PLANT_STATE_LABELS)
        node.create_service(Trigger, '~/reset', self.on_reset)

    def describe(self):
        return (f'RA-PKM plant (RK4, {self.config["n_sub"]} steps per period, encoder offsets '
                f'{list(self.config["offset"])} rad, quantisation {self.config["quantization"]:g} rad)')

    def on_reset(self, request, response):
        error = request_plant_reset(self.composed, self.core)
        if error is not None:
            response.success, response.message = False, error
            return response
        response.success = True
        response.message = f'end-effector back to x0 = {list(self.config["x0"])} m at rest, t = 0, at the next period'
        return response

    def decode_command(self, msg):
        return self.core.check_command(from_multiarray(msg, len(topics.COMMAND_LABELS), field='commands'))

    def publish_measurement(self, stamp_ns):
        (position, velocity, effort), reset = self.core.measure()
        if reset:
            self.node.restart_counts()
        self.joint_pub.publish(to_joint_state(ns_to_stamp(stamp_ns), topics.JOINT_NAMES, position=position,
                                              velocity=velocity, effort=effort))

    def step(self, command, stamp_ns):
        self.state_pub.publish(to_multiarray(self.core.step(command, stamp_ns), topics.PLANT_STATE_LABELS))
