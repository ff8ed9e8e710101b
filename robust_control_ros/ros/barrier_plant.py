"""The boom barrier behind the plant simulator's topics (:mod:`robust_control_ros.nodes.plant_simulator`)."""
import math

from std_msgs.msg import Float64MultiArray
from sensor_msgs.msg import JointState

from robust_control_ros.barrier import topics
from robust_control_ros.barrier.configure import build_plant, resolve_plant, unflatten
from robust_control_ros.barrier.params import BarrierParams
from robust_control_ros.errors import CommandError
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

    def __init__(self, node, values, publish_qos):
        self.params = BarrierParams.from_mapping(unflatten(values, 'params'), where='params')
        self.config = resolve_plant(unflatten(values, 'plant'))
        self.plant = build_plant(self.params, self.config)
        build_plant(self.params, self.config).step(0.0)  # compile the integrator (numba) before the loop starts
        self.period = self.params.T
        self.command_wait = self.config['command_wait']
        self.command_timeout = self.config['command_timeout']
        self._last_record = None
        self.joint_pub = node.create_publisher(JointState, 'joint_states', publish_qos)
        self.state_pub = node.create_publisher(Float64MultiArray, 'plant_state', publish_qos)

    def describe(self):
        return f'barrier plant ({self.config["mode"]}, {self.config["n_sub"]} sub-steps)'

    def decode_command(self, msg):
        delta = float(from_multiarray(msg, len(topics.COMMAND_LABELS), field='commands')[0])
        if not 0.0 <= delta <= 1.0:
            raise CommandError(f'commands.delta must be in [0, 1], got {delta:g}')
        return delta

    def publish_measurement(self, stamp_ns):
        measured = self.plant.measure()
        torque = self.params.k_t * self._last_record.i_mean if self._last_record is not None else 0.0
        n_g = self.params.N_g
        self.joint_pub.publish(to_joint_state(
            ns_to_stamp(stamp_ns), topics.JOINT_NAMES,
            position=[measured.theta_m, measured.theta_m * n_g],
            velocity=[measured.omega_m, measured.omega_m * n_g],
            effort=[torque, torque * self.params.eta / n_g]))

    def step(self, delta, stamp_ns):
        state = self.plant.state
        record = self.plant.step(delta)
        self._last_record = record
        impact = record.impact
        self.state_pub.publish(to_multiarray([
            stamp_ns * 1e-9, state.t, state.theta_m, state.omega_m, state.theta_bar, state.omega_bar,
            record.delta_applied, record.i_mean, record.i_max, record.u_a_mean, record.e_a,
            topics.CONTACT_CODES[state.contact],
            impact.t if impact is not None else math.nan, impact.omega_bar if impact is not None else math.nan,
        ], topics.PLANT_STATE_LABELS))
