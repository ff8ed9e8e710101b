"""ra_pkm_controller: control of the redundantly actuated 3-RRR parallel robot (spec ra_pkm.md §2.6, §4).

Each measurement on ``joint_states`` (the three actuated angles and rates) is answered at once with the motor
torques on ``commands``: the configuration estimate of §2.6, then the law of ``controller.mode`` — ``pd``
(decentralised PD, §4.1), ``pd_af`` (PD + antagonism filter, §4.2), ``apd`` (§4.4), ``ctc`` (computed torque in
redundant coordinates with the max-det pair of (27), §4.5) or ``ctc_minimal`` (§4.3, for comparison).  The mode
may be changed at run time (``ros2 param set /ra_pkm/ra_pkm_controller controller.mode ctc``): the torque
difference is faded out over ``controller.switch_time``, so there is no torque jump.  ``controller.torque_limit``
(always enforced) may be changed too; the other settings are fixed at start-up.

``controller_state`` carries, per sample, the EE estimate and its error, the torques before and after the
limit, the antagonistic (null-space) torque η̂η̂ᵀc and its norm — the prestress — and the pair used by (27);
/diagnostics reports the prestress, the EE error and the mode with the loop statistics.

The EE reference (``reference.*``: the triangle of §6.1 or a setpoint) starts with ``~/start`` at the next
measurement; ``~/stop`` returns to idle.  The safe output is zero torque: sent while idle, and for a measurement
the controller refuses (non-finite, wrong size, angles that fit no closed configuration — a working-mode flip
or an encoder fault — or a configuration next to a singularity; the law's state is not touched); the next
valid sample resumes the law.

Supervision (:mod:`robust_control_ros.supervision`): a measurement whose stamp repeats the last one, goes back
or runs ahead of this node's clock is not answered.  No measurement for ``watchdog.measurement_timeout``, two
valid measurements further apart than that (in stamps or in arrival: a stalled controller), or an EE position
error beyond ``watchdog.following_error_window`` (m, 0 = off) for ``watchdog.following_error_time`` aborts
the run: zero torque, an ERROR on /diagnostics, and zero torque until the next ``~/start``.  The controller
never jumps ahead on its reference.
"""
import array
import math
import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros import config_values as cv
from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.ra_pkm import topics
from robust_control_ros.ra_pkm.configure import (FOLLOWING_ERROR_LIMITS, build_controller, resolve_controller,
                                                  resolve_reference)
from robust_control_ros.ra_pkm.control_step import N_SIGNALS, SIGNAL_LAYOUT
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
CONTROL_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
#: Parameters that may change while running; the rest are fixed at start-up.
RUNTIME = ('controller.mode', 'controller.torque_limit')
_ZERO = (0.0, 0.0, 0.0)
_NAN6 = (math.nan,) * 6
_PRESTRESS = SIGNAL_LAYOUT['prestress'][0]
_EE_ERROR = SIGNAL_LAYOUT['ee_error'][0]


class RaPkmController(Node):
    """ROS adapter of :class:`robust_control_ros.ra_pkm.controllers.RaPkmController`."""

    def __init__(self):
        super().__init__('ra_pkm_controller')
        scenario, values = declare_scenario_parameters(self, 'ra_pkm_controller',
                                                       read_only_prefixes=('model.', 'reference.'))
        self.model = unflatten(values, 'model')
        self.config = resolve_controller(unflatten(values, 'controller'))
        self.law = build_controller(self.model, self.config)
        self.reference = resolve_reference(unflatten(values, 'reference'))
        self.period = self.config.Ts
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.command_pub = self.create_publisher(Float64MultiArray, 'commands', PUBLISH_QOS)
        self.state_pub = self.create_publisher(Float64MultiArray, 'controller_state', PUBLISH_QOS)
        self.create_subscription(JointState, 'joint_states', self.on_measurement, CONTROL_QOS)
        self.create_service(Trigger, '~/start', self.on_start)
        self.create_service(Trigger, '~/stop', self.on_stop)

        timeout = values['watchdog.measurement_timeout']
        self.watchdog = InputWatchdog('joint_states', timeout, armed=False)
        following = FollowingErrorWindow(
            cv.number(values['watchdog.following_error_window'], 'watchdog.following_error_window',
                      lo=0.0, hi=FOLLOWING_ERROR_LIMITS['window'], unit='m'),
            cv.number(values['watchdog.following_error_time'], 'watchdog.following_error_time',
                      lo=0.0, hi=FOLLOWING_ERROR_LIMITS['time'], unit='s'))
        self.supervisor = ControlSupervisor(self.period, timeout, following=following)
        self.stats = LoopStats(self.period)
        self.diagnostics = DiagnosticsReporter(self, 'controller')
        self.diagnostics.add_loop('loop', self.stats)
        self.diagnostics.add_watchdog(self.watchdog)
        self.create_timer(timeout / 2.0, self.check_watchdog)
        self.latency = LatencyWindow()
        self._command_msg = to_multiarray(_ZERO, topics.COMMAND_LABELS)
        self._state_msg = to_multiarray([math.nan] * len(topics.CONTROLLER_STATE_LABELS),
                                        topics.CONTROLLER_STATE_LABELS)
        self._nan_signals = (math.nan,) * N_SIGNALS
        self._max_prestress = 0.0
        self._samples = 0
        self._warm_up()
        self.get_logger().info(f'mode {self.law.mode} at {1.0 / self.period:.0f} Hz, torque limit '
                               f'{self.law.torque_limit:g} N m, scenario {scenario.name}; call ~/start')

    def _warm_up(self):
        """One update on a throwaway copy: the compiled kernels load before the first real sample."""
        law = build_controller(self.model, self.config)
        from robust_control_ros.ra_pkm import kinematics as kin
        r = np.asarray(self.reference(0.0), dtype=float)
        q = kin.inverse_kinematics(law.params.vector(), r[:2])
        try:
            law.update(0.0, np.concatenate((q[:3], np.zeros(3))), r)
        except CommandError:
            pass

    def _on_set_parameters(self, parameters):
        """Mode and torque limit change at run time (bumpless); anything else of the controller is refused."""
        for p in parameters:
            if p.name.startswith('controller.') and p.name not in RUNTIME:
                return SetParametersResult(successful=False,
                                           reason=f'{p.name} is fixed at start-up (run time: {", ".join(RUNTIME)})')
        try:
            for p in parameters:
                if p.name == 'controller.mode':
                    self.law.set_mode(p.value)
                elif p.name == 'controller.torque_limit':
                    self.law.set_torque_limit(p.value)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if any(p.name == 'controller.mode' for p in parameters):
            self.get_logger().info(f'mode -> {self.law.mode} (torque difference faded out over '
                                   f'{self.config.switch_time:g} s)')
        return SetParametersResult(successful=True)

    @property
    def active(self):
        return self.supervisor.active

    # -- services ---------------------------------------------------------------------------------------------
    def on_start(self, request, response):
        ok, text = self.supervisor.request_start()
        response.success = ok
        response.message = f'reference {text}' if ok else 'already running'
        return response

    def on_stop(self, request, response):
        was = self.supervisor.state != 'idle'
        self.supervisor.stop()
        response.success = True
        response.message = 'stopped, zero torque' if was else 'was idle'
        return response

    # -- the sample -------------------------------------------------------------------------------------------
    def on_measurement(self, msg):
        wake_ns = time.monotonic_ns()
        stamp_ns = stamp_to_ns(msg.header.stamp)
        now = time.monotonic()
        try:
            position, velocity, _ = from_joint_state(msg, topics.JOINT_NAMES, require_velocity=True)
            measurement = np.concatenate((position, velocity))
            if measurement.shape != (6,) or not np.all(np.isfinite(measurement)):
                raise CommandError(f'joint_states must hold 3 finite angles and 3 finite rates, got '
                                   f'{measurement.tolist()}')
            rejected = None
        except CommandError as exc:
            rejected = exc
        decision, _ = screen_measurement(self, self.supervisor, self.diagnostics, stamp_ns, now,
                                         valid=rejected is None)
        if decision is None:
            return
        if rejected is not None:
            self._refuse(stamp_ns, 'rejected_measurement', f'{rejected}; zero torque')
            return
        self.watchdog.feed(now)
        if decision.fault is not None:      # a latched fault raised by this sample (a gap)
            self._fault(decision)
        if decision.engaged:
            self.law.reset()
        if decision.action != 'control':    # idle or faulted
            self._publish(stamp_ns, math.nan, self.supervisor.fault or 'ok', measurement, _NAN6, _ZERO,
                          self._nan_signals)
            return
        t_ref = decision.t_ref
        reference = np.asarray(self.reference(t_ref), dtype=float)
        try:
            c = self.law.update(t_ref, measurement, reference)
        except CommandError as exc:
            self._refuse(stamp_ns, 'controller_refused', f'{exc}; zero torque', measurement, reference, t_ref)
            return
        signals = self.law.signal_vector
        tripped = self.supervisor.check_error(t_ref, math.hypot(signals[_EE_ERROR], signals[_EE_ERROR + 1]))
        if tripped is not None:
            self._fault(tripped)
            self._publish(stamp_ns, t_ref, tripped.fault, measurement, reference, _ZERO, signals)
        else:
            self._publish(stamp_ns, t_ref, 'ok', measurement, reference, c, signals)
        self.stats.record(wake_ns, wake_ns, time.monotonic_ns())
        self._report(signals)

    def _fault(self, decision):
        self.diagnostics.fault(decision.fault, decision.message, level=ERROR)

    def _report(self, signals):
        self._samples += 1
        self._max_prestress = max(self._max_prestress, float(signals[_PRESTRESS]))
        if self._samples % 100 == 0:
            self.diagnostics.set_value('mode', self.law.mode)
            self.diagnostics.set_value('prestress', float(signals[_PRESTRESS]))
            self.diagnostics.set_value('prestress_max', self._max_prestress)
            self.diagnostics.set_value('ee_error', float(np.hypot(signals[_EE_ERROR], signals[_EE_ERROR + 1])))

    def _refuse(self, stamp_ns, key, text, measurement=_NAN6, reference=_NAN6, t_ref=math.nan):
        self.diagnostics.fault(key, text)
        self._publish(stamp_ns, t_ref, key, measurement, reference, _ZERO, self._nan_signals)

    def _publish(self, stamp_ns, t_ref, fault, measurement, reference, c, signals):
        self._command_msg.data = array.array('d', c)
        self.command_pub.publish(self._command_msg)
        self._state_msg.data = array.array('d', (stamp_ns * 1e-9, t_ref, 1.0 if self.active else 0.0,
                                                 topics.FAULT_CODES[fault], *measurement, *reference, *signals))
        self.state_pub.publish(self._state_msg)

    def check_watchdog(self):
        stale = self.supervisor.check_stale(time.monotonic())
        if stale is not None:
            self.watchdog.is_stale(time.monotonic())   # count the trip
            self._fault(stale)
            self._command_msg.data = array.array('d', _ZERO)
            self.command_pub.publish(self._command_msg)


main = main_for(RaPkmController)

if __name__ == '__main__':
    main()
