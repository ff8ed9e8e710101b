"""The PMSM position controller as it runs in a loop: the law, its reference and its supervisor, no rclpy.

One object answers each measurement with the stator voltages and the ``controller_state`` row
(:data:`robust_control_ros.pmsm.topics.CONTROLLER_STATE_LABELS`).  The node ``pmsm_hosm_controller`` drives it from
its topics, the composed loop (:mod:`robust_control_ros.ros.composed`) from the plant directly; both get the same
decisions, and the tests drive it in-process.

What it decides (docs/interfaces.md, "Controller supervision"):

* the start gate: ``start`` arms the package's cos² trajectory from the next admitted measurement;
  with a reference stream the law engages when a sample comes within ``reference.max_step`` of the motor;
* the trajectory time from the measurement's stamp, t_ref = round((stamp − start stamp)/τ)·τ, so a late or
  early tick never shifts the trajectory and a stall never makes it jump ahead;
* the safe output (zero voltage) for a refused measurement or reference, and the latched faults of
  :class:`robust_control_ros.supervision.ControlSupervisor` (a gap, no measurement, a following error).
"""
import time

from robust_control_ros.errors import CommandError
from robust_control_ros.pmsm import topics
from robust_control_ros.pmsm.configure import build_controller, internal_reference, needs_currents
from robust_control_ros.pmsm.controller_b import SchemeBSignals
from robust_control_ros.pmsm.reference import checked_reference_sample, extrapolated
from robust_control_ros.supervision import ControlSupervisor, FollowingErrorWindow

__all__ = ['SAFE', 'SupervisedPmsmController']

_NAN = float('nan')
#: The safe output: zero stator voltage (u_d, u_q), V.
SAFE = (0.0, 0.0)


class SupervisedPmsmController:
    """Scheme A or B (chapter Sec. 2.2.1, 2.2.2) behind the start gate, the reference checks and the supervisor.

    Parameters
    ----------
    params : dict
        Nominal motor parameters (the node's ``params`` section).
    config : dict
        Checked ``controller`` section (:func:`robust_control_ros.pmsm.configure.resolve_controller`).
    reference_config : dict
        Checked ``reference`` section (:func:`robust_control_ros.pmsm.configure.resolve_reference`).
    report : callable
        ``report(key, text, error)``: a refusal (``error`` False) or a latched fault (True) to count and log.
    monotonic : callable, optional
        Local clock in s (default :func:`time.monotonic`): the age of a reference sample.
    """

    def __init__(self, params, config, reference_config, report, monotonic=time.monotonic):
        self.params = params
        self.config = config
        self.law = build_controller(params, config)
        self.reference_config = reference_config
        self._internal = reference_config['source'] == 'internal'     # fixed for the controller's life
        self.limits = reference_config['limits']
        self.trajectory = internal_reference(reference_config)
        self.tau = config['tau']
        self.supervisor = ControlSupervisor(self.tau, config['measurement_timeout'], following=_following(config))
        self._report = report
        self._monotonic = monotonic
        self._ref_sample = None       # newest accepted topic reference sample
        self._ref_received = None     # local time it arrived, s
        self._ref_engaged = False
        # the law once on a throwaway copy, so the first real sample is not slowed by first-call costs
        build_controller(params, config).update(0.0, 0.0, (0.0, 0.0), self.trajectory(0.0))

    @property
    def active(self):
        """A trajectory (or an engaged reference stream) is running."""
        return self.supervisor.active

    @property
    def internal(self):
        """The reference is the internal trajectory (not a stream on ``reference``)."""
        return self._internal

    @property
    def wanted_joints(self):
        """Joint names a measurement must carry: the angle, and the currents when the scheme uses them."""
        return topics.JOINT_NAMES if needs_currents(self.config) else topics.JOINT_NAMES[:1]

    # -- commands -----------------------------------------------------------------------------------------------
    def start(self):
        """Arm the internal trajectory from the next measurement: ``(accepted, text)``."""
        if not self.internal:
            return False, 'reference.source is "topic": the reference stream drives'
        ok, text = self.supervisor.request_start()
        return ok, (f'trajectory of {self.reference_config["duration"]:g} s {text}' if ok
                    else 'a trajectory is already running')

    def stop(self):
        """Back to idle and zero voltage; True if something was running or latched."""
        self._ref_engaged = False
        return self.supervisor.stop()

    def reconfigure(self, config):
        """Take a changed ``controller`` section while idle; the reason it is refused, or None.

        Raises
        ------
        ConfigError
            If the section does not build a law.
        """
        if self.active:
            return 'the controller is running a trajectory: call ~/stop first'
        if config['tau'] != self.tau:
            return 'controller.tau is fixed at start-up'
        law = build_controller(self.params, config)
        self.config, self.law = config, law
        self.supervisor.set_timeout(config['measurement_timeout'])
        self.supervisor.following = _following(config)
        return None

    def reference(self, values):
        """A sample (θ, θ̇, θ̈, θ⃛, θ⁽⁴⁾) of the reference stream; a bad one stops the law (zero voltage)."""
        now = self._monotonic()
        try:
            previous = self._ref_sample if self._ref_engaged else None
            dt = now - self._ref_received if previous is not None else 0.0
            sample = checked_reference_sample(values, self.limits, previous, dt)
        except CommandError as exc:
            self.refuse_reference(str(exc))
            return
        self._ref_sample = sample
        self._ref_received = now
        self.supervisor.rearm()     # a fresh plan: after a latched fault the stream may engage again

    def refuse_reference(self, text):
        """A reference message that could not be used (``text`` says why): zero voltage until a valid one."""
        self._ref_engaged = False
        self.supervisor.stop()
        self._ref_sample = None
        self._report('rejected_reference', f'{text}; zero voltage until a valid reference near the motor '
                                           'position arrives', False)

    # -- samples ------------------------------------------------------------------------------------------------
    def sample(self, stamp_ns, position, now_s, clock_ns, rejected=None):
        """Answer the measurement stamped ``stamp_ns``.

        Parameters
        ----------
        stamp_ns : int
            The measurement's stamp (plant time), ns.
        position : sequence of float or None
            θ (rad), and i_d, i_q (A) when the scheme uses them; None with ``rejected``.
        now_s : float
            Local monotonic time of arrival, s.
        clock_ns : int
            The receiver's clock in the stamps' time base (ROS time), ns.
        rejected : str, optional
            Why the message could not be used (non-finite, a joint missing): the safe output is answered.

        Returns
        -------
        (tuple, tuple) or None
            The voltages (u_d, u_q) and the ``controller_state`` row; None for a refused stamp (a copy, an
            old or an impossible stamp), which is not answered.
        """
        decision = self.supervisor.screen(stamp_ns, now_s, clock_ns, self._report, valid=rejected is None)
        if decision is None:
            return None
        if rejected is not None:
            return self._refuse(stamp_ns, 'rejected_measurement', f'{rejected}; zero voltage, differentiators '
                                                                   'untouched')
        theta = float(position[0])
        currents = (float(position[1]), float(position[2])) if len(position) == 3 else (0.0, 0.0)
        if decision.fault is not None:      # a latched fault raised by this sample (a gap)
            self._fault(decision)
        if decision.engaged:
            self.law.reset()        # a new trajectory: the differentiators start from this sample
        supervisor = self.supervisor
        if self._internal:      # _reference_for's internal branch, its t_ref kept for the law
            if supervisor.active:
                t_ref = round((stamp_ns * 1e-9 - supervisor.start_stamp_s) / self.tau) * self.tau
                reference = self.trajectory(t_ref)
            else:
                reference = None
        else:
            reference, fault = self._reference_for(stamp_ns, theta)
            if fault is not None:
                return self._refuse(stamp_ns, *fault, theta=theta)
        if reference is None or not supervisor.active:  # idle or faulted
            return SAFE, self._row(stamp_ns, _NAN, None, theta, SAFE, supervisor.fault or 'ok')
        if not self._internal:
            t_ref = round((stamp_ns * 1e-9 - supervisor.start_stamp_s) / self.tau) * self.tau
        try:
            command = self.law.update(t_ref, theta, currents, reference)
        except CommandError as exc:
            return self._refuse(stamp_ns, 'controller_refused', f'{exc}; zero voltage', theta=theta)
        tripped = self.supervisor.check_error(t_ref, theta - reference[0])
        if tripped is not None:
            self._fault(tripped)
            return SAFE, self._row(stamp_ns, t_ref, reference, theta, SAFE, tripped.fault)
        return command, self._row(stamp_ns, t_ref, reference, theta, command, 'ok')

    def check_stale(self, now_s):
        """Watchdog tick: True if an active trajectory lost its measurements (the fault is latched and reported)."""
        stale = self.supervisor.check_stale(now_s)
        if stale is None:
            return False
        self._fault(stale)
        return True

    def _reference_for(self, stamp_ns, theta):
        """(reference sample or None when idle, fault (key, text) or None) for the measurement at ``stamp_ns``."""
        if self.internal:
            if not self.supervisor.active:
                return None, None
            t_ref = round((stamp_ns * 1e-9 - self.supervisor.start_stamp_s) / self.tau) * self.tau
            return self.trajectory(t_ref), None
        if self._ref_sample is None or self.supervisor.faulted:
            return None, None
        age = self._monotonic() - self._ref_received
        if age > self.config['measurement_timeout']:
            self._ref_engaged = False
            self.supervisor.stop()
            return None, ('stale_reference', f'no reference for {age:.3g} s; zero voltage')
        sample = extrapolated(self._ref_sample, age)
        if not self._ref_engaged:
            distance = sample[0] - theta
            if abs(distance) > self.limits.max_step:
                return None, ('rejected_reference', f'reference is {distance:.4g} rad from the motor position '
                                                    f'(limit {self.limits.max_step:g} rad); zero voltage')
            self._ref_engaged = True
            self.supervisor.engage(stamp_ns * 1e-9)
            self.law.reset()
        return sample, None

    def _fault(self, decision):
        """Report a latched fault; a topic reference must send a fresh sample before the law engages again."""
        self._report(decision.fault, decision.message, True)
        self._ref_engaged = False
        self._ref_sample = None

    def _refuse(self, stamp_ns, key, text, theta=_NAN):
        self._report(key, text, False)
        return SAFE, self._row(stamp_ns, _NAN, None, theta, SAFE, key)

    def _row(self, stamp_ns, t_ref, reference, theta, command, fault):
        th_ref = reference[0] if reference is not None else _NAN
        signals = self.law.signals if reference is not None and fault == 'ok' else None
        return (stamp_ns * 1e-9, t_ref, 1.0 if self.active else 0.0, th_ref,
                reference[1] if reference is not None else _NAN, theta, theta - th_ref, command[0], command[1],
                topics.FAULT_CODES[fault], *_estimates(signals))


def _following(config):
    return FollowingErrorWindow(config['following_error_window'], config['following_error_time'])


def _estimates(signals):
    """(speed, i_d, i_q, load torque, z0 … z3) of the law's last sample; NaN where the scheme has none."""
    if signals is None:
        return (_NAN,) * 8
    if isinstance(signals, SchemeBSignals):
        return (signals.x2_hat, signals.x3_hat, signals.x4_hat, _NAN,
                signals.z02, signals.z12, signals.z22, signals.z32)
    return (signals.x2_hat, _NAN, _NAN, signals.tl_hat, signals.z0, signals.z1, signals.z2, _NAN)

