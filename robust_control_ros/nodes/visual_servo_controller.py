"""visual_servo_controller: the passivity-based image-space regulator, law (15) with the filter (18), at the camera
rate (spec §6).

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
When φ stops coming for ``controller.measurement_timeout`` it is sent on a timer until φ returns; the filter then
restarts from the new φ (z = 0, no derivative kick).  Each case is counted on /diagnostics (``fault.<reason>``)
and named in ``controller_state``.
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
from robust_control_ros import config_values as cv
from robust_control_ros.ros.conversions import from_joint_state, stamp_to_ns, to_multiarray
from robust_control_ros.ros.diagnostics import DiagnosticsReporter
from robust_control_ros.ros.node_main import main_for
from robust_control_ros.ros.qos import CONTROL_QOS, PUBLISH_QOS
from robust_control_ros.ros.scenario_params import declare_scenario_parameters
from robust_control_ros.ros.timing import LoopStats
from robust_control_ros.ros.watchdog import InputWatchdog
from robust_control_ros.visual_servo import topics
from robust_control_ros.visual_servo.configure import (REFERENCE_SOURCES, build_controller, checked_phi_d,
                                                        resolve_controller)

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
    """ROS adapter of :class:`robust_control_ros.visual_servo.configure.FrameController`."""

    def __init__(self):
        super().__init__('visual_servo_controller')
        prefixes = ('controller.', 'reference.kind', 'reference.step', 'reference.center', 'reference.sin',
                    'reference.cos', 'reference.period')
        scenario, values = declare_scenario_parameters(self, 'visual_servo_controller', read_only_prefixes=prefixes)
        self.config = resolve_controller(unflatten(values, 'controller'))
        self.core = build_controller(values)
        self.Ts = self.core.Ts
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.command_pub = self.create_publisher(Float64MultiArray, 'commands', PUBLISH_QOS)
        self.state_pub = self.create_publisher(Float64MultiArray, 'controller_state', PUBLISH_QOS)
        self.create_subscription(JointState, 'phi', self.on_phi, CONTROL_QOS)
        self.create_subscription(JointState, 'reference', self.on_reference, CONTROL_QOS)
        self.create_service(Trigger, '~/start', self.on_start)
        self.create_service(Trigger, '~/stop', self.on_stop)

        timeout = self.config['measurement_timeout']
        self.watchdog = InputWatchdog('phi', timeout, armed=False)
        self.stats = LoopStats(self.Ts)
        self.diagnostics = DiagnosticsReporter(self, 'controller')
        self.diagnostics.add_loop('loop', self.stats)
        self.diagnostics.add_watchdog(self.watchdog)
        self.create_timer(timeout / 2.0, self.check_watchdog)
        self._command_msg = to_multiarray([0.0] * len(topics.COMMAND_LABELS), topics.COMMAND_LABELS)
        self._state_msg = to_multiarray([_NAN] * len(topics.CONTROLLER_STATE_LABELS),
                                        topics.CONTROLLER_STATE_LABELS)
        self._start_requested = False
        self._start_ns = None
        self._stale = False
        self._t_ref_last = 0.0   # frame time of the newest φ answered (the schedule is held there while φ is missing)
        spare = build_controller(values)                # first-call costs now, on a throwaway copy
        spare.start()
        spare.answer(0.0, np.array(self.core.phi_d_parameter), 'ok')
        self.get_logger().info(f'law (15) at {1.0 / self.Ts:.4g} Hz, set-point from {self.core.source}, '
                               f'scenario {scenario.name}; call ~/start to run')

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
            if p.name == 'reference.source':
                self.core.source = p.value
            elif p.name == 'reference.phi_d':
                self.core.phi_d_parameter = checked_phi_d(p.value)
        return SetParametersResult(successful=True)

    # -- services ----------------------------------------------------------------------------------------------
    def on_start(self, request, response):
        if self.core.active or self._start_requested:
            response.success, response.message = False, 'the controller is already running'
        else:
            self._start_requested = True
            response.success, response.message = True, 'the law runs from the next phi (t = 0 there)'
        return response

    def on_stop(self, request, response):
        was = self.core.active or self._start_requested
        self._start_requested = False
        self.core.stop()
        response.success = True
        response.message = 'stopped: no torque is commanded' if was else 'was idle'
        return response

    # -- inputs ------------------------------------------------------------------------------------------------
    def on_reference(self, msg):
        try:
            position, _, _ = from_joint_state(msg, topics.REFERENCE_NAMES, field='reference')
            self.core.phi_d_topic = checked_phi_d(position, 'reference')
        except (CommandError, ConfigError) as exc:
            self.diagnostics.fault('rejected_reference', f'{exc}; the previous set-point is kept')

    def on_phi(self, msg):
        wake_ns = time.monotonic_ns()
        stamp_ns = stamp_to_ns(msg.header.stamp)
        now = time.monotonic()
        if self._stale:                        # φ came back after a gap: the filter starts again from it
            self._stale = False
            self.core.restart_filter()
        self.watchdog.feed(now)
        try:
            phi, status = phi_of(msg)
        except CommandError as exc:
            phi, status = np.full(3, _NAN), _NAN
            self.diagnostics.fault('rejected_phi', f'{exc}; safe output')
        if self._start_requested:
            self._start_requested = False
            self._start_ns = stamp_ns
            self.core.start()
        active = self.core.active
        t_ref = round((stamp_ns - self._start_ns) * 1e-9 / self.Ts) * self.Ts if active else _NAN
        if active:
            self._t_ref_last = t_ref
        answer = self.core.answer(t_ref, phi, status)
        self._command_msg.data = array.array('d', answer.command())
        self.command_pub.publish(self._command_msg)
        if answer.fault == 'lost_feature':
            self.diagnostics.fault('lost_feature', 'the tracker found no phi in this frame; safe output g_hat(phi_d)')
        elif answer.fault == 'rejected_phi' and not math.isnan(status):
            self.diagnostics.fault('rejected_phi', f'phi {phi.tolist()} with status {status:g} is not usable; '
                                                   'safe output g_hat(phi_d)')
        elif answer.fault == 'controller_refused':
            self.diagnostics.fault('controller_refused', 'the law refused phi; safe output g_hat(phi_d)')
        self._state_msg.data = array.array('d', [stamp_ns * 1e-9, *map(float, answer.state_values(
            t_ref, active, phi, status))])
        self.state_pub.publish(self._state_msg)
        if active:
            self.stats.record(wake_ns, wake_ns, time.monotonic_ns())

    def check_watchdog(self):
        if not self.core.active or not self.watchdog.is_stale(time.monotonic()):
            return
        if not self._stale:
            self._stale = True
            self.diagnostics.fault('stale_phi', f'no phi for {self.watchdog.timeout_s:g} s: safe output g_hat(phi_d) '
                                                'until phi returns')
        t_ref = math.nan
        phi_d = self.core.phi_desired(self._t_ref_last)
        tau = self.core.safe_torque(phi_d)
        self._command_msg.data = array.array('d', (*tau, 0.0))
        self.command_pub.publish(self._command_msg)
        values = (t_ref, 1.0, *([_NAN] * 3), *phi_d, *([_NAN] * 6), *tau, 0.0, _NAN, _NAN,
                  topics.FAULT_CODES['stale_phi'])
        self._state_msg.data = array.array('d', [self.get_clock().now().nanoseconds * 1e-9, *values])
        self.state_pub.publish(self._state_msg)


main = main_for(VisualServoController)

if __name__ == '__main__':
    main()
