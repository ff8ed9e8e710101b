"""The PMSM behind the plant simulator's topics (:mod:`robust_control_ros.nodes.plant_simulator`).

Each period the motor model of :class:`robust_control_ros.pmsm.plant.PmsmPlant` integrates the held
voltages with ``plant.n_sub`` RK4 sub-steps (the scenarios keep the 31.25 µs sub-step of the
8 kHz runs).  The plant's time and load profile start at 0 when the node starts and again on ``~/reset``
(std_srvs/Trigger: back to ``plant.x0`` at the next period), so an experiment can put the load where its
scenario wants it relative to the trajectory.  A diverged model is reported and parked at rest.
The model itself is :class:`robust_control_ros.pmsm.simulated_plant.SimulatedPmsm` (no rclpy).
"""
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.config_values import unflatten
from robust_control_ros.pmsm import topics
from robust_control_ros.pmsm.configure import resolve_plant
from robust_control_ros.pmsm.simulated_plant import SAFE, SimulatedPmsm
from robust_control_ros.ros.composed import answer_plant_reset
from robust_control_ros.ros.conversions import from_multiarray, ns_to_stamp, to_joint_state, to_multiarray

__all__ = ('PmsmPlantModel',)


class PmsmPlantModel:
    """Motor model, encoder and current measurement, ground truth; command (u_d, u_q) in V, safe (0, 0)."""

    safe_command = SAFE
    #: stamps in plant time: the trajectory stays exact when the loop falls behind the wall clock
    plant_clock = True

    def __init__(self, node, values, publish_qos, composed=None):
        self.node = node
        self.params = unflatten(values, 'params')
        self.config = resolve_plant(unflatten(values, 'plant'))
        self.core = SimulatedPmsm(self.params, self.config,
                                  lambda key, text: node.diagnostics.fault(key, text))
        self.plant = self.core.plant
        self.period = self.config['tau']
        self.command_wait = self.config['command_wait']
        self.command_timeout = self.config['command_timeout']
        self.voltage_limit = self.config['voltage_limit']
        if composed is None:
            joint_pub = node.create_publisher(JointState, 'joint_states', publish_qos)
            state_pub = node.create_publisher(Float64MultiArray, 'plant_state', publish_qos)
            self._send_measurement = lambda stamp_ns, position: joint_pub.publish(
                to_joint_state(ns_to_stamp(stamp_ns), topics.JOINT_NAMES, position=position))
            self._send_state = lambda row: state_pub.publish(to_multiarray(row, topics.PLANT_STATE_LABELS))
        else:       # the loop process runs the model; observers get its samples in batches
            composed.joint_batch(node, 'joint_states', topics.JOINT_NAMES)
            composed.batch(node, 'plant_state', topics.PLANT_STATE_LABELS)
        self.composed = composed
        node.create_service(Trigger, '~/reset', self.on_reset)

    def describe(self):
        load = self.config['load']
        return (f'PMSM plant (RK4, {self.config["n_sub"]} sub-steps, load {load["kind"]}, '
                f'parameter errors {self.config["delta"]})')

    def on_reset(self, request, response):
        return answer_plant_reset(response, self.composed, self.core,
                                  f'motor back to x0 = {list(self.config["x0"])} with t = 0 at the next period')

    def decode_command(self, msg):
        return self.core.check_command(from_multiarray(msg, len(topics.COMMAND_LABELS), field='commands'))

    def check_command(self, command):
        """The voltages (u_d, u_q) as floats; CommandError for a bad one (:meth:`SimulatedPmsm.check_command`)."""
        return self.core.check_command(command)

    def publish_measurement(self, stamp_ns):
        """Send the measurement of t_k (θ, i_d, i_q) on ``joint_states`` and return it."""
        position, reset = self.core.measure()
        if reset:
            self.node.restart_counts()
        self._send_measurement(stamp_ns, position)
        return position

    def step(self, command, stamp_ns):
        """Integrate [t_k, t_k + τ) with ``command`` held and send the period's row on ``plant_state``."""
        self._send_state(self.core.step(command, stamp_ns))
