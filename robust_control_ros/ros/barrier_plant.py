"""The boom barrier behind the plant simulator's topics (:mod:`robust_control_ros.nodes.plant_simulator`).

The model itself is :class:`robust_control_ros.barrier.simulated_plant.SimulatedBarrier` (no rclpy).
"""
from std_msgs.msg import Float64MultiArray
from sensor_msgs.msg import JointState

from robust_control_ros.barrier import topics
from robust_control_ros.barrier.configure import resolve_plant, unflatten
from robust_control_ros.barrier.params import BarrierParams
from robust_control_ros.barrier.simulated_plant import SimulatedBarrier
from robust_control_ros.ros.conversions import from_multiarray, ns_to_stamp, to_joint_state, to_multiarray


class BarrierPlantModel:
    """:class:`robust_control_ros.barrier.plant.BarrierPlant` with its measurement and ground-truth topics.

    Command: the duty δ ∈ [0, 1] of the period; safe command δ = 0 (a unidirectional driver's "off").
    The gate of eq. (13) turns on only in the last δT of the half-wave, so a reply within a few ms of
    the measurement is in time.
    """

    safe_command = 0.0
    #: stamps in plant time (first tick + k T): a tick that woke late or a skipped deadline must not shift the
    #: controller's trajectory time (it rounds the stamp to a period) against the plant, which advances one T a tick
    plant_clock = True

    def __init__(self, node, values, publish_qos, composed=None):
        self.params = BarrierParams.from_mapping(unflatten(values, 'params'), where='params')
        self.config = resolve_plant(unflatten(values, 'plant'))
        self.core = SimulatedBarrier(self.params, self.config)
        self.plant = self.core.plant
        self.period = self.params.T
        self.command_wait = self.config['command_wait']
        self.command_timeout = self.config['command_timeout']
        if composed is None:
            self.joint_pub = node.create_publisher(JointState, 'joint_states', publish_qos)
            self.state_pub = node.create_publisher(Float64MultiArray, 'plant_state', publish_qos)
        else:       # the loop process runs the model; observers get its samples
            composed.joint_batch(node, 'joint_states', topics.JOINT_NAMES, fields=('position', 'velocity', 'effort'))
            composed.batch(node, 'plant_state', topics.PLANT_STATE_LABELS)

    def describe(self):
        return f'barrier plant ({self.config["mode"]}, {self.config["n_sub"]} sub-steps)'

    def decode_command(self, msg):
        return self.core.check_command(from_multiarray(msg, len(topics.COMMAND_LABELS), field='commands'))[0]

    def publish_measurement(self, stamp_ns):
        position, velocity, effort = self.core.measure()
        self.joint_pub.publish(to_joint_state(ns_to_stamp(stamp_ns), topics.JOINT_NAMES, position=position,
                                              velocity=velocity, effort=effort))

    def step(self, delta, stamp_ns):
        self.state_pub.publish(to_multiarray(self.core.step((delta,), stamp_ns), topics.PLANT_STATE_LABELS))
