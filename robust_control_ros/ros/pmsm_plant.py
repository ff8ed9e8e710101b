"""The PMSM behind the plant simulator's topics (:mod:`robust_control_ros.nodes.plant_simulator`).

Each period the motor model of :class:`robust_control_ros.pmsm.plant.PmsmPlant` integrates the held
voltages with ``plant.n_sub`` RK4 sub-steps (spec §1.6; the scenarios keep the 31.25 µs sub-step of the
8 kHz runs).  The plant's time and load profile start at 0 when the node starts and again on ``~/reset``
(std_srvs/Trigger: back to ``plant.x0`` at the next period), so an experiment can put the load where its
scenario wants it relative to the trajectory.  A diverged model (§7.1) is reported and parked at rest.
"""

from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError
from robust_control_ros.pmsm import topics
from robust_control_ros.pmsm.configure import build_plant, resolve_plant
from robust_control_ros.pmsm.plant import PlantDiverged
from robust_control_ros.ros.conversions import from_multiarray, ns_to_stamp, to_joint_state, to_multiarray


class PmsmPlantModel:
    """Motor model, encoder and current measurement, ground truth; command (u_d, u_q) in V, safe (0, 0)."""

    safe_command = (0.0, 0.0)
    #: stamps in plant time: the trajectory stays exact when the loop falls behind the wall clock
    plant_clock = True

    def __init__(self, node, values, publish_qos):
        self.node = node
        self.params = unflatten(values, 'params')
        self.config = resolve_plant(unflatten(values, 'plant'))
        self.plant = build_plant(self.params, self.config)
        build_plant(self.params, self.config).step((0.0, 0.0), self.config['tau'])  # compile (numba) now
        self.period = self.config['tau']
        self.command_wait = self.config['command_wait']
        self.command_timeout = self.config['command_timeout']
        self.voltage_limit = self.config['voltage_limit']
        self._reset_requested = False
        self.joint_pub = node.create_publisher(JointState, 'joint_states', publish_qos)
        self.state_pub = node.create_publisher(Float64MultiArray, 'plant_state', publish_qos)
        node.create_service(Trigger, '~/reset', self.on_reset)

    def describe(self):
        load = self.config['load']
        return (f'PMSM plant (RK4, {self.config["n_sub"]} sub-steps, load {load["kind"]}, '
                f'parameter errors {self.config["delta"]})')

    def on_reset(self, request, response):
        self._reset_requested = True
        response.success = True
        response.message = f'motor back to x0 = {list(self.config["x0"])} with t = 0 at the next period'
        return response

    def decode_command(self, msg):
        u_d, u_q = from_multiarray(msg, len(topics.COMMAND_LABELS), field='commands')
        for name, value in (('u_d', u_d), ('u_q', u_q)):
            if abs(value) > self.voltage_limit:
                raise CommandError(f'commands.{name} = {value:g} V is beyond plant.voltage_limit '
                                   f'{self.voltage_limit:g} V')
        return (float(u_d), float(u_q))

    def publish_measurement(self, stamp_ns):
        if self._reset_requested:
            self._reset_requested = False
            self.plant.reset(self.config['x0'], 0.0)
            self.node.restart_counts()
        m = self.plant.measure()
        self.joint_pub.publish(to_joint_state(ns_to_stamp(stamp_ns), topics.JOINT_NAMES,
                                              position=[m.theta, m.i_d, m.i_q]))

    def step(self, command, stamp_ns):
        t = self.plant.t
        x = self.plant.state
        load = self.plant.load_torque(t)
        if self.plant.diverged:
            command = self.safe_command
        else:
            try:
                self.plant.step(command, self.period)
            except PlantDiverged as exc:
                self.node.diagnostics.fault('plant_diverged', f'{exc}; call ~/reset to start again')
        if self.plant.diverged:  # parked at rest, the clock running on, until ~/reset
            self.plant.reset((0.0, 0.0, 0.0, 0.0), t + self.period)
            self.plant.diverged = True
        self.state_pub.publish(to_multiarray(
            [stamp_ns * 1e-9, t, x[0], x[1], x[2], x[3], command[0], command[1], load,
             1.0 if self.plant.diverged else 0.0], topics.PLANT_STATE_LABELS))
