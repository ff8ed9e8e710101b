"""pmsm_hosm_controller: PMSM position control by high-order sliding modes (spec pmsm_hosm.md §2–§5).

Each measurement on ``joint_states`` (the encoder angle θ) is answered at once with the stator voltages on
``commands``; the loop is paced by the plant, as the PWM carrier paces a drive.  Scheme A (chapter §2.2.1)
also uses the measured currents that come in the same message; scheme B with the observer in the loop
(§2.2.2, §5.2) needs the angle only.  What the controller estimates — speed from
the differentiator, observed currents, the load torque (§5.3) — goes out on ``state_estimate``, the
reference, error and voltages on ``controller_state``, one message each per sample.

Reference (``reference.source``):

* ``internal`` — the cos² trajectory of spec §7.1 (``reference.A``, ``reference.omega``), started by the
  ``~/start`` service (std_srvs/Trigger) at the next measurement; after ``reference.duration`` it holds
  the last position at rest.  ``~/stop`` returns to idle.
* ``topic`` — samples (θ, θ̇, θ̈, θ⃛, θ⁽⁴⁾) on ``reference``; the controller engages when a sample is
  within ``reference.max_step`` of the measured position and carries the newest sample forward to each
  measurement (Taylor, §3 needs the derivatives, not only θ).

The safe output is zero voltage.  It is sent while idle (so the plant's command watchdog stays fed), and
instead of the law for a measurement that is not finite (or lacks the currents the scheme needs), a
reference sample beyond ``reference.max_*`` or jumping by more than ``reference.max_step``, a reference
older than ``controller.measurement_timeout``.  None of these reaches the differentiators: the core refuses
non-finite input before touching its state.  Each refusal is counted on /diagnostics (``fault.<reason>``)
and named in ``controller_state``.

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
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.pmsm import topics
from robust_control_ros.pmsm.configure import (build_controller, internal_reference, needs_currents,
                                               resolve_controller, resolve_reference)
from robust_control_ros.pmsm.controller_b import SchemeBSignals
from robust_control_ros.pmsm.reference import checked_reference_sample, extrapolated
from robust_control_ros.ros.conversions import from_joint_state, from_multiarray, stamp_to_ns, to_multiarray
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
_NAN = float('nan')
_SAFE = (0.0, 0.0)


class PmsmHosmController(Node):
    """ROS adapter of :class:`~robust_control_ros.pmsm.controller_a.SchemeAController` and scheme B."""

    def __init__(self):
        super().__init__('pmsm_hosm_controller')
        scenario, values = declare_scenario_parameters(self, 'pmsm_hosm_controller',
                                                       read_only_prefixes=('params.', 'reference.'))
        self.params = unflatten(values, 'params')
        self.config = resolve_controller(unflatten(values, 'controller'))
        self.law = build_controller(self.params, self.config)
        self.reference_config = resolve_reference(unflatten(values, 'reference'))
        self.limits = self.reference_config['limits']
        self.trajectory = internal_reference(self.reference_config)
        self.tau = self.config['tau']
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.command_pub = self.create_publisher(Float64MultiArray, 'commands', PUBLISH_QOS)
        self.state_pub = self.create_publisher(Float64MultiArray, 'controller_state', PUBLISH_QOS)
        self.create_subscription(JointState, 'joint_states', self.on_measurement, CONTROL_QOS)
        if self.reference_config['source'] == 'topic':
            self.create_subscription(Float64MultiArray, 'reference', self.on_reference, CONTROL_QOS)
        self.create_service(Trigger, '~/start', self.on_start)
        self.create_service(Trigger, '~/stop', self.on_stop)

        self.watchdog = InputWatchdog('joint_states', self.config['measurement_timeout'], armed=False)
        self.supervisor = ControlSupervisor(self.tau, self.config['measurement_timeout'],
                                            following=_following(self.config))
        self.stats = LoopStats(self.tau)
        self.diagnostics = DiagnosticsReporter(self, 'controller')
        self.diagnostics.add_loop('loop', self.stats)
        self.diagnostics.add_watchdog(self.watchdog)
        self.create_timer(self.config['measurement_timeout'] / 2.0, self.check_watchdog)
        self.latency = LatencyWindow()
        # one message object per topic, refilled each sample: the layout (labels) never changes
        self._command_msg = to_multiarray(_SAFE, topics.COMMAND_LABELS)
        self._state_msg = to_multiarray([_NAN] * len(topics.CONTROLLER_STATE_LABELS), topics.CONTROLLER_STATE_LABELS)

        self._ref_sample = None       # newest accepted topic reference sample
        self._ref_received = None     # monotonic time it arrived
        self._ref_engaged = False
        self._warm_up()
        self.get_logger().info(
            f'scheme {self.config["scheme"]} ({self.config["gains"]}) at {1.0 / self.tau:.0f} Hz, reference '
            f'{self.reference_config["source"]}, scenario {scenario.name}'
            + ('; call ~/start to run the trajectory' if self.reference_config['source'] == 'internal' else ''))

    def _warm_up(self):
        """Run the law once on a throwaway copy so the first real sample is not slowed by first-call costs."""
        build_controller(self.params, self.config).update(0.0, 0.0, (0.0, 0.0), self.trajectory(0.0))

    def _on_set_parameters(self, parameters):
        """Accept a controller change (scheme, preset, estimator, observer) only while idle, and only if it builds."""
        values = {f'controller.{key}': parameter.value
                  for key, parameter in self.get_parameters_by_prefix('controller').items()}
        values.update({p.name: p.value for p in parameters})
        if not any(p.name.startswith('controller.') for p in parameters):
            return SetParametersResult(successful=True)
        if self.active:
            return SetParametersResult(successful=False,
                                       reason='the controller is running a trajectory: call ~/stop first')
        try:
            config = resolve_controller(unflatten(values, 'controller'))
            law = build_controller(self.params, config)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if config['tau'] != self.tau:
            return SetParametersResult(successful=False, reason='controller.tau is fixed at start-up')
        self.config, self.law = config, law
        self.watchdog.timeout_s = config['measurement_timeout']
        self.supervisor.set_timeout(config['measurement_timeout'])
        self.supervisor.following = _following(config)
        return SetParametersResult(successful=True)

    @property
    def active(self):
        return self.supervisor.active

    # -- services ---------------------------------------------------------------------------------------------
    def on_start(self, request, response):
        if self.reference_config['source'] != 'internal':
            response.success, response.message = False, 'reference.source is "topic": the reference stream drives'
        else:
            ok, text = self.supervisor.request_start()
            response.success = ok
            response.message = (f'trajectory of {self.reference_config["duration"]:g} s {text}' if ok
                                else 'a trajectory is already running')
        return response

    def on_stop(self, request, response):
        was = self.supervisor.state != 'idle'
        self.supervisor.stop()
        self._ref_engaged = False
        response.success = True
        response.message = 'stopped, zero voltage' if was else 'was idle'
        return response

    # -- inputs -----------------------------------------------------------------------------------------------
    def on_reference(self, msg):
        now = time.monotonic()
        try:
            values = from_multiarray(msg, len(topics.REFERENCE_LABELS), field='reference')
            previous = self._ref_sample if self._ref_engaged else None
            dt = now - self._ref_received if previous is not None else 0.0
            sample = checked_reference_sample(values, self.limits, previous, dt)
        except CommandError as exc:
            self._ref_engaged = False
            self.supervisor.stop()
            self._ref_sample = None
            self.diagnostics.fault('rejected_reference', f'{exc}; zero voltage until a valid reference near '
                                                         'the motor position arrives')
            return
        self._ref_sample = sample
        self._ref_received = now
        self.supervisor.rearm()     # a fresh plan: after a latched fault the stream may engage again

    def on_measurement(self, msg):
        wake_ns = time.monotonic_ns()
        stamp_ns = stamp_to_ns(msg.header.stamp)
        now = time.monotonic()
        wanted = topics.JOINT_NAMES if needs_currents(self.config) else topics.JOINT_NAMES[:1]
        try:
            position, _, _ = from_joint_state(msg, wanted)
            rejected = None
        except CommandError as exc:
            rejected = exc
        decision, clock_ns = screen_measurement(self, self.supervisor, self.diagnostics, stamp_ns, now,
                                                valid=rejected is None)
        if decision is None:
            return
        if rejected is not None:
            self._refuse(stamp_ns, 'rejected_measurement', f'{rejected}; zero voltage, differentiators untouched')
            return
        self.watchdog.feed(now)
        self.latency.add(clock_ns - stamp_ns)
        theta = float(position[0])
        currents = (float(position[1]), float(position[2])) if len(position) == 3 else (0.0, 0.0)
        if decision.fault is not None:      # a latched fault raised by this sample (a gap)
            self._fault(decision)
        self._answer(stamp_ns, theta, wake_ns, currents, decision)

    # -- the sample -------------------------------------------------------------------------------------------
    def _answer(self, stamp_ns, theta, wake_ns, currents, decision):
        if decision.engaged:
            self.law.reset()        # a new trajectory: the differentiators start from this sample
        reference, fault = self._reference_for(stamp_ns, theta)
        if fault is not None:
            self._refuse(stamp_ns, *fault, theta=theta)
            return
        if reference is None or not self.supervisor.active:  # idle or faulted
            self._publish(stamp_ns, _NAN, None, theta, _SAFE, self.supervisor.fault or 'ok')
            self._record(wake_ns)
            return
        t_ref = round((stamp_ns * 1e-9 - self.supervisor.start_stamp_s) / self.tau) * self.tau
        try:
            command = self.law.update(t_ref, theta, currents, reference)
        except CommandError as exc:
            self._refuse(stamp_ns, 'controller_refused', f'{exc}; zero voltage', theta=theta)
            return
        tripped = self.supervisor.check_error(t_ref, theta - reference[0])
        if tripped is not None:
            self._fault(tripped)
            self._publish(stamp_ns, t_ref, reference, theta, _SAFE, tripped.fault)
        else:
            self._publish(stamp_ns, t_ref, reference, theta, command, 'ok')
        self._record(wake_ns)

    def _reference_for(self, stamp_ns, theta):
        """(reference sample or None when idle, fault (key, text) or None) for the measurement at ``stamp_ns``."""
        if self.reference_config['source'] == 'internal':
            if not self.supervisor.active:
                return None, None
            t_ref = round((stamp_ns * 1e-9 - self.supervisor.start_stamp_s) / self.tau) * self.tau
            return self.trajectory(t_ref), None
        if self._ref_sample is None or self.supervisor.faulted:
            return None, None
        age = time.monotonic() - self._ref_received
        if age > self.config['measurement_timeout']:
            self._ref_engaged = False
            self.supervisor.stop()
            return None, ('stale_reference', f'no reference for {age:.3g} s; zero voltage')
        sample = extrapolated(self._ref_sample, age)
        if not self._ref_engaged:
            distance = sample[0] - theta
            if abs(distance) > self.limits.max_step:
                return None, ('rejected_reference', f'reference is {distance:.4g} rad from the motor position '
                                                    f'(limit {self.limits.max_step:g} rad); zero voltage')
            self._ref_engaged = True
            self.supervisor.engage(stamp_ns * 1e-9)
            self.law.reset()
        return sample, None

    def _fault(self, decision):
        """Report a latched fault; a topic reference must send a fresh sample before the law engages again."""
        self.diagnostics.fault(decision.fault, decision.message, level=ERROR)
        self._ref_engaged = False
        self._ref_sample = None

    def _refuse(self, stamp_ns, key, text, theta=_NAN):
        self.diagnostics.fault(key, text)
        self._publish(stamp_ns, _NAN, None, theta, _SAFE, key)

    def _record(self, wake_ns):
        done_ns = time.monotonic_ns()
        self.stats.record(wake_ns, wake_ns, done_ns)
        if self.latency.count % 100 == 0:
            for key, value in self.latency.snapshot('measurement_latency').items():
                self.diagnostics.set_value(key, value)

    def _publish(self, stamp_ns, t_ref, reference, theta, command, fault):
        self._command_msg.data = array.array('d', command)
        self.command_pub.publish(self._command_msg)
        th_ref = reference[0] if reference is not None else _NAN
        signals = self.law.signals if reference is not None and fault == 'ok' else None
        self._state_msg.data = array.array('d', (
            stamp_ns * 1e-9, t_ref, 1.0 if self.active else 0.0, th_ref,
            reference[1] if reference is not None else _NAN, theta, theta - th_ref, command[0], command[1],
            topics.FAULT_CODES[fault], *_estimates(signals)))
        self.state_pub.publish(self._state_msg)

    def check_watchdog(self):
        stale = self.supervisor.check_stale(time.monotonic())
        if stale is not None:
            self.watchdog.is_stale(time.monotonic())   # count the trip
            self._fault(stale)
            self._command_msg.data = array.array('d', _SAFE)
            self.command_pub.publish(self._command_msg)


def _following(config):
    return FollowingErrorWindow(config['following_error_window'], config['following_error_time'])


def _estimates(signals):
    """(speed, i_d, i_q, load torque, z0 … z3) of the law's last sample; NaN where the scheme has none."""
    if signals is None:
        return (_NAN,) * 8
    if isinstance(signals, SchemeBSignals):
        return (signals.x2_hat, signals.x3_hat, signals.x4_hat, _NAN,
                signals.z02, signals.z12, signals.z22, signals.z32)
    return (signals.x2_hat, _NAN, _NAN, signals.tl_hat, signals.z0, signals.z1, signals.z2, _NAN)


main = main_for(PmsmHosmController)

if __name__ == '__main__':
    main()
