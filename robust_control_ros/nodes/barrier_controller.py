"""barrier_controller: the boom-barrier opening controller at the driver's 100 Hz period.

Each measurement on ``joint_states`` is answered at once with a duty on ``commands`` and a record
of the update on ``controller_state``.  The loop is paced by the measurements, not by a timer of
its own: on the machine the controller is synchronised with the rectified mains (spec §0), and the
plant — simulator or drive — is that clock here.  A free-running timer would beat against it and
hand some duties to the wrong period.

An opening starts on the ``~/open`` service (std_srvs/Trigger) and runs for ``reference.duration``
seconds of measurement time, after which the duty returns to 0 (spec §6.1 step 5).  ``~/close``
aborts an opening (duty 0; the closing manoeuvre itself is not modelled, spec §0).  While idle the
controller answers every measurement with duty 0, so the command stream stays alive for the
plant's watchdog.  If the measurements stop while opening, a watchdog aborts the manoeuvre and
sends duty 0.
"""
import math
import time

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.barrier import topics
from robust_control_ros.barrier.configure import (FRESH_DESIGN, build_controller, controller_parts,
                                                  resolve_controller, resolve_reference, unflatten)
from robust_control_ros.barrier.control import BarrierCommand
from robust_control_ros.barrier.params import BarrierParams
from robust_control_ros.barrier.plant import BarrierMeasurement
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.ros.conversions import from_joint_state, stamp_to_ns, to_multiarray
from robust_control_ros.ros.diagnostics import DiagnosticsReporter
from robust_control_ros.ros.latency import LatencyWindow
from robust_control_ros.ros.node_main import main_for
from robust_control_ros.ros.scenario_params import declare_scenario_parameters
from robust_control_ros.ros.timing import LoopStats
from robust_control_ros.ros.watchdog import InputWatchdog

PUBLISH_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
#: only the newest measurement is worth answering; an older one queued behind it is stale
CONTROL_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


class BarrierController(Node):
    """ROS adapter of the barrier control laws (:mod:`robust_control_ros.barrier.control`)."""

    def __init__(self):
        super().__init__('barrier_controller')
        scenario, values = declare_scenario_parameters(self, 'barrier_controller',
                                                       read_only_prefixes=('params.', 'reference.'))
        self.params = BarrierParams.from_mapping(unflatten(values, 'params'), where='params')
        self.period = self.params.T
        self._configure(values)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.command_pub = self.create_publisher(Float64MultiArray, 'commands', PUBLISH_QOS)
        self.state_pub = self.create_publisher(Float64MultiArray, 'controller_state', PUBLISH_QOS)
        self.create_subscription(JointState, 'joint_states', self.on_measurement, CONTROL_QOS)
        self.create_service(Trigger, '~/open', self.on_open)
        self.create_service(Trigger, '~/close', self.on_close)
        self.create_timer(self.period, self.check_watchdog)

        self.stats = LoopStats(self.period)
        self.diagnostics = DiagnosticsReporter(self, 'controller')
        self.diagnostics.add_loop('loop', self.stats)
        self.diagnostics.add_watchdog(self.watchdog)

        self.latency = LatencyWindow()  # joint_states stamp -> received here, one DDS hop
        self.active = False
        self._start_ns = None
        self._open_requested = False
        self._last_wake_ns = None
        self.get_logger().info(f'{self.config["kind"]} controller ready (scenario {scenario.name}); '
                               f'call ~/open to start an opening')

    def _configure(self, values):
        self.duration = values['reference.duration']
        raw_reference = {k: v for k, v in unflatten(values, 'reference').items() if k != 'duration'}
        reference, design = resolve_reference(raw_reference, self.params, self.duration)
        if reference.get('design') == FRESH_DESIGN:
            from robust_control_ros.barrier.design import run_design
            self.get_logger().info('designing reference and gains for these parameters (reference.design: fresh)')
            design = run_design(self.params, log=self.get_logger().info)
        self.design = design
        self.config = resolve_controller(unflatten(values, 'controller'), self.params, design)
        sections = {'controller': self.config, 'reference': reference}
        self.law, self.reference, _ = controller_parts(self.params, sections, self.duration, design)
        self.watchdog = InputWatchdog('joint_states', self.config['measurement_timeout'], armed=False)

    def _on_set_parameters(self, parameters):
        """Accept a gain change only if the whole controller section still builds (names the bad field)."""
        values = {f'controller.{key}': parameter.value
                  for key, parameter in self.get_parameters_by_prefix('controller').items()}
        values.update({p.name: p.value for p in parameters})
        try:
            config = resolve_controller(unflatten(values, 'controller'), self.params, self.design)
            law = build_controller(self.params, config, self.design)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.config, self.law = config, law
        self.watchdog.timeout_s = config['measurement_timeout']
        return SetParametersResult(successful=True)

    # -- services -------------------------------------------------------------------------------
    def on_open(self, request, response):
        if self.active:
            response.success, response.message = False, 'already opening'
            return response
        self._open_requested = True
        response.success = True
        response.message = f'opening: {self.duration:g} s manoeuvre starts with the next measurement'
        return response

    def on_close(self, request, response):
        was_active = self.active or self._open_requested
        self._stop_manoeuvre()
        response.success = False
        response.message = ('opening aborted, duty 0; ' if was_active else '') + \
            'the closing manoeuvre is not modelled (only the opening is, spec section 0)'
        return response

    def _stop_manoeuvre(self):
        self.active = False
        self._open_requested = False
        self._start_ns = None

    # -- loop -------------------------------------------------------------------------------------
    def on_measurement(self, msg):
        wake_ns = time.monotonic_ns()
        stamp_ns = stamp_to_ns(msg.header.stamp)
        try:
            position, velocity, _ = from_joint_state(msg, (topics.JOINT_NAMES[0],))
        except CommandError as exc:
            self.diagnostics.fault('rejected_measurement', f'{exc}; duty set to 0')
            self._publish(stamp_ns, math.nan, BarrierCommand.safe())
            return
        self.watchdog.feed(time.monotonic())
        self.latency.add(self.get_clock().now().nanoseconds - stamp_ns)
        if self._open_requested:
            self._open_requested = False
            self.active = True
            self._start_ns = stamp_ns
        t_ref = math.nan
        command = BarrierCommand.safe()
        if self.active:
            k = round((stamp_ns - self._start_ns) * 1e-9 / self.period)
            t_ref = k * self.period
            if t_ref >= self.duration - 1e-9:
                self.get_logger().info('opening finished: duty 0')
                self._stop_manoeuvre()
            else:
                measurement = BarrierMeasurement(theta_m=float(position[0]), omega_m=float(velocity[0]))
                try:
                    command = self.law.update(t_ref, measurement, self.reference.sample(t_ref))
                except CommandError as exc:
                    self.diagnostics.fault('rejected_measurement', f'{exc}; duty set to 0')
                    command = BarrierCommand.safe()
        self._publish(stamp_ns, t_ref, command)
        done_ns = time.monotonic_ns()
        self.stats.record(wake_ns, wake_ns, done_ns)
        if self.latency.count % 10 == 0:
            for key, value in self.latency.snapshot('measurement_latency').items():
                self.diagnostics.set_value(key, value)

    def _publish(self, stamp_ns, t_ref, command):
        self.command_pub.publish(to_multiarray([command.delta], topics.COMMAND_LABELS))
        ref = self.reference.sample(t_ref) if self.active and math.isfinite(t_ref) else None
        self.state_pub.publish(to_multiarray([
            stamp_ns * 1e-9, t_ref, 1.0 if self.active else 0.0,
            ref.theta_m if ref else math.nan, ref.omega_m if ref else math.nan,
            command.u_ff, command.u_fb, command.u, command.u_s, command.delta, command.e_theta, command.e_omega,
        ], topics.CONTROLLER_STATE_LABELS))

    def check_watchdog(self):
        if self.active and self.watchdog.is_stale(time.monotonic()):
            self._stop_manoeuvre()
            self.diagnostics.fault('stale_measurement',
                                   f'no joint_states for {self.watchdog.timeout_s:g} s while opening: '
                                   'manoeuvre aborted, duty 0')
            self.command_pub.publish(to_multiarray([0.0], topics.COMMAND_LABELS))


main = main_for(BarrierController)

if __name__ == '__main__':
    main()
