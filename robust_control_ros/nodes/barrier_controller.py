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

from robust_control_ros.barrier import topics
from robust_control_ros.barrier.configure import unflatten
from robust_control_ros.barrier.params import BarrierParams
from robust_control_ros.barrier.supervised import SupervisedBarrierController
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.ros.controller_node import ControllerNode
from robust_control_ros.ros.conversions import from_joint_state, stamp_to_ns
from robust_control_ros.ros.node_main import main_for

__all__ = ['BarrierController', 'main']


class BarrierController(ControllerNode):
    """ROS adapter of :class:`robust_control_ros.barrier.supervised.SupervisedBarrierController`.

    Parameters
    ----------
    composed : robust_control_ros.ros.composed.ComposedLoop, optional
        The controller of a composed loop: the loop process runs the core on the plant's measurements, this node
        forwards services and gain changes to it and publishes its outputs.  None (default): on topics.
    """

    COMMAND_LABELS = topics.COMMAND_LABELS
    STATE_LABELS = topics.CONTROLLER_STATE_LABELS
    SAFE = (0.0,)
    STATUS_EVERY = 10

    def __init__(self, composed=None):
        super().__init__('barrier_controller', composed, read_only_prefixes=('params.', 'reference.'))
        values = self.parameter_values
        self.params = BarrierParams.from_mapping(unflatten(values, 'params'), where='params')
        self.period = self.tau = self.params.T
        self.core = SupervisedBarrierController(self.params, values, self.report_fault, log=self.get_logger().info)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._finished = 0
        self.wire(self.core, self.period, self.core.config['measurement_timeout'], self.on_measurement,
                  (('~/open', self.on_open), ('~/close', self.on_close)), watchdog_period=self.period)
        self.get_logger().info(f'{self.core.config["kind"]} controller ready (scenario {self.scenario.name})'
                               + (', in a composed loop' if composed is not None else '')
                               + '; call ~/open to start an opening')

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
                self.call_supervisor('reconfigure', values)
        except (ConfigError, TimeoutError, RuntimeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.watchdog.timeout_s = timeout
        return SetParametersResult(successful=True)

    # -- services -------------------------------------------------------------------------------
    def on_open(self, request, response):
        return self.start_service('open', response)

    def on_close(self, request, response):
        closing = 'the closing manoeuvre is not modelled (only the opening is in scope)'
        return self.stop_service('close', response, f'opening aborted, duty 0; {closing}', closing, success=False)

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
        if answer is not None and self.core.finished > self._finished:
            self._finished = self.core.finished
            self.get_logger().info('opening finished: duty 0')
        self.answer(answer, wake_ns, now, latency_ns=clock_ns - stamp_ns, rejected=rejected, record=rejected is None)


main = main_for(BarrierController)

if __name__ == '__main__':
    main()
