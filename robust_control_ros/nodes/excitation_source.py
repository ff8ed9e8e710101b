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
"""
import math

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError
from robust_control_ros.identification import topics
from robust_control_ros.identification.configure import excitation_settings
from robust_control_ros.identification.excitation import InjectionLoop, VoltageSchedule
from robust_control_ros.identification.scenarios import voltage_schedule
from robust_control_ros.pmsm import topics as pmsm_topics
from robust_control_ros.ros.conversions import from_joint_state, stamp_to_ns, to_multiarray
from robust_control_ros.ros.diagnostics import DiagnosticsReporter
from robust_control_ros.ros.node_main import DEFERRED_SERVICES, main_for, open_services
from robust_control_ros.ros.qos import CONTROL_QOS, PUBLISH_QOS
from robust_control_ros.ros.scenario_params import declare_scenario_parameters


class ExcitationSource(Node):
    """ROS adapter of the excitation objects (see the module docstring)."""

    def __init__(self):
        super().__init__('excitation_source', **DEFERRED_SERVICES)
        scenario, values = declare_scenario_parameters(self, 'excitation_source',
                                                       read_only_prefixes=('excitation.', 'motor.'))
        self.config = excitation_settings(unflatten(values, 'excitation'))
        kind = self.config['kind']
        if kind == 'd_injection':
            from robust_control_ros.pmsm.params import MotorParams
            motor = MotorParams.from_mapping(unflatten(values, 'motor'), where='motor')
            self.source = InjectionLoop(motor, self.config)
            self.joint_names = pmsm_topics.JOINT_NAMES
            self.command_labels = pmsm_topics.COMMAND_LABELS
            self.rest = (0.0, 0.0)
        else:
            self.source = VoltageSchedule(voltage_schedule(self.config, self.config['sample_time']))
            self.joint_names = topics.RIG_JOINT_NAMES
            self.command_labels = topics.RIG_COMMAND_LABELS
            self.rest = (0.0,)
        self.command_pub = self.create_publisher(Float64MultiArray, 'commands', PUBLISH_QOS)
        self.state_pub = self.create_publisher(Float64MultiArray, 'excitation_state', PUBLISH_QOS)
        self.create_subscription(JointState, 'joint_states', self.on_measurement, CONTROL_QOS)
        self.diagnostics = DiagnosticsReporter(self, 'excitation')
        self._command_msg = to_multiarray(self.rest, self.command_labels)
        self._state_msg = to_multiarray([math.nan] * len(topics.EXCITATION_STATE_LABELS),
                                        topics.EXCITATION_STATE_LABELS)
        self._start_requested = False
        open_services(self, ((Trigger, '~/start', self.on_start), (Trigger, '~/stop', self.on_stop)))
        self.get_logger().info(f'{kind} excitation of {self.source.length} samples at '
                               f'{1.0 / self.config["sample_time"]:.0f} Hz, scenario {scenario.name}; '
                               'call ~/start to run it')

    def on_start(self, request, response):
        if self.source.active or self._start_requested:
            response.success, response.message = False, 'the excitation is already running'
            return response
        self._start_requested = True
        response.success = True
        response.message = f'{self.source.length} samples start with the next measurement'
        return response

    def on_stop(self, request, response):
        was = self.source.active or self._start_requested
        self._start_requested = False
        self.source.active = False
        response.success = True
        response.message = 'stopped, rest command' if was else 'was idle'
        return response

    def on_measurement(self, msg):
        stamp_ns = stamp_to_ns(msg.header.stamp)
        try:
            position, velocity, effort = from_joint_state(msg, self.joint_names)
            measurement = tuple(float(v) for v in position)
            if not all(math.isfinite(v) for v in measurement):
                raise CommandError(f'joint_states holds a non-finite value: {measurement}')
            if self._start_requested:
                self._start_requested = False
                self.source.start()
            command = self.source.update(stamp_ns * 1e-9, measurement)
        except CommandError as exc:
            self.diagnostics.fault('rejected_measurement', f'{exc}; rest command sent')
            command = self.rest
        command = (command,) if not isinstance(command, tuple) else command
        data = self._command_msg.data
        for j, v in enumerate(command):
            data[j] = v
        self.command_pub.publish(self._command_msg)
        state = self._state_msg.data
        state[0] = stamp_ns * 1e-9
        state[1] = 1.0 if self.source.active else 0.0
        state[2] = float(self.source.k)
        state[3] = command[0]
        state[4] = command[1] if len(command) > 1 else math.nan
        self.state_pub.publish(self._state_msg)
        if self.source.finished:
            self.diagnostics.set_value('finished', 'true')


main = main_for(ExcitationSource)

if __name__ == '__main__':
    main()
