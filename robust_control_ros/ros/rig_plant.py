"""The identification rig behind the plant simulator's topics (model ``dc_rig``).

The barrier's gear-motor on the lab rig of [BB] §IV-B (:class:`robust_control_ros.estimation.rig.RigPlant`:
locked rotor or free gear-motor, lab supply, acquisition at 2 kHz with delay Δ and sensor noise), built from
the node's ``params`` (a barrier parameter set: the machine on the rig) and ``plant`` sections
(:func:`robust_control_ros.identification.configure.resolve_rig`).  Each period the plant simulator publishes
the measurement of t_k on ``joint_states``, waits for the supply voltage on ``commands``, holds it on
(t_k, t_{k+1}], and publishes acquisition sample k + 1 on ``plant_state`` with the labels the estimators read
(:data:`robust_control_ros.identification.topics.RIG_PLANT_STATE_LABELS`).  The rig's 2 kHz is faster than
the simulator's fixed-rate loop can tick (its spin guard needs a period of at least :data:`MIN_TICK`), so each
tick of at least that period advances the rig by one sample: the run is slower than real time, as every
lock-step run whose round trip exceeds the period is, and the estimators read the rig's own time ``t``;
stamps are wall-clock times of the ticks.  ``~/reset``
(std_srvs/Trigger) puts the motor back at rest with t = 0 and the noise generator at its seed.
"""
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError
from robust_control_ros.identification import topics
from robust_control_ros.identification.configure import resolve_rig, rig_plant
from robust_control_ros.ros.conversions import from_multiarray, ns_to_stamp, to_joint_state, to_multiarray


#: Shortest wall-clock tick of the plant simulator's loop, s (twice FixedRateLoop's default spin guard).
MIN_TICK = 0.8e-3


class RigPlantModel:
    """Rig plant with its measurement and acquisition topics; command: the voltage u (V), safe 0 V."""

    safe_command = 0.0

    def __init__(self, node, values, publish_qos):
        self.node = node
        self.params = unflatten(values, 'params')
        self.config = resolve_rig(unflatten(values, 'plant'))
        self.plant = rig_plant(self.params, self.config)
        self.period = max(self.config['sample_time'], MIN_TICK)
        self.command_wait = self.config['command_wait']
        self.command_timeout = self.config['command_timeout']
        self.voltage_limit = self.config['voltage_limit']
        self._reset_requested = False
        self._msg = to_multiarray([0.0] * len(topics.RIG_PLANT_STATE_LABELS), topics.RIG_PLANT_STATE_LABELS)
        self.joint_pub = node.create_publisher(JointState, 'joint_states', publish_qos)
        self.state_pub = node.create_publisher(Float64MultiArray, 'plant_state', publish_qos)
        node.create_service(Trigger, '~/reset', self.on_reset)

    def describe(self):
        c = self.config
        return (f'identification rig ({c["setup"]} rotor, {c["rig_model"]} model, delay {c["delay"] * 1e3:g} ms, '
                f'noise {c["noise"]})')

    def on_reset(self, request, response):
        self._reset_requested = True
        response.success = True
        response.message = 'rig motor back at rest with t = 0 at the next period'
        return response

    def decode_command(self, msg):
        u = float(from_multiarray(msg, len(topics.RIG_COMMAND_LABELS), field='commands')[0])
        if abs(u) > self.voltage_limit:
            raise CommandError(f'commands.u = {u:g} V is beyond plant.voltage_limit {self.voltage_limit:g} V')
        return u

    def publish_measurement(self, stamp_ns):
        if self._reset_requested:
            self._reset_requested = False
            self.plant.reset()
        s = self.plant.measure()
        self.joint_pub.publish(to_joint_state(ns_to_stamp(stamp_ns), topics.RIG_JOINT_NAMES, position=[s.theta_m],
                                              velocity=[s.omega_m], effort=[s.i_mean]))

    def step(self, command, stamp_ns):
        s = self.plant.step(command)
        data = self._msg.data
        values = (stamp_ns * 1e-9, s.t, s.theta_m, s.omega_m, s.u_a_mean, s.i_mean, float(command), s.i_true,
                  s.omega_true)
        for j, v in enumerate(values):
            data[j] = v
        self.state_pub.publish(self._msg)
