"""ra_pkm_controller: control of the redundantly actuated 3-RRR parallel robot (chapter Sec. 4).

Each measurement on ``joint_states`` (the three actuated angles and rates) is answered at once with the motor
torques on ``commands``: the configuration estimate (robust_control_ros/ra_pkm/estimation.py), then the law of
``controller.mode`` — ``pd`` (decentralised PD, chapter (12)), ``pd_af`` (PD + antagonism filter, (15)–(18)),
``apd`` ((28)), ``ctc`` (computed torque in redundant coordinates, (32), with the max-det pair of (27)) or
``ctc_minimal`` ((20), for comparison).  The mode may be changed at run time
(``ros2 param set /ra_pkm/ra_pkm_controller controller.mode ctc``): the torque difference is faded out over
``controller.switch_time``, so there is no torque jump.  ``controller.torque_limit`` (always enforced) may be
changed too; the other settings are fixed at start-up.

``controller_state`` carries, per sample, the EE estimate and its error, the torques before and after the
limit, the antagonistic (null-space) torque η̂η̂ᵀc and its norm — the prestress — and the pair used by (27);
/diagnostics reports the prestress, the EE error and the mode with the loop statistics.

The EE reference (``reference.*``: the chapter's triangle, Fig. 4, or a setpoint) starts with ``~/start`` at the next
measurement; ``~/stop`` returns to idle.  The safe output is zero torque: sent while idle, and for a measurement
the controller refuses (non-finite, wrong size, angles that fit no closed configuration — a working-mode flip
or an encoder fault — or a configuration next to a singularity; the law's state is not touched); the next
valid sample resumes the law.

The per-sample logic is :class:`robust_control_ros.ra_pkm.supervised.SupervisedRaPkmController` (no rclpy), which
a composed loop (``control_loop``) drives the same way, straight from the plant.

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
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.ra_pkm import topics
from robust_control_ros.ra_pkm.configure import resolve_controller, resolve_reference
from robust_control_ros.ra_pkm.supervised import SAFE, SupervisedRaPkmController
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

#: Parameters that may change while running; the rest are fixed at start-up.
RUNTIME = ('controller.mode', 'controller.torque_limit')


class RaPkmController(Node):
    """ROS adapter of :class:`robust_control_ros.ra_pkm.supervised.SupervisedRaPkmController`.

    Parameters
    ----------
    composed : robust_control_ros.ros.composed.ComposedLoop, optional
        The controller of a composed loop: the loop process runs the core on the plant's measurements, this node
        forwards services and parameter changes to it and publishes its outputs.  None (default): on topics.
    """

    def __init__(self, composed=None):
        super().__init__('ra_pkm_controller', **DEFERRED_SERVICES)
        scenario, values = declare_scenario_parameters(self, 'ra_pkm_controller',
                                                       read_only_prefixes=('model.', 'reference.'))
        self.parameter_values = values
        self.diagnostics = DiagnosticsReporter(self, 'controller')
        watchdog = {key: values[f'watchdog.{key}'] for key in
                    ('measurement_timeout', 'following_error_window', 'following_error_time')}
        self.core = SupervisedRaPkmController(unflatten(values, 'model'),
                                              resolve_controller(unflatten(values, 'controller')),
                                              resolve_reference(unflatten(values, 'reference')), watchdog,
                                              self._report_fault)
        self.period = self.tau = self.core.period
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
            composed.attach('controller', self.diagnostics, on_status=self._set_status)

        timeout = watchdog['measurement_timeout']
        self.watchdog = InputWatchdog('joint_states', timeout, armed=False)
        self.stats = LoopStats(self.period) if composed is None else composed.stats
        self.diagnostics.add_loop('loop', self.stats)
        self.latency = LatencyWindow()
        if composed is None:
            self.diagnostics.add_watchdog(self.watchdog)
            self.create_timer(timeout / 2.0, self.check_watchdog)
            self._command_msg = to_multiarray(SAFE, topics.COMMAND_LABELS)
            self._state_msg = to_multiarray([math.nan] * len(topics.CONTROLLER_STATE_LABELS),
                                            topics.CONTROLLER_STATE_LABELS)
        self._samples = 0
        law = self.core.law
        open_services(self, ((Trigger, '~/start', self.on_start),
                             (Trigger, '~/stop', self.on_stop)), hold=composed is not None)
        self.get_logger().info(f'mode {law.mode} at {1.0 / self.period:.0f} Hz, torque limit '
                               f'{law.torque_limit:g} N m, scenario {scenario.name}'
                               + (', in a composed loop' if composed is not None else '') + '; call ~/start')

    def _report_fault(self, key, text, error):
        self.diagnostics.fault(key, text, level=ERROR if error else WARN)

    def _core(self, method, *args):
        """``method(*args)`` of the controller core: this node's, or the composed loop's between two ticks."""
        return call_core(self.composed, self.core, 'controller', method, *args)

    def _set_status(self, values):
        for key, value in values.items():
            self.diagnostics.set_value(key, value)

    def _on_set_parameters(self, parameters):
        """Mode and torque limit change at run time (bumpless); anything else of the controller is refused."""
        for p in parameters:
            if p.name.startswith('controller.') and p.name not in RUNTIME:
                return SetParametersResult(successful=False,
                                           reason=f'{p.name} is fixed at start-up (run time: {", ".join(RUNTIME)})')
        try:
            for p in parameters:
                if p.name == 'controller.mode':
                    self._core('set_mode', p.value)
                elif p.name == 'controller.torque_limit':
                    self._core('set_torque_limit', p.value)
        except (ConfigError, TimeoutError, RuntimeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if any(p.name == 'controller.mode' for p in parameters):
            self.get_logger().info(f'mode -> {next(p.value for p in parameters if p.name == "controller.mode")} '
                                   f'(torque difference faded out over {self.core.config.switch_time:g} s)')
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
        response.message = 'stopped, zero torque' if was else 'was idle'
        return response

    # -- the sample -------------------------------------------------------------------------------------------
    def on_measurement(self, msg):
        wake_ns = time.monotonic_ns()
        stamp_ns = stamp_to_ns(msg.header.stamp)
        now = time.monotonic()
        measurement, rejected = None, None
        try:
            position, velocity, _ = from_joint_state(msg, topics.JOINT_NAMES, require_velocity=True)
            measurement = np.concatenate((position, velocity))
            if measurement.shape != (6,) or not np.all(np.isfinite(measurement)):
                raise CommandError(f'joint_states must hold 3 finite angles and 3 finite rates, got '
                                   f'{measurement.tolist()}')
        except CommandError as exc:
            measurement, rejected = None, exc
        answer = self.core.sample(stamp_ns, measurement, now, self.get_clock().now().nanoseconds, rejected=rejected)
        if answer is None:
            return
        if rejected is None:
            self.watchdog.feed(now)
        command, row = answer
        self._command_msg.data = array.array('d', command)
        self.command_pub.publish(self._command_msg)
        self._state_msg.data = array.array('d', row)
        self.state_pub.publish(self._state_msg)
        self.stats.record(wake_ns, wake_ns, time.monotonic_ns())
        self._samples += 1
        if self._samples % 100 == 0:
            self._set_status(self.core.status())

    def check_watchdog(self):
        if self.core.check_stale(time.monotonic()):
            self.watchdog.is_stale(time.monotonic())   # count the trip
            self._command_msg.data = array.array('d', SAFE)
            self.command_pub.publish(self._command_msg)


main = main_for(RaPkmController)

if __name__ == '__main__':
    main()
