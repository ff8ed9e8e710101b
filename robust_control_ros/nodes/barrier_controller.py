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
plant's watchdog.

Supervision (:mod:`robust_control_ros.supervision`): a measurement whose stamp repeats the last one,
goes back, or runs ahead of this node's clock is not answered.  A gap longer than
``controller.measurement_timeout`` between two measurements while opening (in their stamps or their
arrival: a stalled controller, a lost link), or no measurement for that long, aborts the opening with
duty 0 and an ERROR on /diagnostics; the controller never jumps ahead on its reference, and only a new
``~/open`` starts again.  ``controller.following_error_window`` (motor rad, 0 = off) and
``controller.following_error_time`` abort it the same way when the angle error stays beyond the window.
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
from robust_control_ros.ros.diagnostics import ERROR, DiagnosticsReporter
from robust_control_ros.ros.latency import LatencyWindow
from robust_control_ros.ros.node_main import main_for
from robust_control_ros.ros.scenario_params import declare_scenario_parameters
from robust_control_ros.ros.supervised import screen_measurement
from robust_control_ros.ros.timing import LoopStats
from robust_control_ros.ros.watchdog import InputWatchdog
from robust_control_ros.supervision import ControlSupervisor, FollowingErrorWindow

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
        self.supervisor = ControlSupervisor(
            self.period, self.config['measurement_timeout'], duration_s=self.duration,
            following=FollowingErrorWindow(self.config['following_error_window'],
                                           self.config['following_error_time']))

    @property
    def active(self):
        return self.supervisor.active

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
        self.supervisor.set_timeout(config['measurement_timeout'])
        self.supervisor.following = FollowingErrorWindow(config['following_error_window'],
                                                         config['following_error_time'])
        return SetParametersResult(successful=True)

    # -- services -------------------------------------------------------------------------------
    def on_open(self, request, response):
        ok, text = self.supervisor.request_start()
        response.success = ok
        response.message = f'opening: {self.duration:g} s manoeuvre {text}' if ok else 'already opening'
        return response

    def on_close(self, request, response):
        was_active = self.supervisor.state != 'idle'
        self.supervisor.stop()
        response.success = False
        response.message = ('opening aborted, duty 0; ' if was_active else '') + \
            'the closing manoeuvre is not modelled (only the opening is, spec section 0)'
        return response

    # -- loop -------------------------------------------------------------------------------------
    def on_measurement(self, msg):
        wake_ns = time.monotonic_ns()
        stamp_ns = stamp_to_ns(msg.header.stamp)
        now = time.monotonic()
        try:
            position, velocity, _ = from_joint_state(msg, (topics.JOINT_NAMES[0],), require_velocity=True)
            rejected = None
        except CommandError as exc:
            rejected = exc
        decision, clock_ns = screen_measurement(self, self.supervisor, self.diagnostics, stamp_ns, now,
                                                valid=rejected is None)
        if decision is None:
            return
        if rejected is not None:
            self.diagnostics.fault('rejected_measurement', f'{rejected}; duty set to 0')
            self._publish(stamp_ns, math.nan, BarrierCommand.safe(), 'rejected_measurement')
            return
        self.watchdog.feed(now)
        self.latency.add(clock_ns - stamp_ns)
        if decision.fault is not None:
            self._report(decision)
        if decision.finished:
            self.get_logger().info('opening finished: duty 0')
        command, fault = BarrierCommand.safe(), self.supervisor.fault or 'ok'
        t_ref = decision.t_ref
        if decision.action == 'control':
            measurement = BarrierMeasurement(theta_m=float(position[0]), omega_m=float(velocity[0]))
            try:
                command = self.law.update(t_ref, measurement, self.reference.sample(t_ref))
            except CommandError as exc:
                self.diagnostics.fault('rejected_measurement', f'{exc}; duty set to 0')
                command, fault = BarrierCommand.safe(), 'rejected_measurement'
            else:
                tripped = self.supervisor.check_error(t_ref, command.e_theta)
                if tripped is not None:
                    self._report(tripped)
                    command, fault = BarrierCommand.safe(), tripped.fault
        self._publish(stamp_ns, t_ref, command, fault)
        done_ns = time.monotonic_ns()
        self.stats.record(wake_ns, wake_ns, done_ns)
        if self.latency.count % 10 == 0:
            for key, value in self.latency.snapshot('measurement_latency').items():
                self.diagnostics.set_value(key, value)

    def _publish(self, stamp_ns, t_ref, command, fault='ok'):
        self.command_pub.publish(to_multiarray([command.delta], topics.COMMAND_LABELS))
        ref = self.reference.sample(t_ref) if self.active and math.isfinite(t_ref) else None
        self.state_pub.publish(to_multiarray([
            stamp_ns * 1e-9, t_ref, 1.0 if self.active else 0.0,
            ref.theta_m if ref else math.nan, ref.omega_m if ref else math.nan,
            command.u_ff, command.u_fb, command.u, command.u_s, command.delta, command.e_theta, command.e_omega,
            topics.FAULT_CODES[fault],
        ], topics.CONTROLLER_STATE_LABELS))

    def _report(self, decision):
        self.diagnostics.fault(decision.fault, decision.message, level=ERROR)

    def check_watchdog(self):
        stale = self.supervisor.check_stale(time.monotonic())
        if stale is not None:
            self.watchdog.is_stale(time.monotonic())   # count the trip
            self._report(stale)
            self.command_pub.publish(to_multiarray([0.0], topics.COMMAND_LABELS))


main = main_for(BarrierController)

if __name__ == '__main__':
    main()
