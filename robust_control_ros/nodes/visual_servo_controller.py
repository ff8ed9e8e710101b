"""visual_servo_controller: the passivity-based image-space regulator, law (15) with the filter (18), at the camera
rate.

Each φ on ``phi`` (sensor_msgs/JointState from the feature tracker, one per camera frame) is answered at once with
a command on ``commands`` (the joint torques and a brake flag); the loop is paced by the camera.  The law measures
φ only: no velocity, no camera intrinsics, no inertia parameters.  ``~/start`` (std_srvs/Trigger) runs it from the
next φ (filter w_0 = −φ_0, frame time 0 there); ``~/stop`` returns to idle, where every φ is answered with the
brakes on and no torque.

Set-point φ_d (``reference.source``, changeable at run time with ``ros2 param set``): ``schedule`` — the scenario's
(steps or harmonic, time from the start); ``parameter`` — ``reference.phi_d`` (rad, changeable at run time);
``topic`` — the newest sample on ``reference`` (sensor_msgs/JointState phi1…phi3, rad), starting from
``reference.phi_d``.

The safe output is ĝ_φ(φ_d), the gravity-compensation torque of the current set-point (at most ḡ(a4 + a5) =
0.094 V with the chapter's numbers): it holds the arm at φ_d when it is there, and it does not let the arm fall
as zero torque would.  It answers a frame the tracker reports lost (status ``lost``, φ NaN), a φ that is not
finite or carries an unknown status, and a φ the law refuses; the law's filter is not touched by any of them.
The supervisor (:class:`robust_control_ros.visual_servo.supervised.SupervisedVisualServoController`) refuses
repeated, old and impossible stamps (not answered), and when φ stops coming for ``controller.measurement_timeout``,
or two valid φ are further apart than that, it stops the regulation with the brakes on until the next ``~/start``:
the set-point schedule never jumps ahead over the frames that did not come.  Each case is counted on /diagnostics
(``fault.<reason>``) and named in ``controller_state``.
"""
import array
import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros import config_values as cv
from robust_control_ros.ros.composed import call_core
from robust_control_ros.ros.conversions import from_joint_state, stamp_to_ns, to_multiarray
from robust_control_ros.ros.diagnostics import (ERROR, WARN, DiagnosticsReporter, locked_subscription,
                                                scenario_peers)
from robust_control_ros.ros.node_main import DEFERRED_SERVICES, main_for, open_services
from robust_control_ros.ros.qos import CONTROL_QOS, PUBLISH_QOS
from robust_control_ros.ros.scenario_params import declare_scenario_parameters
from robust_control_ros.ros.timing import LoopStats
from robust_control_ros.ros.watchdog import InputWatchdog
from robust_control_ros.visual_servo import topics
from robust_control_ros.visual_servo.configure import REFERENCE_SOURCES, checked_phi_d
from robust_control_ros.visual_servo.supervised import BRAKED, SupervisedVisualServoController

_NAN = float('nan')
#: parameters that may change at run time; every other one is fixed at start-up
_RUNTIME = ('reference.source', 'reference.phi_d')


def phi_of(msg):
    """(φ (3,) rad, status code) of a ``phi`` message; NaN positions are passed on (a lost frame carries them).

    Raises
    ------
    CommandError
        A joint missing or listed twice, or a position vector whose length does not match the names.
    """
    names = list(msg.name)
    wanted = list(topics.PHI_NAMES) + [topics.STATUS_NAME]
    missing = [n for n in wanted if n not in names]
    if missing or len(set(names)) != len(names):
        raise CommandError(f'phi: needs the entries {", ".join(wanted)} once each, got {", ".join(names) or "none"}')
    position = np.asarray(msg.position, dtype=float)
    if position.size != len(names):
        raise CommandError(f'phi.position: {position.size} values for {len(names)} names')
    values = position[[names.index(n) for n in wanted]]
    return values[:3], float(values[3])


class VisualServoController(Node):
    """ROS adapter of :class:`robust_control_ros.visual_servo.supervised.SupervisedVisualServoController`.

    Parameters
    ----------
    composed : robust_control_ros.ros.composed.ComposedLoop, optional
        The controller of a composed loop: the loop process tracks each frame and runs the law on it; this node
        forwards its services, set-point changes and ``reference`` samples to the loop and publishes its outputs;
        no ``phi`` subscription, no watchdog timer (the loop owns the timing).  None (default): on topics.
    """

    def __init__(self, composed=None):
        super().__init__('visual_servo_controller', **DEFERRED_SERVICES)
        prefixes = ('controller.', 'reference.kind', 'reference.step', 'reference.center', 'reference.sin',
                    'reference.cos', 'reference.period')
        scenario, values = declare_scenario_parameters(self, 'visual_servo_controller', read_only_prefixes=prefixes)
        self.parameter_values = values
        self.composed = composed
        self.diagnostics = DiagnosticsReporter(self, 'controller')
        self.supervised = SupervisedVisualServoController(values, self._report)
        self.core = self.supervised.core
        self.config = self.supervised.config
        self.Ts = self.tau = self.supervised.Ts
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.source_lock = None
        if composed is None:
            self.command_pub = self.create_publisher(Float64MultiArray, 'commands', PUBLISH_QOS)
            self.state_pub = self.create_publisher(Float64MultiArray, 'controller_state', PUBLISH_QOS)
            self.source_lock = locked_subscription(self, self.diagnostics, JointState, 'phi',
                                                   self.on_phi, CONTROL_QOS, scenario_peers(self, scenario))
        else:
            composed.batch(self, 'commands', topics.COMMAND_LABELS)
            composed.batch(self, 'controller_state', topics.CONTROLLER_STATE_LABELS)
            composed.attach('controller', self.diagnostics)
        self.create_subscription(JointState, 'reference', self.on_reference, CONTROL_QOS)

        timeout = self.config['measurement_timeout']
        self.watchdog = InputWatchdog('phi', timeout, armed=False)
        self.stats = LoopStats(self.Ts) if composed is None else composed.stats
        self.diagnostics.add_loop('loop', self.stats)
        if composed is None:
            self.diagnostics.add_watchdog(self.watchdog)
            self.create_timer(timeout / 2.0, self.check_watchdog)
        self._command_msg = to_multiarray([0.0] * len(topics.COMMAND_LABELS), topics.COMMAND_LABELS)
        self._state_msg = to_multiarray([_NAN] * len(topics.CONTROLLER_STATE_LABELS),
                                        topics.CONTROLLER_STATE_LABELS)
        open_services(self, ((Trigger, '~/start', self.on_start),
                             (Trigger, '~/stop', self.on_stop)), hold=composed is not None)
        self.get_logger().info(f'law (15) at {1.0 / self.Ts:.4g} Hz, set-point from {self.core.source}, '
                               f'scenario {scenario.name}; call ~/start to run')

    def _report(self, key, text, error):
        self.diagnostics.fault(key, text, level=ERROR if error else WARN)

    def _on_set_parameters(self, parameters):
        """Accept a new ``reference.source`` or ``reference.phi_d`` if it is valid (read-only ones rclpy refuses)."""
        for p in parameters:
            try:
                if p.name == 'reference.source':
                    cv.choice(p.value, 'reference.source', REFERENCE_SOURCES)
                elif p.name == 'reference.phi_d':
                    checked_phi_d(p.value)
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        for p in parameters:
            try:
                if p.name == 'reference.source':
                    self._core('set_source', p.value)
                elif p.name == 'reference.phi_d':
                    self._core('set_phi_d', 'parameter', checked_phi_d(p.value).tolist())
            except (TimeoutError, RuntimeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _core(self, method, *args):
        """``method(*args)`` of the supervised controller: this node's, or the composed loop's between two ticks."""
        return call_core(self.composed, self.supervised, 'controller', method, *args)

    # -- services ----------------------------------------------------------------------------------------------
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
        response.message = 'stopped: no torque is commanded' if was else 'was idle'
        return response

    # -- inputs ------------------------------------------------------------------------------------------------
    def on_reference(self, msg):
        try:
            position, _, _ = from_joint_state(msg, topics.REFERENCE_NAMES, field='reference')
            self._core('set_phi_d', 'topic', checked_phi_d(position, 'reference').tolist())
        except (CommandError, ConfigError) as exc:
            self.diagnostics.fault('rejected_reference', f'{exc}; the previous set-point is kept')
        except (TimeoutError, RuntimeError) as exc:
            self.diagnostics.fault('rejected_reference', f'{exc}; the loop did not take the set-point')

    def on_phi(self, msg):
        wake_ns = time.monotonic_ns()
        stamp_ns = stamp_to_ns(msg.header.stamp)
        now = time.monotonic()
        try:
            phi, status = phi_of(msg)
            rejected = None
        except CommandError as exc:
            phi, status, rejected = np.full(3, _NAN), _NAN, str(exc)
        answer = self.supervised.sample(stamp_ns, phi, status, now, self.get_clock().now().nanoseconds,
                                        rejected=rejected)
        if answer is None:          # a repeated, old or impossible stamp: not answered
            return
        if rejected is None:
            self.watchdog.feed(now)
        command, row = answer
        self._command_msg.data = array.array('d', command)
        self.command_pub.publish(self._command_msg)
        self._state_msg.data = array.array('d', row)
        self.state_pub.publish(self._state_msg)
        if self.supervised.active:
            self.stats.record(wake_ns, wake_ns, time.monotonic_ns())

    def check_watchdog(self):
        if not self.supervised.check_stale(time.monotonic()):
            return
        self.watchdog.is_stale(time.monotonic())        # count the trip
        self._command_msg.data = array.array('d', BRAKED)
        self.command_pub.publish(self._command_msg)
        self._state_msg.data = array.array('d', self.supervised.stale_row(self.get_clock().now().nanoseconds))
        self.state_pub.publish(self._state_msg)


main = main_for(VisualServoController)

if __name__ == '__main__':
    main()
