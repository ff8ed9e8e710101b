"""The boom-barrier opening controller as it runs in a loop: law, reference and supervisor, no rclpy.

One object answers each measurement (motor angle and speed) with the duty and the ``controller_state`` row
(:data:`robust_control_ros.barrier.topics.CONTROLLER_STATE_LABELS`).  The node ``barrier_controller`` drives it
from its topics, the composed loop (:mod:`robust_control_ros.ros.loop_worker`) from the plant directly.

An opening starts with :meth:`SupervisedBarrierController.open` at the next admitted measurement and runs for
``reference.duration`` s of measurement time, then the duty returns to 0.  The supervisor
(:class:`robust_control_ros.supervision.ControlSupervisor`) refuses repeated, old and impossible stamps and aborts
an opening on a gap, a lost input or a following error.
"""
import math

from robust_control_ros.barrier import topics
from robust_control_ros.barrier.configure import (FRESH_DESIGN, build_controller, controller_parts,
                                                  resolve_controller, resolve_reference)
from robust_control_ros.barrier.control import BarrierCommand
from robust_control_ros.barrier.plant import BarrierMeasurement
from robust_control_ros.config_values import unflatten
from robust_control_ros.errors import CommandError
from robust_control_ros.supervision import ControlSupervisor, FollowingErrorWindow

__all__ = ['SupervisedBarrierController']


class SupervisedBarrierController:
    """The law of ``controller.kind`` with its reference, behind the opening gate and the supervisor.

    Parameters
    ----------
    params : BarrierParams
    values : dict
        The node's flat parameters (``controller.*``, ``reference.*``).
    report : callable
        ``report(key, text, error)``: a refusal (``error`` False) or a latched fault (True) to count and log.
    log : callable, optional
        ``log(text)`` for progress (a fresh design).
    """

    def __init__(self, params, values, report, log=None):
        self.params = params
        self.period = params.T
        self._report = report
        self.duration = values['reference.duration']
        raw_reference = {k: v for k, v in unflatten(values, 'reference').items() if k != 'duration'}
        reference, design = resolve_reference(raw_reference, params, self.duration)
        if reference.get('design') == FRESH_DESIGN:
            from robust_control_ros.barrier.design import run_design
            if log:
                log('designing reference and gains for these parameters (reference.design: fresh)')
            design = run_design(params, log=log)
        self.design = design
        self.config = resolve_controller(unflatten(values, 'controller'), params, design)
        sections = {'controller': self.config, 'reference': reference}
        self.law, self.reference, _ = controller_parts(params, sections, self.duration, design)
        self.supervisor = ControlSupervisor(
            self.period, self.config['measurement_timeout'], duration_s=self.duration,
            following=_following(self.config))
        self.finished = 0          # openings that ran to their end

    @property
    def active(self):
        return self.supervisor.active

    # -- commands -----------------------------------------------------------------------------------------------
    def open(self):
        """Start an opening with the next measurement: ``(accepted, text)``."""
        ok, text = self.supervisor.request_start()
        return ok, (f'opening: {self.duration:g} s manoeuvre {text}' if ok else 'already opening')

    def close(self):
        """Abort an opening (duty 0); True if one was running or latched."""
        return self.supervisor.stop()

    def reconfigure(self, controller_values):
        """Take a changed ``controller`` section (flat ``controller.*`` values) if it builds.

        Raises
        ------
        ConfigError
            Naming the bad field.
        """
        config = resolve_controller(unflatten(controller_values, 'controller'), self.params, self.design)
        law = build_controller(self.params, config, self.design)
        self.config, self.law = config, law
        self.supervisor.set_timeout(config['measurement_timeout'])
        self.supervisor.following = _following(config)
        return config['measurement_timeout']

    # -- samples ------------------------------------------------------------------------------------------------
    def sample(self, stamp_ns, measurement, now_s, clock_ns, rejected=None):
        """Answer the measurement (θ_m rad, ω_m rad/s, motor side) stamped ``stamp_ns``.

        Returns
        -------
        (tuple, tuple) or None
            The duty ``(δ,)`` and the ``controller_state`` row; None for a refused stamp (not answered).
        """
        decision = self.supervisor.screen(stamp_ns, now_s, clock_ns, self._report, valid=rejected is None)
        if decision is None:
            return None
        if rejected is not None:
            self._report('rejected_measurement', f'{rejected}; duty set to 0', False)
            return self._answer(stamp_ns, math.nan, BarrierCommand.safe(), 'rejected_measurement')
        if decision.fault is not None:
            self._report(decision.fault, decision.message, True)
        if decision.finished:
            self.finished += 1
        command, fault = BarrierCommand.safe(), self.supervisor.fault or 'ok'
        t_ref = decision.t_ref
        if decision.action == 'control':
            m = BarrierMeasurement(theta_m=float(measurement[0]), omega_m=float(measurement[1]))
            try:
                command = self.law.update(t_ref, m, self.reference.sample(t_ref))
            except CommandError as exc:
                self._report('rejected_measurement', f'{exc}; duty set to 0', False)
                command, fault = BarrierCommand.safe(), 'rejected_measurement'
            else:
                tripped = self.supervisor.check_error(t_ref, command.e_theta)
                if tripped is not None:
                    self._report(tripped.fault, tripped.message, True)
                    command, fault = BarrierCommand.safe(), tripped.fault
        return self._answer(stamp_ns, t_ref, command, fault)

    def check_stale(self, now_s):
        """Watchdog tick: True if an opening lost its measurements (the fault is latched and reported)."""
        stale = self.supervisor.check_stale(now_s)
        if stale is None:
            return False
        self._report(stale.fault, stale.message, True)
        return True

    def _answer(self, stamp_ns, t_ref, command, fault):
        ref = self.reference.sample(t_ref) if self.active and math.isfinite(t_ref) else None
        row = (stamp_ns * 1e-9, t_ref, 1.0 if self.active else 0.0,
               ref.theta_m if ref else math.nan, ref.omega_m if ref else math.nan,
               command.u_ff, command.u_fb, command.u, command.u_s, command.delta, command.e_theta, command.e_omega,
               topics.FAULT_CODES[fault])
        return (float(command.delta),), row


def _following(config):
    return FollowingErrorWindow(config['following_error_window'], config['following_error_time'])
