"""Input watchdog: is the last message on an input too old to act on?

A controller that keeps applying a command computed from a measurement that stopped arriving is
flying blind; a plant that keeps applying the last command after the controller died is worse.
Each node therefore watches its inputs and falls back to its safe output when one goes stale
(ARCHITECTURE.md, "Safety and bad input").  This module is plain Python, so the rule is tested
without ROS; the node feeds it from its subscription callbacks and :mod:`diagnostics` reports it.
"""
import math
import time

from robust_control_ros.errors import ConfigError

__all__ = ['InputWatchdog']


class InputWatchdog:
    """Staleness of one input stream.

    Parameters
    ----------
    name : str
        Name of the watched input (e.g. ``'joint_states'``); used as the key prefix on
        ``/diagnostics``.
    timeout_s : float
        The input is stale when its last message is older than this, in seconds; finite, > 0.
        A few periods of the publisher is typical (e.g. 0.05 s for a 100 Hz stream).
    armed : bool, optional
        True (default): the input is stale until its first message arrives, so a consumer never
        acts before it has data.  False: the input counts as fresh until a first message has
        arrived and then gone silent, for optional inputs that may never be published
        (a reference that defaults to a set point).

    Raises
    ------
    ConfigError
        If ``timeout_s`` is not a finite positive number.

    Notes
    -----
    Times are seconds of any clock that does not jump; the caller picks it and must use the same
    one for every call.  ``now_s=None`` means :func:`time.monotonic`, which is also what
    :class:`~robust_control_ros.ros.diagnostics.DiagnosticsReporter` uses by default.

    A *trip* is a fresh -> stale transition.  It is counted when it is observed, by
    :meth:`is_stale` or by the next :meth:`feed` (a gap longer than the timeout between two
    messages is a trip even if nobody asked in between).  The initial stale state of an armed
    watchdog is not a trip: nothing was lost, the input simply has not started.
    """

    def __init__(self, name, timeout_s, *, armed=True):
        self.name = str(name)
        try:
            timeout = float(timeout_s)
        except (TypeError, ValueError):
            raise ConfigError('timeout_s', f'watchdog {self.name!r}: must be a number of seconds > 0, '
                                           f'got {timeout_s!r}') from None
        if not math.isfinite(timeout) or timeout <= 0.0:
            raise ConfigError('timeout_s', f'watchdog {self.name!r}: must be finite and > 0 s, '
                                           f'got {timeout_s!r}')
        self.timeout_s = timeout
        self.armed = bool(armed)
        self.trips = 0
        self.messages = 0
        self._last = None
        self._tripped = False       # the current stale episode has been counted

    @staticmethod
    def _now(now_s):
        return time.monotonic() if now_s is None else float(now_s)

    @property
    def last_feed_s(self):
        """Time of the last message, s, or None before the first."""
        return self._last

    def feed(self, now_s=None):
        """Record that a message arrived at ``now_s`` (seconds; default ``time.monotonic()``)."""
        now = self._now(now_s)
        if self._last is not None and not self._tripped and now - self._last > self.timeout_s:
            self.trips += 1                 # went stale and came back between two messages
        self._last = now
        self._tripped = False
        self.messages += 1

    def age(self, now_s=None):
        """Seconds since the last message (``inf`` before the first one, 0 if the clock went back)."""
        if self._last is None:
            return math.inf
        return max(0.0, self._now(now_s) - self._last)

    def is_stale(self, now_s=None):
        """Return True if the input must not be used: no message within ``timeout_s``.

        Before the first message this is ``armed``.
        """
        if self._last is None:
            return self.armed
        stale = self.age(now_s) > self.timeout_s
        if stale and not self._tripped:
            self._tripped = True
            self.trips += 1
        return stale

    def reset(self):
        """Forget the last message (as after a restart of the input); keep the trip count."""
        self._last = None
        self._tripped = False
