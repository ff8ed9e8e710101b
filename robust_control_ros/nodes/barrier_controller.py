"""barrier_controller: the boom-barrier opening controller at the driver's 100 Hz period.

Each measurement on ``joint_states`` is answered at once with a duty on ``commands`` and a record
of the update on ``controller_state``.  The loop is paced by the measurements, not by a timer of
its own: on the machine the controller is synchronised with the rectified mains, and the
plant — simulator or drive — is that clock here.  A free-running timer would beat against it and
hand some duties to the wrong period.

An opening starts on the ``~/open`` service (std_srvs/Trigger) and runs for ``reference.duration``
seconds of measurement time, after which the duty returns to 0 (docs/scenarios.md).  ``~/close``
aborts an opening (duty 0; the closing manoeuvre itself is not modelled).  While idle the
controller answers every measurement with duty 0, so the command stream stays alive for the
plant's watchdog.

The per-sample logic is :class:`robust_control_ros.barrier.supervised.SupervisedBarrierController` (no rclpy),
which a composed loop (``control_loop``) drives the same way, straight from the plant.

Supervision (:mod:`robust_control_ros.supervision`): a measurement whose stamp repeats the last one,
goes back, or runs ahead of this node's clock is not answered.  A gap longer than
``controller.measurement_timeout`` between two measurements while opening (in their stamps or their
arrival: a stalled controller, a lost link), or no measurement for that long, aborts the opening with
duty 0 and an ERROR on /diagnostics; the controller never jumps ahead on its reference, and only a new
``~/open`` starts again.  ``controller.following_error_window`` (motor rad, 0 = off) and
``controller.following_error_time`` abort it the same way when the angle error stays beyond the window.
"""
import time

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.barrier import topics
from robust_control_ros.barrier.configure import unflatten
from robust_control_ros.barrier.params import BarrierParams
from robust_control_ros.barrier.supervised import SupervisedBarrierController
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.ros.composed import call_core
from robust_control_ros.ros.conversions import from_joint_state, stamp_to_ns, to_multiarray
from robust_control_ros.ros.diagnostics import (ERROR, WARN, DiagnosticsReporter, locked_subscription,
                                                scenario_peers)
from robust_control_ros.ros.latency import LatencyWindow
from robust_control_ros.ros.node_main import DEFERRED_SERVICES, main_for, open_services
from robust_control_ros.ros.qos import CONTROL_QOS, PUBLISH_QOS
from robust_control_ros.ros.scenario_params import declare_scenario_parameters
from robust_control_ros.ros.timing import LoopStats
from robust_control_ros.ros.watchdog import InputWatchdog


class BarrierController(Node):
    """ROS adapter of :class:`robust_control_ros.barrier.supervised.SupervisedBarrierController`.

    Parameters
    ----------
    composed : robust_control_ros.ros.composed.ComposedLoop, optional
        The controller of a composed loop: the loop process runs the core on the plant's measurements, this node
        forwards services and gain changes to it and publishes its outputs.  None (default): on topics.
    """

    def __init__(self, composed=None):
        super().__init__('barrier_controller', **DEFERRED_SERVICES)
        scenario, values = declare_scenario_parameters(self, 'barrier_controller',
                                                       read_only_prefixes=('params.', 'reference.'))
        self.parameter_values = values
        self.params = BarrierParams.from_mapping(unflatten(values, 'params'), where='params')
        self.period = self.tau = self.params.T
        self.diagnostics = DiagnosticsReporter(self, 'controller')
        self.core = SupervisedBarrierController(self.params, values, self._report_fault, log=self.get_logger().info)
        self.composed = composed
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.source_lock = None
        if composed is None:
            self.command_pub = self.create_publisher(Float64MultiArray, 'commands', PUBLISH_QOS)
            self.state_pub = self.create_publisher(Float64MultiArray, 'controller_state', PUBLISH_QOS)
            self.source_lock = locked_subscription(self, self.diagnostics, JointState, 'joint_states',
                                                   self.on_measurement, CONTROL_QOS, scenario_peers(self, scenario))
        else:
            composed.batch(self, 'commands', topics.COMMAND_LABELS)
            composed.batch(self, 'controller_state', topics.CONTROLLER_STATE_LABELS)
            composed.attach('controller', self.diagnostics)

        self.watchdog = InputWatchdog('joint_states', self.core.config['measurement_timeout'], armed=False)
        self.stats = LoopStats(self.period) if composed is None else composed.stats
        self.diagnostics.add_loop('loop', self.stats)
        if composed is None:
            self.create_timer(self.period, self.check_watchdog)
            self.diagnostics.add_watchdog(self.watchdog)
        self._finished = 0
        self.latency = LatencyWindow()  # joint_states stamp -> received here, one DDS hop
        open_services(self, ((Trigger, '~/open', self.on_open),
                             (Trigger, '~/close', self.on_close)), hold=composed is not None)
        self.get_logger().info(f'{self.core.config["kind"]} controller ready (scenario {scenario.name})'
                               + (', in a composed loop' if composed is not None else '')
                               + '; call ~/open to start an opening')

    def _report_fault(self, key, text, error):
        self.diagnostics.fault(key, text, level=ERROR if error else WARN)

    def _core(self, method, *args):
        """``method(*args)`` of the controller core: this node's, or the composed loop's between two ticks."""
        return call_core(self.composed, self.core, 'controller', method, *args)

    @property
    def active(self):
        return self.core.active

    def _on_set_parameters(self, parameters):
        """Accept a gain change only if the whole controller section still builds (names the bad field)."""
        values = {f'controller.{key}': parameter.value
                  for key, parameter in self.get_parameters_by_prefix('controller').items()}
        values.update({p.name: p.value for p in parameters if p.name.startswith('controller.')})
        if not any(p.name.startswith('controller.') for p in parameters):
            return SetParametersResult(successful=True)
        try:
            timeout = self.core.reconfigure(values)         # builds it here first: a bad field is named at once
            if self.composed is not None:
                self._core('reconfigure', values)
        except (ConfigError, TimeoutError, RuntimeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.watchdog.timeout_s = timeout
        return SetParametersResult(successful=True)

    # -- services -------------------------------------------------------------------------------
    def on_open(self, request, response):
        if self.source_lock is not None:     # a new run: the measurements' publisher is chosen anew
            self.source_lock.reset()
        try:
            response.success, response.message = self._core('open')
        except (TimeoutError, RuntimeError) as exc:
            response.success, response.message = False, str(exc)
        return response

    def on_close(self, request, response):
        try:
            was_active = self._core('close')
        except (TimeoutError, RuntimeError) as exc:
            response.success, response.message = False, str(exc)
            return response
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
            measurement, rejected = (float(position[0]), float(velocity[0])), None
        except CommandError as exc:
            measurement, rejected = None, exc
        clock_ns = self.get_clock().now().nanoseconds
        answer = self.core.sample(stamp_ns, measurement, now, clock_ns, rejected=rejected)
        if answer is None:
            return
        if rejected is None:
            self.watchdog.feed(now)
            self.latency.add(clock_ns - stamp_ns)
        if self.core.finished > self._finished:
            self._finished = self.core.finished
            self.get_logger().info('opening finished: duty 0')
        command, row = answer
        self.command_pub.publish(to_multiarray(command, topics.COMMAND_LABELS))
        self.state_pub.publish(to_multiarray(row, topics.CONTROLLER_STATE_LABELS))
        if rejected is None:
            self.stats.record(wake_ns, wake_ns, time.monotonic_ns())
            if self.latency.count % 10 == 0:
                for key, value in self.latency.snapshot('measurement_latency').items():
                    self.diagnostics.set_value(key, value)

    def check_watchdog(self):
        if self.core.check_stale(time.monotonic()):
            self.watchdog.is_stale(time.monotonic())   # count the trip
            self.command_pub.publish(to_multiarray([0.0], topics.COMMAND_LABELS))


main = main_for(BarrierController)

if __name__ == '__main__':
    main()
