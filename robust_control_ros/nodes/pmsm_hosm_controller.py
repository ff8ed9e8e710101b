"""pmsm_hosm_controller: PMSM position control by high-order sliding modes (chapter Sec. 2.2).

Each measurement on ``joint_states`` (the encoder angle θ) is answered at once with the stator voltages on
``commands``; the loop is paced by the plant, as the PWM carrier paces a drive.  Scheme A (chapter Sec. 2.2.1)
also uses the measured currents that come in the same message; scheme B with the observer in the loop
(chapter Sec. 2.2.2) needs the angle only.  What the controller estimates — speed from
the differentiator, observed currents, the load torque (chapter Sec. 2.2.3) — goes out on ``state_estimate``, the
reference, error and voltages on ``controller_state``, one message each per sample.

Reference (``reference.source``):

* ``internal`` — the cos² trajectory of the PMSM scenarios (docs/scenarios.md; ``reference.A``,
  ``reference.omega``), started by the
  ``~/start`` service (std_srvs/Trigger) at the next measurement; after ``reference.duration`` it holds
  the last position at rest.  ``~/stop`` returns to idle.
* ``topic`` — samples (θ, θ̇, θ̈, θ⃛, θ⁽⁴⁾) on ``reference``; the controller engages when a sample is
  within ``reference.max_step`` of the measured position and carries the newest sample forward to each
  measurement (the Taylor discretisation needs the derivatives, not only θ).

The safe output is zero voltage.  It is sent while idle (so the plant's command watchdog stays fed), and
instead of the law for a measurement that is not finite (or lacks the currents the scheme needs), a
reference sample beyond ``reference.max_*`` or jumping by more than ``reference.max_step``, a reference
older than ``controller.measurement_timeout``.  None of these reaches the differentiators: the core refuses
non-finite input before touching its state.  Each refusal is counted on /diagnostics (``fault.<reason>``)
and named in ``controller_state``.

The per-sample logic is :class:`robust_control_ros.pmsm.supervised.SupervisedPmsmController` (no rclpy), which a
composed loop (``control_loop``) drives the same way, straight from the plant.

Supervision (:mod:`robust_control_ros.supervision`): a measurement whose stamp repeats the last one, goes
back, or runs ahead of this node's clock is not answered.  Three faults end the trajectory with zero voltage
and an ERROR on /diagnostics, latched until ``~/start`` (internal reference) or a fresh reference sample
(topic reference): a gap longer than ``controller.measurement_timeout`` between two measurements (stamps or
arrival), no measurement for that long (a timer), and a following error |θ − θ_ref| beyond
``controller.following_error_window`` for ``controller.following_error_time`` (the CiA 402 following-error
window).  The controller never jumps ahead on its trajectory after a stall.
"""
import array
import time

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.pmsm import topics
from robust_control_ros.pmsm.configure import resolve_controller, resolve_reference
from robust_control_ros.pmsm.supervised import SAFE, SupervisedPmsmController
from robust_control_ros.ros.composed import call_core
from robust_control_ros.ros.conversions import from_joint_state, from_multiarray, stamp_to_ns, to_multiarray
from robust_control_ros.ros.diagnostics import (ERROR, WARN, DiagnosticsReporter, locked_subscription,
                                                scenario_peers)
from robust_control_ros.ros.latency import LatencyWindow
from robust_control_ros.ros.node_main import DEFERRED_SERVICES, main_for, open_services
from robust_control_ros.ros.qos import CONTROL_QOS, PUBLISH_QOS
from robust_control_ros.ros.scenario_params import declare_scenario_parameters
from robust_control_ros.ros.timing import LoopStats
from robust_control_ros.ros.watchdog import InputWatchdog

_NAN = float('nan')


class PmsmHosmController(Node):
    """ROS adapter of :class:`~robust_control_ros.pmsm.supervised.SupervisedPmsmController`.

    Parameters
    ----------
    composed : robust_control_ros.ros.composed.ComposedLoop, optional
        The controller of a composed loop: the loop process runs the core on the plant's measurements, this node
        forwards services, parameter changes and reference samples to it and publishes its outputs; no
        ``joint_states`` subscription, no watchdog timer (the loop owns the timing).  None (default): a node of
        its own on topics.
    """

    def __init__(self, composed=None):
        super().__init__('pmsm_hosm_controller', **DEFERRED_SERVICES)
        scenario, values = declare_scenario_parameters(self, 'pmsm_hosm_controller',
                                                       read_only_prefixes=('params.', 'reference.'))
        self.parameter_values = values
        self.diagnostics = DiagnosticsReporter(self, 'controller')
        self.core = SupervisedPmsmController(unflatten(values, 'params'),
                                             resolve_controller(unflatten(values, 'controller')),
                                             resolve_reference(unflatten(values, 'reference')), self._report)
        self.tau = self.core.tau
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
        if not self.core.internal:
            self.create_subscription(Float64MultiArray, 'reference', self.on_reference, CONTROL_QOS)

        timeout = self.core.config['measurement_timeout']
        self.watchdog = InputWatchdog('joint_states', timeout, armed=False)
        self.stats = LoopStats(self.tau) if composed is None else composed.stats
        self.diagnostics.add_loop('loop', self.stats)
        self.latency = LatencyWindow()
        if composed is None:
            self.diagnostics.add_watchdog(self.watchdog)
            self.create_timer(timeout / 2.0, self.check_watchdog)
            # one message object per topic, refilled each sample: the layout (labels) never changes
            self._command_msg = to_multiarray(SAFE, topics.COMMAND_LABELS)
            self._state_msg = to_multiarray([_NAN] * len(topics.CONTROLLER_STATE_LABELS),
                                            topics.CONTROLLER_STATE_LABELS)
        config = self.core.config
        open_services(self, ((Trigger, '~/start', self.on_start),
                             (Trigger, '~/stop', self.on_stop)), hold=composed is not None)
        self.get_logger().info(
            f'scheme {config["scheme"]} ({config["gains"]}) at {1.0 / self.tau:.0f} Hz, reference '
            f'{self.core.reference_config["source"]}, scenario {scenario.name}'
            + (', in a composed loop' if composed is not None else '')
            + ('; call ~/start to run the trajectory' if self.core.internal else ''))

    def _report(self, key, text, error):
        self.diagnostics.fault(key, text, level=ERROR if error else WARN)

    def _core(self, method, *args):
        """``method(*args)`` of the controller core: this node's, or the composed loop's between two ticks."""
        return call_core(self.composed, self.core, 'controller', method, *args)

    def _on_set_parameters(self, parameters):
        """Accept a controller change (scheme, preset, estimator, observer) only while idle, and only if it builds."""
        if not any(p.name.startswith('controller.') for p in parameters):
            return SetParametersResult(successful=True)
        values = {f'controller.{key}': parameter.value
                  for key, parameter in self.get_parameters_by_prefix('controller').items()}
        values.update({p.name: p.value for p in parameters})
        try:
            config = resolve_controller(unflatten(values, 'controller'))
            reason = self._core('reconfigure', config)
            if reason is None and self.composed is not None:
                self.core.reconfigure(config)       # this node's copy (idle) keeps the configuration it reports
        except (ConfigError, TimeoutError, RuntimeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if reason is not None:
            return SetParametersResult(successful=False, reason=reason)
        self.watchdog.timeout_s = config['measurement_timeout']
        return SetParametersResult(successful=True)

    @property
    def active(self):
        return self.core.active

    # -- services ---------------------------------------------------------------------------------------------
    def on_start(self, request, response):
        if self.source_lock is not None:     # a new run: the measurements' publisher is chosen anew
            self.source_lock.reset()
        try:
            response.success, response.message = self._core('start')
        except (TimeoutError, RuntimeError) as exc:
            response.success, response.message = False, str(exc)
        return response

    def on_stop(self, request, response):
        try:
            was = self._core('stop')
        except (TimeoutError, RuntimeError) as exc:
            response.success, response.message = False, str(exc)
            return response
        response.success = True
        response.message = 'stopped, zero voltage' if was else 'was idle'
        return response

    # -- inputs -----------------------------------------------------------------------------------------------
    def on_reference(self, msg):
        try:
            values = from_multiarray(msg, len(topics.REFERENCE_LABELS), field='reference')
        except CommandError as exc:
            self._core('refuse_reference', str(exc))
            return
        self._core('reference', [float(v) for v in values])

    def on_measurement(self, msg):
        wake_ns = time.monotonic_ns()
        stamp_ns = stamp_to_ns(msg.header.stamp)
        now = time.monotonic()
        try:
            position, _, _ = from_joint_state(msg, self.core.wanted_joints)
            rejected = None
        except CommandError as exc:
            position, rejected = None, exc
        clock_ns = self.get_clock().now().nanoseconds
        answer = self.core.sample(stamp_ns, position, now, clock_ns, rejected=rejected)
        if answer is None:
            return
        if rejected is None:
            self.watchdog.feed(now)
            self.latency.add(clock_ns - stamp_ns)
        command, row = answer
        self._command_msg.data = array.array('d', command)
        self.command_pub.publish(self._command_msg)
        self._state_msg.data = array.array('d', row)
        self.state_pub.publish(self._state_msg)
        self._record(wake_ns)

    def _record(self, wake_ns):
        done_ns = time.monotonic_ns()
        self.stats.record(wake_ns, wake_ns, done_ns)
        if self.latency.count % 100 == 0:
            for key, value in self.latency.snapshot('measurement_latency').items():
                self.diagnostics.set_value(key, value)

    def check_watchdog(self):
        if self.core.check_stale(time.monotonic()):
            self.watchdog.is_stale(time.monotonic())   # count the trip
            self._command_msg.data = array.array('d', SAFE)
            self.command_pub.publish(self._command_msg)


main = main_for(PmsmHosmController)

if __name__ == '__main__':
    main()
