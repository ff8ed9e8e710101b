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
import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult

from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError, ConfigError
from robust_control_ros.ra_pkm import topics
from robust_control_ros.ra_pkm.configure import resolve_controller, resolve_reference
from robust_control_ros.ra_pkm.supervised import SAFE, SupervisedRaPkmController
from robust_control_ros.ros.controller_node import ControllerNode
from robust_control_ros.ros.conversions import from_joint_state, stamp_to_ns
from robust_control_ros.ros.node_main import main_for

__all__ = ['RaPkmController', 'main']

#: Parameters that may change while running; the rest are fixed at start-up.
RUNTIME = ('controller.mode', 'controller.torque_limit')


class RaPkmController(ControllerNode):
    """ROS adapter of :class:`robust_control_ros.ra_pkm.supervised.SupervisedRaPkmController`.

    Parameters
    ----------
    composed : robust_control_ros.ros.composed.ComposedLoop, optional
        The controller of a composed loop: the loop process runs the core on the plant's measurements, this node
        forwards services and parameter changes to it and publishes its outputs.  None (default): on topics.
    """

    COMMAND_LABELS = topics.COMMAND_LABELS
    STATE_LABELS = topics.CONTROLLER_STATE_LABELS
    SAFE = SAFE

    def __init__(self, composed=None):
        super().__init__('ra_pkm_controller', composed, read_only_prefixes=('model.', 'reference.'))
        values = self.parameter_values
        watchdog = {key: values[f'watchdog.{key}'] for key in
                    ('measurement_timeout', 'following_error_window', 'following_error_time')}
        self.core = SupervisedRaPkmController(unflatten(values, 'model'),
                                              resolve_controller(unflatten(values, 'controller')),
                                              resolve_reference(unflatten(values, 'reference')), watchdog,
                                              self.report_fault)
        self.period = self.tau = self.core.period
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.wire(self.core, self.period, watchdog['measurement_timeout'], self.on_measurement,
                  (('~/start', self.on_start), ('~/stop', self.on_stop)), on_status=self._set_status)
        law = self.core.law
        self.get_logger().info(f'mode {law.mode} at {1.0 / self.period:.0f} Hz, torque limit '
                               f'{law.torque_limit:g} N m, scenario {self.scenario.name}'
                               + (', in a composed loop' if composed is not None else '') + '; call ~/start')

    def _set_status(self, values):
        for key, value in values.items():
            self.diagnostics.set_value(key, value)

    def refresh_status(self):
        super().refresh_status()
        self._set_status(self.core.status())

    def _on_set_parameters(self, parameters):
        """Mode and torque limit change at run time (bumpless); anything else of the controller is refused."""
        for p in parameters:
            if p.name.startswith('controller.') and p.name not in RUNTIME:
                return SetParametersResult(successful=False,
                                           reason=f'{p.name} is fixed at start-up (run time: {", ".join(RUNTIME)})')
        try:
            for p in parameters:
                if p.name == 'controller.mode':
                    self.call_supervisor('set_mode', p.value)
                elif p.name == 'controller.torque_limit':
                    self.call_supervisor('set_torque_limit', p.value)
        except (ConfigError, TimeoutError, RuntimeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if any(p.name == 'controller.mode' for p in parameters):
            self.get_logger().info(f'mode -> {next(p.value for p in parameters if p.name == "controller.mode")} '
                                   f'(torque difference faded out over {self.core.config.switch_time:g} s)')
        return SetParametersResult(successful=True)

    # -- services ---------------------------------------------------------------------------------------------
    def on_start(self, request, response):
        return self.start_service('start', response)

    def on_stop(self, request, response):
        return self.stop_service('stop', response, 'stopped, zero torque', 'was idle')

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
        clock_ns = self.get_clock().now().nanoseconds
        self.answer(self.core.sample(stamp_ns, measurement, now, clock_ns, rejected=rejected), wake_ns, now,
                    latency_ns=clock_ns - stamp_ns, rejected=rejected)


main = main_for(RaPkmController)

if __name__ == '__main__':
    main()
