"""The RA-PKM controller as it runs in a loop: configuration estimate, law, reference and supervisor, no rclpy.

One object answers each measurement (three actuated angles and rates) with the motor torques and the
``controller_state`` row (:data:`robust_control_ros.ra_pkm.topics.CONTROLLER_STATE_LABELS`).  The node
``ra_pkm_controller`` drives it from its topics, the composed loop (:mod:`robust_control_ros.ros.loop_worker`)
from the plant directly.

What it decides (docs/interfaces.md, "Controller supervision"): the start gate (``start`` runs the EE reference
from the next admitted measurement), the reference time from the stamps, the safe output (zero torque) for a
measurement the law refuses, and the latched faults of :class:`robust_control_ros.supervision.ControlSupervisor`
(a gap, no measurement, an EE error beyond the following-error window).
"""
import math

import numpy as np

from robust_control_ros.errors import CommandError
from robust_control_ros.ra_pkm import topics
from robust_control_ros.ra_pkm.configure import build_controller, resolve_watchdog
from robust_control_ros.ra_pkm.control_step import N_SIGNALS, SIGNAL_LAYOUT
from robust_control_ros.supervision import ControlSupervisor, FollowingErrorWindow

__all__ = ['SAFE', 'SupervisedRaPkmController']

#: The safe output: zero motor torque, N m.
SAFE = (0.0, 0.0, 0.0)
_NAN6 = (math.nan,) * 6
_PRESTRESS = SIGNAL_LAYOUT['prestress'][0]
_EE_ERROR = SIGNAL_LAYOUT['ee_error'][0]


class SupervisedRaPkmController:
    """The law of ``controller.mode`` (``laws.py``) behind the start gate and the supervisor.

    Parameters
    ----------
    model : dict
        The node's ``model`` section.
    config : object
        Checked controller configuration (:func:`robust_control_ros.ra_pkm.configure.resolve_controller`).
    reference : callable
        t ↦ EE reference (:func:`robust_control_ros.ra_pkm.configure.resolve_reference`).
    watchdog : dict
        ``measurement_timeout`` (s), ``following_error_window`` (m, 0 = off), ``following_error_time`` (s).
    report : callable
        ``report(key, text, error)``: a refusal (``error`` False) or a latched fault (True) to count and log.
    """

    def __init__(self, model, config, reference, watchdog, report):
        self.model = model
        self.config = config
        self.law = build_controller(model, config)
        self.reference = reference
        self.period = config.Ts
        watchdog = resolve_watchdog(watchdog)
        following = FollowingErrorWindow(watchdog['following_error_window'], watchdog['following_error_time'])
        self.supervisor = ControlSupervisor(self.period, watchdog['measurement_timeout'], following=following)
        self._report = report
        self._nan_signals = (math.nan,) * N_SIGNALS
        self.max_prestress = 0.0
        self.last_signals = None
        self._warm_up()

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

    @property
    def active(self):
        return self.supervisor.active

    # -- commands -----------------------------------------------------------------------------------------------
    def start(self):
        """Run the reference from the next measurement: ``(accepted, text)``."""
        ok, text = self.supervisor.request_start()
        return ok, (f'reference {text}' if ok else 'already running')

    def stop(self):
        """Back to idle and zero torque; True if something was running or latched."""
        return self.supervisor.stop()

    def set_mode(self, mode):
        """Switch the law (bumpless: the torque difference fades out over ``controller.switch_time``)."""
        self.law.set_mode(mode)
        return self.law.mode

    def set_torque_limit(self, limit):
        """Change the torque limit, N m."""
        self.law.set_torque_limit(limit)
        return self.law.torque_limit

    def status(self):
        """Values for /diagnostics: the mode, the last prestress and its maximum, the last EE error."""
        out = {'mode': self.law.mode, 'prestress_max': self.max_prestress}
        if self.last_signals is not None:
            signals = self.last_signals
            out['prestress'] = float(signals[_PRESTRESS])
            out['ee_error'] = float(math.hypot(signals[_EE_ERROR], signals[_EE_ERROR + 1]))
        return out

    # -- samples ------------------------------------------------------------------------------------------------
    def sample(self, stamp_ns, measurement, now_s, clock_ns, rejected=None):
        """Answer the measurement (angles (3), rates (3)) stamped ``stamp_ns``.

        Returns
        -------
        (tuple, tuple) or None
            The torques and the ``controller_state`` row; None for a refused stamp (not answered).
        """
        decision = self.supervisor.screen(stamp_ns, now_s, clock_ns, self._report, valid=rejected is None)
        if decision is None:
            return None
        if rejected is not None:
            return self._refuse(stamp_ns, 'rejected_measurement', f'{rejected}; zero torque')
        if decision.fault is not None:      # a latched fault raised by this sample (a gap)
            self._report(decision.fault, decision.message, True)
        if decision.engaged:
            self.law.reset()
        if decision.action != 'control':    # idle or faulted
            return SAFE, self._row(stamp_ns, math.nan, self.supervisor.fault or 'ok', measurement, _NAN6,
                                   self._nan_signals)
        t_ref = decision.t_ref
        reference = np.asarray(self.reference(t_ref), dtype=float)
        try:
            c = self.law.update(t_ref, measurement, reference)
        except CommandError as exc:
            return self._refuse(stamp_ns, 'controller_refused', f'{exc}; zero torque', measurement, reference, t_ref)
        signals = self.law.signal_vector
        self.last_signals = signals
        self.max_prestress = max(self.max_prestress, float(signals[_PRESTRESS]))
        tripped = self.supervisor.check_error(t_ref, math.hypot(signals[_EE_ERROR], signals[_EE_ERROR + 1]))
        if tripped is not None:
            self._report(tripped.fault, tripped.message, True)
            return SAFE, self._row(stamp_ns, t_ref, tripped.fault, measurement, reference, signals)
        return tuple(float(v) for v in c), self._row(stamp_ns, t_ref, 'ok', measurement, reference, signals)

    def check_stale(self, now_s):
        """Watchdog tick: True if an active run lost its measurements (the fault is latched and reported)."""
        stale = self.supervisor.check_stale(now_s)
        if stale is None:
            return False
        self._report(stale.fault, stale.message, True)
        return True

    def _refuse(self, stamp_ns, key, text, measurement=_NAN6, reference=_NAN6, t_ref=math.nan):
        self._report(key, text, False)
        return SAFE, self._row(stamp_ns, t_ref, key, measurement, reference, self._nan_signals)

    def _row(self, stamp_ns, t_ref, fault, measurement, reference, signals):
        return (stamp_ns * 1e-9, t_ref, 1.0 if self.active else 0.0, topics.FAULT_CODES[fault], *measurement,
                *reference, *signals)
