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
from sensor_msgs.msg import JointState

from robust_control_ros import config_values as cv
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.ros.controller_node import ControllerNode
from robust_control_ros.ros.conversions import from_joint_state, stamp_to_ns
from robust_control_ros.ros.node_main import main_for
from robust_control_ros.ros.qos import CONTROL_QOS
from robust_control_ros.visual_servo import topics
from robust_control_ros.visual_servo.configure import REFERENCE_SOURCES, checked_phi_d
from robust_control_ros.visual_servo.supervised import BRAKED, SupervisedVisualServoController

__all__ = ['VisualServoController', 'main']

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


class VisualServoController(ControllerNode):
    """ROS adapter of :class:`robust_control_ros.visual_servo.supervised.SupervisedVisualServoController`.

    Parameters
    ----------
    composed : robust_control_ros.ros.composed.ComposedLoop, optional
        The controller of a composed loop: the loop process tracks each frame and runs the law on it; this node
        forwards its services, set-point changes and ``reference`` samples to the loop and publishes its outputs;
        no ``phi`` subscription, no watchdog timer (the loop owns the timing).  None (default): on topics.
    """

    INPUT = 'phi'
    COMMAND_LABELS = topics.COMMAND_LABELS
    STATE_LABELS = topics.CONTROLLER_STATE_LABELS
    SAFE = BRAKED

    def __init__(self, composed=None):
        prefixes = ('controller.', 'reference.kind', 'reference.step', 'reference.center', 'reference.sin',
                    'reference.cos', 'reference.period')
        super().__init__('visual_servo_controller', composed, read_only_prefixes=prefixes)
        self.supervised = SupervisedVisualServoController(self.parameter_values, self.report_fault)
        self.core = self.supervised.core
        self.config = self.supervised.config
        self.Ts = self.tau = self.supervised.Ts
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.wire(self.supervised, self.Ts, self.config['measurement_timeout'], self.on_phi,
                  (('~/start', self.on_start), ('~/stop', self.on_stop)))
        self.create_subscription(JointState, 'reference', self.on_reference, CONTROL_QOS)
        self.get_logger().info(f'law (15) at {1.0 / self.Ts:.4g} Hz, set-point from {self.core.source}, '
                               f'scenario {self.scenario.name}; call ~/start to run')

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
                    self.call_supervisor('set_source', p.value)
                elif p.name == 'reference.phi_d':
                    self.call_supervisor('set_phi_d', 'parameter', checked_phi_d(p.value).tolist())
            except (TimeoutError, RuntimeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    # -- services ----------------------------------------------------------------------------------------------
    def on_start(self, request, response):
        return self.start_service('start', response)

    def on_stop(self, request, response):
        return self.stop_service('stop', response, 'stopped: no torque is commanded', 'was idle')

    # -- inputs ------------------------------------------------------------------------------------------------
    def on_reference(self, msg):
        try:
            position, _, _ = from_joint_state(msg, topics.REFERENCE_NAMES, field='reference')
            self.call_supervisor('set_phi_d', 'topic', checked_phi_d(position, 'reference').tolist())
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
        clock_ns = self.get_clock().now().nanoseconds
        answer = self.supervised.sample(stamp_ns, phi, status, now, clock_ns, rejected=rejected)
        # a repeated, old or impossible stamp is not answered (None)
        self.answer(answer, wake_ns, now, latency_ns=clock_ns - stamp_ns, rejected=rejected,
                    record=self.supervised.active)

    def on_stale(self):
        self._state_msg.data = array.array('d', self.supervised.stale_row(self.get_clock().now().nanoseconds))
        self.state_pub.publish(self._state_msg)


main = main_for(VisualServoController)

if __name__ == '__main__':
    main()
