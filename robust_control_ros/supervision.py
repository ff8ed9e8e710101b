"""Supervision of a controller's sample stream: stamps, timing and following error (plain Python, no rclpy).

A controller owns its timing (docs/interfaces.md, "Supervision").  It never trusts that a measurement came on
time, that its stamp is new, or that the motion follows the plan:

* a measurement whose stamp repeats the last one, goes back, or runs ahead of the local clock is refused and
  not answered at all (:class:`StampGate`), so a flood of copies costs one comparison each and at most one
  answer per period reaches the plant;
* a gap longer than the watchdog time between two accepted measurements, in their stamps (the plant went on
  without control) or in their arrival (the controller or the link stalled), faults the manoeuvre: the output
  goes to the safe one and stays there until an explicit restart.  The controller never jumps ahead on its
  reference to catch up with the plant;
* a tracking error beyond a window for longer than a time faults it too (:class:`FollowingErrorWindow`), as
  the following-error window of a CiA 402 drive does (objects 0x6065 and 0x6066);
* a latched fault is cleared only by a new start (``~/open``, ``~/start``) or a fresh plan.

:class:`ControlSupervisor` holds these rules for one controller; the node (or a composed loop) asks it what to
do with each measurement, and reports its faults on ``/diagnostics`` and in ``controller_state``.
"""
import math
from typing import NamedTuple

from robust_control_ros.errors import ConfigError

__all__ = ['STAMP_FAULTS', 'LATCHED_FAULTS', 'IDLE', 'STARTING', 'ACTIVE', 'FAULTED', 'StampGate',
           'FollowingErrorWindow', 'Decision', 'ControlSupervisor']

#: Refusals of a measurement by its stamp: the sample is dropped without an answer.
STAMP_FAULTS = ('duplicate_stamp', 'out_of_order_stamp', 'future_stamp')
#: Faults that end the manoeuvre: the safe output until a new start.
LATCHED_FAULTS = ('measurement_gap', 'stale_measurement', 'following_error')

IDLE, STARTING, ACTIVE, FAULTED = 'idle', 'starting', 'active', 'faulted'


class StampGate:
    """Admit only measurements whose stamps move forward and are not ahead of the receiver's clock.

    Parameters
    ----------
    period_s : float
        Sample period of the stream, s.  Two stamps closer than half of it are the same sample.
    tolerance_s : float
        How far a stamp may be ahead of the receiver's clock, s (the watchdog time is a good choice: a sample
        admitted that far ahead hides the true ones behind it for at most that long).

    Notes
    -----
    The future check compares the stamp with the receiver's clock at arrival, in the stamps' time base (ROS
    time); it needs the plant's and the controller's clocks to agree within ``tolerance_s``, as they do on one
    host and under PTP/NTP across hosts.  A lock-step plant's stamps run behind the wall clock and always
    pass.  The first sample after :meth:`reset` is admitted unless it is from the future.
    """

    def __init__(self, period_s, tolerance_s):
        self.period_s = _positive(period_s, 'period_s')
        self.tolerance_s = _positive(tolerance_s, 'tolerance_s')
        self.refused = dict.fromkeys(STAMP_FAULTS, 0)
        self.reset()

    def reset(self):
        """Forget the last sample: the next one starts a new stream."""
        self.stamp_s = None

    def admit(self, stamp_s, clock_s=None):
        """Check the sample stamped ``stamp_s`` that arrived when the receiver's clock read ``clock_s`` (s).

        Returns
        -------
        str or None
            None if admitted, else the refusal: ``'duplicate_stamp'``, ``'out_of_order_stamp'`` or
            ``'future_stamp'``.  ``clock_s=None`` skips the future check.
        """
        if not math.isfinite(stamp_s):
            fault = 'out_of_order_stamp'
        elif clock_s is not None and stamp_s - clock_s > self.tolerance_s:
            fault = 'future_stamp'
        elif self.stamp_s is None:
            fault = None
        elif abs(stamp_s - self.stamp_s) < 0.5 * self.period_s:
            fault = 'duplicate_stamp'
        elif stamp_s < self.stamp_s:
            fault = 'out_of_order_stamp'
        else:
            fault = None
        if fault is not None:
            self.refused[fault] += 1
            return fault
        self.stamp_s = float(stamp_s)
        return None


class FollowingErrorWindow:
    """Following-error supervision: ``|error| > window`` for longer than ``time_s`` trips.

    Parameters
    ----------
    window : float
        Largest tolerated tracking error, in the unit of the error (rad for a position loop); 0 disables.
    time_s : float
        How long the error may stay beyond the window before it trips, s (0: at once).

    Notes
    -----
    The CiA 402 following-error window (0x6065) and time-out (0x6066) work the same way.
    """

    def __init__(self, window, time_s):
        self.window = _non_negative(window, 'following_error_window')
        self.time_s = _non_negative(time_s, 'following_error_time')
        self.reset()

    @property
    def enabled(self):
        return self.window > 0.0

    def reset(self):
        self._since = None
        self.peak = 0.0

    def update(self, t_s, error):
        """Feed the error at time ``t_s`` (s); True if the window has now been exceeded for too long."""
        if not self.enabled:
            return False
        size = abs(error)
        if not math.isfinite(size) or size > self.window:
            self.peak = max(self.peak, size) if math.isfinite(size) else math.inf
            if self._since is None:
                self._since = t_s
            return t_s - self._since >= self.time_s
        self._since = None
        return False


class Decision(NamedTuple):
    """What to do with one measurement.

    Attributes
    ----------
    action : str
        ``'refuse'``: drop the sample, publish nothing; ``'safe'``: answer with the safe output;
        ``'control'``: answer with the law at ``t_ref``.
    t_ref : float
        Manoeuvre time of the sample, s (NaN unless ``action == 'control'``).
    engaged : bool
        This sample starts the manoeuvre: restart the law's internal states from it.
    fault : str or None
        A fault raised by this sample (report it): a stamp refusal or a latched fault.
    message : str
        The fault in words.
    finished : bool
        The manoeuvre ended with this sample (its duration is over).
    """

    action: str
    t_ref: float = math.nan
    engaged: bool = False
    fault: str = None
    message: str = ''
    finished: bool = False


class ControlSupervisor:
    """The start gate, the manoeuvre time and the safety rules of one controller.

    Parameters
    ----------
    period_s : float
        Control period, s; the manoeuvre time is the sample's stamp minus the start stamp, rounded to it.
    timeout_s : float
        Watchdog time, s: a longer gap between accepted measurements, or no measurement for longer, faults
        an active manoeuvre.
    duration_s : float, optional
        Length of the manoeuvre, s; after it the supervisor returns to idle (None: runs until stopped).
    following : FollowingErrorWindow, optional
        Following-error supervision of :meth:`check_error` (None: none).

    Notes
    -----
    States: ``idle`` (safe output), ``starting`` (a start was requested; the next admitted measurement begins
    the manoeuvre), ``active`` (the law runs), ``faulted`` (safe output until :meth:`request_start` or
    :meth:`rearm`).  All times are seconds; stamps are the measurements' own, arrivals of a local monotonic
    clock.
    """

    def __init__(self, period_s, timeout_s, *, duration_s=None, following=None):
        self.period_s = _positive(period_s, 'period_s')
        self.timeout_s = _positive(timeout_s, 'measurement_timeout')
        self.duration_s = duration_s
        self.following = following
        self.gate = StampGate(self.period_s, self.timeout_s)
        self.state = IDLE
        self.fault = None           # the latched fault, while faulted
        self.fault_message = ''
        self.start_stamp_s = None
        self.faults = dict.fromkeys(LATCHED_FAULTS, 0)
        self._last_valid = (None, None)     # (stamp, arrival) of the last usable measurement, s

    @property
    def active(self):
        return self.state == ACTIVE

    @property
    def faulted(self):
        return self.state == FAULTED

    def set_timeout(self, timeout_s):
        """Change the watchdog time (a parameter change)."""
        self.timeout_s = self.gate.tolerance_s = _positive(timeout_s, 'measurement_timeout')

    # -- commands -----------------------------------------------------------------------------------------
    def request_start(self):
        """Start a manoeuvre with the next admitted measurement (clears a latched fault).

        Returns
        -------
        (bool, str)
            False with the reason if a manoeuvre is already running.
        """
        if self.state == ACTIVE:
            return False, 'a manoeuvre is already running'
        cleared = f' (clears the fault {self.fault})' if self.state == FAULTED else ''
        self._clear()
        self.state = STARTING
        return True, 'starts with the next measurement' + cleared

    def engage(self, stamp_s):
        """Begin the manoeuvre at the sample stamped ``stamp_s`` (a fresh plan accepted by the node)."""
        self._clear()
        self.state = ACTIVE
        self.start_stamp_s = float(stamp_s)

    def rearm(self):
        """Leave a latched fault for idle (a fresh plan arrived); the next engagement starts anew."""
        if self.state == FAULTED:
            self._clear()

    def stop(self):
        """End any manoeuvre and forget a latched fault: idle, safe output.

        Returns
        -------
        bool
            True if a manoeuvre was starting, running or latched.
        """
        was = self.state != IDLE
        self._clear()
        return was

    def trip(self, key, message):
        """Latch the fault ``key`` (one of :data:`LATCHED_FAULTS`): safe output until a new start."""
        self.state = FAULTED
        self.fault, self.fault_message = key, message
        self.faults[key] = self.faults.get(key, 0) + 1
        self.start_stamp_s = None
        if self.following is not None:
            self.following.reset()
        return Decision('safe', fault=key, message=message)

    def _clear(self):
        self.state = IDLE
        self.fault, self.fault_message = None, ''
        self.start_stamp_s = None
        if self.following is not None:
            self.following.reset()

    # -- samples ------------------------------------------------------------------------------------------
    def screen(self, stamp_ns, now_s, clock_ns, report, valid=True):
        """:meth:`measurement` in the units of a loop (ns stamps), a refused stamp reported: the first step of a
        controller with each measurement.

        Parameters
        ----------
        stamp_ns : int
            The measurement's stamp, ns.
        now_s : float
            Local monotonic time of arrival, s.
        clock_ns : int
            The receiver's clock in the stamps' time base, ns.
        report : callable
            ``report(key, text, error)``: a refused stamp is reported with ``error`` False.
        valid : bool
            The controller could use the message.

        Returns
        -------
        Decision or None
            None for a refused stamp (a copy, an old or an impossible one), which is not answered.
        """
        decision = self.measurement(stamp_ns * 1e-9, now_s, valid=valid, clock_s=clock_ns * 1e-9)
        if decision.action == 'refuse':
            report(decision.fault, decision.message, False)
            return None
        return decision

    def measurement(self, stamp_s, now_s, valid=True, clock_s=None):
        """Decide what to do with the measurement stamped ``stamp_s`` that arrived at ``now_s``.

        ``now_s`` is the local monotonic clock (gaps in arrival), ``clock_s`` the receiver's clock in the
        stamps' time base (ROS time; a stamp ahead of it by more than the watchdog time is refused; None: no
        such check).  ``valid=False`` is a message the node could not use (a NaN, a missing joint): its stamp
        is taken, so copies of it are refused too, and it is answered with the safe output; it does not count
        as an input for the gap and watchdog rules.
        """
        refusal = self.gate.admit(stamp_s, clock_s)
        if refusal is not None:
            return Decision('refuse', fault=refusal, message=self._refusal_text(refusal, stamp_s))
        if not valid:
            return Decision('safe')
        last_stamp, last_arrival = self._last_valid
        self._last_valid = (float(stamp_s), float(now_s))
        if self.state == ACTIVE and last_stamp is not None:
            d_stamp, d_arrival = stamp_s - last_stamp, now_s - last_arrival
            if max(d_stamp, d_arrival) > self.timeout_s:
                return self.trip('measurement_gap',
                                 f'{max(d_stamp, d_arrival):.3g} s between two valid measurements (stamps '
                                 f'{d_stamp:.3g} s, arrival {d_arrival:.3g} s; watchdog {self.timeout_s:g} s): '
                                 'manoeuvre aborted, safe output until a new start')
        engaged = False
        if self.state == STARTING:
            self.engage(stamp_s)
            engaged = True
        if self.state != ACTIVE:
            return Decision('safe')
        t_ref = round((stamp_s - self.start_stamp_s) / self.period_s) * self.period_s
        if self.duration_s is not None and t_ref >= self.duration_s - 1e-9:
            self._clear()
            return Decision('safe', finished=True)
        return Decision('control', t_ref=t_ref, engaged=engaged)

    def check_error(self, t_ref, error):
        """Following-error check of the sample at ``t_ref`` (s); a Decision with the fault if it trips, else None."""
        if self.state != ACTIVE or self.following is None or not self.following.update(t_ref, error):
            return None
        f = self.following
        return self.trip('following_error',
                         f'tracking error {abs(error):.4g} beyond the window {f.window:g} for {f.time_s:g} s '
                         f'(peak {f.peak:.4g}): manoeuvre aborted, safe output until a new start')

    def check_stale(self, now_s):
        """Watchdog tick: a Decision with the ``stale_measurement`` fault if an active manoeuvre lost its input."""
        if self.state != ACTIVE or self._last_valid[1] is None:
            return None
        age = now_s - self._last_valid[1]
        if age <= self.timeout_s:
            return None
        return self.trip('stale_measurement', f'no measurement for {age:.3g} s (watchdog {self.timeout_s:g} s): '
                                              'manoeuvre aborted, safe output until a new start')

    def _refusal_text(self, refusal, stamp_s):
        last = self.gate.stamp_s
        if refusal == 'duplicate_stamp':
            return f'stamp {stamp_s:.6f} s repeats the last one: not answered'
        if refusal == 'out_of_order_stamp':
            return f'stamp {stamp_s:.6f} s is not newer than the last one ({last} s): not answered'
        return f'stamp {stamp_s:.6f} s is ahead of this node\'s clock by more than {self.timeout_s:g} s: not answered'


def _positive(value, field):
    value = _non_negative(value, field)
    if value <= 0.0:
        raise ConfigError(field, f'must be > 0, got {value!r}')
    return value


def _non_negative(value, field):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ConfigError(field, f'must be a number, got {value!r}') from None
    if not math.isfinite(value) or value < 0.0:
        raise ConfigError(field, f'must be finite and >= 0, got {value!r}')
    return value
