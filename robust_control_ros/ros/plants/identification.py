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
stamps are wall-clock times of the ticks.  In composed execution (``control_loop``) the loop process runs the same
core at the rig's own sample time, stamped in plant time, and this model only publishes its samples in batches.
``~/reset`` (std_srvs/Trigger) puts the motor back at rest with t = 0 and the noise generator at its seed, at the
next period.  The model itself is :class:`robust_control_ros.identification.loop_cores.SimulatedRig` (no rclpy).
"""
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.config_values import unflatten
from robust_control_ros.identification import topics
from robust_control_ros.identification.loop_cores import SimulatedRig
from robust_control_ros.ros.composed import answer_plant_reset
from robust_control_ros.ros.conversions import from_multiarray, ns_to_stamp, to_joint_state, to_multiarray

__all__ = ('MIN_TICK', 'RigPlantModel')


#: Shortest wall-clock tick of the plant simulator's loop, s (twice FixedRateLoop's default spin guard).
MIN_TICK = 0.8e-3


class RigPlantModel:
    """Rig plant with its measurement and acquisition topics; command: the voltage u (V), safe 0 V.

    Parameters
    ----------
    node : rclpy.node.Node
        The plant simulator.
    values : dict
        Its flat parameters (``params.*``, ``plant.*``).
    publish_qos : rclpy.qos.QoSProfile
    composed : robust_control_ros.ros.composed.ComposedLoop, optional
        The loop process runs the core; this model publishes its samples and forwards ``~/reset``.
    """

    safe_command = 0.0

    def __init__(self, node, values, publish_qos, composed=None):
        self.node = node
        self.core = SimulatedRig(unflatten(values, 'params'), unflatten(values, 'plant'))
        self.params = self.core.params
        self.config = self.core.config
        self.plant = self.core.plant
        # separate: one rig sample per tick of at least MIN_TICK; composed: the loop ticks at the rig's own rate
        self.period = self.config['sample_time'] if composed is not None else max(self.config['sample_time'],
                                                                                  MIN_TICK)
        self.command_wait = self.config['command_wait']
        self.command_timeout = self.config['command_timeout']
        self.voltage_limit = self.config['voltage_limit']
        self.composed = composed
        if composed is None:
            self._msg = to_multiarray([0.0] * len(topics.RIG_PLANT_STATE_LABELS), topics.RIG_PLANT_STATE_LABELS)
            self.joint_pub = node.create_publisher(JointState, 'joint_states', publish_qos)
            self.state_pub = node.create_publisher(Float64MultiArray, 'plant_state', publish_qos)
        else:
            composed.joint_batch(node, 'joint_states', topics.RIG_JOINT_NAMES,
                                 fields=('position', 'velocity', 'effort'))
            composed.batch(node, 'plant_state', topics.RIG_PLANT_STATE_LABELS)
        node.create_service(Trigger, '~/reset', self.on_reset)

    def describe(self):
        c = self.config
        return (f'identification rig ({c["setup"]} rotor, {c["rig_model"]} model, delay {c["delay"] * 1e3:g} ms, '
                f'noise {c["noise"]})')

    def on_reset(self, request, response):
        return answer_plant_reset(response, self.composed, self.core,
                                  'rig motor back at rest with t = 0 at the next period')

    def decode_command(self, msg):
        return self.core.check_command(from_multiarray(msg, len(topics.RIG_COMMAND_LABELS), field='commands'))[0]

    def publish_measurement(self, stamp_ns):
        (position, velocity, effort), _ = self.core.measure()
        self.joint_pub.publish(to_joint_state(ns_to_stamp(stamp_ns), topics.RIG_JOINT_NAMES, position=position,
                                              velocity=velocity, effort=effort))

    def step(self, command, stamp_ns):
        data = self._msg.data
        for j, v in enumerate(self.core.step((command,), stamp_ns)):
            data[j] = v
        self.state_pub.publish(self._msg)
