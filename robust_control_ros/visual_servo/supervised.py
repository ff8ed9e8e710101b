"""The image-space regulator as it runs in a loop: law (15)-(18), its set-point and its supervisor, no rclpy.

One object answers each φ of the feature tracker with the command (joint torques and the brake flag) and the
``controller_state`` row (:data:`robust_control_ros.visual_servo.topics.CONTROLLER_STATE_LABELS`).  The node
``visual_servo_controller`` drives it from its topics; the tests drive it in-process.

What it decides (docs/interfaces.md, "Controller supervision"):

* the start gate: ``start`` runs the law from the next admitted φ (filter w_0 = −φ_0, frame time 0 there);
* the frame time from the φ's stamp, t_ref = round((stamp − start stamp)/T)·T, so a late frame never shifts the
  set-point schedule;
* the safe output ĝ_φ(φ_d) for a lost frame, a φ that is not usable or one the law refuses (the law's filter is
  left untouched, the next valid φ continues);
* the latched faults of :class:`robust_control_ros.supervision.ControlSupervisor`: a gap between two valid φ or no
  φ for ``controller.measurement_timeout`` stops the regulation, with the brakes on, until a new ``start`` (the
  schedule never jumps ahead over the frames that did not come); repeated, old and impossible stamps are refused.
"""
import dataclasses

import numpy as np

from robust_control_ros.config_values import unflatten
from robust_control_ros.supervision import ControlSupervisor
from robust_control_ros.visual_servo import topics
from robust_control_ros import config_values as cv
from robust_control_ros.visual_servo.configure import build_controller, build_tracker, resolve_controller
from robust_control_ros.visual_servo.frames import REFERENCE_SOURCES, checked_phi_d

__all__ = ['BRAKED', 'FAULT_KEYS', 'SupervisedVisualServoController', 'TrackedController']

_NAN = float('nan')
#: The command of an idle or faulted controller: no torque, brakes on.
BRAKED = (0.0, 0.0, 0.0, 1.0)
#: The supervisor's latched faults as the visual servo names them (/diagnostics, ``controller_state.fault``).
FAULT_KEYS = {'measurement_gap': 'measurement_gap', 'stale_measurement': 'stale_phi'}


class SupervisedVisualServoController:
    """:class:`~robust_control_ros.visual_servo.frames.FrameController` behind the start gate and the supervisor.

    Parameters
    ----------
    values : dict
        The ``visual_servo_controller`` node's flat parameters (``controller.*``, ``reference.*``).
    report : callable
        ``report(key, text, error)``: a refusal (``error`` False) or a latched fault (True) to count and log.
    """

    def __init__(self, values, report):
        self.config = resolve_controller(unflatten(values, 'controller'))
        self.core = build_controller(values)
        self.Ts = self.core.Ts
        self.supervisor = ControlSupervisor(self.Ts, self.config['measurement_timeout'])
        self._report = report
        self._start_ns = None
        self.t_ref_last = 0.0     # frame time of the newest φ answered by the law, s
        spare = build_controller(values)                # first-call costs now, on a throwaway copy
        spare.start()
        spare.answer(0.0, np.array(self.core.phi_d_parameter), 'ok')

    @property
    def active(self):
        """The law runs (started and not faulted)."""
        return self.supervisor.active

    # -- commands -----------------------------------------------------------------------------------------------
    def start(self):
        """Run the law from the next admitted φ: ``(accepted, text)``."""
        ok, text = self.supervisor.request_start()
        if not ok:
            return False, 'the controller is already running'
        return True, 'the law runs from the next phi (t = 0 there)' + text[len('starts with the next measurement'):]

    def stop(self):
        """Back to idle (brakes on); True if the law was starting, running or latched."""
        self.core.stop()
        return self.supervisor.stop()

    def set_source(self, source):
        """Take the set-point from ``source`` (``schedule``, ``parameter`` or ``topic``) from the next φ."""
        self.core.source = cv.choice(source, 'reference.source', REFERENCE_SOURCES)
        return True

    def set_phi_d(self, which, phi_d):
        """A new set-point φ_d (rad) for the ``parameter`` or ``topic`` source, from the next φ."""
        value = checked_phi_d(phi_d, 'reference.phi_d' if which == 'parameter' else 'reference')
        if which == 'parameter':
            self.core.phi_d_parameter = value
        else:
            self.core.phi_d_topic = value
        return True

    # -- φ --------------------------------------------------------------------------------------------------
    def sample(self, stamp_ns, phi, status, now_s, clock_ns, rejected=None):
        """Answer the φ stamped ``stamp_ns``.

        Parameters
        ----------
        stamp_ns : int
            The frame's stamp, ns.
        phi : sequence of 3 floats
            φ, rad (NaN on a lost frame).
        status : float or str
            Its feature status (:data:`topics.FEATURE_STATUS` code or key).
        now_s : float
            Local monotonic time of arrival, s.
        clock_ns : int
            The receiver's clock in the stamps' time base (ROS time), ns.
        rejected : str, optional
            Why the message could not be read: answered with the safe output, not counted as a φ.

        Returns
        -------
        (tuple, tuple) or None
            The command (:data:`topics.COMMAND_LABELS`) and the ``controller_state`` row; None for a refused stamp
            (a copy, an old or an impossible one), which is not answered.
        """
        decision = self.supervisor.screen(stamp_ns, now_s, clock_ns, self._report, valid=rejected is None)
        if decision is None:
            return None
        if rejected is not None:
            self._report('rejected_phi', f'{rejected}; safe output g_hat(phi_d)', False)
            phi, status = np.full(3, _NAN), _NAN
        if decision.fault is not None:          # a latched fault raised by this φ (a gap)
            self._latched(decision.fault, decision.message)
        if decision.engaged:
            self._start_ns = stamp_ns
            self.core.start()
        active = self.supervisor.active
        if not active:
            self.core.stop()
            t_ref = _NAN
        else:
            t_ref = round((stamp_ns - self._start_ns) * 1e-9 / self.Ts) * self.Ts
            self.t_ref_last = t_ref
        answer = self.core.answer(t_ref, phi, status)
        if answer.fault == 'lost_feature':
            self._report('lost_feature', 'the tracker found no phi in this frame; safe output g_hat(phi_d)', False)
        elif answer.fault == 'rejected_phi' and rejected is None:
            self._report('rejected_phi', f'phi {np.asarray(phi).tolist()} with status {status} is not usable; '
                                         'safe output g_hat(phi_d)', False)
        elif answer.fault == 'controller_refused':
            self._report('controller_refused', 'the law refused phi; safe output g_hat(phi_d)', False)
        if self.supervisor.faulted:
            answer = dataclasses.replace(answer, fault=FAULT_KEYS.get(self.supervisor.fault, 'stale_phi'))
        row = (stamp_ns * 1e-9, *answer.state_values(t_ref, active, np.asarray(phi, dtype=float), status))
        return answer.command(), row

    def check_stale(self, now_s):
        """Watchdog tick: True if the running law lost its φ (the fault is latched and reported; brakes on)."""
        stale = self.supervisor.check_stale(now_s)
        if stale is None:
            return False
        self._latched(stale.fault, stale.message)
        self.core.stop()
        return True

    def stale_row(self, clock_ns):
        """The ``controller_state`` row of a watchdog trip (no φ: NaN where the row holds φ and the filter)."""
        phi_d = self.core.phi_desired(self.t_ref_last)
        return (clock_ns * 1e-9, _NAN, 0.0, *([_NAN] * 3), *phi_d, *([_NAN] * 6), *BRAKED, _NAN, _NAN,
                topics.FAULT_CODES['stale_phi'])

    def _latched(self, key, message):
        self._report(FAULT_KEYS.get(key, key), f'{message} (brakes on)', True)



class TrackedController:
    """The feature tracker and the supervised controller as the controller of a composed loop: the camera's
    measurement in, the command out, with no topic between the two (the ``phi`` and ``features`` rows of the frame
    are kept in :attr:`extra` for the loop to publish).

    Parameters
    ----------
    tracker_values, controller_values : dict
        The ``feature_tracker`` and ``visual_servo_controller`` nodes' flat parameters.
    report : callable
        ``report(key, text, error)`` of the controller.
    tracker_report : callable
        ``report(key, text)`` of the tracker: why a frame gave no φ (``no_marker``, ``merged``, ...).
    """

    def __init__(self, tracker_values, controller_values, report, tracker_report):
        self.tracker = build_tracker(tracker_values)
        self.controller = SupervisedVisualServoController(controller_values, report)
        self._tracker_report = tracker_report
        self.extra = ()
        self.tracker_reset_requested = False

    @property
    def active(self):
        return self.controller.active

    def start(self):
        return self.controller.start()

    def stop(self):
        return self.controller.stop()

    def set_source(self, source):
        return self.controller.set_source(source)

    def set_phi_d(self, which, phi_d):
        return self.controller.set_phi_d(which, phi_d)

    def reset_tracker(self):
        """The next frame is frame 0 again (seeded with q(0)): the tracker's ``~/reset``."""
        self.tracker_reset_requested = True
        return True

    def sample(self, stamp_ns, measurement, now_s, clock_ns):
        """Track the frame, then answer its φ (:meth:`SupervisedVisualServoController.sample`)."""
        if self.tracker_reset_requested:
            self.tracker_reset_requested = False
            self.tracker.reset()
        result = self.tracker.frame(measurement)
        if result.frame_status != 'ok':
            what = ('phi1, phi2 from the elbow, phi3 extrapolated' if result.frame_status == 'elbow_only'
                    else 'no phi for this frame (the controller applies its safe output)')
            self._tracker_report(result.reason, f'{result.message}; {what}')
        status = topics.FEATURE_STATUS[result.status]
        self.extra = (('phi', (*map(float, result.phi), status)),
                      ('features', (stamp_ns * 1e-9, *map(float, result.feature_values()))))
        return self.controller.sample(stamp_ns, result.phi, status, now_s, clock_ns)
