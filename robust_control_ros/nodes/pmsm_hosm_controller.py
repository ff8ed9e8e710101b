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
import time

from rcl_interfaces.msg import SetParametersResult
from std_msgs.msg import Float64MultiArray

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.pmsm import topics
from robust_control_ros.pmsm.configure import resolve_controller, resolve_reference
from robust_control_ros.pmsm.supervised import SAFE, SupervisedPmsmController
from robust_control_ros.ros.controller_node import ControllerNode
from robust_control_ros.ros.conversions import from_joint_state, from_multiarray, stamp_to_ns
from robust_control_ros.ros.node_main import main_for
from robust_control_ros.ros.qos import CONTROL_QOS

__all__ = ['PmsmHosmController', 'main']


class PmsmHosmController(ControllerNode):
    """ROS adapter of :class:`~robust_control_ros.pmsm.supervised.SupervisedPmsmController`.

    Parameters
    ----------
    composed : robust_control_ros.ros.composed.ComposedLoop, optional
        The controller of a composed loop: the loop process runs the core on the plant's measurements, this node
        forwards services, parameter changes and reference samples to it and publishes its outputs; no
        ``joint_states`` subscription, no watchdog timer (the loop owns the timing).  None (default): a node of
        its own on topics.
    """

    COMMAND_LABELS = topics.COMMAND_LABELS
    STATE_LABELS = topics.CONTROLLER_STATE_LABELS
    SAFE = SAFE

    def __init__(self, composed=None):
        super().__init__('pmsm_hosm_controller', composed, read_only_prefixes=('params.', 'reference.'))
        values = self.parameter_values
        self.core = SupervisedPmsmController(unflatten(values, 'params'),
                                             resolve_controller(unflatten(values, 'controller')),
                                             resolve_reference(unflatten(values, 'reference')), self.report_fault)
        self.tau = self.core.tau
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.wire(self.core, self.tau, self.core.config['measurement_timeout'], self.on_measurement,
                  (('~/start', self.on_start), ('~/stop', self.on_stop)))
        if not self.core.internal:
            self.create_subscription(Float64MultiArray, 'reference', self.on_reference, CONTROL_QOS)
        config = self.core.config
        self.get_logger().info(
            f'scheme {config["scheme"]} ({config["gains"]}) at {1.0 / self.tau:.0f} Hz, reference '
            f'{self.core.reference_config["source"]}, scenario {self.scenario.name}'
            + (', in a composed loop' if composed is not None else '')
            + ('; call ~/start to run the trajectory' if self.core.internal else ''))

    def _on_set_parameters(self, parameters):
        """Accept a controller change (scheme, preset, estimator, observer) only while idle, and only if it builds."""
        if not any(p.name.startswith('controller.') for p in parameters):
            return SetParametersResult(successful=True)
        values = {f'controller.{key}': parameter.value
                  for key, parameter in self.get_parameters_by_prefix('controller').items()}
        values.update({p.name: p.value for p in parameters})
        try:
            config = resolve_controller(unflatten(values, 'controller'))
            reason = self.call_supervisor('reconfigure', config)
            if reason is None and self.composed is not None:
                self.core.reconfigure(config)       # this node's copy (idle) keeps the configuration it reports
        except (ConfigError, TimeoutError, RuntimeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if reason is not None:
            return SetParametersResult(successful=False, reason=reason)
        self.watchdog.timeout_s = config['measurement_timeout']
        return SetParametersResult(successful=True)

    # -- services ---------------------------------------------------------------------------------------------
    def on_start(self, request, response):
        return self.start_service('start', response)

    def on_stop(self, request, response):
        return self.stop_service('stop', response, 'stopped, zero voltage', 'was idle')

    # -- inputs -----------------------------------------------------------------------------------------------
    def on_reference(self, msg):
        try:
            values = from_multiarray(msg, len(topics.REFERENCE_LABELS), field='reference')
        except CommandError as exc:
            self.call_supervisor('refuse_reference', str(exc))
            return
        self.call_supervisor('reference', [float(v) for v in values])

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
        self.answer(self.core.sample(stamp_ns, position, now, clock_ns, rejected=rejected), wake_ns, now,
                    latency_ns=clock_ns - stamp_ns, rejected=rejected)


main = main_for(PmsmHosmController)

if __name__ == '__main__':
    main()
