"""Fixed-rate control loops and the statistics every loop publishes about its own timing.

A control law is designed for a sampling period ``T``; a loop that drifts, bursts after a stall or
silently drops periods runs a different controller from the one that was designed.  This module
holds the loop that keeps the period (:class:`FixedRateLoop`), the plain ``create_timer`` loop it
is compared against (:class:`TimerLoop`), and the bookkeeping both feed (:class:`LoopStats`) so
that jitter and overruns are measured the same way for both and published on ``/diagnostics``.

All times are integer nanoseconds of ``CLOCK_MONOTONIC`` (the clock of :func:`monotonic_ns`,
which is also rcl's steady clock on Linux), so loop timing never jumps with the wall clock.
"""
import ctypes
import ctypes.util
import errno
import gc
import math
import os
import time

import numpy as np

from robust_control_ros.errors import ConfigError

__all__ = ['DEFAULT_WINDOW', 'monotonic_ns', 'LoopStats', 'RunHistogram', 'sleep_until', 'MAX_BUSY_WAIT_S',
           'MAX_BUSY_SHARE', 'SPIN_BELOW_S', 'wait_policy', 'FixedRateLoop', 'TimerLoop']

_NS_PER_S = 1_000_000_000
_NS_PER_US = 1_000.0

#: Rolling window of :class:`LoopStats` (ticks): 1 s at 1 kHz, 10 s at 100 Hz.
DEFAULT_WINDOW = 1000


def monotonic_ns():
    """Return the current ``CLOCK_MONOTONIC`` time.

    Returns
    -------
    int
        Nanoseconds since an arbitrary origin; never steps backwards, unaffected by NTP or the
        user setting the clock.
    """
    return time.monotonic_ns()


def _validated_period_ns(period_s, field='period_s'):
    try:
        period = float(period_s)
    except (TypeError, ValueError):
        raise ConfigError(field, f'must be a number of seconds in (0, 10], got {period_s!r}') from None
    if not math.isfinite(period) or not 0.0 < period <= 10.0:
        raise ConfigError(field, f'must be in (0, 10] s, got {period_s!r}')
    return int(round(period * _NS_PER_S))


class LoopStats:
    """Timing statistics of a periodic loop: achieved rate, period error, lateness, work, overruns.

    Parameters
    ----------
    period_s : float
        Nominal period ``T`` in seconds, in (0, 10].
    window : int, optional
        Number of most recent ticks over which rate, percentiles, means and maxima are taken
        (default 1000).  Counters ``ticks``, ``total_overruns`` and ``missed_deadlines`` are
        cumulative since construction (or :meth:`reset`).

    Raises
    ------
    ConfigError
        If ``period_s`` or ``window`` is out of range.

    Notes
    -----
    Each tick is reported by :meth:`record` with three times: its deadline (the instant the loop
    meant to run it), its wake time (when the tick's work started) and its done time.  From these:

    - *period error* of a tick: ``|(wake_k - wake_{k-1}) - n*T|`` where ``n`` is the number of
      nominal periods between the two ticks' deadlines (``n = 1`` unless deadlines were skipped).
      Measuring against ``n*T`` means a skipped deadline is reported once, as a missed deadline
      and an overrun, rather than a second time as a period error of a whole period.
    - *lateness*: ``wake - deadline``.
    - *work*: ``done - wake``.
    - *missed deadlines*: deadlines that got no tick, detected from the gap between successive
      deadlines (``n - 1`` per gap).
    - *overrun*: a tick whose work ended after the next deadline (``done > deadline + T``), or a
      tick preceded by skipped deadlines that the previous tick's overrun does not explain (the
      loop stalled between ticks, e.g. in a long callback).  A stall therefore counts as one
      overrun however many periods it lasted; ``missed_deadlines`` says how many.  After
      :meth:`start`, deadlines before the first tick count the same way (a late start).

    The rate is the number of ticks in the window divided by the time they spanned, so it falls
    below ``1/T`` exactly when periods are missed.
    """

    _KEYS = ('rate_hz', 'period_error_mean_us', 'period_error_p99_us', 'period_error_max_us',
             'lateness_mean_us', 'lateness_p99_us', 'lateness_max_us',
             'work_mean_us', 'work_p99_us', 'work_max_us',
             'overruns', 'ticks', 'total_overruns', 'missed_deadlines')

    def __init__(self, period_s, window=DEFAULT_WINDOW):
        self.period_ns = _validated_period_ns(period_s)
        if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 2:
            raise ConfigError('window', f'must be an integer number of ticks >= 2, got {window!r}')
        self.window = int(window)
        self._period_error = np.zeros(self.window)
        self._lateness = np.zeros(self.window)
        self._work = np.zeros(self.window)
        self._wake = np.zeros(self.window, dtype=np.int64)
        self._overrun = np.zeros(self.window, dtype=bool)
        self._info = {}
        self._run_lateness = RunHistogram()
        self._run_work = RunHistogram()
        self.reset()

    @property
    def period_s(self):
        """Nominal period ``T`` in seconds."""
        return self.period_ns / _NS_PER_S

    def reset(self):
        """Forget every tick (window and cumulative counters); keep the info values."""
        self._n = 0                 # ticks in the window (<= window)
        self._i = 0                 # next slot to write
        self._n_period = 0          # period-error samples in the window
        self._ticks = 0
        self._total_overruns = 0
        self._missed = 0
        self._prev_deadline = None
        self._prev_wake = None
        self._prev_overrun = False
        self._origin = None
        self._first_deadline = None
        self._last_deadline = None
        self._run_lateness.reset()
        self._run_work.reset()

    def start(self, first_deadline_ns):
        """Declare the loop's first deadline, so deadlines missed before its first tick count.

        Parameters
        ----------
        first_deadline_ns : int
            Monotonic time of deadline 0, ns.  If the first recorded tick has a later deadline,
            the ones before it are missed deadlines (and one overrun: the loop started late).
        """
        self._origin = int(first_deadline_ns)

    def set_info(self, key, value):
        """Attach a constant describing the loop (e.g. ``'sched_fifo'``) to every snapshot.

        Parameters
        ----------
        key : str
            Snapshot key.
        value : float, bool or str
            Numbers and flags are stored as floats, text as it is (a wait policy's name).
        """
        self._info[str(key)] = value if isinstance(value, str) else float(value)

    def record(self, deadline_ns, wake_ns, done_ns):
        """Account one tick.

        Parameters
        ----------
        deadline_ns : int
            Monotonic time the tick was due, ns.
        wake_ns : int
            Monotonic time the tick's work started, ns.
        done_ns : int
            Monotonic time the tick's work ended, ns.

        Returns
        -------
        bool
            True if this tick is counted as an overrun (see the class notes).
        """
        period = self.period_ns
        i = self._i
        skipped = 0
        if self._prev_deadline is not None:
            n_periods = max(1, int(round((deadline_ns - self._prev_deadline) / period)))
            skipped = n_periods - 1
            self._period_error[i] = abs((wake_ns - self._prev_wake) - n_periods * period) / _NS_PER_US
            self._n_period = min(self._n_period + 1, self.window)
        else:
            self._period_error[i] = np.nan      # first tick has no predecessor
            if self._origin is not None:
                skipped = max(0, int(round((deadline_ns - self._origin) / period)))
        overrun = done_ns > deadline_ns + period or (skipped > 0 and not self._prev_overrun)
        lateness = (wake_ns - deadline_ns) / _NS_PER_US
        work = (done_ns - wake_ns) / _NS_PER_US
        self._lateness[i] = lateness
        self._work[i] = work
        self._run_lateness.add(lateness)
        self._run_work.add(work)
        if self._first_deadline is None:
            self._first_deadline = self._origin if self._origin is not None else deadline_ns
        self._last_deadline = deadline_ns
        self._wake[i] = wake_ns
        self._overrun[i] = overrun
        self._i = (i + 1) % self.window
        self._n = min(self._n + 1, self.window)
        self._ticks += 1
        self._missed += skipped
        self._total_overruns += int(overrun)
        self._prev_deadline = deadline_ns
        self._prev_wake = wake_ns
        self._prev_overrun = overrun
        return overrun

    @property
    def ticks(self):
        """Ticks recorded since construction or :meth:`reset`."""
        return self._ticks

    @property
    def total_overruns(self):
        """Overruns since construction or :meth:`reset`."""
        return self._total_overruns

    @property
    def missed_deadlines(self):
        """Deadlines that got no tick since construction or :meth:`reset`."""
        return self._missed

    def run_summary(self):
        """Figures of the whole run since construction or :meth:`reset`, not of the window.

        Returns
        -------
        dict
            ``rate_hz`` (nominal), ``ticks``, ``missed_deadlines``, ``overruns``, ``realtime_factor``
            (periods that got a tick over the periods that passed from deadline 0 to the last
            tick's deadline: 1.0 when none was missed), ``wake_p99_us`` (lateness of the tick's
            start after its deadline) and ``work_p99_us`` (99th percentiles over every tick, to
            the bin of :class:`RunHistogram`), and the :meth:`set_info` values.
        """
        out = {'rate_hz': round(_NS_PER_S / self.period_ns, 3), 'ticks': self._ticks,
               'missed_deadlines': self._missed, 'overruns': self._total_overruns,
               'realtime_factor': None, 'wake_p99_us': None, 'work_p99_us': None}
        if self._ticks:
            passed = (self._last_deadline - self._first_deadline) // self.period_ns + 1
            out['realtime_factor'] = round(self._ticks / max(passed, self._ticks), 6)
            out['wake_p99_us'] = self._run_lateness.percentile(99.0)
            out['work_p99_us'] = self._run_work.percentile(99.0)
        out.update(self._info)
        return out

    def snapshot(self):
        """Return the current statistics as plain floats.

        Returns
        -------
        dict of str to float
            ``rate_hz`` (achieved, over the window), ``period_error_{mean,p99,max}_us``,
            ``lateness_{mean,p99,max}_us``, ``work_{mean,p99,max}_us`` (window),
            ``overruns`` (in the window), ``ticks``, ``total_overruns``, ``missed_deadlines``
            (cumulative), ``run_lateness_p99_us``, ``run_work_p99_us``, ``run_realtime_factor`` (over
            the whole run, :meth:`run_summary`), ``period_us`` (nominal), ``window`` and any
            :meth:`set_info` values.
            Statistics with no sample yet are 0.0.
        """
        n = self._n
        out = dict.fromkeys(self._KEYS, 0.0)
        out['period_us'] = self.period_ns / _NS_PER_US
        out['window'] = float(self.window)
        out.update(self._info)
        out['ticks'] = float(self._ticks)
        out['total_overruns'] = float(self._total_overruns)
        out['missed_deadlines'] = float(self._missed)
        if n == 0:
            return out
        # order inside the window only matters for the rate: oldest slot is _i once the ring is full
        oldest = self._wake[self._i if n == self.window else 0]
        newest = self._wake[(self._i - 1) % self.window]
        if n >= 2 and newest > oldest:
            out['rate_hz'] = (n - 1) * _NS_PER_S / float(newest - oldest)
        err = self._period_error[:n]
        if self._n_period:
            err = err[~np.isnan(err)]
            (out['period_error_mean_us'], out['period_error_p99_us'],
             out['period_error_max_us']) = _mean_p99_max(err)
        (out['lateness_mean_us'], out['lateness_p99_us'],
         out['lateness_max_us']) = _mean_p99_max(self._lateness[:n])
        run = self.run_summary()
        out['run_lateness_p99_us'] = run['wake_p99_us']
        out['run_work_p99_us'] = run['work_p99_us']
        out['run_realtime_factor'] = run['realtime_factor']
        out['work_mean_us'], out['work_p99_us'], out['work_max_us'] = _mean_p99_max(self._work[:n])
        out['overruns'] = float(np.count_nonzero(self._overrun[:n]))
        return out


class RunHistogram:
    """Counts of a non-negative time in microseconds over a whole run, for its percentiles.

    A run at 8 kHz for a minute has half a million ticks; keeping them all to sort would cost the
    loop's memory and a long pause.  Bins are 1 us wide up to 1 ms, 10 us up to 10 ms and 1 ms
    up to 1 s (one bin beyond), so a percentile is exact to its bin's width.  Negative values
    (a tick that started before its deadline) count in the first bin.
    """

    _FINE = 1000            # 1 us bins on [0, 1000) us
    _MID = 900              # 10 us bins on [1000, 10000) us
    _COARSE = 990           # 1 ms bins on [10000, 1e6) us

    def __init__(self):
        self._counts = np.zeros(self._FINE + self._MID + self._COARSE + 1, dtype=np.int64)
        self._n = 0

    def reset(self):
        """Forget every sample."""
        self._counts[:] = 0
        self._n = 0

    @classmethod
    def _bin(cls, us):
        if us < cls._FINE:
            return int(us) if us > 0.0 else 0
        if us < 10_000.0:
            return cls._FINE + int((us - 1000.0) / 10.0)
        if us < 1_000_000.0:
            return cls._FINE + cls._MID + int((us - 10_000.0) / 1000.0)
        return cls._FINE + cls._MID + cls._COARSE

    @classmethod
    def _upper_edge(cls, index):
        if index < cls._FINE:
            return float(index + 1)
        if index < cls._FINE + cls._MID:
            return 1000.0 + 10.0 * (index - cls._FINE + 1)
        return 10_000.0 + 1000.0 * (index - cls._FINE - cls._MID + 1)

    def add(self, us):
        """Count one sample, us."""
        self._counts[self._bin(us)] += 1
        self._n += 1

    @property
    def count(self):
        """Samples counted."""
        return self._n

    def percentile(self, q):
        """Upper edge of the bin holding the ``q``-th percentile, us (0.0 with no sample)."""
        if self._n == 0:
            return 0.0
        rank = math.ceil(q / 100.0 * self._n)
        index = int(np.searchsorted(np.cumsum(self._counts), max(rank, 1)))
        return self._upper_edge(index)


def _mean_p99_max(samples):
    """Mean, 99th percentile (linear interpolation, as ``numpy.percentile``) and maximum.

    One sort instead of ``numpy.percentile``, which costs ten times more: the snapshot runs inside
    the loop's executor slot and must stay well below a 1 kHz period.
    """
    x = np.sort(samples)
    n = x.size
    pos = 0.99 * (n - 1)
    lo = int(pos)
    hi = min(lo + 1, n - 1)
    p99 = x[lo] + (x[hi] - x[lo]) * (pos - lo)
    return float(x.sum() / n), float(p99), float(x[-1])


# ----------------------------------------------------------------------------------------------
# Thread-level timing knobs (Linux); every one is optional and falls back silently.

_PR_SET_TIMERSLACK = 29
_PR_GET_TIMERSLACK = 30
_CLOCK_MONOTONIC = 1
_TIMER_ABSTIME = 1


class _Timespec(ctypes.Structure):
    _fields_ = [('tv_sec', ctypes.c_long), ('tv_nsec', ctypes.c_long)]


def _load_libc():
    try:
        libc = ctypes.CDLL(ctypes.util.find_library('c') or None, use_errno=True)
        libc.clock_nanosleep.argtypes = [ctypes.c_int, ctypes.c_int,
                                         ctypes.POINTER(_Timespec), ctypes.POINTER(_Timespec)]
        libc.clock_nanosleep.restype = ctypes.c_int
        libc.prctl.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong,
                               ctypes.c_ulong, ctypes.c_ulong]
        libc.prctl.restype = ctypes.c_int
        return libc
    except (OSError, AttributeError):
        return None


_LIBC = _load_libc()


def sleep_until(t_ns, stop=None):
    """Sleep until the monotonic time ``t_ns`` (absolute, so no drift from computing a delta).

    Parameters
    ----------
    t_ns : int
        Wake-up time, ``CLOCK_MONOTONIC`` ns.
    stop : object with ``is_set()``, optional
        Checked when a signal interrupts the sleep, so a SIGINT ends the wait at once.

    Notes
    -----
    Uses ``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)`` through ctypes where available and
    ``time.sleep`` otherwise.  The kernel wakes the thread some tens of microseconds late (timer
    slack plus scheduling latency); callers that need the exact instant sleep to a little before
    it and busy-wait the rest, as :class:`FixedRateLoop` does.
    """
    if _LIBC is None:
        remaining = t_ns - time.monotonic_ns()
        if remaining > 0:
            time.sleep(remaining / _NS_PER_S)
        return
    ts = _Timespec(t_ns // _NS_PER_S, t_ns % _NS_PER_S)
    while _LIBC.clock_nanosleep(_CLOCK_MONOTONIC, _TIMER_ABSTIME, ctypes.byref(ts), None) == errno.EINTR:
        if stop is not None and stop.is_set():
            return


class _ThreadTiming:
    """Apply and later undo the calling thread's real-time settings.

    ``SCHED_FIFO`` keeps ordinary processes from preempting the loop thread between a wake-up and
    the tick; a timer slack of 1 ns stops the kernel from coalescing our wake-ups (default 50 us).
    Both are per-thread on Linux; both fall back silently when refused (no CAP_SYS_NICE, no
    RLIMIT_RTPRIO, not Linux), and :attr:`sched_fifo` says whether the first took.
    """

    def __init__(self, realtime, priority, cpu=False):
        self.realtime = realtime
        self.priority = priority
        self.want_cpu = cpu
        self.sched_fifo = False
        self.slack_set = False
        self.cpu = -1
        self._old_policy = None
        self._old_param = None
        self._old_slack = None
        self._old_affinity = None

    def _pin(self):
        if self.want_cpu is False or not hasattr(os, 'sched_setaffinity'):
            return
        try:
            allowed = sorted(os.sched_getaffinity(0))
            if self.want_cpu is None or self.want_cpu is True:
                if len(allowed) < 2:
                    return
                cpu = allowed[-1]
            else:
                cpu = int(self.want_cpu)
            os.sched_setaffinity(0, {cpu})
            self._old_affinity = set(allowed)
            self.cpu = cpu
        except (OSError, ValueError):
            self.cpu = -1

    def apply(self):
        self._pin()
        if _LIBC is not None:
            try:
                old = _LIBC.prctl(_PR_GET_TIMERSLACK, 0, 0, 0, 0)
                if old >= 0 and _LIBC.prctl(_PR_SET_TIMERSLACK, 1, 0, 0, 0) == 0:
                    self._old_slack = old
                    self.slack_set = True
            except (OSError, AttributeError):
                pass
        if self.realtime and hasattr(os, 'sched_setscheduler'):
            try:
                self._old_policy = os.sched_getscheduler(0)
                self._old_param = os.sched_getparam(0)
                priority = min(max(int(self.priority), os.sched_get_priority_min(os.SCHED_FIFO)),
                               os.sched_get_priority_max(os.SCHED_FIFO))
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
                self.sched_fifo = True
            except (OSError, AttributeError):
                self.sched_fifo = False

    def restore(self):
        if self.sched_fifo:
            try:
                os.sched_setscheduler(0, self._old_policy, self._old_param)
            except OSError:
                pass
            self.sched_fifo = False
        if self.slack_set and self._old_slack is not None:
            try:
                _LIBC.prctl(_PR_SET_TIMERSLACK, self._old_slack, 0, 0, 0)
            except OSError:
                pass
            self.slack_set = False
        if self._old_affinity is not None:
            try:
                os.sched_setaffinity(0, self._old_affinity)
            except OSError:
                pass
            self._old_affinity = None
            self.cpu = -1


class _PeakHold:
    """Peak of a signal over the last one to two blocks of ``block_ns`` of time.

    Used for the executor's overshoot: a rare long callback (a diagnostics publish once a second)
    must keep the guard wide until after its next occurrence, yet one outlier must not keep it
    wide forever.
    """

    def __init__(self, block_ns):
        self.block_ns = int(block_ns)
        self._block_start = None
        self._prev = 0
        self._cur = 0

    def add(self, value, now_ns):
        if self._block_start is None:
            self._block_start = now_ns
        elif now_ns - self._block_start >= self.block_ns:
            self._prev, self._cur, self._block_start = self._cur, 0, now_ns
        if value > self._cur:
            self._cur = value

    @property
    def value(self):
        return max(self._prev, self._cur)


def _collect_due_generation():
    """Run the collection the interpreter's automatic collector would have run by now, if any.

    The oldest generation whose counter has reached its threshold is collected, as CPython does
    (``gc.get_threshold()``: 700 allocations for generation 0, then every 10th collection one
    generation up).
    """
    count0, count1, count2 = gc.get_count()
    threshold0, threshold1, threshold2 = gc.get_threshold()
    if threshold0 <= 0 or count0 < threshold0:
        return
    if count1 >= threshold1:
        gc.collect(2 if count2 >= threshold2 else 1)
    else:
        gc.collect(0)


#: Longest busy-wait before a deadline, s: above the p99 wake-up latency of ``clock_nanosleep`` measured
#: on the 2-core target machine (docs/performance.md).
MAX_BUSY_WAIT_S = 150e-6
#: Largest share of a period spent busy-waiting after a sleep (see :class:`FixedRateLoop`, notes).
MAX_BUSY_SHARE = 0.25
#: Periods below this busy-wait the whole slack (policy ``spin``), s.
SPIN_BELOW_S = 1e-3


def wait_policy(period_s):
    """How a loop of period ``period_s`` waits for its deadlines: ``(name, busy_wait_s)``.

    - ``sleep+spin`` (periods of 1 ms and more): an absolute ``clock_nanosleep``, then a busy-wait of
      the last :data:`MAX_BUSY_WAIT_S`, never more than :data:`MAX_BUSY_SHARE` of the period;
      ``SCHED_FIFO`` where the system grants it.
    - ``spin`` (shorter periods): busy-wait the whole slack, without ``SCHED_FIFO``.  Below 1 ms
      the work is a third of the period or more and a sleep saves little; a wake-up from
      ``clock_nanosleep`` costs tens of microseconds and a core that slept resumes with cold
      caches.  A thread that polls all the time must not run under ``SCHED_FIFO``: the kernel's
      real-time throttling (``sched_rt_runtime_us``) would stop it for tens of ms each second.

    Parameters
    ----------
    period_s : float
        Loop period, s.

    Returns
    -------
    (str, float)
        The policy's name and its busy-wait in s (the whole period for ``spin``).
    """
    period_s = float(period_s)
    if period_s < SPIN_BELOW_S:
        return 'spin', period_s
    return 'sleep+spin', min(MAX_BUSY_WAIT_S, MAX_BUSY_SHARE * period_s)


class FixedRateLoop:
    """Run ``on_tick`` at absolute deadlines ``t0 + k*T`` and service the executor in between.

    Parameters
    ----------
    period_s : float
        Loop period ``T`` in seconds, in (0, 10].
    on_tick : callable
        ``on_tick(k, deadline_ns)``: ``k`` is the deadline index (``deadline_ns = t0 + k*T``);
        it increases by more than one after missed deadlines.
    executor : rclpy.executors.Executor or None
        Executor whose callbacks (subscriptions, services, timers such as the diagnostics timer)
        run in this thread between ticks, so a single-threaded node needs no locks.  ``None``
        runs the bare loop.
    stop : object with ``is_set()``
        The loop returns once it is set (e.g. ``node_main.StopToken``).
    stats : LoopStats, optional
        Receives every tick; created with the loop's period if omitted (see :attr:`stats`).
    realtime : bool, optional
        Try ``SCHED_FIFO`` for the loop thread while :meth:`run` runs (default True; never with the
        ``spin`` policy).  Refusal is silent; ``stats.snapshot()['sched_fifo']`` says whether it
        took.
    priority : int, optional
        ``SCHED_FIFO`` priority, clipped to the system range (default 10: above every ordinary
        process, below the kernel's own real-time threads).
    busy_wait_s : float, optional
        How long before each deadline the thread stops sleeping and polls the clock, in s.  By
        default the wait policy of the period (:func:`wait_policy`): 150 us (above the p99
        wake-up latency measured on the 2-core target machine) down to a quarter of the period.
    spin_guard_s : float, optional
        Minimum time before each deadline at which the loop stops starting executor work, in s
        (default 300 us, at most half the period).  The guard widens by itself to the observed
        peak overshoot of ``spin_once`` (a callback that ran long) over the last few seconds, up
        to ``T/2``.
    cpu : int, bool or None, optional
        Pin the loop thread to this CPU while :meth:`run` runs.  ``None`` (default) pins it to the
        last CPU the process may use when it may use more than one, so the loop's cache and the
        other threads' work stay apart; ``False`` leaves the affinity alone.  Refusal is silent;
        ``stats.snapshot()['cpu']`` says which CPU it got (-1: not pinned).
    start_ns : int, optional
        Monotonic time of deadline 0; default one period after :meth:`run` is called.
    gc_in_slack : bool, optional
        While the loop runs, move the garbage collector out of the way (default True): the heap
        that exists when the loop starts is collected once and frozen (``gc.freeze()``), so later
        full passes do not walk the long-lived objects of the imported modules (8 ms here), and
        automatic collection is replaced by the same collections run right after each tick,
        where the period has its slack, instead of at whatever allocation happens to trigger
        them (a 0.1-0.8 ms pause inside a callback just before a deadline).  The collector's
        state is restored when :meth:`run` returns; nothing is changed if the caller had
        disabled the collector.

    Raises
    ------
    ConfigError
        If a period or time margin is out of range.

    Notes
    -----
    Each period has three phases: executor callbacks until ``deadline - guard``
    (``spin_once`` with a timeout bounded by that instant), an absolute ``clock_nanosleep``
    until ``deadline - busy_wait``, then a busy-wait to the deadline.  The last is what buys
    microsecond precision; it costs ``busy_wait_s / T`` of one core (15 % at 1 kHz, 1.5 % at
    100 Hz, 25 % at 8 kHz).  A busy-wait never exceeds a quarter of the period: under
    ``SCHED_FIFO`` a thread that polls for most of each period starves the kernel's own work and
    trips its real-time throttling (``sched_rt_runtime_us``), a stall of tens of ms each second.
    Periods below 1 ms busy-wait the whole slack instead, without ``SCHED_FIFO``
    (:func:`wait_policy`).  ``stats.snapshot()['wait_policy']`` names the policy that ran
    (``spin``, ``sleep+spin`` or ``sleep``) and ``busy_wait_us`` its busy-wait.  Deadlines are computed from ``t0``, never from the previous wake-up, so errors do
    not accumulate (no drift).

    A tick that ends after the next deadline, or a wake-up more than a period late, is not
    followed by a burst of catch-up ticks: the loop re-phases to the next deadline still in the
    future, and the skipped deadlines are counted by :class:`LoopStats`.
    """

    def __init__(self, period_s, on_tick, *, executor, stop, stats=None, realtime=True,
                 priority=10, busy_wait_s=None, spin_guard_s=None, start_ns=None,
                 gc_in_slack=True, cpu=None):
        self.period_ns = _validated_period_ns(period_s)
        self._on_tick = on_tick
        self._executor = executor
        self._stop = stop
        self.stats = stats if stats is not None else LoopStats(self.period_ns / _NS_PER_S)
        period_s = self.period_ns / _NS_PER_S
        if busy_wait_s is None:
            self.wait_policy, default_busy = wait_policy(period_s)
        else:
            self.wait_policy = 'sleep+spin'
        if self.wait_policy == 'spin':
            self._busy_ns = self.period_ns
            realtime = False        # never SCHED_FIFO with a loop that polls all the time
        else:
            self._busy_ns = self._margin_ns(default_busy if busy_wait_s is None else busy_wait_s, 'busy_wait_s')
        if self._busy_ns == 0:
            self.wait_policy = 'sleep'
        self._guard_min_ns = self._margin_ns(min(300e-6, period_s / 2) if spin_guard_s is None else spin_guard_s,
                                             'spin_guard_s')
        self._timing = _ThreadTiming(realtime, priority, cpu)
        self._start_ns = start_ns
        self._gc_in_slack = gc_in_slack
        # peak executor overshoot over the last 2-4 s
        self._overshoot = _PeakHold(block_ns=2 * _NS_PER_S)

    def _margin_ns(self, value, field):
        try:
            margin = float(value)
        except (TypeError, ValueError):
            raise ConfigError(field, f'must be a number of seconds, got {value!r}') from None
        if not math.isfinite(margin) or not 0.0 <= margin * _NS_PER_S <= self.period_ns / 2:
            raise ConfigError(field, f'must be in [0, {self.period_ns / 2 / _NS_PER_S:g}] s '
                                     f'(half the period), got {value!r}')
        return int(margin * _NS_PER_S)

    @property
    def spin_guard_ns(self):
        """Current guard before a deadline at which executor work stops, ns."""
        guard = max(self._guard_min_ns, int(1.25 * self._overshoot.value) + self._busy_ns)
        return min(guard, self.period_ns // 2)

    def run(self):
        """Run until ``stop`` is set; exceptions from ``on_tick`` end the loop and propagate."""
        period = self.period_ns
        stop = self._stop
        stats = self.stats
        on_tick = self._on_tick
        gc_in_slack = self._gc_in_slack and gc.isenabled()   # a caller's gc.disable() is respected
        self._timing.apply()
        stats.set_info('sched_fifo', self._timing.sched_fifo)
        stats.set_info('cpu', self._timing.cpu)
        stats.set_info('wait_policy', self.wait_policy)
        stats.set_info('busy_wait_us', self._busy_ns / _NS_PER_US)
        try:
            if gc_in_slack:
                gc.collect()
                gc.freeze()
                gc.disable()
            t0 = self._start_ns if self._start_ns is not None else monotonic_ns() + period
            stats.start(t0)
            k = 0
            while not stop.is_set():
                deadline = t0 + k * period
                self._wait_until(deadline)
                if stop.is_set():
                    break
                wake = monotonic_ns()
                stale = (wake - deadline) // period
                if stale >= 1:
                    # woke more than a period late (a stall): run the newest due deadline once
                    k += stale
                    deadline += stale * period
                on_tick(k, deadline)
                done = monotonic_ns()
                stats.record(deadline, wake, done)
                if gc_in_slack:
                    _collect_due_generation()
                k += 1
                if t0 + k * period <= done:
                    k = (done - t0) // period + 1      # re-phase: next deadline in the future
        finally:
            if gc_in_slack:
                gc.unfreeze()
                gc.enable()
            self._timing.restore()

    def _wait_until(self, deadline):
        executor = self._executor
        stop = self._stop
        if executor is not None:
            while not stop.is_set():
                start = monotonic_ns()
                budget = deadline - self.spin_guard_ns - start
                if budget <= 0:
                    break
                executor.spin_once(timeout_sec=budget / _NS_PER_S)
                end = monotonic_ns()
                self._overshoot.add(end - (start + budget), end)
        if self.wait_policy == 'spin':      # no system call: a thread of the process may take the GIL meanwhile
            while monotonic_ns() < deadline:
                pass
            return
        if deadline - monotonic_ns() > self._busy_ns:
            sleep_until(deadline - self._busy_ns, stop)
        while monotonic_ns() < deadline:
            pass


class TimerLoop:
    """The baseline: ``on_tick`` from a plain ``node.create_timer`` spun by the executor.

    Parameters
    ----------
    period_s : float
        Timer period ``T`` in seconds, in (0, 10].
    on_tick : callable
        ``on_tick(k, deadline_ns)`` as for :class:`FixedRateLoop`; ``deadline_ns`` is the timer's
        expected call time expressed on the monotonic clock.
    node : rclpy.node.Node
        Owner of the timer (default ROS clock, as a plain node would use).
    executor : rclpy.executors.Executor
        Spun with ``spin_once`` until ``stop`` is set.
    stop : object with ``is_set()``
        The loop returns once it is set.
    stats : LoopStats, optional
        Receives every tick; created if omitted.

    Notes
    -----
    The rcl timer itself is drift-free (its next call time advances by ``T``) and skips periods
    it missed, so the same :class:`LoopStats` rules apply.  The deadline of a tick is recovered
    from the timer's ``expected_call_time`` and ``actual_call_time``: ``deadline = wake -
    (actual - expected)``.  No thread tuning is applied: this is what a node gets by default.
    """

    def __init__(self, period_s, on_tick, *, node, executor, stop, stats=None):
        self.period_ns = _validated_period_ns(period_s)
        self._on_tick = on_tick
        self._node = node
        self._executor = executor
        self._stop = stop
        self.stats = stats if stats is not None else LoopStats(self.period_ns / _NS_PER_S)
        self._first_expected = None

    def run(self):
        """Create the timer, spin until ``stop`` is set, destroy the timer."""
        from rclpy.timer import TimerInfo

        def on_timer(info: TimerInfo):
            wake = monotonic_ns()
            expected = info.expected_call_time.nanoseconds
            lag = info.actual_call_time.nanoseconds - expected
            if self._first_expected is None:
                self._first_expected = expected
            k = int(round((expected - self._first_expected) / self.period_ns))
            deadline = wake - lag
            self._on_tick(k, deadline)
            self.stats.record(deadline, wake, monotonic_ns())

        timer = self._node.create_timer(self.period_ns / _NS_PER_S, on_timer)
        try:
            while not self._stop.is_set():
                self._executor.spin_once(timeout_sec=0.1)
        finally:
            self._node.destroy_timer(timer)
