"""excitation_source: the open-loop excitation of an identification experiment, answered in lock-step.

Each measurement on ``joint_states`` is answered at once with the next command of the scenario's schedule on
``commands`` (the plant simulator is the clock, see :mod:`robust_control_ros.nodes.plant_simulator`):

* ``random_steps`` / ``staircase`` — the rig's supply voltage u (V) of the locked-rotor steps or the
  staircase of [BB] Fig. 5 (:class:`robust_control_ros.identification.excitation.VoltageSchedule`);
* ``d_injection`` — (u_d, u_q) (V) of the PMSM current loops with the injected i_d* on a speed ramp
  (:class:`robust_control_ros.identification.excitation.InjectionLoop`).

``~/start`` (std_srvs/Trigger) begins the schedule with the next measurement, ``~/stop`` returns to idle.
Idle, and after the schedule, the rest command is sent (0 V; the PMSM loops hold zero speed and i_d* = 0),
so the plant stays at rest around the experiment and its command watchdog stays fed.
``excitation_state`` (labelled Float64MultiArray, one per answered measurement: stamp, active, k, the
command) marks the experiment's samples in a bag, which is how ``robust-control identify`` finds them.
A measurement that is not finite is answered with the rest command and counted (``fault.rejected_measurement``).

The schedule is :class:`robust_control_ros.identification.loop_cores.ExcitationCore` (no rclpy).  In composed
execution (``control_loop``) the loop process runs that core on the plant's measurements, this node publishes its
commands and states in batches, and ``~/start`` / ``~/stop`` take effect at a period boundary.
"""
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.errors import CommandError
from robust_control_ros.identification import topics
from robust_control_ros.identification.loop_cores import ExcitationCore
from robust_control_ros.pmsm import topics as pmsm_topics
from robust_control_ros.ros.composed import call_core
from robust_control_ros.ros.conversions import from_joint_state, stamp_to_ns, to_multiarray
from robust_control_ros.ros.diagnostics import DiagnosticsReporter
from robust_control_ros.ros.node_main import DEFERRED_SERVICES, main_for, open_services
from robust_control_ros.ros.qos import CONTROL_QOS, PUBLISH_QOS
from robust_control_ros.ros.scenario_params import declare_scenario_parameters

__all__ = ['ExcitationSource', 'main']


class ExcitationSource(Node):
    """ROS adapter of :class:`~robust_control_ros.identification.loop_cores.ExcitationCore` (see the module
    docstring).

    Parameters
    ----------
    composed : robust_control_ros.ros.composed.ComposedLoop, optional
        The excitation of a composed loop: the loop process runs the core, this node keeps the services, the
        outputs and the diagnostics; no ``joint_states`` subscription.  None (default): answers over DDS.
    """

    def __init__(self, composed=None):
        super().__init__('excitation_source', **DEFERRED_SERVICES)
        scenario, values = declare_scenario_parameters(self, 'excitation_source',
                                                       read_only_prefixes=('excitation.', 'motor.'))
        self.parameter_values = values
        self.diagnostics = DiagnosticsReporter(self, 'excitation')
        self.core = ExcitationCore(values, lambda key, text: self.diagnostics.fault(key, text))
        self.config = self.core.config
        self.source = self.core.source
        self.tau = self.core.sample_time
        self.composed = composed
        kind = self.core.kind
        if kind == 'd_injection':
            self.joint_names = pmsm_topics.JOINT_NAMES
            self.command_labels = pmsm_topics.COMMAND_LABELS
        else:
            self.joint_names = topics.RIG_JOINT_NAMES
            self.command_labels = topics.RIG_COMMAND_LABELS
        self.rest = self.core.rest
        if composed is None:
            self.command_pub = self.create_publisher(Float64MultiArray, 'commands', PUBLISH_QOS)
            self.state_pub = self.create_publisher(Float64MultiArray, 'excitation_state', PUBLISH_QOS)
            self.create_subscription(JointState, 'joint_states', self.on_measurement, CONTROL_QOS)
            self._command_msg = to_multiarray(self.rest, self.command_labels)
            self._state_msg = to_multiarray([0.0] * len(topics.EXCITATION_STATE_LABELS),
                                            topics.EXCITATION_STATE_LABELS)
        else:       # the loop process answers the measurements; observers get its samples in batches
            composed.batch(self, 'commands', self.command_labels)
            composed.batch(self, 'excitation_state', topics.EXCITATION_STATE_LABELS)
            composed.attach('controller', self.diagnostics, on_status=self.on_status)
        open_services(self, ((Trigger, '~/start', self.on_start), (Trigger, '~/stop', self.on_stop)),
                      hold=composed is not None)
        self.get_logger().info(f'{kind} excitation of {self.core.length} samples at '
                               f'{1.0 / self.core.sample_time:.0f} Hz, scenario {scenario.name}; '
                               'call ~/start to run it' + (', in a composed loop' if composed is not None else ''))

    def _core(self, method):
        return call_core(self.composed, self.core, 'controller', method)

    def on_start(self, request, response):
        try:
            response.success, response.message = self._core('request_start')
        except (TimeoutError, RuntimeError) as exc:
            response.success, response.message = False, str(exc)
        return response

    def on_stop(self, request, response):
        try:
            response.success, response.message = self._core('stop')
        except (TimeoutError, RuntimeError) as exc:
            response.success, response.message = False, str(exc)
        return response

    def on_status(self, values):
        """What the composed loop's core reports (a few times a second)."""
        if values.get('finished') == 'true':
            self.diagnostics.set_value('finished', 'true')

    def on_measurement(self, msg):
        stamp_ns = stamp_to_ns(msg.header.stamp)
        try:
            position, velocity, effort = from_joint_state(msg, self.joint_names)
        except CommandError as exc:
            self.diagnostics.fault('rejected_measurement', f'{exc}; rest command sent')
            position = [float('nan')] * len(self.joint_names)
            command, row = self.rest, (stamp_ns * 1e-9, 1.0 if self.source.active else 0.0, float(self.source.k),
                                       self.rest[0], self.rest[1] if len(self.rest) > 1 else float('nan'))
        else:
            command, row = self.core.answer(stamp_ns, position)
        data = self._command_msg.data
        for j, v in enumerate(command):
            data[j] = v
        self.command_pub.publish(self._command_msg)
        state = self._state_msg.data
        for j, v in enumerate(row):
            state[j] = v
        self.state_pub.publish(self._state_msg)
        if self.core.finished:
            self.diagnostics.set_value('finished', 'true')


main = main_for(ExcitationSource)

if __name__ == '__main__':
    main()
