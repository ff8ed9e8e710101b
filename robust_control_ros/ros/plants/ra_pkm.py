"""The RA-PKM behind the plant topics: the plant simulator's model and the CAN bridge's model.

Plant simulator: the mechanism of :class:`robust_control_ros.ra_pkm.plant.RaPkmPlant` integrates the held torques
over each period (RK4, ``plant.n_sub`` steps); the encoders report the actuated angles with the scenario's offsets
and quantisation.  Lock-step with plant-time stamps (:mod:`robust_control_ros.lockstep`); ``~/reset`` puts the
end-effector back to ``plant.x0`` at rest with t = 0.  A plant that leaves its workspace is reported and parked.
The model itself is :class:`robust_control_ros.ra_pkm.simulated_plant.SimulatedRaPkm` (no rclpy).

CAN bridge: the same mechanism behind three CiA 402 drives.  Both models put the three actuated joints
(:data:`robust_control_ros.ra_pkm.topics.JOINT_NAMES`) on ``joint_states`` the same way (:func:`joint_state`).
"""
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import ConfigError
from robust_control_ros.ra_pkm import topics
from robust_control_ros.ra_pkm.configure import build_plant, resolve_plant
from robust_control_ros.ra_pkm.simulated_plant import SAFE, SimulatedRaPkm
from robust_control_ros.ros.composed import answer_plant_reset
from robust_control_ros.ros.conversions import from_multiarray, ns_to_stamp, to_joint_state, to_multiarray
from robust_control_ros.ros.plants.can_common import stamped_rows

__all__ = ('JOINT_FIELDS', 'joint_state', 'RaPkmPlantModel', 'RaPkmCanModel')

#: The ``joint_states`` fields the RA-PKM fills, in the order of a flat sample: positions (rad), velocities
#: (rad/s), efforts (N m) of the three actuated joints.
JOINT_FIELDS = ('position', 'velocity', 'effort')


def joint_state(stamp_ns, position, velocity, effort):
    """``sensor_msgs/JointState`` of the three actuated joints stamped ``stamp_ns`` (ns): angles (rad), speeds
    (rad/s) and torques (N m), in the order of :data:`robust_control_ros.ra_pkm.topics.JOINT_NAMES`."""
    return to_joint_state(ns_to_stamp(stamp_ns), topics.JOINT_NAMES, position=position, velocity=velocity,
                          effort=effort)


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
            composed.joint_batch(node, 'joint_states', topics.JOINT_NAMES, fields=JOINT_FIELDS)
            composed.batch(node, 'plant_state', topics.PLANT_STATE_LABELS)
        node.create_service(Trigger, '~/reset', self.on_reset)

    def describe(self):
        return (f'RA-PKM plant (RK4, {self.config["n_sub"]} steps per period, encoder offsets '
                f'{list(self.config["offset"])} rad, quantisation {self.config["quantization"]:g} rad)')

    def on_reset(self, request, response):
        return answer_plant_reset(response, self.composed, self.core, f'end-effector back to x0 = '
                                  f'{list(self.config["x0"])} m at rest, t = 0, at the next period')

    def decode_command(self, msg):
        return self.core.check_command(from_multiarray(msg, len(topics.COMMAND_LABELS), field='commands'))

    def publish_measurement(self, stamp_ns):
        (position, velocity, effort), reset = self.core.measure()
        if reset:
            self.node.restart_counts()
        self.joint_pub.publish(joint_state(stamp_ns, position, velocity, effort))

    def step(self, command, stamp_ns):
        self.state_pub.publish(to_multiarray(self.core.step(command, stamp_ns), topics.PLANT_STATE_LABELS))


class RaPkmCanModel:
    """The RA-PKM through three CiA 402 drives named ``actuator_1..3``: command c (3, N·m), safe command zero torque.

    The drives' scaling quantises the torque (rated torque / 1000 per unit) and the encoder angle (2π / counts per
    rev); ``plant.quantization`` and ``plant.offset`` of the scenario act inside the simulated plant as on
    ``plant_simulator``.
    """

    def __init__(self, node, values):
        from robust_control_ros.can.device_host import PlantRecorder
        self.topics = topics
        self.names = topics.JOINT_NAMES
        self.model = unflatten(values, 'model')
        self.config = resolve_plant(unflatten(values, 'plant'))
        self.period = self.config['Ts']
        self.command_timeout = self.config['command_timeout']
        self.command_wait = self.config['command_wait']
        self.safe_command = np.zeros(3)
        self._build = lambda: build_plant(self.model, self.config)
        self.recorder = PlantRecorder()
        self.plant = None
        self._sim = None

    def describe(self):
        return (f'RA-PKM behind three CiA 402 drives (RK4, {self.config["n_sub"]} steps per period, encoder offsets '
                f'{list(self.config["offset"])} rad)')

    def check_bus(self, bus_config):
        """The bus must carry the three actuated joints as drives, in order (ConfigError naming ``can.config``)."""
        names = tuple(d.name for d in bus_config.drives)
        if names != tuple(self.names) or bus_config.boards:
            raise ConfigError('can.config', f'the RA-PKM needs the drives {", ".join(self.names)} and no board, '
                                            f'the bus has {", ".join(bus_config.device_names) or "no devices"}')

    def simulated_devices(self, bus_config):
        """:class:`~robust_control_ros.can.sim_drive.SimulatedDrives` with the scenario's plant behind them."""
        from robust_control_ros.can.device_host import RecordingRaPkmPlant
        from robust_control_ros.can.sim_drive import SimulatedDrives
        self.plant = self._build()
        self.plant.step(np.zeros(3), self.period)          # compile the integrator (numba) before the loop
        self.plant.reset(self.config['x0'])
        self._sim = SimulatedDrives(bus_config, plant=RecordingRaPkmPlant(self.plant, self.recorder))
        return self._sim

    def reset(self):
        """End-effector back to ``plant.x0`` at rest, t = 0 (between two SYNCs: under the drives' lock)."""
        if self._sim is None:
            return 'no simulated plant in this process (can.simulate is false or process): nothing to reset'
        with self._sim._lock:
            self.plant.reset(self.config['x0'])
            self._sim.plant_error = None
            self.recorder.clear()
        return f'end-effector back to x0 = {list(self.config["x0"])} m at rest, t = 0'

    def decode_command(self, msg):
        """c (3, N·m) of a ``commands`` message; CommandError for a wrong size or a non-finite entry.  The
        drives' torque limit is the bridge's to check (a command beyond it faults that drive)."""
        return from_multiarray(msg, len(self.topics.COMMAND_LABELS), field='commands')

    def joint_row(self, feedback):
        """The ``joint_states`` sample of ``feedback``: positions, velocities, efforts of the three joints."""
        return (*feedback.positions, *feedback.velocities, *feedback.efforts)

    def controller_input(self, feedback):
        """What the controller core reads of ``feedback``: [q (3), q̇ (3)]."""
        return np.concatenate((feedback.positions, feedback.velocities))

    def joint_state(self, feedback, stamp_ns):
        return joint_state(stamp_ns, feedback.positions, feedback.velocities, feedback.efforts)

    def plant_state_rows(self, stamps):
        """``plant_state`` rows (:data:`robust_control_ros.ra_pkm.topics.PLANT_STATE_LABELS`) of the steps since
        the last call whose measurement was published (``stamps``: time key → stamp s, entries used are removed)."""
        return stamped_rows(self.recorder, stamps), self.topics.PLANT_STATE_LABELS
