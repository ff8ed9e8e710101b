"""The boom barrier behind the plant topics: the plant simulator's model and the CAN bridge's model.

Both put the barrier on ``joint_states`` the same way (the one mapping
:func:`robust_control_ros.barrier.simulated_plant.joint_values`, and :func:`joint_state`): two joints, the motor
shaft and the bar (:data:`robust_control_ros.barrier.topics.JOINT_NAMES`), with position, velocity and effort
each.  The simulator's model is :class:`robust_control_ros.barrier.simulated_plant.SimulatedBarrier` (no rclpy);
the CAN bridge reads the motor shaft from the DBC board.
"""
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from robust_control_ros.barrier import topics
from robust_control_ros.barrier.configure import build_plant, resolve_plant, unflatten
from robust_control_ros.barrier.params import BarrierParams
from robust_control_ros.barrier.simulated_plant import SimulatedBarrier, joint_values
from robust_control_ros.errors import ConfigError
from robust_control_ros.ros.conversions import from_multiarray, ns_to_stamp, to_joint_state, to_multiarray
from robust_control_ros.ros.plants.can_common import stamped_rows

__all__ = ('JOINT_FIELDS', 'joint_state', 'BarrierPlantModel', 'BarrierCanModel')

#: The ``joint_states`` fields the barrier fills, in the order of a flat sample: positions, velocities, efforts
#: of the joints (motor, bar).
JOINT_FIELDS = ('position', 'velocity', 'effort')


def joint_state(stamp_ns, position, velocity, effort):
    """``sensor_msgs/JointState`` of the joints (motor, bar) stamped ``stamp_ns`` (ns), values as by
    :func:`joint_values`."""
    return to_joint_state(ns_to_stamp(stamp_ns), topics.JOINT_NAMES, position=position, velocity=velocity,
                          effort=effort)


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
            composed.joint_batch(node, 'joint_states', topics.JOINT_NAMES, fields=JOINT_FIELDS)
            composed.batch(node, 'plant_state', topics.PLANT_STATE_LABELS)

    def describe(self):
        return f'barrier plant ({self.config["mode"]}, {self.config["n_sub"]} sub-steps)'

    def decode_command(self, msg):
        return self.core.check_command(from_multiarray(msg, len(topics.COMMAND_LABELS), field='commands'))[0]

    def publish_measurement(self, stamp_ns):
        self.joint_pub.publish(joint_state(stamp_ns, *self.core.measure()))

    def step(self, delta, stamp_ns):
        self.state_pub.publish(to_multiarray(self.core.step((delta,), stamp_ns), topics.PLANT_STATE_LABELS))


class BarrierCanModel:
    """The boom barrier through its DBC motor board named ``motor``: command δ ∈ [0, 1], safe command 0.

    ``joint_states`` as on ``plant_simulator`` (:func:`joint_values`): the motor shaft from the board (θ_m, ω_m,
    k_t i_a of the period just ended) and the bar through the gear.
    """
    safe_command = np.zeros(1)

    def __init__(self, node, values):
        from robust_control_ros.can.device_host import PlantRecorder
        self.topics = topics
        self.names = ('motor',)
        self.params = BarrierParams.from_mapping(unflatten(values, 'params'), where='params')
        self.config = resolve_plant(unflatten(values, 'plant'))
        self.period = self.params.T
        self.command_timeout = self.config['command_timeout']
        self.command_wait = self.config['command_wait']
        self._build = lambda: build_plant(self.params, self.config)
        self.recorder = PlantRecorder()
        self._board = None

    def describe(self):
        return f'barrier behind its DBC board ({self.config["mode"]}, {self.config["n_sub"]} sub-steps)'

    def check_bus(self, bus_config):
        if bus_config.drives or tuple(b.name for b in bus_config.boards) != self.names:
            raise ConfigError('can.config', f'the barrier needs one board named motor and no drive, the bus has '
                                            f'{", ".join(bus_config.device_names) or "no devices"}')

    def simulated_devices(self, bus_config):
        """:class:`~robust_control_ros.can.sim_board.SimulatedBoard` with the scenario's barrier behind it."""
        from robust_control_ros.can.device_host import RecordingBarrierPlant
        from robust_control_ros.can.sim_board import SimulatedBoard
        plant = self._build()
        self._build().step(0.0)                  # compile the integrator (numba) now
        self.plant = plant
        self._board = SimulatedBoard(bus_config.boards[0], bus_config.bus, bus_config.master.period,
                                     plant=RecordingBarrierPlant(plant, self.recorder, self.topics))
        return self._board

    def reset(self):
        return 'the barrier has no reset: the bar starts closed and the controller opens it'

    def decode_command(self, msg):
        """δ of a ``commands`` message; the board's duty limits are the bridge's to check."""
        return from_multiarray(msg, len(self.topics.COMMAND_LABELS), field='commands')

    def joint_row(self, feedback):
        """The ``joint_states`` sample of ``feedback``: positions, velocities, efforts of the motor and the bar."""
        position, velocity, effort = self._joint_values(feedback)
        return (*position, *velocity, *effort)

    def controller_input(self, feedback):
        """What the controller core reads of ``feedback``: (θ_m, ω_m)."""
        return float(feedback.positions[0]), float(feedback.velocities[0])

    def joint_state(self, feedback, stamp_ns):
        return joint_state(stamp_ns, *self._joint_values(feedback))

    def _joint_values(self, feedback):
        """(position, velocity, effort) of the motor and the bar from the board's motor shaft (:func:`joint_values`)."""
        return joint_values(self.params, float(feedback.positions[0]), float(feedback.velocities[0]),
                            float(feedback.efforts[0]))

    def plant_state_rows(self, stamps):
        return stamped_rows(self.recorder, stamps), self.topics.PLANT_STATE_LABELS
